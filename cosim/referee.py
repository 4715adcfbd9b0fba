"""The run's outcome, from true geometry after every step: collision, success, timeout, error.

- **collision**: the ego's box (its true pose, ``BicycleParams`` length x width) overlaps
  another vehicle's (SUMO's pose, centre and heading); the striker is the ego when the other is
  ahead of it (the other's centre in front of the ego's along its heading), else the other.
  Leaving the road (``cosim.ego``) is a collision with ``ROAD_EDGE_ID``.
- **success**: the ego is in the target lane with its centre at or past the goal's arc length,
  having entered the target lane before its centre passed the broken car's front
  (``closure_s``).  Reaching the goal after passing the broken car in another lane (SUMO's
  driver on a wider road can take the other side) is a **timeout** with that ``detail``.
- **timeout**: ``sim.time_limit`` reached, or SUMO's own driver took the ego off its route's end.
- **error**: the ego left the SUMO simulation otherwise.
"""

from __future__ import annotations

import math

import numpy as np

from cosim.traffic import TrafficState
from nnmpc.geometry import box_corners, boxes_overlap, norm2
from nnmpc.vehicle import BicycleParams
from sumo_scenarios import EGO_ID

GOAL_TOLERANCE = 0.0  # [m] the ego's centre must reach the goal's arc length
ROAD_EDGE_ID = "road-edge"  # the party of a collision with the edge of the road


class Referee:
    """Watches each new state; ``outcome`` is None while the run goes on."""

    def __init__(self, vehicle: BicycleParams, time_limit: float, target: int) -> None:
        self.vehicle = vehicle
        self.time_limit = time_limit
        self.target = target
        self.goal_s = math.nan  # [m] along the target lane (set when the road is known)
        self.closure_s = math.inf  # [m] the broken car's front along the target lane
        self.merged = False  # the ego has been in the target lane before passing closure_s
        self.outcome: str | None = None
        self.detail = ""
        self.completion_time: float | None = None
        self.collided_with: list[str] = []
        self.collisions: list[dict] = []

    def check(
        self, st: TrafficState, z_true: np.ndarray, off_road: bool, sumo_drove_off: bool
    ) -> None:
        """Judge ``st`` with the ego truly at ``z_true``; ``off_road``: it left the road;
        ``sumo_drove_off``: SUMO's driver (driving the ego) took it to its route's end."""
        if EGO_ID not in st.ids:
            if sumo_drove_off:
                # SUMO's own driver chose lanes that never led to the goal (passing a closed
                # lane on the other side, say): a result of the experiment, not a failure
                self.outcome = "timeout"
                self.detail = "SUMO's driver took the ego to the end of its route, not to the goal"
            else:
                self.outcome, self.detail = "error", "the ego left the SUMO simulation"
            return
        self._collisions(st, z_true)
        if off_road and ROAD_EDGE_ID not in self.collided_with:
            self.collided_with.append(ROAD_EDGE_ID)
            self.collisions.append({"t": st.t, "other": ROAD_EDGE_ID, "striker": EGO_ID})
        if self.collided_with:
            self.outcome = "collision"
            return
        i = st.index(EGO_ID)
        if st.lane[i] == self.target:
            s = st.s[i, self.target]
            self.merged = self.merged or s <= self.closure_s
            if s >= self.goal_s - GOAL_TOLERANCE:
                if self.merged:
                    self.outcome = "success"
                    self.completion_time = st.t
                else:
                    self.outcome = "timeout"
                    self.detail = (
                        "the ego reached the goal without merging: it passed the broken car "
                        "outside the target lane"
                    )
                return
        if st.t >= self.time_limit - 1e-9:
            self.outcome = "timeout"

    def _collisions(self, st: TrafficState, z_true: np.ndarray) -> None:
        i = st.index(EGO_ID)
        # Two boxes can touch only if their circumscribed circles do: most ticks end here.
        radius = math.hypot(self.vehicle.length, self.vehicle.width) / 2.0
        reach = radius + np.hypot(st.length, st.width) / 2.0
        near = norm2(st.xy - z_true[:2]) <= reach
        near[i] = False
        others = np.flatnonzero(near)
        if not len(others):
            return
        ego_box = box_corners(*z_true[:3], self.vehicle.length, self.vehicle.width)[0]
        boxes = box_corners(
            st.xy[others, 0], st.xy[others, 1], st.psi[others], st.length[others], st.width[others]
        )
        heading = np.array([math.cos(z_true[2]), math.sin(z_true[2])])
        for k in others[boxes_overlap(ego_box, boxes)]:
            ahead = (st.xy[k] - z_true[:2]) @ heading > 0
            self.collisions.append(
                {"t": st.t, "other": st.ids[k], "striker": EGO_ID if ahead else st.ids[k]}
            )
            if st.ids[k] not in self.collided_with:
                self.collided_with.append(st.ids[k])
