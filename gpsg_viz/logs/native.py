"""Reader for the native log format (recordings/README.md): NMEA RMC fixes and `$PGACC` samples.

The reader streams the file line by line; bad lines become counted diagnostics
with their line numbers, never exceptions, so one corrupt byte does not lose a drive.
"""

from __future__ import annotations

import datetime as dt
import math
import re
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pynmea2

from gpsg_viz.errors import LogFormatError
from gpsg_viz.logs import sentences
from gpsg_viz.logs.model import AccelSamples, Diagnostic, Fixes, Log, parse_axis

FORMAT_NAME = "native"
KNOTS_TO_KMH = 1.852
MAX_LINE_BYTES = 4096
_METADATA_RE = re.compile(r"^#\s*([A-Za-z_][\w.-]*)\s*:\s*(.*?)\s*$")


def sniff(head: bytes) -> bool:
    """True when the first kilobytes look like the native format (NMEA with `$PGACC` or RMC)."""
    return b"$PGACC" in head or (b"RMC," in head and b"$" in head) or b"gpsg-native" in head


class _FixBuilder:
    """Collects RMC fixes, turning UTC date + time into seconds since the first fix."""

    def __init__(self) -> None:
        self.utc: list[dt.datetime] = []
        self.valid: list[bool] = []
        self.speed_kmh: list[float] = []
        self.course_deg: list[float] = []
        self.lat_deg: list[float] = []
        self.lon_deg: list[float] = []
        self.line: list[int] = []
        self._last_date: dt.date | None = None

    def add(self, msg: pynmea2.RMC, line_no: int) -> str | None:
        """Add one RMC sentence; return a reason when it cannot be placed in time."""
        time_of_day = msg.timestamp
        if not isinstance(time_of_day, dt.time):
            return "RMC without a valid UTC time"
        date = msg.datestamp if isinstance(msg.datestamp, dt.date) else None
        if date is None:
            date = self._last_date or dt.date(2000, 1, 1)
            if self.utc and time_of_day < self.utc[-1].time():
                date += dt.timedelta(days=1)  # midnight rollover without a date field
        self._last_date = date
        utc = dt.datetime.combine(date, time_of_day.replace(tzinfo=None))
        if self.utc and utc <= self.utc[-1]:
            return f"fix at {utc.isoformat()} does not come after the previous fix"
        valid = msg.status == "A" and getattr(msg, "mode_indicator", None) != "N"
        speed_knots = _as_float(msg.spd_over_grnd)
        self.utc.append(utc)
        self.valid.append(valid)
        self.speed_kmh.append(speed_knots * KNOTS_TO_KMH if valid else math.nan)
        self.course_deg.append(_as_float(msg.true_course) if valid else math.nan)
        self.lat_deg.append(_coordinate(msg, "latitude") if valid else math.nan)
        self.lon_deg.append(_coordinate(msg, "longitude") if valid else math.nan)
        self.line.append(line_no)
        return None

    def build(self) -> Fixes:
        t0 = self.utc[0] if self.utc else None
        time_s = np.array([(u - t0).total_seconds() for u in self.utc], dtype=np.float64)
        return Fixes(
            time_s=time_s,
            valid=np.array(self.valid, dtype=bool),
            speed_kmh=np.array(self.speed_kmh, dtype=np.float64),
            course_deg=np.array(self.course_deg, dtype=np.float64),
            lat_deg=np.array(self.lat_deg, dtype=np.float64),
            lon_deg=np.array(self.lon_deg, dtype=np.float64),
            line=np.array(self.line, dtype=np.int64),
        )


def _as_float(value: object) -> float:
    if isinstance(value, float | int):
        return float(value)
    return math.nan


def _coordinate(msg: pynmea2.RMC, name: str) -> float:
    try:
        return float(getattr(msg, name))
    except (ValueError, TypeError):
        return math.nan


def _lines(path: Path) -> Iterator[tuple[int, bytes]]:
    """Yield (1-based line number, raw bytes) without trusting the file's encoding."""
    with path.open("rb") as handle:
        yield from enumerate(handle, start=1)


def read_native(path: Path) -> Log:
    """Read a native log into a `Log`, skipping (and counting) lines it cannot use."""
    fixes = _FixBuilder()
    counts: list[tuple[int, int, int]] = []
    ticks: list[int | None] = []
    sample_epoch: list[int] = []
    metadata: dict[str, str] = {}
    diagnostics: list[Diagnostic] = []
    line_no = 0

    for line_no, raw in _lines(path):
        if len(raw) > MAX_LINE_BYTES:
            diagnostics.append(Diagnostic(line_no, f"line of {len(raw)} bytes is too long"))
            continue
        if b"\x00" in raw:
            diagnostics.append(Diagnostic(line_no, "NUL bytes in line"))
            continue
        try:
            text = raw.decode("ascii").strip()
        except UnicodeDecodeError:
            diagnostics.append(Diagnostic(line_no, "non-ASCII bytes in line"))
            continue
        if not text:
            continue
        if text.startswith("#"):
            match = _METADATA_RE.match(text)
            if match:
                metadata[match.group(1).lower()] = match.group(2)
            continue
        if not text.startswith("$"):
            diagnostics.append(Diagnostic(line_no, "not an NMEA sentence or comment"))
            continue
        try:
            msg = pynmea2.parse(text, check=True)
        except pynmea2.ChecksumError as exc:
            diagnostics.append(Diagnostic(line_no, _checksum_reason(exc, text)))
            continue
        except pynmea2.SentenceTypeError:
            continue  # a well-formed sentence we do not use (GSV, GSA, ...)
        except (pynmea2.ParseError, ValueError) as exc:
            diagnostics.append(Diagnostic(line_no, f"unparsable sentence ({exc.args[0]})"))
            continue
        if isinstance(msg, sentences.GACC):
            reason = _add_sample(msg, counts, ticks)
            if reason:
                diagnostics.append(Diagnostic(line_no, reason))
            else:
                sample_epoch.append(len(fixes.utc))
        elif isinstance(msg, pynmea2.RMC):
            reason = fixes.add(msg, line_no)
            if reason:
                diagnostics.append(Diagnostic(line_no, reason))

    if line_no == 0:
        raise LogFormatError("the file is empty", path)
    fix_arrays = fixes.build()
    if len(fix_arrays) == 0:
        raise LogFormatError("no RMC fix in the log: GPS is required", path)
    if not counts:
        raise LogFormatError("no $PGACC accelerometer sample in the log", path)

    counts_per_g, forward_axis = _device_metadata(metadata, path)
    epoch = np.array(sample_epoch, dtype=np.int64)
    tick = None if any(t is None for t in ticks) else np.array(ticks, dtype=np.int64)
    accel = AccelSamples(
        counts=np.array(counts, dtype=np.float64),
        time_s=sample_times(fix_arrays.time_s, epoch, tick),
        epoch=epoch,
        tick_ms=tick,
    )
    return Log(
        path=str(path),
        format=FORMAT_NAME,
        fixes=fix_arrays,
        accel=accel,
        counts_per_g=counts_per_g,
        forward_axis=forward_axis,
        metadata=metadata,
        diagnostics=tuple(diagnostics),
        lines_read=line_no,
    )


def _checksum_reason(exc: pynmea2.ChecksumError, text: str) -> str:
    if "missing" in str(exc.args[0]):
        return "sentence has no checksum"
    return f"bad checksum ({exc.args[0]})"


def _add_sample(msg: sentences.GACC, counts: list, ticks: list) -> str | None:
    values = (msg.x_counts, msg.y_counts, msg.z_counts)
    if len(msg.data) < 4 or not all(isinstance(v, int) for v in values):
        return "$PGACC needs three integer counts"
    tick = msg.tick_ms if len(msg.data) > 4 else None
    if tick is not None and not isinstance(tick, int):
        return "$PGACC tick is not an integer"
    counts.append(values)
    ticks.append(tick)
    return None


def _device_metadata(metadata: dict[str, str], path: Path) -> tuple[float, str]:
    try:
        counts_per_g = float(metadata.get("counts_per_g", "64"))
        if not counts_per_g > 0:
            raise ValueError
    except ValueError:
        raise LogFormatError(
            f"metadata counts_per_g={metadata['counts_per_g']!r} is not a positive number", path
        ) from None
    forward_axis = metadata.get("forward_axis", "+x")
    try:
        parse_axis(forward_axis)
    except ValueError as exc:
        raise LogFormatError(f"metadata {exc}", path) from None
    return counts_per_g, forward_axis


def sample_times(
    fix_time_s: np.ndarray, epoch: np.ndarray, tick_ms: np.ndarray | None
) -> np.ndarray:
    """Place every sample on the fixes' timeline.

    With device ticks, the tick clock is shifted so that the last sample of each
    epoch lands on its fix (median over epochs, robust to a late sample). Without
    ticks (or with ticks that run backwards), the samples of epoch k are spread
    evenly over (t_(k-1), t_k].
    """
    n_fixes = fix_time_s.shape[0]
    if tick_ms is not None and tick_ms.size and np.all(np.diff(tick_ms) >= 0):
        last_of_epoch = np.flatnonzero(np.diff(epoch, append=epoch[-1] + 1) != 0)
        inside = epoch[last_of_epoch] < n_fixes
        if np.any(inside):
            idx = last_of_epoch[inside]
            offset_s = np.median(fix_time_s[epoch[idx]] - tick_ms[idx] / 1000.0)
            return tick_ms / 1000.0 + offset_s
    period_s = float(np.median(np.diff(fix_time_s))) if n_fixes > 1 else 1.0
    ends = np.append(fix_time_s, fix_time_s[-1] + period_s)
    starts = np.concatenate(([fix_time_s[0] - period_s], ends[:-1]))
    # position of each sample within its epoch, and the epoch's sample count
    change = np.flatnonzero(np.diff(epoch, prepend=-1) != 0)
    group_start = np.repeat(change, np.diff(np.append(change, epoch.size)))
    position = np.arange(epoch.size) - group_start
    group_size = np.diff(np.append(change, epoch.size))
    size = np.repeat(group_size, group_size)
    return starts[epoch] + (position + 1) / size * (ends[epoch] - starts[epoch])
