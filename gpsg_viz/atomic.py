"""Write-then-rename, so an existing output is never left half-written."""

from __future__ import annotations

import contextlib
import os
import tempfile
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
    _temporary(target, _folder(target)).unlink(missing_ok=True)


@contextlib.contextmanager
def atomic_output(target: Path | str) -> Iterator[Path]:
    """Yield a temporary path beside `target`; rename it over `target` only if the block succeeds.

    On any exception (KeyboardInterrupt and SystemExit included) the temporary
    file is removed and `target` is untouched.
    """
    target = Path(target)
    temporary = _temporary(target, _folder(target))
    try:
        yield temporary
        os.chmod(temporary, 0o644)
        os.replace(temporary, target)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise
