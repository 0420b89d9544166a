"""The device classes: each writes a log the tool reads, with the properties it promises."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
from conftest import run_cli

from gpsg_viz.logs import read_log
from gpsg_viz.simulate.devices import (
    DEVICE_CLASSES,
    LINE_CHARS,
    NATIVE,
    SENSORLOGGER,
    DeviceClass,
    describe,
    device_class,
)
from gpsg_viz.simulate.drive import SimulatedDrive
from gpsg_viz.simulate.phone_writer import HEADER

GRAVITY_COUNTS = 64.0
# each class's test length (segment keeps its own 60 s)
SHORT_S = {"thesis": 60.0, "dash": 40.0, "highway": 60.0, "segment": None, "stopgo": 40.0}
SHORT_S |= {"accel1hz": 60.0, "slip": 40.0, "winding": 60.0, "barometer": 60.0}
FORMATS = {NATIVE: "native", SENSORLOGGER: "sensorlogger"}  # the rest: the phone CSV


def _write(
    tmp_path: Path, name: str, seed: int = 1, duration_s: float | None = None
) -> tuple[DeviceClass, SimulatedDrive, Path, Path]:
    device = device_class(name, seed, duration_s)
    log = tmp_path / f"{name}_{seed}{device.suffix}"
    truth = tmp_path / f"{name}_{seed}_truth.csv"
    return device, device.write(log, truth), log, truth


def _truth(path: Path) -> dict[str, np.ndarray]:
    with path.open() as f:
        rows = list(csv.DictReader(f))
    return {key: np.array([float(r[key]) for r in rows]) for key in rows[0]}


def _epoch_means_and_spread(log) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per epoch: mean reading (n, 3), spread (sqrt of the summed per-axis variance), count."""
    n = len(log.fixes.time_s)
    inside = log.accel.epoch < n
    epoch, counts = log.accel.epoch[inside], log.accel.counts[inside]
    number = np.bincount(epoch, minlength=n)
    total = np.stack([np.bincount(epoch, counts[:, a], minlength=n) for a in range(3)], axis=1)
    square = np.stack([np.bincount(epoch, counts[:, a] ** 2, minlength=n) for a in range(3)], 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = total / number[:, None]
        spread = np.sqrt(np.clip(square / number[:, None] - mean**2, 0, None).sum(axis=1))
    return mean, spread, number


@pytest.mark.parametrize("name", list(DEVICE_CLASSES))
def test_every_class_writes_a_log_the_tool_reads(tmp_path: Path, name: str) -> None:
    device, drive, path, truth = _write(tmp_path, name, duration_s=SHORT_S[name])
    log = read_log(path)
    assert log.format == FORMATS.get(device.writes, "csv")
    assert log.diagnostics == ()
    n_ep = len(drive.epoch_time_s)
    assert len(log.fixes.time_s) == n_ep and bool(np.all(log.fixes.valid))
    np.testing.assert_allclose(log.fixes.time_s - log.fixes.time_s[0], drive.epoch_time_s)
    np.testing.assert_allclose(log.fixes.speed_kmh, drive.gps_speed_kmh, atol=0.01)
    assert len(log.accel) == n_ep * drive.samples_per_epoch
    assert len(_truth(truth)["true_speed_kmh"]) == n_ep
    again = device_class(name, 1, SHORT_S[name])
    other = tmp_path / f"again{path.suffix}"
    again.write(other)
    assert other.read_bytes() == path.read_bytes()  # same class and seed, same bytes
    device_class(name, 2, SHORT_S[name]).write(other)
    assert other.read_bytes() != path.read_bytes()


def test_each_class_describes_itself_in_one_line_and_a_table() -> None:
    for name, cls in DEVICE_CLASSES.items():
        assert cls.name == name and "\n" not in cls.summary
        assert len(f"{name}: {cls.summary}") <= LINE_CHARS, name
        lines = describe(cls.fields)
        assert len(lines) == len(cls.fields) and any(ln.startswith("duration_s") for ln in lines)


def test_thesis_is_the_board_in_a_smooth_car_moving_from_the_first_fix(tmp_path: Path) -> None:
    _, drive, path, _ = _write(tmp_path, "thesis", duration_s=125.0)
    header = path.read_text().split("$", 1)[0]
    assert "# device_class: thesis" in header and "# gps_lag_s: 2.0" in header
    log = read_log(path)
    counts = log.accel.counts
    assert np.all(counts == np.round(counts)) and log.counts_per_g == GRAVITY_COUNTS
    mean, spread, number = _epoch_means_and_spread(log)
    assert np.all(number == 10)  # 10 samples per 1 Hz fix
    assert drive.true_speed_kmh[0] > 20 and log.fixes.speed_kmh[0] > 10  # moving at once
    moving = drive.true_speed_mps > 0
    assert np.median(spread[moving]) < 1.0 and np.percentile(spread[moving], 90) < 1.3
    standing = drive.true_speed_mps == 0
    assert standing.sum() > 10  # it stops later in the cycle, on its bias
    assert np.mean(mean[standing, 0]) == pytest.approx(1.3, abs=0.15)


def test_dash_has_gravity_on_x_and_a_small_tilt(tmp_path: Path) -> None:
    _, drive, path, _ = _write(tmp_path, "dash", seed=3, duration_s=40.0)
    mean, _, _ = _epoch_means_and_spread(read_log(path))
    g = mean[drive.true_speed_mps == 0].mean(axis=0) / GRAVITY_COUNTS  # standing: gravity
    assert abs(g[0]) > 0.98 and abs(g[1]) < 0.1 and 0.04 < abs(g[2]) < 0.16  # 3-8 degrees
    assert np.linalg.norm(g) == pytest.approx(1.0, abs=0.02)
    assert g[0] < 0  # iOS reports minus the specific force: "up" reads -1 g


def test_highway_is_fast_graded_and_has_no_barometer(tmp_path: Path) -> None:
    _, _, path, truth = _write(tmp_path, "highway", duration_s=90.0)
    header = path.read_text(encoding="utf-8").splitlines()[0].split(",")
    assert tuple(header) == HEADER
    assert not any("pressure" in h.lower() or "relative" in h.lower() for h in header)
    assert read_log(path).barometer is None
    rows = _truth(truth)
    grade = rows["grade_percent"]
    assert np.all(np.abs(grade) <= 5.0) and np.ptp(grade) > 2.0
    speed = rows["true_speed_kmh"]
    assert speed.min() >= 90.0 - 1e-9 and speed.max() <= 110.0 + 1e-9
    assert read_log(path).metadata["accel_unit"] == "g (header)"


def test_segment_is_sixty_seconds_moving_throughout(tmp_path: Path) -> None:
    _, drive, path, _ = _write(tmp_path, "segment", seed=5)
    log = read_log(path)
    assert log.fixes.time_s[-1] - log.fixes.time_s[0] == pytest.approx(60.0)
    assert np.all(drive.true_speed_kmh > 80) and np.all(log.fixes.speed_kmh > 80)


def test_stopgo_stands_about_a_third_of_the_time(tmp_path: Path) -> None:
    _, drive, path, _ = _write(tmp_path, "stopgo", duration_s=180.0)
    standing = read_log(path).fixes.speed_kmh == 0
    assert 0.28 < np.mean(drive.true_speed_mps == 0) < 0.4
    assert 0.28 < np.mean(standing) < 0.4
    starts = np.flatnonzero(np.diff(standing.astype(int)) == 1)
    assert len(starts) >= 3  # stop and go, again and again


def test_accel1hz_logs_one_sample_per_fix(tmp_path: Path) -> None:
    _, _, path, _ = _write(tmp_path, "accel1hz", duration_s=60.0)
    log = read_log(path)
    _, _, number = _epoch_means_and_spread(log)
    assert np.all(number == 1)
    np.testing.assert_allclose(log.accel.time_s, log.fixes.time_s)


def _heading_deg(mean_xy: np.ndarray, dv_counts: np.ndarray) -> float:
    """Direction in the sensor's x-y plane whose reading follows the car's acceleration."""
    design = np.column_stack([dv_counts, np.ones_like(dv_counts)])
    w = np.linalg.lstsq(design, mean_xy, rcond=None)[0][0]
    return float(np.degrees(np.arctan2(w[1], w[0])))


def test_slip_turns_the_axes_at_half_time(tmp_path: Path) -> None:
    device, _, path, truth = _write(tmp_path, "slip", seed=2, duration_s=250.0)
    mount = device.params().mount
    assert mount.slip_s == 125.0
    log = read_log(path)
    mean, _, _ = _epoch_means_and_spread(log)
    speed = _truth(truth)["true_speed_kmh"] / 3.6
    dv_counts = np.diff(speed) / 9.81 * GRAVITY_COUNTS  # the mean acceleration of epoch k
    t = log.fixes.time_s[1:] - log.fixes.time_s[0]
    before, after = t <= 124, t > 126
    turn = _heading_deg(mean[1:][after, :2], dv_counts[after])
    turn -= _heading_deg(mean[1:][before, :2], dv_counts[before])
    turn = (turn + 180) % 360 - 180
    # the phone turned by `angle` about up (its y axis now that far from forward): in its
    # own axes, the car's forward turned the other way
    angle = np.degrees(np.arctan2(mount.slipped[1][1], mount.slipped[1][0]))
    assert 20 <= abs(angle) <= 40 and turn == pytest.approx(-angle, abs=3)


# --- the CLI ----------------------------------------------------------------------------------


def test_cli_device_writes_the_class_log_and_truth(tmp_path: Path) -> None:
    out, truth = tmp_path / "cli.csv", tmp_path / "cli_truth.csv"
    done = run_cli(
        "simulate", out, "--device", "stopgo", "--seed", 4, "--duration", 30, "--truth", truth
    )
    assert done.exit_code == 0, done.output
    assert "device stopgo: phone CSV, 30 s" in done.output
    _, _, log, own_truth = _write(tmp_path, "stopgo", seed=4, duration_s=30.0)
    assert out.read_bytes() == log.read_bytes()
    assert truth.read_bytes() == own_truth.read_bytes()


def test_cli_device_keeps_the_class_duration_unless_given(tmp_path: Path) -> None:
    out = tmp_path / "segment.csv"
    assert run_cli("simulate", out, "--device", "segment").exit_code == 0
    assert len(read_log(out).fixes.time_s) == 61
    native = tmp_path / "thesis.log"
    assert run_cli("simulate", native, "--device", "thesis", "--duration", 20).exit_code == 0
    assert read_log(native).format == "native" and len(read_log(native).fixes.time_s) == 21


def test_cli_help_lists_every_class_with_its_line() -> None:
    done = run_cli("simulate", "--help")
    text = " ".join(done.output.split())
    assert "--device" in text
    for name, cls in DEVICE_CLASSES.items():
        assert f"{name}: {cls.summary}" in text


def test_cli_unknown_device_is_a_one_line_usage_error(tmp_path: Path) -> None:
    done = run_cli("simulate", tmp_path / "x.csv", "--device", "tractor")
    assert done.exit_code == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "unknown device class 'tractor'" in lines[0]
    assert all(name in lines[0] for name in DEVICE_CLASSES)
    assert not (tmp_path / "x.csv").exists()


def test_cli_device_refuses_the_options_it_sets(tmp_path: Path) -> None:
    done = run_cli("simulate", tmp_path / "x.csv", "--device", "dash", "--accel-hz", 5)
    assert done.exit_code == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "--accel-hz" in lines[0] and "--device dash" in lines[0]
    assert not (tmp_path / "x.csv").exists()
