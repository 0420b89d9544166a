"""Write-then-rename, so an existing output is never left half-written; and a run's outputs
renamed into place together, once all of them are complete.

A temporary file is `.OUT.PID.HEX.tmp` beside OUT: the writer's process id and 48 random
bits. One that a killed run left (kill -9, a crash of native code, the machine's power)
is removed by the next run that writes OUT, when its process is gone and it is older
than this run (`remove_stale`); nothing else is ever removed.
"""

from __future__ import annotations

import contextlib
import os
import re
import secrets
import stat
import time
from collections.abc import Iterator
from pathlib import Path

from gpsg_viz import runtime
from gpsg_viz.errors import GpsgError

ATTEMPTS = 100  # names tried before giving up (each a random 48 bits: a clash is rare)
TOKEN_HEX = 12  # hex digits of the random part of a temporary name
# this process's start, near enough: a temporary file newer than it may be another live
# run's (the process ids of another pid namespace, a container's, say nothing here)
STARTED_S = time.time()
# names without a process id (gpsg-viz 0.1.0 before this): removed once untouched this long
# before this run began, as their writer cannot be asked whether it is alive
LEGACY_STALE_S = 3600.0
_OURS = re.compile(rf"\.(?P<name>.+)\.(?P<pid>[0-9]+)\.[0-9a-f]{{{TOKEN_HEX}}}\.tmp")
_LEGACY = re.compile(rf"\.(?P<name>.+)\.[0-9a-f]{{{TOKEN_HEX}}}\.tmp")
_scanned: dict[Path, dict[str, list[tuple[str, int | None]]]] = {}  # folder -> name -> stale


def _folder(target: Path) -> Path:
    folder = target.parent if str(target.parent) else Path(".")
    if not folder.is_dir():
        what = "is not a folder" if folder.exists() else "does not exist"
        raise GpsgError(f"the folder {str(folder)!r} {what}", target)
    if target.is_dir():
        raise GpsgError("is a directory, cannot write a file there", target)
    return folder


def temporary_name(target: Path) -> str:
    """A fresh temporary file name for `target`: `.NAME.PID.HEX.tmp`."""
    return f".{target.name}.{os.getpid()}.{secrets.token_hex(TOKEN_HEX // 2)}.tmp"


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return False  # an earlier process of this id: this one names its files after it began
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True  # another user's process, or cannot tell: keep its file
    return True


def _candidates(folder: Path) -> dict[str, list[tuple[str, int | None]]]:
    """Every temporary name of ours in `folder`, by the output it was for: (name, pid or
    None for a legacy name). Scanned once per folder and process (a fleet writes
    thousands of outputs into one folder)."""
    key = folder.resolve()
    if key not in _scanned:
        found: dict[str, list[tuple[str, int | None]]] = {}
        with contextlib.suppress(OSError), os.scandir(folder) as entries:
            for entry in entries:
                if not entry.name.endswith(".tmp"):
                    continue
                ours = _OURS.fullmatch(entry.name)
                if ours is not None:
                    found.setdefault(ours["name"], []).append((entry.name, int(ours["pid"])))
                legacy = _LEGACY.fullmatch(entry.name)  # a name of ours may match both
                if legacy is not None:
                    found.setdefault(legacy["name"], []).append((entry.name, None))
        _scanned[key] = found
    return _scanned[key]


def remove_stale(target: Path | str) -> list[Path]:
    """Remove the temporary files that killed runs left beside `target`; return them.

    Only names of our exact pattern for this target, regular files owned by this user,
    last changed before this process began, whose process is gone (a legacy name
    without one: untouched for LEGACY_STALE_S). Anything else stays.
    """
    target = Path(target)
    folder = target.parent if str(target.parent) else Path(".")
    removed = []
    names = _candidates(folder).pop(target.name, [])
    for name, pid in names:
        path = folder / name
        try:
            status = path.lstat()
        except OSError:
            continue
        if not _is_own_regular_file(status):
            continue
        if pid is None:
            stale = status.st_mtime < STARTED_S - LEGACY_STALE_S
        else:
            stale = status.st_mtime < STARTED_S and not _alive(pid)
        if stale:
            with contextlib.suppress(OSError):
                path.unlink()
                removed.append(path)
    return removed


def _is_own_regular_file(status: os.stat_result) -> bool:
    owner_ok = not hasattr(os, "getuid") or status.st_uid == os.getuid()
    return stat.S_ISREG(status.st_mode) and owner_ok


def _temporary(target: Path, folder: Path, made: list[Path]) -> Path:
    """A new empty file beside `target`, its name put in `made` before the file exists.

    `tempfile.mkstemp` returns the name only once the file exists, and Ctrl-C may fall
    between the two: Python raises KeyboardInterrupt in the main thread whichever
    thread the OS handed the signal to (a Dask client's, in a fleet run), so blocking
    it in this thread does not hold it. Named first, the caller removes what `made`
    holds, whenever the interrupt comes."""
    remove_stale(target)
    for _ in range(ATTEMPTS):
        path = folder / temporary_name(target)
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
    place is found out even when permissions say nothing (root, /proc); removes what
    killed runs left there (`remove_stale`).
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
def no_space_named(target: Path | str) -> Iterator[None]:
    """A full disk (or quota) while writing `target` as the GpsgError naming it."""
    try:
        yield
    except OSError as exc:
        if exc.errno in runtime.NO_SPACE or "No space left on device" in str(exc):
            raise GpsgError(f"no space left on device writing {target}") from None
        raise


class Outputs:
    """A run's outputs, each written to its temporary file, renamed into place together.

    `stage(target)` gives the temporary path to write; `commit()` renames them all once
    every one is complete, with SIGINT and SIGTERM held back meanwhile; `discard()` removes
    them. Until `commit`, every earlier target is untouched.
    """

    def __init__(self) -> None:
        self._staged: list[tuple[Path, Path]] = []  # (temporary, target)
        self._made: list[Path] = []
        self.committed: list[Path] = []  # renamed into place, in order

    def stage(self, target: Path | str) -> Path:
        target = Path(target)
        temporary = _temporary(target, _folder(target), self._made)
        self._staged.append((temporary, target))
        return temporary

    @property
    def targets(self) -> list[Path]:
        return [target for _, target in self._staged]

    def commit(self) -> list[Path]:
        """Rename every staged file over its target; return the targets. A signal meanwhile
        is raised once all are renamed (`committed` says which are)."""
        with runtime.signals_deferred():
            for temporary, _ in self._staged:
                os.chmod(temporary, 0o644)
            for temporary, target in self._staged:
                try:
                    os.replace(temporary, target)
                except OSError as exc:
                    done = ", ".join(map(str, self.committed))
                    also = f" (already renamed: {done})" if done else ""
                    raise GpsgError(
                        f"cannot rename into place: {exc.strerror}{also}", target
                    ) from None
                self._made.remove(temporary)
                self.committed.append(target)
        return self.targets

    def discard(self) -> None:
        for path in self._made:
            with contextlib.suppress(OSError):
                path.unlink()
        self._made.clear()


@contextlib.contextmanager
def atomic_outputs() -> Iterator[Outputs]:
    """An `Outputs` committed when the block succeeds, discarded on any exception
    (KeyboardInterrupt and SystemExit included)."""
    outputs = Outputs()
    try:
        yield outputs
        outputs.commit()
    except BaseException:
        outputs.discard()
        raise


@contextlib.contextmanager
def atomic_output(target: Path | str) -> Iterator[Path]:
    """Yield a temporary path beside `target`; rename it over `target` only if the block succeeds.

    On any exception (KeyboardInterrupt and SystemExit included) the temporary
    file is removed and `target` is untouched.
    """
    with atomic_outputs() as outputs:
        yield outputs.stage(target)
