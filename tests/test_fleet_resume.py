"""A fleet resume that does no work: a log whose size, times and inode are those its entry
keeps is not read again; one whose are not is hashed, and scored again only when its bytes
changed; `--rehash` hashes every log. And where the task writes DIR itself, what comes back is
small and the files are those a document sent back and written by the command gives.

Logs are simulated at 25 Hz for a minute or so (a task takes a fraction of a second), and
report.html is not written.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import time
from pathlib import Path

import cloudpickle
import pytest
from conftest import run_cli

import gpsg_viz.fleet.plan as plan_module
import gpsg_viz.fleet.sources as sources_module
import gpsg_viz.fleet.task as task_module
from gpsg_viz.config import ReplayConfig, parse_method
from gpsg_viz.fleet.engine import SerialEngine
from gpsg_viz.fleet.plan import Task, configurations, log_key
from gpsg_viz.fleet.run import FleetRun, FleetSpec
from gpsg_viz.fleet.task import run_task

SETTLED_S = 0.2  # sources.SETTLED_S for these tests: the logs are that old before any entry


def _simulate(path: Path, seed: int, duration_s: float) -> Path:
    from gpsg_viz.simulate import DriveParams, simulate_drive
    from gpsg_viz.simulate.native_writer import write_native_log

    params = DriveParams(seed=seed, duration_s=duration_s, accel_hz=25)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_native_log(path, simulate_drive(params), params)
    return path


@pytest.fixture(autouse=True)
def no_report(monkeypatch):
    """report.html is nine tenths of these runs, and none of their business."""
    import gpsg_viz.fleet.report

    monkeypatch.setattr(gpsg_viz.fleet.report, "write_report", lambda *_args, **_kw: None)


@pytest.fixture(scope="module")
def originals(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("originals")
    for seed, name in ((1, "a.log"), (2, "b.log")):
        _simulate(folder / name, seed, 60.0 + 10 * seed)
    return folder


@pytest.fixture
def drives(originals, tmp_path, monkeypatch) -> Path:
    """A copy of the logs of the module, older than SETTLED_S when the test starts."""
    monkeypatch.setattr(sources_module, "SETTLED_S", SETTLED_S)
    folder = tmp_path / "drives"
    shutil.copytree(originals, folder)
    time.sleep(SETTLED_S * 1.5)
    return folder


@pytest.fixture
def hashed(monkeypatch) -> list[str]:
    """Every source the plan reads to hash it, in order."""
    seen: list[str] = []
    original = plan_module.source_sha256

    def counting(source: str) -> str:
        seen.append(Path(source).name)
        return original(source)

    monkeypatch.setattr(plan_module, "source_sha256", counting)
    return seen


def _spec(folder: Path, out: Path, lengths=(30.0,), rehash: bool = False) -> FleetSpec:
    config = ReplayConfig(methods=(parse_method("vd:9"), parse_method("hold")), gps_lag_s=None)
    return FleetSpec(
        (str(folder),), out, tuple(configurations(config, 20.0, lengths)), 0, rehash=rehash
    )


def _run(spec: FleetSpec, engine=None, **options):
    with engine or SerialEngine() as running:
        fleet = FleetRun(spec, running, show_progress=False, **options)
        return fleet, fleet.run()


def _files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


def _outputs(out: Path) -> dict[str, bytes]:
    return _files(out / "logs") | {"fleet.csv": (out / "fleet.csv").read_bytes()}


def _never(item):
    raise AssertionError(f"a task ran: {item}")


def _fresh(outcome) -> list[str]:
    return sorted(Path(r.source).name for r in outcome.results if not r.reused)


def test_a_resume_reads_no_log_whose_identity_is_unchanged(drives, tmp_path, hashed):
    spec = _spec(drives, tmp_path / "out")
    _run(spec)
    first = _files(tmp_path / "out" / "logs") | {
        "csv": (tmp_path / "out" / "fleet.csv").read_bytes()
    }
    (meta,) = [p for p in (tmp_path / "out" / "logs").glob("a.log-*.meta.json")]
    identity = json.loads(meta.read_text())["identity"]
    found = os.stat(drives / "a.log")
    assert identity == {
        "size": found.st_size,
        "mtime_ns": found.st_mtime_ns,
        "ctime_ns": found.st_ctime_ns,
        "inode": found.st_ino,
    }
    assert hashed == []  # the first run had nothing to check
    fleet, outcome = _run(spec, execute=_never)
    assert hashed == [] and outcome.plan.hashed == 0 and fleet.submitted == 0
    assert all(r.reused for r in outcome.results) and len(outcome.results) == 2
    again = _files(tmp_path / "out" / "logs") | {
        "csv": (tmp_path / "out" / "fleet.csv").read_bytes()
    }
    assert again == first  # nothing rewritten
    assert json.loads((tmp_path / "out" / "run.json").read_text())["tasks"]["hashed"] == 0


def test_rehash_reads_every_log_once_and_reuses_what_is_the_same(drives, tmp_path, hashed):
    out = tmp_path / "out"
    _run(_spec(drives, out, lengths=(10.0, 30.0)))
    fleet, outcome = _run(_spec(drives, out, lengths=(10.0, 30.0), rehash=True), execute=_never)
    assert sorted(hashed) == ["a.log", "b.log"]  # once each, for both configurations
    assert outcome.plan.hashed == 2 and fleet.submitted == 0 and len(outcome.plan.reused) == 4


def test_the_command_takes_rehash(drives, tmp_path):
    args = ("fleet", drives, "--out", tmp_path / "o", "--outage-every", "20", "--outage-length",
            "30", "--method", "hold", "--worst", "0", "--workers", "0")  # fmt: skip
    assert run_cli(*args).exit_code == 0
    for extra, count in (((), 0), (("--rehash",), 2)):
        result = run_cli(*args, *extra)
        assert result.exit_code == 0, result.output
        tasks = json.loads((tmp_path / "o" / "run.json").read_text())["tasks"]
        assert (tasks["hashed"], tasks["reused"]) == (count, 2)


def _touch(path: Path) -> None:
    earlier = path.stat().st_mtime_ns - 5_000_000_000
    os.utime(path, ns=(earlier, earlier))


def _copy_over(path: Path) -> None:
    """The same bytes and times in a new file (a new inode), as a restore from backup."""
    copy = path.with_name(path.name + ".copy")
    shutil.copy2(path, copy)
    os.replace(copy, path)


def _same_size_and_time(path: Path) -> None:
    """Other bytes of the same length, and the modification time put back (as a tool that
    keeps times would): only the inode's change time says."""
    before = path.stat()
    data = bytearray(path.read_bytes())
    at = data.rindex(b"1", 0, len(data) - 2)
    data[at : at + 1] = b"2"
    path.write_bytes(bytes(data))
    os.utime(path, ns=(before.st_atime_ns, before.st_mtime_ns))
    after = path.stat()
    assert (after.st_size, after.st_mtime_ns, after.st_ino) == (
        before.st_size,
        before.st_mtime_ns,
        before.st_ino,
    )


def _grow(path: Path) -> None:
    with path.open("ab") as handle:
        handle.write(b"\n")


@pytest.mark.parametrize(
    ("change", "scored_again"),
    [(_touch, False), (_copy_over, False), (_same_size_and_time, True), (_grow, True)],
)
def test_a_changed_identity_means_hashing_again(drives, tmp_path, hashed, change, scored_again):
    spec = _spec(drives, tmp_path / "out")
    _run(spec)
    change(drives / "b.log")
    time.sleep(SETTLED_S * 1.5)  # not the racy case (below)
    _, outcome = _run(spec)
    assert hashed == ["b.log"]
    assert _fresh(outcome) == (["b.log"] if scored_again else [])
    # hashed and found the same (or scored again): its entry keeps the identity it has now
    hashed.clear()
    _, outcome = _run(spec, execute=_never)
    assert hashed == [] and outcome.plan.hashed == 0


def test_an_entry_written_just_after_its_log_changed_is_not_trusted(tmp_path, hashed):
    """Git's racily clean entry: a change within the file system's clock tick of the entry
    could leave size and times as they were, so the log is hashed."""
    folder = tmp_path / "d"
    _simulate(folder / "a.log", 1, 60.0)
    spec = _spec(folder, tmp_path / "out")
    _run(spec)  # at once: within sources.SETTLED_S (2 s) of the log's last change
    _, outcome = _run(spec, execute=_never)
    assert hashed == ["a.log"] and all(r.reused for r in outcome.results)


def test_a_log_that_changes_while_scored_is_an_error_row(drives, monkeypatch):
    identities = iter(({"size": 1, "inode": 7}, {"size": 2, "inode": 7}))
    monkeypatch.setattr(task_module, "source_identity", lambda _source: next(identities))
    (configuration,) = _spec(drives, Path("unused")).configurations
    source = str(drives / "a.log")
    result = run_task(Task(source, log_key(source), configuration))
    assert result.status == "error"
    assert result.message == f"{source}: changed while it was scored: scored again next run"


class FarEngine(SerialEngine):
    """In-process, but as a scheduler's workers are: they do not see DIR."""

    @property
    def local_files(self) -> bool:
        return False


def test_results_come_back_small_and_give_the_files_a_whole_document_gives(drives, tmp_path):
    broken = tmp_path / "broken.log"
    broken.write_bytes(b"$GPRMC,this is no fix\n")
    spec = dataclasses.replace(_spec(drives, tmp_path / "here"), worst=2)
    spec = dataclasses.replace(spec, inputs=(*spec.inputs, str(broken)))
    _, here = _run(spec)
    far_spec = dataclasses.replace(spec, out_dir=tmp_path / "far")
    _, far = _run(far_spec, FarEngine())
    ok_here = [r for r in here.results if r.status == "ok"]
    ok_far = [r for r in far.results if r.status == "ok"]
    assert len(ok_here) == 2 and all(r.document is None and r.rows for r in ok_here)
    assert all(r.document is not None and r.rows is None for r in ok_far)
    small = max(len(cloudpickle.dumps(r)) for r in ok_here)
    whole = min(len(cloudpickle.dumps(r)) for r in ok_far)
    assert small * 3 < whole, (small, whole)
    assert _outputs(tmp_path / "here") == _outputs(tmp_path / "far")
    here_worst, far_worst = _files(tmp_path / "here" / "worst"), _files(tmp_path / "far" / "worst")
    assert here_worst.keys() == far_worst.keys()  # a recording's bytes hold when it was made
    assert here_worst["worst.json"] == far_worst["worst.json"]
    assert here.rows == far.rows and len(here.worst) == len(far.worst) > 0


def test_temporary_files_a_killed_writer_left_are_removed(drives, tmp_path):
    out = tmp_path / "out"
    (out / "logs").mkdir(parents=True)
    left = out / "logs" / ".a.log-1234__every20s.json.0123456789ab.tmp"
    left.write_text("{")
    _run(_spec(drives, out))
    assert not left.exists()
    assert not list((out / "logs").glob(".*"))


def test_a_task_that_cannot_write_dir_brings_its_document_back(drives, tmp_path):
    """DIR's fault (full, gone) is no fault of the log's: the command writes the document or
    says why it cannot."""
    (configuration,) = _spec(drives, Path("unused")).configurations
    source = str(drives / "a.log")
    nowhere = str(tmp_path / "gone" / "logs")
    result = run_task(Task(source, log_key(source), configuration, write_to=nowhere))
    assert result.status == "ok" and result.document is not None and result.rows is None
    assert not (tmp_path / "gone").exists()
