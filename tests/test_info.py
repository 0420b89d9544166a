"""`gpsg-viz info`: what a user learns about a log before replaying it."""

from __future__ import annotations

import json

import pynmea2
from conftest import SAMPLE, run_cli

from gpsg_viz.logs.sentences import gacc_sentence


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
        "later = ('gpsg_viz.method', 'gpsg_viz.record', 'gpsg_viz.report', 'gpsg_viz.cli',\n"
        "         'gpsg_viz.handover', 'gpsg_viz.config', 'gpsg_viz.simulate')\n"
        "print(sorted(n for n in sys.modules if n.startswith(later)))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]"
