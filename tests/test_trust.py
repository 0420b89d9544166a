"""Knowing when not to trust itself: the stop detector against the log's own history, stops
that never contradict the speed known, the bias's honest wander, and the filter holding
GPS where holding is expected to err less than it does."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from gpsg_viz.calibration.bias import bias_walk
from gpsg_viz.calibration.hold_growth import LAGS_S, HoldGrowth, hold_growth, reckoning_growth
from gpsg_viz.calibration.products import (
    AXIS,
    HOLD,
    RECKONING,
    STANDSTILL,
    AxisFit,
    Standstill,
)
from gpsg_viz.calibration.standstill import StandstillDetector
from gpsg_viz.method.inputs import EpochInputs
from gpsg_viz.method.kalman import KalmanParams, KalmanSpeed
from gpsg_viz.units import GRAVITY_MS2

UNIT_CPG = 9.81  # 1 count = 1 m/s^2


DEFAULTS = KalmanParams()


def run(inputs: EpochInputs, params: KalmanParams = DEFAULTS):
    return KalmanSpeed(KalmanSpeed.spec(params)).run(inputs)


# --- the stop detector's threshold, from the history -------------------------------------


def vibration(standing: int, moving: int, stand_counts: float, move_counts: float, seed=0):
    """Per-epoch spreads of `standing` then `moving` epochs, and their GPS speeds."""
    rng = np.random.default_rng(seed)
    spread = np.r_[rng.normal(stand_counts, 0.05, standing), rng.normal(move_counts, 0.05, moving)]
    gps = np.r_[np.zeros(standing), np.full(moving, 30.0)]
    return spread, np.full(spread.size, 10), gps


def test_the_prior_stays_where_the_motion_lies_above_it():
    spread, count, gps = vibration(20, 60, 0.7, 3.0)
    found = StandstillDetector().threshold(spread, count, gps, 64.0)
    assert found.counts == pytest.approx(1.28) and found.sure
    assert "under the motion's" in found.reason


def test_a_smooth_car_on_a_coarse_sensor_turns_the_detector_off():
    """The thesis's device: moving at 0.9 counts of spread, under the 1.28 of 0.02 g, and
    no stop seen: nothing tells a stop apart, the detector is off and says why."""
    spread, count, gps = vibration(0, 60, 0.0, 0.9)
    threshold = StandstillDetector().threshold(spread, count, gps, 64.0)
    assert math.isnan(threshold.counts) and threshold.reason.startswith("off:")
    found = StandstillDetector().fit(spread, count, 64.0, threshold)
    assert not found.mask.any() and not found.on


def test_the_threshold_drops_to_the_motions_quietest_where_the_stops_lie_below():
    spread, count, gps = vibration(30, 60, 0.3, 0.9)
    threshold = StandstillDetector().threshold(spread, count, gps, 64.0)
    assert threshold.counts == pytest.approx(np.quantile(spread[30:], 0.05))
    assert 0.3 < threshold.counts < 0.9 and not threshold.sure  # a doubtful detector


def test_too_few_samples_per_epoch_say_so():
    spread, _, gps = vibration(20, 60, 0.7, 3.0)
    threshold = StandstillDetector().threshold(spread, np.ones(80), gps, 64.0)
    assert math.isnan(threshold.counts) and "samples per epoch" in threshold.reason


# --- stops that never contradict the speed known -----------------------------------------


def inputs_with(accel, gps, standing, outage=None, own=None, cpg=UNIT_CPG):
    n = len(accel)
    mask = np.zeros(n, dtype=bool) if outage is None else np.asarray(outage)
    products = {STANDSTILL: Standstill(np.asarray(standing, dtype=bool)), **(own or {})}
    return EpochInputs(
        np.arange(float(n)),
        np.asarray(accel, float),
        np.asarray(gps, float),
        mask,
        0,
        0.0,
        cpg,
        own=products,
    )


def test_no_zero_speed_update_where_gps_sees_the_car_move():
    """The vibration says standing at 33 km/h (a smooth car): GPS says it moves, so the
    filter neither stops nor rejects the next GPS speeds (it did: "GPS 27.78 rejected")."""
    n = 12
    inputs = inputs_with([0.0] * n, [33.0] * n, [False] * 3 + [True] * 9)
    trace = run(inputs)
    assert not [e for e in trace.events if e.kind in ("standstill", "gated")]
    np.testing.assert_allclose(trace.speed_kmh, 33.0, atol=0.01)


def test_inside_an_outage_a_stop_needs_a_speed_that_fits_one():
    """GPS withheld at a steady 60 km/h: the vibration's "stop" is not believed where the
    filter's own speed is far above `standstill_max_speed_kmh` and 3 sigma; at a real
    stop (the speed integrated down to 0) it is."""
    n = 20
    outage = [False] * 5 + [True] * 15
    gps = [60.0] * 5 + [math.nan] * 15
    cruising = inputs_with([0.0] * n, gps, [False] * 8 + [True] * 12, outage, cpg=64.0)
    params = KalmanParams(hold_when_unsure=False)
    assert run(cruising, params).speed_kmh[-1] == pytest.approx(60.0, abs=0.5)
    braking = [0.0] * 5 + [-60 / 3.6 / 5 * 64 / 9.81] * 5 + [0.0] * 10  # 60 -> 0 in 5 s
    stopping = inputs_with(braking, gps, [False] * 11 + [True] * 9, outage, cpg=64.0)
    trace = run(stopping, params)
    assert [e.epoch for e in trace.events if e.kind == "standstill"] == [11]
    assert abs(trace.speed_kmh[-1]) < 0.5


def test_a_detector_the_history_does_not_vouch_for_needs_a_speed_near_a_stop():
    """The thesis's smooth car: the detector's threshold is the motion's own quietest, and
    it calls the car standing at 22 km/h in an outage. Vouched for, a stop under 25 km/h
    is believed (a drifted filter meeting a real stop); doubtful, only under 5 km/h."""
    n = 12
    outage = [False] * 4 + [True] * 8
    gps = [22.0] * 4 + [math.nan] * 8
    standing = np.array([False] * 6 + [True] * 6)
    params = KalmanParams(hold_when_unsure=False)
    sure = inputs_with([0.0] * n, gps, standing, outage, cpg=64.0)
    assert run(sure, params).speed_kmh[-1] == pytest.approx(0.0, abs=0.5)
    doubtful = inputs_with([0.0] * n, gps, standing, outage, cpg=64.0)
    doubtful = dataclasses.replace(doubtful, own={STANDSTILL: Standstill(standing, sure=False)})
    assert run(doubtful, params).speed_kmh[-1] == pytest.approx(22.0, abs=0.5)


# --- how far the speed moves in t seconds, and the filter holding ------------------------


def test_hold_growth_is_the_rms_change_of_the_speed_over_each_lag():
    """A speed rising 1 km/h a second: over a lag of L s it changes by L km/h exactly."""
    time_s = np.arange(200.0)
    growth = hold_growth(time_s, time_s * 1.0, 1.0)
    assert growth.lags_s == LAGS_S[: len(growth.lags_s)] and len(growth.lags_s) >= 6
    np.testing.assert_allclose(growth.rms_kmh, growth.lags_s)
    assert growth.at(3.0) == pytest.approx(3.0)  # between the lags: linear
    assert growth.at(0.5) == pytest.approx(0.5)
    last = growth.lags_s[-1]
    assert math.isnan(growth.at(2 * last))  # past the last lag measured: not known


def test_a_short_history_measures_no_long_hold():
    """20 s standing: holding errs 0 over 1-8 s, and nothing is known of 30 s (the car may
    pull away): a filter must not yield to a hold the history cannot vouch for."""
    time_s = np.arange(20.0)
    growth = hold_growth(time_s, np.zeros(20), 1.0)
    assert growth.at(1.0) == 0.0
    assert math.isnan(growth.at(30.0))


def test_hold_growth_sees_only_the_history():
    time_s = np.arange(100.0)
    seen = np.where(time_s < 50, 40.0, np.nan)  # a steady 40 km/h, then the refit
    growth = hold_growth(time_s, seen, 1.0)
    assert growth.rms_kmh and max(growth.rms_kmh) == 0.0


def test_the_bias_walk_is_the_wander_of_what_gps_does_not_explain():
    """Reading the GPS speed changes exactly, plus a bias that steps 2 counts every 30 s:
    changes of 2 over 30 s spans, a walk of 2 / sqrt(30); no wander, no walk."""
    time_s = np.arange(181.0)
    gps_kmh = np.full(time_s.size, 50.0)
    steady = np.full(time_s.size, 0.5)
    assert bias_walk(steady, gps_kmh, time_s, 0, UNIT_CPG) == pytest.approx(0.0, abs=1e-9)
    stepping = 0.5 + 2.0 * np.floor((time_s - 1) / 30.0)
    walk = bias_walk(stepping, gps_kmh, time_s, 0, UNIT_CPG)
    assert walk == pytest.approx(2.0 / math.sqrt(30.0), rel=0.02)


def test_the_filter_holds_gps_where_holding_errs_less_than_it_would():
    """Through an outage on a steady road (holding errs 0.5 km/h at any lag) where the
    reading moves by a count (a grade the filter learnt as bias, now changed), the
    filter, unsure of a bias that wanders, reports the last GPS speed from the epoch its
    own sigma passes holding's, and says so once, with both numbers."""
    n = 40
    outage = [False] * 10 + [True] * 30
    growth = HoldGrowth(LAGS_S, (0.5,) * len(LAGS_S))
    axis = AxisFit(np.full(n, 0.3), 0.0, 1.0, walk_counts_per_sqrt_s=0.5)
    accel = [0.3] * 10 + [1.3] * 30
    own = {HOLD: growth, AXIS: axis}
    inputs = inputs_with(accel, [72.0] * 10 + [math.nan] * 30, [False] * n, outage, own)
    trace = run(inputs)
    held = [e for e in trace.events if e.kind == "held"]
    assert len(held) == 1
    first = held[0]
    assert first.sigma_kmh > first.threshold_kmh == pytest.approx(0.5)
    assert first.epoch >= 10 and first.held_s > 0
    np.testing.assert_allclose(trace.speed_kmh[first.epoch :], 72.0)
    assert trace.speed_kmh[first.epoch - 1] != 72.0  # the filter's own before it
    assert "the last GPS speed held" in first.describe()
    sure = run(inputs, KalmanParams(hold_when_unsure=False))
    assert abs(sure.speed_kmh[-1] - 72.0) > 50.0  # the count integrated for 30 s
    assert not [e for e in sure.events if e.kind == "held"]


def test_the_reckoning_growth_is_what_integrating_from_the_window_before_errs():
    """A steady 72 km/h read with a bias that drifts beta counts a second: the bias of the
    30 s before t is the drift's at t - 15 s (the epoch's reading counts for the second
    before it: t - 14.5), so carrying the speed L s on errs c beta (L^2 / 2 + L W / 2),
    the same from every t; an exact reading, nothing."""
    time_s = np.arange(601.0)
    gps_kmh = np.full(time_s.size, 72.0)
    beta, cpg = 0.01, 64.0
    growth = reckoning_growth(time_s, gps_kmh, beta * time_s, cpg, 1.0)
    c = GRAVITY_MS2 / cpg
    for lag, rms in zip(growth.lags_s, growth.rms_kmh, strict=True):
        assert rms == pytest.approx(c * beta * (lag * lag / 2 + lag * 30.0 / 2) * 3.6)
    exact = reckoning_growth(time_s, gps_kmh, np.full(time_s.size, 0.4), cpg, 1.0)
    assert exact.lags_s == LAGS_S and max(exact.rms_kmh) == pytest.approx(0.0, abs=1e-9)


def test_a_drive_on_which_integrating_erred_less_than_holding_is_integrated():
    """The outage of the test above, where the filter's own sigma passes holding's: with
    the history saying integrating erred less than holding at every lag (0.2 against 0.5
    km/h), the filter integrates on, and holds where the history says it erred more."""
    n = 40
    outage = [False] * 10 + [True] * 30
    growth = HoldGrowth(LAGS_S, (0.5,) * len(LAGS_S))
    axis = AxisFit(np.full(n, 0.3), 0.0, 1.0, walk_counts_per_sqrt_s=0.5)
    accel = [0.3] * 10 + [1.3] * 30
    gps = [72.0] * 10 + [math.nan] * 30
    for reckoning, holds in ((0.2, False), (0.8, True)):
        measured = HoldGrowth(LAGS_S, (reckoning,) * len(LAGS_S))
        own = {HOLD: growth, AXIS: axis, RECKONING: measured}
        trace = run(inputs_with(accel, gps, [False] * n, outage, own))
        held = [e for e in trace.events if e.kind == "held"]
        assert bool(held) == holds
        assert (abs(trace.speed_kmh[-1] - 72.0) > 50.0) == (not holds)


def test_the_bias_from_a_short_history_of_a_drive_that_starts_moving():
    """The first window of a drive that starts moving had 9 fix intervals behind it and ran
    on bias 0 with a 5-count sigma (10 were needed): 1.3 counts for 30 s is 21.5 km/h. Five
    intervals now give the least-squares bias, with the sigma of their spread."""
    from gpsg_viz.calibration.bias import least_squares_bias

    rng = np.random.default_rng(3)
    time_s = np.arange(7.0)
    gps_kmh = 30.0 + 3.6 * np.cumsum(np.r_[0.0, rng.normal(0.0, 0.3, 6)])  # m/s steps
    dv_counts = np.r_[np.nan, np.diff(gps_kmh) / 3.6 * 64.0 / 9.81]
    accel = 1.3 + dv_counts + rng.normal(0.0, 0.2, 7)
    found = least_squares_bias(accel, gps_kmh, time_s, 0, 64.0)
    assert found is not None and found.how == "least squares"
    assert abs(found.counts - 1.3) < 3 * found.sigma_counts < 0.6
    assert least_squares_bias(accel[:5], gps_kmh[:5], time_s[:5], 0, 64.0) is None  # 4


def test_the_axis_heading_sigma_enters_the_speed_variance_as_the_lateral_leak():
    """In an outage, a heading known to sigma reads sin(sigma) of the lateral acceleration as
    forward: a steady 2 m/s^2 bend for 20 s at 3 degrees adds (sin 3deg * 2 * 20)^2 (m/s)^2
    to var(v) on top of the filter's own, summed with its sign (a bend back cancels it), and
    a GPS speed takes it away."""
    n, sigma_deg = 31, 3.0
    outage = [False] * 11 + [True] * 20
    gps = [50.0] * 11 + [math.nan] * 20
    lateral = np.r_[np.zeros(11), np.full(20, 2.0)]  # counts = m/s^2 (UNIT_CPG)
    axis = AxisFit(np.zeros(n), 0.0, 0.1, sigma_deg=sigma_deg)
    plain = run(inputs_with(np.zeros(n), gps, [False] * n, outage, {AXIS: axis}))
    leaky = dataclasses.replace(axis, lateral_counts=lateral)
    bend = run(inputs_with(np.zeros(n), gps, [False] * n, outage, {AXIS: leaky}))
    leak_ms = math.sin(math.radians(sigma_deg)) * 2.0 * 20.0
    own = plain.extras["speed_var_kmh2"][-1]
    assert bend.extras["speed_var_kmh2"][-1] == pytest.approx(own + (leak_ms * 3.6) ** 2)
    assert bend.extras["speed_var_kmh2"][10] == pytest.approx(plain.extras["speed_var_kmh2"][10])
    back = dataclasses.replace(axis, lateral_counts=np.r_[np.zeros(11), [2.0, -2.0] * 10])
    there_and_back = run(inputs_with(np.zeros(n), gps, [False] * n, outage, {AXIS: back}))
    assert there_and_back.extras["speed_var_kmh2"][-1] == pytest.approx(own)
    np.testing.assert_allclose(bend.speed_kmh, plain.speed_kmh)  # the variance alone moves
