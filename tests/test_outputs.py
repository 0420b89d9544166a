"""A run's outputs: never the input; written to temporary files and renamed together once all
are complete, so a failure on any leaves every earlier one; temporary files of killed runs
removed by the next run; the input's SHA-256 that of the bytes replayed; no credentials in
the recording."""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rrd
from conftest import ROOT, SAMPLE, run_cli

from gpsg_viz import atomic, runtime
from gpsg_viz.atomic import Outputs
from gpsg_viz.cli.commands.replay import recorded_argv
from gpsg_viz.record.header import RunInfo, header_markdown, properties

CSV_LOG = ROOT / "tests" / "data" / "iphone_trip2_excerpt.csv"


def _flat(text: str) -> str:
    """A usage error's text without rich's box and line breaks."""
    return " ".join(text.translate({ord(c): " " for c in "│╭╮╰╯─"}).split())


def _listing(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


# ---- no output is the input -----------------------------------------------------------------


@pytest.mark.parametrize(
    ("log", "option", "how"),
    [
        (SAMPLE, "--save", "the same path"),
        (SAMPLE, "--metrics-json", "the same path"),
        (CSV_LOG, "--export", "the same path"),
        (SAMPLE, "--save", "another spelling"),
        (SAMPLE, "--save", "a symbolic link"),
        (SAMPLE, "--metrics-json", "a hard link"),
        (SAMPLE, "--json", "the reference"),
    ],
)
def test_an_output_that_is_the_input_is_a_usage_error_before_any_work(tmp_path, log, option, how):
    source = tmp_path / f"in{log.suffix}"
    shutil.copy(log, source)
    (tmp_path / "sub").mkdir()
    extra: list[object] = []
    target: Path = source
    if how == "another spelling":
        target = tmp_path / "sub" / ".." / source.name
    elif how == "a symbolic link":
        target = tmp_path / "link.rrd"
        target.symlink_to(source)
    elif how == "a hard link":
        target = tmp_path / "hard.json"
        os.link(source, target)
    elif how == "the reference":
        target = tmp_path / "reference.csv"
        target.write_text("time,speed\n0,0\n")
        extra = ["--reference", target]
    before = _listing(tmp_path)
    done = run_cli("replay", source, option, target, *extra)
    assert done.exit_code == 2, done.output
    said = _flat(done.output)
    named = "--metrics-json" if option == "--json" else option  # --json is its other name
    assert f"Invalid value for {named}" in said and "is the input" in said, said
    assert "it would be overwritten" in said
    assert _listing(tmp_path) == before  # the input as it was, nothing new beside it


# ---- all outputs commit together ------------------------------------------------------------


@pytest.fixture
def earlier(tmp_path) -> dict[str, Path]:
    """Outputs of an earlier run, to be left alone by a run that fails."""
    paths = {"rrd": tmp_path / "good.rrd", "json": tmp_path / "good.json"}
    for name, path in paths.items():
        path.write_bytes(f"earlier {name}\n".encode())
    return paths


def _intact(earlier: dict[str, Path]) -> bool:
    return all(path.read_bytes() == f"earlier {name}\n".encode() for name, path in earlier.items())


def _no_space(*_args, **_kwargs):
    raise OSError(errno.ENOSPC, "No space left on device")


def test_a_full_disk_under_the_export_leaves_every_earlier_output(tmp_path, earlier, monkeypatch):
    import gpsg_viz.cli.commands.replay as command

    monkeypatch.setattr(command, "write_table", _no_space)
    export = tmp_path / "e.csv"
    outputs = ("--save", earlier["rrd"], "--metrics-json", earlier["json"], "--export", export)
    done = run_cli("replay", SAMPLE, *outputs)
    assert done.exit_code == 1
    assert done.stderr.strip().splitlines() == [
        f"gpsg-viz: error: no space left on device writing {export}"
    ]
    assert _intact(earlier) and sorted(_listing(tmp_path)) == ["good.json", "good.rrd"]


def test_a_full_disk_under_the_metrics_leaves_the_recording(tmp_path, earlier, monkeypatch):
    written = Path.write_text

    def full_for_temporaries(self, *args, **kwargs):
        if self.name.endswith(".tmp"):
            _no_space()
        return written(self, *args, **kwargs)

    monkeypatch.setattr(Path, "write_text", full_for_temporaries)
    metrics = tmp_path / "m.json"
    done = run_cli("replay", SAMPLE, "--save", earlier["rrd"], "--metrics-json", metrics)
    assert done.exit_code == 1
    assert done.stderr.strip().splitlines() == [
        f"gpsg-viz: error: no space left on device writing {metrics}"
    ]
    assert _intact(earlier) and sorted(_listing(tmp_path)) == ["good.json", "good.rrd"]


@pytest.fixture
def full_folder(tmp_path):
    """A folder on a 64 kB tmpfs filled up (root only, where mounting is allowed)."""
    folder = tmp_path / "full"
    folder.mkdir()
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("mounting a tmpfs needs root")
    mounted = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(folder)], capture_output=True
    )
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {mounted.stderr.decode().strip()}")
    try:
        with contextlib.suppress(OSError), open(folder / "filler", "wb") as filler:
            while True:
                filler.write(b"\0" * 4096)
                filler.flush()
        yield folder
    finally:
        subprocess.run(["umount", str(folder)], capture_output=True)


@pytest.mark.parametrize("failing", ["--metrics-json", "--export", "--save"])
def test_on_a_really_full_disk_no_earlier_output_is_replaced(
    tmp_path, earlier, full_folder, failing
):
    names = {"--metrics-json": "m.json", "--export": "e.csv", "--save": "x.rrd"}
    target = full_folder / names[failing]
    outputs = {"--save": earlier["rrd"], "--metrics-json": earlier["json"], failing: target}
    args = [a for option, path in outputs.items() for a in (option, path)]
    done = run_cli("replay", SAMPLE, "--outage", "74", *args, "-q")
    assert done.exit_code == 1
    assert done.stderr.strip().splitlines() == [
        f"gpsg-viz: error: no space left on device writing {target}"
    ]
    assert _intact(earlier)
    assert sorted(p.name for p in full_folder.iterdir()) == ["filler"]
    assert sorted(_listing(tmp_path)) == ["good.json", "good.rrd"]


def test_a_signal_between_the_renames_comes_after_the_last(tmp_path, monkeypatch):
    first, second = tmp_path / "a.json", tmp_path / "b.json"
    outputs = Outputs()
    for target in (first, second):
        outputs.stage(target).write_text("new")
    replaced = os.replace

    def replace_then_signal(source, destination):
        replaced(source, destination)
        os.kill(os.getpid(), signal.SIGINT)  # the command's handler notes it, and holds it
        time.sleep(0.01)

    monkeypatch.setattr(atomic.os, "replace", replace_then_signal)
    previous = signal.signal(signal.SIGINT, runtime._on_signal)
    try:
        with pytest.raises(KeyboardInterrupt):
            outputs.commit()
    finally:
        signal.signal(signal.SIGINT, previous)
        runtime._Interruption.signalled = runtime._Interruption.held = False
    assert first.read_text() == second.read_text() == "new"
    assert outputs.committed == [first, second]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json", "b.json"]


# ---- temporary files that killed runs left --------------------------------------------------


def _dead_pid() -> int:
    process = subprocess.Popen([sys.executable, "-c", "pass"])
    process.wait()
    return process.pid


def test_stale_temporaries_of_ours_are_removed_and_nothing_else(tmp_path):
    dead, alive = _dead_pid(), os.getppid()
    old_s = atomic.STARTED_S - 10
    ancient_s = atomic.STARTED_S - atomic.LEGACY_STALE_S - 10
    target = tmp_path / "out.rrd"
    files = {
        f".out.rrd.{dead}.0123456789ab.tmp": (old_s, True),  # killed run, before this one
        f".out.rrd.{alive}.0123456789ab.tmp": (old_s, False),  # its writer still runs
        f".out.rrd.{dead}.bbbbbbbbbbbb.tmp": (time.time() + 5, False),  # newer than this run
        ".out.rrd.cccccccccccc.tmp": (ancient_s, True),  # an older version's, long untouched
        ".out.rrd.dddddddddddd.tmp": (old_s, False),  # an older version's, recent
        f".out.rrd.{dead}.0123456789AB.tmp": (old_s, False),  # not our pattern (upper case)
        f".out.rrd.{dead}.0123.tmp": (old_s, False),  # not our pattern (short)
        f"out.rrd.{dead}.0123456789ab.tmp": (old_s, False),  # no leading dot
        f".other.rrd.{dead}.0123456789ab.tmp": (old_s, False),  # another output's
        f".out.rrd.{dead}.0123456789ab.tmp.keep": (old_s, False),
    }
    for name, (mtime_s, _) in files.items():
        (tmp_path / name).write_text("partial")
        os.utime(tmp_path / name, (mtime_s, mtime_s))
    folder_named = tmp_path / f".out.rrd.{dead}.eeeeeeeeeeee.tmp"  # a folder: not a file of ours
    folder_named.mkdir()
    os.utime(folder_named, (old_s, old_s))
    removed = atomic.remove_stale(target)
    expected = {name for name, (_, stale) in files.items() if stale}
    assert {p.name for p in removed} == expected
    left = {p.name for p in tmp_path.iterdir()}
    assert left == (set(files) - expected) | {folder_named.name}


@pytest.mark.timeout(60)
def test_the_next_run_removes_what_a_killed_run_left(tmp_path):
    target = tmp_path / "out.rrd"
    killed = subprocess.run(  # a run killed (SIGKILL) while its output was half written
        [
            sys.executable,
            "-c",
            "import os, signal\n"
            "from gpsg_viz.atomic import Outputs\n"
            f"Outputs().stage({str(target)!r}).write_text('half a recording')\n"
            "os.kill(os.getpid(), signal.SIGKILL)\n",
        ],
        timeout=30,
    )
    assert killed.returncode == -signal.SIGKILL
    (left,) = tmp_path.iterdir()
    assert left.name.startswith(".out.rrd.") and left.name.endswith(".tmp")
    done = subprocess.run(
        [sys.executable, "-m", "gpsg_viz", "replay", str(SAMPLE), "--save", str(target), "-q"],
        capture_output=True,
        text=True,
        timeout=50,
    )
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.rrd"]


# ---- the input's hash is of the bytes replayed ----------------------------------------------


def test_a_log_growing_while_read_is_hashed_and_replayed_as_one_snapshot(tmp_path, monkeypatch):
    import gpsg_viz.cli.inputs as inputs

    data = SAMPLE.read_bytes()
    log = tmp_path / "growing.log"
    log.write_bytes(data)
    more = b"".join(line + b"\n" for line in data.splitlines()[-60:])  # 20 s more of drive
    reader = inputs.read_log

    def read_while_it_grows(path, *args, **kwargs):
        found = reader(path, *args, **kwargs)
        if Path(path) == log:  # the device wrote on while the log was read
            with log.open("ab") as handle:
                handle.write(more)
        return found

    monkeypatch.setattr(inputs, "read_log", read_while_it_grows)
    out, metrics = tmp_path / "out.rrd", tmp_path / "m.json"
    done = run_cli("replay", log, "--save", out, "--metrics-json", metrics)
    assert done.exit_code == 0, done.output
    expected = hashlib.sha256(data).hexdigest()
    document = json.loads(metrics.read_text())
    assert document["input"]["sha256"] == expected != hashlib.sha256(log.read_bytes()).hexdigest()
    assert document["epochs"] == 126  # the snapshot's, not the grown file's
    assert document["input"]["path"] == str(log)
    assert rrd.property_values(out)["input_sha256"] == expected
    assert f"{log}: changed while it was read" in done.stderr


# ---- no credentials in the recording --------------------------------------------------------


def test_the_recording_keeps_no_credentials_of_the_command_line():
    from gpsg_viz.config import ReplayConfig
    from gpsg_viz.logs import read_log
    from gpsg_viz.pipeline.replay import replay

    argv = recorded_argv(
        [
            "gpsg-viz",
            "replay",
            "drive.log",
            "--connect",
            "rerun+http://user:hunter2@viewer:9876/proxy?token=s3cret",
            "--connect=ops:pa55word@127.0.0.1:9877",
        ]
    )
    log = read_log(SAMPLE)
    run = RunInfo(argv, SAMPLE.name, "0" * 64)
    fields = properties(run, replay(log, ReplayConfig()))
    header = header_markdown(run, log, replay(log, ReplayConfig()))
    for text in (fields["argv"], fields["command_line"], header):
        for secret in ("hunter2", "s3cret", "pa55word", "ops:", "user:"):
            assert secret not in text
    assert "viewer:9876" in fields["command_line"] and "127.0.0.1:9877" in fields["command_line"]
    # a library caller handing its own argv gets the same
    unmasked = RunInfo(("x", "--connect", "rerun://u:p4ss@h:1/proxy"), SAMPLE.name, "0" * 64)
    assert "p4ss" not in unmasked.command_line
