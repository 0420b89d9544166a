"""The Python API gives the command line's numbers: compare() is `compare --json`'s ranking,
Result.table() the CSV export, Result.scores() the metrics' outages, Result.save() the
recording; its errors are one-line GpsgErrors; `import gpsg_viz` stays light."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
import rrd
from conftest import ROOT, SAMPLE, run_cli

import gpsg_viz
from gpsg_viz.errors import GpsgError

OUTAGE_ARGS = ("--outage", "74:104", "--method", "kf", "--method", "vd:9", "--method", "hold")
NOTEBOOK = ROOT / "docs" / "notebooks" / "api.ipynb"


@pytest.fixture(scope="module")
def log():
    return gpsg_viz.read_log(SAMPLE)


@pytest.fixture(scope="module")
def result(log):
    return gpsg_viz.replay(log, methods=["kf", "vd:9", "hold"], outages=[(74, 104)])


@pytest.fixture(scope="module")
def cli_outputs(tmp_path_factory) -> dict:
    """The same replay by the command line: its CSV export and metrics JSON."""
    folder = tmp_path_factory.mktemp("api")
    csv, metrics = folder / "epochs.csv", folder / "metrics.json"
    done = run_cli("replay", SAMPLE, *OUTAGE_ARGS, "--export", csv, "--metrics-json", metrics, "-q")
    assert done.exit_code == 0, done.output
    return {"csv": csv, "metrics": json.loads(metrics.read_text())}


def test_importing_the_package_loads_none_of_the_api():
    code = (
        "import gpsg_viz, sys; assert 'numpy' not in sys.modules, 'numpy'; print(gpsg_viz.__all__)"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    assert "read_log" in done.stdout


def test_the_table_is_the_csv_export(result, cli_outputs):
    table = result.table()
    exported = pd.read_csv(cli_outputs["csv"])
    assert list(table.columns) == list(exported.columns)
    assert len(table) == len(exported) == result.replay.inputs.n
    for column in exported.columns:
        np.testing.assert_array_equal(
            table[column].to_numpy(dtype=float), exported[column].to_numpy(dtype=float), column
        )
    assert table["outage"].sum() > 0 and np.isfinite(table["kf_kmh"]).sum() > 100


def _number(value) -> float:
    return math.nan if value is None or value is pd.NA else float(value)


def same(ours, theirs) -> bool:
    """The same number, or no number on both sides (NaN, <NA>, None)."""
    a, b = _number(ours), _number(theirs)
    return (math.isnan(a) and math.isnan(b)) or a == b


def test_the_scores_are_the_metrics_outages(result, cli_outputs):
    scores = result.scores()
    methods = cli_outputs["metrics"]["methods"]
    assert set(scores["method"]) == set(methods) == {"sensor", "kf", "vd9", "hold"}
    for name, block in methods.items():
        rows = scores[(scores["method"] == name) & (scores["source"] == "outages")]
        assert len(rows) == len(block["outages"]) == 1
        row, record = rows.iloc[0], block["outages"][0]
        for key in ("start_s", "duration_s", "rmse_kmh", "max_abs_kmh", "end_abs_kmh", "drift_m"):
            assert _number(row[key]) == pytest.approx(_number(record[key]), nan_ok=True), key
        for mark, value in record["speed_error_at_kmh"].items():
            assert row[f"speed_error_{mark}_kmh"] == value
        for mark, value in record["drift_at_m"].items():
            assert row[f"drift_{mark}_m"] == value
    assert result.metrics()["methods"] == methods


def test_compare_is_compare_json(log):
    done = run_cli("compare", SAMPLE, "--json")
    assert done.exit_code == 0, done.output
    (document,) = json.loads(done.stdout)
    frame = gpsg_viz.compare([SAMPLE])
    assert list(frame["method"]) == [entry["method"] for entry in document["ranking"]]
    assert set(frame["log"]) == {str(SAMPLE)}
    for (_, row), entry in zip(frame.iterrows(), document["ranking"], strict=True):
        for key in ("rank", "outages", "end_abs_kmh_mean", "end_abs_kmh_worst", "rmse_kmh_mean"):
            assert same(row[key], entry[key]), key
        for key in ("speed_error_kmh", "drift_m", "end_abs_outages", "drift_outages"):
            assert same(row[key], entry[key]), key
        assert row["verdict"] == entry["verdict"]
        assert row["tied_with"] == ", ".join(entry["tied_with"])
        versus = entry["vs_best"] or {}
        low, high = versus.get("mean_diff_interval_kmh") or (None, None)
        assert same(row["mean_diff_kmh"], versus.get("mean_diff_kmh"))
        assert same(row["mean_diff_low_kmh"], low)
        assert same(row["mean_diff_high_kmh"], high)
    assert frame["rank"].notna().all()  # the default sweep gives enough outages to rank


def test_compare_sweeps_as_the_command_does_without_outages():
    from gpsg_viz.api import COMPARE_SWEEP
    from gpsg_viz.cli.commands.compare import DEFAULT_SWEEP

    assert COMPARE_SWEEP == DEFAULT_SWEEP


def test_a_sweep_scores_each_window(log):
    swept = gpsg_viz.replay(log, methods=["hold"], sweep=(10, 30))
    scores = swept.scores()
    windows = swept.metrics()["sweep"]["windows_s"]
    rows = scores[(scores["source"] == "sweep") & (scores["method"] == "hold")]
    assert list(rows["outage"]) == list(range(1, len(windows) + 1))
    assert list(rows["start_s"]) == [start for start, _ in windows]
    np.testing.assert_allclose(rows["start_s"] + rows["duration_s"], [end for _, end in windows])
    assert (scores["source"] == "outages").sum() == 0  # no outage of its own


def test_the_saved_recording_is_the_commands(sample_replay, tmp_path):
    replayed = gpsg_viz.replay(sample_replay["log"], outages=["74"])
    saved = replayed.save(tmp_path / "api.rrd")
    assert saved == tmp_path / "api.rrd"
    assert rrd.entities(saved) == rrd.entities(sample_replay["rrd"])
    for entity in ("/speed/vd9", "/speed/gps"):
        ours, theirs = rrd.scalars(saved, entity), rrd.scalars(sample_replay["rrd"], entity)
        np.testing.assert_array_equal(ours[0], theirs[0])
        np.testing.assert_array_equal(ours[1], theirs[1])
    tool = rrd.property_values(saved)
    assert tool["config"] == rrd.property_values(sample_replay["rrd"])["config"]
    assert list(tmp_path.iterdir()) == [saved]  # written whole, no temporary file left


@pytest.mark.parametrize(
    ("call", "says"),
    [
        (lambda log: gpsg_viz.replay(log, methods=["vd:x"]), "methods:"),
        (lambda log: gpsg_viz.replay(log, outages=[(80, 70)]), "outages:"),
        (lambda log: gpsg_viz.replay(log, outages=(74, 104)), "a list of (start_s, end_s)"),
        (lambda log: gpsg_viz.replay(log, outages=[(74, "end")]), "expected seconds"),
        (lambda log: gpsg_viz.replay(log, outages=[(500, None)]), "after the log ends"),
        (lambda log: gpsg_viz.replay(log, gps_lag=99), "gps_lag:"),
        (lambda log: gpsg_viz.replay(log, grade="steep"), "grade:"),
        (lambda log: gpsg_viz.replay(log, forward="+w"), "forward:"),
        (lambda log: gpsg_viz.replay(log, sweep=(10, 0)), "sweep:"),
        (lambda log: gpsg_viz.replay(log, sweep_window=2), "sweep_window:"),
        (lambda log: gpsg_viz.replay(log, sweep=(10, 30), sweep_window=99), "sweep windows"),
        (lambda log: gpsg_viz.replay(log, gps_lags=1), "unknown option 'gps_lags'"),
        (lambda log: gpsg_viz.read_log(ROOT / "missing.log"), "no such file"),
        (lambda log: gpsg_viz.read_log(SAMPLE, speed_unit="furlongs"), "--speed-unit"),
        (lambda log: gpsg_viz.compare([SAMPLE], outages=[(500, 530)]), "after the log ends"),
    ],
)
def test_a_bad_value_is_a_one_line_error(log, call, says):
    with pytest.raises(GpsgError) as caught:
        call(log)
    text = str(caught.value)
    assert says in text and "\n" not in text


def test_save_refuses_to_overwrite_the_log(tmp_path):
    copy = tmp_path / "drive.log"
    shutil.copy(SAMPLE, copy)
    replayed = gpsg_viz.replay(copy, methods=["hold"])
    with pytest.raises(GpsgError, match="would be overwritten"):
        replayed.save(copy)
    assert copy.read_bytes() == SAMPLE.read_bytes()


def test_show_hands_the_recording_to_rerun_s_notebook_viewer(result, monkeypatch):
    pytest.importorskip("rerun_notebook")
    display = pytest.importorskip("IPython.display")
    shown = []
    monkeypatch.setattr(display, "display", shown.append)
    result.show(width=320, height=240)
    (viewer,) = shown
    assert type(viewer).__name__ == "Viewer" and viewer._width == 320
    ((content, buffers),) = viewer._event_queue  # queued until a page loads the viewer
    assert content == {"type": "rrd"} and buffers[0][:4] == b"RRF2"


def test_show_without_the_notebook_viewer_says_how_to_install_it(result, monkeypatch):
    monkeypatch.setitem(sys.modules, "rerun_notebook", None)  # as if not installed
    with pytest.raises(GpsgError, match=r"gpsg-viz\[notebook\]"):
        result.show()


def test_the_notebook_runs(tmp_path):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    pytest.importorskip("ipykernel")
    pytest.importorskip("rerun_notebook")
    folder = tmp_path / "docs" / "notebooks"  # beside the shipped recordings, as in the tree
    folder.mkdir(parents=True)
    (tmp_path / "recordings").symlink_to(ROOT / "recordings")
    notebook = nbformat.read(NOTEBOOK, as_version=4)
    client = nbclient.NotebookClient(
        notebook, timeout=60, kernel_name="python3", resources={"metadata": {"path": folder}}
    )
    client.execute()
    outputs = [o for cell in notebook.cells if cell.cell_type == "code" for o in cell.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    assert (folder / "outage74.rrd").stat().st_size > 0
    assert any("application/vnd.jupyter.widget-view+json" in o.get("data", {}) for o in outputs)


def test_a_reference_speed_scores_every_method_against_it_too(log):
    truth = ROOT / "recordings" / "thesis_drive_truth.csv"
    replayed = gpsg_viz.replay(log, methods=["hold"], outages=[(74, 104)], reference=truth)
    scores = replayed.scores()
    assert set(scores["against"]) == {"gps", "reference"}
    assert np.isfinite(replayed.table()["reference_kmh"]).sum() > 100
    ranked = gpsg_viz.compare([log], methods=["hold"], outages=["74:104"], reference=truth)
    assert set(ranked["against"]) == {"reference"}
