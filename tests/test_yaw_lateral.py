"""The gyroscope's yaw as the rotation fit's lateral acceleration, and the winding road."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
from conftest import run_cli

from gpsg_viz.calibration.calibrate import RotationCalibration
from gpsg_viz.calibration.gyro_rates import RateIntegral
from gpsg_viz.calibration.orientation import STANDING_MS, yaw_lateral_ms2
from gpsg_viz.logs import read_log
from gpsg_viz.logs.model import Gyroscope
from gpsg_viz.simulate.bends import BEND_PROFILES, BendProfile
from gpsg_viz.simulate.devices import device_class
from gpsg_viz.simulate.drive import DriveParams, car_rotation_rate, simulate_drive, true_motion
from gpsg_viz.units import GRAVITY_MS2, KMH_PER_MS


def _gyro(time_s: np.ndarray, rate_rad_s: np.ndarray) -> Gyroscope:
    return Gyroscope(time_s, rate_rad_s, "test", None)


def test_the_integral_gives_each_intervals_mean_rate_thinned_or_not() -> None:
    # z's rate is 0.1 for t < 1, then 0.3: trapezoids over 0.01 s readings
    t = np.arange(0.0, 3.0 + 1e-9, 0.01)
    rates = np.zeros((t.size, 3))
    rates[:, 2] = np.where(t < 1.0 - 1e-9, 0.1, 0.3)
    rates[:, 0] = 0.2
    full = RateIntegral.of(_gyro(t, rates))
    mean = full.mean_rates(np.array([0.0, 1.0, 2.0, 3.0]))
    assert np.isnan(mean[0]).all()
    # (0, 1]: 0.1 but the last step's trapezoid (0.99-1.00) averages 0.2
    np.testing.assert_allclose(mean[1:, 2], [0.1 + (0.2 - 0.1) * 0.01, 0.3, 0.3], atol=1e-12)
    np.testing.assert_allclose(mean[1:, 0], 0.2, atol=1e-12)
    thinned = RateIntegral.of(_gyro(t, rates), max_hz=10.0)
    assert thinned.time_s.size < t.size / 5
    kept = np.searchsorted(t, thinned.time_s)
    np.testing.assert_allclose(thinned.angle_rad, full.angle_rad[kept], atol=1e-12)
    # beyond the gyroscope: NaN
    assert np.isnan(full.mean_rates(np.array([2.5, 3.5]))[1]).all()


def test_the_yaw_is_turned_into_gps_terms_sign_and_bias_from_the_course() -> None:
    speed_kmh = np.array([0.0, 36.0, 36.0, 36.0, 36.0, 36.0, 0.2, 0.2])
    mean_ms = (speed_kmh[1:] + speed_kmh[:-1]) / 2 / KMH_PER_MS
    turn = np.array([0.0, 0.05, -0.02, 0.1, 0.0, 0.0, 0.0])  # rightward, rad/s
    course = turn * mean_ms
    for sign in (1.0, -1.0):  # a rate about a reading that points up, or down (iOS)
        yaw = sign * turn + 0.007  # the phone's bias
        found = yaw_lateral_ms2(speed_kmh, yaw, course)
        moving = mean_ms >= STANDING_MS
        np.testing.assert_allclose(found[moving], course[moving], atol=1e-12)
        assert found[-1] == 0.0 and mean_ms[-1] < STANDING_MS  # standing: no turn
    # an interval the gyroscope does not cover takes the course's value
    yaw = -turn + 0.007
    yaw[3] = np.nan
    course_noisy = course + np.array([0, 0, 0, 0.4, 0, 0, 0])
    found = yaw_lateral_ms2(speed_kmh, yaw, course_noisy)
    assert found[3] == pytest.approx(course_noisy[3])
    np.testing.assert_allclose(found[1:3], course[1:3], atol=1e-12)
    with pytest.raises(ValueError, match="one value per fix interval"):
        yaw_lateral_ms2(speed_kmh, yaw[:-1], course)


def test_a_bend_profile_turns_back_and_its_track_follows_its_heading() -> None:
    winding = BEND_PROFILES["winding"]
    assert winding.heading_rad(np.array([0.0, winding.period_m]))[1] == pytest.approx(0.0)
    s = np.linspace(0.0, 3 * winding.period_m, 6001)
    track = winding.track_m(s)
    step = np.diff(track, axis=0)
    bearing = np.arctan2(step[:, 1], step[:, 0])  # left of the first heading
    middle = winding.heading_rad((s[1:] + s[:-1]) / 2)
    np.testing.assert_allclose(bearing, middle, atol=2e-3)
    np.testing.assert_allclose(np.hypot(step[:, 0], step[:, 1]), np.diff(s), rtol=1e-4)
    with pytest.raises(ValueError, match="turn back"):
        BendProfile("spiral", ((100.0, 0.01),))


def test_a_winding_road_turns_the_car_its_accelerometer_and_its_gyroscope() -> None:
    params = DriveParams(
        duration_s=125.0,
        accel_hz=5,
        bends="winding",
        integer_counts=False,
        accel_noise_driving_counts=0.0,
        accel_noise_standing_counts=0.0,
        gps_speed_noise_kmh=0.0,
        gps_position_noise_m=0.0,
    )
    drive = simulate_drive(params)
    t = (drive.accel_tick_ms - 1000) / 1000.0
    rate = car_rotation_rate(t, params)
    _, v, x = true_motion(t, params)
    curvature = params.bend.curvature_per_m(x)
    assert np.any(curvature != 0) and np.any(v > 5)
    np.testing.assert_allclose(rate[:, 2], v * curvature, atol=1e-12)  # yaw, left > 0
    lateral_counts = v * v * curvature / GRAVITY_MS2 * params.counts_per_g
    np.testing.assert_allclose(drive.accel_counts[:, 1], lateral_counts, atol=1e-9)
    # the course falls as the road turns left; the track's bearings follow it
    late_x = true_motion(drive.epoch_time_s - params.gps_lag_s, params)[2]
    heading = params.course_deg - np.degrees(params.bend.heading_rad(late_x))
    moving = drive.gps_speed_mps > 1.0
    np.testing.assert_allclose(drive.course_deg[moving], heading[moving] % 360.0, atol=1e-9)
    straight = simulate_drive(dataclasses.replace(params, bends="straight"))
    assert np.all(straight.course_deg == 90.0) and np.all(straight.accel_counts[:, 1] == 0)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_on_a_winding_road_the_gyroscopes_yaw_finds_the_axis_the_track_does_not(
    tmp_path: Path, seed: int
) -> None:
    """The winding class logs no course: the track's bearings, 2 m of jitter 14 m apart,
    err by ~10 degrees a fix and turn the fit's axis 3-7 degrees; the yaw keeps it within
    one (measured: 0.5-0.6)."""
    device = device_class("winding", seed, 200.0)
    path = tmp_path / "winding.csv"
    device.write(path)
    log = read_log(path)
    truth = np.asarray(device.params().mount.rotation)[:, 0]  # car forward in sensor axes

    def off_deg(vector: np.ndarray) -> float:
        return math.degrees(math.acos(min(1.0, abs(float(vector @ truth)))))

    track = RotationCalibration().fit(log, math.inf, 1.0)
    yaw = RotationCalibration().fit(log, math.inf, 1.0, RateIntegral.of(log.gyro, 25.0))
    assert off_deg(yaw.vector) < 1.0
    assert off_deg(track.vector) > 2.5
    assert yaw.angle_sigma_deg < track.angle_sigma_deg / 2


def test_the_json_and_the_last_line_say_what_gave_the_lateral(tmp_path: Path) -> None:
    """(The Run tab's forward row takes the same words: replay_report.filter_axis_text.)"""
    path = tmp_path / "winding.csv"
    device_class("winding", 1, 120.0).write(path)
    metrics = tmp_path / "m.json"
    kf = ("--outage", "90", "--method", "kf", "--metrics-json", metrics)
    result = run_cli("replay", path, *kf)
    assert result.exit_code == 0, result.output
    assert json.loads(metrics.read_text())["forward"]["filter"]["lateral"] == "gyro_yaw"
    assert "rotation fit on the gyroscope's yaw, sigma" in result.output.splitlines()[-1]
    # without the gyroscope's columns the track's bearings give it (the log has no course)
    rows = path.read_text().splitlines()
    keep = [i for i, name in enumerate(rows[0].split(",")) if not name.startswith("gyro")]
    bare = tmp_path / "bare.csv"
    bare.write_text("".join(",".join(r.split(",")[i] for i in keep) + "\n" for r in rows))
    result = run_cli("replay", bare, *kf)
    assert result.exit_code == 0, result.output
    assert json.loads(metrics.read_text())["forward"]["filter"]["lateral"] == "track"
    assert "rotation fit on the track's bearings" in result.output.splitlines()[-1]


def test_info_names_the_filters_axis_and_what_gave_its_lateral(tmp_path: Path) -> None:
    path = tmp_path / "winding.csv"
    device_class("winding", 2, 120.0).write(path)
    result = run_cli("info", path, "--json")
    assert result.exit_code == 0, result.output
    axis = json.loads(result.output)["calibration"]["filter_axis"]
    assert axis["lateral"] == "gyro_yaw" and axis["angle_sigma_deg"] < 2.0
    text = run_cli("info", path).output
    assert f"kf axis                     {axis['text']}" in text
    assert "rotation fit on the gyroscope's yaw" in axis["text"]
    # the thesis board's axis is given: the filter has none of its own to report
    sample = Path(__file__).resolve().parents[1] / "recordings" / "thesis_drive.log"
    given = json.loads(run_cli("info", sample, "--json").output)["calibration"]
    assert given["filter_axis"] is None


def test_a_gyroscope_that_explains_the_accelerometer_worse_than_the_track_is_not_taken(
    tmp_path: Path,
) -> None:
    """Read in deg/s as if rad/s, the yaw's lateral is 57 times the car's: the fit on it
    misfits the accelerometer by tens of m/s^2, and the track's bearings are kept."""
    path = tmp_path / "winding.csv"
    device_class("winding", 1, 200.0).write(path)
    log = read_log(path)
    gyro = log.gyro
    fit = RotationCalibration().fit
    taken = fit(log, math.inf, 1.0, RateIntegral.of(gyro, 25.0))
    track = fit(log, math.inf, 1.0)
    assert taken.lateral == "gyro_yaw" and taken.residual_ms2 < track.residual_ms2
    in_degrees = Gyroscope(gyro.time_s, np.degrees(gyro.rate_rad_s), gyro.source, gyro.accel_sign)
    refused = fit(log, math.inf, 1.0, RateIntegral.of(in_degrees, 25.0))
    assert refused.lateral == "track"
    np.testing.assert_array_equal(refused.vector, track.vector)
