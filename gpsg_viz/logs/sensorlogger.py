"""Reader for Sensor Logger exports (the Android and iOS app): a folder, or a .zip of it.

An export is one CSV per sensor, each row led by `time` (ns since the epoch, one clock
for every sensor) and `seconds_elapsed`; columns are found by name. Read:

- `Location.csv`: the fixes (`speed` m/s, negative: no speed, an invalid fix;
  `bearing`, negative: none; `latitude`, `longitude`; `altitudeAboveMeanSeaLevel`
  where iOS writes it, else `altitude`).
- the accelerometer with gravity, m/s^2: `TotalAcceleration.csv` (Android), else the
  sum of `Accelerometer.csv` (gravity removed) and `Gravity.csv` (iOS; the gravity
  interpolated onto the accelerometer's times, held at its ends). iOS reads minus the
  specific force, Android the specific force: Gyroscope.accel_sign says which.
- `Gyroscope.csv` (calibrated) before `GyroscopeUncalibrated.csv`: rad/s.
- `Orientation.csv`: the attitude, the quaternion `qw, qx, qy, qz` (sensor -> a frame
  with z up), as the app writes it on both platforms.
- `Barometer.csv` where recorded: `relativeAltitude` (m) before `pressure` (hPa).
- `Metadata.csv`: platform, app version, time zone, sensors and their sampling periods
  (the device's name and id are left out).

Detected by content: a folder holding a CSV with the `time,seconds_elapsed` header (or
Metadata.csv), a .zip whose first entries are such files. A partial export (no
Location.csv, no accelerometer) is refused in one line naming what is missing. A row
that cannot be used is skipped with a Diagnostic naming its file and line.
"""

from __future__ import annotations

import contextlib
import csv
import datetime as dt
import hashlib
import io
import math
import struct
import zipfile
import zlib
from array import array
from collections.abc import Iterator
from pathlib import Path, PurePosixPath
from typing import BinaryIO

import numpy as np

from gpsg_viz.errors import LogFormatError
from gpsg_viz.logs.assemble import FixColumns, VectorReadings, build_log
from gpsg_viz.logs.barometer import PRESSURE, RELATIVE_ALTITUDE, BaroReadings
from gpsg_viz.logs.model import MAX_GYRO_RAD_S, Diagnostic, Log
from gpsg_viz.logs.text import MAX_ACCEL, check_counts_per_g, iter_lines, parse_optional
from gpsg_viz.logs.timeline import far_from_main
from gpsg_viz.units import GRAVITY_MS2, KMH_PER_MS

FORMAT_NAME = "sensorlogger"
OPTIONS: tuple[str, ...] = ()  # the reader options it takes (options.py): none
LOCATION = "Location.csv"
TOTAL = "TotalAcceleration.csv"
ACCELEROMETER = "Accelerometer.csv"
GRAVITY = "Gravity.csv"
GYROSCOPE = "Gyroscope.csv"
GYROSCOPE_UNCAL = "GyroscopeUncalibrated.csv"
ORIENTATION = "Orientation.csv"
BAROMETER = "Barometer.csv"
METADATA = "Metadata.csv"
SENSOR_FILES = (LOCATION, TOTAL, ACCELEROMETER, GRAVITY, GYROSCOPE, GYROSCOPE_UNCAL)
SENSOR_FILES += (ORIENTATION, BAROMETER)
EXPORT_FILES = (*SENSOR_FILES, METADATA)  # the files read; an export has others too
HEADER_START = b"time,seconds_elapsed"
MAX_QUATERNION_NORM_ERROR = 0.1  # |q| further from 1 than this is no attitude
_ZIP_LOCAL = b"PK\x03\x04"
_LOCAL_HEADER = struct.Struct("<4s5H3I2H")  # a zip local file header, up to the name
_KNOWN = {name.lower(): name for name in EXPORT_FILES}
_ZIP_ERRORS = (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError, RuntimeError)


def sniff(head: bytes) -> bool:
    """True for a .zip whose first entries (in the head) include an export's files."""
    return any(_known(name) for name in _zip_names(head))


def _zip_names(head: bytes) -> list[str]:
    """The names of the zip entries whose local headers lie whole in `head` (the first
    ones: a compressed entry's size is only known when its header carries it)."""
    names: list[str] = []
    at = 0
    while head.startswith(_ZIP_LOCAL, at) and at + _LOCAL_HEADER.size <= len(head):
        fields = _LOCAL_HEADER.unpack_from(head, at)
        flags, size, name_len, extra_len = fields[2], fields[7], fields[9], fields[10]
        start = at + _LOCAL_HEADER.size
        if start + name_len > len(head):
            break
        names.append(head[start : start + name_len].decode("utf-8", errors="replace"))
        if flags & 0x08:  # sizes follow the data: the next header cannot be found
            break
        at = start + name_len + extra_len + size
    return names


def _known(name: str) -> str | None:
    """The export file a path names (`2024-05-01_10-00-00/Location.csv` -> Location.csv)."""
    path = PurePosixPath(name.replace("\\", "/"))
    if path.name.startswith("._") or "__MACOSX" in path.parts:  # macOS's resource forks
        return None
    return _KNOWN.get(path.name.lower())


def looks_like_one_file(head: bytes) -> bool:
    """Whether a file's first bytes are one CSV of an export (for the hint of read_log)."""
    return head.lstrip(b"\xef\xbb\xbf").lower().startswith(HEADER_START)


def _folder_files(folder: Path) -> dict[str, Path]:
    """The export's files in a folder (regular files only: a FIFO is never opened)."""
    try:
        entries = list(folder.iterdir())
    except OSError:
        return {}
    found = {}
    for entry in entries:
        name = _known(entry.name)
        with contextlib.suppress(OSError):
            if name is not None and entry.is_file():
                found[name] = entry
    return found


def is_export(folder: Path) -> bool:
    """Whether a folder holds a Sensor Logger export: a CSV of it with its header."""
    for name, path in sorted(_folder_files(folder).items()):
        try:
            with path.open("rb") as handle:
                head = handle.read(256)
        except OSError:
            continue
        if looks_like_one_file(head) or (name == METADATA and b"platform" in head.lower()):
            return True
    return False


def export_sha256(path: Path) -> str:
    """The SHA-256 of an export: of the .zip's bytes, or of a folder's export files (each
    name, size and bytes, in name order), so an edit to any of them changes it."""
    digest = hashlib.sha256()
    try:
        if not path.is_dir():
            with path.open("rb") as handle:
                while block := handle.read(8 << 20):
                    digest.update(block)
            return digest.hexdigest()
        for name, file in sorted(_folder_files(path).items()):
            data = file.read_bytes()
            digest.update(f"{name}\0{len(data)}\0".encode())
            digest.update(data)
    except OSError as exc:
        raise LogFormatError(f"cannot read: {exc.strerror}", path) from None
    return digest.hexdigest()


class _Export:
    """The files of one export, in a folder or a .zip, opened by their names."""

    def __init__(self, path: Path):
        self.path = path
        self.archive: zipfile.ZipFile | None = None
        self.members: dict[str, str | Path] = {}
        if path.is_dir():
            self.members = dict(_folder_files(path))
            return
        try:
            self.archive = zipfile.ZipFile(path)
            names = self.archive.namelist()
        except (*_ZIP_ERRORS, OSError, ValueError) as exc:
            raise LogFormatError(
                f"not a readable .zip of an export ({_reason(exc)})", path
            ) from None
        folders: dict[str, dict[str, str | Path]] = {}
        for member in names:
            name = _known(member)
            if name is not None and not member.endswith("/"):
                folder = str(PurePosixPath(member.replace("\\", "/")).parent)
                folders.setdefault(folder, {})[name] = member
        if len(folders) > 1:
            them = ", ".join(sorted(f"{f}/" for f in folders))
            raise LogFormatError(
                f"holds {len(folders)} exports ({them}): unzip it and give one folder", path
            )
        self.members = next(iter(folders.values()), {})

    def close(self) -> None:
        if self.archive is not None:
            self.archive.close()

    def has(self, name: str) -> bool:
        return name in self.members

    @contextlib.contextmanager
    def open(self, name: str) -> Iterator[BinaryIO]:
        member = self.members[name]
        try:
            if self.archive is None:
                handle = Path(member).open("rb")  # noqa: SIM115 (closed by the with below)
            else:
                handle = self.archive.open(str(member))
        except (*_ZIP_ERRORS, OSError, ValueError) as exc:
            raise LogFormatError(f"cannot read {name} ({_reason(exc)})", self.path) from None
        with handle:
            yield handle

    def lines(self, name: str) -> Iterator[tuple[int, bytes | None]]:
        """The file's lines (iter_lines); a damaged .zip is a LogFormatError naming it."""
        with self.open(name) as handle:
            try:
                yield from iter_lines(handle)
            except (*_ZIP_ERRORS, OSError, ValueError) as exc:
                raise LogFormatError(
                    f"cannot read {name} in the .zip ({_reason(exc)})", self.path
                ) from None


def _reason(exc: BaseException) -> str:
    text = getattr(exc, "strerror", None) or str(exc) or type(exc).__name__
    return text.splitlines()[0] if text else type(exc).__name__


class _Table:
    """One CSV of the export read into columns: `time` (ns, from the origin) and floats.

    `wanted` are the value columns (header name -> key), `needed` those a row must have
    as numbers; the others may be empty (NaN). A row that cannot be used is a Diagnostic
    naming the file.
    """

    def __init__(self, name: str, needed: dict[str, str], optional: dict[str, str]):
        self.name = name
        self.needed, self.optional = needed, optional
        self.time = array("d")
        self.line = array("q")
        self.values: dict[str, array] = {
            key: array("d") for key in (*needed.values(), *optional.values())
        }
        self.rows = 0
        self.lines = 0

    def read(
        self,
        export: _Export,
        origin: list[int | float],
        diagnostics: list[Diagnostic],
        limits: dict[str, float] | None = None,
        required: bool = True,
    ) -> _Table:
        """Read the file; `origin` holds the time subtracted (set by the first row read).

        A header without the columns needed refuses the log for a `required` file (the
        GPS, the accelerometer); another file is then not read, a Diagnostic says why.
        """
        limits = limits or {}
        index: dict[str, int] = {}
        n_fields = 0
        for line_no, raw in export.lines(self.name):
            self.lines = line_no
            if raw is None:
                diagnostics.append(Diagnostic(line_no, f"{self.name}: line is too long"))
                continue
            text = raw.decode("utf-8", errors="replace").strip()
            if not text:
                continue
            if not index:
                header = [h.strip().lstrip("\ufeff").strip().lower() for h in text.split(",")]
                missing = [h for h in ("time", *self.needed) if h.lower() not in header]
                if missing:
                    what = f"{self.name} has no {', '.join(missing)} column"
                    if required:
                        raise LogFormatError(f"{what} (header {text[:80]!r})", export.path, line_no)
                    diagnostics.append(Diagnostic(line_no, f"{what}: the file is not read"))
                    return self
                columns = {"time": "time", **self.needed, **self.optional}
                index = {
                    key: header.index(h.lower())
                    for h, key in columns.items()
                    if h.lower() in header
                }
                n_fields = len(header)
                continue
            self.rows += 1
            reason = self._row(text, n_fields, index, origin, limits, line_no)
            if reason is not None:
                diagnostics.append(Diagnostic(line_no, f"{self.name}: {reason}"))
        return self

    def _row(
        self,
        text: str,
        n_fields: int,
        index: dict[str, int],
        origin: list[int | float],
        limits: dict[str, float],
        line_no: int,
    ) -> str | None:
        if "\x00" in text:
            return "NUL bytes in line"
        fields = text.split(",")
        if len(fields) != n_fields:
            return f"row has the wrong number of fields ({len(fields)}, the header has {n_fields})"
        stamp = fields[index["time"]].strip()
        time = _time_ns(stamp)
        if time is None:
            return f"time is not a number ({stamp!r})"
        row: dict[str, float] = {}
        for key in (*self.needed.values(), *self.optional.values()):
            if key not in index:
                row[key] = math.nan
                continue
            cell = fields[index[key]].strip()
            value, bad = parse_optional(cell)
            if bad or (value is None and key in self.needed.values()):
                return f"{key} is {'not a number' if bad else 'missing'} ({cell!r})"
            if value is not None and key in limits and not abs(value) <= limits[key]:
                return f"{key} is out of range ({cell!r})"
            row[key] = math.nan if value is None else value
        if not origin:
            origin.append(time)
        self.time.append(float(time - origin[0]))
        self.line.append(line_no)
        for key, value in row.items():
            self.values[key].append(value)
        return None

    def column(self, key: str) -> np.ndarray:
        return np.frombuffer(self.values[key], dtype=np.float64)

    def times(self) -> np.ndarray:
        return np.frombuffer(self.time, dtype=np.float64)

    def lines_of(self) -> np.ndarray:
        return np.frombuffer(self.line, dtype=np.int64)

    def xyz(self) -> np.ndarray:
        return np.stack([self.column(a) for a in "xyz"], axis=1)


def _time_ns(text: str) -> int | float | None:
    """A `time` cell: an integer of ns (exactly), else a finite float; None otherwise."""
    if len(text) <= 19 and (text.isdigit() or (text[:1] == "-" and text[1:].isdigit())):
        return int(text)  # int64's digits: longer ones are read as floats (far off anyway)
    value, bad = parse_optional(text)
    return None if bad else value


_XYZ = {"x": "x", "y": "y", "z": "z"}


def read_sensorlogger(path: Path, *, counts_per_g: float = 64.0) -> Log:
    """Read a Sensor Logger export (folder or .zip) into a `Log` (rules: module docstring)."""
    path = Path(path)
    counts_per_g = check_counts_per_g(counts_per_g)
    if not path.is_dir() and not zipfile.is_zipfile(path):
        if _zip_names(_first_bytes(path)):
            raise LogFormatError(
                "a damaged .zip: its list of files cannot be read (cut short?)", path
            )
        raise LogFormatError(
            "not a Sensor Logger export: give the export's folder or its .zip", path
        )
    export = _Export(path)
    try:
        return _read(export, path, counts_per_g)
    finally:
        export.close()


def _first_bytes(path: Path) -> bytes:
    try:
        with path.open("rb") as handle:
            return handle.read(64 * 1024)
    except OSError as exc:
        raise LogFormatError(f"cannot read: {exc.strerror}", path) from None


def _missing(export: _Export) -> str | None:
    """What a partial export lacks, in words; None when it has what a log needs."""
    accel = export.has(TOTAL) or (export.has(ACCELEROMETER) and export.has(GRAVITY))
    lacks = []
    if not export.has(LOCATION):
        lacks.append(f"{LOCATION} (the GPS)")
    if not accel:
        partial = ACCELEROMETER if export.has(ACCELEROMETER) else GRAVITY
        also = f" ({partial} alone is not enough)" if export.has(partial) else ""
        lacks.append(f"{TOTAL} or {ACCELEROMETER} with {GRAVITY} (the accelerometer){also}")
    if not lacks:
        return None
    has = ", ".join(sorted(export.members)) or "none of its files"
    return f"not a whole Sensor Logger export: no {' and no '.join(lacks)}; it has {has}"


def _read(export: _Export, path: Path, counts_per_g: float) -> Log:
    missing = _missing(export)
    if missing is not None:
        raise LogFormatError(missing, path)
    diagnostics: list[Diagnostic] = []
    origin: list[int | float] = []
    metadata: dict[str, str] = {"source": "Sensor Logger export"}
    app = _metadata(export, metadata)
    location = _Table(
        LOCATION,
        {"latitude": "lat", "longitude": "lon"},
        {
            "speed": "speed",
            "bearing": "course",
            "altitude": "alt",
            "altitudeAboveMeanSeaLevel": "msl",
        },
    ).read(export, origin, diagnostics)
    tables = [location]
    limits = dict.fromkeys("xyz", MAX_ACCEL)
    if export.has(TOTAL):
        accel = _Table(TOTAL, _XYZ, {}).read(export, origin, diagnostics, limits)
        tables.append(accel)
        sample_time, values = accel.times(), accel.xyz()
        sample_lines = accel.lines_of()
        metadata["accel_source"] = f"{TOTAL} (with gravity)"
    else:
        accel = _Table(ACCELEROMETER, _XYZ, {}).read(export, origin, diagnostics, limits)
        gravity = _Table(GRAVITY, _XYZ, {}).read(export, origin, diagnostics, limits)
        tables += [accel, gravity]
        if not len(gravity.time):
            raise LogFormatError(f"{GRAVITY} has no usable row: no gravity to add", path)
        sample_time, values = accel.times(), accel.xyz() + _at(gravity, accel.times())
        metadata["accel_source"] = f"{ACCELEROMETER} + {GRAVITY} (gravity interpolated)"
        beyond = ~(np.abs(values) <= MAX_ACCEL).all(axis=1)
        for line in accel.lines_of()[beyond].tolist():
            reason = f"{ACCELEROMETER}: with gravity beyond {MAX_ACCEL:g} m/s^2: sample not used"
            diagnostics.append(Diagnostic(line, reason))
        sample_time, values = sample_time[~beyond], values[~beyond]
        sample_lines = accel.lines_of()[~beyond]
    metadata["accel_unit"] = "m/s^2"
    gyro = None
    for name, source in ((GYROSCOPE, "calibrated"), (GYROSCOPE_UNCAL, "bias not taken off")):
        if export.has(name):
            table = _Table(name, _XYZ, {}).read(
                export, origin, diagnostics, dict.fromkeys("xyz", MAX_GYRO_RAD_S), required=False
            )
            tables.append(table)
            gyro = _vectors(table, f"{name} ({source})", "gyroscope", table.xyz())
            break
    attitude = None
    if export.has(ORIENTATION):
        table = _Table(ORIENTATION, {"qw": "w", "qx": "x", "qy": "y", "qz": "z"}, {})
        table.read(export, origin, diagnostics, dict.fromkeys("wxyz", 1.0 + 1e-6), False)
        tables.append(table)
        attitude = _attitude(table, diagnostics)
    barometer = None
    if export.has(BAROMETER):
        table = _Table(BAROMETER, {}, {"relativeAltitude": "rel", "pressure": "pressure"})
        table.read(export, origin, diagnostics, required=False)
        tables.append(table)
        barometer = _barometer(table)
    fixes = _fixes(location, metadata)
    metadata["files"] = ", ".join(f"{t.name} {t.rows} rows" for t in tables)
    metadata["time_base"] = "time (ns since the epoch, one clock for every sensor)"
    _start_time(fixes, origin, metadata)
    return build_log(
        path=path,
        format_name=FORMAT_NAME,
        fixes=fixes,
        sample_time=sample_time,
        sample_line=sample_lines,
        counts=values / GRAVITY_MS2 * counts_per_g,
        diagnostics=diagnostics,
        metadata=metadata,
        counts_per_g=counts_per_g,
        lines_read=sum(t.lines for t in tables),
        time_scale=1e-9,
        barometer=barometer,
        gyro=gyro,
        attitude=attitude,
        accel_sign=_accel_sign(app),
    )


def _at(table: _Table, time: np.ndarray) -> np.ndarray:
    """The table's x, y, z at these times, linear between its rows, held at its ends."""
    order = np.argsort(table.times(), kind="stable")
    t = table.times()[order]
    values = table.xyz()[order]
    if not t.size:
        return np.full((time.size, 3), np.nan)
    return np.stack([np.interp(time, t, values[:, i]) for i in range(3)], axis=1)


def _vectors(table: _Table, source: str, what: str, values: np.ndarray) -> VectorReadings:
    readings = VectorReadings(source, what, values.shape[1])
    readings.time, readings.line = table.time, table.line
    readings.values.frombytes(np.ascontiguousarray(values, dtype=np.float64).tobytes())
    return readings


def _attitude(table: _Table, diagnostics: list[Diagnostic]) -> VectorReadings | None:
    """The Orientation.csv rows whose quaternion is about unit (others: Diagnostics)."""
    q = np.stack([table.column(k) for k in "wxyz"], axis=1)
    norm = np.linalg.norm(q, axis=1)
    good = np.abs(norm - 1.0) <= MAX_QUATERNION_NORM_ERROR
    for line in table.lines_of()[~good].tolist():
        diagnostics.append(Diagnostic(line, f"{ORIENTATION}: the quaternion is not of unit norm"))
    if not good.any():
        return None
    readings = VectorReadings(f"{ORIENTATION} (the phone's own fusion)", "attitude", 4)
    for t, values, line in zip(
        table.times()[good].tolist(), q[good].tolist(), table.lines_of()[good].tolist(), strict=True
    ):
        readings.add(t, values, line)
    return readings


def _barometer(table: _Table) -> BaroReadings | None:
    """The relative altitude (m) where the table has one, else the pressure (hPa)."""
    for key, source, column, unit in (
        ("rel", RELATIVE_ALTITUDE, "relativeAltitude", "m"),
        ("pressure", PRESSURE, "pressure", "hPa"),
    ):
        values = table.column(key)
        if np.isfinite(values).any():
            readings = BaroReadings(source, column, unit=unit, how="Sensor Logger's unit")
            for t, value, line in zip(
                table.times().tolist(), values.tolist(), table.lines_of().tolist(), strict=True
            ):
                if math.isfinite(value):
                    readings.add(t, value, line)
            return readings
    return None


def _fixes(location: _Table, metadata: dict[str, str]) -> FixColumns:
    fixes = FixColumns.empty()
    msl = location.column("msl")
    altitude = msl if np.isfinite(msl).any() else location.column("alt")
    metadata["altitude"] = (
        "altitudeAboveMeanSeaLevel" if altitude is msl else "altitude (above the WGS84 ellipsoid)"
    )
    for t, speed, course, lat, lon, alt, line in zip(
        location.times().tolist(),
        location.column("speed").tolist(),
        location.column("course").tolist(),
        location.column("lat").tolist(),
        location.column("lon").tolist(),
        altitude.tolist(),
        location.lines_of().tolist(),
        strict=True,
    ):
        kmh = None if not speed >= 0 else speed * KMH_PER_MS  # negative or NaN: no speed
        fixes.add(t, kmh, None if not course >= 0 else course, lat, lon, line, alt)
    metadata["speed_unit"] = "m/s"
    return fixes


def _start_time(fixes: FixColumns, origin: list[int | float], metadata: dict[str, str]) -> None:
    """The first fix's UTC time, where the fixes' times are plausible."""
    times = np.asarray(fixes.time, dtype=np.float64)
    times = times[far_from_main(times, 1e-9) == 0]
    if not times.size or not origin:
        return
    try:
        start = dt.datetime(1970, 1, 1) + dt.timedelta(
            microseconds=(float(origin[0]) + float(times.min())) / 1000.0
        )
    except (OverflowError, ValueError):  # beyond the years datetime can hold
        return
    metadata["start_time"] = start.isoformat(timespec="milliseconds") + "Z"


def _metadata(export: _Export, metadata: dict[str, str]) -> dict[str, str]:
    """Metadata.csv's row, lower-case keys (empty without one); what it says noted."""
    if not export.has(METADATA):
        return {}
    with export.open(METADATA) as handle:
        try:
            text = handle.read(64 * 1024).decode("utf-8", errors="replace")
        except (*_ZIP_ERRORS, OSError, ValueError):
            return {}
    try:
        rows = list(csv.reader(io.StringIO(text.lstrip("\ufeff"))))
    except csv.Error:
        return {}
    if len(rows) < 2:
        return {}
    row = {k.strip().lower(): v.strip() for k, v in zip(rows[0], rows[1], strict=False)}
    app = ", ".join(
        part
        for part in (
            f"Sensor Logger {row.get('appversion', '')}".strip(),
            f"{row.get('platform', '')} {row.get('platform version', '')}".strip(),
        )
        if part
    )
    metadata["app"] = app
    for key, name in (
        ("recording time", "recording_time"),
        ("recording timezone", "timezone"),
        ("standardisation", "standardisation"),
    ):
        if row.get(key):
            metadata[name] = row[key]
    sensors, periods = row.get("sensors", ""), row.get("sampleratems", "")
    if sensors:
        pairs = zip(sensors.split("|"), [*periods.split("|"), *[""] * 99], strict=False)
        metadata["sampling"] = ", ".join(f"{s} {p} ms" if p else s for s, p in pairs)
    return row


def _accel_sign(app: dict[str, str]) -> float | None:
    """The accelerometer's sign by the platform: Android reads the specific force, iOS its
    negation unless its units and frames were standardised to Android's."""
    platform = app.get("platform", "").lower()
    if platform == "android":
        return 1.0
    if platform == "ios":
        standardised = app.get("standardisation", "").lower() in ("true", "1", "yes", "on")
        return 1.0 if standardised else -1.0
    return None
