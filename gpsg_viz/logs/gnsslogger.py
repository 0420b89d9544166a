"""Reader for Android GnssLogger text logs (Google's GnssLogger app, Smartphone Decimeter data).

The log is comma-separated rows led by their row type (`Fix`, `Raw`,
`UncalAccel`, `NMEA`, ...), and `#` comment lines; a comment `# <Type>,<col>,...`
names the columns of that row type. Columns are always found through these
header lines (case-insensitively), never by position, so both the old names
(`Fix,Provider,Latitude,Longitude,Altitude,Speed,Accuracy,(UTC)TimeInMs`) and
the new ones (`LatitudeDegrees`, `SpeedMps`, `BearingDegrees`,
`UnixTimeMillis`, `elapsedRealtimeNanos`, ...) work.

- `Fix` rows of the chosen provider (`provider`, default GPS; FLP/fused and
  NLP/network selectable) are the epochs: speed m/s, bearing, lat/lon. Fixes
  of other providers are skipped silently and counted in the metadata. A fix
  without a speed is an invalid fix.
- `UncalAccel` rows (sensor minus its bias columns, m/s^2) give the samples;
  without them, `Accel` rows. `accel="uncal"`/`"accel"` forces one.
- Time: `elapsedRealtimeNanos` when every fix and sample has it (one
  monotonic clock for GNSS and sensors), else UTC milliseconds
  (`UnixTimeMillis`/`(UTC)TimeInMs` of fixes, `utcTimeMillis` of sensors);
  `time_base="elapsed"`/`"utc"` forces one.
- `Pressure` rows (`# Pressure,utcTimeMillis,elapsedRealtimeNanos,<pressure>`,
  the pressure column `Pressure`, `PressureHpa`, `pressure_hPa`, `PressureKpa`,
  ...: unit from the name, else guessed by magnitude; Android's is hPa) give
  the barometer, on the clock the fixes use (barometer.py).
- `Gyro` rows (`GyroXRadPerSec`..., rad/s: Android's calibrated gyroscope) give the
  gyroscope, on the fixes' clock; without them, `UncalGyro` rows minus their drift
  columns (`DriftXRadPerSec`...), Android's own bias estimate. Which one is in the
  metadata and `info`. Android's accelerometer reads the specific force
  (Gyroscope.accel_sign +1).
- `NMEA,<sentence>,<timestamp>` rows (the sentence has commas of its own) are
  split at the first and the last comma only, counted, and not parsed.
  Every other row type (Raw, Status, Mag, OrientationDeg, ...) is counted and
  ignored: OrientationDeg's angles are Android's own convention, not read as an
  attitude.

Bad rows of the types used become Diagnostics with their line numbers.
"""

from __future__ import annotations

import datetime as dt
import math
import re
from array import array
from collections import Counter
from pathlib import Path

import numpy as np

from gpsg_viz.errors import ConfigError, LogFormatError
from gpsg_viz.logs.assemble import FixColumns, VectorReadings, build_log
from gpsg_viz.logs.barometer import PRESSURE, BaroReadings
from gpsg_viz.logs.model import MAX_GYRO_RAD_S, Diagnostic, Log
from gpsg_viz.logs.options import PROVIDERS
from gpsg_viz.logs.text import MAX_ACCEL, check_counts_per_g, iter_lines, parse_optional
from gpsg_viz.logs.timeline import far_from_main
from gpsg_viz.units import GRAVITY_MS2, KMH_PER_MS

FORMAT_NAME = "gnsslogger"
OPTIONS = ("provider",)  # the reader options it takes (options.py)
ROW_TYPES = (
    "Raw", "Fix", "Nav", "NMEA", "Status", "Agc", "UncalAccel", "Accel", "UncalGyro", "Gyro",
    "UncalMag", "Mag", "OrientationDeg", "GameRotationVector", "RotationVector", "Pressure",
)  # fmt: skip

# role -> header names (lower case, without spaces), new app versions first
_FIX_COLUMNS = {
    "provider": ("provider",),
    "lat": ("latitudedegrees", "latitude"),
    "lon": ("longitudedegrees", "longitude"),
    "speed": ("speedmps", "speed"),
    "course": ("bearingdegrees", "bearing"),
    "alt": ("altitudemeters", "altitude"),
    "utc_ms": ("unixtimemillis", "(utc)timeinms", "utctimeinms", "utctimemillis", "timeinms"),
    "elapsed_ns": ("elapsedrealtimenanos",),
}
_SENSOR_TIME = {
    "utc_ms": ("utctimemillis", "unixtimemillis"),
    "elapsed_ns": ("elapsedrealtimenanos",),
}
_ACCEL_COLUMNS = {
    "UncalAccel": {
        **_SENSOR_TIME,
        **{f"a{a}": (f"uncalaccel{a}mps2", f"uncalaccel{a}") for a in "xyz"},
        **{f"b{a}": (f"bias{a}mps2", f"bias{a}") for a in "xyz"},
    },
    "Accel": {**_SENSOR_TIME, **{f"a{a}": (f"accel{a}mps2", f"accel{a}") for a in "xyz"}},
}
# a Pressure row's pressure column (lower case, no spaces) -> the unit its name says
_PRESSURE_UNITS = {
    **dict.fromkeys(("pressurehpa", "pressure_hpa", "pressurembar", "pressure_mbar"), "hPa"),
    **dict.fromkeys(("pressurekpa", "pressure_kpa"), "kPa"),
    **dict.fromkeys(("pressurepa", "pressure_pa"), "Pa"),
    "pressure": None,
}
_PRESSURE_COLUMNS = {**_SENSOR_TIME, "pressure": tuple(_PRESSURE_UNITS)}
_GYRO_COLUMNS = {
    "Gyro": {**_SENSOR_TIME, **{f"g{a}": (f"gyro{a}radpersec", f"gyro{a}") for a in "xyz"}},
    "UncalGyro": {
        **_SENSOR_TIME,
        **{f"g{a}": (f"uncalgyro{a}radpersec", f"uncalgyro{a}") for a in "xyz"},
        **{f"d{a}": (f"drift{a}radpersec", f"drift{a}") for a in "xyz"},
    },
}
_WANTED = {
    "Fix": _FIX_COLUMNS,
    **_ACCEL_COLUMNS,
    "Pressure": _PRESSURE_COLUMNS,
    **_GYRO_COLUMNS,
}
_REQUIRED = {
    "Fix": ("provider", "lat", "lon", "speed"),
    "UncalAccel": ("ax", "ay", "az"),
    "Accel": ("ax", "ay", "az"),
    "Pressure": ("pressure",),
    "Gyro": ("gx", "gy", "gz"),
    "UncalGyro": ("gx", "gy", "gz"),
}
_HEADER_RE = re.compile(r"^#\s*([A-Za-z][A-Za-z0-9]*)\s*,(.*)$")
_TYPE_RE = re.compile(r"[A-Za-z][A-Za-z0-9]*")
_SNIFF_RE = re.compile(
    rb"^#[ \t]*(?:" + "|".join(ROW_TYPES).encode() + rb")[ \t]*,|^#[ \t]*Header Description[ \t]*:",
    re.MULTILINE,
)
_VERSION_RE = re.compile(
    r"Version:\s*(?P<version>\S+)(?:\s+Platform:\s*(?P<platform>\S+))?"
    r"(?:\s+Manufacturer:\s*(?P<maker>\S+))?(?:\s+Model:\s*(?P<model>.+?))?\s*$"
)


def sniff(head: bytes) -> bool:
    """True when a comment line names a GnssLogger row type's columns (`# Fix,Provider,...`)."""
    return _SNIFF_RE.search(head) is not None


class _Layout:
    """Where one row type's columns are, from its `#` header line."""

    def __init__(self, row_type: str, names: list[str], wanted: dict[str, tuple[str, ...]]):
        keys = [name.strip().lower().replace(" ", "") for name in names]
        self.names = [name.strip() for name in names]
        self.n_fields = len(names) + 1  # with the row type
        self.index: dict[str, int] = {}
        for role, candidates in wanted.items():
            for candidate in candidates:
                if candidate in keys:
                    self.index[role] = keys.index(candidate) + 1
                    break
        self.missing = [r for r in _REQUIRED[row_type] if r not in self.index]
        if not {"utc_ms", "elapsed_ns"} & set(self.index):
            clock = "UnixTimeMillis" if row_type == "Fix" else "utcTimeMillis"
            self.missing.append(f"{clock} or elapsedRealtimeNanos")
        self.needed = max(self.index.values(), default=0) + 1

    def name(self, role: str) -> str:
        return self.names[self.index[role] - 1]


def read_gnsslogger(
    path: Path,
    *,
    counts_per_g: float = 64.0,
    provider: str = "GPS",
    accel: str = "auto",
    time_base: str = "auto",
) -> Log:
    """Read a GnssLogger log into a `Log` (see the module docstring for the rules)."""
    path = Path(path)
    counts_per_g = check_counts_per_g(counts_per_g)
    if not isinstance(provider, str) or not provider.strip():
        raise ConfigError(f"provider must be a name like GPS, FLP or NLP, not {provider!r}")
    if accel not in ("auto", "uncal", "accel"):
        raise ConfigError(f"accel must be auto, uncal or accel, not {accel!r}")
    if time_base not in ("auto", "elapsed", "utc"):
        raise ConfigError(f"time_base must be auto, elapsed or utc, not {time_base!r}")
    state = _State(provider.strip())
    try:
        handle = path.open("rb")
    except OSError as exc:
        raise LogFormatError(f"cannot read: {exc.strerror}", path) from None
    with handle:
        for line_no, raw in iter_lines(handle):
            state.line(line_no, raw)
    return state.finish(path, counts_per_g, accel, time_base)


class _Samples:
    """Accelerometer rows of one type: times (NaN when missing), m/s^2 values, lines."""

    def __init__(self) -> None:
        self.utc_ms = array("d")
        self.elapsed_ns = array("d")
        self.values = array("d")
        self.line = array("q")

    def __len__(self) -> int:
        return len(self.line)


class _State:
    def __init__(self, provider: str):
        self.provider = provider
        self.accepted = PROVIDERS.get(provider.lower(), (provider.lower(),))
        self.layouts: dict[str, _Layout] = {}
        self.diagnostics: list[Diagnostic] = []
        self.metadata: dict[str, str] = {"source": "Android GnssLogger"}
        self.row_types: Counter[str] = Counter()
        self.providers: Counter[str] = Counter()
        self.other_field_count: Counter[str] = Counter()
        self.nmea_bad = 0
        self.lines = 0
        # fixes of the chosen provider, times kept on both clocks until one is chosen
        self.fix_utc_ms: list[float] = []
        self.fix_elapsed_ns: list[float] = []
        self.fix_values: list[tuple[float | None, ...]] = []  # speed, course, lat, lon, alt
        self.fix_line: list[int] = []
        self.samples = {"UncalAccel": _Samples(), "Accel": _Samples()}
        self.pressure = _Samples()  # one value a row, hPa or as its column says
        self.gyro = {"Gyro": _Samples(), "UncalGyro": _Samples()}  # rad/s, drift taken off

    def line(self, line_no: int, raw: bytes | None) -> None:
        self.lines = line_no
        if raw is None:
            self.diagnostics.append(Diagnostic(line_no, "line is too long"))
            return
        text = raw.decode("utf-8", errors="replace").strip()
        if not text:
            return
        if text.startswith("#"):
            self._comment(text)
            return
        row_type, _, rest = text.partition(",")
        row_type = row_type.strip()
        if not _TYPE_RE.fullmatch(row_type) or not rest:
            self.diagnostics.append(Diagnostic(line_no, "not a GnssLogger row (no row type)"))
            return
        self.row_types[row_type] += 1
        if row_type == "NMEA":
            sentence, _, stamp = rest.rpartition(",")  # the sentence has commas of its own
            if not sentence.startswith("$") or not stamp.strip().isdigit():
                self.nmea_bad += 1
            return
        if row_type == "Fix":
            reason = self._fix(rest, line_no)
        elif row_type in self.samples:
            reason = self._sample(row_type, rest, line_no)
        elif row_type == "Pressure":
            reason = self._pressure(rest, line_no)
        elif row_type in self.gyro:
            reason = self._gyro(row_type, rest, line_no)
        else:
            return  # Raw, Status, Mag, ...: counted, not used
        if reason is not None:
            self.diagnostics.append(Diagnostic(line_no, reason))

    def _comment(self, text: str) -> None:
        match = _HEADER_RE.match(text)
        if match:
            row_type = match.group(1)
            if row_type in _WANTED:  # the row types read; others need no layout
                names = match.group(2).split(",")
                self.layouts[row_type] = _Layout(row_type, names, _WANTED[row_type])
            return
        version = _VERSION_RE.search(text)
        if version and "app" not in self.metadata:
            parts = [f"GnssLogger {version.group('version')}"]
            if version.group("platform"):
                parts.append(f"Android {version.group('platform')}")
            device = " ".join(g for g in (version.group("maker"), version.group("model")) if g)
            if device:
                parts.append(device)
            self.metadata["app"] = ", ".join(parts)

    def _fields(self, row_type: str, rest: str) -> tuple[_Layout | None, list[str], str | None]:
        layout = self.layouts.get(row_type)
        if layout is None:
            return None, [], f"{row_type} row before any '# {row_type},...' header line"
        if layout.missing:
            missing = ", ".join(layout.missing)
            return None, [], f"{row_type} header line lacks needed columns ({missing})"
        fields = [row_type, *rest.split(",")]
        if len(fields) < layout.needed:
            n = len(fields)
            return (
                None,
                [],
                f"{row_type} row has too few fields ({n}, its header has {layout.n_fields})",
            )
        if len(fields) != layout.n_fields:
            self.other_field_count[row_type] += 1
        return layout, fields, None

    def _fix(self, rest: str, line_no: int) -> str | None:
        layout, fields, reason = self._fields("Fix", rest)
        if layout is None:
            return reason
        name = fields[layout.index["provider"]].strip()
        self.providers[name] += 1
        if name.lower() not in self.accepted:
            return None
        values: dict[str, float | None] = {}
        for role in ("utc_ms", "elapsed_ns", "speed", "course", "lat", "lon", "alt"):
            if role not in layout.index:
                values[role] = None
                continue
            text = fields[layout.index[role]].strip()
            value, bad = parse_optional(text)
            if bad:
                return f"Fix {role.split('_')[0]} is not a number ({layout.name(role)!r}: {text!r})"
            values[role] = value
        if values["utc_ms"] is None and values["elapsed_ns"] is None:
            return "Fix row has no time"
        self.fix_utc_ms.append(math.nan if values["utc_ms"] is None else values["utc_ms"])
        self.fix_elapsed_ns.append(
            math.nan if values["elapsed_ns"] is None else values["elapsed_ns"]
        )
        self.fix_values.append(
            (values["speed"], values["course"], values["lat"], values["lon"], values["alt"])
        )
        self.fix_line.append(line_no)
        return None

    def _times(
        self, row_type: str, layout: _Layout, fields: list[str]
    ) -> tuple[list[float], str | None]:
        """A sensor row's (utc_ms, elapsed_ns), NaN where missing; or why it has none."""
        times: list[float] = []
        for role in ("utc_ms", "elapsed_ns"):
            value, bad = (None, False)
            if role in layout.index:
                text = fields[layout.index[role]].strip()
                value, bad = parse_optional(text)
                if bad:
                    name = layout.name(role)
                    return [], f"{row_type} time is not a number ({name!r}: {text!r})"
            times.append(math.nan if value is None else value)
        if all(math.isnan(t) for t in times):
            return [], f"{row_type} row has no time"
        return times, None

    def _pressure(self, rest: str, line_no: int) -> str | None:
        layout, fields, reason = self._fields("Pressure", rest)
        if layout is None:
            return reason
        times, reason = self._times("Pressure", layout, fields)
        if reason is not None:
            return reason
        text = fields[layout.index["pressure"]].strip()
        value, _ = parse_optional(text)
        if value is None:
            return f"Pressure value is not a number ({layout.name('pressure')!r}: {text!r})"
        self.pressure.utc_ms.append(times[0])
        self.pressure.elapsed_ns.append(times[1])
        self.pressure.values.append(value)
        self.pressure.line.append(line_no)
        return None

    def _gyro(self, row_type: str, rest: str, line_no: int) -> str | None:
        """A Gyro or UncalGyro row (rad/s; UncalGyro's drift taken off)."""
        rows = self.gyro[row_type]
        return self._axes(row_type, rest, line_no, ("g", "d", "drift"), MAX_GYRO_RAD_S, rows)

    def _sample(self, row_type: str, rest: str, line_no: int) -> str | None:
        """An accelerometer row (m/s^2; an uncalibrated one's bias taken off)."""
        rows = self.samples[row_type]
        return self._axes(row_type, rest, line_no, ("a", "b", "bias"), MAX_ACCEL, rows)

    def _axes(
        self,
        row_type: str,
        rest: str,
        line_no: int,
        columns: tuple[str, str, str],
        limit: float,
        rows: _Samples,
    ) -> str | None:
        """A row of x, y, z values (the layout's `value` + axis columns), less its offset
        columns where the row has them (`offset` + axis, called `word` in a reason), each
        within +-`limit`, appended to `rows`; else the reason it is skipped."""
        value_key, offset_key, word = columns
        layout, fields, reason = self._fields(row_type, rest)
        if layout is None:
            return reason
        times, reason = self._times(row_type, layout, fields)
        if reason is not None:
            return reason
        values = []
        for a in "xyz":
            text = fields[layout.index[f"{value_key}{a}"]].strip()
            value, _ = parse_optional(text)
            if value is None:
                name = layout.name(f"{value_key}{a}")
                return f"{row_type} value is not a number ({name!r}: {text!r})"
            if f"{offset_key}{a}" in layout.index:
                offset_text = fields[layout.index[f"{offset_key}{a}"]].strip()
                offset, bad = parse_optional(offset_text)
                if bad:
                    name = layout.name(f"{offset_key}{a}")
                    return f"{row_type} {word} is not a number ({name!r}: {offset_text!r})"
                value -= offset or 0.0
            if not abs(value) <= limit:
                name = layout.name(f"{value_key}{a}")
                return f"{row_type} value is out of range ({name!r}: {text!r})"
            values.append(value)
        rows.utc_ms.append(times[0])
        rows.elapsed_ns.append(times[1])
        rows.values.extend(values)
        rows.line.append(line_no)
        return None

    def finish(self, path: Path, counts_per_g: float, accel: str, time_base: str) -> Log:
        if self.lines == 0:
            raise LogFormatError("the file is empty", path)
        if not self.fix_line:
            raise LogFormatError(self._no_fix_message(), path)
        kind = self._accel_kind(accel, path)
        samples = self.samples[kind]
        fix_utc = np.asarray(self.fix_utc_ms, dtype=np.float64)
        fix_elapsed = np.asarray(self.fix_elapsed_ns, dtype=np.float64)
        s_utc = np.frombuffer(samples.utc_ms, dtype=np.float64)
        s_elapsed = np.frombuffer(samples.elapsed_ns, dtype=np.float64)
        has_elapsed = bool(np.all(np.isfinite(fix_elapsed)) and np.all(np.isfinite(s_elapsed)))
        if time_base == "auto":
            time_base = "elapsed" if has_elapsed else "utc"
        if time_base == "elapsed":
            fix_time, sample_time, scale = fix_elapsed, s_elapsed, 1e-9
            self.metadata["time_base"] = "elapsedRealtimeNanos (one clock for fixes and sensors)"
        else:
            fix_time, sample_time, scale = fix_utc, s_utc, 1e-3
            self.metadata["time_base"] = "UTC milliseconds (fix time and sensor wall clock)"
        fix_ok, sample_ok = np.isfinite(fix_time), np.isfinite(sample_time)
        for line in np.asarray(self.fix_line)[~fix_ok].tolist():
            self.diagnostics.append(Diagnostic(line, f"Fix row has no {time_base} time"))
        for line in np.frombuffer(samples.line, dtype=np.int64)[~sample_ok].tolist():
            self.diagnostics.append(Diagnostic(line, f"{kind} row has no {time_base} time"))
        fixes = FixColumns.empty()
        for ok, t, (speed, course, lat, lon, alt), line in zip(
            fix_ok.tolist(), fix_time.tolist(), self.fix_values, self.fix_line, strict=True
        ):
            if ok:
                kmh = None if speed is None else speed * KMH_PER_MS
                fixes.add(t, kmh, course, lat, lon, line, alt)
        if not len(fixes):
            raise LogFormatError(f"no Fix row with a {time_base} time", path)
        values = np.frombuffer(samples.values, dtype=np.float64).reshape(-1, 3)[sample_ok]
        self._describe(kind, fix_utc, time_base)
        barometer = self._barometer(time_base)
        gyro = self._gyroscope(time_base)
        return build_log(
            path=path,
            format_name=FORMAT_NAME,
            fixes=fixes,
            sample_time=sample_time[sample_ok],
            sample_line=np.frombuffer(samples.line, dtype=np.int64)[sample_ok],
            counts=values / GRAVITY_MS2 * counts_per_g,
            diagnostics=self.diagnostics,
            metadata=self.metadata,
            counts_per_g=counts_per_g,
            lines_read=self.lines,
            time_scale=scale,
            barometer=barometer,
            gyro=gyro,
            accel_sign=1.0,  # Android's accelerometer reads the specific force
        )

    def _gyro_kind(self) -> str | None:
        """The gyroscope rows read: Gyro (calibrated) before UncalGyro; None without."""
        return next((kind for kind in ("Gyro", "UncalGyro") if len(self.gyro[kind])), None)

    def _gyroscope(self, time_base: str) -> VectorReadings | None:
        """The gyroscope rows on the fixes' clock (a row without that clock: a Diagnostic)."""
        kind = self._gyro_kind()
        if kind is None:
            return None
        rows = self.gyro[kind]
        layout = self.layouts[kind]
        source = "Gyro (calibrated)"
        if kind == "UncalGyro":
            drift = all(f"d{a}" in layout.index for a in "xyz")
            source = "UncalGyro minus drift" if drift else "UncalGyro (no drift)"
        readings = VectorReadings(source, "gyroscope")
        clock = rows.elapsed_ns if time_base == "elapsed" else rows.utc_ms
        values = np.frombuffer(rows.values, dtype=np.float64).reshape(-1, 3).tolist()
        for t, value, line in zip(clock, values, rows.line, strict=True):
            if math.isnan(t):
                self.diagnostics.append(Diagnostic(line, f"{kind} row has no {time_base} time"))
            else:
                readings.add(t, value, line)
        return readings

    def _barometer(self, time_base: str) -> BaroReadings | None:
        """The Pressure rows on the fixes' clock (a row without that clock is a Diagnostic)."""
        rows = self.pressure
        if not len(rows):
            return None
        layout = self.layouts["Pressure"]
        key = layout.name("pressure").lower().replace(" ", "")
        unit = _PRESSURE_UNITS.get(key)
        readings = BaroReadings(PRESSURE, layout.name("pressure"), unit=unit, how="column name")
        clock = rows.elapsed_ns if time_base == "elapsed" else rows.utc_ms
        for t, value, line in zip(clock, rows.values, rows.line, strict=True):
            if math.isnan(t):
                self.diagnostics.append(Diagnostic(line, f"Pressure row has no {time_base} time"))
            else:
                readings.add(t, value, line)
        return readings

    def _no_fix_message(self) -> str:
        if self.providers:
            found = ", ".join(f"{name} {n}" for name, n in self.providers.most_common())
            return (
                f"no Fix rows of provider {self.provider!r} (providers in the log: {found}); "
                "choose one with the provider option"
            )
        if self.row_types["Fix"]:
            return "no usable Fix row (see the first diagnostics): GPS is required"
        return "no Fix rows in the log: GPS is required"

    def _accel_kind(self, accel: str, path: Path) -> str:
        uncal, plain = self.samples["UncalAccel"], self.samples["Accel"]
        if accel == "uncal" or (accel == "auto" and len(uncal)):
            if not len(uncal):
                raise LogFormatError("no usable UncalAccel row (accel=uncal)", path)
            return "UncalAccel"
        if not len(plain):
            if accel == "accel":
                raise LogFormatError("no usable Accel row (accel=accel)", path)
            raise LogFormatError(
                "no UncalAccel or Accel rows: accelerometer samples are required", path
            )
        return "Accel"

    def _describe(self, kind: str, fix_utc: np.ndarray, time_base: str) -> None:
        md = self.metadata
        chosen = sum(n for name, n in self.providers.items() if name.lower() in self.accepted)
        others = [
            f"{name} {n}"
            for name, n in self.providers.most_common()
            if name.lower() not in self.accepted
        ]
        md["provider"] = f"{self.provider} ({chosen} Fix rows)"
        if others:
            md["providers_skipped"] = ", ".join(others)
        layout = self.layouts[kind]
        if kind == "UncalAccel":
            has_bias = all(f"b{a}" in layout.index for a in "xyz")
            md["accel_source"] = "UncalAccel minus bias" if has_bias else "UncalAccel (no bias)"
        else:
            md["accel_source"] = "Accel"
        md["accel_unit"] = "m/s^2"
        read = [("Fix", self.layouts["Fix"]), (kind, layout)]
        if len(self.pressure):
            read.append(("Pressure", self.layouts["Pressure"]))
        gyro = self._gyro_kind()
        if gyro is not None:
            read.append((gyro, self.layouts[gyro]))
        md["columns"] = "; ".join(
            f"{row_type}: "
            + ", ".join(f"{role}={lay.name(role)!r}" for role in lay.index if role != "provider")
            for row_type, lay in read
        )
        md["row_types"] = ", ".join(f"{t} {n}" for t, n in self.row_types.most_common())
        used = ("Fix", kind, "Pressure") if len(self.pressure) else ("Fix", kind)
        used += (gyro,) if gyro is not None else ()
        ignored = {t: n for t, n in self.row_types.items() if t not in used}
        if ignored:
            md["rows_ignored"] = ", ".join(f"{t} {n}" for t, n in sorted(ignored.items()))
        if self.row_types["NMEA"]:
            md["nmea_rows"] = f"{self.row_types['NMEA']} (not parsed)" + (
                f", {self.nmea_bad} without a $sentence,timestamp shape" if self.nmea_bad else ""
            )
        if self.other_field_count:
            md["rows_with_other_field_count"] = ", ".join(
                f"{t} {n}" for t, n in sorted(self.other_field_count.items())
            )
        finite = fix_utc[np.isfinite(fix_utc)]
        finite = finite[far_from_main(finite, 1e-3) == 0]  # not a clock years off the others
        if finite.size:
            try:
                start = dt.datetime(1970, 1, 1) + dt.timedelta(milliseconds=float(finite.min()))
            except (OverflowError, ValueError):  # beyond the years datetime can hold
                return
            md["start_time"] = start.isoformat(timespec="milliseconds") + "Z"
