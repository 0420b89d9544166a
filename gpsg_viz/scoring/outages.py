"""Each outage scored on its own, and outages swept over a long log (METHOD.md section 7).

`metrics.outage_error` gives one number for all outage epochs together; a long log
with many outages needs each one scored separately, at fixed times into it (how
fast does the method drift?), and a summary over all of them per method.

Time into an outage is counted from its first withheld epoch. The epoch that stands
for t s in is the one nearest to that time, within half an epoch; where the outage's
fixes end before t but the outage itself lasts t s (a 30 s outage on a 1 Hz log whose
fixes fall at x.95 s has its last fix 29 s in), its last epoch: so every outage of
30 s has a 30 s mark, and a mean at 30 s is over all of them. An outage lasts from
the start of its window to its end (or the log's last fix, if sooner); where the
window is not known (a bare mask), from its first to its last epoch.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from gpsg_viz.scoring.metrics import outage_error, outage_intervals

MARKS_S = (10, 30, 60)
LENGTH_TOLERANCE_S = 1e-6  # a sweep's window ends 1e-6 s past its length, to take its last fix

OutageWindow = tuple[float, float | None]  # (start_s, end_s) with GPS withheld; None: to the end


@dataclass(frozen=True)
class OutageScore:
    """One outage of one method, against the withheld GPS speed (and fix).

    Speed errors are over the outage epochs that have both speeds; NaN if none has.
    Mark dicts hold only the marks the outage reaches with a value there (keys: seconds).
    `speed_error_by_s_kmh[s - 1]` is the error s s into the outage, for every whole second
    up to the last one with an epoch (None where there is no value): the error against
    time into the outage, each outage contributing at every second it lasts.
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
    speed_error_by_s_kmh: tuple[float | None, ...] = ()


def log_half_epoch_s(time_s: np.ndarray) -> float:
    """Half the median epoch interval: how far a mark may sit from the epoch that stands for it."""
    steps = np.diff(time_s)
    steps = steps[np.isfinite(steps) & (steps > 0)]
    return float(np.median(steps)) / 2.0 if steps.size else 0.0


def window_length_s(time_s: np.ndarray, window_s: OutageWindow) -> float:
    """How long an outage window lasts on this log: to its end, or the log's last fix if sooner."""
    start_s, end_s = window_s
    last_s = float(time_s[-1])
    return (last_s if end_s is None else min(float(end_s), last_s)) - float(start_s)


def second_epochs(
    time_s: np.ndarray,
    firsts: Sequence[int],
    lasts: Sequence[int],
    lengths_s: Sequence[float],
    half_epoch_s: float,
) -> np.ndarray:
    """Per outage firsts[i]..lasts[i] (epochs of the strictly ascending `time_s`) lasting
    lengths_s[i], the epoch that stands for each whole second s = 1, 2, ... into it (column
    s - 1; -1: none), one row an outage: the nearest to the first epoch's time + s within
    half an epoch (a tie to the earlier), else the last epoch where the fixes end before
    that time and s <= the length. The single outage's scoring and a sweep's stacked
    windows both take their marks from here, so they agree to the epoch."""
    time = np.asarray(time_s, dtype=float)
    first = np.asarray(firsts, dtype=np.int64)
    last = np.asarray(lasts, dtype=np.int64)
    length = np.asarray(lengths_s, dtype=float)
    # no second past the length can have an epoch within half an epoch of it
    reach = np.floor(length + half_epoch_s + LENGTH_TOLERANCE_S)
    width = int(max(reach.max(initial=0.0), 0.0))
    if not first.size or not width:
        return np.full((first.size, width), -1, dtype=np.int64)
    seconds = np.arange(1, width + 1)
    target = time[first][:, None] + seconds[None, :]
    after = np.searchsorted(time, target, side="left")  # the first epoch at or past the target
    lo = np.minimum(after - 1, last[:, None])  # >= first: the target is past the first epoch
    hi = np.minimum(after, last[:, None])
    lo_off = np.abs(time[lo] - target)
    hi_off = np.where(after <= last[:, None], np.abs(time[hi] - target), np.inf)
    nearest = np.where(hi_off < lo_off, hi, lo)
    within = np.minimum(lo_off, hi_off) <= half_epoch_s + 1e-9
    ended = (target > time[last][:, None]) & (
        seconds[None, :] <= length[:, None] + LENGTH_TOLERANCE_S
    )
    epochs = np.where(within, nearest, np.where(ended, last[:, None], -1))
    epochs[seconds[None, :] > reach[:, None]] = -1
    return epochs


def _seconds_dict(row: np.ndarray, base: int = 0) -> dict[int, int]:
    """One row of `second_epochs` as {second: epoch - base} where it has an epoch."""
    found = np.flatnonzero(row >= 0)
    return dict(zip((found + 1).tolist(), (row[found] - base).tolist(), strict=True))


def _mark_epochs(
    time_s: np.ndarray,
    first: int,
    last: int,
    marks_s: Sequence[int] | None,
    half_epoch_s: float,
    length_s: float | None = None,
) -> dict[int, int]:
    """For each mark t (every whole second where `marks_s` is None), the epoch that stands for
    it in the outage first..last lasting `length_s` (None: from its first to its last epoch)."""
    time = np.asarray(time_s, dtype=float)
    length = float(time[last] - time[first]) if length_s is None else length_s
    found = _seconds_dict(second_epochs(time, [first], [last], [length], half_epoch_s)[0])
    if marks_s is None:
        return found
    return {mark: found[mark] for mark in marks_s if mark in found}


def score_single_outage(
    time_s: np.ndarray,
    speed_kmh: np.ndarray,
    truth_kmh: np.ndarray,
    start_epoch: int,
    end_epoch: int,
    position_error_m: np.ndarray | None = None,
    marks_s: Sequence[int] = MARKS_S,
    mark_epochs: dict[int, int] | None = None,
    length_s: float | None = None,
) -> OutageScore:
    """Score the outage over epochs start_epoch..end_epoch (inclusive), lasting `length_s`
    (`window_length_s` of its window; None: from its first to its last epoch).

    `mark_epochs`, the epoch of every second as `windows_marks` gives them (from the whole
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
    seconds = mark_epochs
    if seconds is None:
        seconds = _mark_epochs(time, first, last, None, log_half_epoch_s(time), length_s)
    marks = {t: seconds[t] for t in marks_s if t in seconds}
    error_kmh = np.abs(speed - truth)
    speed_at = {t: float(error_kmh[k]) for t, k in marks.items() if np.isfinite(error_kmh[k])}
    by_s: list[float | None] = [None] * max(seconds, default=0)
    for second, k in seconds.items():
        if np.isfinite(error_kmh[k]):
            by_s[second - 1] = float(error_kmh[k])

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
        speed_error_by_s_kmh=tuple(by_s),
    )


def windows_marks(
    time_s: np.ndarray,
    firsts: Sequence[int],
    lasts: Sequence[int],
    half_epoch_s: float,
    marks_s: Sequence[int] | None = None,
    windows_s: Sequence[OutageWindow] | None = None,
) -> list[dict[int, int]]:
    """Per window first..last, the offset in it of the epoch of each whole second into it
    (of each of `marks_s` only, when given): `_mark_epochs`' for many windows at once (a
    sweep's). `windows_s`: each window's (start_s, end_s), so that a window lasts as long
    as its outage did (`window_length_s`); without them, from its first to its last epoch."""
    time = np.asarray(time_s, dtype=float)
    if windows_s is None:
        lengths = [float(time[b] - time[a]) for a, b in zip(firsts, lasts, strict=True)]
    else:
        lengths = [window_length_s(time, w) for w in windows_s]
    epochs = second_epochs(time, firsts, lasts, lengths, half_epoch_s)
    out = [_seconds_dict(row, first) for row, first in zip(epochs, firsts, strict=True)]
    if marks_s is not None:
        out = [{t: found[t] for t in marks_s if t in found} for found in out]
    return out


def outage_lengths_s(
    time_s: np.ndarray, runs: Sequence[tuple[int, int]], windows_s: Sequence[OutageWindow]
) -> list[float | None]:
    """How long each run of outage epochs lasts: from the earliest start to the latest end
    of the windows with epochs in it (windows that touch are one run); None for a run no
    window names."""
    time = np.asarray(time_s, dtype=float)
    spans: list[list[float]] = [[] for _ in runs]
    for window in windows_s:
        start_s, end_s = window
        a = int(np.searchsorted(time, start_s, side="left"))
        b = int(np.searchsorted(time, math.inf if end_s is None else end_s, side="right")) - 1
        if a > b:
            continue  # no epoch in it
        for i, (first, last) in enumerate(runs):
            if a <= last and b >= first:
                end = float(time[-1]) if end_s is None else min(float(end_s), float(time[-1]))
                spans[i] += [float(start_s), end]
    return [None if not found else (max(found[1::2]) - min(found[0::2])) for found in spans]


def score_outages(
    time_s: np.ndarray,
    speed_kmh: np.ndarray,
    truth_kmh: np.ndarray,
    outage: np.ndarray,
    position_error_m: np.ndarray | None = None,
    marks_s: Sequence[int] = MARKS_S,
    windows_s: Sequence[OutageWindow] = (),
) -> list[OutageScore]:
    """One score per contiguous run of the outage mask, in time order; `windows_s`, the
    outage windows that made the mask, say how long each lasts (`outage_lengths_s`).

    Windows whose epochs touch (no GPS epoch between them) are one run, hence one outage.
    """
    runs = outage_intervals(np.asarray(outage, dtype=bool))
    lengths = outage_lengths_s(time_s, runs, windows_s) if windows_s else [None] * len(runs)
    return [
        score_single_outage(
            time_s, speed_kmh, truth_kmh, first, last, position_error_m, marks_s, None, length
        )
        for (first, last), length in zip(runs, lengths, strict=True)
    ]


@dataclass(frozen=True)
class ScoreSummary:
    """Mean and worst over all outages of one method; each mark over the outages that reach it
    with a value, and how many those are (`*_outages`: the n of each mean)."""

    outages: int
    mean_speed_error_at_kmh: dict[int, float]
    worst_speed_error_at_kmh: dict[int, float]
    mean_rmse_kmh: float  # over outages with an RMSE; NaN if none
    worst_rmse_kmh: float
    mean_drift_at_m: dict[int, float]
    worst_drift_at_m: dict[int, float]
    mean_end_abs_kmh: float = math.nan  # error at each outage's last scored epoch
    worst_end_abs_kmh: float = math.nan
    speed_error_at_outages: dict[int, int] = field(default_factory=dict)
    drift_at_outages: dict[int, int] = field(default_factory=dict)
    rmse_outages: int = 0
    end_abs_outages: int = 0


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
