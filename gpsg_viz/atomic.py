"""Write-then-rename, so an existing output is never left half-written."""

from __future__ import annotations

import contextlib
import os
import secrets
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


ATTEMPTS = 100  # names tried before giving up (each a random 48 bits: a clash is rare)


def _temporary(target: Path, folder: Path, made: list[Path]) -> Path:
    """A new empty file beside `target`, its name put in `made` before the file exists.

    `tempfile.mkstemp` returns the name only once the file exists, and Ctrl-C may fall
    between the two: Python raises KeyboardInterrupt in the main thread whichever
    thread the OS handed the signal to (a Dask client's, in a fleet run), so blocking
    it in this thread does not hold it. Named first, the caller removes what `made`
    holds, whenever the interrupt comes."""
    for _ in range(ATTEMPTS):
        path = folder / f".{target.name}.{secrets.token_hex(6)}.tmp"
        made.append(path)
        try:
            os.close(os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o600))
            return path
        except FileExistsError:
            made.pop()  # another's file: not ours to remove
        except OSError as exc:
            made.pop()
            raise GpsgError(f"cannot write in {str(folder)!r}: {exc.strerror}", target) from None
    raise GpsgError(f"cannot make a temporary file in {str(folder)!r}", target)


def check_output(target: Path | str) -> None:
    """Raise the GpsgError `atomic_output(target)` would, before any work is done.

    Creates and removes one temporary file beside `target`, so a read-only
    place is found out even when permissions say nothing (root, /proc).
    """
    target = Path(target)
    folder = _folder(target)
    made: list[Path] = []
    try:
        _temporary(target, folder, made)
    finally:
        for path in made:
            path.unlink(missing_ok=True)


@contextlib.contextmanager
def atomic_output(target: Path | str) -> Iterator[Path]:
    """Yield a temporary path beside `target`; rename it over `target` only if the block succeeds.

    On any exception (KeyboardInterrupt and SystemExit included) the temporary
    file is removed and `target` is untouched.
    """
    target = Path(target)
    folder = _folder(target)
    made: list[Path] = []
    try:
        temporary = _temporary(target, folder, made)
        yield temporary
        os.chmod(temporary, 0o644)
        os.replace(temporary, target)
    except BaseException:
        for path in made:
            path.unlink(missing_ok=True)
        raise
