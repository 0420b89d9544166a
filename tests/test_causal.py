"""Calibration is causal and the filter stops at stops: what a device in a car can know.

Everything a method uses inside an outage comes from before the outage began;
the vibration tells a standstill; the bias is found without one; the filter never
reports a negative speed and re-learns its bias where the car stands.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from conftest import SAMPLE, SHARED

from gpsg_viz.calibration.bias import least_squares_bias, stationary_bias
from gpsg_viz.calibration.calibrate import lag_search_s
from gpsg_viz.calibration.products import AXIS, BAROMETER, STANDSTILL, Standstill
from gpsg_viz.calibration.samples import SpreadSums
from gpsg_viz.calibration.standstill import StandstillDetector
from gpsg_viz.config import Outage, ReplayConfig, parse_method
from gpsg_viz.logs import AccelSamples, read_log
from gpsg_viz.method.inputs import EpochInputs
from gpsg_viz.method.kalman import KalmanSpeed
from gpsg_viz.pipeline.prepare import LogPass, calibrate
from gpsg_viz.pipeline.replay import replay
from gpsg_viz.simulate.devices import device_class

IPHONE = SHARED / "data" / "ikhyd_iphone_car" / "trip2_with_obd.csv"


def after(log, time_s: float, scale: float):
    """The log with every fix from `time_s` on made `scale` times faster, and every
    accelerometer sample from then on scaled too: a different future."""
    fixes = log.fixes
    later = fixes.time_s >= time_s
    speed = np.where(later, fixes.speed_kmh * scale, fixes.speed_kmh)
    accel = log.accel
    late_samples = np.asarray(accel.time_s) >= time_s
    counts = np.where(late_samples[:, None], np.asarray(accel.counts) * scale, accel.counts)
    samples = AccelSamples(counts, np.asarray(accel.time_s), np.asarray(accel.epoch))
    baro = log.barometer
    if baro is not None:  # and a barometer that climbs `scale` times as fast from then on
        late = baro.time_s >= time_s
        first = baro.height_m[np.argmax(late)] if late.any() else 0.0
        height = np.where(late, first + (baro.height_m - first) * scale, baro.height_m)
        baro = dataclasses.replace(baro, height_m=height)
    return dataclasses.replace(
        log, fixes=dataclasses.replace(fixes, speed_kmh=speed), accel=samples, barometer=baro
    )


def outage_scores(result, name):
    return [dataclasses.astuple(s) for s in result.methods[name].scores]


@pytest.mark.parametrize("lag", [None, 0.0])
def test_the_log_after_an_outage_changes_nothing_in_its_score(lag):
    log = read_log(SAMPLE)
    config = ReplayConfig(
        methods=(parse_method("vd:9"), parse_method("ad"), parse_method("kf")),
        outages=(Outage(60.0, 90.0),),
        gps_lag_s=lag,
    )
    base = replay(log, config)
    # The score's truth at the outage's last epoch (90 s) is the GPS reported lag s later,
    # and the reference rule compares a[p-1..p+1], so a point predicted at epoch 90 sees
    # epoch 91's accelerations (test_method_contract.py): the future starts after both.
    other = replay(after(log, 91.5 + base.gps_lag_s, 1.3), config)
    for name in ("sensor", "vd9", "ad", "kf"):
        assert outage_scores(base, name) == outage_scores(other, name), name
    # ...while the same change from before the outage's start is seen in it
    changed = replay(after(log, 40.0, 1.3), config)
    assert outage_scores(changed, "kf") != outage_scores(base, "kf")


@pytest.mark.skipif(not IPHONE.exists(), reason="../shared/data is not here")
def test_a_phone_log_after_an_outage_changes_nothing_in_its_score():
    """Forward axis, gravity and lag estimated (`--forward auto`): from before the outage."""
    log = read_log(IPHONE)
    config = ReplayConfig(
        methods=(parse_method("kf"),),
        outages=(Outage(60.0, 90.0),),
        gps_lag_s=None,
        forward_axis="auto",
        start_s=0.0,
    )
    base = replay(log, config)
    other = replay(after(log, 91.5 + base.gps_lag_s, 0.7), config)
    assert base.forward is not None and base.lag is not None
    np.testing.assert_array_equal(base.forward_vector, other.forward_vector)
    assert base.gps_lag_s == other.gps_lag_s
    # the filter's own axis and the barometer's delay, cabin and noise: from before it too
    assert base.rotation is not None
    np.testing.assert_array_equal(base.rotation.vector, other.rotation.vector)
    baro, other_baro = base.products[BAROMETER], other.products[BAROMETER]
    for name in ("delay_s", "kappa", "noise_m"):
        assert getattr(baro, name) == getattr(other_baro, name), name
    assert base.products[AXIS].sigma_deg == other.products[AXIS].sigma_deg
    assert baro.delay_s == pytest.approx(3.0, abs=0.05)  # 3 epochs late
    assert 0.05 < baro.kappa < 0.3
    assert outage_scores(base, "kf") == outage_scores(other, "kf")
    # ...while the barometer's change before the outage is seen in it
    earlier = replay(after(log, 40.0, 0.7), config)
    assert earlier.products[BAROMETER].noise_m != baro.noise_m


def test_the_lag_search_fits_the_history():
    assert lag_search_s(20.0) == 5.0
    assert lag_search_s(2.0) == 1.0
    assert lag_search_s(74.0) == 10.0
    assert lag_search_s(math.inf) == 10.0
    # fitted with the axis (a phone): an eighth
    assert lag_search_s(20.0, joint=True) == 2.5
    assert lag_search_s(74.0, joint=True) == 9.25
    assert lag_search_s(math.inf) == 10.0


def test_least_squares_bias_without_a_standstill():
    """A car that starts moving: a[k] = true acceleration + 1.3 counts; GPS the true speed."""
    rng = np.random.default_rng(3)
    n = 200
    time_s = np.arange(n, dtype=float)
    true_counts = 4.0 * np.sin(time_s / 9.0)  # counts of 9.81/64 m/s^2
    speed_kmh = 40.0 + np.concatenate([[0.0], np.cumsum(true_counts[1:])]) * 9.81 / 64 * 3.6
    accel = true_counts + 1.3 + rng.normal(0.0, 0.5, n)
    assert stationary_bias(accel, speed_kmh, 0).how == "none"  # it never stands
    bias = least_squares_bias(accel, speed_kmh, time_s, 0, 64.0)
    assert bias is not None and bias.how == "least squares"
    assert bias.counts == pytest.approx(1.3, abs=3 * bias.sigma_counts)
    assert 0.0 < bias.sigma_counts < 0.1  # 0.5 / sqrt(199) = 0.035
    # the GPS seen only in the first 50 s: the estimate uses those alone
    seen = np.where(time_s < 50, speed_kmh, np.nan)
    early = least_squares_bias(accel, seen, time_s, 0, 64.0)
    assert early.last_epoch == 49 and early.sigma_counts > bias.sigma_counts


def test_spread_sums_equal_the_per_epoch_standard_deviation():
    rng = np.random.default_rng(0)
    counts = rng.normal(0.0, [1.0, 2.0, 0.5], (60, 3))
    epoch = np.repeat([0, 1, 1, 2, 4, 4], 10)  # epoch 3 has none
    sums = SpreadSums(5)
    sums.add(counts[:25], epoch[:25])  # two blocks, epoch 1's samples split between them
    sums.add(counts[25:], epoch[25:])
    spread = sums.spread_counts()
    for k in (0, 1, 2, 4):
        own = counts[epoch == k]
        assert spread[k] == pytest.approx(np.sqrt(own.var(axis=0).sum()))
    assert math.isnan(spread[3]) and sums.count.tolist() == [10, 20, 10, 0, 20]


def test_one_sample_a_fix_spreads_over_the_fixes_before():
    """An accelerometer read once a fix: the spread of each epoch's and the 2 before's
    samples, by hand (the first epochs' windows are short, and say so in their count)."""
    counts = np.array([[0.0, 0, 64], [0.0, 0, 64], [3.0, 0, 64], [3.0, 0, 64], [0.0, 4, 64]])
    sums = SpreadSums(5)
    sums.add(counts, np.arange(5))
    spread, count = sums.trailing(3)
    assert count.tolist() == [1, 2, 3, 3, 3]
    assert math.isnan(spread[0]) and spread[1] == 0.0  # two alike
    assert spread[2] == pytest.approx(np.sqrt(counts[:3].var(axis=0).sum()))
    assert spread[4] == pytest.approx(np.sqrt(counts[2:5].var(axis=0).sum()))


def test_a_once_a_fix_accelerometer_has_a_stop_detector(tmp_path):
    """The accel1hz class: one sample an epoch had no spread, and the detector was off, so
    stops inside outages went unseen; over five fixes a standing car's readings stay put."""
    path = tmp_path / "accel1hz.csv"
    device_class("accel1hz", 1, duration_s=200.0).write(path)
    log = read_log(str(path))
    config = ReplayConfig(methods=(parse_method("kf"),), gps_lag_s=None)
    passed = LogPass.of(log, config)
    calibration = calibrate(log, config, passed, len(passed.refits_s))
    stops = passed.standstill(log, calibration)
    assert stops.on
    gps_standing = log.fixes.speed_kmh < 0.5
    assert stops.mask[gps_standing].mean() > 0.5 and stops.mask[~gps_standing].mean() < 0.05


def test_standstill_is_little_vibration():
    detector = StandstillDetector(max_spread_g=0.02, min_samples=4, min_epochs=1)
    spread = np.array([0.5, 1.2, 1.3, 2.7, 0.2, np.nan])
    found = detector.fit(spread, np.array([25, 25, 25, 25, 3, 0]), 64.0)
    assert found.threshold_counts == pytest.approx(1.28)
    # 1.3 > 1.28: moving; 0.2 but 3 samples: unknown, not standing
    assert found.mask.tolist() == [True, True, False, False, False, False]


def test_a_standstill_needs_two_still_epochs_in_a_row():
    """A moving car's vibration dips under the threshold now and then, one epoch at a time."""
    spread = np.array([0.5, 0.6, 2.0, 1.0, 2.1, 0.4, 0.4, 0.4])
    found = StandstillDetector().fit(spread, np.full(spread.size, 10), 64.0)
    assert found.mask.tolist() == [False, True, False, False, False, False, True, True]


def test_the_filter_stops_at_a_stop_in_an_outage_and_relearns_its_bias():
    """Outage from epoch 10; the car stops at 20-29. The filter starts with a bias 1 count
    off, drifts, then reads 0 at the stop and takes the standing reading as its bias."""
    n = 40
    time_s = np.arange(n, dtype=float)
    true_bias = 0.8
    accel = np.full(n, true_bias)  # no true acceleration at all: only the bias
    gps = np.full(n, 30.0)
    gps[20:30] = 0.0
    accel[19] += -30.0 / 3.6 / (9.81 / 64)  # the braking that stops the car at 20
    accel[30] += 30.0 / 3.6 / (9.81 / 64)  # and sets it going again
    outage = time_s >= 10
    standstill = np.zeros(n, dtype=bool)
    standstill[20:30] = True
    own = {STANDSTILL: Standstill(standstill)}
    inputs = EpochInputs(time_s, accel, gps, outage, 0, true_bias - 1.0, 64.0, 0.1, own=own)
    trace = KalmanSpeed(KalmanSpeed.spec()).run(inputs)
    assert np.all(trace.speed_kmh >= 0.0)
    assert np.all(np.abs(trace.speed_kmh[20:30]) < 0.5)  # held at the stop
    assert abs(trace.extras["bias_counts"][29] - true_bias) < 0.1  # learnt while standing
    assert [e.epoch for e in trace.events if e.kind == "standstill"] == [20]
    # without the updates, the bias error of 1 count stays and so does the drift
    plain = KalmanSpeed(
        KalmanSpeed.spec(dataclasses.replace(KalmanSpeed.params_type(), zero_speed_updates=False))
    ).run(inputs)
    assert abs(plain.speed_kmh[39] - 30.0) > 3 * abs(trace.speed_kmh[39] - 30.0)


IPHONE_SAMPLE = SHARED / "data" / "ikhyd_iphone_car" / "sample_trip.csv"


@pytest.mark.skipif(not IPHONE_SAMPLE.exists(), reason="../shared/data is not here")
def test_the_filter_takes_the_rotation_axis_the_thesis_methods_the_regression_one():
    """sample_trip turns nowhere in its first 47 s: the regression's axis is 45 degrees
    off there (r 0.95); the rotation's is within a few degrees of the one the whole drive
    gives. The thesis's methods keep the regression's (their figures stay), the filter
    steps along the rotation's."""
    log = read_log(IPHONE_SAMPLE)
    methods = (parse_method("vd:9"), parse_method("kf"))
    whole = replay(log, ReplayConfig(methods=methods, gps_lag_s=None))
    early = replay(log, ReplayConfig(methods=methods, gps_lag_s=None, outages=(Outage(47.1),)))

    def angle_deg(u, v):
        return math.degrees(math.acos(min(1.0, abs(float(u @ v)))))

    assert angle_deg(early.forward_vector, whole.rotation.vector) > 30.0
    assert angle_deg(early.rotation.vector, whole.rotation.vector) < 6.0
    assert early.products[AXIS].sigma_deg < 5.0  # trusted
    kf = KalmanSpeed(KalmanSpeed.spec())
    own = early.inputs_of("kf")
    np.testing.assert_array_equal(early.methods["kf"].trace.speed_kmh, kf.run(own).speed_kmh)
    assert not np.allclose(early.inputs.accel_counts, own.accel_counts)
    assert early.inputs_of("vd9") is early.inputs  # the thesis's methods: the shared inputs


def test_a_once_a_fix_spread_the_history_does_not_vouch_for_is_not_used():
    """The shipped thesis drive (1 Hz, whole counts): its readings over five fixes put the
    motion's quietest under the prior, so the history does not vouch for them, and the
    detector stays off, as it was (kf's sweep of the drive: 2.76 km/h mean; with them,
    2.87)."""
    log = read_log(str(SAMPLE))
    config = ReplayConfig(methods=(parse_method("kf"),), gps_lag_s=None)
    passed = LogPass.of(log, config)
    assert passed.spread_epochs == 5
    calibration = calibrate(log, config, passed, len(passed.refits_s))
    stops = passed.standstill(log, calibration)
    assert not stops.on and stops.reason.startswith("off: one sample a fix")
