"""Vehicle model, filters and metrics, without SUMO."""

import math

import numpy as np
import pytest

from cosim.config import SensorConfig
from cosim.metrics import comfort_metrics, ride_metrics, time_to_merge
from cosim.sensors import EgoFilter, NoisySensors, TrackBank, position_cov
from nnmpc.geometry import wrap_angle
from nnmpc.vehicle import Actuators, BicycleParams, bicycle_step, steering_for_yaw_rate

P = BicycleParams()


def test_bicycle_goes_straight_and_turns_left_for_positive_steer():
    z = np.array([0.0, 0.0, 0.0, 5.0])
    straight = bicycle_step(z, np.array([0.0, 0.0]), 0.1, P)
    assert straight == pytest.approx([0.5, 0.0, 0.0, 5.0])
    zl = z
    for _ in range(20):
        zl = bicycle_step(zl, np.array([0.0, 0.2]), 0.05, P)
    assert zl[1] > 0 and zl[2] > 0


def test_bicycle_never_reverses():
    z = bicycle_step(np.array([0.0, 0.0, 0.0, 0.1]), np.array([-9.0, 0.0]), 0.1, P)
    assert z[3] == 0.0


def test_steering_for_yaw_rate_inverts_the_model():
    delta = 0.15
    z0 = np.array([0.0, 0.0, 0.3, 4.0])
    z1 = bicycle_step(z0, np.array([0.0, delta]), 0.05, P)
    yaw_rate = (z1[2] - z0[2]) / 0.05
    assert steering_for_yaw_rate(yaw_rate, 4.0, P) == pytest.approx(delta, rel=1e-6)


def test_ego_filter_beats_raw_localisation():
    rng = np.random.default_rng(0)
    sensors = NoisySensors(SensorConfig(), rng)
    z = np.array([0.0, 0.0, 0.4, 3.0])
    filt = EgoFilter(sensors.ego(z), P, sensors)
    raw_err, est_err = [], []
    u = np.array([0.0, 0.02])
    for _ in range(400):
        z = bicycle_step(z, u, 0.05, P)
        filt.predict(u, 0.05)
        meas = sensors.ego(z)
        filt.update(meas)
        raw_err.append(np.linalg.norm(meas[:2] - z[:2]))
        est_err.append(np.linalg.norm(filt.state[:2] - z[:2]))
    assert np.mean(est_err[50:]) < 0.6 * np.mean(raw_err[50:])


def test_lane_heading_prior_is_fused_with_the_first_fix():
    """Precision-weighted: at 5x localisation noise (0.4 rad per heading fix) the start heading is
    the lane's within a few mrad; without a prior (inf) it is the fix, as the paper starts."""
    sensors = NoisySensors(SensorConfig(localization_scale=5.0), np.random.default_rng(2))
    fix = np.array([1.0, 2.0, 0.3 + 0.35, 3.0])  # the lane heads 0.3 rad; the fix is 0.35 off
    fused = EgoFilter(fix, P, sensors, heading_prior=(0.3, 0.05))
    var_fix = 0.4**2 + 1e-4
    w = 0.05**2 / (0.05**2 + var_fix)
    assert fused.state[2] == pytest.approx(0.3 + w * 0.35)
    assert fused.P[2, 2] == pytest.approx(w * var_fix)
    assert abs(fused.state[2] - 0.3) < 0.01
    np.testing.assert_array_equal(EgoFilter(fix, P, sensors, (0.3, math.inf)).state, fix)
    np.testing.assert_array_equal(EgoFilter(fix, P, sensors).state, fix)
    # across the +-pi seam: the short way round
    seam = EgoFilter(np.array([0.0, 0.0, -3.1, 1.0]), P, sensors, heading_prior=(3.1, 0.05))
    assert abs(wrap_angle(seam.state[2] - 3.1)) < 0.01


def test_track_bank_estimates_speed_and_heading():
    rng = np.random.default_rng(1)
    sensors = NoisySensors(SensorConfig(perception_scale=2.0), rng)
    psi = np.radians([35.0, -120.0])
    v = np.array([3.0, 0.5])  # the second below 1 m/s: its heading is the filtered one

    def pos(k: int) -> np.ndarray:
        return np.column_stack([k * 0.05 * v * np.cos(psi), k * 0.05 * v * np.sin(psi)])

    def meas(k: int) -> np.ndarray:
        return sensors.others(pos(k)[:, 0], pos(k)[:, 1], psi)

    bank = TrackBank(sensors, 0.05)
    bank.add("a", meas(0)[0])
    bank.step(np.array([0]), meas(1)[:1])
    bank.add("b", meas(1)[1])  # seen one step later
    for k in range(2, 200):
        bank.step(np.array([0, 1]), meas(k))
    est = bank.pose_speed(np.array([0, 1]))
    np.testing.assert_allclose(est[:, 3], v, atol=0.3)
    np.testing.assert_allclose(est[:, 2], psi, atol=0.05)
    assert np.all(np.hypot(*(est[:, :2] - pos(199)).T) < 0.2)
    bank.remove({"a"})
    assert bank.ids == ["b"] and bank.row == {"b": 0} and bank.x.shape == (1, 6)


def test_track_bank_is_the_kalman_filter_of_each_vehicle():
    """Stacked, the bank's step is filterpy's KalmanFilter predict + update for every row."""
    from filterpy.kalman import KalmanFilter

    sensors = NoisySensors(SensorConfig(), np.random.default_rng(2))
    bank = TrackBank(sensors, 0.05)
    rng = np.random.default_rng(3)
    first = rng.normal(0.0, 5.0, (3, 3))
    ref = []
    for r, m in enumerate(first):
        bank.add(f"v{r}", m)
        kf = KalmanFilter(dim_x=6, dim_z=3)
        kf.x, kf.P, kf.F, kf.Q = bank.x[r].copy(), bank.P[r].copy(), bank.F, bank.Q
        kf.H = np.zeros((3, 6))
        kf.H[0, 0] = kf.H[1, 1] = kf.H[2, 4] = 1.0
        ref.append(kf)
    for _ in range(20):
        meas = first + rng.normal(0.0, 0.3, (3, 3))
        bank.step(np.arange(3), meas)
        for kf, m in zip(ref, meas, strict=True):
            kf.predict()
            m = m.copy()
            m[2] = kf.x[4] + wrap_angle(m[2] - kf.x[4])
            r = np.zeros((3, 3))
            r[:2, :2] = position_cov(kf.x[4], *bank._std[:2])
            r[2, 2] = bank._std[2] ** 2
            kf.update(m, R=r)
    np.testing.assert_allclose(bank.x, [kf.x for kf in ref], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(bank.P, [kf.P for kf in ref], rtol=1e-10, atol=1e-14)


def test_ego_filter_is_filterpys_kalman_filter_to_the_bit():
    """The EKF's own update and covariance prediction give filterpy's numbers exactly (H = I)."""
    from filterpy.kalman import KalmanFilter

    sensors = NoisySensors(SensorConfig(localization_scale=2.0), np.random.default_rng(5))
    z0 = np.array([3.0, -1.0, 0.2, 8.0])
    ekf = EgoFilter(z0, P, sensors, heading_prior=(0.1, 0.05))
    kf = KalmanFilter(dim_x=4, dim_z=4)
    kf.x, kf.P, kf.Q, kf.H = ekf.x.copy(), ekf.P.copy(), ekf.Q, np.eye(4)
    z_true, u, dt = z0.copy(), np.array([0.5, 0.02]), 0.05
    for _ in range(40):
        prior = kf.x
        kf.predict(F=ekf._jacobian(prior, u, dt))  # the covariance: F P F^T + Q
        kf.x = bicycle_step(prior, u, dt, P)  # the mean through the nonlinear model
        ekf.predict(u, dt)
        z_true = bicycle_step(z_true, u, dt, P)
        meas = sensors.ego(z_true)
        m = meas.copy()
        m[2] = kf.x[2] + wrap_angle(m[2] - kf.x[2])
        r = np.zeros((4, 4))
        r[:2, :2] = position_cov(kf.x[2], *np.maximum(ekf._std[:2], 1e-3))
        r[2, 2], r[3, 3] = max(ekf._std[2], 1e-3) ** 2, ekf._std_v**2
        kf.update(m, R=r)
        ekf.update(meas)
        np.testing.assert_array_equal(ekf.state, kf.x)
        np.testing.assert_array_equal(ekf.P, kf.P)


def test_perception_draws_are_those_of_one_vehicle_at_a_time():
    cfg = SensorConfig(perception_scale=3.0)
    many = NoisySensors(cfg, np.random.default_rng(4))
    one = NoisySensors(cfg, np.random.default_rng(4))
    x, y, psi = np.array([1.0, 20.0, -4.0]), np.array([0.0, 3.2, 6.4]), np.array([0.1, 0.0, 3.0])
    got = many.others(x, y, psi)
    for k in range(3):
        np.testing.assert_allclose(
            got[k], one.others(x[k : k + 1], y[k : k + 1], psi[k : k + 1])[0]
        )


def test_comfort_metrics_on_known_sequences():
    dt = 0.1
    accel = np.array([0.0, 1.5, 3.0, 0.0, -2.5, -5.0])
    steer = np.array([0.0, 0.05, 0.1, 0.1, 0.1, 0.1])
    m = comfort_metrics(accel, steer, dt, P)
    assert m["throttle_avg"] == pytest.approx((0.5 + 1.0) / 2)
    assert m["brake_avg"] == pytest.approx((-0.5 - 1.0) / 2)
    assert m["accel_max"] == pytest.approx(1.0)
    assert m["accel_max_si"] == pytest.approx(3.0)  # the largest throttle, not the brake
    assert m["ang_acc_max"] == pytest.approx(0.2)  # the steering command, 0.1 / 0.5
    assert m["ang_acc_max_si"] == pytest.approx(0.1)
    assert m["ang_jerk_max_si"] == pytest.approx(0.5)  # the steering rate [rad/s]
    assert m["ang_jerk_max"] == pytest.approx(1.0)  # 0.05 / 0.5 per 0.1 s
    assert m["ang_jerk_avg"] == pytest.approx(2 * 1.0 / 5)  # two ticks at 1 /s, three at 0
    assert m["brake_jerk_avg"] < 0 < m["throttle_jerk_avg"]


def test_ride_metrics_count_reversals_and_ignore_a_steady_wheel():
    t = np.arange(201) * 0.05  # 10 s
    zigzag = 0.01 * (np.arange(201) % 2)  # the wheel flips every tick: 0.2 rad/s each way
    m = ride_metrics(t, zigzag, np.zeros(201))
    assert m["steer_reversals_per_s"] == pytest.approx(199 / 10.0)
    assert m["steer_rate_p99_rad_s"] == pytest.approx(0.2)
    smooth = 0.1 * np.sin(2 * np.pi * t / 10.0)  # one slow swing: two reversals at most
    m = ride_metrics(t, smooth, 0.5 * t)  # a constant jerk of 0.5 m/s^3
    assert m["steer_reversals_per_s"] <= 0.2
    assert m["jerk_mean_m_s3"] == pytest.approx(0.5) and m["jerk_p95_m_s3"] == pytest.approx(0.5)
    # Motion slower than 0.01 rad/s is no direction: a tiny dither is not counted.
    assert ride_metrics(t, 1e-5 * (np.arange(201) % 2), t)["steer_reversals_per_s"] == 0.0


def test_actuators_slew_without_overshoot_and_brake_harder_in_an_emergency():
    act = Actuators(P)
    cmds = [act.apply(np.array([3.0, 0.3]), 0.05) for _ in range(40)]
    a, d = np.array(cmds).T
    assert np.max(np.abs(np.diff(np.r_[0.0, d]))) <= P.steer_rate_max * 0.05 + 1e-12
    rates = np.diff(np.r_[0.0, d]) / 0.05
    assert np.max(np.abs(np.diff(np.r_[0.0, rates]))) <= P.steer_accel_max * 0.05 + 1e-9
    assert np.max(d) <= 0.3 + P.steer_accel_max * 0.05**2  # at most A dt^2 past it
    assert d[-1] == pytest.approx(0.3)  # and it arrives
    assert np.max(np.diff(np.r_[0.0, a])) <= P.jerk_max * 0.05 + 1e-12
    act = Actuators(P)
    brake = act.apply(np.array([P.a_min, 0.0]), 0.05, emergency=True)[0]
    assert brake == pytest.approx(-P.jerk_emergency * 0.05)


def test_time_to_merge_takes_the_last_entry():
    t = np.arange(8) * 1.0
    assert time_to_merge(t, np.array([0, 1, 1, 0, 1, 1, 1, 1], bool)) == 4.0
    assert time_to_merge(t, np.array([0, 1, 1, 0, 1, 1, 1, 0], bool)) is None


def test_bad_vehicle_parameters_are_rejected():
    with pytest.raises(ValueError, match="delta_max"):
        BicycleParams(delta_max=0.0)
