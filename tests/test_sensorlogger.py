"""Sensor Logger exports: the reader on exports the simulator writes (a folder, a .zip, the
Android and the iOS layout), partial exports refused in one line, and replay, compare and
fleet taking an export folder as one log.

Drives are 40-60 s phone drives at 25 Hz: each export is read in a fraction of a second.
"""

from __future__ import annotations

import dataclasses
import json
import math
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from conftest import run_cli

from gpsg_viz.errors import LogFormatError
from gpsg_viz.logs import read_log, sensorlogger
from gpsg_viz.simulate import DriveParams, simulate_drive
from gpsg_viz.simulate.devices import SENSORLOGGER, device_class
from gpsg_viz.simulate.drive import simulate_gyro, true_altitude_m
from gpsg_viz.simulate.sensorlogger_writer import barometer_height_m, write_sensorlogger
from gpsg_viz.units import GRAVITY_MS2

COUNTS_PER_G = 64.0


def _drive(name: str = "dash", seed: int = 3, duration_s: float = 40.0):
    params = device_class(name, seed=seed, duration_s=duration_s).params()
    return simulate_drive(params), params


@pytest.fixture(scope="module")
def exports(tmp_path_factory) -> dict[str, Path]:
    """The dash drive as an Android folder (with a barometer) and .zip, and as an iOS
    folder and .zip."""
    folder = tmp_path_factory.mktemp("exports")
    drive, params = _drive()
    out = {}
    for platform in ("android", "ios"):
        for kind in ("folder", "zip"):
            path = folder / (f"{platform}.zip" if kind == "zip" else platform)
            write_sensorlogger(path, drive, params, platform=platform, barometer=True)
            out[f"{platform} {kind}"] = path
    return out


def _same_log(a, b) -> None:
    """Two Logs equal in everything but their path."""
    for part in ("fixes", "accel", "barometer", "gyro", "attitude"):
        left, right = getattr(a, part), getattr(b, part)
        for field in dataclasses.fields(left):
            x, y = getattr(left, field.name), getattr(right, field.name)
            if isinstance(x, np.ndarray):
                np.testing.assert_array_equal(x, y, err_msg=f"{part}.{field.name}")
            else:
                assert x == y, f"{part}.{field.name}"
    assert a.metadata == b.metadata and a.diagnostics == b.diagnostics
    assert (a.lines_read, a.format, a.counts_per_g) == (b.lines_read, b.format, b.counts_per_g)


@pytest.mark.parametrize("platform", ["android", "ios"])
def test_the_folder_and_the_zip_give_the_same_log(exports, platform):
    folder, archive = read_log(exports[f"{platform} folder"]), read_log(exports[f"{platform} zip"])
    assert folder.format == archive.format == "sensorlogger"
    _same_log(folder, archive)


def test_the_export_holds_the_drive_the_simulator_made(exports):
    drive, params = _drive()
    log = read_log(exports["android folder"])
    assert log.diagnostics == ()
    np.testing.assert_allclose(log.fixes.time_s, drive.epoch_time_s)
    np.testing.assert_allclose(log.fixes.speed_kmh, drive.gps_speed_kmh, atol=2e-3)
    np.testing.assert_allclose(log.fixes.lon_deg, drive.gps_lon_deg, atol=1e-8)
    np.testing.assert_allclose(log.accel.time_s, drive.accel_time_s, atol=1e-9)
    # m/s^2 to 1e-6 in the file: counts back to within 1e-5
    np.testing.assert_allclose(log.accel.counts, drive.accel_counts, atol=1e-5)
    assert log.gyro is not None and log.gyro.source == "Gyroscope.csv (calibrated)"
    np.testing.assert_allclose(log.gyro.time_s, log.accel.time_s)
    np.testing.assert_allclose(log.gyro.rate_rad_s, simulate_gyro(params), atol=1e-6)
    assert log.gyro.accel_sign == 1.0  # Android: the specific force, and the attitude agrees
    assert log.barometer is not None and log.barometer.source == "relative altitude"
    truth = np.interp(log.barometer.time_s, drive.epoch_time_s, drive.true_alt_m)
    assert np.abs(log.barometer.height_m - (truth - truth[0])).max() < 0.5
    assert log.metadata["start_time"] == "2019-05-24T23:00:00.000Z"
    assert log.metadata["app"].startswith("Sensor Logger") and "android" in log.metadata["app"]


def test_the_attitude_points_up_where_the_accelerometer_reads_gravity(exports):
    """The phone stands on its edge in the dash mount (x up): the attitude's up is about
    +x, and the readings at rest are g along it (Android) or against it (iOS)."""
    for platform, sign in (("android", 1.0), ("ios", -1.0)):
        log = read_log(exports[f"{platform} folder"])
        up = log.attitude.up()
        assert np.all(up[:, 0] > 0.98)  # x up, leaning back 3-8 degrees
        np.testing.assert_allclose(np.linalg.norm(log.attitude.quaternion, axis=1), 1.0)
        standing = log.accel.time_s < 5.0  # the dash drive stands for its first 18 s
        mean = log.accel.counts[standing].mean(axis=0) / COUNTS_PER_G
        assert float(mean @ up[standing].mean(axis=0)) == pytest.approx(sign, abs=0.02)
        assert log.gyro.accel_sign == sign


def test_ios_sums_the_accelerometer_and_gravity_in_its_own_sign(exports):
    drive, _ = _drive()
    log = read_log(exports["ios folder"])
    assert log.metadata["accel_source"] == "Accelerometer.csv + Gravity.csv (gravity interpolated)"
    np.testing.assert_allclose(log.accel.counts, -np.asarray(drive.accel_counts), atol=2e-5)


def test_the_barometer_falls_back_to_the_pressure(tmp_path, exports):
    folder = tmp_path / "export"
    shutil.copytree(exports["android folder"], folder)
    lines = (folder / "Barometer.csv").read_text().splitlines()
    rows = [line.split(",") for line in lines]
    (folder / "Barometer.csv").write_text("".join(f"{r[0]},{r[1]},{r[3]}\n" for r in rows))
    log = read_log(folder)
    assert log.barometer.source == "pressure" and "(in hPa" in log.metadata["barometer"]
    relative = read_log(exports["android folder"]).barometer
    np.testing.assert_allclose(log.barometer.height_m, relative.height_m, atol=0.05)


def _without(tmp_path: Path, source: Path, *names: str) -> Path:
    folder = tmp_path / "partial"
    shutil.copytree(source, folder)
    for name in names:
        (folder / name).unlink()
    return folder


@pytest.mark.parametrize(
    "removed, needle",
    [
        (("Location.csv",), "no Location.csv (the GPS)"),
        (("TotalAcceleration.csv",), "no TotalAcceleration.csv or Accelerometer.csv with"),
        (("Location.csv", "TotalAcceleration.csv"), "(the GPS) and no TotalAcceleration.csv"),
    ],
)
def test_a_partial_export_is_refused_in_one_line_naming_what_is_missing(
    tmp_path, exports, removed, needle
):
    folder = _without(tmp_path, exports["android folder"], *removed)
    with pytest.raises(LogFormatError, match=r"not a whole Sensor Logger export") as err:
        read_log(folder)
    assert needle in str(err.value) and "; it has Barometer.csv, Gyroscope.csv" in str(err.value)
    result = run_cli("replay", folder, "--save", tmp_path / "out.rrd")
    lines = result.stderr.strip().splitlines()
    assert result.exit_code == 1 and len(lines) == 1, result.stderr
    assert lines[0].startswith(f"gpsg-viz: error: {folder}: not a whole") and needle in lines[0]


def test_accelerometer_without_gravity_is_named(tmp_path, exports):
    folder = _without(tmp_path, exports["ios folder"], "Gravity.csv")
    with pytest.raises(LogFormatError, match=r"\(Accelerometer.csv alone is not enough\)"):
        read_log(folder)


def test_a_garbage_gyroscope_row_is_a_skipped_line_naming_its_file(tmp_path, exports):
    folder = tmp_path / "export"
    shutil.copytree(exports["android folder"], folder)
    lines = (folder / "Gyroscope.csv").read_text().splitlines(keepends=True)
    lines[5] = lines[5].rsplit(",", 1)[0] + ",abc\n"
    lines[9] = lines[9].rsplit(",", 1)[0] + ",1e9\n"
    (folder / "Gyroscope.csv").write_text("".join(lines))
    log = read_log(folder)
    assert [(d.line, d.reason) for d in log.diagnostics] == [
        (6, "Gyroscope.csv: x is not a number ('abc')"),
        (10, "Gyroscope.csv: x is out of range ('1e9')"),
    ]
    assert len(log.gyro) == len(log.accel) - 2


def test_a_broken_optional_header_costs_that_sensor_only(tmp_path, exports):
    folder = tmp_path / "export"
    shutil.copytree(exports["android folder"], folder)
    text = (folder / "Orientation.csv").read_text()
    (folder / "Orientation.csv").write_text(text.replace(",qw,", ",qq,", 1))
    log = read_log(folder)
    assert log.attitude is None and log.gyro is not None
    assert [d.reason for d in log.diagnostics] == [
        "Orientation.csv has no qw column: the file is not read"
    ]
    text = (folder / "Location.csv").read_text()
    (folder / "Location.csv").write_text(text.replace(",latitude", ",lat", 1))
    with pytest.raises(LogFormatError, match=r"Location.csv has no latitude column") as err:
        read_log(folder)
    assert err.value.line == 1


def test_detection_by_content(tmp_path, exports):
    archive = exports["android zip"]
    assert sensorlogger.sniff(archive.read_bytes()[:65536])
    nested = tmp_path / "nested.zip"  # the export's folder zipped, as a file manager does
    with zipfile.ZipFile(archive) as source, zipfile.ZipFile(nested, "w") as out:
        for name in source.namelist():
            out.writestr(f"2019-05-24_23-00-00/{name}", source.read(name))
    assert sensorlogger.sniff(nested.read_bytes()[:65536])
    _same_log(read_log(nested), read_log(archive))
    other = tmp_path / "other.zip"
    with zipfile.ZipFile(other, "w") as out:
        out.writestr("notes.txt", "hello")
    assert not sensorlogger.sniff(other.read_bytes())
    with pytest.raises(LogFormatError, match="not a log of any known format"):
        read_log(other)
    lone = tmp_path / "Location.csv"
    shutil.copy(exports["android folder"] / "Location.csv", lone)
    with pytest.raises(LogFormatError, match="one file of a Sensor Logger export"):
        read_log(lone)
    plain = tmp_path / "plain"
    plain.mkdir()
    (plain / "README.txt").write_text("no export\n")
    with pytest.raises(LogFormatError, match="is a directory, not a log file"):
        read_log(plain)
    double = tmp_path / "double.zip"
    with zipfile.ZipFile(archive) as source, zipfile.ZipFile(double, "w") as out:
        for folder in ("a", "b"):
            for name in source.namelist():
                out.writestr(f"{folder}/{name}", source.read(name))
    with pytest.raises(LogFormatError, match=r"holds 2 exports \(a/, b/\)"):
        read_log(double)


def test_a_damaged_zip_is_one_line(tmp_path, exports):
    data = bytearray(exports["android zip"].read_bytes())
    cut = tmp_path / "cut.zip"
    cut.write_bytes(bytes(data[: len(data) // 2]))
    result = run_cli("replay", cut, "--save", tmp_path / "out.rrd")
    lines = result.stderr.strip().splitlines()
    assert result.exit_code == 1 and len(lines) == 1 and str(cut) in lines[0], result.stderr
    flipped = tmp_path / "flipped.zip"
    data[len(data) // 3] ^= 0xFF  # inside a member's compressed bytes
    flipped.write_bytes(bytes(data))
    with pytest.raises(LogFormatError, match=r"flipped\.zip"):
        read_log(flipped)


def test_the_export_hash_follows_every_file(tmp_path, exports):
    folder = tmp_path / "export"
    shutil.copytree(exports["android folder"], folder)
    before = sensorlogger.export_sha256(folder)
    (folder / "notes.txt").write_text("not part of the export\n")
    assert sensorlogger.export_sha256(folder) == before
    with (folder / "Gyroscope.csv").open("a") as handle:
        handle.write("\n")
    assert sensorlogger.export_sha256(folder) != before


def test_replay_and_compare_take_the_folder(tmp_path, exports):
    folder = exports["android folder"]
    out = tmp_path / "out.rrd"
    replayed = run_cli("replay", folder, "--save", out, "--outage", "20:30")
    assert replayed.exit_code == 0, replayed.stderr
    assert out.stat().st_size > 0
    compared = run_cli("compare", folder, exports["android zip"], "--outage", "20:30", "--json")
    assert compared.exit_code == 0, compared.stderr
    documents = json.loads(compared.stdout)
    assert [d["input"]["format"] for d in documents] == ["sensorlogger"] * 2
    assert documents[0]["input"]["sha256"] == sensorlogger.export_sha256(folder)
    assert documents[0]["methods"] == documents[1]["methods"]


def test_fleet_takes_an_export_folder_as_one_log(tmp_path, exports):
    inputs = tmp_path / "inputs"
    shutil.copytree(exports["android folder"], inputs / "drive_a")
    shutil.copy(exports["ios zip"], inputs / "drive_b.zip")
    (inputs / "README.txt").write_text("not a log\n")
    out = tmp_path / "fleet"
    result = run_cli(
        "fleet", inputs, "--out", out, "--outage-every", "20", "--outage-length", "10",
        "--method", "hold", "--workers", "0",
    )  # fmt: skip
    assert result.exit_code == 0, result.stderr
    rows = pq.read_table(out / "fleet.parquet").to_pylist()
    logs = sorted({(Path(r["log"]).name, r["status"], r["format"]) for r in rows})
    assert logs == [("drive_a", "ok", "sensorlogger"), ("drive_b.zip", "ok", "sensorlogger")]


def test_simulate_writes_an_export(tmp_path):
    for name in ("drive", "drive.zip"):
        out = tmp_path / name
        result = run_cli(
            "simulate", out, "--device", "segment", "--format", "sensorlogger", "--duration", "20"
        )
        assert result.exit_code == 0, result.stderr
        log = read_log(out)
        assert log.format == "sensorlogger" and log.gyro is not None and log.attitude is not None
    bad = run_cli("simulate", tmp_path / "x", "--format", "gpx")
    assert bad.exit_code == 2 and "--format: unknown format 'gpx'" in bad.stderr
    drive = device_class("segment", duration_s=20).write(
        tmp_path / "direct", log_format=SENSORLOGGER
    )
    np.testing.assert_allclose(
        read_log(tmp_path / "direct").accel.counts, drive.accel_counts, atol=1e-5
    )


def test_counts_follow_counts_per_g(exports):
    log = sensorlogger.read_sensorlogger(exports["android folder"], counts_per_g=256.0)
    base = read_log(exports["android folder"])
    np.testing.assert_allclose(log.accel.counts, base.accel.counts * 4.0)
    np.testing.assert_allclose(
        np.linalg.norm(base.accel.counts[:25], axis=1).mean(), COUNTS_PER_G, rtol=0.02
    )  # m/s^2 over GRAVITY_MS2: a phone at rest reads 1 g


def test_the_barometers_height_is_the_altitude_the_cabin_and_the_phones_filter():
    """By hand: the cabin adds kappa v^2 / 2g; a first-order filter of time constant tau
    moves each second by 1 - exp(-1 / tau) of the way to the input; the noise is its own
    stream's, so two noise levels differ by their ratio alone."""
    params = DriveParams(seed=3, duration_s=60.0, grade="hills", barometer=True)
    drive = simulate_drive(params)
    altitude = true_altitude_m(drive.true_east_m, params)
    quiet = barometer_height_m(drive, dataclasses.replace(params, baro_noise_m=0.0))
    np.testing.assert_allclose(quiet, altitude, atol=1e-12)
    cabin = dataclasses.replace(params, baro_noise_m=0.0, baro_cabin=0.15)
    extra = barometer_height_m(drive, cabin) - altitude
    np.testing.assert_allclose(
        extra, 0.15 * drive.true_speed_mps**2 / (2 * GRAVITY_MS2), atol=1e-12
    )
    late = barometer_height_m(
        drive, dataclasses.replace(params, baro_noise_m=0.0, baro_smoothing_s=2.0)
    )
    kept = math.exp(-1.0 / 2.0)
    expected = [altitude[0]]
    for value in altitude[1:]:
        expected.append(kept * expected[-1] + (1.0 - kept) * value)
    np.testing.assert_allclose(late, expected, atol=1e-9)
    noise_1 = barometer_height_m(drive, dataclasses.replace(params, baro_noise_m=0.1)) - altitude
    noise_3 = barometer_height_m(drive, dataclasses.replace(params, baro_noise_m=0.3)) - altitude
    np.testing.assert_allclose(noise_3, 3.0 * noise_1, atol=1e-9)


def test_the_barometer_class_writes_an_ios_export_with_its_barometer(tmp_path):
    path = tmp_path / "barometer.zip"
    device = device_class("barometer", 2, duration_s=60.0)
    drive = device.write(path)
    log = read_log(str(path))
    assert log.format == "sensorlogger" and "ios" in log.metadata["app"]
    assert log.barometer is not None and log.gyro is not None
    expected = barometer_height_m(drive, device.params())
    np.testing.assert_allclose(log.barometer.height_m, expected - expected[0], atol=1e-3)
