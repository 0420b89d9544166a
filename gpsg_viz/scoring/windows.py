"""Many sweep windows scored at once: `score_single_outage` and `reckon_one`, in arrays.

A day's sweep scores some 120,000 (window, method) pairs; one call each cost more in
numpy's per-call overhead than in arithmetic. Windows of one length are stacked into
rows and scored together, with the same operations per row as the single-window
functions (so the same floats: tests/test_one_pass_sweep.py compares them exactly). A
row the stacked form cannot reproduce exactly (a missing speed or GPS inside the
window, a fix missing just before it) goes through the single-window functions.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from gpsg_viz.scoring.columns import ScoreColumns
from gpsg_viz.scoring.outages import MARKS_S, OutageScore, score_single_outage
from gpsg_viz.scoring.position import local_east_north_m, reckon_one
from gpsg_viz.units import KMH_PER_MS


@dataclass(frozen=True)
class Window:
    """One window to score: its epochs, the fix and course dead reckoning starts from."""

    first: int
    last: int
    fix: int  # the last fix before the window (-1: none)
    course: int  # the last epoch with a course before it (-1: none)
    # second s -> epoch offset in the window, for every whole second that has one
    # (`windows_marks`; the marks MARKS_S among them)
    marks: dict[int, int]


@dataclass(frozen=True)
class Track:
    """What the scores read of the log: times, the truth, the GPS track (lag-shifted)."""

    time_s: np.ndarray
    lat_deg: np.ndarray
    lon_deg: np.ndarray
    course_deg: np.ndarray


def score_windows(
    track: Track,
    truth_kmh: np.ndarray,
    windows: list[Window],
    speeds: list[tuple[int, np.ndarray]],
    reckon: bool = True,
) -> ScoreColumns:
    """One score per window, in their order; `speeds[i]` is (lo, the speed over lo..last)
    of window i."""
    parts: list[ScoreColumns] = []
    rows_of: list[list[int]] = []  # the windows of each part
    alone: list[int] = []
    by_length: dict[int, list[int]] = {}
    for i, window in enumerate(windows):
        fast = window.fix == window.first - 1 or not reckon or window.fix < 0 or window.course < 0
        if fast:
            by_length.setdefault(window.last - window.first + 1, []).append(i)
        else:
            alone.append(i)
    for length, rows in by_length.items():
        firsts = np.array([windows[i].first for i in rows])
        index = firsts[:, None] + np.arange(length)[None, :]
        speed = np.stack([speeds[i][1][windows[i].first - speeds[i][0] :] for i in rows])
        truth = truth_kmh[index]
        finite = np.isfinite(speed).all(axis=1) & np.isfinite(truth).all(axis=1)
        if not finite.all():
            alone.extend(rows[k] for k in np.flatnonzero(~finite).tolist())
            keep = np.flatnonzero(finite)
            rows = [rows[k] for k in keep.tolist()]
            index, speed, truth = index[keep], speed[keep], truth[keep]
        if rows:
            parts.append(_stacked(track, windows, rows, index, speed, truth, reckon))
            rows_of.append(rows)
    if alone:
        one = [_one(track, truth_kmh, windows[i], *speeds[i], reckon) for i in alone]
        parts.append(ScoreColumns.from_scores(one))
        rows_of.append(alone)
    order = np.argsort(np.concatenate(rows_of), kind="stable") if rows_of else None
    return ScoreColumns.joined(parts, order)


def _one(track: Track, truth_kmh, window: Window, lo: int, speed, reckon: bool) -> OutageScore:
    first, last = window.first, window.last
    error_m = None
    if reckon and window.fix >= 0 and window.course >= 0:
        near = slice(lo, last + 1)  # lo = the fix: reckon_one reads fix..last alone
        error_m = reckon_one(
            track.time_s[near],
            speed,
            track.lat_deg[near],
            track.lon_deg[near],
            float(track.course_deg[window.course]),
            window.fix - lo,
            first - lo,
            last - lo,
        )[2]
    span = slice(first, last + 1)
    score = score_single_outage(
        track.time_s[span],
        speed[first - lo :],
        truth_kmh[span],
        0,
        last - first,
        error_m,
        mark_epochs=window.marks,
    )
    return _renumbered(score, first, last)


def _renumbered(score: OutageScore, first: int, last: int) -> OutageScore:
    return replace(score, start_epoch=first, end_epoch=last)


def _stacked(track: Track, windows, rows, index, speed, truth, reckon) -> ScoreColumns:
    """Windows of one length (their epochs `index`, a row each), every speed and truth
    finite, the fix just before each."""
    firsts, length = index[:, 0], index.shape[1]
    error = speed - truth
    # as outage_error: every epoch is scored here, so each row is the same 1-D reduction
    rmse = np.sqrt(np.mean(error**2, axis=1))
    abs_error = np.abs(error)
    max_abs = np.max(abs_error, axis=1)
    lasts = np.array([windows[i].last for i in rows])
    time = track.time_s
    start_s = time[firsts]
    # the epoch offset of every second into each window (-1: none), from its marks
    width = max((max(windows[i].marks, default=0) for i in rows), default=0)
    offsets = np.full((len(rows), width), -1, dtype=np.int64)
    for r, i in enumerate(rows):
        found = windows[i].marks
        if found:
            offsets[r, np.fromiter(found, np.int64, len(found)) - 1] = list(found.values())
    has = offsets >= 0
    taken = np.maximum(offsets, 0)
    by_s = np.where(has, np.take_along_axis(abs_error, taken, axis=1), np.nan)
    seconds = np.zeros(len(rows), dtype=np.int64)  # each row's last second with an epoch
    if width:
        seconds = np.where(has.any(axis=1), width - np.argmax(has[:, ::-1], axis=1), 0)
    marks = tuple(t for t in MARKS_S if 1 <= t <= width and has[:, t - 1].any())
    columns = [t - 1 for t in marks]
    speed_at = by_s[:, columns]
    drift_at = np.full((len(rows), len(marks)), np.nan)
    has_drift = np.zeros(len(rows), dtype=bool)
    drift_m = np.full(len(rows), np.nan)
    if reckon:
        has_drift = np.array([windows[i].fix >= 0 and windows[i].course >= 0 for i in rows])
        position = _reckon_stacked(track, windows, rows, speed, index)
        finite = np.isfinite(position)
        # per row the last finite drift (NaN: none), as the single window's reckoning
        last_known = np.where(finite.any(axis=1), length - 1 - np.argmax(finite[:, ::-1], 1), -1)
        drift_last = np.where(last_known >= 0, position[np.arange(len(rows)), last_known], np.nan)
        drift_m = np.where(has_drift, drift_last, np.nan)
        at = np.take_along_axis(position, taken[:, columns], axis=1)
        drift_at = np.where(has[:, columns] & has_drift[:, None], at, np.nan)
    return ScoreColumns(
        firsts.astype(np.int64),
        lasts.astype(np.int64),
        start_s,
        time[lasts] - start_s,
        rmse,
        max_abs,
        abs_error[:, -1],
        marks,
        speed_at,
        has_drift,
        drift_m,
        drift_at,
        seconds.astype(np.int64),
        by_s,
    )


def _reckon_stacked(track: Track, windows, rows, speed, index) -> np.ndarray:
    """`reckon_one`'s error for each row that starts from the fix just before it."""
    time = track.time_s
    dt_s = time[index] - time[index - 1]
    step_m = np.nan_to_num(speed / KMH_PER_MS * dt_s)
    travelled_m = np.cumsum(step_m, axis=1)
    courses = np.array([max(windows[i].course, 0) for i in rows])
    heading = np.radians(track.course_deg[courses])[:, None]
    east = travelled_m * np.sin(heading)
    north = travelled_m * np.cos(heading)
    fix = index[:, :1] - 1
    lat0, lon0 = track.lat_deg[fix], track.lon_deg[fix]
    gps_east, gps_north = local_east_north_m(track.lat_deg[index], track.lon_deg[index], lat0, lon0)
    return np.hypot(east - gps_east, north - gps_north)
