"""Trackers that turn waypoints into commands every simulation step (paper §II-B).

Longitudinal: PID on speed with a feed-forward of the reference's slope,

    a = a_ff + k_p e + k_i int(e) dt + k_d e',   e = v_ref(t + dt) - v,
    a_ff = (v_ref(t + dt + T) - v_ref(t + dt)) / T,

``v_ref`` interpolated from the waypoints (spacing T), the integral clamped against wind-up.

Lateral: a one-input MPC (the paper's Eq. 1).  The steering delta, held over the preview
``T_p``, propagates the bicycle in ``M`` Euler steps from the estimated state to (x~, y~, psi~);
with (x_r, y_r, psi_r) the waypoint path at t + T_p,

    delta = argmin (x_r - x~)^2 + (y_r - y~)^2 + lambda_psi (psi_r - psi~)^2
                   + lambda_rate (delta - delta_ff)^2,   |delta| <= delta_max,

with delta_ff the plan's own steering at this instant (its control sequence, interpolated
linearly between the middles of its steps), or the steering applied now when the plan has no
controls.  The regularisation towards the plan keeps the wheel on the plan's smooth steering
profile and leaves the feedback only the tracking error: a reference point sliding along the
piecewise-linear waypoints alone makes the wheel twitch at every vertex and at every new
estimate.  It also keeps the choice unique when the car stands.  The NLP is built once with
CasADi and solved per step with parameters and a warm start.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from nnmpc.geometry import wrap_angle
from nnmpc.interface import AgentEstimate, PlannerOutput
from nnmpc.spiral import quiet_sqp_options
from nnmpc.vehicle import BicycleParams

STANDSTILL_SPEED = 0.05  # [m/s] below this reference the car is held
HOLD_DECEL = 0.0  # [m/s^2] at most this when told to stand (a standing car cannot brake)


@dataclass(frozen=True)
class TrackerParams:
    k_p: float = 1.5  # [1/s]
    k_i: float = 0.3  # [1/s^2]
    k_d: float = 0.0  # [-]
    integral_limit: float = 2.0  # [m/s] bound of the integral of the speed error
    preview: float = 0.6  # [s] T_p of the lateral MPC
    preview_min_distance: float = 2.0  # [m] the preview point is at least this far ahead
    substeps: int = 4  # M Euler steps over the preview
    lambda_psi: float = 2.0  # [m^2/rad^2]
    lambda_rate: float = 0.05  # [m^2/rad^2]

    def __post_init__(self) -> None:
        for name in (
            "k_p",
            "k_i",
            "k_d",
            "integral_limit",
            "lambda_psi",
            "lambda_rate",
            "preview_min_distance",
        ):
            if getattr(self, name) < 0:
                raise ValueError(f"TrackerParams.{name} must be >= 0, got {getattr(self, name)!r}")
        if not self.preview > 0 or self.substeps < 1:
            raise ValueError("TrackerParams.preview must be > 0 and substeps >= 1")


class LateralMPC:
    """The lateral MPC of the module docstring, built once."""

    def __init__(self, vehicle: BicycleParams, params: TrackerParams) -> None:
        self.vehicle = vehicle
        self.params = params
        delta = ca.SX.sym("delta")
        par = ca.SX.sym("par", 9)  # x, y, psi, v, x_r, y_r, psi_r, delta_prev, T_p
        x, y, psi, v = par[0], par[1], par[2], par[3]
        h = par[8] / params.substeps
        beta = ca.atan(vehicle.l_r / (vehicle.l_f + vehicle.l_r) * ca.tan(delta))
        for _ in range(params.substeps):
            x = x + h * v * ca.cos(psi + beta)
            y = y + h * v * ca.sin(psi + beta)
            psi = psi + h * v / vehicle.l_r * ca.sin(beta)
        cost = (
            (par[4] - x) ** 2
            + (par[5] - y) ** 2
            + params.lambda_psi * (par[6] - psi) ** 2
            + params.lambda_rate * (delta - par[7]) ** 2
        )
        opts = quiet_sqp_options(30)
        # The steering bound as a constraint g = delta, not as bounds on x: CasADi 3.8's qrqp
        # corrupts the heap on a one-variable problem without constraints (seen here, and the
        # corruption then aborted libsumo).
        nlp = {"x": delta, "p": par, "f": cost, "g": delta}
        self._solver = ca.nlpsol("lateral_mpc", "sqpmethod", nlp, opts)

    def solve(
        self,
        state: np.ndarray,
        ref: np.ndarray,
        delta_prev: float,
        preview: float,
        delta_ff: float | None = None,
    ) -> float:
        """Steering [rad] for ``state`` (x, y, psi, v) towards ``ref`` (x_r, y_r, psi_r);
        regularised towards ``delta_ff`` (default: ``delta_prev``, the steering applied now)."""
        anchor = delta_prev if delta_ff is None else delta_ff
        ref = np.asarray(ref, dtype=float).copy()
        ref[2] = state[2] + wrap_angle(ref[2] - state[2])  # heading error without a 2 pi jump
        dmax = self.vehicle.delta_max
        res = self._solver(
            x0=np.clip(delta_prev, -dmax, dmax),
            p=np.r_[state, ref, anchor, preview],
            lbg=-dmax,
            ubg=dmax,
        )
        delta = float(res["x"])
        if not np.isfinite(delta):
            return float(np.clip(delta_prev, -dmax, dmax))
        return float(np.clip(delta, -dmax, dmax))


class WaypointTracker:
    """PID speed + lateral MPC following the latest :class:`PlannerOutput`."""

    def __init__(self, vehicle: BicycleParams, params: TrackerParams | None = None) -> None:
        self.vehicle = vehicle
        self.params = params or TrackerParams()
        self.lateral = LateralMPC(vehicle, self.params)
        self._integral = 0.0
        self._prev_error: float | None = None
        self._delta_prev = 0.0

    def command(
        self,
        t: float,
        ego: AgentEstimate,
        plan: PlannerOutput,
        plan_t: float,
        dt: float,
        applied: np.ndarray | None = None,
    ) -> tuple[float, float]:
        """``(a, delta)`` for the step ``[t, t + dt]`` from the plan made at ``plan_t``.

        ``applied``: the (a, delta) the actuators apply now, when they lag the commands; the
        lateral MPC's rate term is taken against the applied steering."""
        if applied is not None:
            self._delta_prev = float(applied[1])
        wp = np.asarray(plan.waypoints, dtype=float)
        if len(wp) == 0:
            return self.vehicle.a_min, 0.0
        times = plan_t + plan.waypoint_dt * np.arange(1, len(wp) + 1)
        v_now = float(np.interp(t + dt, times, wp[:, 2], left=wp[0, 2]))
        v_next = float(np.interp(t + dt + plan.waypoint_dt, times, wp[:, 2], left=wp[0, 2]))
        a = self._speed_command(v_now, v_next, plan.waypoint_dt, ego.v, dt)
        delta = self._steer_command(ego, wp[:, :2], self._planned_steer(t, plan, plan_t))
        self._delta_prev = delta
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

    @staticmethod
    def _planned_steer(t: float, plan: PlannerOutput, plan_t: float) -> float | None:
        """The plan's steering at ``t`` [rad]: its controls (n, 2), each held over one step,
        interpolated between the steps' middles; None when the plan has no controls."""
        ctrl = np.asarray(plan.controls, dtype=float)
        if len(ctrl) == 0:
            return None
        mids = plan_t + plan.waypoint_dt * (np.arange(len(ctrl)) + 0.5)
        return float(np.interp(t, mids, ctrl[:, 1]))

    def _steer_command(
        self, ego: AgentEstimate, path: np.ndarray, delta_ff: float | None = None
    ) -> float:
        """Reference: the point of the waypoint path (ego position prepended) ``d`` ahead."""
        p = self.params
        d = max(p.preview_min_distance, p.preview * ego.v)
        pts = np.vstack([ego.xy, path])
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        cum = np.r_[0.0, np.cumsum(seg)]
        if cum[-1] < 0.2:  # the plan stands still: keep the wheel where it is
            return self._delta_prev
        if cum[-1] <= d:
            # A short (stopping) plan: extend it along its chord; its last segments are too
            # short to give a direction.
            direction = (pts[-1] - pts[0]) / max(np.linalg.norm(pts[-1] - pts[0]), 1e-9)
            target = pts[-1] + direction * (d - cum[-1])
        else:
            k = int(np.searchsorted(cum, d) - 1)
            direction = (pts[k + 1] - pts[k]) / max(seg[k], 1e-9)
            target = pts[k] + direction * (d - cum[k])
        psi_ref = float(np.arctan2(direction[1], direction[0]))
        preview = d / max(ego.v, 0.5)
        state = np.array([ego.x, ego.y, ego.psi, max(ego.v, 0.5)])
        return self.lateral.solve(
            state, np.r_[target, psi_ref], self._delta_prev, preview, delta_ff=delta_ff
        )
