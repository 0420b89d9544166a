"""`gpsg-viz info`: what a user learns about a log before replaying it."""

from __future__ import annotations

import json
import re

import numpy as np
import pynmea2
import pytest
from conftest import SAMPLE, SHARED, run_cli

from gpsg_viz.logs.info.summary import log_summary
from gpsg_viz.logs.native.sentences import gacc_sentence

TRIP2 = SHARED / "data" / "ikhyd_iphone_car" / "trip2_with_obd.csv"


def test_info_on_the_sample():
    result = run_cli("info", SAMPLE, "--json")
    assert result.exit_code == 0
    info = json.loads(result.stdout)
    assert info["format"] == "native" and info["duration_s"] == 125
    assert info["fixes"] == info["valid_fixes"] == 126 and info["samples"] == 126
    assert info["gps_rate_hz"] == 1.0 and info["accel_rate_hz"] == 1.0
    assert info["lines_skipped"] == 0 and info["gps_gaps"] == []
    assert info["metadata"]["seed"] == "2009"
    text = run_cli("info", SAMPLE).stdout
    assert "126 (126 valid), 1.0 Hz" in text and "259 read, 0 skipped" in text


def test_info_reports_gaps_and_skipped_lines(tmp_path):
    lines = SAMPLE.read_text().splitlines()
    # fixes at 30-32 s lose their fix (status V); one accelerometer line is corrupt
    for index, line in enumerate(lines):
        if line.startswith("$GPRMC,08003") and line[12] in "012":
            body = line[1 : line.index("*")].replace(",A,", ",V,", 1)
            lines[index] = f"${body}*{pynmea2.NMEASentence.checksum(body):02X}"
    corrupt = next(i for i, line in enumerate(lines) if line.startswith("$PGACC"))
    lines[corrupt] = gacc_sentence(1, 2, 3)[:-1] + "0"
    log = tmp_path / "gaps.log"
    log.write_text("\n".join(lines) + "\n")
    info = json.loads(run_cli("info", log, "--json").stdout)
    assert info["gps_gaps"] == [{"start_s": 30.0, "end_s": 32.0, "epochs": 3}]
    assert info["valid_fixes"] == 123
    assert info["lines_skipped"] == 1
    assert info["first_skipped"][0]["line"] == corrupt + 1
    assert "bad checksum" in info["first_skipped"][0]["reason"]


def test_info_on_a_file_of_no_known_format(tmp_path):
    bad = tmp_path / "bad.txt"
    bad.write_text("nothing here\n")
    result = run_cli("info", bad)
    assert result.exit_code == 1 and "not a log of any known format" in result.output


def test_the_readers_import_nothing_of_the_later_stages():
    # imports run one way: logs -> method -> record/report -> cli
    import subprocess
    import sys

    code = (
        "import sys, pkgutil, importlib, gpsg_viz.logs\n"
        "for m in pkgutil.walk_packages(gpsg_viz.logs.__path__, 'gpsg_viz.logs.'):\n"
        "    importlib.import_module(m.name)\n"
        "later = ('gpsg_viz.method', 'gpsg_viz.record', 'gpsg_viz.replay_report', 'gpsg_viz.cli',\n"
        "         'gpsg_viz.handover', 'gpsg_viz.config', 'gpsg_viz.simulate')\n"
        "print(sorted(n for n in sys.modules if n.startswith(later)))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]"


def test_info_tells_what_auto_will_do_on_the_sample():
    summary = json.loads(run_cli("info", SAMPLE, "--json").stdout)
    assert summary["standstill_at_start"]["from_start"] is True
    assert 800 < summary["distance_m"] < 900 and summary["distance_from"] == "positions"
    assert summary["extent"]["east_west_m"] > 800 and summary["altitude"] is None
    assert summary["start_time"] is None
    assert summary["suggested_options"] == []  # only non-defaults with reason to help here
    warnings = summary["calibration"]["warnings"]
    assert any("off: one sample a fix" in line for line in warnings)  # 1 Hz, not vouched
    assert any("no vertical reference" in line for line in warnings)


def test_info_agrees_with_the_replay_on_the_bias_it_reports():
    from gpsg_viz.config import ReplayConfig
    from gpsg_viz.logs import read_log
    from gpsg_viz.pipeline.health import calibration_health
    from gpsg_viz.pipeline.replay import replay

    for standing in (True, False):
        log = read_log(SAMPLE)
        if not standing:  # the same drive moving from its first fix: no standstill to use
            log.fixes.speed_kmh[:] = np.maximum(log.fixes.speed_kmh, 5.0)
        summary = log_summary(log)
        bias = replay(log, ReplayConfig(gps_lag_s=None)).bias  # no outage: the last refit
        health = calibration_health(log)
        assert summary["standstill_at_start"]["from_start"] is standing
        assert (bias.how == "stationary") is standing
        assert health["bias_how"] == bias.how
        assert health["bias_counts"] == round(bias.counts, 4)


def test_info_suggests_a_bias_only_where_none_can_be_estimated(tmp_path):
    from gpsg_viz.logs import read_log

    short = tmp_path / "short.log"
    lines = SAMPLE.read_text().splitlines()
    cut = [i for i, line in enumerate(lines) if line.startswith("$GPRMC")][12]
    short.write_text("\n".join(lines[:cut]) + "\n")  # 12 fixes: ends before --start + 5
    moving = read_log(short)
    moving.fixes.speed_kmh[:] = np.maximum(moving.fixes.speed_kmh, 5.0)
    from gpsg_viz.pipeline.health import calibration_health

    health = calibration_health(moving)
    assert health["bias_how"] == "none"
    assert [tip["option"] for tip in health["suggested"]] == ["--bias COUNTS"]
    assert any(line.startswith("bias:") for line in health["warnings"])


@pytest.mark.skipif(not TRIP2.exists(), reason="the shared iPhone drive is not here")
def test_info_on_a_phone_log_with_a_barometer_and_a_short_standstill():
    summary = json.loads(run_cli("info", TRIP2, "--json").stdout)
    assert summary["start_time"].startswith("2019-05-24T18:08")
    assert summary["altitude"]["fixes"] == 137
    standstill = summary["standstill_at_start"]
    assert standstill["from_start"] is False and 8 < standstill["standing_s"] < 10
    # --start 0 and --grade gps were measured to hurt; the defaults are not suggestions
    assert summary["suggested_options"] == []
    assert summary["calibration"]["warnings"] == []  # a barometer, an axis, a detector
    assert summary["calibration"]["grade"] == "baro"
    text = run_cli("info", TRIP2).stdout
    assert "--start 0" not in text and "warning" not in text


def _shifted_sample(from_fix: int, seconds: int, date: str | None = None) -> str:
    """The sample with its fixes from `from_fix` on `seconds` later (and their samples' ticks),
    or with that one fix's date set to `date`."""
    out, seen = [], 0
    for line in SAMPLE.read_text().splitlines():
        body = line[1 : line.index("*")] if line.startswith("$") else None
        if body is not None and body.startswith("GPRMC"):
            seen += 1
            fields = body.split(",")
            if date is not None and seen == from_fix + 1:
                fields[9] = date
            elif date is None and seen > from_fix:
                stamp = int(fields[1][:2]) * 3600 + int(fields[1][2:4]) * 60 + int(fields[1][4:6])
                stamp += seconds
                fields[1] = f"{stamp // 3600:02d}{stamp // 60 % 60:02d}{stamp % 60:02d}.00"
            body = ",".join(fields)
        elif body is not None and body.startswith("PGACC") and date is None and seen >= from_fix:
            fields = body.split(",")
            fields[4] = str(int(fields[4]) + 1000 * seconds)
            body = ",".join(fields)
        out.append(line if body is None else f"${body}*{pynmea2.NMEASentence.checksum(body):02X}")
    return "\n".join(out) + "\n"


def test_info_lists_a_gap_too_long_to_fill_as_the_metadata_counts_it(tmp_path):
    """Two hours off in a two-minute log: more than gaps.py fills. `info` said `GPS gaps 0`
    beside `meta gps_gaps 1 gap, ...`: the gap is listed, with no epoch in it."""
    log = tmp_path / "two_hours_off.log"
    log.write_text(_shifted_sample(60, 7200))
    info = json.loads(run_cli("info", log, "--json").stdout)
    assert info["metadata"]["gps_gaps"] == (
        "1 gap, 7201 s, 0 invalid fixes inserted, 1 too long to fill"
    )
    assert info["gps_gaps"] == [{"start_s": 59.0, "end_s": 7260.0, "epochs": 0, "unfilled": True}]
    assert info["duration_s"] == 7325 and info["lines_skipped"] == 0
    text = run_cli("info", log).stdout
    assert "GPS gaps           1\n    59-7260 s (too long to fill: no epoch in it)" in text
    # twenty minutes is filled: epochs without a fix, as the metadata says
    log.write_text(_shifted_sample(60, 1200))
    info = json.loads(run_cli("info", log, "--json").stdout)
    assert info["metadata"]["gps_gaps"] == "1 gap, 1201 s, 1200 invalid fixes inserted"
    assert info["gps_gaps"] == [{"start_s": 60.0, "end_s": 1259.0, "epochs": 1200}]


@pytest.mark.parametrize("fix, date", [(0, ""), (125, "010335"), (60, "010335")])
def test_info_on_a_bad_date_is_the_drive_and_a_skipped_line(tmp_path, fix, date):
    """An empty first date made the sample 2.89e8 s long; a last one of 2035, 8.2e8 s."""
    log = tmp_path / "dated.log"
    log.write_text(_shifted_sample(fix, 0, date))
    info = json.loads(run_cli("info", log, "--json").stdout)
    skipped = 0 if date == "" else 1
    assert info["lines_skipped"] == skipped
    assert info["duration_s"] == (124 if fix == 125 else 125)
    assert "gps_gaps" not in info["metadata"] or fix == 60
    assert len(info["gps_gaps"]) == (1 if fix == 60 else 0)  # the fix skipped: an empty epoch
    if skipped:
        reason = info["first_skipped"][0]["reason"]
        assert reason.startswith("fix time is not within 12 h of the log's other fixes (2035")


def test_info_reports_the_gyroscope_and_the_attitude(tmp_path):
    """Their rate and source where the log has them, null and `none` where not (native)."""
    from conftest import ROOT

    excerpt = ROOT / "tests" / "data" / "iphone_trip2_excerpt.csv"
    summary = json.loads(run_cli("info", excerpt, "--json").stdout)
    gyro = summary["gyroscope"]
    assert gyro["samples"] == summary["samples"] and gyro["rate_hz"] == summary["accel_rate_hz"]
    assert gyro["source"] == "'gyroX(rad/s)', 'gyroY(rad/s)', 'gyroZ(rad/s)'"
    assert gyro["accel_sign"] == -1.0 and gyro["span_s"][1] > 14
    assert summary["attitude"]["samples"] == gyro["samples"]
    assert "Core Motion" in summary["attitude"]["source"]
    text = run_cli("info", excerpt).stdout
    line = rf"^gyroscope +{gyro['samples']} samples, {gyro['rate_hz']} Hz, from 'gyroX\("
    assert re.search(line, text, re.MULTILINE), text
    export = tmp_path / "export.zip"
    assert run_cli("simulate", export, "--device", "stopgo", "--duration", "20",
                   "--format", "sensorlogger").exit_code == 0  # fmt: skip
    summary = json.loads(run_cli("info", export, "--json").stdout)
    assert summary["format"] == "sensorlogger" and summary["gyroscope"]["rate_hz"] == 25.0
    assert summary["gyroscope"]["source"] == "Gyroscope.csv (calibrated)"
    native = json.loads(run_cli("info", SAMPLE, "--json").stdout)
    assert native["gyroscope"] is None and native["attitude"] is None
    assert re.search(r"^gyroscope +none$", run_cli("info", SAMPLE).stdout, re.MULTILINE)
