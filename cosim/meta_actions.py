"""Discrete meta-actions for a learning agent (``cosim.env``, ``action_type="discrete"``),
executed by our trackers, in the manner of HighwayEnv's ``DiscreteMetaAction``.

The agent picks one of ``META_ACTIONS`` per decision:

- ``idle``: keep the lane and the speed chosen so far;
- ``target_lane`` / ``source_lane``: drive in that lane from now on;
- ``faster`` / ``slower``: the reference speed up / down by ``SPEED_STEP`` (within
  [0, ``SPEED_MAX``]);
- ``nudge``: along the source lane with the body ``NUDGE_DEPTH`` across the boundary: in the
  path of the target lane's drivers (zone A of ``cosim.cooperation``), so that the one behind
  yields, as a merging driver's opening move.

:class:`MetaActionPlanner` turns the choice into a lane-keeping plan along the chosen lane at the
reference speed, re-planned at 10 Hz as every planner is: it follows a leader in that lane (at
the NNMPC's hand-over time gap in the target lane) and stops ``PULL_OUT_GAP`` before what
stands ahead in the source lane (``nnmpc.keep_lane``), and the trackers (PID + lateral MPC)
drive it.  A change of lane or offset is a smooth blend from where the ego was when it was
chosen (``blend_onto``).  A choice takes effect with the next plan, at most 0.1 s later.

:class:`GapRule` is a hand-written policy over these actions (gap acceptance with a nudge):
the demonstrations ``training ppo --demos`` clones before PPO.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cosim.observation import EGO_FEATURES, VEHICLE_FEATURES
from nnmpc.geometry import Polyline
from nnmpc.interface import Planner, PlannerInput, PlannerOutput
from nnmpc.keep_lane import KeepLaneParams, lane_keeping_plan
from nnmpc.nnmpc import HANDOVER_HEADWAY

META_ACTIONS = ("idle", "target_lane", "source_lane", "faster", "slower", "nudge")
# [m] the nudge's depth across the lane boundary: zone A begins 0.3 m beyond a driver's half
# width from its lane's centre (0.4 m across for a 1.8 m car in a 3.2 m lane)
NUDGE_DEPTH = 0.6
SPEED_STEP = 1.0  # [m/s] per faster / slower
SPEED_MAX = 15.0  # [m/s] the reference speed's upper bound
# [m] bumper-to-bumper room kept to what stands ahead in the source lane: a car that stops
# closer than about a car length behind the broken car cannot steer out around it (full lock,
# 0.5 rad on a 2.8 m wheelbase, turns on a 5 m radius), and the agent could never leave.
PULL_OUT_GAP = 8.0
# A change of lane is planned as a smooth blend onto the chosen lane's centre over
# max(CHANGE_MIN, CHANGE_TIME v) metres: a step in the lateral reference would have the
# trackers steer at full lock (from standstill, into the far road edge).
CHANGE_TIME = 3.0  # [s]
CHANGE_MIN = 10.0  # [m]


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
        # the lane change under way: (s0, d0, length, d_end) of ``blend_onto`` on the lane
        self._change: tuple[float, float, float, float] | None = None

    def select(self, action: int) -> None:
        """Apply meta-action ``META_ACTIONS[action]``."""
        name = META_ACTIONS[action]
        lane = {"target_lane": "target", "source_lane": "source", "nudge": "boundary"}.get(name)
        if lane is not None and lane != self.lane:
            self.lane = lane
            self._change = None  # the next plan starts the change from where the ego is
        elif name == "faster":
            self.v_ref = min(SPEED_MAX, self.v_ref + SPEED_STEP)
        elif name == "slower":
            self.v_ref = max(0.0, self.v_ref - SPEED_STEP)

    def _plan(self, inp: PlannerInput) -> PlannerOutput:
        road = inp.road
        # a reference of 0 stands: keep-lane's profile needs a positive one
        v_ref = max(self.v_ref, 1e-3)
        if self.lane == "target":
            # a moving leader is followed at the NNMPC's hand-over time gap
            p = KeepLaneParams(v_ref=v_ref, headway=HANDOVER_HEADWAY)
            line, stop = road.target_line, math.inf
        else:
            line, stop = road.source_line, road.dead_end_s
            p = KeepLaneParams(v_ref=v_ref, stop_gap=PULL_OUT_GAP)
        out = lane_keeping_plan(inp, p, line, stop)
        if self._change is None:
            s0, d0 = line.project(inp.ego.xy[None])
            d_end = 0.0
            if self.lane == "boundary":
                d_end = road.side * (road.lane_width / 2 + NUDGE_DEPTH - inp.ego.width / 2)
            length = max(CHANGE_MIN, CHANGE_TIME * inp.ego.v)
            self._change = (float(s0[0]), float(d0[0]), length, d_end)
        wps = blend_onto(line, out.waypoints, *self._change)
        return PlannerOutput(wps, out.waypoint_dt, f"{self.lane}@{self.v_ref:g}")


def blend_onto(
    line: Polyline, waypoints: np.ndarray, s0: float, d0: float, length: float, d_end: float = 0.0
) -> np.ndarray:
    """``waypoints`` (n, 3: x [m], y [m], v [m/s]) on ``line`` moved sideways onto the lane
    change that left offset d0 [m] at arc length s0 [m] of ``line`` for offset ``d_end`` [m]:
    d(s) = d_end + (d0 - d_end) (1 - 3 u^2 + 2 u^3), u = clip((s - s0) / ``length``, 0, 1), so
    the path leaves the start along the road and runs at d_end from ``length`` metres on.
    Returns a new (n, 3) array."""
    s, _ = line.project(waypoints[:, :2])
    u = np.clip((s - s0) / length, 0.0, 1.0)
    d = d_end + (d0 - d_end) * (1.0 - u * u * (3.0 - 2.0 * u))
    psi = line.heading_at(s)
    out = waypoints.copy()
    out[:, 0] -= np.sin(psi) * d
    out[:, 1] += np.cos(psi) * d
    return out


@dataclass(frozen=True)
class GapRule:
    """A gap-acceptance rule over the meta-actions, from the raw observation alone
    (``cosim.observation``: it keeps no memory, so that a policy can learn it from
    demonstrations).  With x = the ego's d (towards the target lane) and, of the perceived
    vehicles in the target lane (|dd - to_target| < half a lane), the nearest ahead (its bumper
    gap g_f to the ego's front, speed v_f) and behind (g_r, v_r), the gap is accepted when

        g_f > front + T max(0, v - v_f)   and   g_r > rear + T max(0, v_r - v) + reaction v_r,

    a missing neighbour counting as accepted, and a neighbour behind that stands (below
    ``standing``, yielding) accepted once its front is behind the ego's centre.  The action is
    ``target_lane`` once the ego is past the nudge's offset or the gap is accepted; else
    ``nudge`` once it has begun to nudge (x > ``committed``) or when no target-lane vehicle lies
    beside it (from ``beside_rear`` + ``reaction`` v_i behind its rear to ``beside_front`` ahead
    of its front) below ``nudge_speed``; else ``idle``."""

    length: float = 4.0  # [m] the ego's
    width: float = 1.8  # [m] the ego's
    front: float = 2.0  # [m]
    rear: float = 0.2  # [m]
    time_gap: float = 2.0  # [s] T
    reaction: float = 0.5  # [s]
    beside_rear: float = 2.0  # [m]
    beside_front: float = 1.0  # [m]
    committed: float = 0.3  # [m]
    standing: float = 0.5  # [m/s] a neighbour behind slower than this yields
    nudge_speed: float = 6.0  # [m/s]

    def __call__(self, raw: np.ndarray) -> int:
        """The meta-action's index for the raw observation ``raw`` (8 + 6 K,)."""
        ego = dict(zip(EGO_FEATURES, raw[: len(EGO_FEATURES)], strict=True))
        rows = raw[len(EGO_FEATURES) :].reshape(-1, len(VEHICLE_FEATURES))
        x, v, to_target = ego["d"], ego["speed"], ego["to_target"]
        lane_width = abs(x + to_target)  # the target lane's centre from the source lane's
        nudged = lane_width / 2 + NUDGE_DEPTH - self.width / 2
        if x > nudged + self.committed:
            return META_ACTIONS.index("target_lane")
        half = self.length / 2
        ok, beside = True, False
        for present, ds, dd, v_i, _, length in rows:
            if not present or abs(dd - to_target) >= lane_width / 2:
                continue
            rear_i, front_i = ds - length / 2, ds + length / 2  # relative to the ego's centre
            if ds >= 0:
                ok &= rear_i - half > self.front + self.time_gap * max(0.0, v - v_i)
            elif v_i < self.standing:  # a driver that stands for the ego: clear of its front
                ok &= front_i < 0.0
            else:
                gap = -front_i - half
                ok &= gap > self.rear + self.time_gap * max(0.0, v_i - v) + self.reaction * v_i
            reach = half + self.beside_rear + self.reaction * v_i
            beside |= front_i > -reach and rear_i < half + self.beside_front
        if ok:
            return META_ACTIONS.index("target_lane")
        if x > self.committed or (not beside and v < self.nudge_speed):
            return META_ACTIONS.index("nudge")
        return META_ACTIONS.index("idle")
