"""`gpsg-viz fleet`: the table is the same bytes on a cluster as in-process, whatever order tasks
finish in; bad logs are rows, a dying worker loses nothing, Ctrl-C keeps what finished, and a
second run runs nothing. And what a careful operator tried: a FIFO is never opened, a damaged
cache entry is scored again, one --out takes one run, a bad --scheduler is a usage error, the
cluster stays on loopback, and credentials in a URL are written nowhere.

Logs are simulated at 25 Hz for 80-100 s (a task takes a fraction of a second); the Dask
tests share one LocalCluster of 2 worker processes, as CI has 2 cores.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
import random
import re
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import cloudpickle
import numpy as np
import pyarrow.parquet as pq
import pytest
from conftest import ROOT, run_cli

from gpsg_viz import __version__
from gpsg_viz.errors import GpsgError
from gpsg_viz.fleet.engine import DaskEngine, SerialEngine, TlsFiles, connection_security
from gpsg_viz.fleet.merge import COLUMNS
from gpsg_viz.fleet.plan import configurations
from gpsg_viz.fleet.results import entry_digest
from gpsg_viz.fleet.run import FleetRun, FleetSpec
from gpsg_viz.fleet.task import run_task
from gpsg_viz.redact import redact

cloudpickle.register_pickle_by_value(sys.modules[__name__])  # KillOnce runs on the workers

OPTIONS = (
    "--outage-every", "20", "--outage-length", "10,30",
    "--method", "vd:9", "--method", "kf", "--method", "hold", "--worst", "2",
)  # fmt: skip
REQUIRED_COLUMNS = {
    "log", "sha256", "format", "duration_s", "configuration", "method", "status", "message",
    "outages", "end_abs_kmh_mean", "end_abs_kmh_worst", "err30_kmh_mean", "rmse_kmh_mean",
    "drift30_m_mean",
}  # fmt: skip


def _simulate(path: Path, seed: int, duration_s: float) -> Path:
    from gpsg_viz.simulate import DriveParams, simulate_drive
    from gpsg_viz.simulate.native_writer import write_native_log

    params = DriveParams(seed=seed, duration_s=duration_s, accel_hz=25)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_native_log(path, simulate_drive(params), params)
    return path


@pytest.fixture(scope="module")
def drives(tmp_path_factory) -> Path:
    """A folder of three good logs (one in a subfolder) and a file that is no log."""
    folder = tmp_path_factory.mktemp("drives")
    for seed, name in ((1, "a.log"), (2, "b.log"), (3, "sub/c.log")):
        _simulate(folder / name, seed, 80.0 + 10 * seed)
    (folder / "README.txt").write_text("not a log\n")
    return folder


@pytest.fixture(scope="module")
def bad(tmp_path_factory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("bad")
    empty, broken = folder / "empty.log", folder / "broken.log"
    empty.write_bytes(b"")
    broken.write_bytes(b"$GPRMC,this is no fix\n$PGACC,1,2\n")
    return {"empty": empty, "broken": broken}  # a missing one is refused: see below


@pytest.fixture(scope="module")
def serial(drives, bad, tmp_path_factory) -> Path:
    """The in-process run everything else is compared with."""
    out = tmp_path_factory.mktemp("serial") / "out"
    result = run_cli("fleet", drives, *bad.values(), "--out", out, *OPTIONS, "--workers", "0")
    assert result.exit_code == 0, result.output
    return out


@pytest.fixture(scope="module")
def local_engine():
    """One LocalCluster of 2 worker processes for the module, started."""
    engine = DaskEngine(2)
    engine._start()
    yield engine
    engine.close()


@pytest.fixture(scope="module")
def cluster(local_engine) -> str:
    """The module's LocalCluster's address (what --scheduler takes)."""
    return local_engine._cluster.scheduler_address


def _spec(inputs, out: Path, lengths=(10.0, 30.0)) -> FleetSpec:
    from gpsg_viz.config import ReplayConfig, parse_method

    config = ReplayConfig(
        methods=tuple(parse_method(m) for m in ("vd:9", "kf", "hold")), gps_lag_s=None
    )
    return FleetSpec(tuple(map(str, inputs)), out, tuple(configurations(config, 20.0, lengths)), 2)


def _csv_rows(out: Path) -> list[dict]:
    return pq.read_table(out / "fleet.parquet").to_pylist()


def _files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


# ---- what a run writes -------------------------------------------------------------------------


def test_a_run_writes_the_table_the_documents_and_the_worst(serial, drives, bad):
    rows = _csv_rows(serial)
    assert [name for name, _ in COLUMNS] == list(pq.read_schema(serial / "fleet.parquet").names)
    assert set(rows[0]) >= REQUIRED_COLUMNS
    ok = [r for r in rows if r["status"] == "ok"]
    configs = sorted({r["configuration"] for r in ok})
    assert [c.split("-")[:2] for c in configs] == [["every20s", "len10s"], ["every20s", "len30s"]]
    # 3 logs x 2 configurations x (sensor, vd9, kf, hold)
    assert len(ok) == 3 * 2 * 4
    assert {r["method"] for r in ok} == {"sensor", "vd9", "kf", "hold"}
    assert all(r["outages"] > 0 and r["end_abs_kmh_mean"] is not None for r in ok)
    assert {r["duration_s"] for r in ok if r["log"].endswith("a.log")} == {90.0}
    keys = [(r["log"], r["configuration"], r["method"]) for r in rows]
    assert keys == sorted(keys)
    assert (serial / "fleet.csv").read_text().splitlines()[0].startswith('"log","sha256"')
    run = json.loads((serial / "run.json").read_text())
    assert run["engine"]["engine"] == "serial" and run["tasks"]["scored"] == 6
    worst = json.loads((serial / "worst" / "worst.json").read_text())
    assert {p["method"] for w in worst for p in w["worst_for"]} == {"vd9", "kf"}
    assert all(len([p for w in worst for p in w["worst_for"] if p["method"] == m]) == 2
               for m in ("vd9", "kf"))  # fmt: skip
    recordings = sorted(p.name for p in (serial / "worst").glob("*.rrd"))
    assert recordings == sorted(w["file"] for w in worst)


def test_the_per_log_document_is_compare_json(serial, drives):
    log = drives / "a.log"
    result = run_cli(
        "compare", log, "--json", "--outage-every", "20", "--outage-length", "30",
        "--method", "vd:9", "--method", "kf", "--method", "hold",
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    (compared,) = json.loads(result.stdout)
    (path,) = [
        p
        for p in (serial / "logs").glob("a.log-*len30s*.json")
        if not p.name.endswith(".meta.json")
    ]
    assert json.loads(path.read_text()) == compared


def test_bad_and_empty_logs_are_error_rows(serial, bad):
    errors = {r["log"]: r for r in _csv_rows(serial) if r["status"] == "error"}
    assert set(errors) == {str(p) for p in bad.values()}
    assert errors[str(bad["empty"])]["message"] == f"{bad['empty']}: the file is empty"
    assert errors[str(bad["broken"])]["message"].startswith(f"{bad['broken']}: ")
    assert all("\n" not in r["message"] and r["method"] == "" for r in errors.values())


def test_no_log_scored_is_exit_1_with_one_line(bad, tmp_path):
    result = run_cli("fleet", *bad.values(), "--out", tmp_path / "o", *OPTIONS, "--workers", "0")
    assert result.exit_code == 1
    assert result.stderr.strip().splitlines()[-1].startswith("gpsg-viz: error: no log could be")
    assert (tmp_path / "o" / "fleet.csv").is_file()  # the error rows say why
    nothing = tmp_path / "nothing"
    nothing.mkdir()
    result = run_cli("fleet", nothing, "--out", tmp_path / "o2", *OPTIONS, "--workers", "0")
    assert result.exit_code == 1
    (line,) = result.stderr.strip().splitlines()
    assert line.startswith("gpsg-viz: error: no log found in ") and str(nothing) in line


def test_an_output_that_cannot_be_a_folder_is_one_line_before_any_work(drives, tmp_path):
    a_file = tmp_path / "a_file"
    a_file.write_text("")
    for out, needle in ((tmp_path / "missing" / "out", "cannot make the folder"),
                        (a_file, "is not a folder")):  # fmt: skip
        result = run_cli("fleet", drives, "--out", out, *OPTIONS, "--workers", "0")
        assert result.exit_code == 1
        (line,) = result.stderr.strip().splitlines()
        assert line.startswith(f"gpsg-viz: error: {out}: {needle}"), line
    assert not (tmp_path / "missing").exists()


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (("--outage-every", "20", "--outage-length", "10,x"), "--outage-length"),
        (("--outage-length", "10"), "--outage-every"),
        (("--outage-every", "20", "--outage-length", "0"), "--outage-every"),
        (("--workers", "1", "--scheduler", "tcp://127.0.0.1:1"), "--workers"),
    ],
)
def test_usage_errors(drives, tmp_path, args, needle):
    result = run_cli("fleet", drives, "--out", tmp_path / "o", *args)
    assert result.exit_code == 2 and needle in result.output


def test_globs_and_urls_name_the_same_logs(drives, tmp_path):
    import fsspec

    memory = "memory://fleet-test/a.log"
    with fsspec.open(memory, "wb") as handle:
        handle.write((drives / "a.log").read_bytes())
    out = tmp_path / "o"
    inputs = [str(drives / "*.log"), f"file://{drives / 'sub' / 'c.log'}", memory]
    result = run_cli("fleet", *inputs, "--out", out, *OPTIONS, "--workers", "0")
    assert result.exit_code == 0, result.output
    rows = [r for r in _csv_rows(out) if r["method"] == "kf"]
    by_log = {r["log"]: r for r in rows if r["configuration"].startswith("every20s-len30s")}
    assert set(by_log) == {str(drives / "a.log"), str(drives / "b.log"), inputs[1], memory}
    assert all(r["status"] == "ok" for r in rows)
    local, remote = by_log[str(drives / "a.log")], by_log[memory]
    assert {k: v for k, v in remote.items() if k != "log"} == {
        k: v for k, v in local.items() if k != "log"
    }


# ---- determinism -------------------------------------------------------------------------------


def test_a_local_cluster_of_two_workers_equals_the_serial_run(serial, drives, bad, tmp_path):
    out = tmp_path / "out"
    args = [str(drives), *map(str, bad.values()), "--out", str(out), *OPTIONS, "--workers", "2"]
    done = subprocess.run(
        [sys.executable, "-m", "gpsg_viz", "fleet", *args],
        capture_output=True,
        text=True,
        timeout=180,
        cwd=ROOT,
    )
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr
    assert (out / "fleet.csv").read_bytes() == (serial / "fleet.csv").read_bytes()
    assert pq.read_table(out / "fleet.parquet").equals(pq.read_table(serial / "fleet.parquet"))
    assert _files(out / "logs") == _files(serial / "logs")
    assert _files(out / "worst").keys() == _files(serial / "worst").keys()
    run = json.loads((out / "run.json").read_text())
    assert run["engine"]["workers"] == 2 and run["engine"]["scheduler"] == "LocalCluster"


class ShuffledEngine(SerialEngine):
    """Finishes the tasks in a seeded random order, as a cluster might."""

    def __init__(self, seed: int):
        self.random = random.Random(seed)

    def map_unordered(self, fn, items):
        items = list(items)
        self.random.shuffle(items)
        return super().map_unordered(fn, items)


def test_a_shuffled_completion_order_gives_the_same_files(serial, drives, bad, tmp_path):
    out = tmp_path / "out"
    with ShuffledEngine(7) as engine:
        FleetRun(_spec([drives, *bad.values()], out), engine, show_progress=False).run()
    assert (out / "fleet.csv").read_bytes() == (serial / "fleet.csv").read_bytes()
    assert _files(out / "logs") == _files(serial / "logs")
    assert _files(out / "worst").keys() == _files(serial / "worst").keys()


# ---- faults ------------------------------------------------------------------------------------


class KillOnce:
    """Kills the worker running the first task it sees (a marker file says it has), then runs
    tasks as usual: Dask must run that task again on a fresh worker."""

    def __init__(self, marker: Path):
        self.marker = marker

    def __call__(self, task):
        try:
            os.close(os.open(self.marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
        except FileExistsError:
            return run_task(task)
        os._exit(1)


def test_a_worker_killed_mid_task_is_retried_and_nothing_is_lost_or_doubled(
    cluster, serial, drives, tmp_path
):
    out, marker = tmp_path / "out", tmp_path / "killed"
    with DaskEngine(scheduler=cluster) as engine:
        fleet = FleetRun(
            _spec([drives], out), engine, show_progress=False, execute=KillOnce(marker)
        )
        outcome = fleet.run()
    assert marker.exists(), "no worker was killed"
    assert len(outcome.results) == 6 and all(r.status == "ok" for r in outcome.results)
    assert len({r.key for r in outcome.results}) == 6
    expected = [r for r in _csv_rows(serial) if r["status"] == "ok"]
    assert _csv_rows(out) == expected


def test_workers_of_another_version_are_refused(cluster, drives, tmp_path):
    def set_version(version):
        import gpsg_viz

        gpsg_viz.__version__ = version

    with DaskEngine(scheduler=cluster) as engine:
        engine._start()
        engine._client.run(set_version, "0.0.1")
        try:
            result = run_cli("fleet", drives, "--out", tmp_path / "o", "--scheduler", cluster)
        finally:
            engine._client.run(set_version, __version__)
    assert result.exit_code == 1
    (line,) = result.stderr.strip().splitlines()
    assert "runs gpsg-viz 0.0.1" in line and f"this is gpsg-viz {__version__}" in line


def test_an_unreachable_scheduler_is_one_line(drives, tmp_path):
    with pytest.raises(GpsgError, match="cannot reach the Dask scheduler"):
        DaskEngine(scheduler="tcp://127.0.0.1:9", connect_timeout_s=0.5)._start()


# ---- resuming ----------------------------------------------------------------------------------


def _forbidden(item):
    raise AssertionError(f"a task ran: {item}")


def test_a_second_run_executes_no_task(drives, tmp_path):
    changed = tmp_path / "changed"  # a copy: one of its logs is changed below
    shutil.copytree(drives, changed)
    out = tmp_path / "out"
    spec = dataclasses.replace(_spec([changed], out), worst=0)  # the worst: tested elsewhere
    with SerialEngine() as engine:
        FleetRun(spec, engine, show_progress=False).run()
    first = (out / "fleet.csv").read_bytes()
    with SerialEngine() as engine:
        again = FleetRun(spec, engine, show_progress=False, execute=_forbidden, record=_forbidden)
        outcome = again.run()
    assert again.submitted == 0 and all(r.reused for r in outcome.results)
    assert (out / "fleet.csv").read_bytes() == first
    # a log whose bytes changed is scored again, the others are not
    with (changed / "b.log").open("ab") as handle:
        handle.write(b"\n")
    with SerialEngine() as engine:
        outcome = FleetRun(spec, engine, show_progress=False).run()
    fresh = sorted(Path(r.source).name for r in outcome.results if not r.reused)
    assert fresh == ["b.log", "b.log"]


def _documents(folder: Path) -> list[Path]:
    return [p for p in folder.glob("*.json") if not p.name.endswith(".meta.json")]


def test_after_a_ctrl_c_even_the_loggers_dask_gives_a_level_of_their_own_are_silent():
    from gpsg_viz.fleet import engine

    names = ("tornado", "tornado.application", "distributed.client", "asyncio")
    kept = {name: logging.getLogger(name).level for name in names}
    try:
        logging.getLogger("tornado.application").setLevel(logging.ERROR)  # Dask's own config
        logging.getLogger("distributed.client").setLevel(logging.WARNING)
        engine._silence_dask_logs()
        for name in names:
            assert not logging.getLogger(name).isEnabledFor(logging.CRITICAL), name
    finally:
        for name, level in kept.items():
            logging.getLogger(name).setLevel(level)


@pytest.mark.parametrize("workers", ["0", "2"])
def test_ctrl_c_keeps_every_finished_log_and_the_same_command_resumes(workers, tmp_path):
    logs = 6  # enough that the first is kept before the last is done (0.2-0.5 s each)
    folder = tmp_path / "many"
    for seed in range(logs):
        _simulate(folder / f"d{seed}.log", seed, 200.0)
    out = tmp_path / "out"
    command = [sys.executable, "-m", "gpsg_viz", "fleet", str(folder), "--out", str(out)]
    command += ["--outage-every", "15", "--outage-length", "10", "--worst", "0"]
    command += ["--workers", workers]
    process = subprocess.Popen(
        command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT
    )
    deadline = time.monotonic() + 120
    while not _documents(out / "logs") and time.monotonic() < deadline:
        time.sleep(0.05)
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr
    (line,) = stderr.strip().splitlines()[-1:]
    assert line.startswith("gpsg-viz: interrupted; ") and "Traceback" not in stderr
    kept = _documents(out / "logs")
    assert 1 <= len(kept) < logs
    assert all(json.loads(p.read_text())["tool"]["version"] == __version__ for p in kept)
    assert not [p for p in (out / "logs").iterdir() if p.suffix == ".tmp"]
    assert not (out / "fleet.csv").exists()
    command[-1] = "0"  # resuming is the plan's, whatever runs the rest
    done = subprocess.run(command, capture_output=True, text=True, timeout=180, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    run = json.loads((out / "run.json").read_text())
    assert run["tasks"]["reused"] == len(kept) and run["tasks"]["scored"] == logs - len(kept)


# ---- what a careful operator found -------------------------------------------------------------

QUICK = ("--outage-every", "20", "--outage-length", "30", "--method", "vd:9", "--method", "hold",
         "--worst", "0")  # fmt: skip


def _plain(output: str) -> str:
    """A usage error's text without click's box and its line breaks."""
    return " ".join(re.sub("[\u2500-\u257f]", " ", output).split())


class ReaderWatch:
    """While the block runs, opens the FIFO's write end again and again: that succeeds only
    while something holds the FIFO open for reading, which is counted and then let go (it
    reads the end of the file), so a reader that opened it cannot hang the test."""

    def __init__(self, fifo: Path):
        self.fifo = fifo
        self.readers = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._watch, daemon=True)

    def _watch(self) -> None:
        while not self._stop.is_set():
            try:
                descriptor = os.open(self.fifo, os.O_WRONLY | os.O_NONBLOCK)
            except OSError:  # ENXIO: nobody reads it
                time.sleep(0.002)
                continue
            self.readers += 1
            os.close(descriptor)

    def __enter__(self) -> ReaderWatch:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join()


def test_fifos_and_sockets_in_a_folder_are_passed_over_named_and_never_opened(tmp_path):
    folder = tmp_path / "d"
    _simulate(folder / "a.log", 1, 60.0)
    fifo, sock = folder / "feed.log", folder / "s"
    os.mkfifo(fifo)
    listener = socket.socket(socket.AF_UNIX)
    listener.bind(str(sock))
    out = tmp_path / "o"
    try:
        with ReaderWatch(fifo) as watch:
            result = run_cli("fleet", folder, "--out", out, *QUICK, "--workers", "0")
    finally:
        listener.close()
    assert watch.readers == 0
    assert result.exit_code == 0, result.output
    assert (
        f"{folder}: 2 entries that are no regular file passed over, never opened: "
        f"{fifo} (FIFO), {sock} (socket)"
    ) in result.stderr
    assert {r["log"] for r in _csv_rows(out)} == {str(folder / "a.log")}


def test_a_fifo_named_outright_is_an_error_row_on_two_workers(cluster, drives, tmp_path):
    fifo = tmp_path / "feed.log"
    os.mkfifo(fifo)
    out = tmp_path / "out"
    spec = dataclasses.replace(_spec([fifo, drives / "a.log"], out, lengths=(30.0,)), worst=0)
    with ReaderWatch(fifo) as watch, DaskEngine(scheduler=cluster) as engine:
        FleetRun(spec, engine, show_progress=False).run()
    assert watch.readers == 0
    rows = {r["log"]: r for r in _csv_rows(out) if r["method"] in ("", "hold")}
    assert rows[str(drives / "a.log")]["status"] == "ok"
    assert rows[str(fifo)]["status"] == "error" and rows[str(fifo)]["sha256"] == ""
    assert rows[str(fifo)]["message"].startswith(f"{fifo}: is not a regular file")


@pytest.fixture(scope="module")
def one_log(drives, tmp_path_factory) -> Path:
    """A run's output on one log under one configuration, to damage copies of."""
    out = tmp_path_factory.mktemp("one") / "out"
    result = run_cli("fleet", drives / "a.log", "--out", out, *QUICK, "--workers", "0")
    assert result.exit_code == 0, result.output
    return out


def _drop_methods(document: dict) -> None:
    del document["methods"]


def _change_a_score(document: dict) -> None:
    document["sweep"]["methods"]["vd9"]["summary"]["mean_end_abs_kmh"] += 5.0


def _a_string_for_a_score(document: dict) -> None:
    document["sweep"]["methods"]["vd9"]["summary"]["mean_end_abs_kmh"] = "1.5"


@pytest.mark.parametrize(
    ("damage", "digest", "reason"),
    [
        (_drop_methods, "kept", "changed since it was written (its digest does not match)"),
        (_change_a_score, "kept", "changed since it was written (its digest does not match)"),
        (_drop_methods, "made anew", "methods: missing"),
        (
            _a_string_for_a_score,
            "made anew",
            "sweep.methods.vd9.summary.mean_end_abs_kmh: a number expected, found '1.5'",
        ),
        (_change_a_score, "none", "no entry_sha256 in its metadata"),
    ],
)
def test_a_damaged_cache_entry_is_scored_again_with_a_note(
    one_log, drives, tmp_path, damage, digest, reason
):
    out = tmp_path / "out"
    shutil.copytree(one_log, out)
    (path,) = _documents(out / "logs")
    meta_path = path.with_name(path.name.replace(".json", ".meta.json"))
    document, meta = json.loads(path.read_text()), json.loads(meta_path.read_text())
    damage(document)
    path.write_text(json.dumps(document))
    if digest == "made anew":  # as a writer's bug would leave it: the digest says nothing
        meta["entry_sha256"] = entry_digest(meta, path.read_bytes())
    elif digest == "none":  # as written before entries had one
        del meta["entry_sha256"]
    meta_path.write_text(json.dumps(meta))
    result = run_cli("fleet", drives / "a.log", "--out", out, *QUICK, "--workers", "0")
    assert result.exit_code == 0, result.output
    assert f"{path}: cached result unusable, scored again: {reason}" in result.stderr
    assert (out / "fleet.csv").read_bytes() == (one_log / "fleet.csv").read_bytes()
    assert _files(out / "logs") == _files(one_log / "logs")  # the entry written anew
    run = json.loads((out / "run.json").read_text())
    assert (run["tasks"]["scored"], run["tasks"]["reused"]) == (1, 0)
    if digest == "none":  # an entry of before digests, written anew, is trusted next time
        again = run_cli("fleet", drives / "a.log", "--out", out, *QUICK, "--workers", "0")
        assert "unusable" not in again.stderr
        assert json.loads((out / "run.json").read_text())["tasks"]["reused"] == 1


HOLDER = """
import fcntl, os, socket, sys, time
handle = open(sys.argv[1], "a+")
fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
handle.truncate(0)
handle.write(f"pid {os.getpid()} on {socket.gethostname()}\\n")
handle.flush()
print("held", flush=True)
time.sleep(60)
"""


def test_one_out_is_one_runs_and_a_dead_runs_lock_is_taken_over(tmp_path):
    folder = tmp_path / "d"
    _simulate(folder / "a.log", 1, 60.0)
    out = tmp_path / "out"
    out.mkdir()
    lock = out / ".fleet.lock"
    holder = subprocess.Popen(
        [sys.executable, "-c", HOLDER, str(lock)], stdout=subprocess.PIPE, text=True
    )
    try:
        assert holder.stdout.readline() == "held\n"
        result = run_cli("fleet", folder, "--out", out, *QUICK, "--workers", "0")
    finally:
        holder.kill()
        holder.wait(timeout=10)
    owner = f"pid {holder.pid} on {socket.gethostname()}"
    assert result.exit_code == 1
    (line,) = result.stderr.strip().splitlines()
    assert line == (
        f"gpsg-viz: error: {out}: another fleet run ({owner}) is writing here; wait for it, "
        "or give another --out"
    )
    assert [p.name for p in out.iterdir()] == [".fleet.lock"]  # nothing written
    result = run_cli("fleet", folder, "--out", out, *QUICK, "--workers", "0")
    assert result.exit_code == 0, result.output
    assert f"{lock}: took over the lock of {owner}, which ended without removing it" in (
        result.stderr
    )
    assert (out / "fleet.csv").is_file() and not lock.exists()


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (("--scheduler", "notaurl"), "'--scheduler': notaurl: expected tcp://HOST:PORT"),
        (("--scheduler", "tcp://127.0.0.1"), "tcp://127.0.0.1: expected tcp://HOST:PORT"),
        (("--scheduler", "tcp://127.0.0.1:99999"), "expected tcp://HOST:PORT"),
        (("--scheduler", "http://127.0.0.1:8786"), "unknown protocol 'http'"),
        (
            ("--scheduler", "tcp://fleet:hunter2@127.0.0.1:8786"),
            "tcp://***@127.0.0.1:8786: a Dask address takes no user or password",
        ),
        (("--scheduler", "tls://127.0.0.1:8786"), "TLS needs --tls-ca and --tls-cert"),
        (
            ("--scheduler", "tcp://127.0.0.1:8786", "--tls-ca", "ca.pem"),
            "'--tls-ca': is only for a tls:// --scheduler",
        ),
        (("--workers", "0", "--tls-cert", "c.pem"), "'--tls-cert': is only for a tls://"),
        (
            ("--scheduler", "tls://127.0.0.1:8786", "--tls-ca", "nothing.pem"),
            "'--tls-ca': nothing.pem: no such file",
        ),
        (
            ("--scheduler", "tls://127.0.0.1:8786", "--tls-ca", "ca.pem", "--tls-cert", "ca.pem"),
            "'--tls-ca': ca.pem: no CA certificate",
        ),
    ],
)
def test_a_bad_scheduler_or_tls_option_is_a_usage_error(
    drives, tmp_path, monkeypatch, args, needle
):
    monkeypatch.chdir(tmp_path)
    Path("ca.pem").write_text("not a certificate\n")
    Path("c.pem").write_text("not a certificate\n")
    result = run_cli("fleet", drives, "--out", "o", *QUICK, *args)
    assert result.exit_code == 2, result.output
    assert needle in _plain(result.output)
    assert "hunter2" not in result.output and "Traceback" not in result.output
    assert not Path("o").exists()  # refused before any work


def _certificates(folder: Path) -> dict[str, Path]:
    """A CA and one certificate it signed (the scheduler's, its workers' and the client's)."""
    folder.mkdir()
    key = ["-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes"]
    signed = ["-CAcreateserial", "-out", "node.pem", "-days", "1"]

    def subject(name: str) -> list[str]:
        return ["-days", "1", "-subj", f"/CN={name}"]

    for command in (
        ["req", "-x509", *key, "-keyout", "ca.key", "-out", "ca.pem", *subject("fleet-test-ca")],
        ["req", *key, "-keyout", "node.key", "-out", "node.csr", "-subj", "/CN=node"],
        ["x509", "-req", "-in", "node.csr", "-CA", "ca.pem", "-CAkey", "ca.key", *signed],
    ):
        subprocess.run(["openssl", *command], cwd=folder, check=True, capture_output=True)
    return {name: folder / f"{name}.pem" for name in ("ca", "node")} | {"key": folder / "node.key"}


@pytest.mark.skipif(shutil.which("openssl") is None, reason="needs openssl for certificates")
def test_a_tls_scheduler_is_reached_with_the_tls_options(drives, tmp_path):
    from distributed import LocalCluster
    from distributed.security import Security

    files = _certificates(tmp_path / "tls")
    node = {"cert": str(files["node"]), "key": str(files["key"])}
    server = Security(
        tls_ca_file=str(files["ca"]),
        **{f"tls_{role}_{part}": path for role in ("scheduler", "worker", "client")
           for part, path in node.items()},
        require_encryption=True,
    )  # fmt: skip
    with LocalCluster(
        n_workers=1, processes=False, threads_per_worker=1, security=server,
        protocol="tls://", host="127.0.0.1", dashboard_address=None,
    ) as tls_cluster:  # fmt: skip
        address = tls_cluster.scheduler_address
        options = ["--tls-ca", files["ca"], "--tls-cert", files["node"], "--tls-key", files["key"]]
        out = tmp_path / "o"
        result = run_cli(
            "fleet", drives / "a.log", "--out", out, *QUICK, "--scheduler", address, *options
        )
        assert result.exit_code == 0, result.output
        other = _certificates(tmp_path / "other")  # a CA the cluster does not know
        untrusted = TlsFiles(other["ca"], other["node"], other["key"])
        engine = DaskEngine(
            scheduler=address, security=connection_security(address, untrusted), connect_timeout_s=1
        )
        with pytest.raises(GpsgError, match="cannot reach the Dask scheduler at tls://"):
            engine._start()
    run = json.loads((out / "run.json").read_text())
    assert run["engine"]["scheduler"] == address and run["engine"]["tls"] is True
    assert {r["status"] for r in _csv_rows(out)} == {"ok"}


def test_the_local_cluster_listens_on_loopback_alone(local_engine):
    scheduler = local_engine._cluster.scheduler
    assert scheduler.address.startswith("tcp://127.0.0.1:")
    http = {s.getsockname()[0] for s in scheduler.http_server._sockets.values()}
    assert http == {"127.0.0.1"}  # was 0.0.0.0: the dashboard's port open to the network
    workers = local_engine._client.scheduler_info(n_workers=-1)["workers"]
    assert workers and all(a.startswith("tcp://127.0.0.1:") for a in workers)


def _worker_state() -> dict:
    import dask

    return {
        "parent": os.getppid(),
        "switch_interval_s": sys.getswitchinterval(),
        "sigint_ignored": signal.getsignal(signal.SIGINT) == signal.SIG_IGN,
        "profile": dask.config.get("distributed.worker.profile.enabled"),
        "tick": dask.config.get("distributed.admin.tick.interval"),
        "blas_threads": os.environ.get("OPENBLAS_NUM_THREADS"),
        "heartbeat_at_close_dropped": any(
            getattr(f, "__name__", "") == "_drop_heartbeat_at_close"
            for f in logging.getLogger("distributed.worker").filters
        ),
    }


def test_the_local_clusters_workers_are_set_up_as_the_command_and_quiet(local_engine):
    from gpsg_viz.runtime import SWITCH_INTERVAL_S

    found = list(local_engine._client.run(_worker_state).values())
    parents = {state.pop("parent") for state in found}  # one that died was started again
    assert len(parents) == 1 and os.getpid() not in parents  # as the others: forked
    expected = {
        "switch_interval_s": pytest.approx(SWITCH_INTERVAL_S),
        "sigint_ignored": True,
        "profile": False,
        "tick": "1s",
        "blas_threads": "1",
        "heartbeat_at_close_dropped": True,
    }
    assert found == [expected, expected]


def test_the_local_clusters_workers_are_forked_and_dasks_settings_restored_after():
    """A worker's parent is the fork server (a spawned one's would be this process); Dask's
    own settings are back as they were once the cluster is closed."""
    import dask

    callers = {
        "distributed.worker.multiprocessing-method": "spawn",
        "distributed.admin.tick.interval": "30ms",
    }
    with dask.config.set(callers):
        with DaskEngine(1) as engine:
            engine._start()
            (state,) = engine._client.run(_worker_state).values()
            assert state["parent"] != os.getpid()
            assert engine.describe()["start_method"] == "forkserver"
            assert [dask.config.get(k) for k in callers] == ["forkserver", "1s"]  # while it lives
        assert [dask.config.get(k) for k in callers] == list(callers.values())


def test_credentials_in_a_url_are_masked_in_every_output(drives, tmp_path):
    import fsspec

    secret = "AKIAFLEETTEST:s3cr3t-pa55"
    url = f"memory://{secret}@fleet-bucket/drive.log"
    missing = f"memory://{secret}@fleet-bucket/missing.log"
    with fsspec.open(url, "wb") as handle:
        handle.write((drives / "a.log").read_bytes())
    out = tmp_path / "o"
    args = ("fleet", url, missing, "--out", out, *QUICK[:-1], "1", "--workers", "0")
    for _ in range(2):  # the second run reuses the log scored: its files name it masked
        result = run_cli(*args)
        assert result.exit_code == 0, result.output
        assert "s3cr3t" not in result.output and "AKIAFLEETTEST" not in result.output
    shown = {r["log"]: r for r in _csv_rows(out)}
    assert (
        set(shown)
        == {redact(url), redact(missing)}
        == {
            "memory://***@fleet-bucket/drive.log",
            "memory://***@fleet-bucket/missing.log",
        }
    )
    assert shown[redact(url)]["status"] == "ok"
    assert shown[redact(missing)]["message"].startswith(f"{redact(missing)}: ")
    written = [p for p in out.rglob("*") if p.is_file()]
    assert len(list((out / "worst").glob("*.rrd"))) == 1  # recorded from the URL itself
    assert [
        p for p in written if b"s3cr3t" in p.read_bytes() or b"AKIAFLEET" in p.read_bytes()
    ] == []
    run = json.loads((out / "run.json").read_text())
    assert run["inputs"] == [redact(url), redact(missing)] and run["tasks"]["reused"] == 1


@pytest.mark.parametrize(
    ("text", "shown"),
    [
        ("s3://KEY:SECRET@bucket/a.log", "s3://***@bucket/a.log"),
        ("tcp://user:p@ss@host:8786", "tcp://***@host:8786"),
        ("https://h/a.log?X-Amz-Signature=abc&part=1", "https://h/a.log?X-Amz-Signature=***&part=1"),
        ("s3://bucket/a.log: no such file", "s3://bucket/a.log: no such file"),
        ("drives/me@home/a.log", "drives/me@home/a.log"),
    ],
)  # fmt: skip
def test_redact_masks_credentials_and_nothing_else(text, shown):
    assert redact(text) == shown


def test_a_resume_with_every_log_reused_starts_no_cluster(drives, tmp_path):
    spec = dataclasses.replace(
        _spec([drives / "a.log"], tmp_path / "out", lengths=(30.0,)), worst=1
    )
    with SerialEngine() as engine:
        first = FleetRun(spec, engine, show_progress=False).run()
    assert first.worst  # so the resume has recordings to keep, too
    engine = DaskEngine(2)
    with engine:
        outcome = FleetRun(spec, engine, show_progress=False).run()
        assert engine._client is None and engine._cluster is None
    assert outcome.results and all(r.reused for r in outcome.results)


def test_no_outage_options_run_compares_default_sweep(drives, tmp_path):
    out = tmp_path / "o"
    methods = ("--method", "vd:9", "--method", "hold", "--worst", "0", "--workers", "0")
    result = run_cli("fleet", drives / "a.log", "--out", out, *methods)
    assert result.exit_code == 0, result.output
    assert (
        "no --outage or --outage-every given: sweeping 30 s outages every 10 s "
        "(--outage-every 10 --outage-length 30)"
    ) in result.stderr.splitlines()
    rows = _csv_rows(out)
    assert {r["method"] for r in rows} == {"sensor", "vd9", "hold"}
    assert all(r["configuration"].startswith("every10s-len30s-") for r in rows)
    assert all((r["outage_every_s"], r["outage_length_s"]) == (10.0, 30.0) for r in rows)
    compared = run_cli("compare", drives / "a.log", "--method", "vd:9", "--method", "hold")
    windows = int(re.search(r"outage sweep: (\d+) windows", compared.stdout).group(1))
    assert windows >= 3 and all(r["outages"] == windows for r in rows)


# ---- what a run says: files passed over, progress, a missing input, the last line ----------


def test_a_missing_input_is_refused_before_any_work(drives, tmp_path):
    out = tmp_path / "o"
    missing = drives / "no-such.log"
    result = run_cli("fleet", drives / "a.log", missing, "--out", out, *QUICK, "--workers", "2")
    assert result.exit_code == 1
    assert result.stderr.strip().splitlines() == [
        f"gpsg-viz: error: {missing}: no such file or folder"
    ]
    assert not out.exists()  # not even the output folder: nothing started, no cluster either


def test_a_run_names_what_it_passed_over_counts_logs_and_ends_naming_the_report(tmp_path):
    folder = tmp_path / "d"
    _simulate(folder / "a.log", 1, 60.0)
    for name in ("notes.txt", "sub/export.csv"):
        (folder / name).parent.mkdir(parents=True, exist_ok=True)
        (folder / name).write_text("no log here\n")
    out = tmp_path / "o"
    two_lengths = (*QUICK[:2], "--outage-length", "20,30", *QUICK[4:])
    result = run_cli("fleet", folder, "--out", out, *two_lengths, "--workers", "0")
    assert result.exit_code == 0, result.output
    passed = [str(folder / "notes.txt"), str(folder / "sub" / "export.csv")]
    assert (
        f"{folder}: 2 files of no known log format passed over: {passed[0]}, {passed[1]}"
    ) in result.stderr.splitlines()
    assert json.loads((out / "run.json").read_text())["passed_over"] == passed
    html = (out / "report.html").read_text()
    assert all(f"<code>{p}</code>" in html for p in passed)
    # one log under two configurations: 1 log, 2 (log, configuration) pairs
    progress = [line for line in result.stderr.splitlines() if line.startswith("fleet: ")]
    assert progress[0].startswith("fleet: 1/1 logs, 2/2 log-configurations, "), progress
    assert result.stdout.strip().splitlines()[-1].endswith(f", {out / 'report.html'}")


def test_progress_counts_a_log_once_it_is_done_under_every_configuration():
    import io

    from gpsg_viz.fleet.progress import Progress
    from gpsg_viz.fleet.results import TaskResult

    stream = io.StringIO()
    progress = Progress(["a", "a", "b", "b", "c", "c"], stream=stream)
    done = [("a", "ok"), ("b", "error"), ("a", "ok")]
    for source, status in done:
        progress.add(TaskResult(f"{source}-k", source, "k", __version__, status, windows=3))
    assert progress.line().startswith("fleet: 1/3 logs (1 not scored), 3/6 log-configurations, ")
    single = Progress(["a", "b"], stream=io.StringIO())
    single.add(TaskResult("a-k", "a", "k", __version__, windows=2))
    assert single.line().startswith("fleet: 1/2 logs, 2 windows, ")  # one configuration


# ---- the report: legends off the data, configurations by length, signs and ranks explained ----


def _figures(monkeypatch) -> list:
    """The report's charts as matplotlib figures, drawn (instead of as SVG)."""
    from gpsg_viz.fleet.report import charts

    drawn: list = []

    def keep(figure) -> str:
        figure.canvas.draw()
        drawn.append(figure)
        return ""

    monkeypatch.setattr(charts, "_svg", keep)
    return drawn


def _report_data():
    import numpy as np

    from gpsg_viz.fleet.report.data import LogScore, Outages, ReportData, Worst

    configurations, scores, rows = [], [], []
    for length in (10.0, 30.0):
        key = f"every60s-len{length:g}s-0123abcd"
        outages = Outages(key, 60.0, length)
        for index, method in enumerate(("kf", "vd9", "hold")):
            # errors up to the axes' top, where a legend inside them would sit on the data
            ends = [float(e) for e in np.linspace(1.0, 40.0 + 10 * index, 12)]
            outages.end_abs_kmh[method] = ends
            growth = np.linspace(0.1, 1.0, 12)[:, None] * np.arange(1, int(length) + 1)
            outages.by_s_kmh[method] = (growth * (1 + index)).astype(np.float32)
        configurations.append(outages)
        for log in ("a.log", "b.log"):
            scores.append(LogScore(log, key, "kf", 5.0 + length / 10, 9.0))
            rows += [
                {"log": log, "configuration": key, "method": m, "status": "ok", "outages": 6,
                 "end_abs_kmh_mean": 9.0, "end_abs_kmh_worst": 20.0}
                for m in ("kf", "hold")
            ]  # fmt: skip
    pick = {"method": "kf", "rank": 1, "end_abs_kmh": 30.0, "hold_end_abs_kmh": 9.0,
            "excess_kmh": 21.0}  # fmt: skip
    worst = [Worst("a.rrd", "a.log", configurations[1].key, 60.0, (pick,), {"kf": 30.0}, True)]
    return ReportData({}, rows, configurations, scores, worst, [])


def test_the_reports_legends_stand_off_the_axes(monkeypatch):
    from gpsg_viz.fleet.report import charts

    drawn = _figures(monkeypatch)
    data = _report_data()
    charts.distribution(data.configurations[0])
    charts.error_in_time(data.configurations)
    charts.hard_logs(data.logs, charts.labels(data.configurations))
    assert len(drawn) == 3
    for figure in drawn:
        legends = [*figure.legends, *(a.get_legend() for a in figure.axes if a.get_legend())]
        assert legends, figure
        for legend in legends:
            box = legend.get_window_extent()
            for axes in figure.axes:
                assert not box.overlaps(axes.get_window_extent()), (legend, axes)


def test_the_error_against_time_shows_each_panels_whole_curves(monkeypatch):
    from gpsg_viz.fleet.report import charts

    drawn = _figures(monkeypatch)
    data = _report_data()
    charts.error_in_time(data.configurations)
    (figure,) = drawn
    for axes, outages in zip(figure.axes, data.configurations, strict=True):
        top = max(float(np.nanpercentile(v, 90, axis=0).max()) for v in outages.by_s_kmh.values())
        assert axes.get_ylim()[1] >= top  # no curve cut off at another panel's scale
        seconds = axes.get_lines()[0].get_xdata()
        assert list(seconds) == list(range(1, int(outages.length_s) + 1))  # every second


def test_the_report_names_configurations_by_length_and_explains_signs_and_ranks():
    from gpsg_viz.fleet.report import build_page

    data = _report_data()
    html = build_page(data)
    assert "every60s-len10s-0123abcd" in html  # beside its name in the headings, as fleet.csv
    scatter = html[html.index("Which logs are hard") :]
    legend = scatter[: scatter.index("</svg>")]
    assert ">10 s outages<" in legend and ">30 s outages<" in legend
    assert "every60s-len" not in scatter  # the table and the cards name them by length too
    assert "<td>10 s outages</td>" in scatter and "30 s outages<br>" in scatter
    assert "<i>best - hold</i>: below 0 the best method beat hold" in html
    assert "<i>rank</i> the outage's place among that method's worst" in html
    assert "<i>excess</i> is the method's |error| at the outage's end minus hold's" in html
