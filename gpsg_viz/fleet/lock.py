"""One fleet run at a time in an output folder.

Two runs writing one DIR at once interleave: the last table wins while worst/ holds
both runs' recordings, and neither run's worst.json lists them all. A run holds an
exclusive `flock` on DIR/.fleet.lock for its whole length, the file naming the owner
(pid and host) for the one line a second run prints. The kernel drops the lock with
the process, so a run killed outright leaves a file nobody holds: the next run takes
it over (and says so).
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import socket
from collections.abc import Iterator
from pathlib import Path

from gpsg_viz.errors import GpsgError

LOCK_NAME = ".fleet.lock"
OWNER_BYTES = 256  # "pid host" is far shorter
ATTEMPTS = 10  # another run may remove the file between our open and our lock


@contextlib.contextmanager
def locked_out(out_dir: Path, notes: list[str]) -> Iterator[Path]:
    """Hold DIR's lock while the block runs; a GpsgError at once when another run holds it.

    A lock left by a process that is gone is taken over with a note in `notes`. The
    file is removed on the way out, while still locked, so a file found later without
    a holder always means a run that did not end by itself."""
    path = out_dir / LOCK_NAME
    descriptor = _acquire(path, out_dir)
    try:
        left = _owner(descriptor)
        if left:
            notes.append(f"{path}: took over the lock of {left}, which ended without removing it")
        os.ftruncate(descriptor, 0)
        os.pwrite(descriptor, f"pid {os.getpid()} on {socket.gethostname()}\n".encode(), 0)
        yield path
    finally:
        with contextlib.suppress(OSError):
            path.unlink()
        os.close(descriptor)  # the lock goes with it


def _acquire(path: Path, out_dir: Path) -> int:
    for _ in range(ATTEMPTS):
        try:
            descriptor = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise GpsgError(f"cannot make the lock file: {exc.strerror}", path) from None
        try:
            fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            owner = _owner(descriptor)
            os.close(descriptor)
            by = f" ({owner})" if owner else ""
            raise GpsgError(
                f"another fleet run{by} is writing here; wait for it, or give another --out",
                out_dir,
            ) from None
        except OSError as exc:
            os.close(descriptor)
            raise GpsgError(f"cannot lock: {exc.strerror}", path) from None
        if _same_file(descriptor, path):
            return descriptor
        os.close(descriptor)  # the run before removed it as we opened it: lock the new one
    raise GpsgError("cannot lock: the lock file keeps changing", path)


def _same_file(descriptor: int, path: Path) -> bool:
    try:
        named = path.stat()
    except OSError:
        return False
    held = os.fstat(descriptor)
    return (named.st_dev, named.st_ino) == (held.st_dev, held.st_ino)


def _owner(descriptor: int) -> str:
    """The owner the lock file names ("pid 1234 on host"), or "" when it names none."""
    try:
        text = os.pread(descriptor, OWNER_BYTES, 0).decode("utf-8", "replace")
    except OSError:
        return ""
    return " ".join(text.split())
