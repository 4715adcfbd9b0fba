"""What a learning agent observes of the lane change (``cosim.env``), raw or normalised.

From what the ego's sensors and filters estimate (``sensors.truth``: true states), in the road
frame (s along the source lane, 0 at the dead end; d across it, positive towards the target
lane), a (8 + 6 K,) vector (K = ``n_vehicles``):

- the ego block ``EGO_FEATURES`` = (s [m], d [m], heading relative to the lane [rad], speed
  [m/s], applied a [m/s^2], applied delta [rad], distance to the goal along the road [m],
  lateral offset of the target lane's centre from the ego [m]);
- the K nearest perceived vehicles, nearest first, each ``VEHICLE_FEATURES`` = (present 0/1,
  ds [m], dd [m] relative to the ego, speed [m/s], heading relative to the lane [rad], length
  [m]); absent rows are zeros.  The broken car that closes the lane is one of them once it is
  within the sensors' range.

Raw bounds: |s|, distance to the goal <= 10 km, |d| <= 100 m, headings in [-pi, pi], speeds in
[0, 100] m/s, the applied inputs in the action's bounds, ds and dd within the sensor range,
length <= 50 m; values beyond are clipped.  Normalised (``normalize=True``, HighwayEnv's
convention): every feature divided by its ``SCALES`` entry and clipped to [-1, 1].
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces

from nnmpc.geometry import wrap_angle
from nnmpc.vehicle import BicycleParams

EGO_FEATURES = ("s", "d", "heading", "speed", "accel", "steer", "to_goal", "to_target")
VEHICLE_FEATURES = ("present", "ds", "dd", "speed", "heading", "length")
# Bounds of the raw observation: road-frame distances [m], speed [m/s], vehicle length [m].
FAR, WIDE, FAST, LONG = 1e4, 100.0, 100.0, 50.0
# The normalised observation divides each feature by these (then clips to [-1, 1]): what a
# forced merge spans, so that the values an agent meets use most of the range.
EGO_SCALES = {"s": 100.0, "d": 8.0, "heading": math.pi / 2, "speed": 20.0, "to_goal": 100.0,
              "to_target": 8.0}  # fmt: skip
VEHICLE_SCALES = {"present": 1.0, "dd": 8.0, "speed": 20.0, "heading": math.pi / 2,
                  "length": 20.0}  # fmt: skip


class Observer:
    """The observation of a running ``cosim.simulation.Simulation`` (module docstring)."""

    def __init__(
        self, n_vehicles: int, vehicle: BicycleParams, sensor_range: float, normalize: bool
    ) -> None:
        self.n_vehicles = n_vehicles
        self.normalize = normalize
        v, reach = vehicle, sensor_range
        ego_lo = (-FAR, -WIDE, -math.pi, 0.0, v.a_emergency, -v.delta_max, -FAR, -WIDE)
        ego_hi = (FAR, WIDE, math.pi, FAST, v.a_max, v.delta_max, FAR, WIDE)
        veh_lo = (0.0, -reach, -reach, 0.0, -math.pi, 0.0)
        veh_hi = (1.0, reach, reach, FAST, math.pi, LONG)
        self.low = np.array(ego_lo + veh_lo * n_vehicles, dtype=np.float32)
        self.high = np.array(ego_hi + veh_hi * n_vehicles, dtype=np.float32)
        scales = {**EGO_SCALES, "accel": max(-v.a_emergency, v.a_max), "steer": v.delta_max}
        per_vehicle = {**VEHICLE_SCALES, "ds": reach}
        self.scale = np.array(
            [scales[f] for f in EGO_FEATURES]
            + [per_vehicle[f] for f in VEHICLE_FEATURES] * n_vehicles
        )
        ones = np.ones(len(self.low), dtype=np.float32)
        self.space = (
            spaces.Box(-ones, ones, dtype=np.float32)
            if normalize
            else spaces.Box(self.low, self.high, dtype=np.float32)
        )
        self.goal_s = 0.0
        self.target_d = 0.0
        self.ego_s = 0.0  # the ego's unclipped s [m] at the last observation
        self.to_target = 0.0  # [m] its lateral offset from the target lane's centre then

    def start(self, ctx) -> None:
        """Per episode, on road ``ctx`` (a ``RoadContext``): the goal's s and the target
        lane's d, constant over it."""
        self.goal_s = float(ctx.road_frame(ctx.goal[None])[0][0])
        self.target_d = ctx.target_offset()

    def observe(self, sim) -> np.ndarray:
        """The observation of simulation ``sim`` now (its perception's estimates), float32."""
        ids, poses = sim.perception.current_tracks(sim.t) if self.n_vehicles else ([], None)
        lengths = sim.perception.track_lengths(ids) if ids else []
        return self.features(sim.context, sim.perception.ego_estimate, sim.u, poses, lengths)

    def features(
        self, ctx, ego: np.ndarray, u: np.ndarray, poses: np.ndarray | None, lengths: list
    ) -> np.ndarray:
        """The observation (module docstring), float32, on road ``ctx`` of the ego's (x, y,
        psi, v) ``ego`` (4,) applying ``u`` = (a, delta) (2,), and the perceived vehicles'
        (x, y, psi, v) ``poses`` (n, 4) of ``lengths`` (n,) [m]; sets :attr:`ego_s`."""
        x, y, psi, v = ego
        s, d, rel = road_frame(ctx, np.array([[x, y]]), np.array([psi]))[0]
        self.ego_s = float(s)
        self.to_target = float(self.target_d - d)
        head = [s, d, rel, max(v, 0.0), u[0], u[1], self.goal_s - s, self.target_d - d]
        rows = np.zeros((self.n_vehicles, len(VEHICLE_FEATURES)))
        if self.n_vehicles and poses is not None and len(poses):
            xy = poses[:, :2]
            near = np.argsort(np.hypot(xy[:, 0] - x, xy[:, 1] - y), kind="stable")
            near = near[: self.n_vehicles]
            frame = road_frame(ctx, xy[near], poses[near, 2])
            n = len(near)
            rows[:n, 0] = 1.0
            rows[:n, 1] = frame[:, 0] - s
            rows[:n, 2] = frame[:, 1] - d
            rows[:n, 3] = poses[near, 3]
            rows[:n, 4] = frame[:, 2]
            rows[:n, 5] = np.asarray(lengths, dtype=float)[near]
        obs = np.clip(np.concatenate([head, rows.ravel()]), self.low, self.high)
        if self.normalize:
            obs = np.clip(obs / self.scale, -1.0, 1.0)
        return obs.astype(np.float32)


def road_frame(ctx, xy: np.ndarray, psi: np.ndarray) -> np.ndarray:
    """(n, 3): s [m] (0 at the dead end), d [m] (+ towards the target lane) and the heading
    relative to the source lane's direction there [rad] of points ``xy`` (n, 2) heading ``psi``
    (n,) on road ``ctx`` (a ``RoadContext``)."""
    s, d = ctx.road_frame(xy)
    s_abs, _ = ctx.source_line.project(xy)
    rel = wrap_angle(psi - ctx.source_line.heading_at(s_abs))
    return np.column_stack([s, d, ctx.side * rel])  # headings as seen with d to the target
