"""NMEA beyond the basics in the native reader: GGA altitude, implausible fixes, broken ticks."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pynmea2
import pytest
from conftest import SAMPLE, run_cli

from gpsg_viz.config import Outage, ReplayConfig
from gpsg_viz.logs import read_log
from gpsg_viz.pipeline.replay import replay
from gpsg_viz.simulate import DriveParams, simulate_drive
from gpsg_viz.simulate.native_writer import write_native_log


def sentence(body: str) -> str:
    return f"${body}*{pynmea2.NMEASentence.checksum(body):02X}"


def with_line(index: int, body: str) -> str:
    lines = SAMPLE.read_text().splitlines()
    fix_lines = [i for i, line in enumerate(lines) if line.startswith("$GPRMC")]
    lines[fix_lines[index]] = sentence(body)
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize(
    "field, value, reason",
    [
        ("speed", "600.0", "not within 0-500"),  # 600 knots = 1111 km/h
        ("speed", "-3.0", "not within 0-500"),
        ("speed", "nan", "not within 0-500"),
        ("lat", "4447.0000", "position jumps"),  # 20 degrees north in one second
    ],
)
def test_implausible_fixes_become_epochs_without_gps(tmp_path, field, value, reason):
    lat, speed = "2446.8000", "0.00"
    if field == "speed":
        speed = value
    else:
        lat = value
    log_path = tmp_path / "glitch.log"
    log_path.write_text(
        with_line(40, f"GPRMC,080040.00,A,{lat},N,12100.0000,E,{speed},90.0,010309,,,A")
    )
    log = read_log(log_path)
    assert len(log.fixes) == 126 and not log.fixes.valid[40]
    assert np.isnan(log.fixes.speed_kmh[40]) and log.fixes.valid[39] and log.fixes.valid[41]
    assert any(reason in d.reason for d in log.diagnostics)


def test_gga_altitude_joins_its_fix_before_or_after(tmp_path):
    lines = SAMPLE.read_text().splitlines()
    out = []
    for line in lines:
        if line.startswith("$GPRMC,080010"):  # GGA before its RMC
            out.append(
                sentence("GPGGA,080010.00,2446.8000,N,12100.0000,E,1,08,0.9,123.4,M,0.0,M,,")
            )
        out.append(line)
        if line.startswith("$GPRMC,080020"):  # GGA after its RMC
            out.append(
                sentence("GPGGA,080020.00,2446.8000,N,12100.0000,E,1,08,0.9,130.0,M,0.0,M,,")
            )
        if line.startswith("$GPRMC,080030"):  # fix quality 0: no altitude
            out.append(
                sentence("GPGGA,080030.00,2446.8000,N,12100.0000,E,0,00,0.0,999.0,M,0.0,M,,")
            )
    path = tmp_path / "gga.log"
    path.write_text("\n".join(out) + "\n")
    alt = read_log(path).fixes.alt_m
    assert alt[10] == pytest.approx(123.4) and alt[20] == pytest.approx(130.0)
    assert np.isnan(alt[30]) and np.isnan(alt[0])
    assert read_log(SAMPLE).fixes.alt_m is None  # a log without GGA has no altitude


def test_ticks_that_run_into_the_future_fall_back_to_positions(tmp_path):
    lines = SAMPLE.read_text().splitlines()
    last = max(i for i, line in enumerate(lines) if line.startswith("$PGACC"))
    lines[last] = sentence("PGACC,0,0,64,9000000000000000000")
    path = tmp_path / "tick.log"
    path.write_text("\n".join(lines) + "\n")
    log = read_log(path)
    assert log.accel.time_s.max() <= log.fixes.time_s[-1] + 1.0


def test_counts_per_g_must_be_finite(tmp_path):
    path = tmp_path / "inf.log"
    path.write_text(SAMPLE.read_text().replace("# counts_per_g: 64", "# counts_per_g: inf"))
    result = run_cli("replay", path)
    assert result.exit_code == 1 and "counts_per_g" in result.output


@pytest.fixture(scope="module")
def steady_climb(tmp_path_factory):
    """A 125 Hz drive up a steady 2 % slope with GGA altitude, as the simulator writes it."""
    path = tmp_path_factory.mktemp("grade") / "steady.log"
    params = DriveParams(seed=3, grade="steady", duration_s=375.0, accel_hz=25)
    write_native_log(path, simulate_drive(params), params)
    return read_log(path)


def test_grade_is_estimated_within_half_a_percent_on_a_steady_slope(steady_climb):
    result = replay(steady_climb, ReplayConfig(gps_lag_s=5.0))
    grade = result.grade.grade
    moved = np.isfinite(grade) & (result.grade.distance_m > 600.0)  # after one 500 m window
    assert moved.sum() > 50
    assert np.all(np.abs(grade[moved] - 0.02) < 0.005)


def test_grade_compensation_cuts_the_kalman_filter_outage_error(tmp_path):
    """A flat start, then a 3 % climb: the bias measured at rest knows nothing of the climb.
    The grade from GPS altitude takes it out; without it, the filter that learns how the
    reading beyond GPS wanders (learn_bias_walk) follows the climb as bias: either cuts
    the error of the filter that does neither."""
    from gpsg_viz.config import parse_method

    profile = SAMPLE.parent / "grade_ramp.csv"
    path = tmp_path / "ramp.log"
    params = DriveParams(seed=4, grade=str(profile), duration_s=1000.0)
    write_native_log(path, simulate_drive(params), params)
    log = read_log(path)
    windows = [(s, s + 30.0) for s in range(300, 700, 40)]  # on the climb

    def error(method: str, grade: bool) -> float:
        config = ReplayConfig(methods=(parse_method(method),), gps_lag_s=5.0, grade=grade)
        runs = [replay(log, dataclasses.replace(config, outages=(Outage(*w),))) for w in windows]
        name = config.methods[0].name
        return float(np.mean([run.methods[name].outage.rmse_kmh for run in runs]))

    neither = error("kf:learn_bias_walk=off", False)
    assert error("kf:learn_bias_walk=off", True) < 0.8 * neither
    assert error("kf", True) < 0.8 * neither
    assert error("kf", False) < 0.8 * neither
    metrics = tmp_path / "m.json"
    assert run_cli("replay", path, "--outage", "300:330", "--metrics-json", metrics).exit_code == 0
    assert json.loads(metrics.read_text())["grade"]["compensated"] is True


def test_a_gps_outage_is_filled_with_epochs_without_gps(tmp_path):
    """Five RMC lines missing (a tunnel): five invalid fixes in their place, as in every format.

    The samples of those seconds move to the inserted epochs by their times, and the
    samples and epochs around the outage are those of the log without it.
    """
    lines = SAMPLE.read_text().splitlines()
    fix_lines = [i for i, line in enumerate(lines) if line.startswith("$GPRMC")]
    gone = set(fix_lines[50:55])
    path = tmp_path / "tunnel.log"
    path.write_text("\n".join(line for i, line in enumerate(lines) if i not in gone) + "\n")
    whole, log = read_log(SAMPLE), read_log(path)
    assert len(log.fixes) == len(whole.fixes) == 126
    assert not log.fixes.valid[50:55].any() and log.fixes.valid[49] and log.fixes.valid[55]
    assert (log.fixes.line[50:55] == 0).all() and np.isnan(log.fixes.speed_kmh[50:55]).all()
    np.testing.assert_allclose(log.fixes.time_s, whole.fixes.time_s)
    assert log.metadata["gps_gaps"] == "1 gap, 6 s, 5 invalid fixes inserted"
    np.testing.assert_array_equal(log.accel.counts, whole.accel.counts)
    np.testing.assert_allclose(log.accel.time_s, whole.accel.time_s)
    np.testing.assert_array_equal(log.accel.epoch, whole.accel.epoch)  # back in their seconds
    assert not log.diagnostics


def test_a_gps_outage_in_a_log_with_ticks_moves_its_samples_by_time(tmp_path):
    params = DriveParams(seed=5, duration_s=60.0, accel_hz=25)
    full = tmp_path / "full.log"
    write_native_log(full, simulate_drive(params), params)
    lines = full.read_bytes().splitlines(keepends=True)
    fix_lines = [i for i, line in enumerate(lines) if line.startswith(b"$GPRMC")]
    gone = set(fix_lines[20:30])
    cut = tmp_path / "outage.log"
    cut.write_bytes(b"".join(line for i, line in enumerate(lines) if i not in gone))
    whole, log = read_log(full), read_log(cut)
    assert len(log.fixes) == len(whole.fixes) and not log.fixes.valid[20:30].any()
    assert log.accel.tick_ms is not None
    np.testing.assert_allclose(log.accel.time_s, whole.accel.time_s, atol=1e-9)
    np.testing.assert_array_equal(log.accel.epoch, whole.accel.epoch)
    # a block at a time gives the same epochs as the whole arrays
    blocks = np.concatenate([b.epoch for b in log.accel.blocks(rows=100)])
    np.testing.assert_array_equal(blocks, log.accel.epoch)


def test_a_bad_checksum_reason_is_words_not_a_python_tuple(tmp_path):
    lines = SAMPLE.read_text().splitlines()
    index = next(i for i, line in enumerate(lines) if line.startswith("$GPRMC"))
    body, checksum = lines[index].rsplit("*", 1)
    wrong = f"{int(checksum, 16) ^ 0x5A:02X}"
    lines[index] = f"{body}*{wrong}"
    path = tmp_path / "bad.log"
    path.write_text("\n".join(lines) + "\n")
    (skipped,) = read_log(path).diagnostics
    assert skipped.reason == f"bad checksum (the line says {wrong}, its content gives {checksum})"


def test_a_document_quoting_sentences_is_no_native_log(tmp_path):
    """The recordings' README quotes `$PGACC` and `$GPRMC` lines in its prose: the fleet
    took it for a log. Sentences and comments must be half the lines with text; a log
    with a third of its lines garbage still is one."""
    from gpsg_viz.logs.native import sniff

    root = SAMPLE.parent
    assert not sniff((root / "README.md").read_bytes()[:65536])
    log = (root / "thesis_drive.log").read_bytes()
    assert sniff(log[:65536])
    lines = log.splitlines(keepends=True)[:90]
    noisy = b"".join(line + (b"garbage here\n" if i % 2 else b"") for i, line in enumerate(lines))
    assert sniff(noisy)
