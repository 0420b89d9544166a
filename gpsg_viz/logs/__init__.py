"""Log readers: each format produces the same `Log`, chosen by content unless forced."""

from __future__ import annotations

import inspect
from collections.abc import Callable
from pathlib import Path

from gpsg_viz.errors import LogFormatError
from gpsg_viz.logs import csv_export, gnsslogger, native
from gpsg_viz.logs.model import AccelSamples, Diagnostic, Fixes, Log, parse_axis

Reader = Callable[[Path], Log]
SNIFF_BYTES = 64 * 1024

# name -> (sniff(head bytes) -> bool, reader), in the order detection tries them:
# GnssLogger logs carry NMEA rows, so they are told apart before the native format.
FORMATS: dict[str, tuple[Callable[[bytes], bool], Reader]] = {
    gnsslogger.FORMAT_NAME: (gnsslogger.sniff, gnsslogger.read_gnsslogger),
    native.FORMAT_NAME: (native.sniff, native.read_native),
    csv_export.FORMAT_NAME: (csv_export.sniff, csv_export.read_csv),
}

__all__ = ["FORMATS", "AccelSamples", "Diagnostic", "Fixes", "Log", "parse_axis", "read_log"]


def read_log(
    path: Path | str,
    format: str | None = None,
    progress: Callable[[int, int], None] | None = None,
    options: dict[str, object] | None = None,
) -> Log:
    """Read any supported log; the format is detected from the content unless named.

    `progress(bytes_done, bytes_total)` is passed to readers that report progress
    (the native reader, after every block); others ignore it. `options` are
    reader keywords (`columns`, `speed_unit`, `provider`, ...): each reader takes
    the ones it knows, so one set of options serves whatever format is detected.
    """
    path = Path(path)
    if not path.exists():
        raise LogFormatError("no such file", path)
    if path.is_dir():
        raise LogFormatError("is a directory, not a log file", path)
    if not path.is_file():  # read twice (format sniff, hash) and sized for progress
        raise LogFormatError(
            "is not a regular file (a pipe, socket or device): save the log to a file first",
            path,
        )
    try:
        with path.open("rb") as handle:
            head = handle.read(SNIFF_BYTES)
    except OSError as exc:
        raise LogFormatError(f"cannot read: {exc.strerror}", path) from None
    if not head:
        raise LogFormatError("the file is empty", path)
    if format is not None:
        if format not in FORMATS:
            known = ", ".join(sorted(FORMATS))
            raise LogFormatError(f"unknown format {format!r} (known: {known})", path)
        return _run(FORMATS[format][1], path, progress, options or {})
    for sniff, reader in FORMATS.values():
        if sniff(head):
            return _run(reader, path, progress, options or {})
    known = ", ".join(sorted(FORMATS))
    raise LogFormatError(f"not a log of any known format ({known})", path)


def _run(
    reader: Reader,
    path: Path,
    progress: Callable[[int, int], None] | None,
    options: dict[str, object],
) -> Log:
    accepted = inspect.signature(reader).parameters
    options = options if isinstance(options, dict) else options.keywords_for(reader, path)
    keywords = {k: v for k, v in options.items() if k in accepted and v is not None}
    if progress is not None and "progress" in accepted:
        keywords["progress"] = progress
    return reader(path, **keywords)
