"""The literature baselines (``game-tree``, ``probabilistic``): their lane picture, collision
check, belief, classifier and decisions on staged scenes, then closed loop in real SUMO, on a
brought network, in a batch, through the API, repeatable."""

import json
from pathlib import Path

import numpy as np
import pytest

import cosim
from cosim.planners import make_planner
from cosim.runner import run_to_dir
from cosim.simulation import Simulation
from nnmpc.interface import AgentEstimate, PlannerInput
from nnmpc.literature.game_tree import GameTreeParams, GameTreePlanner
from nnmpc.literature.probabilistic import ProbabilisticParams, ProbabilisticPlanner, p_yield
from nnmpc.literature.scene import Model, WorldParams, scene_of, step_world, world_of
from sumo_scenarios import ScenarioSpec
from tests.helpers import config, straight_road

DATA = Path(__file__).parent / "data" / "nets"

LANE_W = 3.2
HIST_DT = 0.05
DEAD_END_X = 60.0
EGO_X = 45.0


def _agent(vid: str, x_now: float, y: float, v_now: float, accel: float, seconds: float = 3.0):
    """A car along +x at ``x_now`` with speed ``v_now`` that changed at ``accel`` for 3 s."""
    t = np.arange(-seconds, 1e-9, HIST_DT)
    v = np.maximum(v_now + accel * t, 0.0)
    x = x_now - np.concatenate([np.cumsum((v[::-1])[:-1] * HIST_DT)[::-1], [0.0]])
    return AgentEstimate(
        vid, x_now, y, 0.0, v_now, history=np.column_stack([x, np.full_like(x, y)])
    )


def _input(*others: AgentEstimate, ego_y: float = 0.6, ego_v: float = 1.0, t: float = 3.0):
    ego = _agent("ego", EGO_X, ego_y, ego_v, 0.0)
    broken = AgentEstimate("broken", DEAD_END_X + 2.0, 0.0, 0.0, 0.0, history=np.tile(
        [DEAD_END_X + 2.0, 0.0], (60, 1)))  # fmt: skip
    return PlannerInput(
        t, ego, (*others, broken), straight_road(dead_end=DEAD_END_X, goal=120.0), HIST_DT
    )


def test_the_lane_picture_names_the_gap_and_the_source_lane_obstacle():
    inp = _input(
        _agent("lead", EGO_X + 6.0, LANE_W, 3.0, 0.0),
        _agent("j", EGO_X - 3.0, LANE_W, 3.0, 0.0),
        _agent("k", EGO_X - 12.0, LANE_W, 3.0, 0.0),
    )
    scene = scene_of(inp, WorldParams())
    assert (scene.j.agent_id, scene.l.agent_id, scene.k.agent_id) == ("j", "lead", "k")
    assert scene.obstacle.s == 0.0  # the broken car's rear, the dead end
    ahead = scene_of(_input(_agent("src", EGO_X + 8.0, 0.0, 1.0, 0.0)), WorldParams())
    assert ahead.obstacle.agent_id == "src" and ahead.j is None
    assert scene.s == pytest.approx(EGO_X - DEAD_END_X) and scene.d_t == pytest.approx(LANE_W)
    assert scene.d_signal + scene.width / 2 < scene.boundary and not scene.committed


def test_merging_into_a_car_beside_the_ego_is_a_collision_and_an_empty_lane_a_merge():
    model = Model(WorldParams(), 5.0, -5.0, 3.0, 2.0)
    busy = scene_of(_input(_agent("j", EGO_X - 1.0, LANE_W, 1.0, 0.0)), model.world)
    free = scene_of(_input(), model.world)
    for scene, crashed in ((busy, True), (free, False)):
        w = world_of(scene)
        total = 0.0
        for _ in range(20):  # 5 s of lane change at the ego's speed
            w, c = step_world(w, scene, np.array([0.0]), np.array([scene.d_t]),
                              np.array([False]), 0.25, model)  # fmt: skip
            total += float(c[0])
        assert bool(w.crashed[0]) is crashed and bool(w.merged[0]) is not crashed
        assert (total > model.world.w_collision / 2) is crashed


def test_the_game_tree_learns_a_type_and_merges_before_a_yielding_driver_only():
    coop, agg = GameTreePlanner(), GameTreePlanner()
    for k in range(10):  # the ego signals; one driver brakes, one speeds up
        braking = _agent("j", EGO_X - 4.0, LANE_W, 1.5, -1.0)
        speeding = _agent("j", EGO_X - 4.0, LANE_W, 4.0, 0.8)
        for planner, car in ((coop, braking), (agg, speeding)):
            inp = _input(car, t=3.0 + 0.3 * k)
            planner.observe(inp, scene_of(inp, planner.params.world))
    assert agg.belief["j"] < 0.2 < 0.8 < coop.belief["j"]
    # its front 3 m behind the ego's rear: merge before the one braking, not the one speeding
    out_c = coop.plan(_input(_agent("j", EGO_X - 7.0, LANE_W, 1.5, -1.0), t=6.5))
    out_a = agg.plan(_input(_agent("j", EGO_X - 7.0, LANE_W, 4.0, 0.8), t=6.5))
    assert out_c.intention == "target" and out_a.intention != "target", (
        out_c.diagnostics, out_a.diagnostics,
    )  # fmt: skip
    assert out_c.diagnostics["interacting"] == "j" and out_c.waypoints.shape[1] == 3
    # the target lane empty: merge at once
    assert GameTreePlanner().plan(_input()).intention == "target"


def test_the_probabilistic_planner_waits_for_a_driver_it_reads_as_not_yielding():
    planner = ProbabilisticPlanner()
    slowing = _agent("j", EGO_X - 7.0, LANE_W, 1.5, -1.0)
    speeding = _agent("j", EGO_X - 7.0, LANE_W, 4.0, 0.8)
    p_slow = planner.yield_probability(_input(slowing), scene_of(_input(slowing), WorldParams()))
    p_fast = planner.yield_probability(_input(speeding), scene_of(_input(speeding), WorldParams()))
    assert p_slow > 0.8 and p_fast < 0.1
    assert planner.plan(_input(slowing)).intention == "target"
    out = planner.plan(_input(speeding))
    assert out.intention == "signal" and out.diagnostics["p_yield"] == pytest.approx(p_fast)
    assert p_yield(-0.5, -0.5, 0.5) == pytest.approx(0.5)


@pytest.mark.parametrize(
    "make",
    [
        lambda: GameTreeParams(prior=1.5),
        lambda: GameTreeParams(depth=0),
        lambda: GameTreeParams(accels=()),
        lambda: ProbabilisticParams(sigma=0.0),
        lambda: ProbabilisticParams(starts=(-1.0,)),
        lambda: WorldParams(idm_T=-1.0),
        lambda: WorldParams(lat_omega=float("nan")),
    ],
)
def test_bad_parameters_are_refused(make):
    with pytest.raises(ValueError, match="Params"):
        make()


@pytest.mark.parametrize("planner", ["game-tree", "probabilistic"])
@pytest.mark.parametrize("preset", ["coop-sparse", "agg-dense"])  # Table I runs all four
def test_each_preset_runs_to_an_outcome_with_the_methods_diagnostics(planner, preset):
    cfg = config(preset, seed=1, planner={"name": planner}, sim={"time_limit": 60.0})
    with Simulation(cfg, make_planner(cfg)) as sim:
        sim.run()
    assert sim.outcome in ("success", "timeout", "collision"), sim.referee.detail
    if preset == "coop-sparse":
        assert sim.outcome == "success", sim.referee.detail
    log = sim.recorder.ego_log()
    assert "diag_interacting" in log.columns
    assert set(log.loc[log["replanned"], "intention"]) <= {
        "source", "signal", "target", "target-lane",
    }  # fmt: skip


def _strip(summary: dict) -> dict:
    return {k: v for k, v in summary.items() if k != "wall_time_s" and "step_ms" not in k}


@pytest.mark.parametrize("planner", ["game-tree", "probabilistic"])
def test_the_same_seed_gives_the_same_run(tmp_path, planner):
    cfg = config("agg-dense", seed=5, planner={"name": planner}, sim={"time_limit": 20.0})
    assert _strip(run_to_dir(cfg, tmp_path / "a")) == _strip(run_to_dir(cfg, tmp_path / "b"))


def test_both_merge_on_a_brought_network_through_the_api(tmp_path):
    for planner in ("game-tree", "probabilistic"):
        spec = ScenarioSpec(
            name="ramp", net_file=str(DATA / "ramp_merge_2lane.net.xml"),
            closed_lane_id="merging_0", closure_pos=190.0,
        )  # fmt: skip
        res = cosim.run(spec, planner=planner, seed=1, out=tmp_path / planner)
        assert res.outcome == "success", res.summary["detail"]
        assert not res.summary["collided_with"]
        summary = json.loads((tmp_path / planner / "summary.json").read_text())
        assert summary["config"]["planner"]["name"] == planner


@pytest.mark.parametrize(
    "planner, setting, needle",
    [
        ("game-tree", "vehicle.a_max=-1", "a_max"),
        ("probabilistic", "planner.v_ref=0", "v_ref"),
        ("game-tree", "vehicle.jerk_max=nan", "jerk_max"),
    ],
)
def test_bad_input_for_a_literature_planner_is_one_line_exit_2(tmp_path, planner, setting, needle):
    import contextlib
    import io

    from cosim.cli import main

    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(["run", "--scenario", "agg-dense", "--planner", planner, "--set", setting,
                     "--out", str(tmp_path / "run")])  # fmt: skip
    lines = err.getvalue().strip().splitlines()
    assert code == 2 and len(lines) == 1 and needle in lines[0], err.getvalue()
    assert not (tmp_path / "run").exists()
