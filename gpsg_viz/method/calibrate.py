"""The calibrations a replay needs, causal: each learns from the log before the first outage.

Each is built from its parameters (a frozen dataclass) and `fit` computes its estimate,
pure, as the methods are (base.py): the forward axis (given, or estimated with the lag),
the GPS lag, the bias, the road grade; the standstill detector is standstill.py's. A
device in a car has only the past, so whatever a method uses inside an outage comes
from before it began (`history_end_s`); `tests/test_causal.py` holds them to it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from gpsg_viz.logs.model import Log
from gpsg_viz.method.bias import BiasEstimate, least_squares_bias, stationary_bias
from gpsg_viz.method.epochs import SpreadSums, epoch_sums, means_of, shift_gps
from gpsg_viz.method.grade import GradeEstimate, estimate_grade, grade_correction_counts
from gpsg_viz.method.lag import (
    LAG_STEP_S,
    IntegralGrid,
    LagEstimate,
    estimate_gps_lag_from_grid,
)
from gpsg_viz.method.orientation import (
    ForwardAxis,
    estimate_forward_and_lag,
    estimate_forward_axis,
    estimate_forward_rotation,
    lateral_ms2,
    parse_forward,
    project,
)
from gpsg_viz.method.position import track_course_deg
from gpsg_viz.units import GRAVITY_MS2

if TYPE_CHECKING:
    from gpsg_viz.config import ReplayConfig

MAX_LAG_SEARCH_S = 10.0  # the longest GPS lag searched for, with history enough
MAX_GRADE_SIGMA = 0.005  # a grade estimate is applied only when known to 0.5 % (1 sigma)
BACKFILL_MAX_M = 600.0  # the first confident grade stands for the start if it comes this soon


def forward_pass(
    log: Log,
    vector: np.ndarray,
    lag_grid: bool,
    history_end_s: float = math.inf,
    others: tuple[np.ndarray, ...] = (),
) -> tuple[np.ndarray, IntegralGrid | None, SpreadSums, tuple[np.ndarray, ...]]:
    """One pass over the raw samples, block by block (a long log keeps them on disk):
    the mean forward counts of each epoch (NaN for none), the spread of each epoch's
    samples (the car's vibration) and, for the lag estimate, the integral of the
    forward acceleration over the samples before `history_end_s`.

    Last, the epoch means along each of `others` (more forward vectors: the filter's),
    from the same pass."""
    n_epochs = len(log.fixes)
    sums, counts = np.zeros(n_epochs), np.zeros(n_epochs, dtype=np.int64)
    other_sums = [np.zeros(n_epochs) for _ in others]
    spread = SpreadSums(n_epochs)
    grid = IntegralGrid(LAG_STEP_S) if lag_grid else None
    to_ms2 = GRAVITY_MS2 / log.counts_per_g
    for block in log.accel.blocks():
        forward = project(block.counts, vector)
        block_sums, block_counts = epoch_sums(forward, block.epoch, n_epochs)
        sums += block_sums
        counts += block_counts
        for total, other in zip(other_sums, others, strict=True):
            total += epoch_sums(project(block.counts, other), block.epoch, n_epochs)[0]
        spread.add(block.counts, block.epoch)
        if grid is not None:
            forward *= to_ms2
            ok = np.isfinite(block.time_s) & np.isfinite(forward) & (block.time_s < history_end_s)
            grid.add(*((block.time_s, forward) if ok.all() else (block.time_s[ok], forward[ok])))
    other_means = tuple(means_of(total, counts) for total in other_sums)
    return means_of(sums, counts), grid, spread, other_means


def history_end_s(config: ReplayConfig) -> float:
    """Calibrations learn from the log before this time only: the first outage's start.

    A device in a car has only the past: whatever a method uses inside an outage
    (bias, lag, forward axis, gravity, grade) must come from before it began.
    """
    return min((outage.start_s for outage in config.outages), default=math.inf)


def lag_search_s(history_s: float) -> float:
    """The lag search fits the history: a quarter of it, between 1 s and 10 s.

    A 10 s search needs fix intervals 10 s after the first sample, so on 20 s of
    history it found too few pairs and fell back to 0.
    """
    return float(np.clip(history_s / 4.0, 1.0, MAX_LAG_SEARCH_S))


def calibration_gps_kmh(log: Log, end_s: float) -> np.ndarray:
    """The GPS speed of each fix as reported, NaN where invalid or from `end_s` on:
    what the calibrations may learn from (never the withheld fixes, nor any after)."""
    fixes = log.fixes
    return np.where(fixes.valid & (fixes.time_s < end_s), fixes.speed_kmh, np.nan)


def estimate_lag(log: Log, grid: IntegralGrid, end_s: float) -> LagEstimate:
    """The GPS lag from the fixes the calibrations may see, over the lag range the history fits."""
    history_s = min(end_s, log.duration_s)
    return estimate_gps_lag_from_grid(
        log.fixes.time_s, calibration_gps_kmh(log, end_s), grid, lag_search_s(history_s)
    )


@dataclass(frozen=True)
class LagCalibration:
    """The GPS lag, searched over what the history fits (`lag_search_s`)."""

    def fit(self, log: Log, grid: IntegralGrid, end_s: float) -> LagEstimate:
        return estimate_lag(log, grid, end_s)


@dataclass(frozen=True)
class ForwardCalibration:
    """The forward unit vector: `axis` given (+x, -y, a vector; None: the log's), or
    estimated for `auto`, jointly with the lag when `gps_lag_s` is None."""

    axis: str | None = None
    gps_lag_s: float | None = None

    def fit(
        self, log: Log, end_s: float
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
            calibration_gps_kmh(log, end_s),
            sample_time_s,
            sample_counts,
            log.counts_per_g,
        )
        if self.gps_lag_s is None:
            search_s = lag_search_s(min(end_s, log.duration_s))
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

    def fit(self, log: Log, end_s: float, lag_s: float) -> ForwardAxis:
        """From the log before `end_s` only: samples, speeds and positions (the course)."""
        fixes = log.fixes
        gps_kmh = calibration_gps_kmh(log, end_s)
        seen = np.isfinite(gps_kmh)
        course, centred = fixes.course_deg, False
        if not np.isfinite(np.where(seen, course, np.nan)).any():  # phones: from the track
            lat = np.where(seen, fixes.lat_deg, np.nan)
            lon = np.where(seen, fixes.lon_deg, np.nan)
            course, centred = track_course_deg(lat, lon), True
        course = np.where(seen, course, np.nan)
        lateral = lateral_ms2(fixes.time_s, gps_kmh, course, centred)
        sample_time_s, sample_counts = log.accel.time_s, log.accel.counts
        if math.isfinite(end_s):
            before = sample_time_s < end_s
            sample_time_s, sample_counts = sample_time_s[before], sample_counts[before]
        return estimate_forward_rotation(
            fixes.time_s,
            gps_kmh,
            lateral,
            sample_time_s,
            sample_counts,
            log.counts_per_g,
            gps_lag_s=lag_s,
        )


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
    """Road grade: its source (`mode`: auto, baro, gps, off) and, from GPS altitude, the
    estimate and the counts it takes off the forward axis."""

    mode: str = "auto"
    max_sigma: float = MAX_GRADE_SIGMA
    backfill_max_m: float = BACKFILL_MAX_M

    def source(self, log: Log) -> str:
        """The grade source used: `auto` is the barometer where the log has one, else GPS
        altitude on logs of the native format (where it helps: the simulated hills) and
        none on phone logs (their GPS altitude wanders by metres: it made things worse on
        the iPhone drives, benchmarks/real_scores.py). A source the log lacks is none."""
        has_baro = log.barometer is not None and len(log.barometer) > 0
        alt = log.fixes.alt_m
        has_alt = alt is not None and bool(np.isfinite(alt).any())
        mode = self.mode
        if mode == "auto":
            mode = "baro" if has_baro else "gps" if log.format == "native" else "off"
        if (mode == "baro" and not has_baro) or (mode == "gps" and not has_alt):
            return "off"
        return mode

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
        self, grade: GradeEstimate, counts_per_g: float, history_end_epoch: int | None = None
    ) -> np.ndarray:
        """Counts that gravity adds to the forward axis on the estimated grade, per epoch.

        Only estimates known to better than `max_sigma` are applied (a wrong grade costs
        more than none: the integrator carries it through every outage). The epochs
        before the first such estimate take it too when it comes within
        `backfill_max_m` of travel: the stationary bias is measured on that slope, and
        leaving the start uncorrected would count the slope twice once it is known.
        Only an estimate made before `history_end_epoch` is carried back (causal).
        """
        confident = np.isfinite(grade.grade) & (grade.sigma <= self.max_sigma)
        values = np.where(confident, grade.grade, 0.0)
        first = np.flatnonzero(confident)
        if (
            first.size
            and grade.distance_m[first[0]] <= self.backfill_max_m
            and (history_end_epoch is None or first[0] < history_end_epoch)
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
