"""Reader for a reference speed to score the methods against: truth, OBD-II or a plain CSV.

The format is found from the content (the first line that is not blank or `#`):

- the simulator's truth CSV, header `epoch,time_s,true_speed_kmh,gps_speed_kmh[,...]`
  (gpsg_viz/simulate/native_writer.py): `true_speed_kmh` at `time_s`, already on
  the log's timeline (clock "log");
- an OBD-II logger's `;`-separated log without a header: `epoch_ms;010D;speed_kmh`
  rows (PID 010D, vehicle speed in km/h) among rows of other kinds (`epoch_ms;gps;...`,
  other PIDs), which are not speed rows and are passed over silently (clock "epoch_ms");
- a plain CSV with a header naming a time and a speed column, the speed's unit in the
  header (`time_s,speed_kmh`, `t,speed_mps`, `time,speed(m/s)`, `time,speed [knots]`).
  A time in Unix seconds or ms (the unit from the header, else from the magnitude)
  gives clock "epoch_ms", anything smaller clock "seconds" (origin unknown).

Times are seconds on the reference's own clock: for clock "epoch_ms" seconds since
1970 (the source counts ms). A bad row (not a number, a speed below 0 or above
MAX_SPEED_KMH, a time far from the others or going back) is skipped with a Diagnostic;
the rows kept are in time order (the longest run of the rows that is, so one corrupt
time costs one row, not the rest of the file), a row at the time of the one before is
dropped. A file that yields no row, or is of no known format, is a LogFormatError.
"""

from __future__ import annotations

import bisect
import itertools
import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gpsg_viz.errors import LogFormatError
from gpsg_viz.logs.csv.unit_names import speed_unit_name
from gpsg_viz.logs.model import Diagnostic
from gpsg_viz.logs.text import iter_lines, parse_number
from gpsg_viz.units import KMH_PER_SPEED_UNIT

MAX_SPEED_KMH = 500.0  # no car on a road; a larger speed is corrupt
MAX_FROM_MEDIAN_S = 14 * 86_400.0  # a time further than this from the file's median is corrupt
EPOCH_MIN_S = 1e8  # seconds: a time at least this large is a Unix time (from 1973 on)
OBD_SPEED_PID = "010d"
DETECT_LINES = 20  # lines looked at to tell a headerless OBD log
TIME_UNITS_S = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}

_TIME_BASES = ("timestamp", "unixtime", "epochtime", "elapsedtime", "elapsed", "time", "t")
# not `gps_speed`: in a file beside a log, that is the speed being scored, not a reference
_SPEED_BASES = ("vehiclespeed", "truespeed", "obdspeed", "refspeed", "velocity", "speed", "v")
_TIME_SUFFIXES = {
    **dict.fromkeys(("s", "sec", "secs", "seconds"), "s"),
    **dict.fromkeys(("ms", "millis", "milliseconds"), "ms"),
    **dict.fromkeys(("us", "micros"), "us"),
    **dict.fromkeys(("ns", "nanos"), "ns"),
}
_BRACKET_UNIT = re.compile(r"^(.*?)\s*[\(\[]([^\)\]]*)[\)\]]\s*$")
_SEPARATORS = re.compile(r"[\s_\-.]+")
_PID = re.compile(r"[0-9a-f]{4}")
_TAG = re.compile(r"[a-z][a-z0-9_]*")
_DELIMITERS = (",", ";", "\t")


@dataclass(frozen=True)
class ReferenceSpeed:
    """A speed measured independently of the log's GPS, on the reference's own clock."""

    path: str
    kind: str  # "truth", "obd" or "plain"
    time_s: np.ndarray  # seconds, increasing; origin given by `clock`
    speed_kmh: np.ndarray
    clock: str  # "log" (seconds since the log's first fix), "epoch_ms" (Unix), "seconds"
    diagnostics: tuple[Diagnostic, ...] = ()


@dataclass(frozen=True)
class _Layout:
    """How to read the data rows of one file."""

    kind: str
    delimiter: str
    time_col: int = 0
    speed_col: int = 2
    n_fields: int = 3
    time_unit: str | None = "ms"  # None: from the magnitude
    kmh_per_unit: float = 1.0


def read_reference(path: Path | str) -> ReferenceSpeed:
    """Read a reference speed file; LogFormatError (one line, with file and line) if unusable."""
    path = Path(path)
    if not path.exists():
        raise LogFormatError("no such file", path)
    if path.is_dir():
        raise LogFormatError("is a directory, not a reference speed file", path)
    if not path.is_file():
        raise LogFormatError("is not a regular file (a pipe, socket or device)", path)
    try:
        handle = path.open("rb")
    except OSError as exc:
        raise LogFormatError(f"cannot read: {exc.strerror}", path) from None
    diagnostics: list[Diagnostic] = []
    with handle:
        try:
            lines = iter_lines(handle)
            head = list(itertools.islice(_meaningful(lines), DETECT_LINES))
            if not head:
                raise LogFormatError("the file is empty", path)
            layout, header_line = _detect(head, path)
            rows = itertools.chain(head, _meaningful(lines))
            if header_line:
                rows = (row for row in rows if row[0] != header_line)
            line, time, speed = _read_rows(rows, layout, diagnostics)
        except OSError as exc:
            raise LogFormatError(f"cannot read: {exc.strerror}", path) from None
    time_s, clock = _to_seconds(time, layout, layout.kind)
    keep = _keep(line, time_s, clock, diagnostics)
    if not keep.size:
        first = min(diagnostics, key=lambda d: d.line, default=None)
        detail = f" (first: line {first.line}: {first.reason})" if first else ""
        raise LogFormatError(
            f"no usable {_WHAT[layout.kind]} row{detail}",
            path,
            first.line if first else (header_line or None),
        )
    diagnostics.sort(key=lambda d: d.line)
    return ReferenceSpeed(
        path=str(path),
        kind=layout.kind,
        time_s=time_s[keep],
        speed_kmh=np.asarray(speed, dtype=np.float64)[keep],
        clock=clock,
        diagnostics=tuple(diagnostics),
    )


_WHAT = {"truth": "truth", "obd": "OBD-II speed (010D)", "plain": "time,speed"}


def _meaningful(lines: Iterator[tuple[int, bytes | None]]) -> Iterator[tuple[int, str | None]]:
    """(line number, text) of lines that are not blank or `#`; text None: a line too long."""
    for line_no, raw in lines:
        if raw is None:
            yield line_no, None
            continue
        text = raw.decode("utf-8", errors="replace").strip().lstrip("\ufeff").strip()
        if text and not text.startswith("#"):
            yield line_no, text


def _detect(head: list[tuple[int, str | None]], path: Path) -> tuple[_Layout, int]:
    """(the layout, the header's line number or 0) from the first meaningful lines."""
    first_line, first = head[0]
    if first is not None and "\x00" not in first:
        layout = _header_layout(first, path, first_line)
        if layout is not None:
            return layout, first_line
    if any(text is not None and _obd_fields(text) is not None for _, text in head):
        return _Layout("obd", ";"), 0
    raise LogFormatError(
        "not a reference speed file: the first line is neither a header naming a time and a "
        "speed column (time_s,speed_kmh) nor an OBD-II row (epoch_ms;010D;speed_kmh)",
        path,
        first_line,
    )


def _header_layout(text: str, path: Path, line: int) -> _Layout | None:
    """The layout of a truth or plain CSV whose header is `text`; None if it is no header."""
    counts = [text.count(d) for d in _DELIMITERS]
    if not max(counts):
        return None
    delimiter = _DELIMITERS[counts.index(max(counts))]
    names = [name.strip().strip('"').strip() for name in text.split(delimiter)]
    keys = [name.lower() for name in names]
    if "true_speed_kmh" in keys and "time_s" in keys:
        return _Layout(
            "truth", delimiter, keys.index("time_s"), keys.index("true_speed_kmh"), len(keys), "s"
        )
    time = [(i, unit) for i, name in enumerate(names) if (unit := _time_column(name)) != ()]
    speed = [(i, unit) for i, name in enumerate(names) if (unit := _speed_column(name)) != ()]
    if not time or not speed:
        return None
    (time_col, time_unit), (speed_col, speed_unit) = time[0], speed[0]
    if speed_unit is None:
        raise LogFormatError(
            f"the speed column {names[speed_col]!r} does not name its unit "
            f"(e.g. speed_kmh, speed_mps, speed(m/s), speed_knots, speed_mph)",
            path,
            line,
        )
    return _Layout(
        "plain",
        delimiter,
        time_col,
        speed_col,
        len(names),
        time_unit,
        KMH_PER_SPEED_UNIT[speed_unit],
    )


def _split_name(name: str) -> tuple[str, str | None]:
    """(key, unit in brackets or None): ` Speed (m/s)` -> ('speed', 'm/s')."""
    text = name.strip().lower()
    unit = None
    match = _BRACKET_UNIT.match(text)
    if match and match.group(1):
        text, unit = match.group(1), match.group(2).strip()
    return _SEPARATORS.sub("", text), unit


def _time_column(name: str) -> str | tuple[()] | None:
    """The time unit a column name gives ('s', 'ms', ..., None: unknown); () if not a time."""
    key, unit = _split_name(name)
    for base in _TIME_BASES:
        if key == base:
            return None if unit is None else _TIME_SUFFIXES.get(unit.replace(" ", ""), ())
        if unit is None and key.startswith(base) and key[len(base) :] in _TIME_SUFFIXES:
            return _TIME_SUFFIXES[key[len(base) :]]
    if key == "epoch" and unit in _TIME_SUFFIXES:  # `epoch` alone may count fixes
        return _TIME_SUFFIXES[unit]
    if key.startswith("epoch") and key[5:] in _TIME_SUFFIXES:
        return _TIME_SUFFIXES[key[5:]]
    return ()


def _speed_column(name: str) -> str | tuple[()] | None:
    """The speed unit a column name gives ('m/s', 'km/h', ..., None: none); () if not a speed."""
    key, unit = _split_name(name)
    for base in _SPEED_BASES:
        if key == base:
            return None if unit is None else (speed_unit_name(unit) or ())
        if unit is None and key.startswith(base) and speed_unit_name(key[len(base) :]):
            return speed_unit_name(key[len(base) :])
    return ()


def _obd_fields(text: str) -> tuple[str, str, str] | None:
    """(time, tag, value) of an OBD-II logger row `epoch_ms;tag;value`, else None."""
    fields = text.split(";")
    if len(fields) < 3 or parse_number(fields[0]) is None:
        return None
    tag = fields[1].strip().lower()
    if not (_PID.fullmatch(tag) or _TAG.fullmatch(tag)):
        return None
    return fields[0].strip(), tag, ";".join(fields[2:]).strip()


def _read_rows(
    rows: Iterator[tuple[int, str | None]], layout: _Layout, diagnostics: list[Diagnostic]
) -> tuple[list[int], list[float], list[float]]:
    """(line, time in the file's unit, speed in km/h) of every data row that reads."""
    lines: list[int] = []
    times: list[float] = []
    speeds: list[float] = []
    for line_no, text in rows:
        if text is None:
            diagnostics.append(Diagnostic(line_no, "line is too long"))
            continue
        parsed = _obd_row(text) if layout.kind == "obd" else _csv_row(text, layout)
        if parsed is None:
            continue
        if isinstance(parsed, str):
            diagnostics.append(Diagnostic(line_no, parsed))
            continue
        lines.append(line_no)
        times.append(parsed[0])
        speeds.append(parsed[1])
    return lines, times, speeds


def _obd_row(text: str) -> tuple[float, float] | str | None:
    """(epoch ms, km/h) of a speed row; None for a row of another kind; else why it is bad."""
    fields = _obd_fields(text)
    if fields is None:
        return "not an OBD-II row (epoch_ms;PID;value)"
    time_text, tag, value = fields
    if tag != OBD_SPEED_PID:
        return None
    return _values(time_text, value, 1.0)


def _csv_row(text: str, layout: _Layout) -> tuple[float, float] | str:
    fields = [field.strip().strip('"').strip() for field in text.split(layout.delimiter)]
    if len(fields) != layout.n_fields and not (
        len(fields) > layout.n_fields and not "".join(fields[layout.n_fields :])
    ):
        return f"row has {len(fields)} fields, the header {layout.n_fields}"
    return _values(fields[layout.time_col], fields[layout.speed_col], layout.kmh_per_unit)


def _values(time_text: str, speed_text: str, kmh_per_unit: float) -> tuple[float, float] | str:
    """(time, speed in km/h) of one row's fields, or why they cannot be used."""
    time = parse_number(time_text)
    if time is None:
        return f"time is not a number ({time_text[:40]!r})"
    speed = parse_number(speed_text)
    if speed is None:
        return f"speed is not a number ({speed_text[:40]!r})"
    speed_kmh = speed * kmh_per_unit
    if speed_kmh < 0:
        return f"speed is negative ({speed_text})"
    if speed_kmh > MAX_SPEED_KMH:
        return f"speed is above {MAX_SPEED_KMH:.0f} km/h ({speed_text[:40]})"
    return time, speed_kmh


def _to_seconds(time: list[float], layout: _Layout, kind: str) -> tuple[np.ndarray, str]:
    """Times in seconds and the clock they are on (Unix seconds say so by their magnitude)."""
    values = np.asarray(time, dtype=np.float64)
    if kind == "truth":
        return values, "log"
    if kind == "obd":
        return values * TIME_UNITS_S["ms"], "epoch_ms"
    unit = layout.time_unit
    median = float(np.median(np.abs(values))) if values.size else 0.0
    if unit is None:
        unit = (
            "ns" if median >= 1e17 else "us" if median >= 1e14 else "ms" if median >= 1e11 else "s"
        )
    seconds = values * TIME_UNITS_S[unit]
    return seconds, ("epoch_ms" if median * TIME_UNITS_S[unit] >= EPOCH_MIN_S else "seconds")


def _keep(
    line: list[int], time_s: np.ndarray, clock: str, diagnostics: list[Diagnostic]
) -> np.ndarray:
    """Indices of the rows kept, in time order; the others are reported."""
    if not time_s.size:
        return np.zeros(0, dtype=np.int64)
    median = float(np.median(time_s))
    far = np.abs(time_s - median) > MAX_FROM_MEDIAN_S
    if clock == "epoch_ms":
        far |= time_s < EPOCH_MIN_S
    for i in np.flatnonzero(far):
        diagnostics.append(Diagnostic(line[i], "time is far from the file's other times"))
    near = np.flatnonzero(~far)
    ordered = near[_longest_ordered(time_s[near].tolist())]
    dropped = np.setdiff1d(near, ordered, assume_unique=True)
    for i in dropped:
        diagnostics.append(Diagnostic(line[i], "time goes back (out of order with its rows)"))
    repeat = np.flatnonzero(np.diff(time_s[ordered]) == 0) + 1
    for k in repeat:
        diagnostics.append(
            Diagnostic(line[ordered[k]], f"same time as line {line[ordered[k - 1]]}: dropped")
        )
    return np.delete(ordered, repeat)


def _longest_ordered(times: list[float]) -> np.ndarray:
    """Indices of a longest non-decreasing subsequence (so one bad time costs one row)."""
    n = len(times)
    if all(a <= b for a, b in itertools.pairwise(times)):
        return np.arange(n)
    tail_values: list[float] = []  # smallest last time of an ordered run of each length
    tail_index: list[int] = []
    previous = [-1] * n
    for i, t in enumerate(times):
        k = bisect.bisect_right(tail_values, t)
        if k:
            previous[i] = tail_index[k - 1]
        if k == len(tail_values):
            tail_values.append(t)
            tail_index.append(i)
        else:
            tail_values[k], tail_index[k] = t, i
    out = []
    i = tail_index[-1]
    while i >= 0:
        out.append(i)
        i = previous[i]
    return np.array(out[::-1], dtype=np.int64)


__all__ = ["MAX_SPEED_KMH", "ReferenceSpeed", "read_reference"]
