"""Write-then-rename: a Ctrl-C while the temporary file is made leaves nothing behind."""

from __future__ import annotations

import os
import signal
import threading
import time

import pytest

from gpsg_viz import atomic
from gpsg_viz.atomic import atomic_output


def _ctrl_c_in_another_thread(monkeypatch) -> threading.Event:
    """Make the temporary file's `os.open` create it, then have SIGINT arrive at another
    thread of the process (the OS may pick any thread that does not block it: a Dask
    client's, in a fleet run) before it returns: Python raises KeyboardInterrupt in
    the main thread at its next instruction. The event stops the thread."""
    stop = threading.Event()
    helper = threading.Thread(target=stop.wait, daemon=True)
    helper.start()
    opened = os.open

    def open_then_ctrl_c(path, flags, mode=0o777, *args, **kwargs):
        handle = opened(path, flags, mode, *args, **kwargs)
        if str(path).endswith(".tmp"):
            signal.pthread_kill(helper.ident, signal.SIGINT)
            time.sleep(0.05)  # the helper's C handler has run; the main thread raises next
        return handle

    monkeypatch.setattr(atomic.os, "open", open_then_ctrl_c)
    return stop


@pytest.mark.skipif(not hasattr(signal, "pthread_kill"), reason="POSIX threads' signals")
def test_ctrl_c_reaching_another_thread_while_the_temporary_is_made(tmp_path, monkeypatch):
    stop = _ctrl_c_in_another_thread(monkeypatch)
    target = tmp_path / "out.json"
    target.write_text("earlier")
    try:
        with pytest.raises(KeyboardInterrupt), atomic_output(target) as temporary:
            temporary.write_text("new")
    finally:
        stop.set()
    assert target.read_text() == "earlier"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.json"]  # no .tmp left


def test_a_name_taken_by_another_file_is_not_reused_nor_removed(tmp_path, monkeypatch):
    names = iter(["aaaaaaaaaaaa", "bbbbbbbbbbbb"])
    monkeypatch.setattr(atomic.secrets, "token_hex", lambda n: next(names))
    pid = os.getpid()
    other = tmp_path / f".out.txt.{pid}.aaaaaaaaaaaa.tmp"  # a live writer's, newer than this run
    other.write_text("another writer's")
    with atomic_output(tmp_path / "out.txt") as temporary:
        assert temporary.name == f".out.txt.{pid}.bbbbbbbbbbbb.tmp"
        temporary.write_text("x")
    assert other.read_text() == "another writer's" and (tmp_path / "out.txt").read_text() == "x"


def test_outside_the_main_thread_the_write_is_atomic_too(tmp_path):
    errors = []

    def write():
        try:
            with atomic_output(tmp_path / "out.txt") as temporary:
                temporary.write_text("from a thread")
        except BaseException as exc:  # reported below
            errors.append(exc)

    thread = threading.Thread(target=write)
    thread.start()
    thread.join()
    assert not errors and (tmp_path / "out.txt").read_text() == "from a thread"
