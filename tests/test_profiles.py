"""The paper's method as a profile (``planner.profile=paper``) and each extension's switch."""

import dataclasses
import math

import numpy as np
import pytest

from cosim.config import RunConfig, apply_overrides, nnmpc_params, predictor_model, tracker_params
from cosim.planners import make_planner
from cosim.simulation import Simulation
from nnmpc.candidates import terminal_line
from nnmpc.nnmpc import NNMPCParams
from nnmpc.profiles import (
    EXTENSIONS,
    PAPER_ACCEL,
    PAPER_EPS0,
    PAPER_HANDOVER,
    PAPER_MIN_LOOKAHEAD,
    PROFILES,
    enabled_extensions,
    switched_off,
)
from nnmpc.safety import three_circle_distance
from nnmpc.vehicle import BicycleParams
from sumo_scenarios import get_scenario


def _params(*sets: str) -> NNMPCParams:
    return nnmpc_params(apply_overrides(RunConfig(scenario=get_scenario("agg-dense")), list(sets)))


def test_the_extended_profile_is_the_default_and_the_paper_profile_switches_everything_off():
    assert _params() == NNMPCParams()
    assert _params("planner.profile=extended") == NNMPCParams()
    paper = _params("planner.profile=paper")
    assert paper.lane_change_lookaheads == (12.0,) and paper.lane_change_speeds == ("faster",)
    assert paper.lane_change_min_lookahead == PAPER_MIN_LOOKAHEAD > 0
    assert paper.nudge_offsets == () and paper.source_speed == "faster"
    assert paper.eps_lat == paper.eps_lng == PAPER_EPS0 and paper.ade_cap == math.inf
    # the terminal point on the target lane's boundary, at least h + eps_0 before the dead end
    assert paper.terminal_at_boundary and paper.terminal_cap
    assert paper.terminal_setback >= 2.0 + paper.eps_lng
    assert paper.handover == PAPER_HANDOVER > 0 and NNMPCParams().handover == 0
    assert paper.switch_margin == paper.path_margin == 0.0
    for flag in ("box_gap", "brake_reference", "margin_recovery", "hard_gap",
                 "standing_buffer", "predicted_heading"):  # fmt: skip
        assert getattr(paper, flag) is False, flag
    assert paper.road_edge  # the one addition the paper does not make
    # Every extension switched back on, one at a time, ends at the default: the switches are
    # independent and together they are the whole difference.
    every = ",".join(EXTENSIONS)
    assert _params("planner.profile=paper", f"planner.add={every}") == NNMPCParams()
    assert _params(f"planner.drop={every}") == paper


def test_merge_first_is_the_nnmpcs_own_rule_of_choice():
    from nnmpc.baselines import GameTreeRulePlanner, ProbabilisticRulePlanner

    assert NNMPCParams().merge_first and not _params("planner.profile=paper").merge_first
    for cls in (GameTreeRulePlanner, ProbabilisticRulePlanner):  # the rules decide by their own
        assert not cls(NNMPCParams()).params.merge_first
        assert cls(NNMPCParams()).params == dataclasses.replace(NNMPCParams(), merge_first=False)


@pytest.mark.parametrize("name", [n for n, off in EXTENSIONS.items() if off])
def test_each_extension_switches_only_its_own_fields(name):
    on = _params("planner.profile=paper", f"planner.add={name}")
    off = _params("planner.profile=paper")
    changed = {f.name for f in dataclasses.fields(NNMPCParams)
               if getattr(on, f.name) != getattr(off, f.name)}  # fmt: skip
    assert changed and changed <= set(EXTENSIONS[name])  # (a paper value may be the default)
    assert _params(f"planner.drop={name}") == dataclasses.replace(NNMPCParams(), **EXTENSIONS[name])


def test_profile_switches_refuse_unknown_names_and_contradictions():
    assert (
        enabled_extensions("paper") == () and enabled_extensions("extended") == PROFILES["extended"]
    )
    with pytest.raises(ValueError, match="unknown planner profile 'papers'"):
        apply_overrides(RunConfig(), ["planner.profile=papers"])
    with pytest.raises(ValueError, match="unknown planner extension.*'nudge'"):
        apply_overrides(RunConfig(), ["planner.add=nudge"])
    with pytest.raises(ValueError, match="both added and dropped: nudges"):
        apply_overrides(RunConfig(), ["planner.add=nudges", "planner.drop=nudges"])
    assert switched_off(PROFILES["extended"]) == {}


def test_the_paper_distance_is_the_circles_alone():
    # Side by side and offset by half a length: the circles miss the corners, so the paper's
    # g exceeds ours (which never overestimates the boxes' gap); in line both are the gap.
    ego, other = np.array([[0.0, 0.0]]), np.array([[[2.9, 2.3]]])
    args = (np.array([0.0]), 2.0, 0.9, other, np.array([[0.0]]), np.array([2.0]), np.array([0.9]))
    g_paper, _ = three_circle_distance(ego, *args, boxes=False)
    g_ours, _ = three_circle_distance(ego, *args)
    assert g_paper[0, 0] == pytest.approx(math.hypot(0.7, 2.3) - 1.8)  # nearest circles
    assert g_ours[0, 0] == pytest.approx(0.5)  # the boxes' true gap
    assert g_ours[0, 0] < g_paper[0, 0]
    line = (np.array([0.0]), 2.0, 0.9, np.array([[[6.5, 0.0]]]), np.array([[0.0]]),
            np.array([2.0]), np.array([0.9]))  # fmt: skip
    assert three_circle_distance(ego, *line, boxes=False)[0][0, 0] == pytest.approx(2.5)


def test_the_paper_profile_drives_a_closed_loop_run():
    """The paper's method in SUMO: it plans every step with its four intentions only."""
    cfg = apply_overrides(
        RunConfig(scenario=get_scenario("coop-sparse", 1)),
        ["planner.profile=paper", "planner.predictor=cv", "sim.time_limit=25",
         "sim.fcd_output=false"],
    )  # fmt: skip
    sim = Simulation(cfg, make_planner(cfg))
    sim.run_captured()
    assert sim.outcome in ("success", "timeout", "collision"), sim.referee.detail
    names = {n for _, rec in sim.recorder.plan_records for n in rec.names}
    assert names <= {"target-12m-faster", "source", "accelerate", "decelerate", "brake"}
    assert {"target-12m-faster", "source", "accelerate", "decelerate"} <= names


def _paper_planner(*sets: str):
    from nnmpc.nnmpc import NNMPCPlanner

    return NNMPCPlanner(_params("planner.profile=paper", *sets))


def _road():
    from tests.test_nnmpc import _road as road

    return road()


def _inp(ego, agents=(), command=None):
    from nnmpc.interface import PlannerInput

    road = _road()
    return PlannerInput(0.0, ego, tuple(agents), road, 0.05, ego_command=command)


def _agent(vid, x, y, v, psi=0.0):
    from tests.test_nnmpc import _agent as agent

    return agent(vid, x, y, v, psi)


def test_the_paper_terminal_point_lies_on_the_target_lanes_boundary():
    """The half-plane of slope delta_max through (xi, eta) = (-setback, w_lane / 2), capped
    there: a car centred there has its front eps_0 or more behind the dead end."""
    from nnmpc.safety import terminal_feasible

    planner = _paper_planner()
    p, road = planner.params, _road()
    # where the line crosses the source lane's centre
    line = terminal_line(road, planner.params, planner.vehicle)
    assert line == pytest.approx(p.terminal_setback + 1.6 / planner.vehicle.delta_max)
    dead_end, slope = road.dead_end, planner.vehicle.delta_max

    def ok(xi, eta):
        return bool(terminal_feasible(np.array([[180.0 + xi, eta]]), dead_end, 0.0, 1.0, slope,
                                      line, 1.6)[0])  # fmt: skip

    assert ok(-p.terminal_setback - 0.01, 1.6) and not ok(-p.terminal_setback + 0.5, 1.5)
    assert ok(30.0, 1.6) and not ok(30.0, 1.5)  # capped after it: anywhere in the target lane
    assert ok(-line - 0.01, 0.0) and not ok(-line + 0.01, 0.0)
    # the extended profile's line through the source lane's centre, 6.5 m before the dead end
    assert terminal_line(road, NNMPCParams(), BicycleParams()) == 6.5


def test_the_paper_lane_change_ends_by_the_dead_end():
    """One spiral, 12 m ahead while there is room; nearer the dead end (at 180 m) it ends
    there, never nearer than the minimum look-ahead."""
    for x, look in ((150.0, 12.0), (172.0, 8.0), (176.0, PAPER_MIN_LOOKAHEAD)):
        planner = _paper_planner("planner.predictor=cv")
        cands = planner.candidates(_inp(_agent("ego", x, 0.0, 2.0)))
        target = next(c for c in cands if c.intention == "target")
        assert target.name == "target-12m-faster"
        # its spiral's length s_f (in the warm start): at least the look-ahead, at most a
        # little more than the chord to the target lane's centre there
        assert look <= planner.maker.warm["target-12m"][2] <= 1.15 * math.hypot(look, 3.2)


def test_algorithm_1_hands_over_to_lane_keeping_in_the_target_lane():
    planner = _paper_planner()
    far = planner.plan(_inp(_agent("ego", 150.0, 0.0, 3.0), [_agent("broken", 182, 0.0, 0)]))
    assert far.intention != "lane-keeping"
    leader = _agent("bg1", 200.0, 3.2, 2.0)
    out = planner.plan(_inp(_agent("ego", 190.0, 3.2 - PAPER_HANDOVER + 0.05, 3.0), [leader]))
    assert out.intention == "lane-keeping"
    assert np.abs(out.waypoints[:, 1] - 3.2).max() < 1e-9  # along the target lane's centre
    # it follows the leader at a time gap: the plan's end stays behind the leader's rear
    t_end = len(out.waypoints) * out.waypoint_dt
    assert out.waypoints[-1, 0] + 2.0 < 200.0 - 2.0 + 2.0 * t_end
    # the loop has ended: back beyond eps_min it still keeps the lane
    assert planner.plan(_inp(_agent("ego", 191.0, 2.0, 3.0), [leader])).intention == (
        "lane-keeping"
    )
    # the extended profile never hands over
    from nnmpc.nnmpc import NNMPCPlanner

    assert NNMPCPlanner().plan(_inp(_agent("ego", 190.0, 3.2, 3.0), [leader])).intention != (
        "lane-keeping"
    )


def test_the_paper_profile_is_the_papers_machinery_and_paper_algorithm_is_ours():
    from nnmpc.tracking import TrackerParams

    def machinery(*sets: str) -> tuple:
        cfg = apply_overrides(RunConfig(scenario=get_scenario("agg-dense")), list(sets))
        p = nnmpc_params(cfg)
        return (tracker_params(cfg) == TrackerParams.paper(), predictor_model(cfg),
                p.max_agents, p.rollout_rate_limits, p.paired_prediction, p.discount,
                p.rate_from_applied)  # fmt: skip

    ours = (False, "compact", 12, True, True, 0.9, True)
    assert machinery() == ours
    assert machinery("planner.profile=paper") == (True, "paper-size", 3, False, False, 1.0, False)
    assert machinery("planner.profile=paper-algorithm") == ours
    algorithm = _params("planner.profile=paper-algorithm")
    assert dataclasses.replace(algorithm, **switched_off(())) == _params("planner.profile=paper")
    # one piece of our machinery at a time over the paper's, and the explicit keys over both
    assert machinery("planner.profile=paper", "planner.add=preview_tracker")[:2] == (
        False, "paper-size")  # fmt: skip
    assert machinery("planner.profile=paper", "planner.add=compact_network")[:2] == (
        True, "compact")  # fmt: skip
    assert machinery("planner.profile=paper", "planner.tracker=preview",
                     "planner.model=compact", "planner.max_vehicles=5")[:3] == (
        False, "compact", 5)  # fmt: skip
    assert machinery("planner.tracker=one-step", "planner.model=paper-size")[:2] == (
        True, "paper-size")  # fmt: skip


def test_the_papers_rate_terms_start_between_planned_controls():
    from nnmpc.evaluation import control_cost

    controls = np.array([[[1.0, 0.1], [1.0, 0.1], [0.0, 0.1]]])
    applied = np.array([-1.0, 0.0])
    ours, paper = NNMPCParams(discount=1.0), NNMPCParams(discount=1.0, rate_from_applied=False)
    effort = 1000 * 2 + 3000 * 3 * 0.01  # lambda_a a^2 + lambda_delta delta^2
    rates_between = 1000 * 1.0  # a: 1 -> 0
    first = 1000 * 4.0 + 3000 * 0.01  # a: -1 -> 1, delta: 0 -> 0.1
    assert control_cost(controls, applied, paper)[0] == pytest.approx(effort + rates_between)
    assert control_cost(controls, applied, ours)[0] == pytest.approx(effort + rates_between + first)


def test_rollouts_without_rate_limits_reach_each_control_within_its_step():
    from nnmpc.vehicle import BicycleParams

    veh, command = BicycleParams(), np.array([-3.0, 0.3])
    ego = _agent("ego", 150.0, 0.0, 3.0)
    limited = _paper_planner("planner.add=actuator_rollouts").candidates(_inp(ego, command=command))
    free = _paper_planner().candidates(_inp(ego, command=command))  # Eq. (3)-(7)'s Euler step
    acc = next(c for c in free if c.name == "accelerate").controls
    assert acc[0, 0] == pytest.approx(PAPER_ACCEL) and acc[0, 1] == 0.0  # at once
    lim = next(c for c in limited if c.name == "accelerate").controls
    assert abs(lim[0, 0] - command[0]) <= veh.jerk_max * 0.3 + 1e-9 < 4.0


def test_the_options_set_n_veh_eps0_and_the_paper_control():
    from nnmpc.tracking import TrackerParams

    p = _params("planner.profile=paper", "planner.eps0=0.7", "planner.max_vehicles=3")
    assert p.eps_lng == p.eps_lat == 0.7 and p.max_agents == 3
    ext = _params("planner.eps0=0.7")
    assert ext.eps_lng == 0.7 and ext.eps_lat == NNMPCParams().eps_lat  # lateral_buffer on
    cfg = apply_overrides(
        RunConfig(scenario=get_scenario("agg-dense")), ["planner.tracker=one-step"]
    )
    sim = Simulation(cfg, make_planner(cfg))
    assert sim.tracker.params == TrackerParams.paper()
    for bad in ("planner.eps0=-1", "planner.max_vehicles=-2", "planner.tracker=pid"):
        with pytest.raises(ValueError, match=bad.split("=")[0]):
            apply_overrides(RunConfig(), [bad])


def test_make_ablation_adds_every_extension():
    from pathlib import Path

    text = Path(__file__).parents[1].joinpath("Makefile").read_text()
    block = text.split("ABLATION_STEPS :=", 1)[1].split("\n\n", 1)[0]
    block = block.split("ABLATION_BATCH", 1)[0].replace("\\", " ")
    assert sorted(block.split()) == sorted(EXTENSIONS)


def test_lane_keeping_follows_a_moving_leader_at_its_time_gap_without_a_sawtooth():
    from nnmpc.keep_lane import KeepLaneParams, lane_keeping_plan

    p = KeepLaneParams(headway=1.0)
    leader = _agent("bg1", 200.0, 3.2, 3.0)
    for gap in (5.0, 5.4, 5.5, 6.0):  # centre gaps around the 1 s time gap at 3 m/s
        ego = _agent("ego", 200.0 - 4.0 - gap, 3.2, 3.0)
        out = lane_keeping_plan(_inp(ego, [leader]), p, _road().target_line)
        v = out.waypoints[:, 2]
        assert np.diff(v).min() > -0.1, v  # no sawtooth (-0.4 m/s a step: braking at 4 m/s^2)
        assert v.min() > 2.0  # it slows towards the leader's speed, never to a stop
    # without a time gap (the keep-lane planner) a standing leader is a stop point
    out = lane_keeping_plan(_inp(_agent("ego", 190.0, 3.2, 3.0), [_agent("bg1", 200.0, 3.2, 0.0)]),
                            KeepLaneParams(), _road().target_line)  # fmt: skip
    assert out.waypoints[-1, 2] == 0.0 and out.waypoints[-1, 0] <= 200.0 - 2.0 - 2.0 - 2.0


def test_the_hand_over_brakes_as_the_actuators_can_and_as_an_emergency_when_late():
    """Handed over accelerating towards a slower leader: the ramp of the acceleration down at
    the jerk limit runs ramp_overrun farther than braking at once, so the profile brakes
    sooner; with no comfortable stop left it asks for the emergency brake ("brake")."""
    from nnmpc.keep_lane import KeepLaneParams, lane_keeping_plan, ramp_overrun

    # a = 2 -> -2 at 2 m/s^3 from 4.6 m/s: 5.33 m in the 2 s ramp, dv = 4 m/s after it, 4 m more
    assert ramp_overrun(2.0, 4.6, 2.0, 2.0) == pytest.approx(64 / 12 + 4 * 0.3 + 4.0)
    assert ramp_overrun(-2.0, 4.6, 2.0, 2.0) == 0.0 and ramp_overrun(0.0, 0.0, 2.0, 2.0) > 0
    leader = _agent("bg1", 200.0, 3.2, 2.1)
    ego = _agent("ego", 200.0 - 4.0 - 8.0, 3.2, 4.6)  # 8 m bumper to bumper, closing at 2.5 m/s
    plain, jerk = KeepLaneParams(headway=1.0), KeepLaneParams(headway=1.0, jerk=2.0)
    coasting = lane_keeping_plan(_inp(ego, [leader], np.array([0.0, 0.0])), jerk,
                                 _road().target_line)  # fmt: skip
    assert coasting.intention == "source"  # room for a comfortable stop
    late = lane_keeping_plan(_inp(ego, [leader], np.array([2.0, 0.0])), jerk, _road().target_line)
    calm = lane_keeping_plan(_inp(ego, [leader], np.array([2.0, 0.0])), plain, _road().target_line)
    assert late.intention == "brake" and calm.intention == "source"
    assert (late.waypoints[:, 2] <= calm.waypoints[:, 2] + 1e-9).all()  # never faster


def test_n_veh_always_keeps_the_car_at_the_dead_end():
    planner = _paper_planner("planner.max_vehicles=3")
    queue = [_agent(f"bg{k}", 172.0 + 2.5 * k, 3.2, 2.0) for k in range(4)]
    broken = _agent("broken", 182.0, 0.0, 0.0)
    ego = _agent("ego", 172.0, 0.0, 0.0)
    kept = [a.agent_id for a in planner._agents(_inp(ego, [*queue, broken]))]
    assert len(kept) == 3 and "broken" in kept and kept[:2] == ["bg0", "bg1"]
