"""The calibrations a replay needs, causal: each learns from the log before a given time.

Each is built from its parameters (a frozen dataclass) and `fit` computes its estimate,
pure, as the methods are (base.py): the forward axis (given, or estimated with the lag),
the GPS lag, the bias, the road grade; the standstill detector is standstill.py's. A
device in a car has only the past: online.py refits them as the drive goes, and
whatever a method uses inside an outage comes from before it began;
`tests/test_causal.py` holds them to it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from gpsg_viz.calibration.bias import BiasEstimate, least_squares_bias, stationary_bias
from gpsg_viz.calibration.grade.altitude import (
    GradeEstimate,
    estimate_grade,
    grade_correction_counts,
)
from gpsg_viz.calibration.gyro_rates import RateIntegral
from gpsg_viz.calibration.lag import (
    LAG_STEP_S,
    IntegralGrid,
    LagEstimate,
    estimate_gps_lag_from_grid,
)
from gpsg_viz.calibration.orientation import (
    LATERAL_COURSE,
    LATERAL_TRACK,
    LATERAL_YAW,
    ForwardAxis,
    estimate_forward_and_lag,
    estimate_forward_axis,
    fit_rotation,
    lateral_ms2,
    parse_forward,
    prepare_rotation,
    project,
    yaw_lateral_ms2,
)
from gpsg_viz.calibration.samples import SpreadSums, shift_gps
from gpsg_viz.logs.model import Log
from gpsg_viz.scoring.position import track_course_deg
from gpsg_viz.units import GRAVITY_MS2

MAX_LAG_SEARCH_S = 10.0  # the longest GPS lag searched for, with history enough
MAX_GRADE_SIGMA = 0.005  # a grade estimate is applied only when known to 0.5 % (1 sigma)
BACKFILL_MAX_M = 600.0  # the first confident grade stands for the start if it comes this soon


def forward_pass(log: Log, vector: np.ndarray | None) -> tuple[IntegralGrid | None, SpreadSums]:
    """One pass over the raw samples, block by block (a long log keeps them on disk):
    each epoch's per-axis sums and spread (the car's vibration; the sums give the
    epoch's mean reading, which any forward axis projects) and, where `vector` is
    given, the running integral of the forward acceleration for the lag estimate."""
    spread = SpreadSums(len(log.fixes))
    grid = IntegralGrid(LAG_STEP_S) if vector is not None else None
    to_ms2 = GRAVITY_MS2 / log.counts_per_g
    for block in log.accel.blocks():
        spread.add(block.counts, block.epoch)
        if grid is not None:
            forward = project(block.counts, vector) * to_ms2
            ok = np.isfinite(block.time_s) & np.isfinite(forward)
            grid.add(*((block.time_s, forward) if ok.all() else (block.time_s[ok], forward[ok])))
    return grid, spread


def lag_search_s(history_s: float, joint: bool = False) -> float:
    """The lag search fits the history: a quarter of it (an eighth where the forward axis
    is fitted with it, `joint`), between 1 s and 10 s.

    A 10 s search needs fix intervals 10 s after the first sample, so on 20 s of
    history it found too few pairs and fell back to 0. Where the axis is fitted at
    every candidate too (a phone), a quarter was still too much: a long candidate is
    judged on fewer intervals, and two free axis components fit those better, so a
    long lag won on short histories (trip2 at 35 s: 8.06 s, where every refit from 48 s
    on finds 0.3 s). An eighth keeps seven eighths of the history in each candidate's
    fit. With the axis given, a quarter finds the thesis device's 5 s lag from 20 s of
    history on, as the shipped sample's first windows need.
    """
    return float(np.clip(history_s / (8.0 if joint else 4.0), 1.0, MAX_LAG_SEARCH_S))


def calibration_gps_kmh(log: Log, end_s: float, withheld: np.ndarray | None = None) -> np.ndarray:
    """The GPS speed of each fix as reported, NaN where invalid, withheld or from `end_s`
    on: what the calibrations may learn from (never the withheld fixes, nor any after)."""
    fixes = log.fixes
    seen = fixes.valid & (fixes.time_s < end_s)
    if withheld is not None:
        seen &= ~withheld
    return np.where(seen, fixes.speed_kmh, np.nan)


def history_s(log: Log, end_s: float) -> float:
    """How much of the log lies before `end_s`, s."""
    return max(0.0, min(end_s, float(log.fixes.time_s[-1])) - float(log.fixes.time_s[0]))


@dataclass(frozen=True)
class LagCalibration:
    """The GPS lag, searched over what the history fits (`lag_search_s`)."""

    def fit(
        self, log: Log, grid: IntegralGrid, end_s: float, withheld: np.ndarray | None = None
    ) -> LagEstimate:
        """The lag from the fixes before `end_s` the methods saw, and the samples' `grid`
        (the grid may run past `end_s`: only intervals between those fixes are read)."""
        return estimate_gps_lag_from_grid(
            log.fixes.time_s,
            calibration_gps_kmh(log, end_s, withheld),
            grid,
            lag_search_s(history_s(log, end_s)),
        )


@dataclass(frozen=True)
class ForwardCalibration:
    """The forward unit vector: `axis` given (+x, -y, a vector; None: the log's), or
    estimated for `auto`, jointly with the lag when `gps_lag_s` is None."""

    axis: str | None = None
    gps_lag_s: float | None = None

    def fit(
        self, log: Log, end_s: float, withheld: np.ndarray | None = None
    ) -> tuple[np.ndarray, ForwardAxis | None, LagEstimate | None]:
        """(vector, the estimate or None when given, the joint lag estimate or None), from
        the log before `end_s` (gravity too: the mean reading of those samples).

        An estimate that is not reliable falls back to the log's own axis; the caller warns.
        """
        given = parse_forward(self.axis or log.forward_axis)
        if given is not None:
            return given, None, None
        sample_time_s, sample_counts = log.accel.time_s, log.accel.counts
        if math.isfinite(end_s):
            before = sample_time_s < end_s
            sample_time_s, sample_counts = sample_time_s[before], sample_counts[before]
        args = (
            log.fixes.time_s,
            calibration_gps_kmh(log, end_s, withheld),
            sample_time_s,
            sample_counts,
            log.counts_per_g,
        )
        if self.gps_lag_s is None:
            search_s = lag_search_s(history_s(log, end_s), joint=True)
            forward, lag = estimate_forward_and_lag(*args, max_lag_s=search_s)
        else:
            forward, lag = estimate_forward_axis(*args, gps_lag_s=self.gps_lag_s), None
        if forward.reliable:
            return forward.vector, forward, lag
        fallback = log.forward_axis if log.forward_axis != "auto" else "+x"
        return parse_forward(fallback), forward, None


@dataclass(frozen=True)
class RotationCalibration:
    """The forward axis of the Kalman filter: the rotation that maps GPS's horizontal
    acceleration (forward and lateral) onto the accelerometer's (orientation.py,
    estimate_forward_rotation), at the lag found with the shared axis.

    The thesis's methods keep the regression axis (ForwardCalibration), so their
    figures stay those of the issues that introduced it; the filter takes this one
    because on a history without turns the regression's axis is off by tens of degrees.
    """

    def fit(
        self, log: Log, end_s: float, lag_s: float, yaw: RateIntegral | None = None
    ) -> ForwardAxis:
        """From the log before `end_s` only: samples, speeds and positions (the course),
        and the gyroscope's yaw where `yaw` is its integral (the lateral acceleration from
        it: orientation.yaw_lateral_ms2), where the fit on it leaves the accelerometer's
        readings no further from GPS's acceleration than the fit on the course: a
        gyroscope read on other axes or in another unit is not taken (on trip2 and
        sample_trip its axes permuted misfit 0.68 and 0.60 m/s^2 against the bearings'
        0.57 and 0.48, in deg/s 25 and 23)."""
        fixes = log.fixes
        gps_kmh = calibration_gps_kmh(log, end_s)
        seen = np.isfinite(gps_kmh)
        course, centred, lateral_from = fixes.course_deg, False, LATERAL_COURSE
        if not np.isfinite(np.where(seen, course, np.nan)).any():  # phones: from the track
            lat = np.where(seen, fixes.lat_deg, np.nan)
            lon = np.where(seen, fixes.lon_deg, np.nan)
            course, centred, lateral_from = track_course_deg(lat, lon), True, LATERAL_TRACK
        course = np.where(seen, course, np.nan)
        lateral = lateral_ms2(fixes.time_s, gps_kmh, course, centred)
        sample_time_s, sample_counts = log.accel.time_s, log.accel.counts
        if math.isfinite(end_s):
            before = sample_time_s < end_s
            sample_time_s, sample_counts = sample_time_s[before], sample_counts[before]
        samples = prepare_rotation(
            fixes.time_s, gps_kmh, sample_time_s, sample_counts, log.counts_per_g
        )
        if isinstance(samples, ForwardAxis):  # nothing to fit: why
            return replace(samples, lateral=lateral_from)
        axis = replace(fit_rotation(samples, lateral, lag_s), lateral=lateral_from)
        if yaw is None:
            return axis
        # the rate about the mean reading over the lag-shifted intervals the fit takes the
        # accelerometer's means over
        rate = yaw.mean_rates(fixes.time_s - lag_s)[1:] @ samples.gravity
        turned = yaw_lateral_ms2(gps_kmh, rate, lateral)
        # the gyroscope's, unless it explains the accelerometer worse than the course: its
        # axes are not the accelerometer's, or its unit is not what the log says
        gyro_axis = replace(fit_rotation(samples, turned, lag_s), lateral=LATERAL_YAW)
        if not math.isfinite(gyro_axis.residual_ms2):  # (no fit on it: NaN)
            return axis
        return axis if gyro_axis.residual_ms2 > axis.residual_ms2 else gyro_axis


@dataclass(frozen=True)
class BiasCalibration:
    """The bias given, else the stationary window's, else the least-squares one (bias.py)."""

    given_counts: float | None = None
    stationary_max_kmh: float = 0.5  # GPS speed at or below this counts as standing
    stationary_steady_counts: float = 3.0  # the window ends when an epoch leaves mean +- this

    def fit(
        self,
        accel: np.ndarray,
        gps_seen: np.ndarray,
        time_s: np.ndarray,
        start: int,
        counts_per_g: float,
    ) -> BiasEstimate:
        if self.given_counts is not None:
            return BiasEstimate(float(self.given_counts), start, start - 1, how="given")
        stationary = stationary_bias(
            accel, gps_seen, start, self.stationary_max_kmh, self.stationary_steady_counts
        )
        if stationary.how != "none":
            return stationary
        fitted = least_squares_bias(accel, gps_seen, time_s, start, counts_per_g)
        return fitted if fitted is not None else stationary


@dataclass(frozen=True)
class GradeCalibration:
    """Road grade: its source (`mode`: auto, baro, gyro, gps, off) and, from GPS altitude,
    the estimate and the counts it takes off the forward axis."""

    mode: str = "auto"
    max_sigma: float = MAX_GRADE_SIGMA
    backfill_max_m: float = BACKFILL_MAX_M

    def source(self, log: Log) -> str:
        """The grade source used: `auto` is the barometer where the log has one, else the
        gyroscope (grade/gyro.py; each refit keeps it only where the history says it
        takes out more of the bias's wander than it adds, prepare.build_inputs), else GPS
        altitude on logs of the native format (where it helps: the simulated hills) and
        none on phone logs (their GPS altitude wanders by metres: it made things worse on
        the iPhone drives, benchmarks/real_scores.py). A source the log lacks is none."""
        has_baro = log.barometer is not None and len(log.barometer) > 0
        has_gyro = log.gyro is not None and len(log.gyro) > 1
        alt = log.fixes.alt_m
        has_alt = alt is not None and bool(np.isfinite(alt).any())
        mode = self.mode
        if mode == "auto":
            mode = "baro" if has_baro else "gyro" if has_gyro else "off"
            mode = "gps" if mode == "off" and log.format == "native" else mode
        lacking = {"baro": not has_baro, "gyro": not has_gyro, "gps": not has_alt}
        return "off" if lacking.get(mode, False) else mode

    def fit(
        self, log: Log, gps_kmh: np.ndarray, outage: np.ndarray, lag_s: float
    ) -> GradeEstimate | None:
        """Grade from the GPS altitude the methods may see (None: the log has no altitude)."""
        alt = log.fixes.alt_m
        if alt is None or not np.isfinite(alt).any():
            return None
        alt_seen = np.where(outage, np.nan, shift_gps(log.fixes.time_s, alt, lag_s))
        return estimate_grade(log.fixes.time_s, np.where(outage, np.nan, gps_kmh), alt_seen)

    def counts(
        self, grade: GradeEstimate, counts_per_g: float, history_end_epoch: int = 0
    ) -> np.ndarray:
        """Counts that gravity adds to the forward axis on the estimated grade, per epoch.

        Only estimates known to better than `max_sigma` are applied (a wrong grade costs
        more than none: the integrator carries it through every outage). For a bias
        refitted at `history_end_epoch`, the epochs before the first such estimate
        take it too when it came before that epoch and within `backfill_max_m` of
        travel: the stationary bias is measured on that slope, and leaving it in would
        count the slope twice once it is known. The methods' own counts (epoch 0) are
        never carried back: at an epoch, a device knows only the grade so far.
        """
        confident = np.isfinite(grade.grade) & (grade.sigma <= self.max_sigma)
        values = np.where(confident, grade.grade, 0.0)
        first = np.flatnonzero(confident)
        if (
            first.size
            and grade.distance_m[first[0]] <= self.backfill_max_m
            and first[0] < history_end_epoch
        ):
            values[: first[0]] = values[first[0]]
        return grade_correction_counts(values, counts_per_g)


def baro_per_epoch(log: Log) -> np.ndarray:
    """The barometric height at each fix: the last sample at or before it (causal)."""
    baro = log.barometer
    fix_t = log.fixes.time_s
    last = np.searchsorted(baro.time_s, fix_t + 1e-9, side="right") - 1
    height = baro.height_m[np.clip(last, 0, len(baro) - 1)]
    return np.where(last >= 0, height, np.nan)
