"""`replay`'s sinks: --stdout for `rerun -`, --connect to a running viewer, --spawn, and the
pairs refused before any work."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import SAMPLE, rerun_cli, run_cli
from rrd import scalars

from gpsg_viz.errors import UsageError
from gpsg_viz.sinks import Sinks, connect_url


def _gpsg(*args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    """The real command in its own process: Rerun writes standard output from native code."""
    return subprocess.run(
        [sys.executable, "-m", "gpsg_viz", *map(str, args)],
        capture_output=True,
        env={**os.environ, "CI": "1", **(env or {})},
        timeout=120,
    )


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def test_connect_addresses_become_rerun_urls():
    assert connect_url("127.0.0.1:9000") == "rerun+http://127.0.0.1:9000/proxy"
    assert connect_url("9000") == "rerun+http://127.0.0.1:9000/proxy"
    assert connect_url("rerun+http://viewer:9877/proxy") == "rerun+http://viewer:9877/proxy"
    assert connect_url("rerun://localhost") == "rerun://localhost:9876/proxy"
    for bad in ("http://x:1", "rerun+http://x:1/other", "x:port", ""):
        with pytest.raises(UsageError):
            connect_url(bad)


def test_stdout_alone_save_and_viewers_together():
    Sinks(save=Path("a.rrd"), connect="rerun+http://127.0.0.1:1/proxy", spawn=True).check_usage()
    for other in ({"save": Path("a.rrd")}, {"spawn": True}, {"connect": "rerun://h:1/proxy"}):
        with pytest.raises(UsageError):
            Sinks(stdout=True, **other).check_usage()


def test_stdout_is_a_valid_rrd_stream_and_the_tables_go_to_stderr(tmp_path):
    done = _gpsg("replay", SAMPLE, "--outage", "74", "--stdout")
    assert done.returncode == 0, done.stderr.decode()
    rrd = tmp_path / "piped.rrd"
    rrd.write_bytes(done.stdout)
    verify = subprocess.run([*rerun_cli(), "rrd", "verify", str(rrd)], capture_output=True)
    assert verify.returncode == 0, verify.stderr.decode()
    assert b"RMSE" in done.stderr and b"streamed to standard output" in done.stderr
    saved = tmp_path / "saved.rrd"
    assert run_cli("replay", SAMPLE, "--outage", "74", "--save", saved).exit_code == 0
    for entity in ("/speed/gps", "/speed/vd9"):
        np.testing.assert_array_equal(scalars(rrd, entity)[1], scalars(saved, entity)[1])


@pytest.mark.parametrize(
    "args",
    [
        ("--stdout", "--metrics-json", "-"),
        ("--stdout", "--save", "OUT.rrd"),
        ("--stdout", "--spawn"),
        ("--save", "-"),
        ("--connect", "http://127.0.0.1:9876"),
    ],
)
def test_colliding_sinks_are_refused_before_any_work(tmp_path, args):
    args = tuple(str(tmp_path / a) if a == "OUT.rrd" else a for a in args)
    result = run_cli("replay", tmp_path / "missing.log", *args)  # no log: refused first
    assert result.exit_code == 2, result.output
    assert not list(tmp_path.iterdir())


def test_connect_with_nothing_listening_is_one_line_before_any_work(tmp_path):
    out = tmp_path / "out.rrd"
    result = run_cli("replay", SAMPLE, "--save", out, "--connect", f"127.0.0.1:{_free_port()}")
    assert result.exit_code == 1
    assert result.stderr.count("\n") == 1 and "no Rerun viewer at" in result.stderr
    assert not out.exists()


def test_spawn_parses_and_a_missing_viewer_is_one_line(tmp_path):
    assert "--spawn" in run_cli("replay", "--help").output
    done = _gpsg("replay", SAMPLE, "--spawn", env={"PATH": str(tmp_path)})
    assert done.returncode == 1
    lines = done.stderr.decode().splitlines()
    assert len(lines) == 1 and "no 'rerun' viewer in PATH" in lines[0]


@pytest.fixture
def receiver(tmp_path):
    """A Rerun server on a free 127.0.0.1 port that writes what it receives to a file."""
    exe = Path(rerun_cli()[0])  # the binary itself, so that a signal reaches the server
    native = Path(sys.executable).parent.parent / "lib"
    binary = next(native.glob("python3*/site-packages/rerun_cli/rerun"), exe)
    port, received = _free_port(), tmp_path / "received.rrd"
    server = subprocess.Popen(
        [str(binary), "--bind", "127.0.0.1", "--port", str(port), "--save", str(received)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env={**os.environ, "CI": "1"},
    )
    try:
        deadline = time.monotonic() + 15
        while True:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=0.5).close()
                break
            except OSError:
                if server.poll() is not None or time.monotonic() > deadline:
                    pytest.skip("the rerun server could not start here")
                time.sleep(0.2)
        yield port, received, server
    finally:
        if server.poll() is None:
            server.send_signal(signal.SIGINT)
            try:
                server.wait(10)
            except subprocess.TimeoutExpired:
                server.kill()
                server.wait()


def _stop(server: subprocess.Popen) -> None:
    server.send_signal(signal.SIGINT)
    server.wait(10)


def test_connect_streams_the_recording_and_save_keeps_a_copy(tmp_path, receiver):
    port, received, server = receiver
    saved = tmp_path / "saved.rrd"
    result = run_cli(
        "replay", SAMPLE, "--outage", "74", "--connect", f"127.0.0.1:{port}", "--save", saved
    )
    assert result.exit_code == 0, result.output
    assert f"streamed to rerun+http://127.0.0.1:{port}/proxy" in result.stderr
    _stop(server)
    for entity in ("/speed/gps", "/speed/vd9", "/outage"):
        sent_epochs, sent = scalars(saved, entity)
        got_epochs, got = scalars(received, entity)
        np.testing.assert_array_equal(got_epochs, sent_epochs)
        np.testing.assert_allclose(got, sent)
