"""Outcome and comfort metrics of one run (SPEC §10, the paper's Table I columns).

Normalised acceleration: a_n = a / a_max for a > 0 and a / |a_min| for a < 0, so throttle is in
[0, 1] and brake in [-1, 0].  Normalised steering: delta_n = delta / delta_max.  Over the steps of
the run up to its end (goal, collision or time limit), with dt the step:

- brake avg = mean of a_n over steps with a < 0; throttle avg = mean of a_n over a > 0;
- acceleration max = max |a_n|;
- jerk j = d a_n / dt; brake jerk avg = mean of j over j < 0, throttle jerk avg = mean over j > 0;
- steering rate r = |d delta_n / dt|, avg and max; steering jerk |d^2 delta_n / dt^2|, avg and max.

Every column also exists in SI units (suffix ``_si``: m/s^2, m/s^3, rad/s, rad/s^2).  Means over
an empty set are 0.
"""

from __future__ import annotations

import numpy as np

from nnmpc.vehicle import BicycleParams


def _mean(x: np.ndarray) -> float:
    return float(np.mean(x)) if len(x) else 0.0


def _max(x: np.ndarray) -> float:
    return float(np.max(x)) if len(x) else 0.0


def comfort_metrics(
    accel: np.ndarray, steer: np.ndarray, dt: float, vehicle: BicycleParams
) -> dict[str, float]:
    """Comfort columns from per-step commands ``accel`` (n,) [m/s^2] and ``steer`` (n,) [rad]."""
    accel = np.asarray(accel, dtype=float)
    steer = np.asarray(steer, dtype=float)
    out: dict[str, float] = {}
    scales = {
        "": (
            np.where(accel > 0, accel / vehicle.a_max, accel / abs(vehicle.a_min)),
            steer / vehicle.delta_max,
        ),
        "_si": (accel, steer),
    }
    for suffix, (a, d) in scales.items():
        jerk = np.diff(a) / dt
        rate = np.abs(np.diff(d)) / dt
        steer_jerk = np.abs(np.diff(d, n=2)) / dt**2
        out[f"brake_avg{suffix}"] = _mean(a[accel < 0])
        out[f"throttle_avg{suffix}"] = _mean(a[accel > 0])
        out[f"accel_max{suffix}"] = _max(np.abs(a))
        out[f"brake_jerk_avg{suffix}"] = _mean(jerk[jerk < 0])
        out[f"throttle_jerk_avg{suffix}"] = _mean(jerk[jerk > 0])
        out[f"steer_rate_avg{suffix}"] = _mean(rate)
        out[f"steer_rate_max{suffix}"] = _max(rate)
        out[f"steer_jerk_avg{suffix}"] = _mean(steer_jerk)
        out[f"steer_jerk_max{suffix}"] = _max(steer_jerk)
    return out


def time_to_merge(t: np.ndarray, in_target: np.ndarray) -> float | None:
    """First time after which the ego's centre stays in the target lane to the end, or None."""
    in_target = np.asarray(in_target, dtype=bool)
    if len(in_target) == 0 or not in_target[-1]:
        return None
    outside = np.flatnonzero(~in_target)
    k = 0 if len(outside) == 0 else outside[-1] + 1
    return float(t[k])
