"""One log's orchestration (pipeline.orchestrate), shared by `replay`, `compare` and the fleet:
the stages in their order, the sweep's refusal written once, nothing printed, cheap to import."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import typer
from conftest import SAMPLE, run_cli

from gpsg_viz import json_text
from gpsg_viz.cli import app
from gpsg_viz.config import Outage, ReplayConfig, parse_method
from gpsg_viz.errors import ConfigError
from gpsg_viz.logs import read_log
from gpsg_viz.logs.reference_file import read_reference
from gpsg_viz.pipeline.orchestrate import plan_log, run_log

TRUTH = SAMPLE.with_name("thesis_drive_truth.csv")


@pytest.fixture(scope="module")
def sample_log():
    return read_log(SAMPLE)


def _document(replayed, swept, as_text: bool = False) -> str:
    from gpsg_viz.replay_report import metrics_document

    document = metrics_document(replayed, "x", "0" * 64, "native", swept, as_text=as_text)
    return json_text.dumps(document)


def test_a_run_is_the_stages_called_by_hand(sample_log):
    from gpsg_viz.pipeline.prepare import LogPass
    from gpsg_viz.pipeline.replay import replay
    from gpsg_viz.pipeline.sweep import sweep, sweep_windows
    from gpsg_viz.scoring.against_reference import align_reference

    methods = (parse_method("vd:9"), parse_method("hold"))
    config = ReplayConfig(methods=methods, outages=(Outage(74.0, 104.0),))
    reference = read_reference(TRUTH)
    outcome = run_log(plan_log(sample_log, config, (30.0, 20.0)), reference)

    windows = sweep_windows(sample_log, config, 30.0, 20.0)
    fixes = sample_log.fixes
    gps = np.where(fixes.valid, fixes.speed_kmh, np.nan)
    aligned = align_reference(reference, fixes.time_s, gps, None)
    passed = LogPass.of(sample_log, config)
    by_hand = replay(sample_log, config, aligned, passed)
    swept = sweep(sample_log, config, windows, aligned, passed)
    assert outcome.windows == tuple(windows) and len(windows) >= 2
    assert outcome.sweep is not None and outcome.replay.reference is not None
    assert _document(outcome.replay, outcome.sweep) == _document(by_hand, swept)
    # the CLI's document, its sweep's outages written from their columns: the same text
    assert _document(by_hand, swept, as_text=True) == _document(by_hand, swept)
    assert outcome.warnings == tuple(by_hand.warnings)
    for name, scored in swept.methods.items():  # the sweep scored against the reference too
        assert scored.reference_summary is not None
        assert outcome.sweep.methods[name].reference_summary == scored.reference_summary


def test_without_a_sweep_there_are_no_windows_and_no_sweep(sample_log):
    outcome = run_log(plan_log(sample_log, ReplayConfig(outages=(Outage(74.0, 104.0),)), None))
    assert outcome.windows is None and outcome.sweep is None
    assert outcome.replay.reference is None


def test_a_sweep_no_outage_of_which_fits_is_refused_at_the_plan(sample_log):
    with pytest.raises(ConfigError) as refused:
        plan_log(sample_log, ReplayConfig(), (10.0, 500.0))
    assert str(refused.value) == (
        f"{sample_log.path}: no 500 s outage fits in the log after --start "
        f"({sample_log.duration_s:g} s long)"
    )
    with pytest.raises(ConfigError, match="past the end of the log"):
        plan_log(sample_log, ReplayConfig(start_s=500.0), None)  # the config checked first


def test_the_warnings_travel_in_the_result_and_nothing_is_printed(tmp_path, capsys):
    short = tmp_path / "short.log"
    assert run_cli("simulate", short, "--duration", "15").exit_code == 0
    capsys.readouterr()
    log = read_log(short)
    config = ReplayConfig(outages=(Outage(10.0, None),), forward_axis="auto")
    outcome = run_log(plan_log(log, config, None))
    assert any("forward axis cannot be estimated" in w for w in outcome.warnings)
    assert outcome.warnings == tuple(outcome.replay.warnings)
    assert capsys.readouterr() == ("", "")
    result = run_cli("compare", short, "--outage", "10", "--forward", "auto")
    for warning in outcome.warnings:  # the CLI shows each, naming the log
        assert f"{short}: warning: {warning}" in result.stderr.splitlines()


def test_the_reference_notes_name_the_first_three_skipped_rows(tmp_path):
    bad = tmp_path / "ref.csv"
    bad.write_text(TRUTH.read_text() + "x,y\n1,2,3\na,b\nc,d\n")
    skipped = read_reference(bad).diagnostics
    assert len(skipped) == 4
    result = run_cli("compare", SAMPLE, "--outage", "74", "--reference", bad)
    assert result.exit_code == 0, result.output
    assert result.stderr.splitlines() == [
        f"{bad}: 4 reference rows skipped",
        *(f"  line {row.line}: {row.reason}" for row in skipped[:3]),
    ]


def _declared(option) -> dict:
    """A click option as declared: its attributes, the type by its description."""
    return {
        key: repr(value) if key == "type" else value
        for key, value in vars(option).items()
        if not callable(value)
    }


def test_the_fleet_and_compare_share_their_outage_options():
    """--outage and --outage-every declared once: the fleet's are compare's, word for word."""
    command = typer.main.get_command(app)
    found = {}
    for name in ("compare", "fleet"):
        params = command.commands[name].params  # type: ignore[attr-defined]
        found[name] = {p.opts[0]: p for p in params if p.opts[0].startswith("--outage")}
    for option in ("--outage", "--outage-every"):
        fleet, compare = (_declared(found[name][option]) for name in ("fleet", "compare"))
        assert fleet == compare
    assert "comma-separated list" in found["fleet"]["--outage-length"].help


def test_importing_the_task_or_the_cli_loads_no_stage():
    """The method layer loads when a log is run: the fleet's client and `--help` skip it."""
    code = (
        "import sys, gpsg_viz.pipeline.orchestrate, gpsg_viz.fleet.task, gpsg_viz.cli\n"
        "stages = ('gpsg_viz.pipeline.prepare', 'gpsg_viz.pipeline.replay',\n"
        "          'gpsg_viz.pipeline.sweep', 'gpsg_viz.scoring', 'gpsg_viz.replay_report',\n"
        "          'gpsg_viz.record')\n"
        "print(sorted(n for n in sys.modules if n.startswith(stages)))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]"
