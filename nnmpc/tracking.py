"""Trackers that turn waypoints into commands every simulation step (paper §II-B, SPEC §7).

Longitudinal: PID on speed,

    a = a_ff + k_p e + k_i int(e) dt + k_d e',   e = v_ref - v,
    a_ff = (v_ref(t + T) - v_ref(t)) / T,

with the reference speed ``v_ref`` interpolated from the waypoints and the integral clamped
against wind-up.  Lateral (until the CasADi MPC lands): pure pursuit on the waypoint path,

    delta = atan(2 (l_f + l_r) sin(alpha) / L_d),

``alpha`` the bearing of the look-ahead point (at distance ``L_d`` along the path) relative to the
heading.  Both return commands within the vehicle's bounds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nnmpc.geometry import wrap_angle
from nnmpc.interface import AgentEstimate, PlannerOutput
from nnmpc.vehicle import BicycleParams

STANDSTILL_SPEED = 0.05  # [m/s] below this reference the car is held
HOLD_DECEL = -1.0  # [m/s^2] brake that holds a standing car


@dataclass(frozen=True)
class TrackerParams:
    k_p: float = 1.5  # [1/s]
    k_i: float = 0.3  # [1/s^2]
    k_d: float = 0.0  # [-]
    integral_limit: float = 2.0  # [m/s] bound of the integral of the speed error
    lookahead_min: float = 3.0  # [m] pure-pursuit look-ahead distance, lower bound
    lookahead_time: float = 0.8  # [s] look-ahead grows with speed

    def __post_init__(self) -> None:
        for name in ("k_p", "k_i", "k_d", "integral_limit", "lookahead_min", "lookahead_time"):
            if getattr(self, name) < 0:
                raise ValueError(f"TrackerParams.{name} must be >= 0, got {getattr(self, name)!r}")


class WaypointTracker:
    """PID speed + pure-pursuit steering following the latest :class:`PlannerOutput`."""

    def __init__(self, vehicle: BicycleParams, params: TrackerParams | None = None) -> None:
        self.vehicle = vehicle
        self.params = params or TrackerParams()
        self._integral = 0.0
        self._prev_error: float | None = None

    def command(
        self, t: float, ego: AgentEstimate, plan: PlannerOutput, plan_t: float, dt: float
    ) -> tuple[float, float]:
        """``(a, delta)`` for the step ``[t, t + dt]`` from the plan made at ``plan_t``."""
        wp = np.asarray(plan.waypoints, dtype=float)
        if len(wp) == 0:
            return self.vehicle.a_min, 0.0
        times = plan_t + plan.waypoint_dt * np.arange(1, len(wp) + 1)
        v_now = float(np.interp(t + dt, times, wp[:, 2], left=wp[0, 2]))
        v_next = float(np.interp(t + dt + plan.waypoint_dt, times, wp[:, 2], left=wp[0, 2]))
        a = self._speed_command(v_now, v_next, plan.waypoint_dt, ego.v, dt)
        delta = self._steer_command(ego, wp[:, :2])
        return a, delta

    def _speed_command(
        self, v_ref: float, v_ref_next: float, horizon: float, v: float, dt: float
    ) -> float:
        p = self.params
        err = v_ref - v
        self._integral = float(
            np.clip(self._integral + err * dt, -p.integral_limit, p.integral_limit)
        )
        deriv = 0.0 if self._prev_error is None else (err - self._prev_error) / dt
        self._prev_error = err
        a_ff = (v_ref_next - v_ref) / horizon
        a = a_ff + p.k_p * err + p.k_i * self._integral + p.k_d * deriv
        if v_ref < STANDSTILL_SPEED and v < 0.5:
            self._integral = 0.0
            a = min(a, HOLD_DECEL)  # hold the car when it is told to stand
        return float(np.clip(a, self.vehicle.a_min, self.vehicle.a_max))

    def _steer_command(self, ego: AgentEstimate, path: np.ndarray) -> float:
        p = self.params
        lookahead = max(p.lookahead_min, p.lookahead_time * ego.v)
        pts = np.vstack([ego.xy, path])
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        cum = np.r_[0.0, np.cumsum(seg)]
        if cum[-1] < 1e-3:
            return 0.0
        if cum[-1] < lookahead:  # extend the path along its last direction
            last = (
                pts[-1] - pts[-2]
                if seg[-1] > 1e-6
                else np.array([np.cos(ego.psi), np.sin(ego.psi)])
            )
            target = pts[-1] + last / max(np.linalg.norm(last), 1e-9) * (lookahead - cum[-1])
        else:
            k = int(np.searchsorted(cum, lookahead) - 1)
            frac = (lookahead - cum[k]) / max(seg[k], 1e-9)
            target = pts[k] + frac * (pts[k + 1] - pts[k])
        rel = target - ego.xy
        alpha = float(wrap_angle(np.arctan2(rel[1], rel[0]) - ego.psi))
        wheelbase = self.vehicle.l_f + self.vehicle.l_r
        delta = np.arctan2(2.0 * wheelbase * np.sin(alpha), max(np.linalg.norm(rel), 1e-3))
        return float(np.clip(delta, -self.vehicle.delta_max, self.vehicle.delta_max))
