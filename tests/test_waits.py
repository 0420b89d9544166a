"""Every wait has a bound and yields to signals: a `--connect` peer that is not Rerun or that
goes away, a standard output that is closed or full, `--spawn` with no display, too little
address space. Each ends with one line (exit 1; a closed pipe under the tables exits 141
quietly; SIGTERM 130) and leaves no temporary file.

The command runs as a real process (Rerun writes from native threads, the exit codes are the
entry point's); the fake peers are sockets on 127.0.0.1 (tests/peers.py).
"""

from __future__ import annotations

import os
import resource
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from conftest import SAMPLE, run_cli
from peers import fake_peer

from gpsg_viz import runtime
from gpsg_viz.errors import GpsgError
from gpsg_viz.sinks import Sinks, check_viewer

VENV_BIN = Path(sys.executable).parent


def _command(*args: object) -> list[str]:
    return [sys.executable, "-m", "gpsg_viz", *map(str, args)]


def _run(*args: object, env: dict | None = None, timeout: float = 60, **kwargs):
    """The command to its end; stderr as text (stdout dropped unless given)."""
    kwargs.setdefault("stdout", subprocess.DEVNULL)
    return subprocess.run(
        _command(*args),
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "CI": "1", **(env or {})},
        timeout=timeout,
        **kwargs,
    )


def _patched(args: tuple[object, ...], **limits: float) -> list[str]:
    """The command with gpsg_viz.record.recording's limits set lower (set once the process is
    set up, as the entry point would: the CLI is imported by runtime.run)."""
    assignments = "".join(f"    recording.{k} = {v!r}\n" for k, v in limits.items())
    source = (
        "import sys\n"
        f"sys.argv = ['gpsg-viz', *{[str(a) for a in args]!r}]\n"
        "from gpsg_viz import runtime\n"
        "def load():\n"
        "    from gpsg_viz.cli import main\n"
        "    import gpsg_viz.record.recording as recording\n"
        f"{assignments}"
        "    return main\n"
        "runtime.run(load)\n"
    )
    return [sys.executable, "-c", source]


def _communicate(process: subprocess.Popen, timeout: float) -> str:
    """The process's stderr once it ended; killed if it has not within `timeout` (a hang)."""
    try:
        return process.communicate(timeout=timeout)[1]
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()


def _lines(stderr: str) -> list[str]:
    return stderr.strip().splitlines()


def _no_temporaries(folder: Path) -> None:
    assert not [p.name for p in folder.iterdir() if p.name.endswith(".tmp")]


# ---- --connect: a peer that is not Rerun, or that goes away --------------------------------


@pytest.mark.timeout(30)
@pytest.mark.parametrize(("mode", "said"), [("silent", "did not answer"), ("http1", "not a Rerun")])
def test_connect_to_something_that_is_not_rerun_is_refused_before_any_work(tmp_path, mode, said):
    out = tmp_path / "out.rrd"
    with fake_peer(mode) as peer:
        started = time.monotonic()
        done = _run("replay", SAMPLE, "--connect", f"127.0.0.1:{peer.port}", "--save", out)
        took_s = time.monotonic() - started
    assert done.returncode == 1, done.stderr
    (line,) = _lines(done.stderr)
    assert line.startswith("gpsg-viz: error: --connect:") and said in line
    assert took_s < 20 and not out.exists()
    _no_temporaries(tmp_path)


def test_the_viewer_check_knows_a_grpc_server_from_other_listeners():
    with fake_peer("h2_silent") as peer:
        check_viewer(f"rerun+http://127.0.0.1:{peer.port}/proxy", timeout_s=2.0)  # answers
    with fake_peer("silent") as peer:
        started = time.monotonic()
        with pytest.raises(GpsgError, match=r"did not answer in 0\.3 s"):
            check_viewer(f"rerun+http://127.0.0.1:{peer.port}/proxy", timeout_s=0.3)
        assert time.monotonic() - started < 2


@pytest.mark.timeout(60)
def test_a_viewer_that_goes_away_mid_stream_is_one_line_and_no_temporary(tmp_path):
    # it answers as a gRPC server, takes 20 kB of the stream, then is gone (its port refuses):
    # Rerun's client would retry it for ever
    out = tmp_path / "out.rrd"
    out.write_bytes(b"earlier")
    with fake_peer("h2_then_gone") as peer:
        started = time.monotonic()
        done = _run("replay", SAMPLE, "--connect", f"127.0.0.1:{peer.port}", "--save", out)
        took_s = time.monotonic() - started
        assert peer.received > peer.cut_bytes  # the stream had begun
    assert done.returncode == 1, done.stderr
    (line,) = _lines(done.stderr)
    assert line.startswith(
        f"gpsg-viz: error: --connect: the viewer at rerun+http://127.0.0.1:{peer.port}"
    )
    assert line.endswith("nothing was saved")
    assert took_s < 40 and out.read_bytes() == b"earlier"
    _no_temporaries(tmp_path)


@pytest.mark.timeout(60)
def test_a_grpc_peer_that_stops_answering_is_given_up_within_the_bound(tmp_path):
    out = tmp_path / "out.rrd"
    with fake_peer("h2_silent") as peer:
        command = _patched(
            ("replay", SAMPLE, "--connect", f"127.0.0.1:{peer.port}", "--save", out),
            FLUSH_LIMIT_S=3.0,
            ATTACH_LIMIT_S=3.0,
        )
        started = time.monotonic()
        done = subprocess.run(
            command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, timeout=50
        )
        took_s = time.monotonic() - started
    assert done.returncode == 1, done.stderr
    (line,) = _lines(done.stderr)
    assert "did not take the" in line and "within 3 s" in line, line
    assert took_s < 30 and not out.exists()
    _no_temporaries(tmp_path)


@pytest.mark.timeout(60)
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_ends_a_wait_on_a_peer_that_stopped_answering(tmp_path, signum):
    out = tmp_path / "out.rrd"
    out.write_bytes(b"earlier")
    with fake_peer("h2_silent") as peer:
        process = subprocess.Popen(
            _command("replay", SAMPLE, "--connect", f"127.0.0.1:{peer.port}", "--save", out),
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
            env={**os.environ, "CI": "1"},
        )
        deadline = time.monotonic() + 40
        while peer.received == 0 and time.monotonic() < deadline and process.poll() is None:
            time.sleep(0.05)  # until the stream is on its way (and stuck)
        if not (peer.received > 0 and process.poll() is None):
            pytest.fail(f"the stream did not start: {_communicate(process, 5)}")
        time.sleep(0.5)
        process.send_signal(signum)
        signalled = time.monotonic()
        stderr = _communicate(process, 30)
        took_s = time.monotonic() - signalled
    assert process.returncode == runtime.INTERRUPTED_EXIT, stderr
    assert _lines(stderr) == [runtime.INTERRUPTED_LINE]
    assert took_s < 5 and out.read_bytes() == b"earlier"
    _no_temporaries(tmp_path)


# ---- standard output: closed, full ----------------------------------------------------------


@pytest.mark.timeout(90)
def test_stdout_closed_under_the_recording_stream_is_one_line(tmp_path):
    # `gpsg-viz replay LOG --stdout | head -c 100` hung in 4 runs of 13 inside Rerun's own
    # stdout sink; here the reader is gone before the first byte
    process = subprocess.Popen(
        _command("replay", SAMPLE, "--stdout"),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=tmp_path,
        env={**os.environ, "CI": "1"},
    )
    process.stdout.close()
    stderr = _communicate(process, 40)
    assert process.returncode == 1, stderr
    (line,) = _lines(stderr)
    assert line.startswith("gpsg-viz: error: standard output was closed")
    assert not list(tmp_path.iterdir())


@pytest.mark.timeout(60)
@pytest.mark.skipif(not Path("/dev/full").exists(), reason="no /dev/full")
@pytest.mark.parametrize(
    "args",
    [
        ("replay", SAMPLE, "--stdout"),
        ("compare", SAMPLE, "--json"),
        ("info", SAMPLE, "--json"),
    ],
)
def test_a_full_stdout_is_one_line(args):
    with open("/dev/full", "wb") as full:
        done = _run(*args, stdout=full)
    assert done.returncode == 1, done.stderr
    assert _lines(done.stderr) == [
        "gpsg-viz: error: no space left on device writing standard output"
    ]


@pytest.mark.timeout(60)
@pytest.mark.parametrize(
    "args", [("compare", SAMPLE, "--outage", "74"), ("compare", SAMPLE, "--json")]
)
def test_a_closed_pipe_under_the_tables_exits_quietly(args):
    process = subprocess.Popen(
        _command(*args), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    process.stdout.close()  # `| head -1` that has read its line
    stderr = _communicate(process, 50)
    assert process.returncode == runtime.BROKEN_PIPE_EXIT
    assert stderr == ""


# ---- --spawn with no display ----------------------------------------------------------------


def test_spawn_without_a_display_is_refused_before_any_work(monkeypatch):
    for name in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("PATH", f"{VENV_BIN}{os.pathsep}{os.environ.get('PATH', '')}")
    if shutil.which("rerun") is None or sys.platform == "darwin":
        pytest.skip("no rerun viewer, or a platform that needs no display variable")
    with pytest.raises(GpsgError, match="no viewer can start; use --save"):
        Sinks(spawn=True).check_reachable()


@pytest.mark.timeout(60)
def test_spawn_without_a_display_is_one_line(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env = {**env, "PATH": f"{VENV_BIN}{os.pathsep}{env.get('PATH', '')}", "CI": "1"}
    if sys.platform == "darwin":
        pytest.skip("macOS opens a window without a display variable")
    started = time.monotonic()
    done = subprocess.run(
        _command("replay", SAMPLE, "--spawn"),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        cwd=tmp_path,
        timeout=50,
    )
    assert done.returncode == 1
    (line,) = _lines(done.stderr)
    assert "--spawn: no display here" in line and "use --save" in line
    assert time.monotonic() - started < 20 and not list(tmp_path.iterdir())


# ---- too little address space ---------------------------------------------------------------


def _limited(limit_kib: int):
    def apply() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (limit_kib * 1024, limit_kib * 1024))

    return apply


@pytest.mark.timeout(120)
def test_the_replay_runs_under_ulimit_v_2000000(tmp_path):
    # OpenBLAS died in 1 run of 6 and Rerun's import failed in 8 of 8 ("can't start new
    # thread"): Rerun's allocator reserved a 1 GiB arena (gpsg_viz.runtime)
    outputs = ("--save", tmp_path / "m.rrd", "--json", tmp_path / "m.json")
    done = _run("replay", SAMPLE, *outputs, "--export", tmp_path / "m.csv", "-q",
                preexec_fn=_limited(2_000_000))  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.csv", "m.json", "m.rrd"]


@pytest.mark.timeout(120)
def test_too_little_address_space_is_one_line_and_no_temporary(tmp_path):
    out = tmp_path / "m.rrd"
    done = _run("replay", SAMPLE, "--save", out, preexec_fn=_limited(400_000))
    assert done.returncode == 1, done.stderr
    (line,) = _lines(done.stderr)
    assert line.startswith("gpsg-viz: error: out of memory (")
    assert "the address-space limit (ulimit -v) is 391 MiB" in line
    assert not list(tmp_path.iterdir())


def test_a_memory_error_in_a_command_is_one_line(monkeypatch):
    import gpsg_viz.cli.commands.info as info

    def exhausted(*_args, **_kwargs):
        raise MemoryError("Unable to allocate 4.00 MiB for an array")

    monkeypatch.setattr(info, "read_log", exhausted)
    done = run_cli("info", SAMPLE)
    assert done.exit_code == 1
    (line,) = done.stderr.strip().splitlines()
    assert line.startswith("gpsg-viz: error: out of memory (Unable to allocate 4.00 MiB")


# ---- the bounds themselves ------------------------------------------------------------------


@pytest.mark.timeout(10)
def test_a_bounded_wait_gives_up_and_a_signal_ends_it():
    never = threading.Event()
    started = time.monotonic()
    with pytest.raises(TimeoutError):
        runtime.wait_bounded(never.wait, 0.3)
    assert 0.3 <= time.monotonic() - started < 1.5
    timer = threading.Timer(0.2, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    started = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        runtime.wait_bounded(never.wait, 30)
    assert time.monotonic() - started < 2
    assert runtime.wait_bounded(lambda: 42, 1) == 42
