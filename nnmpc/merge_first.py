"""``merge_first``: near the dead end a lane change wins, and the ego waits for one farther back.

Within ``merge_room`` of the dead end (the ego's centre along the source lane):

- a feasible lane change that ends its horizon at least ``MERGE_PROGRESS`` nearer the target
  lane's centre than the ego is now wins over any candidate that is no lane change; once the
  ego's centre is across, any feasible lane change does (``merge_candidate``);
- with none, the ego waits at the waiting point, ``wait_setback`` behind the stop profile's
  point: the candidate of least cost among those that can still stand there after their first
  step (``wait_candidate``).
"""

from __future__ import annotations

import numpy as np

from nnmpc.evaluation import SLACK_TOLERANCE, Candidate, Evaluation
from nnmpc.interface import PlannerInput
from nnmpc.params import NNMPCParams

# [m] a lane change taken by ``merge_first`` must end its horizon at least this much nearer the
# target lane's centre than the ego is now (at standstill "hold" and "keep" do not move); and
# commitment does not hold a candidate ending farther than this beyond the best one
MERGE_PROGRESS = 0.2
# [m/s^2] the ego plans to brake for the waiting point no harder than this, so that braking at
# ``decel`` with the jerk's build-up still stands there
WAIT_DECEL = 1.0


def least_cost(cost: np.ndarray, feasible: np.ndarray) -> int | None:
    """Index of the feasible entry of least ``cost`` (C,), or None when none is feasible."""
    if not feasible.any():
        return None
    return int(np.argmin(np.where(feasible, cost, np.inf)))


def merges_first(inp: PlannerInput, p: NNMPCParams) -> bool:
    """Whether ``merge_first`` acts this step: on, and the ego's centre within ``merge_room`` of
    the dead end along the source lane."""
    if not p.merge_first:
        return False
    s = float(inp.road.source_line.project(inp.ego.xy[None])[0][0])
    return inp.road.dead_end_s - s <= p.merge_room


def target_offsets(inp: PlannerInput, cands: list[Candidate]) -> tuple[np.ndarray, bool]:
    """(|offset| [m] of each candidate's horizon end from the target lane's centre (C,), whether
    the ego's centre is not across yet)."""
    tgt = inp.road.target_line
    d_now = abs(float(tgt.project(inp.ego.xy[None])[1][0]))
    if not cands:
        return np.zeros(0), d_now > inp.road.lane_width / 2
    ends = np.ascontiguousarray(np.stack([c.states[-1, :2] for c in cands]))
    return np.abs(tgt.project(ends)[1]), d_now > inp.road.lane_width / 2


def merge_candidate(inp: PlannerInput, cands: list[Candidate], ev: Evaluation) -> int | None:
    """The feasible lane change of least cost; before the ego's centre is across, only one
    ending the horizon ``MERGE_PROGRESS`` nearer the target lane's centre than the ego is."""
    d_end, merging = target_offsets(inp, cands)
    ok = ev.feasible & np.array([c.intention == "target" for c in cands])
    if merging:
        d_now = abs(float(inp.road.target_line.project(inp.ego.xy[None])[1][0]))
        ok &= d_end <= d_now - MERGE_PROGRESS
    return least_cost(ev.cost, ok)


def wait_candidate(
    inp: PlannerInput, cands: list[Candidate], ev: Evaluation, stand_s: float
) -> int | None:
    """No lane change taken: the feasible candidate of least cost that can still stand at the
    waiting point ``stand_s`` [m along the source lane], or no farther than the decelerate
    candidate stands once past it; None when there is none.  After its first step (the next
    plan starts there) a candidate can stand at s_1 + v_1^2 / (2 WAIT_DECEL), the arc length
    along the source lane [m] plus the braking distance: so the ego approaches at speed, and
    brakes for the waiting point only when it must."""
    first = np.ascontiguousarray(np.stack([c.states[1, :2] for c in cands]))
    v_first = np.array([c.states[1, 3] for c in cands])
    stand = inp.road.source_line.project(first)[0] + v_first**2 / (2 * WAIT_DECEL)
    names = [c.name for c in cands]
    limit = stand_s
    if "decelerate" in names:
        limit = max(limit, float(stand[names.index("decelerate")]))
    ok = ev.feasible & (stand <= limit + SLACK_TOLERANCE)
    ok &= np.array([c.intention != "target" for c in cands])
    return least_cost(ev.cost, ok)
