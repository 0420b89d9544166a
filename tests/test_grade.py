"""Road grade from GPS altitude (gpsg_viz.calibration.grade.altitude) on drives with known grade."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gpsg_viz.calibration.grade.altitude import (
    GradeEstimate,
    cumulative_distance_m,
    estimate_grade,
    grade_correction_counts,
)

KMH_50_MS = 50 / 3.6  # 13.89 m/s: one fix every 13.89 m at 1 Hz
SEEDS = range(20)


def _steady(
    grade: float, seconds: int = 300, kmh: float = 50.0, noise_m: float = 0.0, seed: int = 0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(time_s, gps_kmh, alt_m) for 1 Hz fixes on a constant grade at constant speed."""
    time_s = np.arange(seconds + 1, dtype=float)
    distance_m = kmh / 3.6 * time_s
    noise = np.random.default_rng(seed).normal(0.0, noise_m, time_s.size)
    return time_s, np.full(time_s.size, kmh), 200.0 + grade * distance_m + noise


def _errors_after_window(
    grade: float, noise_m: float, window_m: float = 500.0, seeds: range = SEEDS
) -> np.ndarray:
    """Grade error at every epoch past the first window, pooled over the seeds."""
    errors = []
    for seed in seeds:
        time_s, gps_kmh, alt_m = _steady(grade, noise_m=noise_m, seed=seed)
        est = estimate_grade(time_s, gps_kmh, alt_m, window_m=window_m, alt_sigma_m=noise_m)
        errors.append(est.grade[est.distance_m >= window_m] - grade)
    return np.concatenate(errors)


def test_distance_is_the_trapezoid_of_gps_speed() -> None:
    time_s = np.arange(11, dtype=float)
    gps_kmh = 3.6 * time_s  # 1 m/s^2 from rest: d = t^2 / 2, exact for the trapezoid
    assert np.allclose(cumulative_distance_m(time_s, gps_kmh), time_s**2 / 2)


def test_distance_bridges_a_gap_and_holds_inside_it() -> None:
    time_s = np.arange(6, dtype=float)
    gps_kmh = np.array([36.0, 36.0, np.nan, np.nan, 72.0, 72.0])  # 10 m/s, gap, 20 m/s
    # 0, 10, held, held, 10 + (10 + 20) / 2 * 3 = 55, 75
    assert np.allclose(cumulative_distance_m(time_s, gps_kmh), [0, 10, 10, 10, 55, 75])


def test_steady_two_percent_climb_with_noisy_altitude() -> None:
    # 1.5 m noise, 1 Hz at 50 km/h, 500 m window: 36 fixes, theory sigma 0.17 %
    errors = _errors_after_window(0.02, noise_m=1.5)
    rms = float(np.sqrt(np.mean(errors**2)))
    assert rms < 0.0025
    assert np.quantile(np.abs(errors), 0.95) < 0.005  # within 0.5 % grade
    assert abs(float(errors.mean())) < 0.0005  # unbiased
    # the reported sigma matches the scatter when the noise is white, as here
    time_s, gps_kmh, alt_m = _steady(0.02, noise_m=1.5)
    sigma = estimate_grade(time_s, gps_kmh, alt_m, alt_sigma_m=1.5).sigma[-1]
    assert 0.7 < rms / sigma < 1.3


def test_a_100_m_window_cannot_resolve_half_a_percent() -> None:
    # the reason for the 500 m default: 7 fixes over 100 m give ~1.9 % of scatter
    errors = _errors_after_window(0.02, noise_m=1.5, window_m=100.0)
    assert float(np.sqrt(np.mean(errors**2))) > 0.01


def test_flat_road() -> None:
    time_s, gps_kmh, alt_m = _steady(0.0)
    assert np.allclose(estimate_grade(time_s, gps_kmh, alt_m).grade[3:], 0.0, atol=1e-12)
    errors = _errors_after_window(0.0, noise_m=1.5, seeds=range(100, 120))  # other noise
    assert float(np.sqrt(np.mean(errors**2))) < 0.0025
    assert np.median(np.abs(errors)) < 0.003  # |grade| < 0.3 %, typically
    assert abs(float(errors.mean())) < 0.0005


def test_first_estimate_after_min_distance_with_its_sigma() -> None:
    time_s, gps_kmh, alt_m = _steady(0.02, seconds=10, kmh=72.0)  # a fix every 20 m
    est = estimate_grade(time_s, gps_kmh, alt_m, min_distance_m=30.0, alt_sigma_m=2.0)
    assert np.isnan(est.grade[:2]).all() and np.isnan(est.sigma[:2]).all()  # 0 and 20 m
    assert est.grade[2] == pytest.approx(0.02)
    # fixes at 0, 20, 40 m: sum (d - mean)^2 = 800 m^2, sigma = 2 / sqrt(800)
    assert est.sigma[2] == pytest.approx(2.0 / math.sqrt(800.0))
    assert not est.carried.any()


def test_step_from_flat_to_three_percent_within_one_window() -> None:
    time_s = np.arange(301, dtype=float)
    distance_m = KMH_50_MS * time_s
    step_m = 1005.0  # between two fixes (1000.0 and 1013.9 m)
    alt_m = 200.0 + 0.03 * np.clip(distance_m - step_m, 0.0, None)
    est = estimate_grade(time_s, np.full(time_s.size, 50.0), alt_m, window_m=500.0)
    assert np.allclose(est.grade[(distance_m > 30) & (distance_m <= step_m)], 0.0, atol=1e-12)
    rising = est.grade[(distance_m > step_m) & (distance_m < step_m + 500.0)]
    assert (np.diff(rising) > 0).all() and (rising < 0.03).all()
    # once the window holds only the new slope the fit is exact
    assert np.allclose(est.grade[distance_m >= step_m + 500.0], 0.03, atol=1e-12)
    reached = distance_m[np.argmax(est.grade >= 0.03 - 1e-9)]
    assert abs(reached - (step_m + 500.0)) < KMH_50_MS  # one window, to one fix spacing


def test_standing_still_holds_the_value() -> None:
    time_s = np.arange(121, dtype=float)
    gps_kmh = np.where(time_s < 60, 50.0, 0.0)  # stops at 60 s
    speed_ms = gps_kmh / 3.6
    distance_m = np.concatenate(([0.0], np.cumsum(0.5 * (speed_ms[1:] + speed_ms[:-1]))))
    alt_m = 200.0 + 0.02 * distance_m
    alt_m[61:] += np.linspace(0.0, 10.0, 60)  # altitude drifts while the car stands
    est = estimate_grade(time_s, gps_kmh, alt_m)
    assert est.grade[60] == pytest.approx(0.02)  # the stop itself is a new place
    assert (est.grade[61:] == est.grade[60]).all()
    assert (est.sigma[61:] == est.sigma[60]).all()
    assert not est.carried.any()  # GPS is there; the estimate is held, not carried


def test_outage_carries_the_last_estimate() -> None:
    time_s, gps_kmh, alt_m = _steady(0.02, seconds=200)
    alt_m = alt_m + np.where(time_s > 150, 0.02 * KMH_50_MS * (time_s - 150), 0.0)  # 4 % later
    outage = (time_s >= 100) & (time_s < 130)
    gps_kmh = np.where(outage, np.nan, gps_kmh)
    alt_m = np.where(outage, np.nan, alt_m)
    est = estimate_grade(time_s, gps_kmh, alt_m)
    assert isinstance(est, GradeEstimate)
    assert (est.carried == outage).all()
    assert est.grade[99] == pytest.approx(0.02)
    assert (est.grade[outage] == est.grade[99]).all()
    assert (est.sigma[outage] == est.sigma[99]).all()
    # the distance across the outage is bridged exactly, so the fit goes on unbiased
    assert est.distance_m[130] == pytest.approx(130 * KMH_50_MS)
    assert np.allclose(est.grade[130:151], 0.02)
    assert est.grade[-1] > 0.03  # and then follows the climb to 4 %


def test_missing_altitude_alone_is_carried() -> None:
    time_s, gps_kmh, alt_m = _steady(0.02, seconds=20)
    alt_m[10] = np.nan
    est = estimate_grade(time_s, gps_kmh, alt_m)
    assert np.flatnonzero(est.carried).tolist() == [10]
    assert est.grade[10] == est.grade[9]
    assert est.distance_m[10] == pytest.approx(10 * KMH_50_MS)


def test_no_gps_at_all_is_nan_and_carried() -> None:
    time_s = np.arange(5, dtype=float)
    nan = np.full(5, np.nan)
    est = estimate_grade(time_s, nan, nan)
    assert np.isnan(est.grade).all() and est.carried.all()
    assert (est.distance_m == 0).all()


def test_rejects_bad_arguments() -> None:
    time_s, gps_kmh, alt_m = _steady(0.0, seconds=5)
    with pytest.raises(ValueError):
        estimate_grade(time_s, gps_kmh, alt_m[:-1])
    with pytest.raises(ValueError):
        estimate_grade(time_s, gps_kmh, alt_m, window_m=20.0, min_distance_m=30.0)
    with pytest.raises(ValueError):
        estimate_grade(time_s, gps_kmh, alt_m, alt_sigma_m=0.0)


def test_grade_correction_counts() -> None:
    # 64 * sin(atan(0.02)) = 64 * 0.02 / sqrt(1.0004) = 1.27974 counts
    assert grade_correction_counts(np.array(0.02), 64.0) == pytest.approx(1.27974, abs=1e-5)
    counts = grade_correction_counts(np.array([0.0, -0.02, np.nan, 1.0]), 64.0)
    assert np.allclose(counts, [0.0, -1.27974, 0.0, 64 / math.sqrt(2)], atol=1e-5)
