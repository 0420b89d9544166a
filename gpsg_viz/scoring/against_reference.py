"""A reference speed put on the log's epochs, and any method's speed scored against it.

The reference (truth CSV, OBD-II, a plain CSV: gpsg_viz/logs/reference_file.py) runs on
its own clock. `offset_s` is that clock's reading at the log's time 0, so the
reference at log epoch t is the reference at `t + offset_s`:

- clock "log": offset 0, given;
- clock "epoch_ms" (Unix seconds) with the log's start in Unix seconds: that start is
  the first guess. Loggers write their time of day in UTC or in local time without
  saying which (the iPhone CSV has local wall clock, its OBD log UTC ms), so the guess
  may be whole quarter-hours off: every guess + k * 15 min (|k| <= 14 h) is searched
  within +-SEARCH_WINDOW_S;
- clock "epoch_ms" without a log start, or clock "seconds": every offset at which the
  two overlap by at least half the shorter of them, coarse first, then finely.

Each search maximises the Pearson correlation of the reference speed with the GPS
speed at the epochs where both exist, in OFFSET_STEP_S steps. The correlation of the
speeds themselves (not of their changes) is what a human checks by eye, and stops
(both near 0) anchor it.
"""

from __future__ import annotations

import datetime as dt
import math
from dataclasses import dataclass

import numpy as np

from gpsg_viz.logs.reference_file import ReferenceSpeed

MAX_GAP_S = 2.0  # reference samples further apart than this: no speed in between
SEARCH_WINDOW_S = 30.0  # how far a clock may be off around its guess
OFFSET_STEP_S = 0.05
ZONE_STEP_S = 900.0  # time zones differ from UTC by whole quarter-hours
MAX_ZONE_S = 14 * 3600.0
COARSE_OFFSETS = 20_000  # offsets tried at most in the coarse pass of a whole-range search
MIN_OVERLAP_EPOCHS = 10
_BATCH_VALUES = 4_000_000  # offsets x epochs resampled at a time (memory)


@dataclass(frozen=True)
class AlignedReference:
    """The reference speed per log epoch and the clock offset that put it there."""

    speed_kmh: np.ndarray  # per epoch; NaN outside the reference or in its gaps > MAX_GAP_S
    offset_s: float  # reference clock at log time 0: reference time = log time + offset_s
    how: str  # "given", "log_start", "log_start_zone" (guess off by a time zone), "search"
    correlation: float  # of the reference with the GPS speed at offset_s; NaN if undefined
    guess_s: float  # the first guess of offset_s (NaN for a whole-range search)
    path: str = ""  # the reference's file, and what kind it is ("truth", "obd", "plain")
    kind: str = ""


@dataclass(frozen=True)
class SpeedError:
    """Error of a speed against the reference over the epochs where both exist; NaN if none."""

    rmse_kmh: float
    mean_abs_kmh: float
    max_abs_kmh: float
    max_abs_time_s: float  # when the largest error happened
    epochs: int


@dataclass(frozen=True)
class ReferenceScore:
    """A speed scored against the reference over the whole drive and inside the outages."""

    drive: SpeedError
    outage: SpeedError


def start_epoch_s(metadata: dict[str, str]) -> float | None:
    """The log's first fix in Unix seconds from its `start_time` metadata, or None.

    A start without a zone (the CSV reader writes the wall clock as the file has it)
    is taken as UTC; if it was local time, align_reference finds the zone.
    """
    text = metadata.get("start_time", "").strip()
    if not text:
        return None
    try:
        moment = dt.datetime.fromisoformat(text.replace("Z", "+00:00"))
    except ValueError:
        return None
    if moment.tzinfo is None:
        moment = moment.replace(tzinfo=dt.UTC)
    return moment.timestamp()


def resample(
    time_s: np.ndarray, speed_kmh: np.ndarray, at_s: np.ndarray, max_gap_s: float = MAX_GAP_S
) -> np.ndarray:
    """Speed linearly interpolated at `at_s` (any shape); NaN outside and in gaps > max_gap_s."""
    at = np.asarray(at_s, dtype=np.float64)
    if time_s.size == 0:
        return np.full(at.shape, np.nan)
    out = np.interp(at, time_s, speed_kmh)
    right = np.clip(np.searchsorted(time_s, at, side="right"), 1, max(1, time_s.size - 1))
    after, before = time_s[np.minimum(right, time_s.size - 1)], time_s[right - 1]
    inside = (at >= time_s[0]) & (at <= time_s[-1]) & (after - before <= max_gap_s)
    exact = (at == before) | (at == after)  # on a sample: known whatever the gaps around it
    return np.where(inside | exact, out, np.nan)


def correlations(
    reference: ReferenceSpeed,
    fix_time_s: np.ndarray,
    gps_kmh: np.ndarray,
    offsets_s: np.ndarray,
    min_epochs: int = MIN_OVERLAP_EPOCHS,
) -> np.ndarray:
    """Pearson correlation of reference and GPS speed at each offset; NaN below `min_epochs`."""
    fix_time = np.asarray(fix_time_s, dtype=np.float64)
    gps = np.asarray(gps_kmh, dtype=np.float64)
    offsets = np.asarray(offsets_s, dtype=np.float64)
    out = np.full(offsets.shape, np.nan)
    batch = max(1, _BATCH_VALUES // max(1, fix_time.size))
    for lo in range(0, offsets.size, batch):
        shifted = fix_time[None, :] + offsets[lo : lo + batch, None]
        ref = resample(reference.time_s, reference.speed_kmh, shifted)
        both = np.isfinite(ref) & np.isfinite(gps)[None, :]
        n = both.sum(axis=1)
        x = np.where(both, ref, 0.0)
        y = np.where(both, gps[None, :], 0.0)
        with np.errstate(invalid="ignore", divide="ignore"):
            mean_x = x.sum(axis=1) / n
            mean_y = y.sum(axis=1) / n
            dx = np.where(both, x - mean_x[:, None], 0.0)
            dy = np.where(both, y - mean_y[:, None], 0.0)
            r = (dx * dy).sum(axis=1) / np.sqrt((dx**2).sum(axis=1) * (dy**2).sum(axis=1))
        out[lo : lo + batch] = np.where((n >= min_epochs) & np.isfinite(r), r, np.nan)
    return out


def _best(
    reference: ReferenceSpeed, fix_time_s: np.ndarray, gps_kmh: np.ndarray, offsets_s: np.ndarray
) -> tuple[float, float]:
    """(offset, correlation) of the best-correlated offset; (NaN, NaN) if none is defined."""
    if offsets_s.size == 0:
        return math.nan, math.nan
    r = correlations(reference, fix_time_s, gps_kmh, offsets_s)
    if not np.isfinite(r).any():
        return math.nan, math.nan
    i = int(np.nanargmax(r))
    return float(offsets_s[i]), float(r[i])


def _steps(centre_s: float, half_width_s: float) -> np.ndarray:
    n = round(half_width_s / OFFSET_STEP_S)
    return centre_s + OFFSET_STEP_S * np.arange(-n, n + 1)


def _overlap_range(reference: ReferenceSpeed, fix_time_s: np.ndarray) -> tuple[float, float]:
    """The offsets at which reference and log overlap by half the shorter of them."""
    log_lo, log_hi = float(np.nanmin(fix_time_s)), float(np.nanmax(fix_time_s))
    ref_lo, ref_hi = float(reference.time_s[0]), float(reference.time_s[-1])
    need = 0.5 * min(log_hi - log_lo, ref_hi - ref_lo)
    return ref_lo - log_hi + need, ref_hi - log_lo - need


def _search_zones(
    reference: ReferenceSpeed, fix_time_s: np.ndarray, gps_kmh: np.ndarray, guess_s: float
) -> tuple[float, float, int]:
    """Best (offset, correlation, zone step k) over guess + k * ZONE_STEP_S +- the window."""
    lo, hi = _overlap_range(reference, fix_time_s)
    n_zones = round(MAX_ZONE_S / ZONE_STEP_S)
    best = (math.nan, math.nan, 0)
    for k in sorted(range(-n_zones, n_zones + 1), key=abs):  # UTC first: it wins a tie
        centre = guess_s + k * ZONE_STEP_S
        if centre + SEARCH_WINDOW_S < lo or centre - SEARCH_WINDOW_S > hi:
            continue
        offset, r = _best(reference, fix_time_s, gps_kmh, _steps(centre, SEARCH_WINDOW_S))
        if np.isfinite(r) and not r <= best[1]:
            best = (offset, r, k)
    return best


def _search_all(
    reference: ReferenceSpeed, fix_time_s: np.ndarray, gps_kmh: np.ndarray
) -> tuple[float, float]:
    """Best (offset, correlation) over every overlapping offset: coarse, then fine around it."""
    lo, hi = _overlap_range(reference, fix_time_s)
    if hi < lo:
        lo = hi = 0.5 * (lo + hi)
    step = max(0.5, (hi - lo) / COARSE_OFFSETS)
    coarse = np.arange(lo, hi + step / 2, step)
    centre, _ = _best(reference, fix_time_s, gps_kmh, coarse)
    if not math.isfinite(centre):
        return math.nan, math.nan
    return _best(reference, fix_time_s, gps_kmh, _steps(centre, 2 * step))


def align_reference(
    reference: ReferenceSpeed,
    fix_time_s: np.ndarray,
    gps_kmh: np.ndarray,
    log_start_epoch_s: float | None,
) -> AlignedReference:
    """The reference speed at the log's epochs, its clock offset found as the module says.

    `log_start_epoch_s`: the log's first fix in Unix seconds, when the log knows it
    (start_epoch_s(log.metadata)); used only for a reference on clock "epoch_ms".
    If no offset gives a correlation (flat speeds, no overlap), the guess is kept.
    """
    fix_time = np.asarray(fix_time_s, dtype=np.float64)
    gps = np.asarray(gps_kmh, dtype=np.float64)
    if fix_time.shape != gps.shape:
        raise ValueError("fix_time_s and gps_kmh differ in length")
    guess, how = math.nan, "search"
    if reference.clock == "log":
        offset, how, guess = 0.0, "given", 0.0
        correlation = float(correlations(reference, fix_time, gps, np.zeros(1))[0])
    elif fix_time.size == 0:
        offset, correlation = float(reference.time_s[0]), math.nan
    elif reference.clock == "epoch_ms" and log_start_epoch_s is not None:
        guess = float(log_start_epoch_s)
        offset, correlation, zone = _search_zones(reference, fix_time, gps, guess)
        how = "log_start_zone" if zone else "log_start"
        if not math.isfinite(offset):
            offset = guess
    else:
        offset, correlation = _search_all(reference, fix_time, gps)
        if not math.isfinite(offset):  # starts together
            offset = float(reference.time_s[0] - np.nanmin(fix_time))
    speed = resample(reference.time_s, reference.speed_kmh, fix_time + offset)
    return AlignedReference(
        speed, float(offset), how, correlation, guess, reference.path, reference.kind
    )


def _error(time_s: np.ndarray, error_kmh: np.ndarray, scored: np.ndarray) -> SpeedError:
    if not scored.any():
        return SpeedError(math.nan, math.nan, math.nan, math.nan, 0)
    error = np.abs(error_kmh[scored])
    worst = int(np.argmax(error))
    return SpeedError(
        rmse_kmh=float(np.sqrt(np.mean(error**2))),
        mean_abs_kmh=float(np.mean(error)),
        max_abs_kmh=float(error[worst]),
        max_abs_time_s=float(time_s[scored][worst]),
        epochs=int(scored.sum()),
    )


def score_against_reference(
    time_s: np.ndarray,
    speed_kmh: np.ndarray,
    reference_kmh: np.ndarray,
    outage: np.ndarray | None,
) -> ReferenceScore:
    """RMSE, mean and max absolute error of any speed (a method's, or the GPS itself)
    against the aligned reference, over the drive and inside the outage mask."""
    time = np.asarray(time_s, dtype=np.float64)
    speed = np.asarray(speed_kmh, dtype=np.float64)
    reference = np.asarray(reference_kmh, dtype=np.float64)
    mask = np.zeros(time.shape, bool) if outage is None else np.asarray(outage, dtype=bool)
    if not time.shape == speed.shape == reference.shape == mask.shape:
        raise ValueError("time_s, speed_kmh, reference_kmh and outage differ in length")
    both = np.isfinite(speed) & np.isfinite(reference)
    error = speed - reference
    return ReferenceScore(drive=_error(time, error, both), outage=_error(time, error, both & mask))
