"""Shared helpers of the text-log readers (csv_export, gnsslogger): lines, epochs, GPS gaps.

A reader collects fixes and samples with absolute times (one clock for both,
in any unit: seconds, ms, ns, ...) and hands them to `build_log`, which
applies the rules every format shares:

- fixes are sorted by time; a fix at the same time as an earlier one is dropped
  with a diagnostic;
- real GPS outages (consecutive fixes more than `GAP_FACTOR` x the median fix
  interval apart) are filled with invalid fixes (valid False, NaN speed and
  position, line 0) spaced evenly at about the median interval, so the epoch
  rate stays regular and the method predicts through the outage;
- the time origin is the first fix; samples are sorted by time and a sample at
  time t belongs to epoch k when t_(k-1) < t <= t_k (METHOD.md section 9):
  samples at or before the first fix -> epoch 0, after the last -> len(fixes).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

import numpy as np

from gpsg_viz.errors import ConfigError, LogFormatError
from gpsg_viz.logs.model import AccelSamples, Diagnostic, Fixes, Log
from gpsg_viz.units import GRAVITY_MS2, KMH_PER_SPEED_UNIT

# no accelerometer in a car reads 100 g: a larger value (in g or in m/s^2) is corrupt
MAX_ACCEL = 100 * GRAVITY_MS2
GAP_FACTOR = 1.5  # a fix interval above this x the median is a GPS gap
MAX_GAP_FIXES = 1_000_000  # invalid fixes inserted at most (guards against absurd times)
# ... and at most this many per fix of the log, or MIN_GAP_BUDGET if more: one corrupt
# date must not turn a 15 s log into 250k epochs (minutes of replay, a 60 MB recording)
GAP_BUDGET_PER_FIX = 10
MIN_GAP_BUDGET = 3600  # an hour of 1 Hz fixes
MAX_OUTSIDE_S = 3600.0  # a sample further than this before the first fix or after the last
# is corrupt (a flipped digit of its time): dropped with a diagnostic
MAX_LINE_BYTES = 64 * 1024  # a longer line is measured and skipped, never held
SPEED_TO_KMH = KMH_PER_SPEED_UNIT


def iter_lines(
    handle: BinaryIO, max_bytes: int = MAX_LINE_BYTES
) -> Iterator[tuple[int, bytes | None]]:
    """(1-based line number, line without its line end) for every line of a binary file.

    Reads one line at a time. A line longer than `max_bytes` is skipped without
    being held and yielded as (line number, None).
    """
    line_no = 0
    while raw := handle.readline(max_bytes + 1):
        line_no += 1
        if len(raw) > max_bytes and not raw.endswith(b"\n"):
            while raw and not raw.endswith(b"\n"):  # the rest of the over-long line
                raw = handle.readline(max_bytes + 1)
            yield line_no, None
            continue
        yield line_no, raw.rstrip(b"\r\n")


def parse_number(text: str) -> float | None:
    """A finite float from a field (surrounding spaces allowed), else None (empty, text, NaN)."""
    try:
        value = float(text)
    except (ValueError, OverflowError):
        return None
    return value if math.isfinite(value) else None


def parse_optional(text: str) -> tuple[float | None, bool]:
    """(value, bad) of an optional field: empty, NaN -> (None, False); no number -> (None, True)."""
    if not text:
        return None, False
    try:
        value = float(text)
    except (ValueError, OverflowError):
        return None, True
    return (value if math.isfinite(value) else None), False


@dataclass
class FixColumns:
    """Fixes as read, before sorting: absolute time (the reader's unit), status, values, lines."""

    time: list[float]
    valid: list[bool]
    speed_kmh: list[float]
    course_deg: list[float]
    lat_deg: list[float]
    lon_deg: list[float]
    line: list[int]
    alt_m: list[float]

    @classmethod
    def empty(cls) -> FixColumns:
        return cls([], [], [], [], [], [], [], [])

    def add(
        self,
        time: float,
        speed_kmh: float | None,
        course_deg: float | None,
        lat_deg: float | None,
        lon_deg: float | None,
        line: int,
        alt_m: float | None = None,
    ) -> None:
        """One fix. Missing, non-finite or negative speed -> an invalid fix (NaN speed, course).

        Coordinates out of range become NaN; valid coordinates of an invalid
        fix are kept (a phone may report a position without a speed).
        """
        valid = speed_kmh is not None and math.isfinite(speed_kmh) and speed_kmh >= 0
        nan = math.nan
        course = course_deg if course_deg is not None and 0 <= course_deg <= 360 else nan
        self.time.append(time)
        self.valid.append(valid)
        self.speed_kmh.append(speed_kmh if valid else nan)  # type: ignore[arg-type]
        self.course_deg.append(course if valid else nan)
        self.lat_deg.append(lat_deg if lat_deg is not None and -90 <= lat_deg <= 90 else nan)
        self.lon_deg.append(lon_deg if lon_deg is not None and -180 <= lon_deg <= 180 else nan)
        self.line.append(line)
        self.alt_m.append(alt_m if alt_m is not None and math.isfinite(alt_m) else nan)

    def __len__(self) -> int:
        return len(self.time)


@dataclass(frozen=True)
class GapReport:
    """The GPS gaps found and filled."""

    n_gaps: int
    gap_s: float  # total time between the fixes around the gaps
    inserted: int  # invalid fixes inserted
    unfilled: int  # gaps too long to fill (beyond the budget of fill_gaps)
    median_interval_s: float

    def describe(self) -> str:
        if not self.n_gaps:
            return "none"
        text = f"{self.n_gaps} gap{'s' if self.n_gaps != 1 else ''}, {self.gap_s:.4g} s"
        text += f", {self.inserted} invalid fixes inserted"
        if self.unfilled:
            text += f", {self.unfilled} too long to fill"
        return text


def assign_epochs(fix_time_s: np.ndarray, sample_time_s: np.ndarray) -> np.ndarray:
    """Epoch of each sample: k with t_(k-1) < t <= t_k; 0 before the first fix, n after the last.

    `fix_time_s` must be sorted ascending (strictly, as `build_log` makes it).
    """
    return np.searchsorted(fix_time_s, sample_time_s, side="left").astype(np.int64)


def fill_gaps(fixes: Fixes, factor: float = GAP_FACTOR) -> tuple[Fixes, GapReport]:
    """Insert invalid fixes into gaps longer than `factor` x the median fix interval.

    A gap of length d with median interval m gets round(d / m) - 1 fixes spaced
    evenly (d / round(d / m) apart, within 25 % of m), so the epochs around the
    outage stay at the log's own rate. Inserted fixes have valid False, NaN
    speed/course/position and line 0 (no line of the input). At most
    max(MIN_GAP_BUDGET, GAP_BUDGET_PER_FIX x fixes) are inserted in all (never more
    than MAX_GAP_FIXES); a gap beyond what is left, in time order, stays unfilled.
    """
    t = fixes.time_s
    if t.size < 3:
        return fixes, GapReport(0, 0.0, 0, 0, float(np.diff(t)[0]) if t.size == 2 else math.nan)
    interval = np.diff(t)
    median = float(np.median(interval))
    gaps = np.flatnonzero(interval > factor * median)
    if not gaps.size:
        return fixes, GapReport(0, 0.0, 0, 0, median)
    counts = np.zeros(t.size, dtype=np.int64)  # invalid fixes inserted after fix i
    budget = min(MAX_GAP_FIXES, max(MIN_GAP_BUDGET, GAP_BUDGET_PER_FIX * t.size))
    unfilled = 0
    for i in gaps.tolist():
        n = max(1, round(interval[i] / median)) - 1
        if n > budget:
            unfilled += 1
            continue
        counts[i] = n
        budget -= n
    inserted = int(counts.sum())
    position = np.arange(t.size) + np.concatenate(([0], np.cumsum(counts)[:-1]))
    total = t.size + inserted
    new_t = np.empty(total)
    new_t[position] = t
    for i in np.flatnonzero(counts).tolist():
        n = int(counts[i])
        step = interval[i] / (n + 1)
        new_t[position[i] + 1 : position[i] + 1 + n] = t[i] + step * np.arange(1, n + 1)

    columns: dict[str, np.ndarray | None] = {"time_s": new_t}
    for column in dataclasses.fields(Fixes):  # every per-fix array, whatever Fixes holds
        values = getattr(fixes, column.name)
        if column.name == "time_s" or values is None:
            columns.setdefault(column.name, values)
            continue
        kind = values.dtype.kind
        fill = False if kind == "b" else 0 if kind in "iu" else math.nan  # line 0: no input line
        out_values = np.full(total, fill, dtype=values.dtype)
        out_values[position] = values
        columns[column.name] = out_values
    out = Fixes(**columns)
    report = GapReport(
        n_gaps=int(gaps.size),
        gap_s=float(interval[gaps].sum()),
        inserted=inserted,
        unfilled=unfilled,
        median_interval_s=median,
    )
    return out, report


def to_seconds(values: np.ndarray, scale: float) -> np.ndarray:
    """values x scale, as a division when 1/scale is a whole number (1 ms -> exactly 0.001 s)."""
    per_second = round(1.0 / scale)
    if per_second > 1 and math.isclose(per_second * scale, 1.0, rel_tol=1e-12):
        return values / float(per_second)
    return values * scale


def build_log(
    *,
    path: Path,
    format_name: str,
    fixes: FixColumns,
    sample_time: np.ndarray,
    counts: np.ndarray,
    diagnostics: list[Diagnostic],
    metadata: dict[str, str],
    counts_per_g: float,
    lines_read: int,
    time_scale: float = 1.0,
    fill: bool = True,
    sample_line: np.ndarray | None = None,
) -> Log:
    """Sort, de-duplicate and gap-fill the fixes, place the samples, and make the `Log`.

    `sample_time` (n,) and fix times are absolute times on one clock, in
    units of `time_scale` seconds (e.g. 1e-3 for milliseconds): the origin is
    subtracted in those units, exactly for integer times, and epochs are
    assigned there, before the conversion to seconds. `counts` (n, 3) are
    already in sensor counts; `sample_line` (n,) their line numbers, for the
    diagnostics of samples more than MAX_OUTSIDE_S outside the fixes, which are
    dropped. Raises LogFormatError when no fix or no sample is left.
    """
    if not len(fixes):
        raise LogFormatError("no GPS fix in the log: GPS is required", path)
    if not sample_time.size:
        raise LogFormatError("no accelerometer sample in the log", path)
    fix_time = np.asarray(fixes.time, dtype=np.float64)
    order = np.argsort(fix_time, kind="stable")
    line = np.asarray(fixes.line, dtype=np.int64)[order]
    fix_time = fix_time[order]
    out_of_order = int(np.count_nonzero(np.diff(order) < 0))
    keep = np.ones(fix_time.size, dtype=bool)
    keep[1:] = np.diff(fix_time) > 0
    if not keep.all():
        first_line = line.copy()  # line of the fix each duplicate repeats
        for i in range(1, fix_time.size):
            if not keep[i]:
                first_line[i] = first_line[i - 1]
        for i in np.flatnonzero(~keep).tolist():
            diagnostics.append(
                Diagnostic(
                    int(line[i]),
                    f"fix at the same time as an earlier fix: dropped (line {first_line[i]})",
                )
            )
    order, fix_time, line = order[keep], fix_time[keep], line[keep]
    t0 = float(fix_time[0])
    sample_time, counts = _drop_far_samples(
        np.asarray(sample_time, dtype=np.float64),
        np.asarray(counts, dtype=np.float64).reshape(-1, 3),
        sample_line,
        (t0, float(fix_time[-1])),
        float(time_scale),
        diagnostics,
    )
    if not sample_time.size:
        raise LogFormatError(
            f"no accelerometer sample within {MAX_OUTSIDE_S:g} s of the GPS fixes", path
        )

    def pick(values: list, dtype: type) -> np.ndarray:
        return np.asarray(values, dtype=dtype)[order]

    raw_fixes = Fixes(
        time_s=fix_time - t0,  # in the input's units until the end
        valid=pick(fixes.valid, bool),
        speed_kmh=pick(fixes.speed_kmh, np.float64),
        course_deg=pick(fixes.course_deg, np.float64),
        lat_deg=pick(fixes.lat_deg, np.float64),
        lon_deg=pick(fixes.lon_deg, np.float64),
        line=line,
        alt_m=pick(fixes.alt_m, np.float64),
    )
    if fill:
        final, gaps = fill_gaps(raw_fixes)
    else:
        final, gaps = raw_fixes, GapReport(0, 0.0, 0, 0, math.nan)

    sample_time = np.asarray(sample_time, dtype=np.float64) - t0
    time_scale = float(time_scale)
    counts = np.asarray(counts, dtype=np.float64).reshape(-1, 3)
    samples_sorted = bool(np.all(np.diff(sample_time) >= 0))
    if not samples_sorted:
        s_order = np.argsort(sample_time, kind="stable")
        sample_time, counts = sample_time[s_order], counts[s_order]
    epoch = assign_epochs(final.time_s, sample_time)
    if time_scale != 1.0:
        final = dataclasses.replace(final, time_s=to_seconds(final.time_s, time_scale))
        sample_time = to_seconds(sample_time, time_scale)
        gaps = dataclasses.replace(
            gaps,
            gap_s=gaps.gap_s * time_scale,
            median_interval_s=gaps.median_interval_s * time_scale,
        )

    metadata["fixes_in_log"] = str(len(raw_fixes))
    metadata["fixes_valid"] = str(int(np.count_nonzero(raw_fixes.valid)))
    if out_of_order:
        metadata["fixes_out_of_order"] = f"{out_of_order} (sorted by time)"
    metadata["gps_gaps"] = gaps.describe()
    if math.isfinite(gaps.median_interval_s) and gaps.median_interval_s > 0:
        metadata["gps_rate_hz"] = f"{1.0 / gaps.median_interval_s:.4g}"
    if sample_time.size > 1:
        step = float(np.median(np.diff(sample_time)))
        if step > 0:
            metadata["sample_rate_hz"] = f"{1.0 / step:.4g}"
    if not samples_sorted:
        metadata["samples_out_of_order"] = "sorted by time"
    before = int(np.count_nonzero(sample_time <= 0))
    after = int(np.count_nonzero(epoch == len(final)))
    metadata["samples_outside_fixes"] = (
        f"{before} at or before the first fix, {after} after the last"
    )
    diagnostics.sort(key=lambda d: d.line)
    return Log(
        path=str(path),
        format=format_name,
        fixes=final,
        accel=AccelSamples(counts=counts, time_s=sample_time, epoch=epoch),
        counts_per_g=counts_per_g,
        forward_axis="+x",
        metadata=metadata,
        diagnostics=tuple(diagnostics),
        lines_read=lines_read,
    )


def _drop_far_samples(
    sample_time: np.ndarray,
    counts: np.ndarray,
    sample_line: np.ndarray | None,
    fix_span: tuple[float, float],
    time_scale: float,
    diagnostics: list[Diagnostic],
) -> tuple[np.ndarray, np.ndarray]:
    """The samples within MAX_OUTSIDE_S of the fixes (times in the input's units)."""
    margin = MAX_OUTSIDE_S / time_scale
    first, last = fix_span
    far = ~((sample_time >= first - margin) & (sample_time <= last + margin))
    if not far.any():
        return sample_time, counts
    lines = np.zeros(sample_time.size, dtype=np.int64) if sample_line is None else sample_line
    for i in np.flatnonzero(far).tolist():
        side = "before the first" if sample_time[i] < first else "after the last"
        offset = abs(sample_time[i] - (first if sample_time[i] < first else last)) * time_scale
        diagnostics.append(Diagnostic(int(lines[i]), f"sample {offset:.3g} s {side} fix: dropped"))
    return sample_time[~far], counts[~far]


def check_counts_per_g(counts_per_g: float) -> float:
    """The `counts_per_g` option as a positive finite float (ConfigError otherwise)."""
    try:
        value = float(counts_per_g)
    except (TypeError, ValueError):
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise ConfigError(f"counts_per_g must be a positive number, not {counts_per_g!r}")
    return value


def speed_unit_name(unit: str) -> str | None:
    """'m/s', 'km/h', 'knots' or 'mph' for a unit as written (case, spaces ignored); else None."""
    text = unit.strip().lower().replace(" ", "")
    return _SPEED_ALIASES.get(text)


_SPEED_ALIASES = {
    "m/s": "m/s",
    "mps": "m/s",
    "ms": "m/s",
    "m/sec": "m/s",
    "meterspersecond": "m/s",
    "km/h": "km/h",
    "kmh": "km/h",
    "kph": "km/h",
    "km/hr": "km/h",
    "kmph": "km/h",
    "knots": "knots",
    "knot": "knots",
    "kn": "knots",
    "kt": "knots",
    "kts": "knots",
    "mph": "mph",
    "mi/h": "mph",
}
