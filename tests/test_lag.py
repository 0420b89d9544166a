"""GPS lag estimator (gpsg_viz.calibration.lag) against the simulator's known lag."""

from __future__ import annotations

import json
import math
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from conftest import run_cli

from gpsg_viz.calibration import lag as lag_module
from gpsg_viz.calibration.calibrate import LagCalibration
from gpsg_viz.calibration.lag import LagEstimate, estimate_gps_lag
from gpsg_viz.calibration.online import refit_index
from gpsg_viz.config import ReplayConfig, parse_method
from gpsg_viz.logs import read_log
from gpsg_viz.pipeline.prepare import LogPass, calibrate
from gpsg_viz.simulate import DriveParams, SimulatedDrive, simulate_drive
from gpsg_viz.simulate.devices import device_class

G = 9.81
SEEDS = range(5)
SAMPLE = Path(__file__).resolve().parent.parent / "recordings" / "thesis_drive.log"


@cache
def _drive(seed: int, gps_lag_s: float, accel_hz: int) -> SimulatedDrive:
    return simulate_drive(DriveParams(seed=seed, gps_lag_s=gps_lag_s, accel_hz=accel_hz))


def _inputs(drive: SimulatedDrive) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(fix times, GPS km/h, sample times, forward m/s^2) as the replay hands them over."""
    forward_ms2 = drive.accel_counts[:, 0] * G / 64
    return drive.epoch_time_s, drive.gps_speed_kmh, drive.accel_time_s, forward_ms2


def _estimate(seed: int, gps_lag_s: float, accel_hz: int, **kwargs) -> LagEstimate:
    return estimate_gps_lag(*_inputs(_drive(seed, gps_lag_s, accel_hz)), **kwargs)


@pytest.mark.parametrize("accel_hz", [1, 25, 125])
@pytest.mark.parametrize("gps_lag_s", [0.0, 2.0, 5.0, 8.0])
def test_recovers_simulated_lag(accel_hz: int, gps_lag_s: float) -> None:
    for seed in SEEDS:
        est = _estimate(seed, gps_lag_s, accel_hz)
        assert est.reliable, (seed, est.reason)
        assert est.reason is None
        assert abs(est.lag_s - gps_lag_s) <= 0.5, (seed, est.lag_s)
        assert est.confidence > 0.9, (seed, est.confidence)


@pytest.mark.parametrize("gps_lag_s", [0.5, 3.4, 6.7])
def test_sub_second_lag_at_125_hz(gps_lag_s: float) -> None:
    errors_s = [_estimate(seed, gps_lag_s, 125).lag_s - gps_lag_s for seed in SEEDS]
    assert np.max(np.abs(errors_s)) <= 0.3, errors_s


@pytest.mark.parametrize("bias_ms2", [0.5, -1.3])
def test_constant_bias_does_not_move_the_estimate(bias_ms2: float) -> None:
    for accel_hz in (1, 125):
        fix_t, gps, t, accel = _inputs(_drive(3, 5.0, accel_hz))
        plain = estimate_gps_lag(fix_t, gps, t, accel)
        biased = estimate_gps_lag(fix_t, gps, t, accel + bias_ms2)
        assert biased.reliable == plain.reliable
        assert abs(biased.lag_s - plain.lag_s) <= 0.1
        np.testing.assert_allclose(biased.correlation, plain.correlation, atol=1e-9)


def test_no_motion_is_unreliable() -> None:
    rng = np.random.default_rng(1)
    fix_t = np.arange(126.0)
    t = np.arange(1, 126 * 125 + 1) / 125 - 1
    accel = rng.normal(0.05, 0.15, t.size)  # bias plus noise, the car never moves
    est = estimate_gps_lag(fix_t, np.zeros_like(fix_t), t, accel)
    assert not est.reliable
    assert est.lag_s == 0.0
    assert est.confidence == 0.0
    assert "motion" in est.reason
    assert est.lags_s.shape == est.correlation.shape


def test_gps_moving_but_accelerometer_silent_is_unreliable() -> None:
    fix_t, gps, t, _ = _inputs(_drive(1, 5.0, 125))
    noise = np.random.default_rng(2).normal(0.0, 0.15, t.size)
    est = estimate_gps_lag(fix_t, gps, t, noise)
    assert not est.reliable
    assert est.lag_s == 0.0
    assert est.confidence < 0.3
    assert est.reason


def test_lag_beyond_the_search_is_flagged() -> None:
    est = _estimate(1, 12.0, 25)
    assert not est.reliable
    assert est.lag_s == 0.0
    assert "limit" in est.reason


@pytest.mark.parametrize("accel_hz", [1, 125])
def test_curve_shape_and_peak(accel_hz: int) -> None:
    est = _estimate(4, 5.0, accel_hz, max_lag_s=9.0, step_s=0.25)
    assert est.lags_s.shape == est.correlation.shape == (37,)
    assert est.lags_s[0] == 0.0 and est.lags_s[-1] == pytest.approx(9.0)
    assert np.all(np.abs(est.correlation) <= 1.0)
    best = est.lags_s[np.argmax(est.correlation)]
    assert abs(best - est.lag_s) <= 0.25 / 2 + 1e-9
    assert abs(est.lag_s - 5.0) <= 0.5


def test_missing_fixes_and_unsorted_samples() -> None:
    fix_t, gps, t, accel = _inputs(_drive(2, 5.0, 25))
    gps = gps.copy()
    gps[::7] = np.nan  # scattered dropouts
    gps[70:78] = np.nan  # a short outage
    order = np.random.default_rng(3).permutation(t.size)
    est = estimate_gps_lag(fix_t, gps, t[order], accel[order])
    assert est.reliable, est.reason
    assert abs(est.lag_s - 5.0) <= 0.5


@pytest.mark.parametrize("rows", [1000, 1, 2, 4093])
def test_samples_in_blocks_give_the_estimate_of_one_block(rows: int) -> None:
    # a long log's samples come from disk in blocks; the trapezoid bridges their seams
    fix_t, gps, t, accel = _inputs(_drive(0, 3.4, 125))
    whole = estimate_gps_lag(fix_t, gps, t, accel)

    grid = lag_module.IntegralGrid(0.1)
    for lo in range(0, t.size, rows):
        grid.add(t[lo : lo + rows], accel[lo : lo + rows])
    blocked = lag_module.estimate_gps_lag_from_grid(fix_t, gps, grid)
    np.testing.assert_allclose(blocked.correlation, whole.correlation, atol=1e-9)
    assert blocked.lag_s == pytest.approx(whole.lag_s, abs=1e-9)
    assert blocked.confidence == pytest.approx(whole.confidence, abs=1e-9)


def test_shipped_sample_log_reads_about_five_seconds() -> None:
    log = read_log(SAMPLE)
    forward_ms2 = log.accel.counts[:, 0] * G / log.counts_per_g
    est = estimate_gps_lag(log.fixes.time_s, log.fixes.speed_kmh, log.accel.time_s, forward_ms2)
    assert est.reliable, est.reason
    assert abs(est.lag_s - 5.0) <= 0.5


def test_bad_search_grid_is_rejected() -> None:
    fix_t, gps, t, accel = _inputs(_drive(0, 5.0, 1))
    with pytest.raises(ValueError):
        estimate_gps_lag(fix_t, gps, t, accel, step_s=0.0)
    with pytest.raises(ValueError):
        estimate_gps_lag(fix_t, gps, t, accel, max_lag_s=-1.0)


def test_integral_grid_by_hand() -> None:
    # a = t at t = 0..4 s, mean 2: the trapezoids of (a - 2) are -1.5, -0.5, 0.5, 1.5
    grid = lag_module.IntegralGrid(0.5)
    grid.add(np.array([0.0, 1.0]), np.array([0.0, 1.0]))
    grid.add(np.array([2.0, 3.0, 4.0]), np.array([2.0, 3.0, 4.0]))
    assert (grid.n, grid.t0_s, grid.t1_s, grid.mean_ms2) == (5, 0.0, 4.0, 2.0)
    centred = grid.centred()
    assert centred.size == 9  # 0, 0.5, ..., 4.0
    np.testing.assert_allclose(centred[[0, 2, 4, 6, 8]], [0.0, -1.5, -2.0, -1.5, 0.0])
    # between samples, linear in the running integral of a, less the mean's ramp:
    # at 0.5 s the trapezoid to (0.5, 0.5) holds half of the first interval's 0.5
    assert centred[1] == pytest.approx(0.25 - 2.0 * 0.5)


def test_the_integral_read_between_blocks_is_the_one_of_the_samples_so_far() -> None:
    # the grid keeps its integral for the refits that read it; a block added after a read
    # must show in the next read, as in a grid that never was read
    read = lag_module.IntegralGrid(0.5)
    read.add(np.array([0.0, 1.0]), np.array([0.0, 1.0]))
    first = read.integral().copy()
    read.add(np.array([2.0, 3.0, 4.0]), np.array([2.0, 3.0, 4.0]))
    fresh = lag_module.IntegralGrid(0.5)
    fresh.add(np.array([0.0, 1.0]), np.array([0.0, 1.0]))
    fresh.add(np.array([2.0, 3.0, 4.0]), np.array([2.0, 3.0, 4.0]))
    np.testing.assert_array_equal(read.integral(), fresh.integral())
    assert first.size == 3 and read.integral().size == 9
    with pytest.raises(ValueError):  # shared by its readers: none may write into it
        read.integral()[0] = 1.0


def test_integral_grid_refuses_samples_out_of_time_order() -> None:
    grid = lag_module.IntegralGrid(0.1)
    grid.add(np.array([0.0, 1.0]), np.zeros(2))
    with pytest.raises(ValueError, match="time order"):
        grid.add(np.array([0.5, 2.0]), np.zeros(2))
    with pytest.raises(ValueError, match="time order"):
        lag_module.IntegralGrid(0.1).add(np.array([0.0, 2.0, 1.0]), np.zeros(3))


def test_a_refit_whose_history_blurs_the_lag_keeps_the_last_one_found_clearly(tmp_path):
    """The thesis class (GPS 2 s late), seed 3: 17 s of history find the lag clearly; the
    cruise after it leaves no clear peak from 18 s to 35 s, where 0 was used (a braking
    in an outage from 37 s, on such a refit, ended 24.5 km/h off)."""
    path = tmp_path / "thesis.log"
    device_class("thesis", 3, duration_s=60.0).write(path)
    log = read_log(str(path))
    config = ReplayConfig(methods=(parse_method("kf"),), gps_lag_s=None)
    passed = LogPass.of(log, config)
    first = calibrate(log, config, passed, refit_index(passed.refits_s, 17.0))
    assert first.lag.reliable and math.isnan(first.lag.kept_from_s)
    assert first.gps_lag_s == pytest.approx(2.0, abs=0.3)
    blurred = calibrate(log, config, passed, refit_index(passed.refits_s, 30.0))
    assert blurred.lag.kept_from_s == pytest.approx(17.0)
    assert blurred.gps_lag_s == first.gps_lag_s
    # that refit's own history, fitted alone, finds nothing clear
    assert not LagCalibration().fit(log, passed.grid, 30.0 - 1e-6).reliable
    # a refit that finds it again has its own
    again = calibrate(log, config, passed, refit_index(passed.refits_s, 45.0))
    assert again.lag.reliable and math.isnan(again.lag.kept_from_s)
    # and the replay says where its lag came from
    metrics = tmp_path / "m.json"
    result = run_cli(
        "replay", path, "--outage", "30:50", "--method", "kf", "--metrics-json", metrics
    )
    assert result.exit_code == 0, result.stderr
    assert json.loads(metrics.read_text())["gps_lag"]["kept_from_s"] == pytest.approx(17.0)
    assert "(estimated at the refit of 17 s: none clear since)" in result.stdout + result.stderr
