"""Discrete meta-actions for a learning agent (``cosim.env``, ``action_type="discrete"``),
executed by our trackers, in the manner of HighwayEnv's ``DiscreteMetaAction``.

The agent picks one of ``META_ACTIONS`` per decision:

- ``idle``: keep the lane and the speed chosen so far;
- ``target_lane`` / ``source_lane``: drive in that lane from now on;
- ``faster`` / ``slower``: the reference speed up / down by ``SPEED_STEP`` (within
  [0, ``SPEED_MAX``]).

:class:`MetaActionPlanner` turns the choice into a lane-keeping plan along the chosen lane at the
reference speed, re-planned at 10 Hz as every planner is: it follows a leader in that lane and
stops before the dead end in the source lane (``nnmpc.keep_lane``), and the trackers (PID +
lateral MPC) drive it, changing lanes by steering towards the other lane's centre.  A choice
takes effect with the next plan, at most 0.1 s later.
"""

from __future__ import annotations

import math

from nnmpc.interface import Planner, PlannerInput, PlannerOutput
from nnmpc.keep_lane import KeepLaneParams, lane_keeping_plan

META_ACTIONS = ("idle", "target_lane", "source_lane", "faster", "slower")
SPEED_STEP = 1.0  # [m/s] per faster / slower
SPEED_MAX = 15.0  # [m/s] the reference speed's upper bound


class MetaActionPlanner(Planner):
    """Lane keeping in the lane the agent chose, at the speed it chose (module docstring)."""

    name = "meta-action"

    def __init__(self, v_ref: float) -> None:
        super().__init__()
        self.v_start = v_ref
        self.reset()

    def reset(self) -> None:
        super().reset()
        self.lane = "source"
        self.v_ref = self.v_start

    def select(self, action: int) -> None:
        """Apply meta-action ``META_ACTIONS[action]``."""
        name = META_ACTIONS[action]
        if name.endswith("_lane"):
            self.lane = name.removesuffix("_lane")
        elif name == "faster":
            self.v_ref = min(SPEED_MAX, self.v_ref + SPEED_STEP)
        elif name == "slower":
            self.v_ref = max(0.0, self.v_ref - SPEED_STEP)

    def _plan(self, inp: PlannerInput) -> PlannerOutput:
        road = inp.road
        if self.lane == "target":
            line, stop = road.target_line, math.inf
        else:
            line, stop = road.source_line, road.dead_end_s
        # a reference of 0 stands: keep-lane's profile needs a positive one
        out = lane_keeping_plan(inp, KeepLaneParams(v_ref=max(self.v_ref, 1e-3)), line, stop)
        return PlannerOutput(out.waypoints, out.waypoint_dt, f"{self.lane}@{self.v_ref:g}")
