"""The fleet report: written by `fleet`, rebuilt by `report` without the logs, self-contained,
small for a thousand logs, and rendered by a real browser with the network off.

One small fleet (two 80 s simulated logs and a bad one, serial, no Dask) for the module;
the browser is launched once.
"""

from __future__ import annotations

import io
import random
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest
from conftest import run_cli

from gpsg_viz.fleet.report import build_page, stills
from gpsg_viz.fleet.report.data import LogScore, Outages, ReportData, Worst

METHODS = ("sensor", "vd1", "vd5", "vd9", "ad", "kf", "hold")


@pytest.fixture(scope="module")
def fleet(tmp_path_factory) -> Path:
    from gpsg_viz.simulate import DriveParams, simulate_drive
    from gpsg_viz.simulate.native_writer import write_native_log

    logs = tmp_path_factory.mktemp("logs")
    for seed in (1, 2):
        params = DriveParams(seed=seed, duration_s=80.0 + 10 * seed, accel_hz=25)
        write_native_log(logs / f"drive{seed}.log", simulate_drive(params), params)
    (logs / "bad.log").write_text("not a log\n")
    out = tmp_path_factory.mktemp("fleet") / "out"
    result = run_cli(
        "fleet", logs / "drive1.log", logs / "drive2.log", logs / "bad.log", "--out", out,
        "--workers", "0", "--outage-every", "20", "--outage-length", "10,30", "--worst", "1",
        "--quiet",
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    return out


def test_fleet_writes_a_page_of_every_part(fleet):
    html = (fleet / "report.html").read_text()
    for part in ("Fleet report", "Not scored, by reason", "Methods", "10 s outages",
                 "30 s outages", "Error against time into the outage", "Which logs are hard",
                 "Worst cases"):  # fmt: skip
        assert part in html, part
    assert "not a log of any known format" in html and "1 log (" in html
    assert html.count("<svg") >= 5 and html.count('class="sortable"') >= 4
    for method in ("kf", "vd9", "hold"):
        assert f"<td>{method}</td>" in html
    links = re.findall(r'href="(worst/[^"]+)"', html)
    assert links and all((fleet / link).is_file() for link in links)
    # self-contained: nothing to fetch, not even a namespace URL a checker could trip on
    assert not re.search(r"https?:|<link|src=\"(?!data:)", html)


def test_report_rebuilds_the_same_page_without_the_logs(fleet, tmp_path):
    copy = tmp_path / "copy"
    shutil.copytree(fleet, copy)
    (copy / "report.html").unlink()
    result = run_cli("report", copy)  # the logs are not in the copy's reach: nothing replayed
    assert result.exit_code == 0, result.output
    assert (copy / "report.html").read_bytes() == (fleet / "report.html").read_bytes()


def test_a_folder_that_is_not_a_fleet_output_is_one_line(tmp_path):
    result = run_cli("report", tmp_path)
    assert result.exit_code == 1
    assert result.stderr.strip().splitlines() == [
        f"gpsg-viz: error: {tmp_path}: is not a fleet output (no fleet.parquet in it)"
    ]
    (tmp_path / "fleet.parquet").write_text("garbage")
    result = run_cli("report", tmp_path)
    assert result.exit_code == 1 and len(result.stderr.strip().splitlines()) == 1
    assert "cannot read the fleet table" in result.stderr


def test_stills_kept_beside_a_recording_are_used_and_a_missing_renderer_is_a_note(
    fleet, tmp_path, monkeypatch
):
    copy = tmp_path / "copy"
    shutil.copytree(fleet, copy)
    rrd = sorted((copy / "worst").glob("*.rrd"))[0]
    from PIL import Image

    picture = io.BytesIO()
    Image.new("RGB", (60, 30), "red").save(picture, "JPEG")
    stills.still_path(copy / "worst", rrd.name).write_bytes(picture.getvalue())
    monkeypatch.setattr(stills, "RENDERER", tmp_path / "no-such-renderer.py")
    result = run_cli("report", copy, "--stills")
    assert result.exit_code == 0, result.output
    html = (copy / "report.html").read_text()
    assert html.count("data:image/jpeg;base64,") == 1  # the kept one; the others plain charts
    worst = len(list((copy / "worst").glob("*.rrd")))
    if worst > 1:
        assert "no stills, the renderer" in result.stderr


def _synthetic(logs: int, per_log: int = 20) -> ReportData:
    """Fleet tables as a thousand-log run would leave them (every method, three lengths)."""
    rnd = random.Random(7)
    rows, configurations, scores = [], [], []
    for length in (10.0, 30.0, 60.0):
        key = f"every60s-len{length:g}s-0123abcd"
        outages = Outages(key, 60.0, length)
        marks = [f"{s}s" for s in (10, 30, 60) if s <= length]
        for method in METHODS:
            outages.end_abs_kmh[method] = [rnd.expovariate(0.2) for _ in range(logs * per_log)]
            outages.at_kmh[method] = {
                m: [rnd.expovariate(0.3) for _ in range(logs * per_log)] for m in marks
            }
        configurations.append(outages)
        for index in range(logs):
            log = f"/data/drives/2026/drive_{index:05d}.log"
            for method in METHODS:
                rows.append({"log": log, "configuration": key, "method": method, "status": "ok",
                             "message": "", "outages": per_log, "end_abs_kmh_mean": rnd.random(),
                             "end_abs_kmh_worst": 9.0, "err30_kmh_mean": 1.0,
                             "rmse_kmh_mean": 1.0, "drift30_m_mean": 9.0})  # fmt: skip
            scores.append(LogScore(log, key, "kf", rnd.random() * 9, rnd.random() * 30))
    pick = {"method": "kf", "rank": 1, "end_abs_kmh": 30.0, "hold_end_abs_kmh": 9.0}
    worst = [
        Worst(f"w{i}.rrd", f"/data/w{i}.log", key, 10.0 * i, (pick,), dict.fromkeys(METHODS, 5.0),
              True)
        for i in range(25)
    ]  # fmt: skip
    return ReportData({}, rows, configurations, scores, worst, [("not a log", ["/data/x.log"])])


def test_a_thousand_logs_make_a_page_of_a_few_mb():
    html = build_page(_synthetic(1000))
    assert len(html.encode()) < 2_000_000  # about 0.8 MB: the scatter is most of the growth
    assert html.count("drive_") >= 20  # the hardest logs are listed


def _chromium() -> str:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        if found := shutil.which(name):
            return found
    pytest.skip("no headless Chromium here (Debian: apt-get install chromium; .ci/run does)")


def test_the_page_renders_in_a_browser_with_the_network_off(fleet, tmp_path):
    from PIL import Image, ImageStat

    screenshot = tmp_path / "page.png"
    with tempfile.TemporaryDirectory(prefix="gpsg-chromium-") as profile:
        done = subprocess.run(
            [_chromium(), "--headless", "--no-sandbox", "--disable-gpu",
             "--disable-background-networking", "--disable-component-update", "--disable-sync",
             "--no-first-run", f"--user-data-dir={profile}",
             "--host-resolver-rules=MAP * ~NOTFOUND",  # no name resolves: nothing can load
             "--enable-logging=stderr", "--v=0", "--hide-scrollbars", "--window-size=1280,1800",
             f"--screenshot={screenshot}", "--dump-dom", (fleet / "report.html").as_uri()],
            capture_output=True, text=True, timeout=120,
        )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    console = [line for line in done.stderr.splitlines() if ":CONSOLE" in line]
    assert console == []  # no script error, no refused load
    assert 'data-ready="1"' in done.stdout  # the page's script ran to its end
    assert done.stdout.count("<svg") >= 5 and "<table" in done.stdout
    with Image.open(screenshot) as image:
        stat = ImageStat.Stat(image.convert("L"))
        colours = len(image.convert("RGB").getcolors(1 << 20) or [])
    assert stat.var[0] > 200 and colours > 50  # charts and text, not a blank page


def test_the_error_against_time_counts_every_outage_at_every_second(fleet):
    from gpsg_viz.fleet.report.data import load_report_data

    data = load_report_data(fleet)
    for outages in data.configurations:
        assert outages.by_s_kmh and outages.seconds == int(outages.length_s)
        for method, by_s in outages.by_s_kmh.items():
            # one row an outage (as the end errors count them), one column a second up to the
            # length; each outage has a value at every second of it, but where the lag-shifted
            # GPS it is scored against runs out at the log's end (a last window's last seconds)
            assert by_s.shape == (len(outages.end_abs_kmh[method]), outages.seconds)
            known = np.isfinite(by_s)
            assert (~known.all(axis=1)).sum() <= 2  # at most each log's last window
            assert (np.sort(known, axis=1)[:, ::-1] == known).all()  # NaN at a row's end only
            marks = outages.at_kmh[method]
            for mark in ("10s", "30s"):
                if _s(mark) <= outages.seconds:  # the marks are those seconds' values
                    column = by_s[:, _s(mark) - 1]
                    expected = column[np.isfinite(column)].tolist()
                    assert marks[mark] == pytest.approx(expected, abs=1e-4)


def _s(mark: str) -> int:
    return int(mark.rstrip("s"))


def test_the_curve_cannot_fall_because_outages_drop_out():
    from gpsg_viz.fleet.report.charts import _curve
    from gpsg_viz.fleet.report.data import _by_second

    # ten 30 s outages, each drifting at its own rate; the large drifters' logs lack the 30 s
    # mark (as marks that skipped outages whose fixes ended 29 s in left them)
    records = [
        {
            "end_abs_kmh": 3.0 * k,
            "speed_error_at_kmh": {"10s": 1.0 * k} | ({"30s": 3.0 * k} if k <= 2 else {}),
            "speed_error_by_s_kmh": [0.1 * k * s for s in range(1, 31)],
        }
        for k in range(1, 11)
    ]
    outages = Outages("every10s-len30s-x", 10.0, 30.0)
    outages.end_abs_kmh["sensor"] = [r["end_abs_kmh"] for r in records]
    outages.at_kmh["sensor"] = {
        m: [r["speed_error_at_kmh"][m] for r in records if m in r["speed_error_at_kmh"]]
        for m in ("10s", "30s")
    }
    marks_only = _curve(outages, "sensor")
    assert marks_only[1] == [5.5, 4.5]  # by the marks it falls: 10 outages at 10 s, 2 at 30 s
    outages.by_s_kmh["sensor"] = _by_second(records, outages.seconds)
    seconds, medians, p90 = _curve(outages, "sensor")
    assert seconds == list(range(1, 31))
    assert medians == sorted(medians) and p90 == sorted(p90)  # it grows as every outage does
    assert medians[9] == pytest.approx(5.5) and medians[29] == pytest.approx(16.5)
