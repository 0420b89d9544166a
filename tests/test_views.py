"""The layout a recording opens on: tabs only where something feeds them, axes that fit the
GPS speed and leave the legend its own strip, and the run's header with resolved values."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import rerun.blueprint as rrb
import rrd
from conftest import SAMPLE

from gpsg_viz import __version__
from gpsg_viz.config import ReplayConfig, parse_method, parse_outage
from gpsg_viz.logs import read_log
from gpsg_viz.pipeline.replay import replay
from gpsg_viz.record.blueprint import replay_blueprint
from gpsg_viz.record.layout import legend_share, map_zoom, speed_range, time_end
from gpsg_viz.record.recording import view_plan


def tab_names(plan) -> list[str]:
    """The names of the views in the blueprint's tab containers, and its other views."""
    names: list[str] = []

    def walk(node) -> None:
        if isinstance(node, rrb.View):
            names.append(node.name)
        else:
            for child in node.contents:
                walk(child)

    walk(replay_blueprint(plan).root_container)
    return names


@pytest.fixture(scope="module")
def log():
    return read_log(SAMPLE)


def test_tabs_only_where_something_feeds_them(log):
    bare = replay(log, ReplayConfig(methods=(parse_method("vd:9"),), gps_lag_s=0.0))
    names = tab_names(view_plan(log, bare))
    assert "Kalman filter state" not in names and "Road grade (%)" not in names
    assert "Position error (m)" not in names  # no outage: nothing dead-reckoned
    assert "GPS lag: correlation per lag (s)" not in names  # the lag was given
    assert {"Run", "Metrics", "Speed (km/h)", "Track (east/north, m)"} <= set(names)
    full = replay(
        log,
        ReplayConfig(
            methods=(parse_method("vd:9"), parse_method("kf")),
            outages=(parse_outage("74"),),
            gps_lag_s=None,
        ),
    )
    names = tab_names(view_plan(log, full))
    assert {"Kalman filter state", "Position error (m)", "GPS lag: correlation per lag (s)"} <= (
        set(names)
    )


def test_speed_axis_fits_gps_and_a_drifting_trace_leaves_it():
    gps = np.array([0.0, 20.0, 50.0, np.nan, 40.0])
    drifting = np.array([0.0, 60.0, 200.0, 400.0, 900.0])
    low, high = speed_range(gps, [drifting])
    assert low < 0.0 < 50.0 < high < 55.0
    assert speed_range(np.full(3, np.nan), [np.array([0.0, 30.0])])[1] > 30.0  # no GPS at all


def test_legend_strip_grows_with_the_labels():
    short, long = legend_share(["GPS"]), legend_share(["GPS as reported (5.19 s late)"])
    assert 0 < short < long < 0.5
    assert time_end(100.0, long) == pytest.approx(100.0 / (1 - long))


def test_map_zoom_fits_the_drive():
    lat = np.array([24.78, 24.79])
    near = map_zoom(lat, np.array([120.99, 121.0]))  # ~1 km
    far = map_zoom(np.array([24.0, 25.0]), np.array([120.0, 121.0]))  # ~100 km
    assert 12 < near < 17 and 5 < far < 9
    assert map_zoom(np.full(2, np.nan), np.full(2, np.nan)) == 16.0


def test_header_and_properties_hold_the_resolved_values(sample_replay):
    path, metrics = sample_replay["rrd"], sample_replay["metrics"]
    run = rrd.property_values(path, "run")
    assert run["bias_requested"] == "auto" and run["gps_lag_requested"] == "auto"
    assert float(run["bias_counts"]) == pytest.approx(metrics["bias_counts"], abs=1e-4)
    assert float(run["gps_lag_s"]) == pytest.approx(metrics["gps_lag_s"], abs=1e-4)
    assert run["forward_axis"] == metrics["forward"]["label"]
    assert run["command_line"]  # in-process: the test runner's argv; a process below
    header = rrd.texts(path, "/header", "TextDocument:text", static=True)[0]
    assert f"gpsg-viz {__version__}" in header
    assert metrics["input"]["sha256"] in header
    assert f"{metrics['gps_lag_s']:.2f} s (auto" in header
    assert "asked: auto" in header and "drift@30s" in header
    # when the calibration was refitted: the refit before the outage at 74 s, at 72 s
    refitted = metrics["calibration"]["refitted_at_s"]
    assert 60 <= refitted <= 74 and float(run["calibration_refitted_at_s"]) == refitted
    assert f"refitted at {refitted:g} s from the log before it (in force when" in header


def test_the_command_line_is_the_one_typed(tmp_path):
    out = tmp_path / "typed.rrd"
    argv = ["-m", "gpsg_viz", "replay", str(SAMPLE), "--outage", "74", "--save", str(out), "-q"]
    subprocess.run([sys.executable, *argv], check=True, timeout=120)
    run = rrd.property_values(out, "run")
    assert run["command_line"].endswith(f"replay {SAMPLE} --outage 74 --save {out} -q")
    header = rrd.texts(out, "/header", "TextDocument:text", static=True)[0]
    assert f"--outage 74 --save {out}" in header.replace("\\", "")  # markdown-escaped
