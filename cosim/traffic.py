"""The road as lane centre lines, and the true state of every vehicle at one instant.

Lane membership is geometric, from true poses: vehicle ``i`` is in lane ``k`` when its centre's
lateral offset from lane ``k``'s centre line satisfies |d_ik| < w_lane / 2 (and it lies within the
lane's length); -1 otherwise.  SUMO's own lane assignment is not used for this, because a vehicle
that we move with ``moveToXY`` may be mapped to either lane near a boundary.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nnmpc.geometry import Polyline


@dataclass(frozen=True)
class RoadGeometry:
    """Lane centre lines (right to left) built from SUMO's lane shapes, and the lane width."""

    lanes: tuple[Polyline, ...]
    lane_width: float  # [m]

    def frenet(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(s, d) of points (n, 2) on every lane -> two (n, n_lanes) arrays."""
        sd = [lane.project(xy) for lane in self.lanes]
        return np.stack([a for a, _ in sd], axis=1), np.stack([b for _, b in sd], axis=1)

    def lane_index(self, s: np.ndarray, d: np.ndarray) -> np.ndarray:
        """Lane of each point from its Frenet coordinates (n, n_lanes) -> (n,), -1 off-lane."""
        lengths = np.array([lane.length for lane in self.lanes])
        inside = (np.abs(d) < self.lane_width / 2.0) & (s >= -1.0) & (s <= lengths + 1.0)
        best = np.argmin(np.where(inside, np.abs(d), np.inf), axis=1)
        return np.where(inside.any(axis=1), best, -1)


@dataclass(frozen=True)
class TrafficState:
    """True state of all vehicles in the simulation at time ``t`` (arrays of length n).

    ``xy``: centres (n, 2) [m]; ``psi`` [rad]; ``v`` [m/s]; ``length``, ``width`` [m];
    ``s``, ``d``: Frenet coordinates on every lane (n, n_lanes); ``lane``: geometric lane (n,).
    """

    t: float
    ids: tuple[str, ...]
    xy: np.ndarray
    psi: np.ndarray
    v: np.ndarray
    length: np.ndarray
    width: np.ndarray
    s: np.ndarray
    d: np.ndarray
    lane: np.ndarray

    def index(self, vehicle_id: str) -> int:
        return self.ids.index(vehicle_id)

    @classmethod
    def build(cls, t: float, ids, xy, psi, v, length, width, road: RoadGeometry) -> TrafficState:
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        s, d = road.frenet(xy) if len(xy) else (np.zeros((0, len(road.lanes))),) * 2
        lane = road.lane_index(s, d) if len(xy) else np.zeros(0, dtype=int)
        return cls(
            t, tuple(ids), xy, np.asarray(psi, float), np.asarray(v, float),
            np.asarray(length, float), np.asarray(width, float), s, d, lane,
        )  # fmt: skip
