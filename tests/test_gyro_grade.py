"""The grade from the gyroscope (calibration/grade/gyro.py) and how the filter carries it
through an outage: hand-computed rates, the pitch axis's sign on both ways of reporting
gravity, the bias from stops and its wander, the history's check, and the filter's bias
moving with the pitch (and its variance with the gyro's bias sigma) without GPS only."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gpsg_viz.calibration.grade.gyro import (
    MIN_FIT_EPOCHS,
    MIN_STOP_EPOCHS,
    PRIOR_BIAS_SIGMA_RAD_S,
    GyroPitch,
    differenced_covariance,
    epoch_rates,
    fit_gyro_pitch,
    pitch_axis,
)
from gpsg_viz.calibration.products import AXIS, GYRO, AxisFit
from gpsg_viz.logs.model import Gyroscope
from gpsg_viz.method.inputs import EpochInputs
from gpsg_viz.method.kalman import KalmanParams, KalmanSpeed
from gpsg_viz.units import GRAVITY_MS2 as G

CPG = 64.0


def test_epoch_rates_are_each_intervals_mean_rate():
    """Readings every 0.1 s of a rate that is 1 rad/s on (0, 1] and 3 on (1, 2]: epochs at
    0, 1, 2 s read NaN (no interval), 1 and 3 (the trapezoid across the step at 1 s shares
    one reading's tenth between the two: 1.1 and 2.9)."""
    t = np.round(np.arange(0.0, 2.0001, 0.1), 10)
    rate = np.where(t <= 1.0 + 1e-9, 1.0, 3.0)
    gyro = Gyroscope(t, np.column_stack([rate, np.zeros_like(t), -rate]), "test")
    found = epoch_rates(gyro, np.array([0.0, 1.0, 2.0]))
    assert np.isnan(found[0]).all()
    np.testing.assert_allclose(found[1], [1.0, 0.0, -1.0])
    np.testing.assert_allclose(found[2], [3.0 - 0.1, 0.0, -(3.0 - 0.1)])
    beyond = epoch_rates(gyro, np.array([1.0, 2.5]))  # the gyroscope ended at 2 s
    assert np.isnan(beyond[1]).all()


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_a_positive_rate_about_the_pitch_axis_turns_the_nose_up(sign):
    """Forward +x, gravity read along +z (Android; iOS reads both negated): a small turn
    about the axis takes the forward direction toward the reading's (up for specific force:
    the nose up), whichever sign the accelerometer reports in."""
    forward, reading = sign * np.array([1.0, 0.0, 0.0]), sign * np.array([0.0, 0.0, 1.0])
    axis = pitch_axis(forward, reading)
    assert axis is not None
    turn = 0.01  # rad about `axis` (Rodrigues, first order: v + turn * axis x v)
    nose = np.array([1.0, 0.0, 0.0]) + turn * np.cross(axis, [1.0, 0.0, 0.0])
    assert nose[2] == pytest.approx(turn)  # up: +z in the car's frame either way
    assert pitch_axis(forward, forward) is None


def _history(n: int, seed: int = 0, gyro_scale: float = 1.0, bias_rad_s: float = 0.004):
    """A drive: standing 8 epochs, moving over a road whose pitch swings +-3 degrees, with
    a gyroscope (bias `bias_rad_s`) that measures `gyro_scale` times the pitch rate."""
    rng = np.random.default_rng(seed)
    t = np.arange(float(n))
    speed_kmh = np.r_[np.zeros(8), np.full(n - 8, 50.0)]
    pitch = np.radians(3.0) * np.sin(2 * np.pi * t / 40.0) * (speed_kmh > 0)
    rate = np.r_[0.0, np.diff(pitch)] * gyro_scale + bias_rad_s + rng.normal(0, 1e-4, n)
    dv_ms2 = np.r_[0.0, np.diff(speed_kmh)] / 3.6  # what GPS explains: the start
    forward = 2.0 + CPG * (np.sin(pitch) + dv_ms2 / G) + rng.normal(0, 0.2, n)  # bias 2
    return t, speed_kmh, rate, forward


def test_the_history_confirms_the_gyroscope_and_gives_its_bias_in_motion():
    """Swings of +-3 degrees after one stop: the slope is known near 1, so the bias comes
    from the motion (outages are in motion), known better than one stop could say."""
    t, speed, rate, forward = _history(200)
    found = fit_gyro_pitch(rate, forward, speed, t, CPG, "test")
    assert found.how == "history" and found.trusted and found.verified
    assert found.bias_rad_s == pytest.approx(0.004, abs=3.0 * found.bias_sigma_rad_s)
    assert found.bias_sigma_rad_s < 1e-4 < PRIOR_BIAS_SIGMA_RAD_S
    assert found.slope == pytest.approx(1.0, abs=0.1)
    np.testing.assert_allclose(found.rate_counts_per_s[1:], (rate[1:] - found.bias_rad_s) * CPG)


def test_a_gyroscope_that_turns_the_other_way_is_not_used_and_says_why():
    t, speed, rate, forward = _history(200, gyro_scale=-1.0)
    found = fit_gyro_pitch(rate, forward, speed, t, CPG)
    assert not found.trusted
    assert found.slope == pytest.approx(-1.0, abs=0.15)
    assert "not 1" in found.reason
    assert not found.rate_counts_per_s.any()


def test_a_gyroscope_the_history_cannot_check_yet_is_not_used():
    """Fewer epochs with GPS than the check wants: nothing vouches for the gyroscope, so it
    carries no grade (sample_trip's first window with `--grade gyro`: a raw gyroscope
    trusted after 17 s turned the forward reading 11 counts and kf ended 86 km/h off)."""
    t, speed, rate, forward = _history(MIN_FIT_EPOCHS - 1)
    found = fit_gyro_pitch(rate, forward, speed, t, CPG)
    assert not found.trusted and not found.verified
    assert found.reason == "too little history to check the gyroscope"
    assert not found.rate_counts_per_s.any()
    t, speed, rate, forward = _history(MIN_FIT_EPOCHS + 170)  # the same road, longer
    assert fit_gyro_pitch(rate, forward, speed, t, CPG).trusted


def test_differenced_covariance_is_the_hand_computed_one():
    """A mean (x = 1) of residuals +1, -1, +1, -1: autocovariances 1 and -3/4, the second
    held to -1/2 (differenced noise's most); x'x 4, the lag-1 products 2 x 3: 4 - 3 = 1;
    times (x'x)^-1 = 1/4 on both sides and n / (n - k) = 4/3: 1/12 (white noise: 1/3).
    A walk of 1 per second alone over two 1 s epochs: S = (2, 1), 4 + 1 = 5, times 1/4
    and 2: 5/2 (the mean of W(1), W(2): variance (1 + 2 + 2 + 2) / 4 = 7/4, times 2 - 1/2
    of the degrees of freedom's correction: 5/2 is its sandwich)."""
    alternating = np.array([1.0, -1.0, 1.0, -1.0])
    cov = differenced_covariance(np.ones((4, 1)), alternating)
    assert cov[0, 0] == pytest.approx(1.0 / 12.0)
    walk = differenced_covariance(np.ones((2, 1)), np.zeros(2), 1.0, np.ones(2))
    assert walk[0, 0] == pytest.approx(5.0 / 2.0)


def _flat_road(n: int, noise_rad_s: float, seed: int = 1):
    """Moving at a steady 60 km/h on a flat road: the gyroscope reads its bias and noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(float(n))
    speed = np.full(n, 60.0) + rng.normal(0.0, 0.3, n)
    rate = 0.002 + rng.normal(0.0, noise_rad_s, n)
    forward = 1.5 + CPG * np.r_[0.0, np.diff(speed)] / 3.6 / G + rng.normal(0.0, 0.3, n)
    return t, speed, rate, forward


def test_on_a_flat_road_the_gyroscopes_noise_is_no_verdict_and_no_gain():
    """The integrated rate noise (0.6 mrad/s an epoch, a phone's at 25 Hz) wanders about
    its line by more than the counts do, and the counts do not follow it: the slope would
    read 0 and refute a sound gyroscope. Its spread is the walk's own (D T / 15), so the
    check says too flat, the gyroscope stays trusted, and its walk (its angle random walk
    at least) is more than the reading's own, so `auto` would leave it off."""
    from gpsg_viz.calibration.bias import bias_walk

    t, speed, rate, forward = _flat_road(600, 6e-4)
    found = fit_gyro_pitch(rate, forward, speed, t, CPG)
    assert found.trusted and not found.verified
    assert found.slope_se == math.inf and "too little grade" in found.reason
    assert found.walk_counts_per_sqrt_s >= 6e-4 * CPG * 0.8  # the walk's rate, about
    raw = bias_walk(forward, speed, t, 0, CPG)
    assert not found.takes_out_wander(raw)


def test_on_a_hilly_road_the_gyroscope_takes_out_the_wander():
    """The +-3 degree swings of `_history`: the reading's own wander is the grade's, the
    gyroscope's leaves only its noise: it is verified (slope near 1, known) and pays."""
    from gpsg_viz.calibration.bias import bias_walk

    t, speed, rate, forward = _history(400)
    found = fit_gyro_pitch(rate, forward, speed, t, CPG)
    assert found.verified
    raw = bias_walk(forward, speed, t, 8, CPG)
    assert found.walk_counts_per_sqrt_s < raw / 2
    assert found.takes_out_wander(raw)


def test_stops_that_disagree_give_the_bias_of_the_latest_and_their_spread():
    n = 50
    speed = np.full(n, 40.0)
    rate = np.zeros(n)
    for start, bias in ((0, 0.001), (15, 0.003), (30, 0.008)):
        speed[start : start + MIN_STOP_EPOCHS + 1] = 0.0
        rate[start : start + MIN_STOP_EPOCHS + 1] = bias
    found = fit_gyro_pitch(rate, np.zeros(n), speed, np.arange(float(n)), CPG)
    assert found.how == "stops"
    assert found.bias_rad_s == pytest.approx(0.008)
    assert found.bias_sigma_rad_s == pytest.approx(np.std([0.001, 0.003, 0.008], ddof=1))


def _filter_inputs(
    n: int, gps_until: int, rate_counts_per_s: float, sigma_rad_s: float, accel=None
) -> EpochInputs:
    gps = np.r_[np.full(gps_until, 36.0), np.full(n - gps_until, np.nan)]
    gps[3:6] += (1.0, -2.0, 1.5)  # speed changes for the bias to be learnt from
    pitch = GyroPitch(np.full(n, rate_counts_per_s), 0.0, sigma_rad_s, "stops")
    own = {AXIS: AxisFit(np.zeros(n), 0.0, 0.1), GYRO: pitch}
    accel = np.zeros(n) if accel is None else accel
    return EpochInputs(np.arange(float(n)), accel, gps, np.isnan(gps), 0, 0.0, CPG, own=own)


def test_the_pitch_moves_the_bias_as_a_control_input_and_its_sigma_grows_the_variance():
    """0.5 counts/s of pitch, with GPS and without: the filter equals the same filter
    without a pitch on the reading less the pitch's integral U(t) = 0.5 t, with its bias
    shifted by U (the system is linear, the gains the same); without GPS the bias moves
    by 0.5 counts a second, and a gyro bias sigma s adds (g s t^2 / 2)^2 to var(v)."""
    n, seen, sigma = 30, 10, 1e-3
    params = KalmanParams(hold_when_unsure=False, zero_speed_updates=False)
    run = KalmanSpeed(KalmanSpeed.spec(params)).run
    carried = run(_filter_inputs(n, seen, 0.5, 0.0))
    integral = 0.5 * np.arange(float(n))
    shifted = run(_filter_inputs(n, seen, 0.0, 0.0, accel=-integral))
    np.testing.assert_allclose(carried.speed_kmh, shifted.speed_kmh, atol=1e-9)
    bias = carried.extras["bias_counts"]
    np.testing.assert_allclose(bias, shifted.extras["bias_counts"] + integral, atol=1e-9)
    np.testing.assert_allclose(np.diff(bias[seen - 1 :]), 0.5)  # each second without GPS
    drifting = run(_filter_inputs(n, seen, 0.5, sigma))
    t = n - seen
    drift_ms = G * sigma * t * (t + 1) / 2.0  # the sum of g s k over k = 1..t seconds
    extra = drifting.extras["speed_var_kmh2"][-1] - carried.extras["speed_var_kmh2"][-1]
    assert extra == pytest.approx((drift_ms * 3.6) ** 2, rel=1e-9)
    off = KalmanSpeed(KalmanSpeed.spec(KalmanParams(gyro_grade=False))).run
    unused = off(_filter_inputs(n, seen, 0.5, sigma))
    assert not math.isclose(unused.extras["bias_counts"][-1], bias[-1])


def test_info_says_what_grade_gyro_would_find_and_why_it_would_not_use_a_wrong_one(tmp_path):
    """The simulated highway phone (grades of +-5 %, a gyroscope): the history confirms the
    gyroscope (slope near 1) and `auto` takes it; the same log with its rates negated is
    refused, in a warning, and the grade is then off."""
    import dataclasses

    from gpsg_viz.logs import read_log
    from gpsg_viz.pipeline.health import calibration_health
    from gpsg_viz.simulate.devices import device_class
    from gpsg_viz.simulate.drive import car_rotation_rate, sample_times_s, simulate_gyro

    path = tmp_path / "highway.csv"
    device_class("highway", 1).write(path)
    log = read_log(path)
    assert log.gyro is not None
    found = calibration_health(log)
    assert found["grade"] == "gyro" and found["gyro"]["trusted"]
    assert 0.7 <= found["gyro"]["slope"] <= 1.3
    # the pitch bias the simulator drew (about l = f x r = +x for the flat, y-forward phone),
    # learnt in motion (the drive never stops); the fitted axis is 1-2 degrees off, so the
    # roll axis's bias (0.24 deg/s) leaks in by sin of that
    params = device_class("highway", 1).params()
    times = sample_times_s(params)
    drawn = simulate_gyro(params, noise_sigma_rad_s=0.0) - params.mount.apply(
        times, car_rotation_rate(times, params)
    )
    true_deg_s = math.degrees(float(np.mean(drawn[:, 0])))
    error = abs(found["gyro"]["bias_deg_s"] - true_deg_s)
    assert found["gyro"]["bias_how"] == "history" and error < 0.015
    assert found["gyro"]["bias_sigma_deg_s"] < 0.005
    assert not [w for w in found["warnings"] if w.startswith("gyroscope")]
    turned = dataclasses.replace(log.gyro, rate_rad_s=-log.gyro.rate_rad_s)
    refused = calibration_health(dataclasses.replace(log, gyro=turned))
    assert not refused["gyro"]["trusted"] and refused["grade"] == "off"
    (line,) = [w for w in refused["warnings"] if w.startswith("gyroscope")]
    assert "--grade gyro would not use it" in line and "not 1" in line


def test_info_says_why_auto_leaves_a_sound_gyroscope_off_on_a_flat_road(tmp_path):
    """The simulated stop-and-go phone on a flat road: the gyroscope is trusted (the check
    gives no verdict there) but would leave the bias more wander than the reading's own,
    so `auto` grades nothing, and `info` says so with both figures."""
    from gpsg_viz.logs import read_log
    from gpsg_viz.pipeline.health import calibration_health
    from gpsg_viz.simulate.devices import device_class

    path = tmp_path / "stopgo.csv"
    device_class("stopgo", 1).write(path)
    found = calibration_health(read_log(path))
    gyro = found["gyro"]
    assert found["grade"] == "off" and gyro["trusted"] and not gyro["used"]
    assert gyro["walk_counts_per_sqrt_s"] > gyro["walk_without_counts_per_sqrt_s"]
    assert "`auto` leaves it off" in gyro["reason"]
    assert not [w for w in found["warnings"] if w.startswith("gyroscope")]


def test_the_metrics_and_the_run_tab_say_the_grade_is_the_gyroscopes(tmp_path):
    """On the simulated highway phone `auto` grades with the gyroscope: the metrics' grade
    says so, with the bias the filter took off, and the Run tab's row names it."""
    from gpsg_viz.config import Outage, ReplayConfig, parse_method
    from gpsg_viz.logs import read_log
    from gpsg_viz.pipeline.replay import replay
    from gpsg_viz.replay_report import UNESTIMATED_LAG, grade_json, lag_json
    from gpsg_viz.simulate.devices import device_class

    path = tmp_path / "highway.csv"
    device_class("highway", 1).write(path)
    config = ReplayConfig(
        methods=(parse_method("kf"),), gps_lag_s=None, outages=(Outage(300.0, 330.0),)
    )
    done = replay(read_log(path), config)
    assert done.grade_mode == "gyro"
    grade = grade_json(done)
    assert grade["compensated"] and grade["source"] == "gyro"
    gyro = done.products[GYRO]
    assert grade["bias_deg_s"] == pytest.approx(math.degrees(gyro.bias_rad_s), abs=1e-4)
    assert grade["bias_how"] == gyro.how == "history"
    assert 0.0 < grade["bias_sigma_deg_s"] < 0.01
    # the lag, asked for, is fitted with the forward axis, which the grade hides: it says
    # it was not estimated, not that it was given
    lag = lag_json(done)
    assert lag["mode"] == "auto" and not lag["reliable"] and lag["estimate_s"] is None
    assert lag["reason"] == UNESTIMATED_LAG


def test_a_verified_gyroscope_vouches_for_an_axis_the_grade_hides():
    """An axis whose correlation (0.2) is under the filter's 0.5: alone, the filter does
    not integrate it (the speed stays through the outage); with a gyroscope the history
    verified (slope 1.0 +- 0.05) it does, and with one the check could not verify (slope
    sigma inf: a flat road) it does not."""
    n, seen = 30, 10
    accel = np.r_[np.zeros(seen), np.full(n - seen, 5.0)]  # 5 counts forward in the outage
    gps = np.r_[np.full(seen, 36.0), np.full(n - seen, np.nan)]
    params = KalmanParams(hold_when_unsure=False, zero_speed_updates=False)
    run = KalmanSpeed(KalmanSpeed.spec(params)).run

    def end_speed(gyro: GyroPitch | None) -> float:
        own = {AXIS: AxisFit(accel, 0.0, 0.1, correlation=0.2, sigma_deg=1.0)}
        if gyro is not None:
            own[GYRO] = gyro
        inputs = EpochInputs(np.arange(float(n)), accel, gps, np.isnan(gps), 0, 0.0, CPG, own=own)
        return float(run(inputs).speed_kmh[-1])

    still = np.zeros(n)
    verified = GyroPitch(still, 0.0, 1e-4, "stops", slope=1.0, slope_se=0.05)
    flat = GyroPitch(still, 0.0, 1e-4, "stops", slope=math.nan, slope_se=math.inf)
    assert verified.verified and not flat.verified
    assert end_speed(None) == pytest.approx(36.0, abs=0.5)
    assert end_speed(flat) == pytest.approx(36.0, abs=0.5)
    assert end_speed(verified) > 36.0 + 20.0  # 5 counts = 0.77 m/s^2 for ~20 s: +50 km/h


def test_the_reckoning_takes_off_the_gyroscopes_grade_only_where_the_filter_carries_it(
    tmp_path,
):
    """What integrating errs on the history is measured on the reading the filter takes:
    on the flat stop-and-go phone, where `auto` leaves the gyroscope off, the plain reading
    along the filter's axis; on the highway phone, that reading less the gyroscope's grade."""
    from gpsg_viz.calibration.hold_growth import reckoning_growth
    from gpsg_viz.calibration.products import RECKONING
    from gpsg_viz.config import ReplayConfig, parse_method
    from gpsg_viz.logs import read_log
    from gpsg_viz.pipeline.prepare import EPS_S, LogPass, build_inputs, calibrate
    from gpsg_viz.simulate.devices import device_class

    for name, carried in (("stopgo", False), ("highway", True)):
        path = tmp_path / f"{name}.csv"
        device_class(name, 1).write(path)
        log = read_log(path)
        config = ReplayConfig(methods=(parse_method("kf"),), gps_lag_s=None)
        passed = LogPass.of(log, config)
        calibration = calibrate(log, config, passed, len(passed.refits_s))
        prepared = build_inputs(log, config, passed, calibration)
        assert (prepared.grade_mode == "gyro") == carried
        time_s = log.fixes.time_s
        seen = np.where(time_s < calibration.time_s - EPS_S, prepared.inputs.gps_kmh, np.nan)
        accel = prepared.products[AXIS].accel_counts
        if carried:
            steps = np.r_[0.0, np.diff(time_s)]
            accel = accel - np.cumsum(prepared.products[GYRO].rate_counts_per_s * steps)
        expected = reckoning_growth(time_s, seen, accel, log.counts_per_g, 1.0)
        assert prepared.products[RECKONING] == expected and expected.lags_s
