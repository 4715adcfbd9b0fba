"""The baselines' decision rules on the NNMPC's candidates (``game-tree-rule``,
``probabilistic-rule``): staged decisions, then closed loop in real SUMO."""

import numpy as np
import pytest

from cosim.planners import make_planner
from cosim.simulation import Simulation
from nnmpc.baselines import (
    GameTreeRulePlanner,
    ProbabilisticRulePlanner,
    ResponsePredictor,
    p_yield,
    target_lane_followers,
)
from nnmpc.interface import AgentEstimate, PlannerInput
from tests.helpers import config, straight_road

LANE_W = 3.2
HIST_DT = 0.05
DEAD_END_X = 60.0


def _agent(vid: str, x0: float, y: float, v0: float, accel: float, seconds: float = 3.0):
    """A vehicle driving along +x whose speed changed at ``accel`` over the last ``seconds``."""
    t = np.arange(-seconds, 1e-9, HIST_DT)
    v = np.maximum(v0 + accel * (t + seconds), 0.0)
    x = x0 + np.concatenate([[0.0], np.cumsum(v[1:] * HIST_DT)])
    hist = np.column_stack([x, np.full_like(x, y)])
    return AgentEstimate(vid, float(x[-1]), y, 0.0, float(v[-1]), history=hist)


def _input(follower: AgentEstimate, ego_y: float = 0.9, ego_v: float = 1.0) -> PlannerInput:
    ego = _agent("ego", 38.0, ego_y, ego_v, 0.0)
    broken = AgentEstimate("broken", DEAD_END_X + 2.0, 0.0, 0.0, 0.0, history=np.tile(
        [DEAD_END_X + 2.0, 0.0], (60, 1)))  # fmt: skip
    return PlannerInput(
        3.0, ego, (follower, broken), straight_road(dead_end=DEAD_END_X, goal=120.0), HIST_DT
    )


def test_probabilistic_classifies_decelerating_followers_as_yielding():
    planner = ProbabilisticRulePlanner()
    ego_x = _input(_agent("f", 0, LANE_W, 3, 0)).ego.x
    slowing = _agent("f", ego_x - 30.0, LANE_W, 4.0, -1.0)  # 4 -> 1 m/s over 3 s
    speeding = _agent("f", ego_x - 30.0, LANE_W, 2.0, 0.8)  # 2 -> 4.4 m/s
    # Classified: yielding at or above the merge threshold, not yielding below the wait one.
    assert planner.yield_probability(_input(slowing), slowing) >= planner.prob.merge_above
    assert planner.yield_probability(_input(speeding), speeding) < planner.prob.wait_below
    # The Gaussian projection itself: its centre is a coin flip, far below it is certain.
    assert p_yield(-0.5, -0.5, 0.5) == pytest.approx(0.5)
    assert p_yield(-2.5, -0.5, 0.5) > 0.99 and p_yield(1.0, -0.5, 0.5) < 0.01


def _decide(planner, follower, ego_y=0.9):
    inp = _input(follower, ego_y=ego_y)
    followers = target_lane_followers(inp, list(inp.agents), 25.0)
    assert [a.agent_id for a in followers] == ["f"]  # the staged driver is the interacting one
    out = planner.plan(inp)
    return out.intention, out.diagnostics


def test_game_tree_waits_for_a_non_yielding_follower_and_merges_before_a_yielding_one():
    # The follower's front 3 m behind the ego's front, the ego edging at the boundary.
    ego_front = 38.0 + 3 * 1.0 + 2.0
    ahead_of = ego_front - 3.0 - 2.0  # follower centre
    agg, coop = GameTreeRulePlanner(), GameTreeRulePlanner()
    for k in range(12):  # a few seconds of observation: one keeps speeding, one brakes
        t_shift = 0.3 * k
        agg.update_beliefs(
            _input(_agent("f", ahead_of - 20 + t_shift, LANE_W, 2.0, 0.8)),
            [_agent("f", ahead_of - 20 + t_shift, LANE_W, 2.0, 0.8)],
        )
        coop.update_beliefs(
            _input(_agent("f", ahead_of - 12, LANE_W, 3.0, -1.0)),
            [_agent("f", ahead_of - 12, LANE_W, 3.0, -1.0)],
        )
        agg._last_update = coop._last_update = -np.inf  # one update per staged sample
    assert agg.belief["f"] < 0.1 < 0.9 < coop.belief["f"]
    # Front 5 m behind the ego's front at 4.4 m/s (it drove 9.6 m in the 3 s of history).
    fast = _agent("f", ego_front - 5.0 - 2.0 - 9.6, LANE_W, 2.0, 0.8)
    intention, diag = _decide(agg, fast)
    assert intention != "target" and diag["interacting"] == "f"
    slow = _agent("f", ahead_of - 9.0, LANE_W, 3.0, -0.9)  # braking hard, 0.3 m/s now
    intention, diag = _decide(coop, slow)
    assert intention == "target", diag
    assert diag["belief"] > 0.9


def test_the_yield_response_brakes_only_the_focus_vehicle():
    pred = ResponsePredictor(dt=0.3, decel=2.0)
    agents = np.cumsum(np.full((1, 2, 8, 2), [1.2, 0.0]), axis=2)  # both at 4 m/s
    pred.focus, pred.mode = 0, "yield"
    nxt = pred.predict_next(agents, agents[:, 0])
    step = nxt[0, :, 0] - agents[0, :, -1, 0]
    assert step[0] == pytest.approx(1.2 - 2.0 * 0.09) and step[1] == pytest.approx(1.2)


@pytest.mark.parametrize("planner", ["game-tree-rule", "probabilistic-rule"])
@pytest.mark.parametrize("preset", ["coop-dense", "agg-dense"])
def test_baselines_run_each_preset_to_an_outcome_without_collision(planner, preset):
    cfg = config(preset, seed=1, planner={"name": planner}, sim={"time_limit": 60.0})
    with Simulation(cfg, make_planner(cfg)) as sim:
        sim.run()
    assert sim.outcome in ("success", "timeout"), sim.referee.detail
    log = sim.recorder.ego_log()
    assert (
        "diag_interacting" in log.columns and log.loc[log["replanned"], "intention"].notna().all()
    )
