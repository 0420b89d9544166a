"""The inputs as the commands take them: the log read with a progress bar, skipped lines
noted, its SHA-256 computed beside the read; the `--reference` speed, its skipped rows noted.

The SHA-256 is of the bytes replayed (`read_hashed`): the file's size and times are taken
before the read and after it; the hash covers the size taken before. Where the file changed
meanwhile (a log still being written), the bytes the reader saw are not known, so the log is
read again from a snapshot of its first that-many bytes, copied and hashed in one pass.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import os
import sys
import tempfile
import threading
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

from gpsg_viz import runtime
from gpsg_viz.errors import GpsgError
from gpsg_viz.logs import Log, read_log
from gpsg_viz.logs.options import ReaderOptions

from .output import Session

if TYPE_CHECKING:
    from gpsg_viz.logs.reference_file import ReferenceSpeed

HASH_READ_BYTES = 8 << 20  # read size of the input's hash (see file_sha256)
SKIPPED_SHOWN = 5  # skipped lines listed on stderr; the recording lists them all
REFERENCE_SKIPPED_SHOWN = 3  # skipped reference rows listed on stderr


def file_sha256(path: Path, limit_bytes: int | None = None, copy_to: int | None = None) -> str:
    """The file's SHA-256 (of its first `limit_bytes` only, when given), read in
    HASH_READ_BYTES pieces; with `copy_to` (a file descriptor) each piece is written there too.

    The reads and hashlib run without the GIL, but the thread takes it back
    between pieces, and a main thread busy in Python (importing Rerun, running
    pynmea2) makes it wait up to the switch interval each time: with
    `hashlib.file_digest`'s 256 KB pieces, a day at 125 Hz took 0.75 s to hash
    instead of 0.3 s.
    """
    digest = hashlib.sha256()
    buffer = bytearray(HASH_READ_BYTES)
    view = memoryview(buffer)
    left = limit_bytes
    with path.open("rb", buffering=0) as handle:
        while left is None or left > 0:
            size = handle.readinto(view if left is None or left >= len(buffer) else view[:left])
            if not size:
                break
            digest.update(view[:size])
            if copy_to is not None:
                piece = view[:size]
                while piece:
                    piece = piece[os.write(copy_to, piece) :]
            if left is not None:
                left -= size
    return digest.hexdigest()


def sha256_in_background(path: Path, limit_bytes: int | None = None) -> Callable[[], str]:
    """Start hashing `path` (its first `limit_bytes`, when given) on a thread (hashlib runs
    without the GIL, so it overlaps the read); the returned function waits for the hex
    digest. A daemon thread: an error or an interrupt elsewhere does not wait for it. Only
    a regular file: the reader refuses anything else, and a pipe must not be opened twice.
    A folder (a Sensor Logger export) is hashed file by file when the result is asked for."""
    if path.is_dir():
        from gpsg_viz.logs.sensorlogger import export_sha256

        return lambda: export_sha256(path)
    if not path.is_file():
        return lambda: file_sha256(path, limit_bytes)
    found: dict[str, object] = {}

    def work() -> None:
        try:
            found["hex"] = file_sha256(path, limit_bytes)
        except OSError as exc:
            found["error"] = exc

    thread = threading.Thread(target=work, name="gpsg-sha256", daemon=True)
    thread.start()

    def result() -> str:
        thread.join()
        if "error" in found:
            raise GpsgError(f"cannot read the file: {found['error'].strerror}", path)
        return str(found["hex"])

    return result


@contextlib.contextmanager
def _reading_progress(session: Session, path: Path) -> Iterator[Callable[[int, int], None] | None]:
    """A progress bar on stderr while a log is read; none when quiet or not on a terminal."""
    if session.quiet or not sys.stderr.isatty():
        yield None
        return
    from rich.console import Console
    from rich.progress import BarColumn, DownloadColumn, Progress, TimeRemainingColumn

    with Progress(
        f"reading {path.name}",
        BarColumn(),
        DownloadColumn(),
        TimeRemainingColumn(),
        console=Console(stderr=True),
        transient=True,
    ) as bar:
        task = bar.add_task("read", total=None)

        def advance(done: int, total: int) -> None:
            bar.update(task, completed=done, total=total)

        yield advance


def read(
    session: Session,
    path: Path,
    log_format: str | None,
    options: ReaderOptions,
    shown: Path | None = None,
) -> Log:
    """Read a log and note what was skipped (the first few, with line numbers); the notes name
    `shown` (the log a snapshot was taken of), else `path`."""
    with _reading_progress(session, shown or path) as progress:
        log = read_log(path, log_format, options=options, progress=progress)
    runtime.check_interrupted()  # a Ctrl-C swallowed while reading must not pass as a skip
    path = shown or path
    if log.diagnostics:
        session.note(f"{path}: {len(log.diagnostics)} of {log.lines_read} lines skipped:")
        for diagnostic in log.diagnostics[:SKIPPED_SHOWN]:
            session.note(f"  line {diagnostic.line}: {diagnostic.reason}")
        if len(log.diagnostics) > SKIPPED_SHOWN:
            more = len(log.diagnostics) - SKIPPED_SHOWN
            session.note(f"  ... and {more} more (listed under /diagnostics)")
    return log


class _Stamp(NamedTuple):
    """What changes when a file is written: its identity, size and times."""

    device: int
    inode: int
    size: int
    mtime_ns: int
    ctime_ns: int


def _stamp(path: Path) -> _Stamp | None:
    """The regular file's stamp, or None (no file, or not a regular one: the reader says so)."""
    try:
        found = os.stat(path)
    except OSError:
        return None
    if not path.is_file():
        return None
    return _Stamp(found.st_dev, found.st_ino, found.st_size, found.st_mtime_ns, found.st_ctime_ns)


def read_hashed(
    session: Session,
    path: Path,
    log_format: str | None,
    options: ReaderOptions,
    meanwhile: Callable[[], object] | None = None,
) -> tuple[Log, str]:
    """The log and the SHA-256 of exactly the bytes it was read from (see the module's
    docstring); `meanwhile` runs while the hash starts (an import to overlap with it)."""
    before = _stamp(path)
    pending = sha256_in_background(path, None if before is None else before.size)
    if meanwhile is not None:
        meanwhile()
    noted = len(session.notes)
    log = read(session, path, log_format, options)
    sha256 = pending()
    if before is None or _stamp(path) == before:
        return log, sha256
    del session.notes[noted:]  # the snapshot's read says them again
    with _snapshot(path, before.size) as (copy, sha256, size):
        try:
            log = read(session, copy, log_format, options, shown=path)
        except GpsgError as exc:
            exc.path = str(path) if exc.path == str(copy) else exc.path
            raise
    session.note(
        f"{path}: changed while it was read (still being written?): replayed a copy of its "
        f"first {size} bytes, whose SHA-256 the outputs carry"
    )
    return dataclasses.replace(log, path=str(path)), sha256


@contextlib.contextmanager
def _snapshot(path: Path, limit_bytes: int) -> Iterator[tuple[Path, str, int]]:
    """A private copy of `path`'s first `limit_bytes` (fewer if it shrank), its SHA-256
    taken from the bytes copied, and its size. Unlinked at once where /proc gives a name to
    an open file (gone whatever ends the process), else removed at the end."""
    handle = tempfile.TemporaryFile(prefix="gpsg-viz-snapshot-")  # noqa: SIM115
    with handle:
        try:
            sha256 = file_sha256(path, limit_bytes, copy_to=handle.fileno())
        except OSError as exc:
            raise GpsgError(f"cannot read the file: {exc.strerror}", path) from None
        size = os.fstat(handle.fileno()).st_size
        named = Path(f"/proc/self/fd/{handle.fileno()}")
        if named.is_file():
            yield named, sha256, size
            return
        with tempfile.TemporaryDirectory(prefix="gpsg-viz-snapshot-") as folder:
            copy = Path(folder) / path.name
            handle.seek(0)
            with copy.open("wb") as out:
                while piece := handle.read(HASH_READ_BYTES):
                    out.write(piece)
            yield copy, sha256, size


def read_reference(
    session: Session, path: Path | None, columns: str | None = None
) -> ReferenceSpeed | None:
    """The `--reference` speed (None without one), read by its `--reference-columns` when
    given; which time column was read, where the header offered two, and its skipped rows
    (the first few) noted.

    The commands read it per log after `plan_log`: a refusal of the options comes before
    one of the reference file."""
    if path is None:
        return None
    from gpsg_viz.logs.reference_file import parse_reference_columns
    from gpsg_viz.logs.reference_file import read_reference as read_speed

    reference = read_speed(path, None if columns is None else parse_reference_columns(columns))
    if reference.time_choice:
        session.note(f"{path}: {reference.time_choice}")
    if reference.diagnostics:
        session.note(f"{path}: {len(reference.diagnostics)} reference rows skipped")
        for diagnostic in reference.diagnostics[:REFERENCE_SKIPPED_SHOWN]:
            session.note(f"  line {diagnostic.line}: {diagnostic.reason}")
    return reference
