"""Kinematic bicycle model of the ego (paper §II-C, SPEC §4).

State z = [x, y, psi, v] (centre [m], heading [rad, CCW from +x], speed [m/s]); input
u = [a, delta] (acceleration [m/s^2], front steering angle [rad]).  Continuous dynamics

    x' = v cos(psi + beta),   y' = v sin(psi + beta),   psi' = (v / l_r) sin(beta),   v' = a,
    beta = atan(l_r / (l_f + l_r) * tan(delta)),

discretised with explicit Euler over ``dt``.  The speed is kept non-negative (the model has no
reverse gear); a car that would roll backwards stops instead.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class BicycleParams:
    """Geometry and actuator bounds of the ego (SPEC §4)."""

    l_f: float = 1.4  # [m] centre to front axle (wheelbase 2.8 m, a mid-size car)
    l_r: float = 1.4  # [m] centre to rear axle
    length: float = 4.0  # [m]
    width: float = 1.8  # [m]
    delta_max: float = 0.5  # [rad]
    a_min: float = -5.0  # [m/s^2] service brake
    a_max: float = 3.0  # [m/s^2]
    a_emergency: float = -9.0  # [m/s^2]

    def __post_init__(self) -> None:
        for name in ("l_f", "l_r", "length", "width", "delta_max", "a_max"):
            if not getattr(self, name) > 0:
                raise ValueError(f"BicycleParams.{name} must be > 0, got {getattr(self, name)!r}")
        if not self.a_emergency <= self.a_min < 0:
            raise ValueError(
                "BicycleParams needs a_emergency <= a_min < 0, "
                f"got {self.a_emergency}, {self.a_min}"
            )


def bicycle_step(z: np.ndarray, u: np.ndarray, dt: float, params: BicycleParams) -> np.ndarray:
    """One Euler step of the kinematic bicycle.

    ``z`` (..., 4) states, ``u`` (..., 2) inputs (broadcast together), ``dt`` [s] -> (..., 4).
    Inputs are used as given; clip them with :func:`clip_input` first if they may be out of bounds.
    """
    z = np.asarray(z, dtype=float)
    u = np.asarray(u, dtype=float)
    x, y, psi, v = np.moveaxis(z, -1, 0)
    a, delta = np.moveaxis(u, -1, 0)
    beta = np.arctan(params.l_r / (params.l_f + params.l_r) * np.tan(delta))
    x_next = x + dt * v * np.cos(psi + beta)
    y_next = y + dt * v * np.sin(psi + beta)
    psi_next = psi + dt * v / params.l_r * np.sin(beta)
    v_next = np.maximum(v + dt * a, 0.0)
    return np.stack(np.broadcast_arrays(x_next, y_next, psi_next, v_next), axis=-1)


def clip_input(u: np.ndarray, params: BicycleParams, emergency: bool = False) -> np.ndarray:
    """Inputs (..., 2) clipped to the bounds (the emergency brake admitted when asked)."""
    u = np.array(u, dtype=float)
    a_lo = params.a_emergency if emergency else params.a_min
    u[..., 0] = np.clip(u[..., 0], a_lo, params.a_max)
    u[..., 1] = np.clip(u[..., 1], -params.delta_max, params.delta_max)
    return u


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
