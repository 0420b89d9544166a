"""An outage sweep in the recording: every window on the GPS-withheld plot, read back."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import numpy as np
import pytest
import rrd
from conftest import SAMPLE, SWEEP, run_cli

from gpsg_viz.config import ReplayConfig
from gpsg_viz.logs import read_log
from gpsg_viz.pipeline.sweep import sweep_windows


@pytest.fixture(scope="module")
def log():
    return read_log(SAMPLE)


@pytest.fixture(scope="module")
def windows(log):
    """The sweep's windows as the replay found them (`conftest.SWEEP`: 30 s every 10 s)."""
    return sweep_windows(log, ReplayConfig(), every_s=10.0, length_s=30.0)


def test_every_window_is_on_the_outage_plot_at_its_times(sweep_replay, log, windows):
    path, metrics = sweep_replay["rrd"], sweep_replay["metrics"]
    assert len(windows) == len(metrics["sweep"]["windows_s"]) == 8
    found = {e for e in rrd.entities(path) if e.startswith("/outage/sweep/")}
    assert found == {f"/outage/sweep/{n}" for n in range(1, len(windows) + 1)}
    t = log.fixes.time_s
    for number, (start_s, end_s) in enumerate(windows, start=1):
        entity = f"/outage/sweep/{number}"
        epochs, values = rrd.scalars(path, entity)
        # the epochs the window withholds, as the sweep's replay of it withholds them
        np.testing.assert_array_equal(epochs, np.flatnonzero((t >= start_s) & (t <= end_s)))
        assert t[epochs[0]] == pytest.approx(start_s) and t[epochs[-1]] <= end_s
        assert np.all(values == number)  # at the height of its number
        times_ns, _ = rrd.scalars(path, entity, timeline="time")
        np.testing.assert_allclose(times_ns / 1e9, t[epochs], atol=1e-6)
        static = rrd.static_values(path, entity)
        assert static["window"] == number and static["recorded"] is False
        assert static["start_s"] == pytest.approx(start_s)
        assert static["end_s"] == pytest.approx(end_s)
        assert [static["start_s"], static["end_s"]] == pytest.approx(
            metrics["sweep"]["windows_s"][number - 1], abs=1e-4
        )
        assert static["SeriesLines:names"] == f"window {number}: {start_s:g}-{end_s:.0f} s"
    # the recording's own replay withheld nothing: the flag stays 0
    _, flag = rrd.scalars(path, "/outage")
    assert flag.size == len(t) and not flag.any()


def test_the_outage_plot_makes_room_for_the_windows(sweep_replay, log):
    from gpsg_viz.pipeline.replay import replay
    from gpsg_viz.pipeline.sweep import SweepResult
    from gpsg_viz.record.blueprint import OUTAGE_SHARE, outage_axis, outage_share, outage_title
    from gpsg_viz.record.recording import view_plan

    result = replay(log, ReplayConfig())
    swept = SweepResult(windows=((17.0, 47.0), (27.0, 57.0), (37.0, 67.0)), methods={})
    plan = view_plan(log, result, swept)
    assert outage_share(plan) > OUTAGE_SHARE
    assert outage_title(plan) == "GPS withheld; sweep windows 1-3 from the bottom"
    low, high = outage_axis(plan).range.as_arrow_array().to_pylist()[0]
    assert low < 0 and high > 3
    bare = view_plan(log, result)
    assert outage_share(bare) == OUTAGE_SHARE and outage_title(bare) == "GPS withheld"
    assert outage_axis(bare) is None


@pytest.fixture(scope="module")
def window_2(tmp_path_factory) -> dict:
    """The same sweep with its window 2 recorded as the outage."""
    folder = tmp_path_factory.mktemp("window2")
    out, metrics = folder / "w2.rrd", folder / "w2.json"
    result = run_cli(
        "replay", SAMPLE, *SWEEP, "--sweep-window", "2", "--save", out, "--metrics-json", metrics
    )
    assert result.exit_code == 0, result.output
    return {"rrd": out, "metrics": json.loads(metrics.read_text()), "output": result}


def test_sweep_window_records_exactly_that_window_as_the_outage(window_2, log, windows):
    path = window_2["rrd"]
    start_s, end_s = windows[1]  # window 2: 27-57 s
    t = log.fixes.time_s
    epochs, flag = rrd.scalars(path, "/outage")
    np.testing.assert_array_equal(flag, ((t >= start_s) & (t <= end_s)).astype(float))
    assert t[epochs[flag == 1]][[0, -1]] == pytest.approx([27.0, 57.0])
    withheld, _ = rrd.scalars(path, "/speed/gps_withheld")
    assert t[withheld].min() == pytest.approx(27.0) and t[withheld].max() <= end_s
    # every window is still drawn; only window 2 says it was recorded
    for number in range(1, len(windows) + 1):
        static = rrd.static_values(path, f"/outage/sweep/{number}")
        assert static["recorded"] is (number == 2)
    assert rrd.static_values(path, "/outage/sweep/2")["SeriesLines:names"] == (
        "window 2: 27-57 s (recorded)"
    )
    config = json.loads(rrd.property_values(path, "tool")["config"])
    assert config["outages"] == [{"start_s": start_s, "end_s": end_s}]
    assert "with GPS withheld: window 2 of 8 (the same as --outage 27:57.000001)" in (
        window_2["output"].stdout
    )


def test_the_recorded_window_scores_as_that_outage_given_by_hand(window_2, tmp_path):
    """Its scores are `replay --outage START:END`'s for the window, and the sweep's own for it;
    the sweep is still scored whole."""
    metrics = window_2["metrics"]
    outage = rrd.property_values(window_2["rrd"], "run")["sweep_window_outage"]
    assert outage == "27:57.000001"
    by_hand = tmp_path / "by_hand.json"
    done = run_cli("replay", SAMPLE, "--outage", outage, "--metrics-json", by_hand, "-q")
    assert done.exit_code == 0, done.output
    alone = json.loads(by_hand.read_text())
    assert metrics["methods"] == alone["methods"]
    assert (metrics["bias"], metrics["gps_lag"]) == (alone["bias"], alone["gps_lag"])
    sweep = metrics["sweep"]
    assert sweep["recorded_window"] == 2 and len(sweep["windows_s"]) == 8
    for name, method in metrics["methods"].items():
        assert method["outages"] == [sweep["methods"][name]["outages"][1]]
        assert len(sweep["methods"][name]["outages"]) == 8


def test_the_recorded_window_is_in_the_header_properties_and_layout(window_2, log):
    path = window_2["rrd"]
    run = rrd.property_values(path, "run")
    assert run["sweep_window"] == 2 and run["sweep_windows"] == 8
    assert (run["sweep_every_s"], run["sweep_length_s"]) == (10.0, 30.0)
    header = rrd.texts(path, "/header", "TextDocument:text", static=True)[0]
    assert "| GPS withheld | 27-57 s (sweep window 2) |" in header
    assert "recorded: window 2 (the same as --outage 27:57.000001)" in header
    table = rrd.texts(path, "/metrics", "TextDocument:text", static=True)[0]
    rows = [line for line in table.splitlines() if line.startswith("| **2** (recorded) |")]
    assert rows == ["| **2** (recorded) | 27.0-57.0 | " + rows[0].split(" | 27.0-57.0 | ")[1]]
    assert "| 8 | 87.0-117.0 |" in table


def test_the_outage_plot_names_the_recorded_window(log):
    from gpsg_viz.pipeline.replay import replay
    from gpsg_viz.pipeline.sweep import SweepResult
    from gpsg_viz.record.blueprint import outage_title
    from gpsg_viz.record.recording import view_plan

    swept = SweepResult(windows=((17.0, 47.0), (27.0, 57.0)), methods={})
    plan = view_plan(log, replay(log, ReplayConfig()), swept, 2)
    assert outage_title(plan) == (
        "GPS withheld; sweep windows 1-2 from the bottom, window 2 recorded (red)"
    )


def _flat(text: str) -> str:
    return " ".join(re.sub("[│╭╮╰╯─]", " ", text).split())  # rich boxes wrap lines


@pytest.mark.parametrize(
    ("args", "message"),
    [
        ((*SWEEP, "--sweep-window", "0"), "windows are counted from 1, got 0"),
        ((*SWEEP, "--sweep-window", "-3"), "windows are counted from 1, got -3"),
        ((*SWEEP, "--sweep-window", "9"), "this log has 8 sweep windows, not 9"),
        (("--sweep-window", "2"), "needs --outage-every and --outage-length"),
        ((*SWEEP, "--sweep-window", "2", "--outage", "74"), "give it or --outage, not both"),
        ((*SWEEP, "--sweep-window", "two"), "'two' is not a valid int."),
    ],
)
def test_a_bad_sweep_window_is_one_usage_error(args, message, tmp_path):
    out = tmp_path / "out.rrd"
    result = run_cli("replay", SAMPLE, *args, "--save", out)
    assert result.exit_code == 2, result.output
    errors = _flat(result.stderr).split("Error: ", 1)[1]
    assert re.fullmatch(rf"Invalid value for '?--sweep-window'?: {re.escape(message)}", errors)
    assert "Traceback" not in result.output and not result.stdout
    assert not list(tmp_path.iterdir())  # refused before anything was written


def test_past_the_last_window_in_a_real_process(tmp_path):
    out = tmp_path / "out.rrd"
    args = ["replay", SAMPLE, *SWEEP, "--sweep-window", "9", "--save", out]
    done = subprocess.run(
        [sys.executable, "-m", "gpsg_viz", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert "Invalid value for '--sweep-window': this log has 8 sweep windows, not 9" in (
        _flat(done.stderr)
    )
    assert not out.exists()
