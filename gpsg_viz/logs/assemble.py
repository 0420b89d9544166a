"""The one set of rules that turns a reader's fixes and samples into a `Log`, every format.

A reader parses; `assemble_fixes` then applies, in this order:

0. time: a fix more than timeline.MAX_FIX_GAP_S from the log's main group of
   fixes has a time that cannot be (a date years off, a clock that jumped): it is
   dropped with a diagnostic, wherever it is in the log (timeline.py; the native
   reader has done it already, in file order).
1. order: fixes sorted by time (stable); a fix at the same time as an earlier
   one is dropped with a diagnostic. (The native reader already refuses a fix
   that does not come after the one before it: its samples are placed by the
   fix they precede, so its fixes cannot be reordered.)
2. plausibility: a fix the receiver calls valid with a speed outside
   0-MAX_SPEED_KMH, or a position jump from the last valid fix that no car makes
   (MAX_SPEED_KMH over the time between them, plus MAX_JUMP_SLACK_M), is kept as
   an epoch without GPS (valid False, NaN speed, course, position, altitude),
   with a diagnostic.
3. gaps: real GPS outages are filled with invalid fixes at the log's rate (gaps.py).

`build_log` (the text readers, whose samples carry times) then places the
samples: the time origin is the first fix, samples are sorted by time, and a
sample at time t belongs to epoch k when t_(k-1) < t <= t_k (METHOD.md section 9):
at or before the first fix -> epoch 0, after the last -> len(fixes). The native
reader places its samples by file order and moves them with `EpochMap` when a
gap was filled. A gyroscope and an attitude (`VectorReadings`) are placed on the same
timeline (`place_vectors`): readings more than MAX_OUTSIDE_S outside the fixes dropped,
sorted by time, one reading a time.
"""

from __future__ import annotations

import dataclasses
import math
from array import array
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gpsg_viz.errors import LogFormatError
from gpsg_viz.logs.barometer import BaroReadings, place_barometer
from gpsg_viz.logs.gaps import GapReport, fill_gaps_placed
from gpsg_viz.logs.model import AccelSamples, Attitude, Diagnostic, Fixes, Gyroscope, Log
from gpsg_viz.logs.timeline import far_from_main, far_reason
from gpsg_viz.units import EARTH_RADIUS_M, KMH_PER_MS

MAX_SPEED_KMH = 500.0  # a "valid" fix faster than this is a receiver glitch
MAX_JUMP_SLACK_M = 1000.0  # position jump allowed on top of MAX_SPEED_KMH * dt
MAX_OUTSIDE_S = 3600.0  # a sample further than this before the first fix or after the last
# is corrupt (a flipped digit of its time): dropped with a diagnostic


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

    def as_fixes(self) -> Fixes:
        """The columns as `Fixes`, in the order read, times as read (absolute, any unit)."""
        return Fixes(
            time_s=np.asarray(self.time, dtype=np.float64),
            valid=np.asarray(self.valid, dtype=bool),
            speed_kmh=np.asarray(self.speed_kmh, dtype=np.float64),
            course_deg=np.asarray(self.course_deg, dtype=np.float64),
            lat_deg=np.asarray(self.lat_deg, dtype=np.float64),
            lon_deg=np.asarray(self.lon_deg, dtype=np.float64),
            line=np.asarray(self.line, dtype=np.int64),
            alt_m=np.asarray(self.alt_m, dtype=np.float64),
        )


@dataclass
class VectorReadings:
    """Readings of a vector sensor as read: time (the reader's units), `width` values, line.

    The gyroscope (3 rates, rad/s) and the attitude (a quaternion w, x, y, z) of the
    text readers; `source` says what they were read from (info shows it), `what` names
    them in the diagnostics ("gyroscope").
    """

    source: str
    what: str
    width: int = 3
    time: array = field(default_factory=lambda: array("d"))
    values: array = field(default_factory=lambda: array("d"))
    line: array = field(default_factory=lambda: array("q"))

    def add(self, time: float, values: list[float], line: int) -> None:
        self.time.append(time)
        self.values.extend(values)
        self.line.append(line)

    def __len__(self) -> int:
        return len(self.line)


@dataclass(frozen=True)
class EpochMap:
    """Where samples placed by the fix they precede go once gaps are filled (native reader).

    A sample of old epoch k (after fix k-1, up to fix k) takes the filled epoch
    its time falls in, between the epochs of those two fixes.
    """

    fix_time_s: np.ndarray  # the filled fixes' times
    low: np.ndarray  # (old fixes + 1,) per old epoch: the first filled epoch it may take
    high: np.ndarray  # ... and the last

    @classmethod
    def of(cls, position: np.ndarray, fix_time_s: np.ndarray) -> EpochMap:
        """From the place of each old fix among the filled ones (`gaps.fill_gaps_placed`)."""
        n, total = position.size, fix_time_s.size
        low = np.empty(n + 1, dtype=np.int64)
        low[0], low[n] = 0, total
        low[1:n] = position[:-1] + 1
        return cls(fix_time_s, low, np.append(position, total).astype(np.int64))

    def apply(self, epoch: np.ndarray, time_s: np.ndarray) -> np.ndarray:
        """The filled epochs of samples with these old epochs and times."""
        by_time = np.searchsorted(self.fix_time_s, time_s, side="left")
        return np.clip(by_time, self.low[epoch], self.high[epoch]).astype(np.int64)


@dataclass(frozen=True)
class Assembled:
    """The fixes of a log after the rules, and what the rules did."""

    fixes: Fixes  # ordered, checked, gaps filled; times from the first fix, the input's unit
    checked: Fixes  # the same before the gaps were filled: the log's own fixes
    gaps: GapReport
    first_time: float  # times of the first and the last fix as the reader gave them
    last_time: float
    out_of_order: int  # fixes read before an earlier one
    epochs: EpochMap | None  # for samples placed by file order; None when no gap was filled


def assemble_fixes(
    fixes: Fixes,
    diagnostics: list[Diagnostic],
    *,
    time_scale: float = 1.0,
    fill: bool = True,
    speed_label: str = "speed",
) -> Assembled:
    """Apply the rules (module docstring) to a reader's fixes, adding their diagnostics.

    `fixes.time_s` may be absolute and in any unit (`time_scale` seconds each);
    `speed_label` names the speed in the plausibility diagnostic ("RMC speed").
    """
    ordered, first, last, out_of_order = _ordered(
        _in_time(fixes, diagnostics, time_scale), diagnostics
    )
    checked = _plausible(ordered, diagnostics, float(time_scale), speed_label)
    if fill:
        filled, gaps, position = fill_gaps_placed(checked)
    else:
        filled, gaps, position = checked, GapReport(0, 0.0, 0, 0, math.nan), None
    epochs = None if position is None or not gaps.inserted else EpochMap.of(position, filled.time_s)
    return Assembled(filled, checked, gaps, first, last, out_of_order, epochs)


def _in_time(fixes: Fixes, diagnostics: list[Diagnostic], time_scale: float) -> Fixes:
    """The fixes without those whose time is far from the log's others (timeline.py)."""
    offset_s = far_from_main(fixes.time_s, time_scale)
    far = offset_s != 0
    if not far.any():
        return fixes
    for i in np.flatnonzero(far).tolist():
        diagnostics.append(Diagnostic(int(fixes.line[i]), far_reason(float(offset_s[i]))))
    return _take(fixes, np.flatnonzero(~far))


def _take(fixes: Fixes, index: np.ndarray) -> Fixes:
    """These fixes only, every per-fix column."""
    columns = {
        column.name: None if values is None else values[index]
        for column in dataclasses.fields(Fixes)
        for values in (getattr(fixes, column.name),)
    }
    return Fixes(**columns)


def _ordered(fixes: Fixes, diagnostics: list[Diagnostic]) -> tuple[Fixes, float, float, int]:
    """Fixes sorted by time, duplicates dropped, times from the first; its times; reorders."""
    fix_time = fixes.time_s
    if fix_time.size and np.all(np.diff(fix_time) > 0):  # in order already (native: always)
        t0 = float(fix_time[0])
        ordered = fixes if t0 == 0 else dataclasses.replace(fixes, time_s=fix_time - t0)
        return ordered, t0, float(fix_time[-1]), 0
    order = np.argsort(fix_time, kind="stable")
    line = fixes.line[order]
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
    order, fix_time = order[keep], fix_time[keep]
    t0 = float(fix_time[0])
    columns = {
        column.name: None if values is None else values[order]
        for column in dataclasses.fields(Fixes)
        if (values := getattr(fixes, column.name)) is not None or True
    }
    columns["time_s"] = fix_time - t0  # in the input's units until the end
    return Fixes(**columns), t0, float(fix_time[-1]), out_of_order


def _plausible(
    fixes: Fixes, diagnostics: list[Diagnostic], time_scale: float, speed_label: str
) -> Fixes:
    """The fixes with those the receiver calls valid but no car makes made invalid."""
    speed = fixes.speed_kmh
    with np.errstate(invalid="ignore"):
        bad_speed = fixes.valid & ~(np.isfinite(speed) & (speed >= 0) & (speed <= MAX_SPEED_KMH))
    reasons = {
        i: f"{speed_label} {speed[i]:g} km/h is not within 0-{MAX_SPEED_KMH:g}: taken as no fix"
        for i in np.flatnonzero(bad_speed).tolist()
    }
    reasons |= _jumps(fixes, fixes.valid & ~bad_speed, time_scale)
    if not reasons:
        return fixes
    rejected = np.zeros(len(fixes), dtype=bool)
    rejected[list(reasons)] = True
    for i in sorted(reasons):
        diagnostics.append(Diagnostic(int(fixes.line[i]), reasons[i]))

    def without(values: np.ndarray) -> np.ndarray:
        return np.where(rejected, math.nan, values)

    alt_m = fixes.alt_m
    if alt_m is not None:
        had_altitude = bool(np.isfinite(alt_m).any())
        alt_m = without(alt_m)
        if had_altitude and not np.isfinite(alt_m).any():
            alt_m = None  # its only altitudes were of fixes no car makes
    return dataclasses.replace(
        fixes,
        valid=fixes.valid & ~rejected,
        speed_kmh=without(fixes.speed_kmh),
        course_deg=without(fixes.course_deg),
        lat_deg=without(fixes.lat_deg),
        lon_deg=without(fixes.lon_deg),
        alt_m=alt_m,
    )


def _jumps(fixes: Fixes, candidate: np.ndarray, time_scale: float) -> dict[int, str]:
    """Candidate fixes whose position jumps from the last accepted one more than a car can.

    A fix without a position is still accepted (a speed without a position is a
    speed), and one after a fix without a latitude is not checked. Every pair is
    measured at once; only when one jumps are they walked in order, as a jump
    rejected changes what the next fix is measured from.
    """
    index = np.flatnonzero(candidate)
    if index.size < 2:
        return {}
    lat, lon, time_s = fixes.lat_deg, fixes.lon_deg, fixes.time_s
    with np.errstate(invalid="ignore"):
        jump_m, limit_m = _jump(
            lat[index[:-1]],
            lon[index[:-1]],
            time_s[index[:-1]],
            lat[index[1:]],
            lon[index[1:]],
            time_s[index[1:]],
            time_scale,
        )
        if not np.any(jump_m > limit_m):
            return {}
    reasons: dict[int, str] = {}
    previous = int(index[0])
    for i in index[1:].tolist():
        if not (math.isfinite(lat[i]) and math.isfinite(lon[i])):
            previous = i
            continue
        if math.isfinite(lat[previous]):
            jump, limit = _jump(
                lat[previous],
                lon[previous],
                time_s[previous],
                lat[i],
                lon[i],
                time_s[i],
                time_scale,
            )
            if jump > limit:
                dt_s = float((time_s[i] - time_s[previous]) * time_scale)
                reasons[i] = f"position jumps {jump / 1000:.1f} km in {dt_s:g} s: taken as no fix"
                continue
        previous = i
    return reasons


def _jump(lat0, lon0, t0, lat1, lon1, t1, time_scale: float):
    """(distance m, the most a car covers between the two fixes m), on local east/north."""
    north_m = np.radians(lat1 - lat0) * EARTH_RADIUS_M
    east_m = np.radians(lon1 - lon0) * EARTH_RADIUS_M * np.cos(np.radians(lat1))
    dt_s = (t1 - t0) * time_scale
    return np.hypot(north_m, east_m), MAX_SPEED_KMH / KMH_PER_MS * dt_s + MAX_JUMP_SLACK_M


def assign_epochs(fix_time_s: np.ndarray, sample_time_s: np.ndarray) -> np.ndarray:
    """Epoch of each sample: k with t_(k-1) < t <= t_k; 0 before the first fix, n after the last.

    `fix_time_s` must be sorted ascending (strictly, as `build_log` makes it).
    """
    return np.searchsorted(fix_time_s, sample_time_s, side="left").astype(np.int64)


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
    barometer: BaroReadings | None = None,
    gyro: VectorReadings | None = None,
    attitude: VectorReadings | None = None,
    accel_sign: float | None = None,
) -> Log:
    """The `Log` of a text reader: the rules on its fixes (`assemble_fixes`), its samples placed.

    `sample_time` (n,) and fix times are absolute times on one clock, in
    units of `time_scale` seconds (e.g. 1e-3 for milliseconds): the origin is
    subtracted in those units, exactly for integer times, and epochs are
    assigned there, before the conversion to seconds. `counts` (n, 3) are
    already in sensor counts; `sample_line` (n,) their line numbers, for the
    diagnostics of samples more than MAX_OUTSIDE_S outside the fixes, which are
    dropped. `barometer` readings, where the log has them, are placed on the
    same timeline (barometer.py), and so are the `gyro` and `attitude` readings
    (`place_vectors`); `accel_sign` is the accelerometer's sign convention where the
    format knows it (Gyroscope.accel_sign), else it is taken from the attitude where
    there is one. Raises LogFormatError when no fix or no sample is left.
    """
    if not len(fixes):
        raise LogFormatError("no GPS fix in the log: GPS is required", path)
    if not sample_time.size:
        raise LogFormatError("no accelerometer sample in the log", path)
    assembled = assemble_fixes(fixes.as_fixes(), diagnostics, time_scale=time_scale, fill=fill)
    raw_fixes, final, gaps = assembled.checked, assembled.fixes, assembled.gaps
    t0 = assembled.first_time
    sample_time, counts = _drop_far_samples(
        np.asarray(sample_time, dtype=np.float64),
        np.asarray(counts, dtype=np.float64).reshape(-1, 3),
        sample_line,
        (t0, assembled.last_time),
        float(time_scale),
        diagnostics,
    )
    if not sample_time.size:
        raise LogFormatError(
            f"no accelerometer sample within {MAX_OUTSIDE_S:g} s of the GPS fixes", path
        )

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
    if assembled.out_of_order:
        metadata["fixes_out_of_order"] = f"{assembled.out_of_order} (sorted by time)"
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
    baro = place_barometer(
        barometer,
        (t0, assembled.last_time),
        time_scale,
        MAX_OUTSIDE_S,
        diagnostics,
        metadata,
    )
    span = (t0, assembled.last_time, time_scale)
    placed_attitude = place_vectors(attitude, span, diagnostics, metadata)
    orientation = None
    if placed_attitude is not None:
        time_s, quaternion, source = placed_attitude
        quaternion = quaternion / np.linalg.norm(quaternion, axis=1, keepdims=True)
        orientation = Attitude(time_s, quaternion, source)
        found = accel_sign_of(orientation, sample_time, counts)
        if found is not None:
            if accel_sign is not None and found != accel_sign:
                metadata["accel_sign"] = (
                    f"{found:+g} by the attitude's up (the format says {accel_sign:+g})"
                )
            accel_sign = found
    placed_gyro = place_vectors(gyro, span, diagnostics, metadata)
    rates = None if placed_gyro is None else Gyroscope(*placed_gyro, accel_sign)
    diagnostics.sort(key=lambda d: d.line)
    return Log(
        path=str(path),
        format=format_name,
        fixes=final,
        accel=AccelSamples(counts=counts, time_s=sample_time, epoch=epoch),
        counts_per_g=counts_per_g,
        forward_axis="auto",  # a phone in a mount: nothing says which way is forward
        metadata=metadata,
        diagnostics=tuple(diagnostics),
        lines_read=lines_read,
        barometer=baro,
        gyro=rates,
        attitude=orientation,
    )


def place_vectors(
    readings: VectorReadings | None,
    span: tuple[float, float, float],
    diagnostics: list[Diagnostic],
    metadata: dict[str, str],
) -> tuple[np.ndarray, np.ndarray, str] | None:
    """The readings as (seconds since the first fix, values (n, width), source), or None.

    `span` is (first fix, last fix, time_scale) in the reader's units. A reading more
    than MAX_OUTSIDE_S outside the fixes has a corrupt time: dropped, with a diagnostic
    where its line has none yet (a CSV row's sample says it already). Sorted by time; a
    reading at the time of one before it is dropped (a repeated row), so the times
    increase strictly. Adds the `gyroscope` or `attitude` metadata entry.
    """
    if readings is None or not len(readings):
        return None
    first, last, time_scale = span
    time = np.frombuffer(readings.time, dtype=np.float64)
    values = np.frombuffer(readings.values, dtype=np.float64).reshape(-1, readings.width)
    line = np.frombuffer(readings.line, dtype=np.int64)
    margin = MAX_OUTSIDE_S / time_scale
    far = ~((time >= first - margin) & (time <= last + margin))
    if far.any():
        known = {d.line for d in diagnostics}
        for i in np.flatnonzero(far).tolist():
            if int(line[i]) not in known:
                reason = f"{readings.what} reading far outside the fixes: not used"
                diagnostics.append(Diagnostic(int(line[i]), reason))
        time, values = time[~far], values[~far]
    order = np.argsort(time, kind="stable")
    time, values = time[order], values[order]
    keep = np.ones(time.size, dtype=bool)
    keep[1:] = np.diff(time) > 0
    repeated = int(np.count_nonzero(~keep))
    time, values = time[keep], values[keep]
    if not time.size:
        return None
    time_s = to_seconds(time - first, time_scale)
    described = f"{readings.source}: {time_s.size} readings"
    if time_s.size > 1:
        described += f", {1.0 / float(np.median(np.diff(time_s))):.4g} Hz"
    if repeated:
        described += f" ({repeated} at the time of the one before: dropped)"
    metadata[readings.what] = described
    return time_s, values, readings.source


ACCEL_SIGN_MIN_AGREEMENT = 0.9  # mean cosine of the readings with the attitude's up


def accel_sign_of(
    attitude: Attitude, sample_time_s: np.ndarray, counts: np.ndarray
) -> float | None:
    """+1 where the accelerometer reads along the attitude's up (the specific force), -1
    where it reads against it (iOS), None where they do not agree that well: the mean
    cosine of each sample with the up of the attitude reading at or just after it."""
    norm = np.linalg.norm(counts, axis=1)
    usable = norm > 0
    if not usable.any() or not len(attitude):
        return None
    at = np.clip(np.searchsorted(attitude.time_s, sample_time_s[usable]), 0, len(attitude) - 1)
    up = attitude.up()[at]
    cosine = float(np.mean(np.einsum("ij,ij->i", up, counts[usable]) / norm[usable]))
    if cosine >= ACCEL_SIGN_MIN_AGREEMENT:
        return 1.0
    if cosine <= -ACCEL_SIGN_MIN_AGREEMENT:
        return -1.0
    return None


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
        diagnostics.append(
            Diagnostic(
                int(lines[i]), f"sample far outside the fixes ({offset:.3g} s {side} fix): dropped"
            )
        )
    return sample_time[~far], counts[~far]
