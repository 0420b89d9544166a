"""The inputs as the commands take them: the log read with a progress bar, skipped lines
noted, its SHA-256 computed beside the read; the `--reference` speed, its skipped rows noted."""

from __future__ import annotations

import contextlib
import hashlib
import sys
import threading
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING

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


def file_sha256(path: Path) -> str:
    """The file's SHA-256, read in HASH_READ_BYTES pieces.

    The reads and hashlib run without the GIL, but the thread takes it back
    between pieces, and a main thread busy in Python (importing Rerun, running
    pynmea2) makes it wait up to the switch interval each time: with
    `hashlib.file_digest`'s 256 KB pieces, a day at 125 Hz took 0.75 s to hash
    instead of 0.3 s.
    """
    digest = hashlib.sha256()
    buffer = bytearray(HASH_READ_BYTES)
    view = memoryview(buffer)
    with path.open("rb", buffering=0) as handle:
        while size := handle.readinto(buffer):
            digest.update(view[:size])
    return digest.hexdigest()


def sha256_in_background(path: Path) -> Callable[[], str]:
    """Start hashing `path` on a thread (hashlib runs without the GIL, so it overlaps the
    read); the returned function waits for the hex digest. A daemon thread: an error or
    an interrupt elsewhere does not wait for it. Only a regular file: the reader refuses
    anything else, and a pipe must not be opened twice."""
    if not path.is_file():
        return lambda: file_sha256(path)
    found: dict[str, object] = {}

    def work() -> None:
        try:
            found["hex"] = file_sha256(path)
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


def read(session: Session, path: Path, log_format: str | None, options: ReaderOptions) -> Log:
    """Read a log and note what was skipped (the first few, with line numbers)."""
    with _reading_progress(session, path) as progress:
        log = read_log(path, log_format, options=options, progress=progress)
    runtime.check_interrupted()  # a Ctrl-C swallowed while reading must not pass as a skip
    if log.diagnostics:
        session.note(f"{path}: {len(log.diagnostics)} of {log.lines_read} lines skipped:")
        for diagnostic in log.diagnostics[:SKIPPED_SHOWN]:
            session.note(f"  line {diagnostic.line}: {diagnostic.reason}")
        if len(log.diagnostics) > SKIPPED_SHOWN:
            more = len(log.diagnostics) - SKIPPED_SHOWN
            session.note(f"  ... and {more} more (listed under /diagnostics)")
    return log


def read_reference(session: Session, path: Path | None) -> ReferenceSpeed | None:
    """The `--reference` speed (None without one), its skipped rows noted (the first few).

    The commands read it per log after `plan_log`: a refusal of the options comes before
    one of the reference file."""
    if path is None:
        return None
    from gpsg_viz.logs.reference_file import read_reference as read_speed

    reference = read_speed(path)
    if reference.diagnostics:
        session.note(f"{path}: {len(reference.diagnostics)} reference rows skipped")
        for diagnostic in reference.diagnostics[:REFERENCE_SKIPPED_SHOWN]:
            session.note(f"  line {diagnostic.line}: {diagnostic.reason}")
    return reference
