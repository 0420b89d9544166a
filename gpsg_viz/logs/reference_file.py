"""Reader for a reference speed to score the methods against: truth, OBD-II or a plain CSV.

The format is found from the content (the first line that is not blank or `#`):

- the simulator's truth CSV, header `epoch,time_s,true_speed_kmh,gps_speed_kmh[,...]`
  (gpsg_viz/simulate/native_writer.py): `true_speed_kmh` at `time_s`, already on
  the log's timeline (clock "log");
- an OBD-II logger's `;`-separated log without a header: `epoch_ms;010D;speed_kmh`
  rows (PID 010D, vehicle speed in km/h) among rows of other kinds (`epoch_ms;gps;...`,
  other PIDs), which are not speed rows and are passed over silently (clock "epoch_ms");
- a plain CSV (a CAN or OBD export, say) with a header naming a time and a speed column,
  the speed's unit in the header (`time_s,speed_kmh`, `t,speed_mps`, `Speed (MPH)`,
  `speed [knots]`, a column named `km/h`). The time is
  - a number: elapsed seconds under any name that says so (`Seconds`, `elapsed_s`,
    `time (s)`, `t_ms`), or in a `time`/`t`/`timestamp` column whose unit comes from the
    magnitude. Unix seconds or ms give clock "epoch_ms", smaller ones clock "seconds"
    (origin unknown);
  - an ISO 8601 date-time (`2018-04-08 10:31:37.005628`, `...T...Z`, `+02:00`, `+0200`):
    Unix seconds, clock "epoch_ms". One without a zone is taken as UTC, the log's own
    clock (RMC is UTC); a logger's local wall clock is then whole quarter-hours off,
    which align_reference's zone search absorbs.
  Where a column of date-times or Unix times and an elapsed one both exist, the absolute
  one is read: it ties the reference to the log's start time. `ReferenceColumns`
  (`--reference-columns time=...,speed=...,unit=...`) names the columns instead.

Times are seconds on the reference's own clock: for clock "epoch_ms" seconds since
1970 (the source counts ms). A bad row (not a number, a speed below 0 or above
MAX_SPEED_KMH, a time far from the others or going back) is skipped with a Diagnostic;
the rows kept are in time order (the longest run of the rows that is, so one corrupt
time costs one row, not the rest of the file), a row at the time of the one before is
dropped. A file that yields no row, or is of no known format, is a LogFormatError; a
`ReferenceColumns` the file refutes is a RefutedOptionError (a usage error).
"""

from __future__ import annotations

import bisect
import datetime as dt
import itertools
import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gpsg_viz.errors import LogFormatError, UsageError
from gpsg_viz.logs.csv.unit_names import SPEED_UNITS, speed_unit_name
from gpsg_viz.logs.model import Diagnostic
from gpsg_viz.logs.options import RefutedOptionError
from gpsg_viz.logs.text import iter_lines, parse_number
from gpsg_viz.units import KMH_PER_SPEED_UNIT

MAX_SPEED_KMH = 500.0  # no car on a road; a larger speed is corrupt
MAX_FROM_MEDIAN_S = 14 * 86_400.0  # a time further than this from the file's median is corrupt
EPOCH_MIN_S = 1e8  # seconds: a time at least this large is a Unix time (from 1973 on)
OBD_SPEED_PID = "010d"
DETECT_LINES = 20  # lines looked at to tell a headerless OBD log, and a time column's kind
TIME_UNITS_S = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
COLUMNS_OPTION = "--reference-columns"
COLUMN_ROLES = ("time", "speed", "unit")
HEADER_NAMES_SHOWN = 24  # header columns listed in a refusal

_TIME_BASES = (
    "timestamp",
    "unixtime",
    "epochtime",
    "elapsedtime",
    "elapsed",
    "datetime",
    "utctime",
    "gpstime",
    "devicetime",
    "localtime",
    "time",
    "t",
)
# not `gps_speed`: in a file beside a log, that is the speed being scored, not a reference
_SPEED_BASES = ("vehiclespeed", "truespeed", "obdspeed", "refspeed", "velocity", "speed", "v")
_TIME_SUFFIXES = {
    **dict.fromkeys(("s", "sec", "secs", "second", "seconds"), "s"),
    **dict.fromkeys(("ms", "millis", "milliseconds"), "ms"),
    **dict.fromkeys(("us", "micros", "microseconds"), "us"),
    **dict.fromkeys(("ns", "nanos", "nanoseconds"), "ns"),
}
# a time column's bracket naming its zone or form, not a unit: `Time (UTC)`, `time [local]`
_TIME_FORMS = frozenset(("utc", "gmt", "z", "local", "iso", "iso8601", "iso 8601", "datetime"))
_BRACKET_UNIT = re.compile(r"^(.*?)\s*[\(\[]([^\)\]]*)[\)\]]\s*$")
_SEPARATORS = re.compile(r"[\s_\-.]+")
_PID = re.compile(r"[0-9a-f]{4}")
_TAG = re.compile(r"[a-z][a-z0-9_]*")
_DELIMITERS = (",", ";", "\t")
_EPOCH = dt.datetime(1970, 1, 1)
_EPOCH_UTC = _EPOCH.replace(tzinfo=dt.UTC)
_ONE_S = dt.timedelta(seconds=1)


@dataclass(frozen=True)
class ReferenceSpeed:
    """A speed measured independently of the log's GPS, on the reference's own clock."""

    path: str
    kind: str  # "truth", "obd" or "plain"
    time_s: np.ndarray  # seconds, increasing; origin given by `clock`
    speed_kmh: np.ndarray
    clock: str  # "log" (seconds since the log's first fix), "epoch_ms" (Unix), "seconds"
    diagnostics: tuple[Diagnostic, ...] = ()
    time_column: str = ""  # the header's names of the columns read ("" without a header)
    speed_column: str = ""
    # which time column was read and why, where the header offered another; else ""
    time_choice: str = ""


@dataclass(frozen=True)
class ReferenceColumns:
    """Which columns of a plain CSV to read (header names, any case; None: from the header)
    and the speed's unit (m/s, km/h, knots or mph) where the header does not name it."""

    time: str | None = None
    speed: str | None = None
    speed_unit: str | None = None


def parse_reference_columns(text: str) -> ReferenceColumns:
    """`time=Seconds,speed=Speed (MPH)` (roles time, speed, unit) as ReferenceColumns; a
    UsageError naming COLUMNS_OPTION for a value that cannot be right whatever the file."""
    found: dict[str, str] = {}
    for item in text.split(","):
        role, sep, value = item.partition("=")
        role, value = role.strip().lower(), value.strip()
        if not sep or not role or not value:
            raise UsageError(
                f"{COLUMNS_OPTION}: expected ROLE=NAME[,ROLE=NAME...] (roles: "
                f"{', '.join(COLUMN_ROLES)}), got {item.strip()!r}",
                option=COLUMNS_OPTION,
            )
        if role not in COLUMN_ROLES:
            raise UsageError(
                f"{COLUMNS_OPTION}: unknown role {role!r}; roles are {', '.join(COLUMN_ROLES)}",
                option=COLUMNS_OPTION,
            )
        if role in found:
            raise UsageError(f"{COLUMNS_OPTION}: {role!r} is given twice", option=COLUMNS_OPTION)
        found[role] = value
    unit = found.get("unit")
    speed_unit = None if unit is None else speed_unit_name(unit)
    if unit is not None and speed_unit is None:
        raise UsageError(
            f"{COLUMNS_OPTION}: unit {unit!r} is not a speed unit ({', '.join(SPEED_UNITS)})",
            option=COLUMNS_OPTION,
        )
    time, speed = found.get("time"), found.get("speed")
    if time is not None and speed is not None and time.casefold() == speed.casefold():
        raise UsageError(
            f"{COLUMNS_OPTION}: time and speed name the same column ({time!r})",
            option=COLUMNS_OPTION,
        )
    return ReferenceColumns(time, speed, speed_unit)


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
    date_time: bool = False  # ISO 8601 date-times, read as Unix seconds (time_unit "s")
    time_column: str = ""
    speed_column: str = ""
    time_choice: str = ""


def read_reference(path: Path | str, columns: ReferenceColumns | None = None) -> ReferenceSpeed:
    """Read a reference speed file; LogFormatError (one line, with file and line) if unusable.

    `columns` chooses a plain CSV's columns (and the speed's unit) by name; a name the
    header lacks, or an OBD-II log given them, is a RefutedOptionError naming the option.
    """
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
            layout, header_line = _detect(head, path, columns)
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
        time_column=layout.time_column,
        speed_column=layout.speed_column,
        time_choice=layout.time_choice,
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


def _detect(
    head: list[tuple[int, str | None]], path: Path, columns: ReferenceColumns | None
) -> tuple[_Layout, int]:
    """(the layout, the header's line number or 0) from the first meaningful lines."""
    first_line, first = head[0]
    usable = first is not None and "\x00" not in first
    if columns is not None:
        if first is None or not usable:
            why = "is too long" if first is None else "holds NUL bytes"
            raise LogFormatError(
                f"the first line {why}: no header to take {COLUMNS_OPTION} from", path, first_line
            )
        if _obd_fields(first) is not None:
            raise RefutedOptionError(
                f"{COLUMNS_OPTION}: the file is an OBD-II log (epoch_ms;PID;value rows), "
                "which has no header to choose columns from",
                option=COLUMNS_OPTION,
                path=path,
            )
    if first is not None and usable:
        layout = _header_layout(first, head[1:], path, first_line, columns)
        if layout is not None:
            return layout, first_line
    if any(text is not None and _obd_fields(text) is not None for _, text in head):
        return _Layout("obd", ";"), 0
    fields = _split_header(first)[1] if first is not None and usable else []
    found = f"; its fields: {_listing(fields)}" if len(fields) > 1 else ""
    raise LogFormatError(
        "not a reference speed file: the first line is neither a header naming a time and a "
        "speed column (time_s,speed_kmh; Time,Seconds,Speed (MPH)) nor an OBD-II row "
        f"(epoch_ms;010D;speed_kmh){found}",
        path,
        first_line,
    )


def _split_header(text: str) -> tuple[str, list[str]]:
    """(the delimiter, the column names) of a header line; one name without a delimiter."""
    counts = [text.count(d) for d in _DELIMITERS]
    delimiter = _DELIMITERS[counts.index(max(counts))]
    return delimiter, [_field(name) for name in text.split(delimiter)]


def _field(text: str) -> str:
    return text.strip().strip('"').strip()


def _listing(names: list[str]) -> str:
    shown = ", ".join(repr(name) for name in names[:HEADER_NAMES_SHOWN])
    return shown if len(names) <= HEADER_NAMES_SHOWN else f"{shown}, ... ({len(names)} in all)"


def _header_layout(
    text: str,
    sample: list[tuple[int, str | None]],
    path: Path,
    line: int,
    columns: ReferenceColumns | None,
) -> _Layout | None:
    """The layout of a truth or plain CSV whose header is `text` (`sample`: the rows after
    it, which tell a time column's kind); None if it is no header and no columns are named."""
    if columns is None and not any(d in text for d in _DELIMITERS):
        return None
    delimiter, names = _split_header(text)
    keys = [name.lower() for name in names]
    if columns is None and "true_speed_kmh" in keys and "time_s" in keys:
        return _Layout(
            "truth", delimiter, keys.index("time_s"), keys.index("true_speed_kmh"), len(keys), "s"
        )
    chosen = columns or ReferenceColumns()
    time_col = None if chosen.time is None else _named(names, chosen.time, "time", path)
    speed_col = None if chosen.speed is None else _named(names, chosen.speed, "speed", path)
    if speed_col is None:
        speed_col = _find_speed(names, time_col)
    picked = _pick_time(names, sample, delimiter, time_col, speed_col)
    if picked is None or speed_col is None:
        if columns is None:
            return None
        role = "time" if picked is None else "speed"
        raise LogFormatError(
            f"no {role} column found in the header ({_listing(names)}); name it with "
            f"{COLUMNS_OPTION} {role}=NAME",
            path,
            line,
        )
    time_col, time_unit, date_time, choice = picked
    speed_name = names[speed_col]
    unit = _speed_unit(speed_name, chosen.speed_unit, path, line)
    return _Layout(
        "plain",
        delimiter,
        time_col,
        speed_col,
        len(names),
        "s" if date_time else time_unit,
        KMH_PER_SPEED_UNIT[unit],
        date_time,
        names[time_col],
        speed_name,
        choice,
    )


def _named(names: list[str], want: str, role: str, path: Path) -> int:
    """The index of the column named `want` (any case); a RefutedOptionError if none is."""
    wanted = want.strip().casefold()
    for i, name in enumerate(names):
        if name.casefold() == wanted:
            return i
    raise RefutedOptionError(
        f"{COLUMNS_OPTION}: no column {want!r} for the {role} in the header; its columns: "
        f"{_listing(names)}",
        option=COLUMNS_OPTION,
        path=path,
    )


def _find_speed(names: list[str], time_col: int | None) -> int | None:
    """The first speed column naming a known unit, else the first speed column, else None."""
    found = [
        (i, unit)
        for i, name in enumerate(names)
        if i != time_col and (unit := _speed_column(name)) is not None
    ]
    known = [i for i, (speed_unit, _) in found if speed_unit is not None]
    return known[0] if known else (found[0][0] if found else None)


def _speed_unit(name: str, given: str | None, path: Path, line: int) -> str:
    """The unit of the speed column `name`: the header's, or `given`; else a refusal."""
    unit, written = _speed_column(name) or _unit_in_name(name)
    if given is not None:
        if unit is not None and unit != given:
            raise RefutedOptionError(
                f"{COLUMNS_OPTION}: unit={given}, but the speed column {name!r} says {unit}",
                option=COLUMNS_OPTION,
                path=path,
            )
        return given
    if unit is not None:
        return unit
    if written is not None:
        raise LogFormatError(
            f"the speed column {name!r} names the unit {written!r}, not one of "
            f"{', '.join(SPEED_UNITS)} (or give it: {COLUMNS_OPTION} unit=km/h)",
            path,
            line,
        )
    raise LogFormatError(
        f"the speed column {name!r} does not name its unit (e.g. speed_kmh, speed_mps, "
        f"speed(m/s), Speed (MPH), speed_knots; or {COLUMNS_OPTION} unit=km/h)",
        path,
        line,
    )


def _pick_time(
    names: list[str],
    sample: list[tuple[int, str | None]],
    delimiter: str,
    chosen: int | None,
    speed_col: int | None,
) -> tuple[int, str | None, bool, str] | None:
    """(column, unit (None: from the magnitude), holds date-times, why it and not another)
    of the time column: `chosen`, else the first absolute one, else the first whose sample
    rows read, else the first; None if there is none."""
    if chosen is not None:
        unit = _time_unit_in_name(names[chosen])
        return chosen, unit, unit is None and _content(chosen, sample, delimiter, None)[0], ""
    candidates = []  # (not absolute, not readable, column, unit, date-times): best sorts first
    for i, name in enumerate(names):
        unit = _time_column(name)
        if i == speed_col or unit == ():
            continue
        date_time, seconds = _content(i, sample, delimiter, unit)
        absolute = date_time or (seconds is not None and seconds >= EPOCH_MIN_S)
        candidates.append(
            (not absolute, not (date_time or seconds is not None), i, unit, date_time)
        )
    if not candidates:
        return None
    relative, unread, col, unit, date_time = min(candidates)
    others = ", ".join(repr(names[c[2]]) for c in candidates if c[2] != col)
    how = f"({COLUMNS_OPTION} time=NAME reads another)"
    choice = ""
    if not relative and others:
        what = "ISO 8601 date-times, UTC where they name no zone" if date_time else "Unix times"
        choice = (
            f"time from {names[col]!r} ({what}), not {others}: an absolute clock puts the "
            f"reference near the log's start time {how}"
        )
    elif not unread and col != candidates[0][2]:
        choice = (
            f"time from {names[col]!r}, not {names[candidates[0][2]]!r}, whose rows hold "
            f"neither numbers nor ISO 8601 date-times {how}"
        )
    return col, unit, date_time, choice


def _content(
    col: int, sample: list[tuple[int, str | None]], delimiter: str, unit: str | None
) -> tuple[bool, float | None]:
    """(whether the column holds date-times more than numbers, the median number in seconds
    or None) over the sample rows; a column whose name gives a unit holds numbers."""
    numbers: list[float] = []
    dates = 0
    for _, text in sample:
        fields = [] if text is None else text.split(delimiter)
        if col >= len(fields):
            continue
        field = _field(fields[col])
        number = parse_number(field)
        if number is not None:
            numbers.append(abs(number))
        elif unit is None and _unix_s(field) is not None:
            dates += 1
    if dates > len(numbers):
        return True, None
    if not numbers:
        return False, None
    median = float(np.median(numbers))
    return False, median * TIME_UNITS_S[unit or _magnitude_unit(median)]


def _magnitude_unit(value: float) -> str:
    """The unit of a time number of no named unit, from its size (Unix s, ms, us or ns)."""
    return "ns" if value >= 1e17 else "us" if value >= 1e14 else "ms" if value >= 1e11 else "s"


def _unix_s(text: str) -> float | None:
    """Unix seconds of an ISO 8601 date-time (a naive one taken as UTC), else None. A space
    before the zone (`2019-05-24 18:11:23.018 -0500`, as SensorLog writes) is allowed."""
    if len(text) < 10 or not text[:4].isdigit():
        return None
    try:
        moment = dt.datetime.fromisoformat(text)
    except ValueError:
        stem, space, zone = text.rpartition(" ")
        if not (space and stem and zone and zone[0] in "+-Z"):
            return None
        try:
            moment = dt.datetime.fromisoformat(stem + zone)
        except ValueError:
            return None
    try:
        return (moment - (_EPOCH if moment.tzinfo is None else _EPOCH_UTC)) / _ONE_S
    except OverflowError:  # an offset that takes year 1 or 9999 beyond what datetime holds
        return None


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
            if unit is None or unit in _TIME_FORMS:
                return None
            return _TIME_SUFFIXES.get(unit.replace(" ", ""), ())
        if unit is None and key.startswith(base) and key[len(base) :] in _TIME_SUFFIXES:
            return _TIME_SUFFIXES[key[len(base) :]]
    if unit is None and key in _TIME_SUFFIXES:  # named by its unit: `Seconds`, `ms`
        return _TIME_SUFFIXES[key]
    if key == "epoch" and unit in _TIME_SUFFIXES:  # `epoch` alone may count fixes
        return _TIME_SUFFIXES[unit]
    if key.startswith("epoch") and key[5:] in _TIME_SUFFIXES:
        return _TIME_SUFFIXES[key[5:]]
    return ()


def _time_unit_in_name(name: str) -> str | None:
    """The time unit of a column chosen by name: as a time column's, or in brackets, or the
    last word (`Zeit (s)`, `zeit_ms`); None: from the content."""
    unit = _time_column(name)
    if unit != ():
        return unit
    _, bracket = _split_name(name)
    words = [word for word in _SEPARATORS.split(name.strip().lower()) if word]
    last = bracket if bracket is not None else (words[-1] if len(words) > 1 else "")
    return _TIME_SUFFIXES.get(last.replace(" ", ""))


def _speed_column(name: str) -> tuple[str | None, str | None] | None:
    """(the unit a speed column's name gives or None, a unit it writes that is none of
    SPEED_UNITS or None); None if the name is not a speed's."""
    key, unit = _split_name(name)
    if unit is not None:
        if key not in _SPEED_BASES:
            return None
        known = speed_unit_name(unit)
        return known, (None if known else unit)
    for base in _SPEED_BASES:
        if key == base:
            return None, None
        if key.startswith(base) and (known := speed_unit_name(key[len(base) :])):
            return known, None
    if key != "ms" and (known := speed_unit_name(key)):  # named by its unit: `km/h`, `mph`
        return known, None
    return None


def _unit_in_name(name: str) -> tuple[str | None, str | None]:
    """(unit, unknown unit written) of a speed column chosen by name: in brackets, or the
    last word (`Vel (mph)`, `vel_kmh`)."""
    _, bracket = _split_name(name)
    words = [word for word in _SEPARATORS.split(name.strip().lower()) if word]
    written = bracket if bracket is not None else (words[-1] if len(words) > 1 else None)
    if written is None:
        return None, None
    known = speed_unit_name(written)
    return known, (None if known or bracket is None else written)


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
    fields = [_field(field) for field in text.split(layout.delimiter)]
    if len(fields) != layout.n_fields and not (
        len(fields) > layout.n_fields and not "".join(fields[layout.n_fields :])
    ):
        return f"row has {len(fields)} fields, the header {layout.n_fields}"
    return _values(
        fields[layout.time_col], fields[layout.speed_col], layout.kmh_per_unit, layout.date_time
    )


def _values(
    time_text: str, speed_text: str, kmh_per_unit: float, date_time: bool = False
) -> tuple[float, float] | str:
    """(time, speed in km/h) of one row's fields, or why they cannot be used."""
    time = _unix_s(time_text) if date_time else parse_number(time_text)
    if time is None:
        form = "an ISO 8601 date-time" if date_time else "a number"
        return f"time is not {form} ({time_text[:40]!r})"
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
    median = float(np.median(np.abs(values))) if values.size else 0.0
    unit = layout.time_unit or _magnitude_unit(median)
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


__all__ = [
    "COLUMNS_OPTION",
    "MAX_SPEED_KMH",
    "ReferenceColumns",
    "ReferenceSpeed",
    "parse_reference_columns",
    "read_reference",
]
