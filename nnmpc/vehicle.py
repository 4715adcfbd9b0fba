"""Kinematic bicycle model of the ego (paper §II-C).

State z = [x, y, psi, v] (centre [m], heading [rad, CCW from +x], speed [m/s]); input
u = [a, delta] (acceleration [m/s^2], front steering angle [rad]).  Continuous dynamics

    x' = v cos(psi + beta),   y' = v sin(psi + beta),   psi' = (v / l_r) sin(beta),   v' = a,
    beta = atan(l_r / (l_f + l_r) * tan(delta)),

discretised with explicit Euler over ``dt``.  The speed is kept non-negative (the model has no
reverse gear); a car that would roll backwards stops instead.

Actuators: the applied command follows the commanded one at bounded rates,

    |d a / dt| <= jerk_max  (jerk_emergency when braking for an emergency),
    |d delta / dt| <= steer_rate_max,   |d^2 delta / dt^2| <= steer_accel_max,

the slew limits of a comfort-limited powertrain and brake, and of an electric power steering
whose motor can only accelerate the rack so fast.  :func:`actuate` applies the first-order
(rate) limits, as planner rollouts do, so a planned trajectory is one the car can drive;
:class:`Actuators` is the car's own actuator, with the steering's second-order limit too: the
wheel approaches its command time-optimally, overshooting by at most A dt^2: with the error
e = delta_cmd - delta and A = steer_accel_max, the rate r = sign(e) min(steer_rate_max, r_b,
|e| / dt), where r_b solves r_b^2 / 2A + r_b dt / 2 = |e| (it can still stop in time, in
discrete steps), is reached from the present rate within |r - r_prev| <= A dt.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sumo_scenarios.keys import param


@dataclass(frozen=True)
class BicycleParams:
    """Geometry and actuator bounds of the ego."""

    l_f: float = param(1.4, "m", "centre to front axle (wheelbase 2.8 m, a mid-size car)")
    l_r: float = param(1.4, "m", "centre to rear axle")
    length: float = param(4.0, "m", "length of the ego")
    width: float = param(1.8, "m", "width of the ego")
    delta_max: float = param(0.5, "rad", "largest front steering angle, either way")
    a_min: float = param(
        -5.0, "m/s^2", "service brake: the lowest acceleration outside an emergency"
    )
    a_max: float = param(3.0, "m/s^2", "largest acceleration")
    a_emergency: float = param(
        -9.0, "m/s^2", "emergency brake: the lowest acceleration, admitted in an emergency only"
    )
    steer_rate_max: float = param(
        0.8, "rad/s", "road-wheel slew of the steering (about 690 deg/s at a 15:1 steering wheel)"
    )
    jerk_max: float = param(2.0, "m/s^3", "comfort limit of throttle and brake changes")
    jerk_emergency: float = param(15.0, "m/s^3", "brake build-up of an emergency stop")
    steer_accel_max: float = param(
        4.0, "rad/s^2", "how fast the steering motor changes the wheel's rate"
    )

    def __post_init__(self) -> None:
        for name in (
            "l_f", "l_r", "length", "width", "delta_max", "a_max",
            "steer_rate_max", "jerk_max", "jerk_emergency", "steer_accel_max",
        ):  # fmt: skip
            if not getattr(self, name) > 0:
                raise ValueError(f"BicycleParams.{name} must be > 0, got {getattr(self, name)!r}")
        if not self.a_emergency <= self.a_min < 0:
            raise ValueError(
                "BicycleParams needs a_emergency <= a_min < 0, "
                f"got {self.a_emergency}, {self.a_min}"
            )


def clamp(x, lo, hi):
    """``np.clip(x, lo, hi)`` (the same values) as two ufunc calls: in the planner's per-step
    loops np.clip's own overhead was most of the cost of clipping a few dozen numbers."""
    return np.minimum(np.maximum(x, lo), hi)


def clamp1(x: float, lo: float, hi: float) -> float:
    """``float(np.clip(x, lo, hi))`` for one number, without numpy: its call on a scalar costs
    some microseconds, several times a tick."""
    return float(min(max(x, lo), hi))


def bicycle_step(z: np.ndarray, u: np.ndarray, dt: float, params: BicycleParams) -> np.ndarray:
    """One Euler step of the kinematic bicycle.

    ``z`` (..., 4) states, ``u`` (..., 2) inputs (broadcast together), ``dt`` [s] -> (..., 4).
    Inputs are used as given; clip them with :func:`clip_input` first if they may be out of bounds.
    """
    z = np.asarray(z, dtype=float)
    u = np.asarray(u, dtype=float)
    single = z.ndim == 1 and u.ndim == 1  # one state: the same ufuncs, without the stacking
    x, y, psi, v = z if single else np.moveaxis(z, -1, 0)
    a, delta = u if single else np.moveaxis(u, -1, 0)
    beta = np.arctan(params.l_r / (params.l_f + params.l_r) * np.tan(delta))
    x_next = x + dt * v * np.cos(psi + beta)
    y_next = y + dt * v * np.sin(psi + beta)
    psi_next = psi + dt * v / params.l_r * np.sin(beta)
    v_next = np.maximum(v + dt * a, 0.0)
    if single:
        return np.array([x_next, y_next, psi_next, v_next])
    return np.stack(np.broadcast_arrays(x_next, y_next, psi_next, v_next), axis=-1)


def ramp_step(
    z: np.ndarray,
    u_from: np.ndarray,
    u_to: np.ndarray,
    dt: float,
    params: BicycleParams,
    tau: float | None = None,
) -> np.ndarray:
    """State (..., 4) ``tau`` [s] into a step of length ``dt`` whose input ramps linearly from
    ``u_from`` (at 0) to ``u_to`` (at dt): one Euler step over tau with the input's mean over
    [0, tau], u_from + (u_to - u_from) tau / (2 dt).  ``tau`` defaults to the whole step.

    This is how a plan's controls are driven (``nnmpc.interface.PlannerOutput``): each is
    reached at the end of its step, at the actuators' rates, instead of jumping at its start.
    """
    tau = dt if tau is None else tau
    u_from = np.asarray(u_from, dtype=float)
    u = u_from + (np.asarray(u_to, dtype=float) - u_from) * (tau / (2.0 * dt))
    return bicycle_step(z, u, tau, params)


def clip_input(u: np.ndarray, params: BicycleParams, emergency: bool = False) -> np.ndarray:
    """Inputs (..., 2) clipped to the bounds (the emergency brake admitted when asked)."""
    u = np.array(u, dtype=float)
    a_lo = params.a_emergency if emergency else params.a_min
    u[..., 0] = clamp(u[..., 0], a_lo, params.a_max)
    u[..., 1] = clamp(u[..., 1], -params.delta_max, params.delta_max)
    return u


def actuate(
    u_prev: np.ndarray,
    u_cmd: np.ndarray,
    dt: float,
    params: BicycleParams,
    emergency: bool = False,
) -> np.ndarray:
    """The applied input (..., 2) after ``dt`` [s]: ``u_cmd`` approached from ``u_prev`` at most
    at the actuators' slew rates (jerk_max, or jerk_emergency when ``emergency``; steer_rate_max).
    """
    u_prev = np.asarray(u_prev, dtype=float)
    step = np.array(
        [params.jerk_emergency if emergency else params.jerk_max, params.steer_rate_max]
    )
    return u_prev + clamp(np.asarray(u_cmd, dtype=float) - u_prev, -step * dt, step * dt)


def steer_servo_lead(rate: float, dt: float, params: BicycleParams) -> float:
    """How far [rad] a command must lead a steering ramp of ``rate`` [rad/s] for the servo of
    :class:`Actuators` to follow it: moving at rate r it needs the error r^2 / (2 A) + r dt / 2
    (A = steer_accel_max), the braking relation it solves for r; r is clipped to the servo's
    steer_rate_max."""
    r = clamp1(float(rate), -params.steer_rate_max, params.steer_rate_max)
    return r * (abs(r) / (2.0 * params.steer_accel_max) + 0.5 * dt)


class Actuators:
    """The ego's actuators (module docstring): state ``u`` = applied (a, delta) and the wheel's
    rate [rad/s]."""

    def __init__(self, params: BicycleParams, u0: np.ndarray | None = None) -> None:
        self.params = params
        self.u = np.zeros(2) if u0 is None else np.asarray(u0, dtype=float).copy()
        self.steer_rate = 0.0  # [rad/s]

    def apply(
        self, u_cmd: np.ndarray, dt: float, emergency: bool = False, standing: bool = False
    ) -> np.ndarray:
        """Advance by ``dt`` [s] towards the command ``u_cmd`` (2,); returns the applied input.

        ``standing``: the car stands; then a braking command applies no deceleration (the
        brake holds the car), so the applied acceleration is 0, and a later throttle command
        builds up from there instead of first releasing the brake of the stop."""
        p = self.params
        a = float(actuate(self.u, u_cmd, dt, p, emergency)[0])
        if standing and a < 0.0:
            a = 0.0
        err = float(u_cmd[1]) - self.u[1]
        half = 0.5 * p.steer_accel_max * dt  # discrete braking: r^2 / 2A + r dt / 2 <= |e|
        brake_rate = math.sqrt(half * half + 2.0 * p.steer_accel_max * abs(err)) - half
        reach = min(p.steer_rate_max, brake_rate, abs(err) / dt)
        rate = math.copysign(reach, err)
        step = p.steer_accel_max * dt
        self.steer_rate = clamp1(rate, self.steer_rate - step, self.steer_rate + step)
        self.u = np.array([a, self.u[1] + self.steer_rate * dt])
        return self.u.copy()


def steering_for_yaw_rate(yaw_rate: float, v: float, params: BicycleParams) -> float:
    """Steering angle [rad] whose steady state gives ``yaw_rate`` [rad/s] at speed ``v`` [m/s].

    Inverts psi' = v/l_r sin(beta) and beta(delta); used to log the steering of a vehicle that
    SUMO drives.  Returns 0 when the vehicle (nearly) stands.
    """
    if v < 0.1:
        return 0.0
    sin_beta = np.clip(yaw_rate * params.l_r / v, -0.99, 0.99)
    beta = np.arcsin(sin_beta)
    return float(np.arctan(np.tan(beta) * (params.l_f + params.l_r) / params.l_r))
