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
- barometer, where the export has one: a relative altitude (`RelativeAltitude
  (meters)`, `baro_alt_m`: role rel_alt) is preferred to a pressure
  (`Pressure(kilopascals)`, `pressure_hpa`: role pressure) unless only the
  pressure is named with `columns`. The held value is read on every used row;
  barometer.py collapses the repeats and converts. A barometer cell that is no
  number costs only that value (a Diagnostic), not the row.
- gyroscope and attitude, where the export has them: a rate about each axis
  (`motionRotationRateX(rad/s)`, the phone's bias estimate taken off, before
  `gyroX(rad/s)`, `gyroRotationX(rad/s)`; or the columns named with `columns`
  roles gx, gy, gz, all three or none; rad/s unless the x column's suffix says
  deg/s) read on every used row with the cells filled, and
  the attitude's yaw, pitch and roll (`motionYaw(rad)`..., `Yaw(rads)`...) in Core
  Motion's convention, the iOS apps' that write them (model.Attitude). A cell that
  is no number, or a rate beyond MAX_GYRO_RAD_S, costs that reading only (a
  Diagnostic), as the barometer's.

A row is used whole or not at all; a bad row is skipped with a Diagnostic
(line number, reason). Rows with the accelerometer cells all empty carry GPS
only, rows with the GPS cells all empty carry a sample only.

Which column is which: csv_columns.py; what a time field says: csv_time.py;
here, the rows read and the units chosen.
"""

from __future__ import annotations

import csv
import datetime as dt
from array import array
from pathlib import Path

import numpy as np

from gpsg_viz.errors import ConfigError, LogFormatError
from gpsg_viz.logs.assemble import FixColumns, VectorReadings, build_log
from gpsg_viz.logs.barometer import PRESSURE, RELATIVE_ALTITUDE, BaroReadings
from gpsg_viz.logs.csv.clock import EPOCH, TimeParser
from gpsg_viz.logs.csv.columns import (
    AXES,
    attitude_columns,
    auto_columns,
    baro_unit_of_name,
    gyro_columns,
    normalize,
    resolve_columns,
    role_order,
    speed_unit_of_name,
    time_unit_hint,
)
from gpsg_viz.logs.csv.unit_names import (
    ACCEL_ALIASES,
    ANGLE_ALIASES,
    RATE_ALIASES,
    factor_to_radians,
    height_unit_name,
    pressure_unit_name,
    speed_unit_name,
)
from gpsg_viz.logs.model import (
    MAX_ANGLE_RAD,
    MAX_GYRO_RAD_S,
    Diagnostic,
    Log,
    quaternion_of_yaw_pitch_roll,
)
from gpsg_viz.logs.options import GYRO_ROLES, ROLES, partial_gyro_roles
from gpsg_viz.logs.text import (
    MAX_ACCEL,
    MAX_ACCEL_G,
    check_counts_per_g,
    iter_lines,
    parse_number,
    parse_optional,
)
from gpsg_viz.logs.timeline import far_from_main
from gpsg_viz.units import GRAVITY_MS2, KMH_PER_SPEED_UNIT, M_PER_FT

FORMAT_NAME = "csv"
OPTIONS = ("columns", "speed_unit", "accel_unit")  # the reader options it takes (options.py)
FIX_ROLES = ("speed", "lat", "lon", "alt")  # a change in any of these starts a new fix
_DELIMITERS = (",", ";", "\t")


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
    found = auto_columns(keys)
    return "time" in found and all(f"a{a}" in found for a in AXES)


def _delimiter(line: str) -> str | None:
    counts = [line.count(d) for d in _DELIMITERS]
    best = max(range(len(_DELIMITERS)), key=lambda i: counts[i])
    return _DELIMITERS[best] if counts[best] else None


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
    partial = partial_gyro_roles(columns)
    if partial:
        raise ConfigError(f"columns: {partial}")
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
        found, kind = resolve_columns(header, mapping, path)
        reader = _Rows(header, found, delimiter, speed_unit, time_format, diagnostics)
        reader.baro, reader.baro_idx = _barometer(header, found, mapping)
        reader.gyro = _Vector.of(header, _gyro_index(header, found), "gyroscope")
        reader.attitude = _Vector.of(header, attitude_columns(keys_of(header)), "attitude")
        for line_no, raw in lines:
            reader.row(line_no, raw)
    return reader.finish(path, header_line, line_no, kind, accel_unit, counts_per_g, mapping)


def _barometer(
    header: list[str], found: dict[str, int], mapping: dict[str, str]
) -> tuple[BaroReadings | None, int]:
    """The barometer column to read (relative altitude first), its unit and index; or None."""
    role = "rel_alt" if "rel_alt" in found else "pressure" if "pressure" in found else None
    if role == "rel_alt" and "pressure" in mapping and "rel_alt" not in mapping:
        role = "pressure"
    if role is None:
        return None, -1
    name = header[found[role]].strip().strip("\ufeff").strip()
    key, suffix = normalize(header[found[role]])
    implied = baro_unit_of_name(role, key)
    if role == "pressure":
        unit, how = (pressure_unit_name(suffix), "header") if suffix else (None, "")
        if unit is None and implied is not None:
            unit, how = implied, "column name"
        return BaroReadings(PRESSURE, name, unit=unit, how=how), found[role]
    unit, how = (height_unit_name(suffix), "header") if suffix else (None, "")
    if unit is None:
        unit, how = (implied, "column name") if implied else ("m", "assumed")
    factor = M_PER_FT if unit == "ft" else 1.0
    readings = BaroReadings(RELATIVE_ALTITUDE, name, unit=unit, factor=factor, how=how)
    return readings, found[role]


def _gyro_index(header: list[str], found: dict[str, int]) -> list[int] | None:
    """The gyroscope's x, y, z columns: those named gx, gy, gz with `columns` (only named
    ones are in `found`, all three: _check_options), else found by name."""
    if all(role in found for role in GYRO_ROLES):
        return [found[role] for role in GYRO_ROLES]
    return gyro_columns(keys_of(header))


def keys_of(header: list[str]) -> list[str]:
    return [normalize(name)[0] for name in header]


class _Vector:
    """Three columns read together on every row that has them: the gyroscope's x, y, z
    rates or the attitude's yaw, pitch, roll, in rad/s or rad (`factor` from the unit)."""

    def __init__(self, header: list[str], index: list[int], what: str):
        self.index = index
        self.names = [header[i].strip().strip("\ufeff").strip() for i in index]
        self.what = what
        table, self.limit = (
            (RATE_ALIASES, MAX_GYRO_RAD_S)
            if what == "gyroscope"
            else (ANGLE_ALIASES, MAX_ANGLE_RAD)
        )
        self.factor, self.how = factor_to_radians(normalize(header[index[0]])[1], table)
        self.readings = VectorReadings(", ".join(repr(n) for n in self.names), what)

    @classmethod
    def of(cls, header: list[str], index: list[int] | None, what: str) -> _Vector | None:
        return None if index is None else cls(header, index, what)

    def take(self, fields: list[str], time: float, line: int) -> str | None:
        """Read the row's three cells, if it has them; the reason when they cannot be used."""
        texts = [fields[i].strip() for i in self.index]
        if not any(texts):
            return None
        values = []
        for name, text in zip(self.names, texts, strict=True):
            value, bad = parse_optional(text)
            if bad or value is None:
                kind = "not a number" if bad else "missing"
                return f"{self.what} value is {kind} ({name!r}: {text!r}): not used"
            if not abs(value * self.factor) <= self.limit:
                return f"{self.what} value is out of range ({name!r}: {text!r}): not used"
            values.append(value * self.factor)
        self.readings.add(time, values, line)
        return None

    def described(self) -> str:
        unit = "rad/s" if self.what == "gyroscope" else "rad"
        return f"{', '.join(repr(n) for n in self.names)} ({unit}: {self.how})"

    def placed(self) -> VectorReadings:
        """The readings for build_log: the attitude's angles turned into quaternions."""
        if self.what == "gyroscope":
            return self.readings
        angles = np.frombuffer(self.readings.values, dtype=np.float64).reshape(-1, 3)
        quaternion = quaternion_of_yaw_pitch_roll(angles[:, 0], angles[:, 1], angles[:, 2])
        out = VectorReadings(
            f"{self.readings.source}, as yaw, pitch, roll (Core Motion's order)", "attitude", 4
        )
        out.time, out.line = self.readings.time, self.readings.line
        out.values.frombytes(np.ascontiguousarray(quaternion).tobytes())
        return out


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
        self.time = TimeParser(time_format, time_unit_hint(*key_units[found["time"]]))
        speed_key, speed_suffix = key_units[found["speed"]]
        if speed_unit is not None:
            unit, source = speed_unit, "option"
        elif speed_suffix is not None and speed_unit_name(speed_suffix):
            unit, source = speed_unit_name(speed_suffix), "header"
        elif speed_unit_of_name(speed_key):
            unit, source = speed_unit_of_name(speed_key), "column name"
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
        self.baro: BaroReadings | None = None  # set by read_csv (_barometer)
        self.baro_idx = -1
        self.gyro: _Vector | None = None  # set by read_csv, as the barometer
        self.attitude: _Vector | None = None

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
        """Use one data row; the reason it cannot be used (or of its bad barometer value)."""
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
        reason = None if self.baro is None else self._baro(self.baro, fields, time, line_no)
        for vector in (self.gyro, self.attitude):
            if vector is not None:
                bad = vector.take(fields, time, line_no)
                reason = reason or bad
        return reason

    def _baro(self, baro: BaroReadings, fields: list[str], time: float, line: int) -> str | None:
        """Take the row's barometer value, if it has one; the reason when it is no number."""
        text = fields[self.baro_idx].strip()
        value, bad = parse_optional(text)
        if bad:
            name = self.header[self.baro_idx]
            return f"{baro.source} is not a number ({name!r}: {text!r}): not used"
        if value is not None:
            baro.add(time, value, line)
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
        kept = np.ones(acc.shape[0], dtype=bool)  # the samples kept (`_within_g`)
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
        if unit == "g":
            acc, kept = self._within_g(acc)
        metadata["columns"] = ", ".join(
            f"{role}={self.header[i]!r}" for role, i in sorted(self.found.items(), key=role_order)
        )
        if mapping:
            metadata["columns_mapped"] = ", ".join(sorted(mapping))
        for vector in (self.gyro, self.attitude):
            if vector is not None:
                metadata[f"{vector.what}_columns"] = vector.described()
        metadata["accel_columns"] = kind
        metadata["accel_unit"] = f"{unit} ({source})"
        metadata["speed_unit"] = f"{self.speed_unit} ({self.speed_unit_source})"
        metadata["time_column"] = self.time.describe()
        metadata["fix_rule"] = (
            f"new fix where {'/'.join(self.fix_roles)} changes (sample-and-hold collapsed)"
        )
        metadata["rows"] = f"{self.data_rows} data rows, {self.rows_used} used"
        metadata["delimiter"] = repr(self.delimiter)
        fix_time = np.asarray(self.fixes.time, dtype=np.float64)
        fix_time = fix_time[far_from_main(fix_time, self.time.scale) == 0]  # no time years off
        if fix_time.size:
            start = float(fix_time.min()) * self.time.scale
            if self.time.kind != "number" or start > 1e8:  # absolute times
                try:
                    moment = EPOCH + dt.timedelta(seconds=start)
                except OverflowError:  # beyond the years datetime can hold
                    moment = None
                if moment is not None:
                    metadata["start_time"] = moment.isoformat(timespec="milliseconds")
        return build_log(
            path=path,
            format_name=FORMAT_NAME,
            fixes=self.fixes,
            sample_time=np.frombuffer(self.t, dtype=np.float64)[kept],
            sample_line=np.frombuffer(self.t_line, dtype=np.int64)[kept],
            counts=acc * factor,
            diagnostics=self.diagnostics,
            metadata=metadata,
            counts_per_g=counts_per_g,
            lines_read=lines_read,
            time_scale=self.time.scale,
            barometer=self.baro,
            gyro=None if self.gyro is None else self.gyro.placed(),
            attitude=None if self.attitude is None else self.attitude.placed(),
        )

    def _within_g(self, acc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The samples in g without those beyond MAX_ACCEL_G (which become Diagnostics),
        and which were kept.

        A row is checked against MAX_ACCEL (m/s^2) as it is read, before the unit is
        known; in g, that lets values up to 981 g through. Their rows' GPS values
        were used: only the sample is dropped.
        """
        beyond = np.abs(acc) > MAX_ACCEL_G
        rows = np.flatnonzero(beyond.any(axis=1))
        kept = np.ones(acc.shape[0], dtype=bool)
        if not rows.size:
            return acc, kept
        line = np.frombuffer(self.t_line, dtype=np.int64)
        for i in rows.tolist():
            axis = int(np.argmax(beyond[i]))
            name = self.header[self.accel_idx[axis]]
            self.diagnostics.append(
                Diagnostic(
                    int(line[i]),
                    f"accelerometer value is out of range ({name!r}: {acc[i, axis]:g} g, "
                    f"beyond {MAX_ACCEL_G:g} g): sample not used",
                )
            )
        kept[rows] = False
        return acc[kept], kept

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
