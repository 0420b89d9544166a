"""Write-then-rename, so an existing output is never left half-written."""

from __future__ import annotations

import contextlib
import os
import signal
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path

from gpsg_viz.errors import GpsgError


def _folder(target: Path) -> Path:
    folder = target.parent if str(target.parent) else Path(".")
    if not folder.is_dir():
        what = "is not a folder" if folder.exists() else "does not exist"
        raise GpsgError(f"the folder {str(folder)!r} {what}", target)
    if target.is_dir():
        raise GpsgError("is a directory, cannot write a file there", target)
    return folder


_HELD = (signal.SIGINT, signal.SIGTERM)


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """SIGINT and SIGTERM wait while a temporary file is made and its name kept, so Ctrl-C
    cannot fall between the two and leave the file behind.

    Python runs its signal handlers in the main thread, whichever thread the OS handed
    the signal to (any that does not block it: a Dask client's threads, in a fleet
    run), so blocking the signal in this thread is not enough: for the moment the
    handlers only note a signal, and it is raised again once they are back. Outside the
    main thread no handler runs, and there is nothing to hold."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    previous = {number: signal.getsignal(number) for number in _HELD}
    kept = {number: handler for number, handler in previous.items() if handler is not None}
    for number in kept:
        signal.signal(number, lambda number, frame: caught.append(number))
    try:
        yield
    finally:
        for number, handler in kept.items():
            signal.signal(number, handler)
        if caught:
            signal.raise_signal(caught[0])


def _temporary(target: Path, folder: Path) -> Path:
    try:
        handle, name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=folder)
    except OSError as exc:
        raise GpsgError(f"cannot write in {str(folder)!r}: {exc.strerror}", target) from None
    os.close(handle)
    return Path(name)


def check_output(target: Path | str) -> None:
    """Raise the GpsgError `atomic_output(target)` would, before any work is done.

    Creates and removes one temporary file beside `target`, so a read-only
    place is found out even when permissions say nothing (root, /proc).
    """
    target = Path(target)
    folder = _folder(target)
    temporary = None
    try:
        with _signals_held():
            temporary = _temporary(target, folder)
    finally:
        if temporary is not None:
            temporary.unlink(missing_ok=True)


@contextlib.contextmanager
def atomic_output(target: Path | str) -> Iterator[Path]:
    """Yield a temporary path beside `target`; rename it over `target` only if the block succeeds.

    On any exception (KeyboardInterrupt and SystemExit included) the temporary
    file is removed and `target` is untouched.
    """
    target = Path(target)
    folder = _folder(target)
    temporary = None
    try:
        with _signals_held():  # a signal waiting here is raised inside this try
            temporary = _temporary(target, folder)
        yield temporary
        os.chmod(temporary, 0o644)
        os.replace(temporary, target)
    except BaseException:
        if temporary is not None:
            temporary.unlink(missing_ok=True)
        raise
