"""Outcome, comfort and ride metrics of one run (the paper's Table I columns, and SI figures).

**The paper's comfort columns.** The paper gives its commands normalised: "a throttle and angular
acceleration are in the range of [0, 1], and a brake is in the range of [-1, 0]", and its text
quotes an "average jerk" of 0.14 and an "average steering rate" of 0.37.  Those two figures match
its *Thr./Brake Jerk Avg* (0.15-0.18) and *Ang. Jerk Avg* (0.36-0.43) columns, so a "jerk"
column is the time derivative of the command its name starts with, and "angular acceleration"
is the paper's word for the steering command (CARLA's normalised ``steer``).  We read the
columns so, per tracker tick of the run up to its end (goal, collision or time limit):

- pedal command a_n = a / a_max for a > 0, a / |a_min| for a < 0 (throttle in [0, 1], brake in
  [-1, 0]); steering command delta_n = delta / delta_max;
- *Brake Avg* = mean a_n over ticks with a < 0; *Thr. Avg* = mean a_n over ticks with a > 0;
  *Acc. Max* = max a_n (the largest throttle);
- pedal jerk j = d a_n / dt [1/s]; *Brake Jerk Avg* = mean j over j < 0, *Thr. Jerk Avg* = mean
  j over j > 0;
- *Ang. Acc. Avg / Max* = mean / max |delta_n|; *Ang. Jerk Avg / Max* = mean / max
  |d delta_n / dt| [1/s], the paper's "steering rate".

The paper's *Ang. Acc. Max* (2.5-4.7) exceeds the [0, 1] range it states, so that one column
cannot be matched by any reading that keeps the stated range; ours stays within [0, 1].  Every
column also exists in SI units (suffix ``_si``: m/s^2, m/s^3, rad, rad/s).  Means over an empty
set are 0.

**Ride figures** (SI, from the applied commands, one sample per tracker tick, see
:func:`ride_metrics`): steering-rate reversals per second, percentiles of |d delta/dt|, mean
and 95th percentile of |jerk| = |d a / dt|.
"""

from __future__ import annotations

import numpy as np

from nnmpc.vehicle import BicycleParams

REVERSAL_RATE_MIN = 0.01  # [rad/s] slower steering motions do not count as a direction


def _mean(x: np.ndarray) -> float:
    return float(np.mean(x)) if len(x) else 0.0


def _max(x: np.ndarray) -> float:
    return float(np.max(x)) if len(x) else 0.0


def _pct(x: np.ndarray, q: float) -> float:
    return float(np.percentile(x, q)) if len(x) else 0.0


def comfort_metrics(
    accel: np.ndarray, steer: np.ndarray, dt: float, vehicle: BicycleParams
) -> dict[str, float]:
    """The paper's comfort columns from per-tick commands ``accel`` (n,) [m/s^2] and ``steer``
    (n,) [rad], ``dt`` [s] apart (module docstring)."""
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
        out[f"brake_avg{suffix}"] = _mean(a[accel < 0])
        out[f"throttle_avg{suffix}"] = _mean(a[accel > 0])
        out[f"accel_max{suffix}"] = _max(a[accel > 0])
        out[f"brake_jerk_avg{suffix}"] = _mean(jerk[jerk < 0])
        out[f"throttle_jerk_avg{suffix}"] = _mean(jerk[jerk > 0])
        out[f"ang_acc_avg{suffix}"] = _mean(np.abs(d))
        out[f"ang_acc_max{suffix}"] = _max(np.abs(d))
        out[f"ang_jerk_avg{suffix}"] = _mean(rate)
        out[f"ang_jerk_max{suffix}"] = _max(rate)
    return out


def ride_metrics(t: np.ndarray, steer: np.ndarray, accel: np.ndarray) -> dict[str, float]:
    """How smooth the ride is, from the applied commands at tick times ``t`` (n,) [s].

    ``steer`` (n,) [rad] and ``accel`` (n,) [m/s^2].  With r = d delta / dt and j = d a / dt
    (finite differences between ticks):

    - ``steer_reversals_per_s``: sign changes of r between consecutive ticks where
      |r| > 0.01 rad/s, divided by the run's duration;
    - ``steer_rate_p99_rad_s``, ``steer_rate_max_rad_s``: 99th percentile and maximum of |r|;
    - ``jerk_mean_m_s3``, ``jerk_p95_m_s3``: mean and 95th percentile of |j|.
    """
    t = np.asarray(t, dtype=float)
    steer = np.asarray(steer, dtype=float)
    accel = np.asarray(accel, dtype=float)
    if len(t) < 2:
        rate = jerk = np.zeros(0)
        duration = 0.0
    else:
        dt = np.diff(t)
        rate = np.diff(steer) / dt
        jerk = np.diff(accel) / dt
        duration = float(t[-1] - t[0])
    moving = rate[np.abs(rate) > REVERSAL_RATE_MIN]
    reversals = int(np.count_nonzero(np.diff(np.sign(moving)) != 0))
    return {
        "steer_reversals_per_s": reversals / duration if duration > 0 else 0.0,
        "steer_rate_p99_rad_s": _pct(np.abs(rate), 99),
        "steer_rate_max_rad_s": _max(np.abs(rate)),
        "jerk_mean_m_s3": _mean(np.abs(jerk)),
        "jerk_p95_m_s3": _pct(np.abs(jerk), 95),
    }


def time_to_merge(t: np.ndarray, in_target: np.ndarray) -> float | None:
    """First time after which the ego's centre stays in the target lane to the end, or None."""
    in_target = np.asarray(in_target, dtype=bool)
    if len(in_target) == 0 or not in_target[-1]:
        return None
    outside = np.flatnonzero(~in_target)
    k = 0 if len(outside) == 0 else outside[-1] + 1
    return float(t[k])
