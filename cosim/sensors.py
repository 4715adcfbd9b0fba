"""Noisy sensors and the Kalman filters that clean them.

Noise: zero-mean Gaussian, in the measured vehicle's own frame (longitudinal along its heading,
lateral across), times the configured scale.  A position noise with stds (s_lon, s_lat) at
heading psi has world covariance R(psi) diag(s_lon^2, s_lat^2) R(psi)^T.

Ego filter (extended Kalman filter on the bicycle model): state z = [x, y, psi, v]; prediction
z+ = f(z, u) with the applied command u = [a, delta] and Jacobian F = df/dz; measurement
[x, y, psi, v] (localisation + wheel odometry).

With ``sensors.ego_filter = "none"`` the ego estimate is each step's raw measurement
(:class:`RawEgo`): our stress case, not the paper's setting (its Algorithm 1 filtered the
ego's pose with a Kalman filter).

Track filters (one linear Kalman filter per perceived vehicle, all stepped together as one
:class:`TrackBank`): state [x, y, vx, vy, psi, omega] with constant-velocity and
constant-turn-rate dynamics driven by white acceleration noise; measurement [x, y, psi].
Headings are unwrapped against the prediction before each update.
"""

from __future__ import annotations

import math

import numpy as np
from filterpy.common import Q_discrete_white_noise

from cosim.config import SensorConfig
from nnmpc.geometry import wrap_angle
from nnmpc.vehicle import BicycleParams, bicycle_step

EGO_PROCESS_STD = np.array([0.002, 0.002, 0.0005, 0.005])  # per 0.05 s step: model mismatch
TRACK_ACCEL_STD = 1.5  # [m/s^2] white acceleration of tracked vehicles
TRACK_YAW_ACCEL_STD = 0.5  # [rad/s^2]


def position_cov_many(
    psi: np.ndarray, std_lon: float, std_lat: float, std_heading: float
) -> np.ndarray:
    """Covariances (K, 3, 3) of measurements [x, y, psi] at headings ``psi`` (K,): the position
    part R(psi) diag(std_lon^2, std_lat^2) R(psi)^T, the heading's variance std_heading^2."""
    c, s = np.cos(psi), np.sin(psi)
    rot = np.stack([np.stack([c, -s], axis=-1), np.stack([s, c], axis=-1)], axis=-2)  # (K, 2, 2)
    r = np.zeros((len(psi), 3, 3))
    r[:, :2, :2] = rot @ np.diag([std_lon**2, std_lat**2]) @ rot.transpose(0, 2, 1)
    r[:, 2, 2] = std_heading**2
    return r


def position_cov(psi: float, std_lon: float, std_lat: float) -> np.ndarray:
    """World-frame 2x2 covariance of a position noise given in the vehicle frame."""
    return position_cov_many(np.atleast_1d(psi), std_lon, std_lat, 0.0)[0, :2, :2]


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
        return np.concatenate((pose, [max(v, 0.0)]))

    def others(self, x: np.ndarray, y: np.ndarray, psi: np.ndarray) -> np.ndarray:
        """Measured [x, y, psi] (K, 3) of K other vehicles at true poses ``x``, ``y``, ``psi``
        (K,); the same draws, in the same order, as K calls of one vehicle each."""
        lon, lat, dpsi = (self.rng.normal(0.0, 1.0, (len(x), 3)) * self.per_std).T
        c, s = np.cos(psi), np.sin(psi)
        return np.column_stack([x + c * lon - s * lat, y + s * lon + c * lat, psi + dpsi])


class EgoFilter:
    """Extended Kalman filter of the ego's state on the bicycle model (see module docstring).

    The measurement is the whole state (H = I), so the update is, with innovation
    y = z - x, S = P + R, K = P S^-1:  x+ = x + K y,  P+ = (I - K) P (I - K)^T + K R K^T
    (Joseph form); the prediction is P+ = F P F^T + Q with F = df/dz at the applied command.
    The same products, in the same order, as filterpy's ``KalmanFilter`` with H = I (its
    products by H are exact), without its per-call bookkeeping."""

    def __init__(
        self,
        z0: np.ndarray,
        vehicle: BicycleParams,
        sensors: NoisySensors,
        heading_prior: tuple[float, float] | None = None,
    ) -> None:
        """From the first fix ``z0`` (4,); ``heading_prior`` (psi [rad], std [rad]), the lane's
        heading at the start, is fused with that fix's heading:
        psi_0 = (psi_fix / s_fix^2 + psi_lane / s_lane^2) / (1 / s_fix^2 + 1 / s_lane^2), of
        variance 1 / (1 / s_fix^2 + 1 / s_lane^2)."""
        self.vehicle = vehicle
        self.x = np.asarray(z0, dtype=float).copy()
        std = sensors.loc_std
        var_psi = std[2] ** 2 + 1e-4
        if heading_prior is not None and math.isfinite(heading_prior[1]):
            lane_psi, var_lane = heading_prior[0], heading_prior[1] ** 2
            gain = var_lane / (var_lane + var_psi)  # the fix's weight
            self.x[2] = lane_psi + gain * wrap_angle(self.x[2] - lane_psi)
            var_psi = gain * var_psi
        self.P = np.diag([std[0] ** 2 + 0.01, std[0] ** 2 + 0.01, var_psi, 0.04])
        self.Q = np.diag(EGO_PROCESS_STD**2)
        self._eye = np.eye(4)
        self._std = std
        self._std_v = sensors.config.odometry_std_speed

    def predict(self, u: np.ndarray, dt: float) -> None:
        """Propagate by the command ``u`` = [a, delta] over ``dt`` [s]: the mean through the
        nonlinear model, the covariance through its Jacobian at the prior mean."""
        jac = self._jacobian(self.x, u, dt)
        self.P = np.dot(np.dot(jac, self.P), jac.T) + self.Q
        self.x = bicycle_step(self.x, u, dt, self.vehicle)

    def update(self, meas: np.ndarray) -> None:
        """Correct with a fix [x, y, psi, v]; its heading is unwrapped against the estimate's."""
        x = self.x
        meas = np.asarray(meas, dtype=float).copy()
        meas[2] = x[2] + wrap_angle(meas[2] - x[2])
        r = np.zeros((4, 4))
        r[:2, :2] = position_cov(x[2], max(self._std[0], 1e-3), max(self._std[1], 1e-3))
        r[2, 2] = max(self._std[2], 1e-3) ** 2
        r[3, 3] = self._std_v**2
        k_gain = np.dot(self.P, np.linalg.inv(self.P + r))
        self.x = x + np.dot(k_gain, meas - x)
        i_kh = self._eye - k_gain
        self.P = np.dot(np.dot(i_kh, self.P), i_kh.T) + np.dot(np.dot(k_gain, r), k_gain.T)

    @property
    def state(self) -> np.ndarray:
        return self.x.copy()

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
    kind: str,
    z0: np.ndarray,
    vehicle: BicycleParams,
    sensors: NoisySensors,
    heading_prior: tuple[float, float] | None = None,
) -> EgoFilter | RawEgo:
    """The ego estimator of ``sensors.ego_filter`` (``ekf`` or ``none``), from a first fix
    (the EKF with the lane's ``heading_prior``, see :class:`EgoFilter`)."""
    if kind == "ekf":
        return EgoFilter(z0, vehicle, sensors, heading_prior)
    if kind == "none":
        return RawEgo(z0)
    raise ValueError(f"unknown ego filter {kind!r}")


class TrackBank:
    """Linear Kalman filters of every perceived vehicle, stepped together (module docstring).

    Row r of ``x`` (M, 6) and ``P`` (M, 6, 6) is the filter of ``ids[r]``; all share the
    dynamics F, the process noise Q and the measurement H = rows (x, y, psi) of the state.  The
    equations are the textbook ones (filterpy's ``KalmanFilter``, with the Joseph form of the
    covariance update), on stacks of matrices: one numpy call per term for all vehicles instead
    of one filter object per vehicle (about 80 us each, 20 times a second, for 20-40 vehicles).
    """

    def __init__(self, sensors: NoisySensors, dt: float) -> None:
        f = np.eye(6)
        f[0, 2] = f[1, 3] = f[4, 5] = dt
        self.F = f
        q = np.zeros((6, 6))
        q_lin = Q_discrete_white_noise(2, dt=dt, var=TRACK_ACCEL_STD**2)
        for i, j in ((0, 2), (1, 3)):
            q[np.ix_([i, j], [i, j])] = q_lin
        q[np.ix_([4, 5], [4, 5])] = Q_discrete_white_noise(2, dt=dt, var=TRACK_YAW_ACCEL_STD**2)
        self.Q = q
        self._std = np.maximum(sensors.per_std, 1e-3)
        std = self._std
        self._p0 = np.diag([std[0] ** 2, std[0] ** 2, 9.0, 9.0, std[2] ** 2, 0.1])
        self.ids: list[str] = []
        self.row: dict[str, int] = {}
        self.x = np.zeros((0, 6))
        self.P = np.zeros((0, 6, 6))

    def add(self, vid: str, meas: np.ndarray) -> None:
        """A new filter for ``vid`` at its first measurement [x, y, psi]; velocity unknown:
        at rest with a wide prior (std 3 m/s)."""
        x, y, psi = meas
        self.row[vid] = len(self.ids)
        self.ids.append(vid)
        self.x = np.vstack([self.x, [x, y, 0.0, 0.0, psi, 0.0]])
        self.P = np.concatenate([self.P, self._p0[None]])

    def remove(self, gone: set[str]) -> None:
        keep = [r for r, vid in enumerate(self.ids) if vid not in gone]
        self.ids = [self.ids[r] for r in keep]
        self.row = {vid: r for r, vid in enumerate(self.ids)}
        self.x, self.P = self.x[keep], self.P[keep]

    def step(self, rows: np.ndarray, meas: np.ndarray) -> None:
        """Predict one step and update filters ``rows`` (K,) with ``meas`` (K, 3) [x, y, psi]."""
        if len(rows) == 0:
            return
        f, x, p = self.F, self.x[rows], self.P[rows]
        x = x @ f.T
        p = f @ p @ f.T + self.Q
        z = np.array(meas, dtype=float)
        z[:, 2] = x[:, 4] + wrap_angle(z[:, 2] - x[:, 4])
        r = position_cov_many(x[:, 4], self._std[0], self._std[1], self._std[2])
        obs = [0, 1, 4]
        pht = p[:, :, obs]  # P H^T (K, 6, 3)
        k_gain = pht @ np.linalg.inv(pht[:, obs, :] + r)
        x = x + (k_gain @ (z - x[:, obs])[..., None])[..., 0]
        i_kh = np.broadcast_to(np.eye(6), p.shape).copy()
        i_kh[:, :, obs] -= k_gain
        p = i_kh @ p @ i_kh.transpose(0, 2, 1) + k_gain @ r @ k_gain.transpose(0, 2, 1)
        self.x[rows], self.P[rows] = x, p

    def pose_speed(self, rows: np.ndarray) -> np.ndarray:
        """Filtered (x, y, psi, v) (K, 4) of ``rows``; the heading is that of the velocity once
        it moves faster than 1 m/s."""
        x = self.x[rows]
        v = np.hypot(x[:, 2], x[:, 3])
        heading = np.where(v > 1.0, np.arctan2(x[:, 3], x[:, 2]), wrap_angle(x[:, 4]))
        return np.column_stack([x[:, 0], x[:, 1], heading, v])
