"""Each outage scored on its own, and outages swept over a long log (METHOD.md section 7).

`metrics.outage_error` gives one number for all outage epochs together; a long log
with many outages needs each one scored separately, at fixed times into it (how
fast does the method drift?), and a summary over all of them per method.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from gpsg_viz.scoring.metrics import outage_error, outage_intervals

MARKS_S = (10, 30, 60)


@dataclass(frozen=True)
class OutageScore:
    """One outage of one method, against the withheld GPS speed (and fix).

    Speed errors are over the outage epochs that have both speeds; NaN if none has.
    Mark dicts hold only the marks the outage reaches with a value there (keys: seconds).
    """

    start_epoch: int  # first outage epoch
    end_epoch: int  # last outage epoch, inclusive
    start_s: float  # time of the first outage epoch
    duration_s: float  # time of the last outage epoch minus start_s
    rmse_kmh: float
    max_abs_kmh: float
    end_abs_kmh: float  # at the last outage epoch that has both speeds
    speed_error_at_kmh: dict[int, float]
    drift_m: float | None  # position error at the last outage epoch with one; None: no positions
    drift_at_m: dict[int, float]


def log_half_epoch_s(time_s: np.ndarray) -> float:
    """Half the median epoch interval: how far a mark may sit from the epoch that stands for it."""
    steps = np.diff(time_s)
    steps = steps[np.isfinite(steps) & (steps > 0)]
    return float(np.median(steps)) / 2.0 if steps.size else 0.0


def _mark_epochs(
    time_s: np.ndarray, first: int, last: int, marks_s: Sequence[int], half_epoch_s: float
) -> dict[int, int]:
    """For each mark t, the outage epoch closest to start + t, if within half an epoch."""
    window = time_s[first : last + 1]
    epochs = {}
    for mark in marks_s:
        target = time_s[first] + mark
        nearest = int(np.argmin(np.abs(window - target)))  # a tie goes to the earlier epoch
        if abs(window[nearest] - target) <= half_epoch_s + 1e-9:
            epochs[mark] = first + nearest
    return epochs


def score_single_outage(
    time_s: np.ndarray,
    speed_kmh: np.ndarray,
    truth_kmh: np.ndarray,
    start_epoch: int,
    end_epoch: int,
    position_error_m: np.ndarray | None = None,
    marks_s: Sequence[int] = MARKS_S,
    mark_epochs: dict[int, int] | None = None,
) -> OutageScore:
    """Score the outage over epochs start_epoch..end_epoch (inclusive).

    `mark_epochs`, the marks' epochs as `windows_marks` gives them (from the whole
    log's epoch interval), scores a slice of the log (a sweep's window) exactly as the
    whole log would be.

    For one replay per swept window: its epochs are those with start <= t <= end,
    as `epochs.outage_mask` has them (`np.flatnonzero(mask)[[0, -1]]`).
    A mark is left out where truth or speed (or the position error) is NaN there.
    """
    time = np.asarray(time_s, dtype=float)
    speed = np.asarray(speed_kmh, dtype=float)
    truth = np.asarray(truth_kmh, dtype=float)
    first, last = int(start_epoch), int(end_epoch)
    if not 0 <= first <= last < time.size:
        raise ValueError(f"outage epochs {first}..{last} outside 0..{time.size - 1}")

    mask = np.zeros(time.shape, dtype=bool)
    mask[first : last + 1] = True
    speed_error = outage_error(speed, truth, mask)
    marks = mark_epochs
    if marks is None:
        marks = _mark_epochs(time, first, last, marks_s, log_half_epoch_s(time))
    error_kmh = np.abs(speed - truth)
    speed_at = {t: float(error_kmh[k]) for t, k in marks.items() if np.isfinite(error_kmh[k])}

    drift_m: float | None = None
    drift_at: dict[int, float] = {}
    if position_error_m is not None:
        position = np.asarray(position_error_m, dtype=float)
        known = np.flatnonzero(np.isfinite(position[first : last + 1]))
        drift_m = float(position[first + known[-1]]) if known.size else math.nan
        drift_at = {t: float(position[k]) for t, k in marks.items() if np.isfinite(position[k])}

    return OutageScore(
        start_epoch=first,
        end_epoch=last,
        start_s=float(time[first]),
        duration_s=float(time[last] - time[first]),
        rmse_kmh=math.nan if speed_error is None else speed_error.rmse_kmh,
        max_abs_kmh=math.nan if speed_error is None else speed_error.max_abs_kmh,
        end_abs_kmh=math.nan if speed_error is None else speed_error.end_abs_kmh,
        speed_error_at_kmh=speed_at,
        drift_m=drift_m,
        drift_at_m=drift_at,
    )


def windows_marks(
    time_s: np.ndarray,
    firsts: Sequence[int],
    lasts: Sequence[int],
    half_epoch_s: float,
    marks_s: Sequence[int] = MARKS_S,
) -> list[dict[int, int]]:
    """Per window first..last, its marks' offsets in it: `_mark_epochs`' for many windows
    at once (a sweep's), the windows of one length stacked and each row given the same
    operations."""
    time = np.asarray(time_s, dtype=float)
    out: list[dict[int, int]] = [{} for _ in firsts]
    by_length: dict[int, list[int]] = {}
    for i, (first, last) in enumerate(zip(firsts, lasts, strict=True)):
        by_length.setdefault(last - first + 1, []).append(i)
    for length, rows in by_length.items():
        window = time[np.array([firsts[i] for i in rows])[:, None] + np.arange(length)]
        for mark in marks_s:
            target = window[:, 0] + mark
            nearest = np.argmin(np.abs(window - target[:, None]), axis=1)
            near_s = window[np.arange(len(rows)), nearest]
            within = np.abs(near_s - target) <= half_epoch_s + 1e-9
            kept = zip(np.flatnonzero(within).tolist(), nearest[within].tolist(), strict=True)
            for r, offset in kept:
                out[rows[r]][mark] = offset
    return out


def score_outages(
    time_s: np.ndarray,
    speed_kmh: np.ndarray,
    truth_kmh: np.ndarray,
    outage: np.ndarray,
    position_error_m: np.ndarray | None = None,
    marks_s: Sequence[int] = MARKS_S,
) -> list[OutageScore]:
    """One score per contiguous run of the outage mask, in time order.

    Windows whose epochs touch (no GPS epoch between them) are one run, hence one outage.
    """
    return [
        score_single_outage(time_s, speed_kmh, truth_kmh, first, last, position_error_m, marks_s)
        for first, last in outage_intervals(np.asarray(outage, dtype=bool))
    ]


@dataclass(frozen=True)
class ScoreSummary:
    """Mean and worst over all outages of one method; each mark over the outages that reach it."""

    outages: int
    mean_speed_error_at_kmh: dict[int, float]
    worst_speed_error_at_kmh: dict[int, float]
    mean_rmse_kmh: float  # over outages with an RMSE; NaN if none
    worst_rmse_kmh: float
    mean_drift_at_m: dict[int, float]
    worst_drift_at_m: dict[int, float]
    mean_end_abs_kmh: float = math.nan  # error at each outage's last scored epoch
    worst_end_abs_kmh: float = math.nan


def sweep_outages(
    duration_s: float,
    every_s: float,
    length_s: float,
    first_s: float | None = None,
    allow_overlap: bool = False,
) -> list[tuple[float, float]]:
    """(start, end) outages of `length_s`, one every `every_s`, that fit inside the log.

    `duration_s` is the log's length (time of its last fix; times start at 0).
    The first starts at `first_s`, by default `every_s`: the method then gets one full
    period of GPS (bias window, start, first corrections) before it loses the GPS.
    Outages run while start + length <= duration_s.

    Raises ValueError unless every_s > length_s or `allow_overlap`: overlapping or
    touching windows (touching ones share their end epoch, `outage_mask` being
    inclusive) would merge into one outage in a single mask. In one mask, windows
    also merge when less than an epoch of GPS separates them; a caller that replays
    each window alone (`gpsg_viz.pipeline.sweep`) may allow overlap.
    """
    start0_s = every_s if first_s is None else first_s
    values = {"duration_s": duration_s, "every_s": every_s, "length_s": length_s}
    values["first_s"] = start0_s
    if not all(math.isfinite(v) for v in values.values()):
        raise ValueError(f"sweep_outages: non-finite argument in {values}")
    if length_s <= 0 or start0_s < 0:
        raise ValueError(f"sweep_outages: need length_s > 0 and first_s >= 0, got {values}")
    if every_s <= 0:
        raise ValueError(f"sweep_outages: need every_s > 0, got {values}")
    if every_s <= length_s and not allow_overlap:
        raise ValueError(
            f"outages every {every_s:g} s of {length_s:g} s would overlap or touch and merge "
            "into one; need every_s > length_s"
        )
    count = math.floor((duration_s - length_s - start0_s) / every_s + 1e-9) + 1
    return [(start0_s + i * every_s, start0_s + i * every_s + length_s) for i in range(count)]
