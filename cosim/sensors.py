"""Noisy sensors and the Kalman filters that clean them.

Noise: zero-mean Gaussian, in the measured vehicle's own frame (longitudinal along its heading,
lateral across), times the configured scale.  A position noise with stds (s_lon, s_lat) at
heading psi has world covariance R(psi) diag(s_lon^2, s_lat^2) R(psi)^T.

Ego filter (extended Kalman filter on the bicycle model): state z = [x, y, psi, v]; prediction
z+ = f(z, u) with the applied command u = [a, delta] and Jacobian F = df/dz; measurement
[x, y, psi, v] (localisation + wheel odometry).

With ``sensors.ego_filter = "none"`` the ego estimate is each step's raw measurement
(:class:`RawEgo`), as the paper's planner saw it.

Track filter (one per perceived vehicle, linear Kalman filter): state [x, y, vx, vy, psi, omega]
with constant-velocity and constant-turn-rate dynamics driven by white acceleration noise;
measurement [x, y, psi].  Headings are unwrapped against the prediction before each update.
"""

from __future__ import annotations

import numpy as np
from filterpy.common import Q_discrete_white_noise
from filterpy.kalman import KalmanFilter

from cosim.config import SensorConfig
from nnmpc.geometry import wrap_angle
from nnmpc.vehicle import BicycleParams, bicycle_step

EGO_PROCESS_STD = np.array([0.002, 0.002, 0.0005, 0.005])  # per 0.05 s step: model mismatch
TRACK_ACCEL_STD = 1.5  # [m/s^2] white acceleration of tracked vehicles
TRACK_YAW_ACCEL_STD = 0.5  # [rad/s^2]


def position_cov(psi: float, std_lon: float, std_lat: float) -> np.ndarray:
    """World-frame 2x2 covariance of a position noise given in the vehicle frame."""
    c, s = np.cos(psi), np.sin(psi)
    rot = np.array([[c, -s], [s, c]])
    return rot @ np.diag([std_lon**2, std_lat**2]) @ rot.T


class NoisySensors:
    """Draws the noisy measurements of the ego's pose and of other vehicles' poses."""

    def __init__(self, config: SensorConfig, rng: np.random.Generator) -> None:
        self.config = config
        self.rng = rng
        c = config
        self.loc_std = (
            np.array([c.localization_std_lon, c.localization_std_lat, c.localization_std_heading])
            * c.localization_scale
        )
        self.per_std = (
            np.array([c.perception_std_lon, c.perception_std_lat, c.perception_std_heading])
            * c.perception_scale
        )

    def _pose(self, x: float, y: float, psi: float, std: np.ndarray) -> np.ndarray:
        lon, lat, dpsi = self.rng.normal(0.0, 1.0, 3) * std
        c, s = np.cos(psi), np.sin(psi)
        return np.array([x + c * lon - s * lat, y + s * lon + c * lat, psi + dpsi])

    def ego(self, z_true: np.ndarray) -> np.ndarray:
        """Measured [x, y, psi, v] of the ego from its true state (4,)."""
        pose = self._pose(z_true[0], z_true[1], z_true[2], self.loc_std)
        v = z_true[3] + self.rng.normal(0.0, self.config.odometry_std_speed)
        return np.r_[pose, max(v, 0.0)]

    def other(self, x: float, y: float, psi: float) -> np.ndarray:
        """Measured [x, y, psi] of another vehicle."""
        return self._pose(x, y, psi, self.per_std)


class EgoFilter:
    """Extended Kalman filter of the ego's state on the bicycle model (see module docstring)."""

    def __init__(self, z0: np.ndarray, vehicle: BicycleParams, sensors: NoisySensors) -> None:
        self.vehicle = vehicle
        self.kf = KalmanFilter(dim_x=4, dim_z=4)
        self.kf.x = np.asarray(z0, dtype=float).copy()
        std = sensors.loc_std
        self.kf.P = np.diag([std[0] ** 2 + 0.01, std[0] ** 2 + 0.01, std[2] ** 2 + 1e-4, 0.04])
        self.kf.Q = np.diag(EGO_PROCESS_STD**2)
        self.kf.H = np.eye(4)
        self._std = std
        self._std_v = sensors.config.odometry_std_speed

    def predict(self, u: np.ndarray, dt: float) -> None:
        z = self.kf.x
        jac = self._jacobian(z, u, dt)
        self.kf.predict(F=jac)  # covariance: F P F^T + Q
        self.kf.x = bicycle_step(z, u, dt, self.vehicle)  # mean: the nonlinear model

    def update(self, meas: np.ndarray) -> None:
        meas = np.asarray(meas, dtype=float).copy()
        meas[2] = self.kf.x[2] + wrap_angle(meas[2] - self.kf.x[2])
        r = np.zeros((4, 4))
        r[:2, :2] = position_cov(self.kf.x[2], max(self._std[0], 1e-3), max(self._std[1], 1e-3))
        r[2, 2] = max(self._std[2], 1e-3) ** 2
        r[3, 3] = self._std_v**2
        self.kf.update(meas, R=r)

    @property
    def state(self) -> np.ndarray:
        return self.kf.x.copy()

    def _jacobian(self, z: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        p = self.vehicle
        _, _, psi, v = z
        beta = np.arctan(p.l_r / (p.l_f + p.l_r) * np.tan(u[1]))
        jac = np.eye(4)
        jac[0, 2] = -dt * v * np.sin(psi + beta)
        jac[0, 3] = dt * np.cos(psi + beta)
        jac[1, 2] = dt * v * np.cos(psi + beta)
        jac[1, 3] = dt * np.sin(psi + beta)
        jac[2, 3] = dt * np.sin(beta) / p.l_r
        return jac


class RawEgo:
    """The ego "estimate" without a filter: the latest measurement [x, y, psi, v] as it came."""

    def __init__(self, z0: np.ndarray) -> None:
        self._z = np.asarray(z0, dtype=float).copy()

    def predict(self, u: np.ndarray, dt: float) -> None:
        """Nothing to predict: the next measurement replaces the estimate."""

    def update(self, meas: np.ndarray) -> None:
        self._z = np.asarray(meas, dtype=float).copy()

    @property
    def state(self) -> np.ndarray:
        return self._z.copy()


def make_ego_estimator(
    kind: str, z0: np.ndarray, vehicle: BicycleParams, sensors: NoisySensors
) -> EgoFilter | RawEgo:
    """The ego estimator of ``sensors.ego_filter`` (``ekf`` or ``none``), from a first fix."""
    if kind == "ekf":
        return EgoFilter(z0, vehicle, sensors)
    if kind == "none":
        return RawEgo(z0)
    raise ValueError(f"unknown ego filter {kind!r}")


class TrackFilter:
    """Linear Kalman filter of one perceived vehicle (see module docstring)."""

    def __init__(self, meas: np.ndarray, sensors: NoisySensors, dt: float) -> None:
        self.kf = KalmanFilter(dim_x=6, dim_z=3)
        x, y, psi = meas
        # Velocity unknown at first sight: start at rest with a wide prior (std 3 m/s).
        self.kf.x = np.array([x, y, 0.0, 0.0, psi, 0.0])
        f = np.eye(6)
        f[0, 2] = f[1, 3] = f[4, 5] = dt
        self.kf.F = f
        q = np.zeros((6, 6))
        q_lin = Q_discrete_white_noise(2, dt=dt, var=TRACK_ACCEL_STD**2)
        for i, j in ((0, 2), (1, 3)):
            q[np.ix_([i, j], [i, j])] = q_lin
        q[np.ix_([4, 5], [4, 5])] = Q_discrete_white_noise(2, dt=dt, var=TRACK_YAW_ACCEL_STD**2)
        self.kf.Q = q
        self.kf.H = np.zeros((3, 6))
        self.kf.H[0, 0] = self.kf.H[1, 1] = self.kf.H[2, 4] = 1.0
        std = np.maximum(sensors.per_std, 1e-3)
        self._std = std
        self.kf.P = np.diag([std[0] ** 2, std[0] ** 2, 9.0, 9.0, std[2] ** 2, 0.1])

    def step(self, meas: np.ndarray) -> None:
        """Predict one step and update with ``meas`` = [x, y, psi]."""
        self.kf.predict()
        meas = np.asarray(meas, dtype=float).copy()
        meas[2] = self.kf.x[4] + wrap_angle(meas[2] - self.kf.x[4])
        r = np.zeros((3, 3))
        r[:2, :2] = position_cov(self.kf.x[4], self._std[0], self._std[1])
        r[2, 2] = self._std[2] ** 2
        self.kf.update(meas, R=r)

    @property
    def pose_speed(self) -> tuple[float, float, float, float]:
        """Filtered (x, y, psi, v); the heading is that of the velocity once it moves."""
        x, y, vx, vy, psi, _ = self.kf.x
        v = float(np.hypot(vx, vy))
        heading = float(np.arctan2(vy, vx)) if v > 1.0 else float(wrap_angle(psi))
        return float(x), float(y), heading, v
