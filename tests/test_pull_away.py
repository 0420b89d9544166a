"""The axis a car pulls away along (calibration/pull_away.py), by hand and in the filter: an
outage that starts before the car has moved with GPS (no axis can be fitted) is integrated
from the stop along the direction the car accelerates, not held at 0 while it drives off;
a pull-away turned from the fitted axis (the phone moved in its holder) is followed."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from conftest import run_cli

from gpsg_viz.calibration.pull_away import follow_moved_mount, pull_away_counts, pull_aways
from gpsg_viz.config import Outage, ReplayConfig, parse_method
from gpsg_viz.logs import read_log
from gpsg_viz.pipeline.replay import replay
from gpsg_viz.simulate.devices import device_class
from gpsg_viz.units import GRAVITY_MS2

CPG = 64.0


def _readings(forward: np.ndarray, up: np.ndarray, accel_ms2: np.ndarray, rest: np.ndarray):
    """Epoch means: the stop's reading `rest` (gravity and bias) plus the forward
    acceleration along `forward`, in counts."""
    return rest + np.outer(accel_ms2 * CPG / GRAVITY_MS2, forward)


def test_by_hand_the_vectors_length_then_the_reading_along_it():
    up = np.array([0.0, 0.6, 0.8])  # a tilted phone
    forward = np.array([1.0, 0.0, 0.0])  # square to up
    lateral = np.cross(up, forward)
    rest = 64.0 * up + np.array([0.3, 0.0, 0.0])  # gravity and a bias
    accel = np.r_[np.zeros(4), np.full(6, 1.0)]  # stands 4 s, then 1 m/s^2
    counts = _readings(forward, up, accel, rest)
    counts[8] += 2.0 * lateral  # a lateral reading after the axis is known: no speed
    time_s = np.arange(10.0)
    standing = np.r_[np.ones(4, bool), np.zeros(6, bool)]
    series = pull_away_counts(pull_aways(counts, standing, time_s, CPG, 2.5), standing, CPG)
    # the bias lies along forward, so the stop's mean tilts that way: the plane square to
    # it keeps sqrt(1 - (f . u)^2) of a forward reading (a bias is a tilt to a stop's mean)
    tilt = float(forward @ rest) / float(np.linalg.norm(rest))
    per_ms2 = CPG / GRAVITY_MS2 * math.sqrt(1.0 - tilt * tilt)
    assert list(series[:4]) == [0.0] * 4  # standing: no acceleration
    # epochs 4-6: the integrated vector's length grows by 1 m/s each (1, 2, 3 m/s): at 3
    # (epoch 6) it is past 2.5 m/s, its direction the axis; after it, the reading along it
    np.testing.assert_allclose(series[4:10], per_ms2 * np.ones(6), atol=1e-9)
    assert pull_away_counts(pull_aways(counts, standing, time_s, CPG), standing, CPG)[8] == (
        pytest.approx(per_ms2)
    )


def test_before_the_first_stop_it_says_nothing_and_each_stop_starts_afresh():
    up = np.array([0.0, 0.0, 1.0])
    rest = 64.0 * up
    accel = np.r_[np.full(3, 0.5), np.zeros(3), np.full(4, -2.0)]  # braking after the stop
    counts = _readings(np.array([0.0, 1.0, 0.0]), up, accel, rest)
    standing = np.r_[np.zeros(3, bool), np.ones(3, bool), np.zeros(4, bool)]
    series = pull_away_counts(pull_aways(counts, standing, np.arange(10.0), CPG), standing, CPG)
    assert np.isnan(series[:3]).all()
    # from the stop the reading reads backward: the vector's length grows all the same (a
    # car reversing out: GPS reports its speed, not its sign); at 4 m/s it is the axis
    np.testing.assert_allclose(series[6:], 2.0 * CPG / GRAVITY_MS2, atol=1e-9)


def _first_window_errors(tmp_path, name: str) -> tuple[float, float, float]:
    """(kf's error, hold's, the GPS speed) at the end of a 30 s outage from 17 s on the
    class's seed 1, km/h: the car stands until about 19 s, then drives off."""
    path = tmp_path / f"{name}.csv"
    device_class(name, 1, duration_s=80.0).write(path)
    log = read_log(str(path))
    config = ReplayConfig(
        methods=(parse_method("kf"), parse_method("hold")),
        gps_lag_s=None,
        outages=(Outage(17.0, 47.0),),
    )
    result = replay(log, config)
    end = int(np.searchsorted(log.fixes.time_s, 46.5))
    gps_kmh = float(log.fixes.speed_kmh[end])
    kf_kmh, hold_kmh = (float(result.methods[m].trace.speed_kmh[end]) for m in ("kf", "hold"))
    return abs(kf_kmh - gps_kmh), abs(hold_kmh - gps_kmh), gps_kmh


def test_an_outage_from_before_the_first_metre_follows_the_car_driving_off(tmp_path):
    """The dash class: a 30 s outage from 17 s had no axis to integrate, and kf ended it
    at 0 while the car drove off at 56 km/h."""
    kf_error, hold_error, gps_kmh = _first_window_errors(tmp_path, "dash")
    assert gps_kmh > 40.0 and hold_error > 40.0
    assert kf_error < 5.0


def _slipped(turn_deg: float):
    """A flat phone fitted on x: it stands 3 s, then the car pulls away along x turned by
    `turn_deg` about up at 1.1 m/s^2 for 8 s."""
    up = np.array([0.0, 0.0, 1.0])
    turn = math.radians(turn_deg)
    forward = np.array([math.cos(turn), math.sin(turn), 0.0])
    rest = 64.0 * up + np.array([0.4, 0.0, 0.0])
    accel = np.r_[np.zeros(3), np.full(8, 1.1)]
    counts = _readings(forward, up, accel, rest)
    standing = np.r_[np.ones(3, bool), np.zeros(8, bool)]
    return counts, standing, np.arange(11.0), np.array([1.0, 0.0, 0.0])


def test_a_pull_away_turned_from_the_fit_is_followed_from_where_its_axis_is_known():
    counts, standing, time_s, fitted = _slipped(30.0)
    along_fit = counts @ fitted
    pulls = pull_aways(counts, standing, time_s, CPG)
    series, moves = follow_moved_mount(along_fit, fitted, pulls, time_s, CPG)
    assert len(moves) == 1 and moves[0].angle_deg == pytest.approx(30.0, abs=0.1)
    per_ms2 = CPG / GRAVITY_MS2  # counts per m/s^2
    level = along_fit[:3].mean()  # what the fit read standing: the bias the filter learnt
    fixed = 5  # 1.1, 2.2, 3.3 m/s after epochs 3, 4, 5: the axis known at 5 (AXIS_SPEED_MS 3)
    np.testing.assert_allclose(series[:fixed], along_fit[:fixed])  # not known before it
    assert moves[0].time_s == time_s[fixed]
    # from the stop to the epoch it is known, the integral makes up the 3.3 m/s the car made
    assert float(np.sum(series[3 : fixed + 1] - level)) == pytest.approx(3.3 * per_ms2, rel=1e-3)
    np.testing.assert_allclose(series[fixed + 1 :], level + 1.1 * per_ms2, rtol=1e-3)
    # where the fit read only cos 30 of it
    cos30 = math.cos(math.radians(30.0))
    np.testing.assert_allclose(along_fit[fixed + 1 :] - level, 1.1 * per_ms2 * cos30, rtol=1e-9)


def test_a_pull_away_along_the_fit_leaves_it_as_it_was():
    counts, standing, time_s, fitted = _slipped(4.0)
    along_fit = counts @ fitted
    pulls = pull_aways(counts, standing, time_s, CPG)
    series, moves = follow_moved_mount(along_fit, fitted, pulls, time_s, CPG)
    assert moves == ()
    np.testing.assert_array_equal(series, along_fit)


def test_after_the_phone_turns_in_its_holder_kf_follows_the_next_pull_away(tmp_path):
    """The slip class turns its phone 20-40 degrees at 250 s; the refit in force at 267 s
    learnt the axis before: a 30 s outage from there, the car pulling away at 269 s, ended
    12.7 km/h off along that axis."""
    path = tmp_path / "slip.csv"
    device_class("slip", 1).write(path)
    log = read_log(str(path))
    config = ReplayConfig(
        methods=(parse_method("kf"),), gps_lag_s=None, outages=(Outage(267.0, 297.0),)
    )
    kf = replay(log, config).methods["kf"]
    end = int(np.searchsorted(log.fixes.time_s, 296.5))
    assert abs(float(kf.trace.speed_kmh[end]) - float(log.fixes.speed_kmh[end])) < 3.0


def test_a_standing_cars_gps_speed_is_a_stop_to_pull_away_from(tmp_path):
    """An accelerometer read once a second has no vibration to say the car stands: the
    history's GPS speed of 0 is the stop, and from it the filter integrates the pull-away
    (the accel1hz class's first windows ended 43-58 km/h off, held at 0)."""
    kf_error, hold_error, _ = _first_window_errors(tmp_path, "accel1hz")
    assert hold_error > 40.0
    assert kf_error < 10.0


def test_the_metrics_and_the_last_line_say_which_pull_aways_were_followed(tmp_path):
    path = tmp_path / "slip.csv"
    device_class("slip", 1).write(path)
    metrics = tmp_path / "m.json"
    result = run_cli(
        "replay", path, "--outage", "267:297", "--method", "kf", "--metrics-json", metrics
    )
    assert result.exit_code == 0, result.stderr
    axis = json.loads(metrics.read_text())["forward"]["filter"]
    assert axis["pull_away"] is False
    first = axis["mount_moves"][0]
    assert 250.0 < first["time_s"] < 300.0 and 20.0 <= first["angle_deg"] <= 40.0
    assert "pull-aways turned from it followed: at 271 s" in result.stdout + result.stderr
    # no fit at all: the filter says it integrates along the pull-away
    dash = tmp_path / "dash.csv"
    device_class("dash", 1, duration_s=60.0).write(dash)
    early = run_cli(
        "replay", dash, "--outage", "17:47", "--method", "kf", "--metrics-json", metrics
    )
    assert json.loads(metrics.read_text())["forward"]["filter"]["pull_away"] is True
    assert "from a stop the axis it pulls away on" in early.stdout + early.stderr
