"""Shared fixtures: the shipped sample, replayed once per session through the real CLI."""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings
from typer.testing import CliRunner

from gpsg_viz.cli import app

ROOT = Path(__file__).resolve().parent.parent
SAMPLE = ROOT / "recordings" / "thesis_drive.log"
SHARED = ROOT.parent / "shared"

os.environ.setdefault("CI", "1")  # keeps the rerun CLI from writing analytics under HOME


def contract_settings(examples: int) -> settings:
    """The contract fuzz suites' hypothesis settings: `examples` runs, no deadline (each is a
    real read or replay), and the health checks such runs trip (slow, large data) off."""
    return settings(
        max_examples=examples,
        deadline=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    )


def script_module(path: Path):
    """A script of the repository (a benchmark, a sample's generator) as a module."""
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def run_cli(*args: str):
    """Invoke `gpsg-viz` in-process; returns the click Result (exit_code, stdout, stderr)."""
    return CliRunner().invoke(app, [str(a) for a in args], catch_exceptions=False)


@pytest.fixture(scope="session")
def sample_replay(tmp_path_factory) -> dict:
    """The sample replayed with the thesis's outage from 74 s: paths of the .rrd and metrics."""
    folder = tmp_path_factory.mktemp("sample")
    log = folder / SAMPLE.name
    shutil.copy(SAMPLE, log)
    rrd, metrics = folder / "out.rrd", folder / "metrics.json"
    result = run_cli("replay", log, "--save", rrd, "--outage", "74", "--metrics-json", metrics)
    assert result.exit_code == 0, result.output
    return {"log": log, "rrd": rrd, "metrics": json.loads(metrics.read_text()), "output": result}


def rerun_cli() -> list[str]:
    """The `rerun` command installed with rerun-sdk (for rrd verify / compare)."""
    exe = shutil.which("rerun", path=str(Path(os.sys.executable).parent)) or shutil.which("rerun")
    if exe is None:
        pytest.skip("the rerun command-line tool is not installed")
    return [exe]


SWEEP = ("--outage-every", "10", "--outage-length", "30")  # 8 windows on the sample, overlapping


@pytest.fixture(scope="session")
def sweep_replay(tmp_path_factory) -> dict:
    """The sample with an outage sweep and nothing withheld in the recording's own replay."""
    folder = tmp_path_factory.mktemp("sweep")
    rrd, metrics = folder / "sweep.rrd", folder / "metrics.json"
    result = run_cli("replay", SAMPLE, *SWEEP, "--save", rrd, "--metrics-json", metrics, "-q")
    assert result.exit_code == 0, result.output
    return {"rrd": rrd, "metrics": json.loads(metrics.read_text())}
