"""`gpsg-viz info`: what a user learns about a log before replaying it."""

from __future__ import annotations

import json

import numpy as np
import pynmea2
import pytest
from conftest import SAMPLE, SHARED, run_cli

from gpsg_viz.logs.native.sentences import gacc_sentence
from gpsg_viz.logs.summary import log_summary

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
    options = [tip["option"] for tip in summary["suggested_options"]]
    assert options == ["--forward +x", "--bias auto"]


def test_info_agrees_with_the_replay_on_the_bias_it_suggests():
    from gpsg_viz.config import ReplayConfig
    from gpsg_viz.logs import read_log
    from gpsg_viz.pipeline.replay import replay

    for standing in (True, False):
        log = read_log(SAMPLE)
        if not standing:  # the same drive moving from its first fix: no standstill to use
            log.fixes.speed_kmh[:] = np.maximum(log.fixes.speed_kmh, 5.0)
        summary = log_summary(log)
        bias = replay(log, ReplayConfig(gps_lag_s=0.0)).bias
        assert summary["standstill_at_start"]["from_start"] is standing
        assert (bias.how == "stationary") is standing
        tips = " ".join(tip["why"] for tip in summary["suggested_options"])
        assert ("least squares" in tips) is not standing


@pytest.mark.skipif(not TRIP2.exists(), reason="the shared iPhone drive is not here")
def test_info_on_a_phone_log_with_a_barometer_and_a_short_standstill():
    summary = json.loads(run_cli("info", TRIP2, "--json").stdout)
    assert summary["start_time"].startswith("2019-05-24T18:08")
    assert summary["altitude"]["fixes"] == 137
    standstill = summary["standstill_at_start"]
    assert standstill["from_start"] is False and 8 < standstill["standing_s"] < 10
    options = [tip["option"] for tip in summary["suggested_options"]]
    assert options == ["--forward auto", "--start 0", "--grade auto --method kf"]
    text = run_cli("info", TRIP2).stdout
    assert "suggested" in text and "--start 0" in text and "stands for the first" in text
