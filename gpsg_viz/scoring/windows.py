"""Many sweep windows scored at once: `score_single_outage` and `reckon_one`, in arrays.

A day's sweep scores some 120,000 (window, method) pairs; one call each cost more in
numpy's per-call overhead than in arithmetic. Windows of one length are stacked into
rows and scored together, with the same operations per row as the single-window
functions (so the same floats: tests/test_one_pass_sweep.py compares them exactly). A
row the stacked form cannot reproduce exactly (a missing speed or GPS inside the
window, a fix missing just before it) goes through the single-window functions. What
the windows alone decide (their rows, marks and the GPS track they reckon against) is
made once for every method of a refit (`WindowScorer`), and the methods' speeds are
stacked together: seven methods cost the numpy calls of one.
"""

from __future__ import annotations

import copy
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
    return WindowScorer(track, truth_kmh, windows, reckon).score(speeds)


class WindowScorer:
    """`score_windows` of many methods' speeds over the same windows: what the windows
    and the truth alone decide (the rows stacked by length, the marks' offsets, the GPS
    track each window reckons against) is found once, not once per method."""

    def __init__(
        self, track: Track, truth_kmh: np.ndarray, windows: list[Window], reckon: bool = True
    ):
        self.track, self.truth_kmh, self.windows, self.reckon = track, truth_kmh, windows, reckon
        self.alone: list[int] = []  # windows the single-window functions score
        by_length: dict[int, list[int]] = {}
        for i, window in enumerate(windows):
            fast = (
                window.fix == window.first - 1 or not reckon or window.fix < 0 or window.course < 0
            )
            if fast:
                by_length.setdefault(window.last - window.first + 1, []).append(i)
            else:
                self.alone.append(i)
        self.stacks: list[_Stack] = []
        for length, rows in by_length.items():
            firsts = np.array([windows[i].first for i in rows])
            index = firsts[:, None] + np.arange(length)[None, :]
            truth = truth_kmh[index]
            finite = np.isfinite(truth).all(axis=1)
            if not finite.all():
                self.alone.extend(rows[k] for k in np.flatnonzero(~finite).tolist())
                keep = np.flatnonzero(finite)
                rows = [rows[k] for k in keep.tolist()]
                index, truth = index[keep], truth[keep]
            if rows:
                self.stacks.append(_Stack(track, windows, rows, index, truth, reckon))

    def score(self, speeds: list[tuple[int, np.ndarray]]) -> ScoreColumns:
        """One score per window, in their order, of one method's `speeds` (as
        `score_windows`)."""
        return self.score_many([speeds])[0]

    def score_many(self, many: list[list[tuple[int, np.ndarray]]]) -> list[ScoreColumns]:
        """`score` of each of several methods' speeds, their stacked rows scored together:
        the same operations row by row, so the same floats."""
        windows = self.windows
        parts: list[list[ScoreColumns]] = [[] for _ in many]
        rows_of: list[list[list[int]]] = [[] for _ in many]  # the windows of each part
        alone = [list(self.alone) for _ in many]
        for stack in self.stacks:
            rows = stack.rows
            speed = np.stack(
                [speeds[i][1][windows[i].first - speeds[i][0] :] for speeds in many for i in rows]
            ).reshape(len(many), len(rows), -1)
            finite = np.isfinite(speed).all(axis=2)
            whole = np.flatnonzero(finite.all(axis=1))
            if whole.size:
                scored = stack.tiled(whole.size).scores(speed[whole].reshape(-1, speed.shape[2]))
                for j, m in enumerate(whole.tolist()):
                    parts[m].append(scored.rows(j * len(rows), (j + 1) * len(rows)))
                    rows_of[m].append(rows)
            for m in np.flatnonzero(~finite.all(axis=1)).tolist():
                # those rows alone, the others stacked on their own
                alone[m].extend(rows[k] for k in np.flatnonzero(~finite[m]).tolist())
                keep = np.flatnonzero(finite[m])
                if keep.size:
                    kept = [rows[k] for k in keep.tolist()]
                    part = _Stack(
                        self.track, windows, kept, stack.index[keep], stack.truth[keep], self.reckon
                    )
                    parts[m].append(part.scores(speed[m, keep]))
                    rows_of[m].append(kept)
        out = []
        for speeds, found, rows, lone in zip(many, parts, rows_of, alone, strict=True):
            if lone:
                one = [
                    _one(self.track, self.truth_kmh, windows[i], *speeds[i], self.reckon)
                    for i in lone
                ]
                found.append(ScoreColumns.from_scores(one))
                rows.append(lone)
            order = np.argsort(np.concatenate(rows), kind="stable") if rows else None
            if len(found) == 1 and np.array_equal(order, np.arange(order.size)):
                out.append(found[0])  # (one stack of the windows in their order)
            else:
                out.append(ScoreColumns.joined(found, order))
        return out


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


class _Stack:
    """Windows of one length (their epochs `index`, a row each), every truth finite, the
    fix just before each: what their scores read besides the speed."""

    def __init__(self, track: Track, windows, rows, index, truth, reckon: bool):
        self.rows, self.index, self.truth, self.reckon = rows, index, truth, reckon
        self._tiled: dict[int, _Stack] = {}
        self.firsts = firsts = index[:, 0]
        self.lasts = lasts = np.array([windows[i].last for i in rows])
        time = track.time_s
        self.start_s = time[firsts]
        self.duration_s = time[lasts] - self.start_s
        # the epoch offset of every second into each window (-1: none), from its marks
        width = max((max(windows[i].marks, default=0) for i in rows), default=0)
        offsets = np.full((len(rows), width), -1, dtype=np.int64)
        for r, i in enumerate(rows):
            found = windows[i].marks
            if found:
                offsets[r, np.fromiter(found, np.int64, len(found)) - 1] = list(found.values())
        self.has = has = offsets >= 0
        self.taken = np.maximum(offsets, 0)
        seconds = np.zeros(len(rows), dtype=np.int64)  # each row's last second with an epoch
        if width:
            seconds = np.where(has.any(axis=1), width - np.argmax(has[:, ::-1], axis=1), 0)
        self.seconds = seconds.astype(np.int64)
        self.marks = tuple(t for t in MARKS_S if 1 <= t <= width and has[:, t - 1].any())
        self.columns = [t - 1 for t in self.marks]
        if reckon:  # `reckon_one`'s track, from the fix just before each row
            self.has_drift = np.array(
                [windows[i].fix >= 0 and windows[i].course >= 0 for i in rows]
            )
            self.dt_s = time[index] - time[index - 1]
            courses = np.array([max(windows[i].course, 0) for i in rows])
            heading = np.radians(track.course_deg[courses])[:, None]
            self.sin, self.cos = np.sin(heading), np.cos(heading)
            fix = index[:, :1] - 1
            lat0, lon0 = track.lat_deg[fix], track.lon_deg[fix]
            self.gps_east, self.gps_north = local_east_north_m(
                track.lat_deg[index], track.lon_deg[index], lat0, lon0
            )

    def tiled(self, times: int) -> _Stack:
        """The same rows `times` over, one after the other (several methods' speeds)."""
        if times == 1:
            return self
        found = self._tiled.get(times)
        if found is None:
            found = copy.copy(self)
            for name, value in vars(self).items():
                if isinstance(value, np.ndarray):
                    setattr(found, name, np.concatenate([value] * times))
            found.rows = self.rows * times
            found._tiled = {}
            self._tiled[times] = found
        return found

    def scores(self, speed: np.ndarray) -> ScoreColumns:
        """The rows' scores with this speed (every value finite)."""
        length, rows = self.index.shape[1], len(self.rows)
        error = speed - self.truth
        # as outage_error: every epoch is scored here, so each row is the same 1-D reduction
        rmse = np.sqrt(np.mean(error**2, axis=1))
        abs_error = np.abs(error)
        max_abs = np.max(abs_error, axis=1)
        has, taken, columns = self.has, self.taken, self.columns
        by_s = np.where(has, np.take_along_axis(abs_error, taken, axis=1), np.nan)
        speed_at = by_s[:, columns]
        drift_at = np.full((rows, len(self.marks)), np.nan)
        has_drift = np.zeros(rows, dtype=bool)
        drift_m = np.full(rows, np.nan)
        if self.reckon:
            has_drift = self.has_drift
            step_m = np.nan_to_num(speed / KMH_PER_MS * self.dt_s)
            travelled_m = np.cumsum(step_m, axis=1)
            east = travelled_m * self.sin
            north = travelled_m * self.cos
            position = np.hypot(east - self.gps_east, north - self.gps_north)
            finite = np.isfinite(position)
            # per row the last finite drift (NaN: none), as the single window's reckoning
            last_known = np.where(
                finite.any(axis=1), length - 1 - np.argmax(finite[:, ::-1], 1), -1
            )
            drift_last = np.where(last_known >= 0, position[np.arange(rows), last_known], np.nan)
            drift_m = np.where(has_drift, drift_last, np.nan)
            at = np.take_along_axis(position, taken[:, columns], axis=1)
            drift_at = np.where(has[:, columns] & has_drift[:, None], at, np.nan)
        return ScoreColumns(
            self.firsts.astype(np.int64),
            self.lasts.astype(np.int64),
            self.start_s,
            self.duration_s,
            rmse,
            max_abs,
            abs_error[:, -1],
            self.marks,
            speed_at,
            has_drift,
            drift_m,
            drift_at,
            self.seconds,
            by_s,
        )
