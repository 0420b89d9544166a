"""Predicted correction points and virtual SOG for GPS outages (METHOD.md section 7).

7a. On the uncorrected integrated speed, a set of points grows one epoch at a
time and a least-squares line is fitted to it after each addition, giving a
slope m_k and its difference d_k = m_k - m_(k-1). Inside a linear piece of the
speed curve d stays near 0; where the trend turns, |d| jumps. The size of that
jump shrinks as the set grows (adding one point to n moves the slope by about
1/n^2 of the point's departure), so the rule compares the departure itself:

    r_k = v_k - (m_(k-1) t_k + c_(k-1))      the new point against the set's line
        = d_k * n * Sxx_k / ((n - 1) (t_k - mean t_(k-1)))

    epoch k is a *turn* when the set holds at least `min_points` points
    before k and |r_k| >= `min_departure_kmh`; the set then restarts at k.

7b. For each predicted point p, the reference epoch r is the nearest neighbour
of p's acceleration window (a[p-w..p+w], Euclidean distance in counts) among
earlier epochs with GPS; a point found by the AD rule only takes references
where the AD rule fired too. virtual_sog[p] = v_mode[p] - (v_mode[r] - v_gps[r]).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np


@dataclass(frozen=True)
class PredictorParams:
    """Parameters of the least-squares turn detector and the reference-epoch choice (METHOD 7)."""

    min_points: int = 4  # points in the growing set before a turn may be declared
    min_departure_kmh: float = 3.0  # how far a new point must leave the set's line
    ref_half_window: int = 1  # accelerations p-w..p+w are compared for the reference epoch


@dataclass(frozen=True)
class LsTrace:
    """Slope of the growing least-squares fit, its differences, departures, and the turns found."""

    slope_kmh_s: np.ndarray  # NaN where the set has fewer than 2 points
    slope_diff_kmh_s: np.ndarray  # NaN where the set has fewer than 3 points
    departure_kmh: np.ndarray  # r_k; NaN where the set had fewer than 2 points before k
    set_start: np.ndarray  # first epoch of the growing set at each epoch
    turns: tuple[int, ...]


def ls_turns(
    time_s: np.ndarray,
    speed_kmh: np.ndarray,
    start: int,
    params: PredictorParams,
    stop: int | None = None,
) -> LsTrace:
    """Grow the set from `start`, fit a line after each point, declare turns (module docstring).

    Epochs from `stop` on are left out (NaN, no turn): a sweep needs them only so far."""
    n = time_s.size
    nan = math.nan
    slope, slope_diff, departure = [nan] * n, [nan] * n, [nan] * n
    set_start = [-1] * n
    turns = _grow(time_s, speed_kmh, start, params, stop, (slope, slope_diff, departure, set_start))
    return LsTrace(
        np.array(slope),
        np.array(slope_diff),
        np.array(departure),
        np.array(set_start, dtype=np.int64),
        turns,
    )


def ls_turn_epochs(
    time_s: np.ndarray,
    speed_kmh: np.ndarray,
    start: int,
    params: PredictorParams,
    stop: int | None = None,
) -> tuple[int, ...]:
    """`ls_turns(...).turns` without the trace (a sweep's refits read the turns alone)."""
    return _grow(time_s, speed_kmh, start, params, stop, None)


class GrowingTurns:
    """`ls_turn_epochs` that goes on from where it stopped: a sweep's refits integrate the
    same speeds (the same bias, the same start) more often than not, each a little further
    than the one before, and the growing set's state at the last stop is all the epochs
    after it need. Speeds that differ before that stop start it again."""

    def __init__(self) -> None:
        self._state: _GrowState | None = None
        self._seen: tuple[np.ndarray, np.ndarray, int, PredictorParams] | None = None

    def turns(
        self,
        time_s: np.ndarray,
        speed_kmh: np.ndarray,
        start: int,
        params: PredictorParams,
        stop: int,
    ) -> tuple[int, ...]:
        """`ls_turn_epochs(time_s, speed_kmh, start, params, stop)`."""
        seen, state = self._seen, self._state
        if state is not None and seen is not None:
            done = state.k
            same = (
                start == seen[2]
                and params == seen[3]
                and stop >= done
                and np.array_equal(time_s[:done], seen[0][:done])
                and np.array_equal(speed_kmh[:done], seen[1][:done], equal_nan=True)
            )
            if not same:
                state = None
        if state is None:
            state = _GrowState(start, start)
        turns = _grow(time_s, speed_kmh, start, params, stop, None, state)
        self._state, self._seen = state, (time_s, speed_kmh, start, params)
        return turns


@dataclass
class _GrowState:
    """The growing set after the epochs before `k`: its first epoch, the sums of x (from
    that epoch's time) and y, the line fitted to it, and the turns so far."""

    k: int
    first: int
    count: float = 0.0
    sx: float = 0.0
    sy: float = 0.0
    sxx: float = 0.0
    sxy: float = 0.0
    fit: tuple[float, float] | None = None
    turns: list[int] = field(default_factory=list)


def _grow(
    time_s: np.ndarray,
    speed_kmh: np.ndarray,
    start: int,
    params: PredictorParams,
    stop: int | None,
    trace: tuple[list, list, list, list] | None,
    state: _GrowState | None = None,
) -> tuple[int, ...]:
    """The turns of `ls_turns`, writing its per-epoch lists into `trace` where given; from
    `state` on where one is given (left at `stop` for the next call)."""
    n = time_s.size
    end = n if stop is None else min(stop, n)
    times, speeds = time_s[:end].tolist(), speed_kmh[:end].tolist()  # floats: a Python loop
    state = _GrowState(start, start) if state is None else state
    turns, first = state.turns, state.first
    # count, sum x, sum y, sum xx, sum xy with x relative to the set's start
    count, sx, sy, sxx, sxy = state.count, state.sx, state.sy, state.sxx, state.sxy
    fit = state.fit  # (slope, intercept) of the set before k
    for k in range(state.k, end):
        y = speeds[k]
        if not math.isfinite(y):
            continue
        x = times[k] - times[first]
        before = int(count)
        departure = y - (fit[0] * x + fit[1]) if fit is not None else math.nan
        if trace is not None:
            trace[3][k] = first
            trace[2][k] = departure
        count += 1.0
        sx += x
        sy += y
        sxx += x * x
        sxy += x * y
        sxx_centred = sxx - sx * sx / count
        if count < 2 or sxx_centred <= 0:
            continue
        slope = (sxy - sx * sy / count) / sxx_centred  # METHOD.md eq. 4
        if trace is not None:
            trace[0][k] = slope
            if fit is not None:
                trace[1][k] = slope - fit[0]
        fit = (slope, (sy - slope * sx) / count)
        if before >= params.min_points and abs(departure) >= params.min_departure_kmh:
            turns.append(k)
            first = k
            count, sx, sy, sxx, sxy = 1.0, 0.0, y, 0.0, 0.0
            fit = None
    state.k, state.first, state.fit = max(state.k, end), first, fit
    state.count, state.sx, state.sy, state.sxx, state.sxy = count, sx, sy, sxx, sxy
    return tuple(turns)


@dataclass(frozen=True)
class AdCounter:
    """The AD rule's steady-acceleration counter and the epochs where it reached its run length."""

    count: np.ndarray  # counter value after each epoch (0 before the start)
    fires: np.ndarray  # bool


def ad_counter(
    accel_counts: np.ndarray, start: int, steady_counts: float = 1.0, run_length: int = 3
) -> AdCounter:
    """METHOD.md section 6/9: c += 1 while |a[k] - a[k-1]| <= steady, else 0; fire and reset at run.

    It works on accelerations alone, so it runs through outages too.
    """
    n = accel_counts.size
    count = [0] * n
    fires = [False] * n
    accel = accel_counts.tolist()  # Python floats: a per-epoch loop
    c = 0
    for k in range(start + 1, n):
        step = accel[k] - accel[k - 1]
        c = c + 1 if math.isfinite(step) and abs(step) <= steady_counts else 0
        if c == run_length:
            fires[k] = True
            c = 0
        count[k] = c
    return AdCounter(np.array(count, dtype=np.int64), np.array(fires, dtype=bool))


class Reference(NamedTuple):
    """Why a predicted point p takes its virtual SOG from reference epoch r (a tuple, as
    `Event`: a sweep plans one per point of every window)."""

    point: int
    reference: int
    origins: tuple[str, ...]  # "ls" and/or "ad": which rule predicted the point
    distance_counts: float  # distance between the two acceleration windows


def virtual_sog(mode_at_point_kmh: float, mode_at_ref_kmh: float, gps_at_ref_kmh: float) -> float:
    """The thesis's eq.: v_mode[p] - (v_mode[r] - v_gps[r]), in km/h."""
    return mode_at_point_kmh - (mode_at_ref_kmh - gps_at_ref_kmh)


def nearest_reference(
    accel_counts: np.ndarray, point: int, candidates: np.ndarray, half_window: int
) -> tuple[int, float] | None:
    """The candidate whose acceleration window is closest to the point's (ties: the latest)."""
    offsets = np.arange(-half_window, half_window + 1)
    n = accel_counts.size
    if point - half_window < 0 or point + half_window >= n:
        offsets = offsets[(point + offsets >= 0) & (point + offsets < n)]
    valid = candidates[(candidates + offsets.min() >= 0) & (candidates + offsets.max() < n)]
    if valid.size == 0:
        return None
    target = accel_counts[point + offsets]
    windows = accel_counts[valid[:, None] + offsets[None, :]]
    distance = np.sqrt(np.nansum((windows - target[None, :]) ** 2, axis=1))
    distance = np.where(np.all(np.isfinite(windows), axis=1), distance, np.inf)
    if not np.isfinite(distance).any():
        return None
    best = np.lexsort((-valid, distance))[0]
    return int(valid[best]), float(distance[best])


def plan_predictions(
    accel_counts: np.ndarray,
    gps_seen_kmh: np.ndarray,
    outage: np.ndarray,
    start: int,
    ls_points: tuple[int, ...],
    ad_fires: np.ndarray | None,
    params: PredictorParams,
    search=None,
    window: tuple[int, int] | None = None,
) -> dict[int, Reference]:
    """Reference epochs for every predicted point inside an outage, before any method runs.

    `search` (a sweep's, references.WindowReferences) finds the same references as the
    scan below without reading the whole history for each point; `window` (first, last
    epoch), where the outage is the sweep's one window, spares reading the rest."""
    lo, hi = (0, outage.size) if window is None else (window[0], window[1] + 1)
    origins: dict[int, list[str]] = {}
    for p in ls_points:
        if outage[p] and p > start:
            origins.setdefault(p, []).append("ls")
    if ad_fires is not None:
        for p in (np.flatnonzero(ad_fires[lo:hi] & outage[lo:hi]) + lo).tolist():
            if p > start:
                origins.setdefault(p, []).append("ad")
    plan: dict[int, Reference] = {}
    if not origins:
        return plan
    points = sorted(origins)
    ad_only = [origins[p] == ["ad"] and ad_fires is not None for p in points]
    if search is not None:
        found_all = search.nearest(points, ad_only)
    else:
        known = np.isfinite(gps_seen_kmh) & ~outage
        known[: start + 1] = False
        found_all = []
        for p, only in zip(points, ad_only, strict=True):
            pool = known.copy()
            pool[p:] = False
            if only and np.any(pool & ad_fires):
                pool &= ad_fires
            candidates = np.flatnonzero(pool)
            found_all.append(nearest_reference(accel_counts, p, candidates, params.ref_half_window))
    for p, found in zip(points, found_all, strict=True):
        if found is not None:
            plan[p] = Reference(p, found[0], tuple(origins[p]), found[1])
    return plan
