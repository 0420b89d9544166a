"""Reader for CSV exports of phone and logger apps: one row per accelerometer sample.

The file is a header row and data rows (`,`, `;` or tab separated; `#` lines
before the header are skipped). Columns are found by their header names,
compared case-insensitively with spaces, `_`, `-`, `.` and a trailing unit in
brackets removed (` AccelX (m/s^2)` -> `accelx`, unit `m/s^2`), or named with
the `columns` option (role -> header name, for any of ROLES).

- time: epoch seconds/ms/us/ns or relative seconds (unit from the header's
  suffix or the name, e.g. `time_ms`, else from the magnitude), ISO-8601, or a
  wall clock like the iPhone's `24-May-2019 18:11:23.018` (WALL_CLOCK_FORMATS).
  Naive wall-clock times are used as written (only differences matter).
- accelerometer: gravity-INCLUDED columns are preferred (`accelX(g)`,
  `accelerometerAccelerationX(G)`, `ax`, `acc_x`, ...): that is what the
  thesis sensor measured; the method removes the constant part itself (its
  bias), and the orientation estimate needs gravity to find "down". The
  gravity-removed columns (`accelUserX`, `linear_acceleration_x`, ...) are the
  phone's own sensor-fusion output, filtered and possibly delayed; they are
  used only when no gravity-included columns exist. Units g or m/s^2 from the
  header suffix, else the `accel_unit` option, else guessed (median |a| above
  3 -> m/s^2, else g; gravity-removed data without a unit is taken as m/s^2).
- GPS: speed (m/s, km/h, knots, mph: suffix or name, else m/s), optional
  course, lat, lon, alt. Exports repeat the last fix on every row until the
  next one (sample-and-hold); a new fix starts on the row where speed, lat,
  lon or alt changes, at that row's time (or on a row with GPS values after
  rows with the GPS cells empty). Course does not start a fix: phones often
  export the compass heading, which changes far more often than the fixes
  (the iPhone's `TrueHeading` is the compass and is not taken as course
  unless named with `columns`). A negative or missing speed is an invalid fix
  (iOS writes -1). The values on the first row were held from before the log
  started: they are dropped as a fix when the next fix follows within half a
  median fix interval (their time is unknown).

A row is used whole or not at all; a bad row is skipped with a Diagnostic
(line number, reason). Rows with the accelerometer cells all empty carry GPS
only, rows with the GPS cells all empty carry a sample only.
"""

from __future__ import annotations

import csv
import datetime as dt
import math
import re
from array import array
from collections.abc import Callable
from pathlib import Path

import numpy as np

from gpsg_viz.errors import ConfigError, LogFormatError
from gpsg_viz.logs.assemble import FixColumns, build_log
from gpsg_viz.logs.model import Diagnostic, Log
from gpsg_viz.logs.options import ROLES, RefutedOptionError
from gpsg_viz.logs.text import (
    MAX_ACCEL,
    check_counts_per_g,
    iter_lines,
    parse_number,
    parse_optional,
)
from gpsg_viz.logs.unit_names import ACCEL_ALIASES, speed_unit_name
from gpsg_viz.units import GRAVITY_MS2, KMH_PER_SPEED_UNIT

FORMAT_NAME = "csv"
OPTIONS = ("columns", "speed_unit", "accel_unit")  # the reader options it takes (options.py)
FIX_ROLES = ("speed", "lat", "lon", "alt")  # a change in any of these starts a new fix
AXES = ("x", "y", "z")

# time-of-day strings, tried in order on the first time value (after numbers and ISO-8601)
WALL_CLOCK_FORMATS = (
    "%d-%b-%Y %H:%M:%S.%f",  # iPhone exports: 24-May-2019 18:11:23.018
    "%d-%b-%Y %H:%M:%S",
    "%Y-%m-%d %H:%M:%S.%f %z",  # SensorLog: 2019-05-24 18:11:23.018 -0500
    "%Y-%m-%d %H:%M:%S %z",
    "%Y/%m/%d %H:%M:%S.%f",
    "%Y/%m/%d %H:%M:%S",
    "%m/%d/%Y %H:%M:%S.%f",  # US order first: 05/24/2019
    "%m/%d/%Y %H:%M:%S",
    "%d/%m/%Y %H:%M:%S.%f",
    "%d/%m/%Y %H:%M:%S",
    "%d.%m.%Y %H:%M:%S.%f",
    "%d.%m.%Y %H:%M:%S",
    "%H:%M:%S.%f",  # time of day only: midnight rollover detected
    "%H:%M:%S",
)
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}


def _words(text: str) -> tuple[str, ...]:
    return tuple(text.split())


# header names (normalized) per role, in order of preference; {a} is the axis x, y or z
_GRAVITY_INCLUDED = _words(
    "accel{a} acc{a} a{a} accelerometer{a} acceleration{a} accelerometeracceleration{a} "
    "accelerometeraccel{a} rawaccel{a} {a}accel {a}acc gf{a}"  # gf: g-force, in g
)
_GRAVITY_REMOVED = _words(
    "acceluser{a} useraccel{a} useracc{a} useracceleration{a} motionuseracceleration{a} "
    "linearacceleration{a} linearaccel{a} linacc{a}"
)


def _names(text: str) -> dict[str, str | None]:
    """'name name:unit ...' -> {name: unit the name itself implies, or None}."""
    out: dict[str, str | None] = {}
    for item in text.split():
        name, _, unit = item.partition(":")
        out[name] = unit or None
    return out


_TIME_NAMES = _names(
    "timestamp time loggingtime datetime date utc utctime localtime gpstime unixtime epoch "
    "epochtime t seconds:s elapsedtime timems:ms timestampms:ms timemillis:ms unixtimems:ms "
    "unixtimemillis:ms utctimemillis:ms epochms:ms millis:ms timeus:us timestampus:us "
    "timens:ns timestampns:ns"
)
_SPEED_NAMES = _names(
    "speed gpsspeed locationspeed groundspeed speedoverground sog speedmps:m/s speedms:m/s "
    "gpsspeedmps:m/s speedkmh:km/h speedkph:km/h gpsspeedkmh:km/h speedmph:mph "
    "speedknots:knots speedkn:knots speedkts:knots"
)
_OTHER_NAMES = {
    "course": _words(
        "course bearing cog courseoverground locationcourse gpscourse gpsbearing track "
        "bearingdeg coursedeg"
    ),
    "lat": _words(
        "lat latitude locationlatitude gpslat gpslatitude latdeg latitudedeg latitudedegrees"
    ),
    "lon": _words(
        "lon long lng longitude locationlongitude gpslon gpslong gpslng gpslongitude londeg "
        "longitudedeg longitudedegrees"
    ),
    "alt": _words("alt altitude locationaltitude gpsalt gpsaltitude altitudem altm elevation"),
}
_TIME_SUFFIX_UNITS = {
    **dict.fromkeys(("s", "sec", "secs", "seconds"), "s"),
    **dict.fromkeys(("ms", "millis", "milliseconds"), "ms"),
    **dict.fromkeys(("us", "µs", "micros", "microseconds"), "us"),
    **dict.fromkeys(("ns", "nanos", "nanoseconds"), "ns"),
}
_SUFFIX_RE = re.compile(r"^(.*?)\s*[\(\[]([^\)\]]*)[\)\]]\s*$")
_SEPARATORS_RE = re.compile(r"[\s_\-.]+")
_TIME_OF_DAY_RE = re.compile(r"(\d{1,2}):(\d{2}):(\d{2})(?:[.,](\d{1,9}))?")
_EPOCH = dt.datetime(1970, 1, 1)
_ONE_US = dt.timedelta(microseconds=1)
_DELIMITERS = (",", ";", "\t")
_US = 1e-6  # text times are parsed to microseconds (exact integers in float64)
_DAY_US = 86_400_000_000.0


def normalize(header: str) -> tuple[str, str | None]:
    """(key, unit) of a header name: ` AccelX (m/s^2)` -> ('accelx', 'm/s^2')."""
    text = header.strip().strip("\ufeff").strip().lower()
    unit = None
    match = _SUFFIX_RE.match(text)
    if match and match.group(1):
        text, unit = match.group(1), match.group(2).strip()
    return _SEPARATORS_RE.sub("", text), unit


def _first_line(head: bytes) -> str | None:
    """The header candidate of a file head: its first line that is not blank or a # comment."""
    text = head.decode("utf-8", errors="replace")
    lines = text.split("\n")
    complete = lines if len(head) < 4096 or text.endswith("\n") else lines[:-1]
    for line in complete[:50]:
        stripped = line.strip().lstrip("\ufeff")
        if stripped and not stripped.startswith("#"):
            return stripped
    return None


def sniff(head: bytes) -> bool:
    """True when the first line (not blank, not `#`) is a CSV header with time and accel columns."""
    line = _first_line(head)
    if line is None or line.startswith("$"):
        return False
    delimiter = _delimiter(line)
    if delimiter is None:
        return False
    try:
        header = next(csv.reader([line], delimiter=delimiter))
    except (csv.Error, StopIteration):
        return False
    keys = [normalize(name)[0] for name in header]
    found = _auto_columns(keys)
    return "time" in found and all(f"a{a}" in found for a in AXES)


def _delimiter(line: str) -> str | None:
    counts = [line.count(d) for d in _DELIMITERS]
    best = max(range(len(_DELIMITERS)), key=lambda i: counts[i])
    return _DELIMITERS[best] if counts[best] else None


def _find(keys: list[str], names) -> int | None:
    for name in names:
        if name in keys:
            return keys.index(name)
    return None


def _auto_columns(keys: list[str]) -> dict[str, int]:
    """Role -> column index, found by name. Gravity-included accelerometer columns first."""
    found: dict[str, int] = {}
    t = _find(keys, _TIME_NAMES)
    if t is not None:
        found["time"] = t
    for templates in (_GRAVITY_INCLUDED, _GRAVITY_REMOVED):
        axes = [_find(keys, [tpl.format(a=a) for tpl in templates]) for a in AXES]
        if all(i is not None for i in axes):
            for a, i in zip(AXES, axes, strict=True):
                found[f"a{a}"] = i  # type: ignore[assignment]
            break
    s = _find(keys, _SPEED_NAMES)
    if s is not None:
        found["speed"] = s
    for role, names in _OTHER_NAMES.items():
        i = _find(keys, names)
        if i is not None:
            found[role] = i
    return found


class _TimeParser:
    """Time fields -> numbers of `scale` seconds; the first value that parses fixes the kind.

    Numbers keep their own unit (scale 1e-3 for ms, ...); text times become
    microseconds since 1970, so that the origin is subtracted exactly later.
    """

    def __init__(self, forced: str | None, unit_hint: str | None):
        self.kind: str | None = None  # "number", "iso" or a strptime format
        self.scale = _US
        self.unit_hint = unit_hint
        self.forced = forced
        self._parse: Callable[[str], float | None] | None = None
        self._day_offset = 0.0
        self._previous: float | None = None
        if forced is not None:
            if forced in TIME_UNITS:
                self.kind, self.scale = "number", TIME_UNITS[forced]
                self._parse = self._number
            elif forced == "iso":
                self.kind, self._parse = "iso", _iso_micros
            else:
                self.kind, self._parse = forced, _strptime_parser(forced)

    def describe(self) -> str:
        if self.kind == "number":
            unit = next(u for u, s in TIME_UNITS.items() if s == self.scale)
            how = "option" if self.forced else ("header" if self.unit_hint else "magnitude")
            return f"number in {unit} (unit from {how})"
        if self.kind == "iso":
            return "ISO-8601"
        return f"wall clock {self.kind}"

    def __call__(self, text: str) -> float | None:
        if self._parse is None and not self._decide(text):
            return None
        value = self._parse(text)  # type: ignore[misc]
        if value is None:
            return None
        if self.kind in ("%H:%M:%S.%f", "%H:%M:%S"):  # no date: count midnights
            value += self._day_offset
            if self._previous is not None and value < self._previous - _DAY_US / 2:
                self._day_offset += _DAY_US
                value += _DAY_US
            self._previous = value
        return value

    def _decide(self, text: str) -> bool:
        try:
            number = float(text)
        except ValueError:
            number = None
        if number is not None:
            if not math.isfinite(number):
                return False
            if self.unit_hint is not None:
                unit = self.unit_hint
            else:
                magnitude = abs(number)
                unit = (
                    "ns"
                    if magnitude >= 1e17
                    else "us"
                    if magnitude >= 1e14
                    else "ms"
                    if magnitude >= 1e11
                    else "s"
                )
            self.kind, self.scale, self._parse = "number", TIME_UNITS[unit], self._number
            return True
        if _iso_micros(text) is not None:
            self.kind, self._parse = "iso", _iso_micros
            return True
        for fmt in WALL_CLOCK_FORMATS:
            try:
                dt.datetime.strptime(text, fmt)
            except ValueError:
                continue
            self.kind, self._parse = fmt, _strptime_parser(fmt)
            return True
        return False

    def _number(self, text: str) -> float | None:
        try:
            value = float(text)
        except ValueError:
            return None
        return value if math.isfinite(value) else None


def _micros(moment: dt.datetime) -> float:
    """Microseconds since 1970 of a datetime; naive ones are taken as UTC (only differences
    matter)."""
    if moment.tzinfo is not None:
        moment = moment.astimezone(dt.UTC).replace(tzinfo=None)
    return float((moment - _EPOCH) // _ONE_US)


def _iso_micros(text: str) -> float | None:
    if len(text) < 8 or not text[:4].isdigit():
        return None
    try:
        return _micros(dt.datetime.fromisoformat(text))
    except (ValueError, OverflowError):
        return None


def _strptime_parser(fmt: str) -> Callable[[str], float | None]:
    """A parser for `fmt`; for `<date> %H:%M:%S[.%f]` the date part is parsed once per day."""
    date_fmt, _, tod_fmt = fmt.rpartition(" ")
    if fmt in ("%H:%M:%S.%f", "%H:%M:%S"):
        date_fmt, tod_fmt = "", fmt
    if tod_fmt not in ("%H:%M:%S.%f", "%H:%M:%S") or "%z" in fmt:

        def generic(text: str) -> float | None:
            try:
                return _micros(dt.datetime.strptime(text, fmt))
            except (ValueError, OverflowError):
                return None

        return generic
    days: dict[str, float | None] = {}

    def fast(text: str) -> float | None:
        date_text, _, tod = text.rpartition(" ")
        if bool(date_text) != bool(date_fmt):
            return None
        match = _TIME_OF_DAY_RE.fullmatch(tod)  # a fraction is optional either way
        if match is None:
            return None
        hours, minutes, seconds = int(match.group(1)), int(match.group(2)), int(match.group(3))
        if hours > 23 or minutes > 59 or seconds > 61:
            return None
        if date_text not in days:
            if len(days) > 4096:
                days.clear()
            try:
                days[date_text] = _micros(dt.datetime.strptime(date_text, date_fmt))
            except (ValueError, OverflowError):
                days[date_text] = None
        day = days[date_text] if date_fmt else 0.0
        if day is None:
            return None
        value = day + ((hours * 60 + minutes) * 60 + seconds) * 1_000_000
        fraction = match.group(4)
        if fraction:
            digits = len(fraction)
            value += (
                int(fraction) * 10 ** (6 - digits)
                if digits <= 6
                else int(fraction) / 10 ** (digits - 6)
            )
        return value

    return fast


def _unit_choice(
    option: str | None, suffix: str | None, implied: str | None, table: dict, what: str
) -> tuple[str | None, str]:
    if option is not None:
        return option, "option"
    if suffix is not None and table.get(suffix.lower().replace(" ", "")):
        return table[suffix.lower().replace(" ", "")], "header"
    if implied is not None:
        return implied, "column name"
    return None, what


def _check_options(
    columns: dict[str, str] | None, speed_unit: str | None, accel_unit: str | None
) -> tuple[dict[str, str], str | None, str | None]:
    columns = dict(columns or {})
    unknown = sorted(set(columns) - set(ROLES))
    if unknown:
        raise ConfigError(f"unknown column role(s) {unknown}; roles are {', '.join(ROLES)}")
    for role, name in columns.items():
        if not isinstance(name, str) or not name.strip():
            raise ConfigError(f"column for {role!r} must be a header name, not {name!r}")
    if speed_unit is not None:
        unit = speed_unit_name(speed_unit)
        if unit is None:
            known = ", ".join(KMH_PER_SPEED_UNIT)
            raise ConfigError(f"speed_unit {speed_unit!r} is not one of {known}")
        speed_unit = unit
    if accel_unit is not None:
        unit = ACCEL_ALIASES.get(accel_unit.strip().lower().replace(" ", ""))
        if unit is None:
            raise ConfigError(f"accel_unit {accel_unit!r} is not 'g' or 'm/s^2'")
        accel_unit = unit
    return columns, speed_unit, accel_unit


def _resolve_columns(
    header: list[str], mapping: dict[str, str], path: Path
) -> tuple[dict[str, int], str]:
    """Role -> column index (mapped names first, others found by name) and the accel kind."""
    keys = [normalize(name)[0] for name in header]
    stripped = [name.strip().strip("\ufeff").strip() for name in header]
    found = _auto_columns(keys)
    kind = "gravity included"
    removed = [t.format(a="x") for t in _GRAVITY_REMOVED]
    if "ax" in found and keys[found["ax"]] in removed:
        kind = "gravity removed"
    mapped_axes = [a for a in AXES if f"a{a}" in mapping]
    if mapped_axes and len(mapped_axes) < 3:  # the other axes by name, one by one
        for a in AXES:
            if a not in mapped_axes:
                found.pop(f"a{a}", None)
                i = _find(keys, [t.format(a=a) for t in _GRAVITY_INCLUDED + _GRAVITY_REMOVED])
                if i is not None:
                    found[f"a{a}"] = i
    for role, name in mapping.items():
        want = name.strip()
        if want in stripped:
            found[role] = stripped.index(want)
        elif normalize(want)[0] in keys:
            found[role] = keys.index(normalize(want)[0])
        else:
            raise RefutedOptionError(
                f"column {name!r} for {role!r} is not in the header ({', '.join(stripped)})",
                option="--columns",
                path=path,
            )
    if any(f"a{a}" in mapping for a in AXES):
        kind = "as mapped"
    missing = [r for r in ("time", "ax", "ay", "az", "speed") if r not in found]
    if missing:
        raise LogFormatError(
            f"no {', '.join(missing)} column found in the header ({', '.join(stripped)}); "
            "name them with the columns option (role -> header name)",
            path,
        )
    return found, kind


def _split(text: str, delimiter: str) -> list[str] | None:
    if '"' not in text:
        return text.split(delimiter)
    try:
        return next(csv.reader([text], delimiter=delimiter))
    except (csv.Error, StopIteration):
        return None


def read_csv(
    path: Path,
    *,
    counts_per_g: float = 64.0,
    columns: dict[str, str] | None = None,
    speed_unit: str | None = None,
    accel_unit: str | None = None,
    time_format: str | None = None,
) -> Log:
    """Read a CSV export into a `Log` (see the module docstring for the rules).

    `columns` maps roles (ROLES) to header names; `speed_unit` is m/s, km/h,
    knots or mph; `accel_unit` g or m/s^2; `time_format` is "s", "ms", "us",
    "ns" (numbers), "iso" or a strptime format. Unset options are taken from
    the header or guessed, and what was used is in the Log's metadata.
    """
    path = Path(path)
    counts_per_g = check_counts_per_g(counts_per_g)
    mapping, speed_unit, accel_unit = _check_options(columns, speed_unit, accel_unit)
    if time_format is not None and not isinstance(time_format, str):
        raise ConfigError(f"time_format must be a string, not {time_format!r}")
    diagnostics: list[Diagnostic] = []
    try:
        handle = path.open("rb")
    except OSError as exc:
        raise LogFormatError(f"cannot read: {exc.strerror}", path) from None
    with handle:
        lines = iter_lines(handle)
        header, header_line, delimiter, line_no = None, 0, ",", 0
        for line_no, raw in lines:
            if raw is None:
                diagnostics.append(Diagnostic(line_no, "line is too long"))
                continue
            text = raw.decode("utf-8", errors="replace").strip().lstrip("\ufeff").strip()
            if not text or text.startswith("#"):
                continue
            delimiter = _delimiter(text)
            if delimiter is None or "\x00" in text or text.startswith("$"):
                raise LogFormatError(
                    "not a CSV export: the first line is not a header of several columns",
                    path,
                    line_no,
                )
            header = _split(text, delimiter)
            if header is None:
                raise LogFormatError("the header row cannot be split (quoting)", path, line_no)
            header_line = line_no
            break
        if header is None:
            if line_no == 0:
                raise LogFormatError("the file is empty", path)
            raise LogFormatError("no header row (only blank or comment lines)", path)
        found, kind = _resolve_columns(header, mapping, path)
        reader = _Rows(header, found, delimiter, speed_unit, time_format, diagnostics)
        for line_no, raw in lines:
            reader.row(line_no, raw)
    return reader.finish(path, header_line, line_no, kind, accel_unit, counts_per_g, mapping)


class _Rows:
    """The data rows of one CSV file, read one at a time."""

    def __init__(
        self,
        header: list[str],
        found: dict[str, int],
        delimiter: str,
        speed_unit: str | None,
        time_format: str | None,
        diagnostics: list[Diagnostic],
    ):
        self.header = [name.strip().strip("\ufeff").strip() for name in header]
        self.found = found
        self.delimiter = delimiter
        self.diagnostics = diagnostics
        self.n_fields = len(header)
        key_units = [normalize(name) for name in header]
        time_key, time_suffix = key_units[found["time"]]
        hint = _TIME_NAMES.get(time_key)
        if time_suffix is not None:
            hint = _TIME_SUFFIX_UNITS.get(time_suffix.lower().replace(" ", ""), hint)
        self.time = _TimeParser(time_format, hint)
        speed_key, speed_suffix = key_units[found["speed"]]
        if speed_unit is not None:
            unit, source = speed_unit, "option"
        elif speed_suffix is not None and speed_unit_name(speed_suffix):
            unit, source = speed_unit_name(speed_suffix), "header"
        elif _SPEED_NAMES.get(speed_key):
            unit, source = _SPEED_NAMES[speed_key], "column name"
        else:
            unit, source = "m/s", "assumed"
        self.speed_unit, self.speed_unit_source = unit, source
        self.speed_factor = KMH_PER_SPEED_UNIT[self.speed_unit]
        self.accel_idx = [found[f"a{a}"] for a in AXES]
        self.accel_suffix = key_units[self.accel_idx[0]][1]
        self.accel_key = key_units[self.accel_idx[0]][0]
        self.fix_idx = [found[r] for r in FIX_ROLES if r in found]
        self.fix_roles = [r for r in FIX_ROLES if r in found]
        self.course_idx = found.get("course")
        self.needed = max(found.values()) + 1
        # gathered
        self.t = array("d")
        self.t_line = array("q")  # line of each sample
        self.acc = array("d")
        self.fixes = FixColumns.empty()
        self.fix_row: list[int] = []  # index of the used row each fix came from
        self.rows_used = 0
        self.data_rows = 0
        self.held: tuple[str, ...] | None = None
        self.blank_since_fix = False

    def row(self, line_no: int, raw: bytes | None) -> None:
        if raw is None:
            self.data_rows += 1
            self.diagnostics.append(Diagnostic(line_no, "line is too long"))
            return
        text = raw.decode("utf-8", errors="replace")
        if not text.strip() or text.lstrip().startswith("#"):
            return
        self.data_rows += 1
        reason = self._row(line_no, text)
        if reason is not None:
            self.diagnostics.append(Diagnostic(line_no, reason))

    def _field(self, fields: list[str], role: str) -> str:
        return fields[self.found[role]].strip()

    def _row(self, line_no: int, text: str) -> str | None:
        """Use one data row; the reason it cannot be used, or None."""
        if "\x00" in text:
            return "NUL bytes in line"
        fields = _split(text, self.delimiter)
        if fields is None:
            return "unparsable CSV quoting"
        if len(fields) != self.n_fields and not (
            len(fields) > self.n_fields and not "".join(fields[self.n_fields :]).strip()
        ):
            n = len(fields)
            return f"row has the wrong number of fields ({n}, the header has {self.n_fields})"
        time_text = self._field(fields, "time")
        if not time_text:
            return "time is empty"
        time = self.time(time_text)
        if time is None:
            kind = self.time.describe() if self.time.kind else "no known time format"
            return f"time is not readable ({time_text!r}; expected {kind})"
        accel_text = [fields[i].strip() for i in self.accel_idx]
        accel: list[float] | None = None
        if any(accel_text):
            accel = []
            for i, value in zip(self.accel_idx, accel_text, strict=True):
                number = parse_number(value)
                if number is None:
                    return f"accelerometer value is not a number ({self.header[i]!r}: {value!r})"
                if abs(number) > MAX_ACCEL:
                    return f"accelerometer value is out of range ({self.header[i]!r}: {value!r})"
                accel.append(number)
        gps_text = tuple(fields[i].strip() for i in self.fix_idx)
        gps: dict[str, float | None] | None = None
        if any(gps_text):
            gps = {}
            for role, i, value in zip(self.fix_roles, self.fix_idx, gps_text, strict=True):
                gps[role], bad = parse_optional(value)
                if bad:
                    return f"{role} is not a number ({self.header[i]!r}: {value!r})"
            course_text = "" if self.course_idx is None else fields[self.course_idx].strip()
            gps["course"], bad = parse_optional(course_text)
            if bad:
                name = self.header[self.course_idx]  # type: ignore[index]
                return f"course is not a number ({name!r}: {course_text!r})"
        if accel is None and gps is None:
            return "no accelerometer or GPS values"
        # the row is good: use it whole
        if accel is not None:
            self.t.append(time)
            self.t_line.append(line_no)
            self.acc.extend(accel)
        if gps is None:
            self.blank_since_fix = True
        else:
            if gps_text != self.held or self.blank_since_fix:
                speed = gps.get("speed")
                self.fixes.add(
                    time,
                    None if speed is None else speed * self.speed_factor,
                    gps["course"],
                    gps.get("lat"),
                    gps.get("lon"),
                    line_no,
                    gps.get("alt"),
                )
                self.fix_row.append(self.rows_used)
            self.held = gps_text
            self.blank_since_fix = False
        self.rows_used += 1
        return None

    def finish(
        self,
        path: Path,
        header_line: int,
        lines_read: int,
        kind: str,
        accel_unit: str | None,
        counts_per_g: float,
        mapping: dict[str, str],
    ) -> Log:
        if self.data_rows == 0:
            raise LogFormatError("no data rows after the header", path, header_line)
        if self.rows_used == 0:
            first = self.diagnostics[0] if self.diagnostics else None
            detail = f" (first: line {first.line}: {first.reason})" if first else ""
            raise LogFormatError(
                f"none of the {self.data_rows} data rows could be used{detail}", path
            )
        metadata: dict[str, str] = {"source": "CSV export"}
        self._drop_leading_hold(metadata)
        acc = np.frombuffer(self.acc, dtype=np.float64).reshape(-1, 3)
        unit, source = _unit_choice(
            accel_unit,
            self.accel_suffix,
            "g" if self.accel_key.startswith("gf") else None,
            ACCEL_ALIASES,
            "guessed",
        )
        if unit is None:
            if kind == "gravity removed" or not acc.shape[0]:
                unit, source = "m/s^2", "assumed"
            else:
                norm = float(np.median(np.linalg.norm(acc, axis=1)))
                unit = "m/s^2" if norm > 3.0 else "g"
                source = f"guessed from median |a| = {norm:.3g}"
        factor = counts_per_g if unit == "g" else counts_per_g / GRAVITY_MS2
        metadata["columns"] = ", ".join(
            f"{role}={self.header[i]!r}" for role, i in sorted(self.found.items(), key=_role_order)
        )
        if mapping:
            metadata["columns_mapped"] = ", ".join(sorted(mapping))
        metadata["accel_columns"] = kind
        metadata["accel_unit"] = f"{unit} ({source})"
        metadata["speed_unit"] = f"{self.speed_unit} ({self.speed_unit_source})"
        metadata["time_column"] = self.time.describe()
        metadata["fix_rule"] = (
            f"new fix where {'/'.join(self.fix_roles)} changes (sample-and-hold collapsed)"
        )
        metadata["rows"] = f"{self.data_rows} data rows, {self.rows_used} used"
        metadata["delimiter"] = repr(self.delimiter)
        if len(self.fixes):
            start = min(self.fixes.time) * self.time.scale
            if self.time.kind != "number" or start > 1e8:  # absolute times
                moment = _EPOCH + dt.timedelta(seconds=start)
                metadata["start_time"] = moment.isoformat(timespec="milliseconds")
        return build_log(
            path=path,
            format_name=FORMAT_NAME,
            fixes=self.fixes,
            sample_time=np.frombuffer(self.t, dtype=np.float64),
            sample_line=np.frombuffer(self.t_line, dtype=np.int64),
            counts=acc * factor,
            diagnostics=self.diagnostics,
            metadata=metadata,
            counts_per_g=counts_per_g,
            lines_read=lines_read,
            time_scale=self.time.scale,
        )

    def _drop_leading_hold(self, metadata: dict[str, str]) -> None:
        """Drop the fix held from before the log if the next follows within half an interval."""
        fixes = self.fixes
        if len(fixes) < 3 or self.fix_row[0] != 0:
            return
        times = np.sort(np.asarray(fixes.time))
        median = float(np.median(np.diff(times))) * self.time.scale
        first_gap = (fixes.time[1] - fixes.time[0]) * self.time.scale
        if 0 <= first_gap < 0.5 * median:
            for column in (
                fixes.time,
                fixes.valid,
                fixes.speed_kmh,
                fixes.course_deg,
                fixes.lat_deg,
                fixes.lon_deg,
                fixes.line,
                fixes.alt_m,
                self.fix_row,
            ):
                del column[0]
            metadata["leading_hold"] = (
                f"GPS values of the first row were held from before the log (next fix "
                f"{first_gap:.3g} s later): not used as a fix"
            )


def _role_order(item: tuple[str, int]) -> int:
    return ROLES.index(item[0])
