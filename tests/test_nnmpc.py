"""The NNMPC's parts without SUMO: spirals, safety geometry, terminal set, planner decisions."""

import dataclasses
import math
import os
import shutil

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from nnmpc.candidates import STOP_MARGIN
from nnmpc.evaluation import SLACK_TOLERANCE
from nnmpc.geometry import box_corners, boxes_overlap
from nnmpc.interface import AgentEstimate, PlannerInput
from nnmpc.margin import _mean_abs
from nnmpc.merge_first import MERGE_PROGRESS, WAIT_DECEL, least_cost, target_offsets
from nnmpc.nnmpc import (
    NNMPCParams,
    NNMPCPlanner,
    path_family,
)  # fmt: skip
from nnmpc.safety import terminal_feasible, three_circle_distance
from nnmpc.spiral import CasadiSpiralSolver, ScipySpiralSolver
from nnmpc.tracking import TrackerParams
from nnmpc.vehicle import BicycleParams
from tests.helpers import planner_input as _input
from tests.helpers import straight_road as _road
from tests.helpers import track as _agent

K_MAX = 0.5
GRID = [
    np.array([length, lateral, heading])
    for length in (8.0, 15.0, 25.0, 40.0)
    for lateral in (0.0, 1.2, 2.4, 3.5)
    for heading in (-0.3, 0.0, 0.3)
]


@pytest.fixture(scope="module")
def solvers():
    return CasadiSpiralSolver(K_MAX), ScipySpiralSolver(K_MAX)


def _newton_inputs(rng, m):
    """Warm starts (3, m) and parameters (5, m) of ``m`` spirals, about as planning meets them."""
    w = np.c_[rng.uniform(-0.15, 0.15, (m, 2)), rng.uniform(5, 60, m)].T
    par = np.c_[
        rng.uniform(5, 60, m), rng.uniform(-6, 6, m), rng.uniform(-0.5, 0.5, m),
        rng.uniform(-0.2, 0.2, m), rng.uniform(-0.2, 0.2, m),
    ].T  # fmt: skip
    return w, par


NO_COMPILER = (
    shutil.which(os.environ.get("CC", "cc")) is None
    or os.environ.get("LANECHANGE_COMPILE", "1") == "0"
)


@pytest.mark.skipif(NO_COMPILER, reason="no C compiler, or compiling switched off")
def test_the_compiled_newton_steps_are_the_virtual_machines_to_the_bit(monkeypatch):
    from nnmpc.compiled import cache_dir

    fast = CasadiSpiralSolver(K_MAX)._newton  # compiled into the cache the first time
    assert fast.is_a("External") and list(cache_dir().glob("spiral_newton_steps-*.so"))
    monkeypatch.setenv("LANECHANGE_COMPILE", "0")
    slow = CasadiSpiralSolver(K_MAX)._newton
    assert slow.is_a("SXFunction")
    rng = np.random.default_rng(11)
    for m in (1, 6):
        fast_m, slow_m = fast.map(m), slow.map(m)
        for _ in range(50):
            w, par = _newton_inputs(rng, m)
            for a, b in zip(fast_m(w, par), slow_m(w, par), strict=True):
                np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


@pytest.mark.skipif(NO_COMPILER, reason="no C compiler, or compiling switched off")
def test_a_cached_library_that_does_not_load_is_compiled_again(monkeypatch, tmp_path):
    from nnmpc.compiled import compiled

    monkeypatch.setenv("LANECHANGE_CACHE", str(tmp_path))
    x = ca.SX.sym("x")
    fn = ca.Function("cube_minus_two", [x], [x * x * x - 2])
    assert compiled(fn).is_a("External")
    (lib,) = (tmp_path / "casadi").glob("cube_minus_two-*.so")
    lib.write_bytes(b"truncated")  # a crash mid-write elsewhere, say
    again = compiled(fn)
    assert again.is_a("External") and float(again(2.0)) == 6.0
    assert lib.stat().st_size > 1000 and sorted(p.name for p in lib.parent.iterdir()) == [lib.name]


def test_a_compiler_that_fails_leaves_the_virtual_machine(monkeypatch, tmp_path):
    """No compiler, or one that fails: the function runs as it was, and no library is left."""
    from nnmpc.compiled import compiled

    monkeypatch.setenv("LANECHANGE_CACHE", str(tmp_path))
    x = ca.SX.sym("x")
    fn = ca.Function("square_plus_one", [x], [x * x + 1])
    for cc in ("false", "no-such-compiler-here"):
        monkeypatch.setenv("CC", cc)
        got = compiled(fn)
        assert got.is_a("SXFunction") and float(got(3.0)) == 10.0
    assert list((tmp_path / "casadi").iterdir()) == []


@pytest.mark.parametrize("end", GRID, ids=lambda e: f"L{e[0]:g}-y{e[1]:g}-h{e[2]:g}")
def test_spiral_meets_end_conditions_bounds_and_the_reference_cost(solvers, end):
    casadi, scipy = solvers
    sol = casadi.solve(end)
    assert sol.success, sol.status
    pos_err, head_err = sol.end_error(end)  # against a fine integration, not Simpson's rule
    assert pos_err < 0.05 and head_err < 0.01
    assert abs(sol.p[1]) <= K_MAX + 1e-9 and abs(sol.p[2]) <= K_MAX + 1e-9
    kappa = sol.sample(np.linspace(0.0, sol.sf, 400))[:, 3]
    assert np.abs(kappa).max() <= K_MAX + 1e-6
    ref = scipy.solve(end)
    assert sol.cost <= ref.cost * 1.01 + 1e-9


def test_warm_started_spirals_are_the_sqp_solutions(solvers):
    """``solve_many``'s batched Newton steps from warm starts land where the SQP does; cold
    starts and spirals that press on the curvature bound are left to the SQP."""
    casadi, _ = solvers
    rng = np.random.default_rng(4)
    ends = np.array(
        [[look, rng.uniform(-3.5, 3.5), rng.uniform(-0.1, 0.1)] for look in (5, 8, 12, 12, 20)]
    )
    p0, p3 = rng.uniform(-0.05, 0.05, 5), np.zeros(5)
    first = [casadi.solve(e, a, b) for e, a, b in zip(ends, p0, p3, strict=True)]
    warms = [np.array([f.p[1], f.p[2], f.sf]) for f in first]
    moved = ends + rng.normal(0.0, 0.01, ends.shape) * [1.0, 1.0, 0.1]  # one planning step on
    many = casadi.solve_many(moved, p0, p3, [*warms[:-1], None])
    assert [m.status for m in many].count("Newton") >= 3 and many[-1].status != "Newton"
    for m, e, a, b, w in zip(many, moved, p0, p3, warms, strict=True):
        ref = casadi.solve(e, a, b, w)
        assert m.success and ref.success
        np.testing.assert_allclose(m.p, ref.p, atol=1e-9)
        assert abs(m.sf - ref.sf) < 1e-8 and m.cost == pytest.approx(ref.cost, abs=1e-9)
    # an end the bound cannot reach without touching it: the SQP answers, at the bound
    tight = np.array([[4.0, 3.2, 0.0]])
    cold = casadi.solve(tight[0])
    warm = np.array([cold.p[1], cold.p[2], cold.sf])
    sol = casadi.solve_many(tight, np.zeros(1), np.zeros(1), [warm])[0]
    assert sol.status != "Newton"


def test_spiral_gradient_matches_finite_differences(solvers):
    casadi, _ = solvers
    rng = np.random.default_rng(0)
    for _ in range(10):
        w = np.array([rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), rng.uniform(8, 30)])
        end = np.array([rng.uniform(8, 30), rng.uniform(-3, 3), rng.uniform(-0.3, 0.3)])
        p0, p3 = rng.uniform(-0.05, 0.05, 2)
        grad = casadi.gradient(w, p0, p3, end)
        fd = np.zeros(3)
        for k in range(3):
            h = 1e-6 * max(1.0, abs(w[k]))
            e = np.zeros(3)
            e[k] = h
            fd[k] = (
                casadi.objective(w + e, p0, p3, end) - casadi.objective(w - e, p0, p3, end)
            ) / (2 * h)
        assert grad == pytest.approx(fd, rel=1e-4, abs=1e-3)


def _rect_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Exact distance between two convex quadrilaterals (0 when they overlap)."""
    if boxes_overlap(a, b[None])[0]:
        return 0.0

    def point_seg(p, s0, s1):
        d = s1 - s0
        t = np.clip(np.dot(p - s0, d) / np.dot(d, d), 0.0, 1.0)
        return np.linalg.norm(p - (s0 + t * d))

    return min(
        min(point_seg(p, q[k], q[(k + 1) % 4]) for p in r for k in range(4))
        for r, q in ((a, b), (b, a))
    )


pose = st.tuples(st.floats(-8, 8), st.floats(-8, 8), st.floats(-math.pi, math.pi))


@settings(max_examples=300, deadline=None)
@given(pose, pose)
def test_three_circle_distance_is_a_lower_bound_of_the_rectangle_distance(a, b):
    g, _ = three_circle_distance(
        np.array([a[:2]]), np.array([a[2]]), 2.0, 0.9,
        np.array([[b[:2]]]), np.array([[b[2]]]), np.array([2.0]), np.array([0.9]),
    )  # fmt: skip
    true = _rect_distance(box_corners(*a, 4.0, 1.8)[0], box_corners(*b, 4.0, 1.8)[0])
    assert g[0, 0] <= true + 1e-9


@pytest.mark.parametrize("gap", [0.5, 2.0, 7.75])
def test_three_circle_distance_is_exact_for_vehicles_in_line(gap):
    psi = 0.7
    d = np.array([math.cos(psi), math.sin(psi)])
    g, _ = three_circle_distance(
        np.array([[1.0, 2.0]]), np.array([psi]), 2.0, 0.9,
        np.array([[[1.0, 2.0] + (4.0 + gap) * d]]), np.array([[psi]]),
        np.array([2.0]), np.array([0.9]),
    )  # fmt: skip
    assert g[0, 0] == pytest.approx(gap)


@pytest.mark.parametrize("theta_deg", [0.0, 35.0, -120.0])
def test_terminal_set_for_any_road_angle(theta_deg):
    theta = math.radians(theta_deg)
    t = np.array([math.cos(theta), math.sin(theta)])
    n = np.array([-math.sin(theta), math.cos(theta)])  # towards the target lane (left)
    dead_end = np.array([10.0, -4.0])
    setback, slope = 6.5, 0.5

    def at(xi, eta):
        return dead_end + xi * t + eta * n

    pts = np.array([
        at(-20, 0.0), at(-setback - 0.5, 0.0), at(-2, 2.5), at(5, 3.2),  # accepted
        at(-setback + 0.5, 0.0), at(-2, 0.5), at(1, 1.0), at(-20, -9.0),  # past the line
    ])  # fmt: skip
    ok = terminal_feasible(pts, dead_end, theta, 1.0, slope, setback, eta_max=1.6)
    assert ok.tolist() == [True] * 4 + [False] * 4
    # Mirrored: the target lane to the right.
    mirrored = dead_end + (pts - dead_end) @ np.outer(t, t) - (pts - dead_end) @ np.outer(n, n)
    assert (
        terminal_feasible(mirrored, dead_end, theta, -1.0, slope, setback, 1.6).tolist()
        == ok.tolist()
    )


def test_free_target_lane_makes_the_planner_change_lanes():
    planner = NNMPCPlanner()
    out = planner.plan(_input(_agent("ego", 150.0, 0.0, 3.0), [_agent("broken", 182.0, 0.0, 0.0)]))
    assert out.intention == "target"
    assert out.waypoints[-1, 1] > 1.0  # moving towards the target lane (+y)


@pytest.mark.parametrize("command", [(0.0, 0.0), (-3.0, 0.2), (2.0, -0.3)])
def test_every_candidate_starts_from_the_applied_command_within_the_actuator_limits(command):
    veh, dt = BicycleParams(), NNMPCParams().dt
    ego = _agent("ego", 150.0, 0.0, 3.0)
    inp = PlannerInput(
        0.0, ego, (_agent("broken", 182.0, 0.0, 0.0),), _road(), 0.05, ego_command=np.array(command)
    )
    planner = NNMPCPlanner()
    out = planner.plan(inp)
    cands = planner.candidates(inp)
    for u in [c.controls for c in cands] + [out.controls]:
        du = np.diff(np.vstack([command, u]), axis=0)
        assert np.all(np.abs(du[:, 0]) <= veh.jerk_max * dt + 1e-9)
        assert np.all(np.abs(du[:, 1]) <= veh.steer_rate_max * dt + 1e-9)


def _commitment_scene():
    """A free target lane, a planner without merge_first, its choice and evaluation, and which
    candidates commitment may hold (those ending no farther from the target lane than the best
    + 0.2 m).  The source lane's path costs only a few per cent more than the best here."""
    ego = _agent("ego", 150.0, 0.0, 3.0)
    agents = [_agent("broken", 182.0, 0.0, 0.0)]
    planner = NNMPCPlanner(NNMPCParams(merge_first=False))
    inp = _input(ego, agents)
    cands = planner.candidates(inp)
    best, ev = planner.select(inp, cands, agents, {})
    d_end, merging = target_offsets(inp, cands)
    assert merging
    holdable = ev.feasible & (d_end <= d_end[best] + MERGE_PROGRESS)
    return inp, agents, [c.name for c in cands], best, ev, holdable


def test_the_last_choice_is_kept_while_it_is_nearly_as_good():
    inp, agents, names, best, ev, holdable = _commitment_scene()
    order = np.argsort(np.where(holdable, ev.cost, np.inf))
    second = int(order[1])
    assert holdable[second]
    margin = ev.cost[second] / ev.cost[best] - 1
    for switch_margin, expected in ((margin * 1.01, second), (margin * 0.99, best)):
        keeper = NNMPCPlanner(
            NNMPCParams(switch_margin=switch_margin, path_margin=0.0, merge_first=False)
        )
        keeper._chosen = names[second]  # as if the runner-up had been chosen last time
        got, _ = keeper.select(inp, keeper.candidates(inp), agents, {})
        assert got == expected


def test_commitment_never_holds_the_ego_farther_from_the_target_lane_than_the_best(monkeypatch):
    inp, agents, names, best, ev, holdable = _commitment_scene()
    assert names[best].startswith("target-")
    far = names.index("source")  # its path ends a lane away from the target lane's centre
    assert ev.feasible[far] and not holdable[far]
    keeper = NNMPCPlanner(NNMPCParams(switch_margin=1e9, path_margin=1e9, merge_first=True))
    # commitment alone, not the lane-change rule
    monkeypatch.setattr("nnmpc.nnmpc.merge_candidate", lambda *_: None)
    keeper._chosen = names[far]
    got, _ = keeper.select(inp, keeper.candidates(inp), agents, {})
    assert got == best


class _LaneChangeDearer(NNMPCPlanner):
    """Every lane change costs 1.5 times what the planner's cost says."""

    def evaluate(self, inp, cands, agents):
        ev = super().evaluate(inp, cands, agents)
        dear = np.array([1.5 if c.intention == "target" else 1.0 for c in cands])
        return dataclasses.replace(ev, cost=ev.cost * dear)


def test_merge_first_takes_a_feasible_lane_change_over_a_cheaper_candidate():
    ego = _agent("ego", 150.0, 0.0, 3.0)
    agents = [_agent("broken", 182.0, 0.0, 0.0)]
    inp = _input(ego, agents)
    plain = _LaneChangeDearer(NNMPCParams(merge_first=False))
    cands = plain.candidates(inp)
    got, ev = plain.select(inp, cands, agents, {})
    assert cands[got].intention != "target"  # the made-dearer lane change loses on cost
    first = _LaneChangeDearer(NNMPCParams(merge_first=True))
    cands = first.candidates(inp)
    got, ev = first.select(inp, cands, agents, {})
    assert cands[got].intention == "target" and ev.feasible[got]
    assert cands[got].states[-1, 1] > ego.y + MERGE_PROGRESS  # towards the target lane (+y)
    # farther than merge_room from the dead end (30 m here) the cost decides
    far = _LaneChangeDearer(NNMPCParams(merge_first=True, merge_room=25.0))
    cands = far.candidates(inp)
    got, _ = far.select(inp, cands, agents, {})
    assert cands[got].intention != "target"


def test_across_the_lane_change_paths_also_brake_along_the_target_lane():
    inp = _input(_agent("ego", 150.0, 2.4, 3.0), [_agent("broken", 182.0, 0.0, 0.0)])
    first = NNMPCPlanner(NNMPCParams(merge_first=True))
    assert "target-8m-decelerate" in [c.name for c in first.candidates(inp)]
    plain = NNMPCPlanner(NNMPCParams(merge_first=False))
    assert "target-8m-decelerate" not in [c.name for c in plain.candidates(inp)]
    before = _input(_agent("ego", 150.0, 1.0, 3.0), [_agent("broken", 182.0, 0.0, 0.0)])
    assert "target-8m-decelerate" not in [c.name for c in first.candidates(before)]
    far = NNMPCPlanner(NNMPCParams(merge_first=True, merge_room=25.0))
    assert "target-8m-decelerate" not in [c.name for c in far.candidates(inp)]


def test_the_last_path_is_kept_at_another_speed_rule_while_nearly_as_good():
    inp, agents, names, best, ev, holdable = _commitment_scene()
    families = {path_family(n) for n in names} - {path_family(names[best])}
    on_path = {
        f: least_cost(ev.cost, holdable & np.array([path_family(n) == f for n in names]))
        for f in families
    }
    family, k = min(
        ((f, k) for f, k in on_path.items() if k is not None), key=lambda fk: ev.cost[fk[1]]
    )
    margin = ev.cost[k] / ev.cost[best] - 1
    assert margin > 0
    for path_margin, expected in ((margin * 1.01, k), (margin * 0.99, best)):
        keeper = NNMPCPlanner(
            NNMPCParams(switch_margin=0.0, path_margin=path_margin, merge_first=False)
        )
        keeper._chosen = f"{family}-gone" if family.startswith("target-") else family
        got, _ = keeper.select(inp, keeper.candidates(inp), agents, {})
        assert got == expected


def test_path_families_group_a_spiral_over_its_speed_rules():
    assert path_family("target-8m-hold") == path_family("target-8m-keep") == "target-8m"
    assert path_family("target-5m-hold") != path_family("target-8m-hold")
    assert path_family("accelerate") == path_family("decelerate") == "straight"
    assert path_family("nudge-0.5m") == "nudge-0.5m"


def test_the_keep_rule_holds_the_applied_acceleration():
    ego = _agent("ego", 150.0, 0.0, 3.0)
    for a0 in (0.6, -0.8):
        inp = PlannerInput(
            0.0, ego, (_agent("broken", 182.0, 0.0, 0.0),), _road(), 0.05,
            ego_command=np.array([a0, 0.0]),
        )  # fmt: skip
        kept = [c for c in NNMPCPlanner().candidates(inp) if c.name.endswith("-keep")]
        assert kept  # one per look-ahead whose spiral exists
        for c in kept:
            np.testing.assert_allclose(c.controls[:, 0], a0)  # 3 m/s at -0.8 m/s^2: no stop yet


def test_chosen_candidate_respects_the_safety_bound_it_was_checked_against():
    rng = np.random.default_rng(3)
    planner = NNMPCPlanner()
    checked = 0
    for trial in range(25):
        agents = [_agent("broken", 182.0, 0.0, 0.0)]
        x = 130.0 + rng.uniform(0, 8)
        while x < 200:  # a target-lane platoon with random gaps and speeds
            agents.append(_agent(f"v{len(agents)}", x, 3.2, rng.uniform(1.5, 4.0)))
            x += 4.0 + rng.uniform(3.0, 12.0)
        inp = _input(
            _agent("ego", 150.0 + rng.uniform(-3, 3), rng.uniform(0, 0.8), 3.0), agents, t=trial
        )
        out = planner.plan(inp)
        if out.diagnostics.get("chosen") == "brake":
            continue
        # Never inside a margin it started outside of, never deeper than it started, unless
        # maximum braking (the reference it was checked against) would be deeper still.
        start = out.diagnostics["start_slack_m"]
        brake = planner._brake_candidate(inp)
        brake_min = planner.evaluate(inp, [brake], planner._agents(inp)).min_slack[0]
        bound = min(0.0, start, brake_min) - SLACK_TOLERANCE - 1e-3
        assert out.diagnostics["min_slack_m"] >= bound
        checked += start >= 0
    assert checked >= 10


def test_a_standing_driver_behind_the_ego_keeps_only_the_lateral_buffer():
    from nnmpc.evaluation import longitudinal_buffer

    p = NNMPCParams()
    ego_xy = np.array([[150.0, 1.0], [150.0, 1.0]])
    xy = np.array([[[147.0, 3.2]], [[153.0, 3.2]]])  # a driver behind, then one ahead
    psi = np.zeros((2, 1))
    eps = p.eps_lng + 0.4  # the default plus a measured prediction error
    lng = longitudinal_buffer(p, eps, ego_xy, xy, psi, np.array([True]))
    assert lng[0, 0] == pytest.approx(p.eps_lat + 0.4)  # behind and standing: relaxed
    assert lng[1, 0] == pytest.approx(eps)  # ahead: the ego could drive into it
    moving = longitudinal_buffer(p, eps, ego_xy, xy, psi, np.array([False]))
    assert np.allclose(moving, eps)  # a moving driver closes gaps: the full buffer


def test_all_candidates_blocked_gives_maximum_brake_and_zero_steering():
    # Vehicles on every side, right at the ego: nothing may move.
    ego = _agent("ego", 150.0, 0.0, 3.0)
    agents = [
        _agent("front", 154.3, 0.0, 0.0), _agent("left-front", 152.0, 2.0, 0.0),
        _agent("left-rear", 147.0, 2.0, 6.0), _agent("broken", 182.0, 0.0, 0.0),
    ]  # fmt: skip
    out = NNMPCPlanner().plan(_input(ego, agents))
    assert out.intention == "brake" and out.diagnostics["chosen"] == "brake"
    veh, dt = BicycleParams(), NNMPCParams().dt
    a = out.controls[:, 0]
    # The brake builds up at the emergency jerk from the command applied now (none: 0), then
    # holds the maximum; the wheel stays straight.
    assert a[0] == pytest.approx(max(veh.a_min, -veh.jerk_emergency * dt))
    assert np.all(np.diff(a) <= 0) and a[-1] == veh.a_min and np.all(out.controls[:, 1] == 0)


def test_non_finite_estimates_fall_back_to_the_safe_action():
    ego = _agent("ego", 150.0, 0.0, 3.0)
    bad = AgentEstimate("ghost", float("nan"), 3.2, 0.0, 3.0, 4.0, 1.8, np.full((60, 2), np.nan))
    out = NNMPCPlanner().plan(_input(ego, [bad]))
    assert np.all(np.isfinite(out.waypoints))
    assert out.intention == "brake" and "fallback" in out.diagnostics


def test_soft_collision_keeps_every_candidate_feasible():
    ego = _agent("ego", 150.0, 0.0, 3.0)
    agents = [_agent("front", 154.3, 0.0, 0.0), _agent("left", 152.0, 2.0, 0.0)]
    out = NNMPCPlanner(NNMPCParams(soft_collision=True)).plan(_input(ego, agents))
    assert out.intention != "brake" and "fallback" not in out.diagnostics


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"lambda_v": -1.0}, "lambda_v"),
        ({"horizon": 2.5}, "horizon"),
        ({"dt": 0.0}, "dt"),
        ({"discount": 1.5}, "discount"),
        ({"lane_change_speeds": ("warp",)}, "lane_change_speeds"),
        ({"eps_lng": -0.1}, "eps_lng"),
    ],
)
def test_invalid_planner_parameters_are_rejected(kwargs, field):
    with pytest.raises(ValueError, match=field):
        NNMPCParams(**kwargs)


def test_invalid_vehicle_and_tracker_parameters_are_rejected():
    with pytest.raises(ValueError, match="delta_max"):
        NNMPCPlanner(vehicle=BicycleParams(delta_max=-0.1))
    with pytest.raises(ValueError, match="lambda_psi"):
        TrackerParams(lambda_psi=-1.0)


def test_the_margins_mean_is_numpys_to_the_bit():
    """Windows of 1 to 12 errors (the default window is 8): the same number as numpy's mean."""
    rng = np.random.default_rng(13)
    for n in range(1, 13):
        for _ in range(300):
            v = rng.normal(0.0, rng.choice([1e-3, 1.0, 100.0]), n)
            assert _mean_abs(v.tolist()) == float(np.abs(v).mean())


def test_waiting_for_a_gap_the_ego_stands_wait_setback_before_the_stop_point():
    # the target lane is blocked beside the ego (a queue standing there): no lane change is
    # feasible, so the ego waits; with merge_first it plans to stand wait_setback farther back
    ego = _agent("ego", 167.0, 0.0, 2.0)
    queue = [_agent(f"q{i}", 160.0 + 6.0 * i, 3.2, 0.0) for i in range(4)]
    agents = [_agent("broken", 182.0, 0.0, 0.0), *queue]
    inp = _input(ego, agents)
    ends = {}
    for setback in (0.0, 4.0):
        planner = NNMPCPlanner(NNMPCParams(wait_setback=setback))
        cands = planner.candidates(inp)
        got, ev = planner.select(inp, cands, agents, {})
        assert got is not None and cands[got].intention != "target"
        assert not any(ev.feasible[c] for c, cand in enumerate(cands) if cand.intention == "target")
        first = cands[got].states[1]
        stand = first[0] + first[3] ** 2 / (2 * WAIT_DECEL)  # the road runs along +x
        wait_x = 180.0 - planner.params.terminal_setback - STOP_MARGIN - setback
        assert stand <= wait_x + SLACK_TOLERANCE or cands[got].name == "decelerate"
        ends[setback] = cands[got].states[-1, 0]
    assert ends[4.0] < ends[0.0] - 2.0  # the setback holds it back
