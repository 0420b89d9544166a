"""Log readers: each format produces the same `Log`, chosen by content unless forced."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import NamedTuple

from gpsg_viz.errors import LogFormatError
from gpsg_viz.logs import gnsslogger, native, sensorlogger
from gpsg_viz.logs.csv import reader as csv_export
from gpsg_viz.logs.model import (
    AccelSamples,
    Attitude,
    Diagnostic,
    Fixes,
    Gyroscope,
    Log,
    parse_axis,
)
from gpsg_viz.logs.options import ReaderOptions, reader_keywords

SNIFF_BYTES = 64 * 1024


class Format(NamedTuple):
    """One input format: how to recognise it, how to read it, which reader options it takes."""

    sniff: Callable[[bytes], bool]  # the file's first SNIFF_BYTES -> is it this format?
    read: Callable[..., Log]  # read(path, **options) -> Log
    options: tuple[str, ...]  # ReaderOptions fields it takes
    progress: bool = False  # read() takes progress(bytes_done, bytes_total)


# in the order detection tries them: GnssLogger logs carry NMEA rows, so they are told
# apart before the native format
FORMATS: dict[str, Format] = {
    gnsslogger.FORMAT_NAME: Format(
        gnsslogger.sniff, gnsslogger.read_gnsslogger, gnsslogger.OPTIONS
    ),
    native.FORMAT_NAME: Format(native.sniff, native.read_native, native.OPTIONS, progress=True),
    csv_export.FORMAT_NAME: Format(csv_export.sniff, csv_export.read_csv, csv_export.OPTIONS),
    # a .zip by its head; a folder that is an export is read without a sniff (read_log)
    sensorlogger.FORMAT_NAME: Format(
        sensorlogger.sniff, sensorlogger.read_sensorlogger, sensorlogger.OPTIONS
    ),
}

__all__ = [
    "FORMATS",
    "AccelSamples",
    "Attitude",
    "Diagnostic",
    "Fixes",
    "Gyroscope",
    "Log",
    "ReaderOptions",
    "parse_axis",
    "read_log",
]


def read_log(
    path: Path | str,
    format: str | None = None,
    *,
    options: ReaderOptions | Mapping[str, object] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> Log:
    """Read any supported log; the format is detected from the content unless named.

    `options` are the reader options (options.py); one the format does not take
    is a UsageError naming it, whatever the format. (A plain dict in the form of
    `ReaderOptions.to_dict()` is still taken, for this release only.)
    `progress(bytes_done, bytes_total)` is called by readers that report progress
    (the native reader, after every block); the others ignore it. A folder is a log
    when it holds a Sensor Logger export.
    """
    if options is None:
        options = ReaderOptions()
    elif not isinstance(options, ReaderOptions):
        options = ReaderOptions.from_dict(options)
    path = Path(path)
    head = b"" if _export_folder(path, format) else _head(path)
    if not head:
        name = sensorlogger.FORMAT_NAME
    elif format is not None:
        if format not in FORMATS:
            known = ", ".join(sorted(FORMATS))
            raise LogFormatError(f"unknown format {format!r} (known: {known})", path)
        name = format
    else:
        found = next((name for name, spec in FORMATS.items() if spec.sniff(head)), None)
        if found is None:
            known = ", ".join(sorted(FORMATS))
            hint = ""
            if sensorlogger.looks_like_one_file(head):
                hint = (
                    ": it is one file of a Sensor Logger export; give the export's folder or .zip"
                )
            raise LogFormatError(f"not a log of any known format ({known}){hint}", path)
        name = found
    spec = FORMATS[name]
    keywords = reader_keywords(options, name, spec.options, path)
    if progress is not None and spec.progress:
        keywords["progress"] = progress
    return spec.read(path, **keywords)


def _export_folder(path: Path, format: str | None) -> bool:
    """Whether `path` is a folder to read as a Sensor Logger export (the format named, or
    none named and the folder holds one)."""
    if format not in (None, sensorlogger.FORMAT_NAME) or not path.is_dir():
        return False
    if format is None and not sensorlogger.is_export(path):
        raise LogFormatError(
            "is a directory, not a log file (nor a Sensor Logger export: no CSV of one in it)",
            path,
        )
    return True


def _head(path: Path) -> bytes:
    """The file's first SNIFF_BYTES, or the LogFormatError of a path that is no log file."""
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
    return head
