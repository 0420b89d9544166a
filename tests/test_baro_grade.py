"""The barometer's grade (gpsg_viz.calibration.grade.barometer) and how the filter takes it: the
window from the height's noise, the delay and the cabin's pressure found on a drive with
GPS, and the filter settled behind by that delay."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gpsg_viz.calibration.grade.barometer import (
    MAX_SPAN_INTERVALS,
    BaroGrade,
    BaroGradeParams,
    delay_span_intervals,
    estimate_baro_delay,
    height_noise_m,
    span_sums,
    window_for_noise,
)
from gpsg_viz.calibration.products import BAROMETER, STANDSTILL, Barometer, Standstill
from gpsg_viz.method.inputs import EpochInputs
from gpsg_viz.method.kalman import KalmanParams, KalmanSpeed

G = 9.81
CPG = 64.0


def test_tracker_grade_by_hand() -> None:
    # 10 m a step over a 20 m window: at 30 m the pair 20 m behind is (10 m, 0.1 m)
    tracker = BaroGrade(BaroGradeParams(window_m=20.0))
    assert tracker.update(0.0, 0.0) == 0.0
    assert tracker.update(10.0, 0.1) == 0.0  # 10 m: not a window yet
    assert tracker.update(10.0, 0.4) == pytest.approx(0.4 / 20.0)
    assert tracker.update(10.0, 0.9) == pytest.approx((0.9 - 0.1) / 20.0)
    assert tracker.update(0.0, 1.3) == pytest.approx((0.9 - 0.1) / 20.0)  # standing: held
    assert tracker.update(10.0, 1.8) == pytest.approx((1.8 - 0.4 - 0.4) / 20.0)  # less the drift
    assert BaroGrade(BaroGradeParams(window_m=1.0)).update(1.0, 1.0) == 0.0  # one reading
    steep = BaroGrade(BaroGradeParams(window_m=10.0))
    steep.update(0.0, 0.0)
    assert steep.update(10.0, 5.0) == 0.15  # clipped: no road is steeper


def test_a_standing_cars_barometer_drift_is_no_grade() -> None:
    """Standing (or creeping under window_m / max_epochs a step), the grade is held while
    the height drifts; moving off, the window starts from the last height read standing,
    so the drift is not read as a climb either."""
    tracker = BaroGrade(BaroGradeParams(window_m=10.0, max_epochs=30))
    for i in range(3):
        tracker.update(0.0 if i == 0 else 5.0, 0.25 * i)  # 5 % over 10 m
    assert tracker.grade == pytest.approx(0.05)
    for i in range(1, 9):  # 8 s standing, the barometer up 0.04 m/s
        assert tracker.update(0.0, 0.5 + 0.04 * i) == pytest.approx(0.05)
    assert tracker.update(0.3, 0.9) == pytest.approx(0.05)  # creeping: 0.3 m < 10 m / 30
    top = 0.9
    tracker.update(5.0, top + 0.25)
    assert tracker.update(5.0, top + 0.5) == pytest.approx(0.5 / 10.3)  # the drift left out


def test_height_noise_and_the_window_it_allows() -> None:
    rng = np.random.default_rng(0)
    ramp = np.linspace(0.0, 12.0, 400)  # a steady climb: no second difference
    for sigma in (0.02, 0.1):
        estimate = height_noise_m(ramp + rng.normal(0.0, sigma, ramp.size))
        assert estimate == pytest.approx(sigma, rel=0.15)
    assert math.isnan(height_noise_m(np.arange(9.0)))
    # the window holds the height's noise to 0.25 % of grade, within 10-40 m
    assert window_for_noise(0.05) == pytest.approx(20.0)
    assert window_for_noise(0.01) == 10.0
    assert window_for_noise(0.3) == 40.0
    assert window_for_noise(math.nan) == 40.0


def hilly_drive(
    delay_s: int = 3,
    kappa: float = 0.15,
    bias_counts: float = 0.5,
    seed: int = 0,
    baro_noise_m: float = 0.02,
):
    """1 Hz: stop-and-go over a road rising and falling 5 m every 400 m, the forward
    reading dv/dt + g sin(grade) + bias, the barometer the road's height `delay_s` late
    plus kappa v^2 / 2g (the cabin's), both with noise (the barometer's `baro_noise_m`)."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, 300.0)
    cycle = np.r_[np.linspace(0.0, 14.0, 12), np.full(20, 14.0), np.linspace(14.0, 0.0, 10)]
    v = np.resize(np.r_[cycle, np.zeros(6)], t.size)  # m/s
    s = np.r_[0.0, np.cumsum(0.5 * (v[1:] + v[:-1]))]
    height = 5.0 * np.sin(2.0 * np.pi * s / 400.0)
    grade = np.r_[0.0, np.diff(height) / np.maximum(np.diff(s), 1e-9)]
    dv = np.r_[0.0, np.diff(v)]
    accel = (dv + G * grade / np.sqrt(1 + grade**2)) * CPG / G + bias_counts
    accel += rng.normal(0.0, 0.3, t.size)
    seen = height + kappa * v**2 / (2 * G)
    baro = np.r_[np.full(delay_s, seen[0]), seen[: t.size - delay_s]]
    baro = baro + rng.normal(0, baro_noise_m, t.size)
    return t, v * 3.6, accel, baro, height


def test_delay_and_cabin_found_on_a_hilly_drive() -> None:
    t, gps_kmh, accel, baro, _ = hilly_drive()
    found = estimate_baro_delay(t, gps_kmh, accel, baro, CPG)
    assert found.delay_s == 3.0
    assert found.kappa == pytest.approx(0.15, abs=0.03)
    assert found.gain == pytest.approx(1.0, abs=0.1)
    assert found.fit > 0.9
    prompt = estimate_baro_delay(*hilly_drive(delay_s=0, kappa=0.0)[:4], CPG)
    assert prompt.delay_s == 0.0 and abs(prompt.kappa) < 0.03
    # the history only: NaN GPS is no interval, and too few of them say nothing
    unseen = np.where(t < 15.0, gps_kmh, np.nan)
    assert math.isnan(estimate_baro_delay(t, unseen, accel, baro, CPG).delay_s)


def test_the_delay_fits_climb_rates_over_as_many_intervals_as_the_noise_wants() -> None:
    # sqrt(2) noise / 0.05 m/s, rounded up, 1 to 5 intervals
    assert delay_span_intervals(0.025) == 1  # the iPhones' altimeter: one second
    assert delay_span_intervals(0.06) == 2  # 1.7
    assert delay_span_intervals(0.12) == 4  # 3.4
    assert delay_span_intervals(0.5) == MAX_SPAN_INTERVALS
    assert delay_span_intervals(math.nan) == 1
    # a barometer noisy at 0.15 m: its one-second climb rates are noise of 0.2 m/s, and
    # the fit at one interval says nothing; over the span its noise allows, it finds both
    t, gps_kmh, accel, baro, _ = hilly_drive(delay_s=2, kappa=0.1, baro_noise_m=0.15)
    one = estimate_baro_delay(t, gps_kmh, accel, baro, CPG, span_intervals=1)
    assert one.fit < 0.9 * estimate_baro_delay(t, gps_kmh, accel, baro, CPG).fit
    found = estimate_baro_delay(t, gps_kmh, accel, baro, CPG)
    assert found.delay_s == 2.0 and found.kappa == pytest.approx(0.1, abs=0.03)
    # the same rates over one interval, summed by hand: the span's sums of each
    assert list(span_sums(np.array([1.0, 2.0, np.nan, 4.0, 5.0]), 2)[[0, 3]]) == [3.0, 9.0]
    assert np.isnan(span_sums(np.array([1.0, 2.0, np.nan, 4.0]), 2)[1:3]).all()


def test_a_flat_road_says_nothing_of_the_delay() -> None:
    t, gps_kmh, accel, _, _ = hilly_drive()
    flat = np.random.default_rng(1).normal(0.0, 0.02, t.size)
    found = estimate_baro_delay(t, gps_kmh, accel - 0.0, flat, CPG)
    assert math.isnan(found.delay_s) and math.isnan(found.kappa)
    assert found.fit < 0.5


# --- the filter with it --------------------------------------------------------------------

EXACT = KalmanParams(  # no process noise, the bias known: the speed is the arithmetic's alone
    accel_noise_counts=0.0,
    bias_walk_counts_per_sqrt_s=0.0,
    initial_bias_sigma_counts=0.0,
    zero_speed_updates=False,
)


def grade_step_inputs(delay_s: int, theta: float = 0.05, v_ms: float = 10.0) -> EpochInputs:
    """36 km/h throughout; flat to t = 20 s, then a constant grade theta; GPS withheld from
    t = 10 s; the barometer reads the road's height delay_s late (noise 0.01 m: 10 m
    windows, one epoch at 10 m/s)."""
    n = 41
    t = np.arange(float(n))
    on_slope = t > 20.0
    height = np.where(on_slope, (t - 20.0) * v_ms * theta, 0.0)
    baro = np.r_[np.zeros(delay_s), height[: n - delay_s]]
    accel = np.where(on_slope, math.sin(math.atan(theta)) * CPG, 0.0)  # dv/dt = 0
    gps = np.full(n, v_ms * 3.6)
    outage = t >= 10.0
    return EpochInputs(
        t,
        accel,
        gps,
        outage,
        0,
        0.0,
        CPG,
        own={BAROMETER: Barometer(baro, delay_s=float(delay_s), noise_m=0.01)},
    )


def run(inputs: EpochInputs, params: KalmanParams):
    return KalmanSpeed(KalmanSpeed.spec(params)).run(inputs)


def test_the_filter_settled_behind_a_late_barometer_keeps_the_speed_on_a_hill() -> None:
    """A barometer 3 s late: each epoch is filtered with the grade of its own time, so the
    climb's g sin(grade) is taken off exactly once its height is read. The speed reported
    on the hill's first 3 s is the flat road's carried on (the grade not read yet): each
    second 3.6 * 9.81 * sin(atan 0.05) = 1.764 km/h fast; from then on, 36 km/h exactly.
    Taken as it comes, those 3 s are never undone: 5.3 km/h too fast, and the grade,
    divided by that faster distance, no longer cancels the reading."""
    step_kmh = 3.6 * G * math.sin(math.atan(0.05))
    inputs = grade_step_inputs(3)
    settled = run(inputs, EXACT)
    np.testing.assert_allclose(settled.speed_kmh[:21], 36.0, atol=1e-9)
    np.testing.assert_allclose(settled.speed_kmh[21:24], 36.0 + step_kmh * np.arange(1, 4))
    np.testing.assert_allclose(settled.speed_kmh[24:], 36.0, atol=1e-9)
    assert settled.extras["grade_percent"][-1] == pytest.approx(5.0)
    prompt = run(inputs, KalmanParams(**{**vars(EXACT), "baro_delay_s": 0.0}))
    np.testing.assert_allclose(prompt.speed_kmh[:21], 36.0, atol=1e-9)
    assert prompt.speed_kmh[23] == pytest.approx(36.0 + 3 * step_kmh)
    assert abs(prompt.speed_kmh[-1] - 36.0) > 4.0
    # a barometer on time is the filter of before: the delay of 0 changes nothing
    np.testing.assert_allclose(run(grade_step_inputs(0), EXACT).speed_kmh, 36.0, atol=1e-9)


def test_the_filter_takes_the_cabins_pressure_out_of_the_height() -> None:
    """Speeding up at 1 m/s^2 on a flat road, the barometer reads 0.15 v^2 / 2g: 3.06 m at
    20 m/s. Taken out, the grade stays 0 and the speed is the integral of the reading."""
    n = 31
    t = np.arange(float(n))
    v = np.minimum(t, 20.0)
    accel = np.r_[0.0, np.diff(v)] * CPG / G
    baro = 0.15 * v**2 / (2 * G)
    inputs = EpochInputs(
        t,
        accel,
        np.zeros(n),
        t >= 1.0,
        0,
        0.0,
        CPG,
        own={BAROMETER: Barometer(baro, delay_s=0.0, kappa=0.15, noise_m=0.01)},
    )
    cabin = run(inputs, EXACT)
    np.testing.assert_allclose(cabin.speed_kmh, v * 3.6, atol=1e-9)
    np.testing.assert_allclose(cabin.extras["grade_percent"][1:], 0.0, atol=1e-9)
    phantom = run(inputs, KalmanParams(**{**vars(EXACT), "baro_cabin": False}))
    assert phantom.speed_kmh[-1] < v[-1] * 3.6 - 5.0  # a climb that is not there


def test_the_filter_holds_the_grade_through_a_stop_while_the_barometer_drifts() -> None:
    """Up a 5 % road, a 14 s stop on it, GPS withheld from the stop on; standing, the
    barometer drifts up 0.03 m/s (ventilation, weather): 0.42 m, which over the same run
    would read as ~4 % more grade, and the standstill updates (the bias read as the
    reading minus the grade) would learn it as bias. Held, grade and bias stay put."""
    t = np.arange(0.0, 45.0)
    v = np.interp(t, [0, 15, 25, 39, 45], [10, 10, 0, 0, 6])  # m/s
    s = np.r_[0.0, np.cumsum(0.5 * (v[1:] + v[:-1]))]
    standing = (v == 0.0) & (np.r_[1.0, v[:-1]] == 0.0)
    drift = 0.03 * np.cumsum(standing)  # m, only while standing
    accel = (np.r_[0.0, np.diff(v)] / G + math.sin(math.atan(0.05))) * CPG
    inputs = EpochInputs(
        t,
        accel,
        v * 3.6,
        t >= 30.0,
        0,
        0.0,
        CPG,
        own={
            STANDSTILL: Standstill(standing),
            BAROMETER: Barometer(0.05 * s + drift, delay_s=0.0, noise_m=0.01),
        },
    )
    trace = run(inputs, KalmanParams())
    stop = np.flatnonzero(standing)
    grade = trace.extras["grade_percent"][stop]
    np.testing.assert_allclose(grade, grade[0])
    bias = trace.extras["bias_counts"]
    assert abs(bias[stop[-1]] - bias[stop[0]]) < 0.5
