"""GPS lag estimate: how many seconds the GPS speed trails the accelerometer (METHOD.md 3, 9).

GPS reports the speed the car had L seconds earlier: gps(t) = v(t - L). So the
speed change between two consecutive fixes equals the forward acceleration
integrated over the same interval shifted back by L:

    gps(t_k) - gps(t_(k-1)) = integral of a over (t_(k-1) - L, t_k - L]

For every candidate L the estimator predicts each fix interval's mean
acceleration from the running integral of the raw samples, and scores it with
the Pearson correlation against the observed (gps(t_k) - gps(t_(k-1))) / dt.

Why this form rather than the alternatives:

- Differentiating the GPS speed and resampling it onto a fine grid would
  interpolate 1 Hz fixes, which blurs and can bias the sub-second lag. Here GPS
  is used only at its own fix times; the sub-second resolution comes from the
  accelerometer's integral, evaluated at any shifted time (exact for any rate,
  trapezoidal between samples, so a 1 Hz point sample is not moved by half a
  second).
- Comparing GPS speed with the integrated acceleration turns every bias into
  a ramp (the gear change alone adds ~13 m/s over the thesis drive) that must be
  detrended per window. Per interval, a constant bias only adds the same
  constant to every predicted mean acceleration, which the correlation's mean
  removal cancels exactly; a bias step (gear change) stays a small step.

Cost: one cumulative sum over the samples, one resampling of that integral onto
a step_s grid, then per candidate lag two gathers from that grid: the candidates
lie on the grid, so a shifted fix time falls between the same two grid points
for every candidate, moved by a whole number of steps. A day at 125 Hz (10.8 M
samples, 86 400 fixes, 101 candidates) takes about 0.3 s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gpsg_viz.units import KMH_PER_MS

MIN_MOTION_KMH = 5.0  # GPS speed must span at least this much (max - min) to show motion
MIN_PAIRS = 10  # fix intervals needed to correlate at all
MAX_PAIR_GAP_S = 5.0  # consecutive valid fixes further apart than this are not compared
LAG_STEP_S = 0.1  # resolution of the lag search and of the integral grid
DEFAULT_MIN_CONFIDENCE = 0.4  # sim ~0.97, real phone drives 0.56-0.71, mismatched data < 0.3
LOBE_RISE_TOL = 0.02  # a rise smaller than this on the peak's flanks is a wiggle, not a rival


@dataclass(frozen=True)
class LagEstimate:
    """The GPS lag and the evidence for it.

    `confidence` is the peak correlation minus the best correlation outside the
    peak's lobe (the lobe runs from the peak down to the first valley on each
    side, ignoring wiggles under LOBE_RISE_TOL), clipped to 0..1; with no
    candidate outside the lobe it is the peak correlation itself. It is high
    only when the best lag both explains the GPS speed changes well and has no
    distinct rival in the search range.
    """

    lag_s: float  # the lag to apply (0.0 when it cannot tell)
    confidence: float  # 0..1, see the class docstring
    reliable: bool
    reason: str | None  # why not reliable, None when reliable
    lags_s: np.ndarray  # candidate lags searched, s
    correlation: np.ndarray  # Pearson correlation at each candidate (0 where undefined)
    # where this refit's history showed no clear lag, the latest earlier refit's that did
    # (its time, s; NaN: this refit's own): the lag does not change, and what a shorter
    # history found clearly a longer one still holds
    kept_from_s: float = math.nan


def candidate_lags(max_lag_s: float, step_s: float) -> np.ndarray:
    """0, step_s, 2 step_s, ... up to max_lag_s (inclusive when it falls on the grid)."""
    if not (np.isfinite(step_s) and step_s > 0):
        raise ValueError(f"step_s must be > 0, got {step_s}")
    if not (np.isfinite(max_lag_s) and max_lag_s >= 0):
        raise ValueError(f"max_lag_s must be >= 0, got {max_lag_s}")
    n = int(np.floor(max_lag_s / step_s + 1e-9)) + 1
    return np.arange(n, dtype=np.float64) * step_s


class IntegralGrid:
    """Running integral (m/s) of the forward acceleration on a step_s grid, fed block by block.

    Trapezoidal between samples, so a point sample is not moved in time. The
    integral is smooth, so linear interpolation on a grid as fine as the lag step
    loses nothing that matters. `add` takes the samples in time order, in blocks
    of any size (a long log's come from disk), so a day at 125 Hz needs only the
    grid (~7 MB). The raw integral is kept; `centred` removes the mean
    acceleration afterwards (the integral is linear in it), so one pass is enough.
    """

    def __init__(self, step_s: float):
        if not (math.isfinite(step_s) and step_s > 0):
            raise ValueError(f"step_s must be > 0, got {step_s}")
        self.step_s = step_s
        self.n = 0
        self.t0_s = self.t1_s = math.nan
        self._total_ms2 = 0.0
        self._carry_ms = 0.0  # integral up to the last sample so far
        self._last: tuple[float, float] | None = None  # the last sample so far
        self._values: list[np.ndarray] = []  # integral at the grid points filled so far
        self._filled = 0  # grid points filled
        self._integral: np.ndarray | None = None  # `integral()` until the next `add`
        self.memo: _Predictions | None = None  # the lag fits' predictions on this grid

    def __getstate__(self) -> dict:
        """Without the lag fits' memo (`memo`): a copy or a pickle rebuilds it if it fits."""
        return {**self.__dict__, "memo": None}

    def add(self, time_s: np.ndarray, accel_ms2: np.ndarray) -> None:
        """The next samples (finite, in time order)."""
        if time_s.size == 0:
            return
        self._integral = None
        if (self.n and time_s[0] < self.t1_s) or np.any(time_s[1:] < time_s[:-1]):
            raise ValueError("IntegralGrid: samples must come in time order")
        if self.n == 0:
            self.t0_s = float(time_s[0])
        self.n += time_s.size
        self._total_ms2 += float(accel_ms2.sum())
        if self._last is not None:
            time_s = np.concatenate(([self._last[0]], time_s))
            accel_ms2 = np.concatenate(([self._last[1]], accel_ms2))
        self._last = (float(time_s[-1]), float(accel_ms2[-1]))
        self.t1_s = self._last[0]
        if time_s.size < 2:
            return
        integral = np.empty(time_s.size)
        integral[0] = self._carry_ms
        np.cumsum((accel_ms2[1:] + accel_ms2[:-1]) * 0.5 * np.diff(time_s), out=integral[1:])
        integral[1:] += self._carry_ms
        self._carry_ms = float(integral[-1])
        # the grid points from the first unfilled one up to this block's last sample
        last = int(np.floor((self.t1_s - self.t0_s) / self.step_s + 1e-9))
        points = self.t0_s + np.arange(self._filled, last + 1) * self.step_s
        points = points[points <= self.t1_s]
        self._values.append(np.interp(points, time_s, integral))
        self._filled += points.size

    @property
    def mean_ms2(self) -> float:
        return self._total_ms2 / self.n if self.n else math.nan

    def integral(self) -> np.ndarray:
        """`_build_integral`, kept until the next `add` (read-only): every refit of a log
        reads the same grid, which is the whole log's once its pass is done."""
        if self._integral is None:
            self._integral = self._build_integral()
            self._integral.flags.writeable = False
        return self._integral

    def _build_integral(self) -> np.ndarray:
        """The integral of a at t0 + i * step_s, up to the first point at or past the
        last sample (there the last sample's acceleration is carried on, so a constant
        bias stays a straight ramp). Each value depends on the samples before it alone:
        a lag refitted at time r reads the same values whatever the log holds after r."""
        size = int(np.ceil((self.t1_s - self.t0_s) / self.step_s - 1e-9)) + 1
        grid_s = self.t0_s + np.arange(size) * self.step_s
        last_ms2 = self._last[1] if self._last is not None else 0.0
        out = self._carry_ms + last_ms2 * np.maximum(grid_s - self.t1_s, 0.0)
        filled = np.concatenate(self._values) if self._values else np.zeros(0)
        out[: filled.size] = filled
        return out

    def centred(self) -> np.ndarray:
        """The integral of (a - mean a) on the grid (see `integral`)."""
        out = self.integral()
        return out - self.mean_ms2 * (np.arange(out.size) * self.step_s)


def _correlation_curve(
    observed: np.ndarray,
    start_s: np.ndarray,
    end_s: np.ndarray,
    lags_s: np.ndarray,
    grid_t0_s: float,
    step_s: float,
    integral: np.ndarray,
    memo: _Predictions | None = None,
) -> np.ndarray:
    """Pearson correlation of the observed interval accelerations with each lag's prediction
    (`_predictions`), 0 where undefined. `memo`: the predictions of an earlier call on the
    same grid, whose intervals these begin with (a refit's history is the next one's
    prefix): only the intervals past them are predicted."""
    shifts = np.rint(lags_s / step_s).astype(np.int64)
    if not np.allclose(shifts * step_s, lags_s, rtol=0.0, atol=1e-9):
        raise ValueError("candidate lags must be whole multiples of step_s")
    if memo is None:
        predicted = _predictions(start_s, end_s, shifts, grid_t0_s, step_s, integral)
    else:
        predicted = memo.rows(start_s, end_s, shifts, grid_t0_s, step_s, integral)
    x = observed - observed.mean()
    xx = float(x @ x)
    rho = np.zeros(lags_s.size)
    for j in range(lags_s.size):
        row = predicted[j]
        y = row - row.mean()
        den = np.sqrt(xx * float(y @ y))
        if den > 0:
            rho[j] = float(x @ y) / den
    return np.clip(rho, -1.0, 1.0)


def _predictions(
    start_s: np.ndarray,
    end_s: np.ndarray,
    shifts: np.ndarray,
    grid_t0_s: float,
    step_s: float,
    integral: np.ndarray,
) -> np.ndarray:
    """Per lag (a row, `shifts` grid steps) the predicted mean acceleration of each interval.

    `integral` is sampled at grid_t0_s + i * step_s and the lags are whole steps,
    so each shifted time is the unshifted one's grid cell moved by the lag's
    steps, with the same position inside the cell: linear interpolation by
    index, no search. Each value depends on its own interval and the grid alone.
    """

    def cell(time_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        position = (time_s - grid_t0_s) / step_s
        index = np.floor(position)
        return index.astype(np.int64) + 1, position - index

    end_cell, end_frac = cell(end_s)
    start_cell, start_frac = cell(start_s)
    # one copy of the first value in front: a time a rounding error before t0 holds it;
    # the grid as far as the last interval reads it (a refit's history, not the log)
    top = int(max(end_cell.max(), start_cell.max())) + 2 if end_cell.size else 1
    value = np.concatenate((integral[:1], integral[:top]))
    rise = np.diff(value, append=value[-1])  # to the next grid point
    gap_s = end_s - start_s
    out = np.empty((shifts.size, end_s.size))
    for j, shift in enumerate(shifts.tolist()):
        e = np.maximum(end_cell - shift, 0)
        b = np.maximum(start_cell - shift, 0)
        y = value[e] + end_frac * rise[e] - value[b] - start_frac * rise[b]
        y /= gap_s
        out[j] = y
    return out


class _Predictions:
    """`_predictions` kept from one lag fit to the next on one grid (`IntegralGrid.memo`).

    A sweep refits the lag at every refit time from the history before it, on the whole
    log's grid: each history's fix intervals begin with the last one's, so only the new
    intervals are predicted (the correlation's sums still run over every interval, so the
    curve is the one a fresh fit computes). Intervals that begin otherwise (the first
    minute's shorter lag search keeps more of the first intervals) are predicted alone,
    the kept ones left as they are."""

    def __init__(self) -> None:
        self.key: tuple | None = None  # (integral, grid t0, step) the rows were read from
        self.shifts = np.zeros(0, dtype=np.int64)
        self.start_s = self.end_s = np.zeros(0)
        self.values = np.zeros((0, 0))  # (shifts, capacity); the first `size` columns hold
        self.size = 0

    def rows(
        self,
        start_s: np.ndarray,
        end_s: np.ndarray,
        shifts: np.ndarray,
        grid_t0_s: float,
        step_s: float,
        integral: np.ndarray,
    ) -> np.ndarray:
        """`_predictions(...)` of these intervals, from the kept rows where they begin alike."""
        n, kept = end_s.size, self.size
        same = (
            self.key is not None
            and self.key[0] is integral
            and self.key[1:] == (grid_t0_s, step_s)
            and shifts.size <= self.shifts.size
            and np.array_equal(shifts, self.shifts[: shifts.size])
        )
        common = min(n, kept)
        if same:
            same = np.array_equal(start_s[:common], self.start_s[:common]) and np.array_equal(
                end_s[:common], self.end_s[:common]
            )
        if not same:
            fresh = _predictions(start_s, end_s, shifts, grid_t0_s, step_s, integral)
            if n >= kept:  # the longest history kept: the next refit's begins with it
                self.key, self.shifts = (integral, grid_t0_s, step_s), shifts
                self.start_s, self.end_s, self.values, self.size = start_s, end_s, fresh, n
            return fresh
        if n > kept:
            self._extend(start_s, end_s, grid_t0_s, step_s, integral)
        return self.values[: shifts.size, :n]

    def _extend(
        self,
        start_s: np.ndarray,
        end_s: np.ndarray,
        grid_t0_s: float,
        step_s: float,
        integral: np.ndarray,
    ) -> None:
        """The intervals past the kept ones predicted and kept (room grown by halves)."""
        kept, n = self.size, end_s.size
        new = _predictions(start_s[kept:], end_s[kept:], self.shifts, grid_t0_s, step_s, integral)
        if n > self.values.shape[1]:
            values = np.empty((self.shifts.size, max(n, kept + kept // 2)))
            values[:, :kept] = self.values[:, :kept]
            self.values = values
        self.values[:, kept:n] = new
        self.start_s, self.end_s, self.size = start_s, end_s, n


def _peak(lags_s: np.ndarray, rho: np.ndarray) -> tuple[int, float]:
    """Index of the best candidate and the parabola-refined lag through it and its neighbours."""
    i = int(np.argmax(rho))
    if 0 < i < rho.size - 1:
        left, mid, right = rho[i - 1], rho[i], rho[i + 1]
        curv = left - 2 * mid + right
        if curv < 0:
            shift = float(np.clip(0.5 * (left - right) / curv, -0.5, 0.5))
            step = lags_s[1] - lags_s[0]
            return i, float(lags_s[i] + shift * step)
    return i, float(lags_s[i])


def _confidence(rho: np.ndarray, peak: int) -> float:
    """Peak minus the best value outside the peak's lobe (see LagEstimate), clipped to 0..1.

    The lobe is walked outward from the peak while the curve stays within
    LOBE_RISE_TOL of its lowest value so far: a 1 Hz log's curve has flat,
    slightly wavy shoulders that must not count as rival peaks.
    """
    edges = []
    for direction in (-1, 1):
        j, lowest = peak, rho[peak]
        while 0 <= j + direction < rho.size and rho[j + direction] <= lowest + LOBE_RISE_TOL:
            j += direction
            lowest = min(lowest, rho[j])
        edges.append(j)
    outside = np.concatenate([rho[: edges[0]], rho[edges[1] + 1 :]])
    rival = max(float(outside.max()), 0.0) if outside.size else 0.0
    return float(np.clip(rho[peak] - rival, 0.0, 1.0))


def estimate_gps_lag(
    fix_time_s: np.ndarray,
    gps_kmh: np.ndarray,
    sample_time_s: np.ndarray,
    forward_accel_ms2: np.ndarray,
    max_lag_s: float = 10.0,
    step_s: float = LAG_STEP_S,
    min_confidence: float = DEFAULT_MIN_CONFIDENCE,
) -> LagEstimate:
    """Estimate how late GPS speed reports what the accelerometer shows (lag >= 0, seconds).

    fix_time_s/gps_kmh: one entry per fix, NaN speed where there is no GPS.
    sample_time_s/forward_accel_ms2: every raw sample on the same timeline, bias
    included (a constant bias cannot move the estimate). Candidates run from 0 to
    max_lag_s in step_s; the best one is refined by a parabola through its
    neighbours. Unreliable (lag 0.0 with a reason) when the GPS speed barely
    varies, too few fix intervals overlap the samples, the best lag sits on the
    search limit, or the confidence is below min_confidence.
    """
    candidate_lags(max_lag_s, step_s)  # (raises on a bad search grid)
    t = np.asarray(sample_time_s, dtype=np.float64)
    a = np.asarray(forward_accel_ms2, dtype=np.float64)
    if t.shape != a.shape:
        raise ValueError("sample_time_s and forward_accel_ms2 must pair up")
    ok = np.isfinite(t) & np.isfinite(a)
    if not ok.all():
        t, a = t[ok], a[ok]
    if np.any(t[1:] < t[:-1]):  # (no full-length float temporary)
        order = np.argsort(t, kind="stable")
        t, a = t[order], a[order]
    grid = IntegralGrid(step_s)
    grid.add(t, a)
    return estimate_gps_lag_from_grid(
        fix_time_s, gps_kmh, grid, max_lag_s, min_confidence, remember=False
    )


def estimate_gps_lag_from_grid(
    fix_time_s: np.ndarray,
    gps_kmh: np.ndarray,
    grid: IntegralGrid,
    max_lag_s: float = 10.0,
    min_confidence: float = DEFAULT_MIN_CONFIDENCE,
    remember: bool = True,
) -> LagEstimate:
    """`estimate_gps_lag` from the samples' `IntegralGrid` (built block by block). With
    `remember`, the intervals' predictions stay with the grid (`_Predictions`) for the
    next fit on it: a refit's history begins with the one before's."""
    step_s = grid.step_s
    lags = candidate_lags(max_lag_s, step_s)
    flat = np.zeros_like(lags)

    def unreliable(reason: str, rho: np.ndarray = flat, confidence: float = 0.0) -> LagEstimate:
        return LagEstimate(0.0, confidence, False, reason, lags, rho)

    fix_t = np.asarray(fix_time_s, dtype=np.float64)
    gps = np.asarray(gps_kmh, dtype=np.float64)
    if fix_t.shape != gps.shape:
        raise ValueError("fix_time_s and gps_kmh must pair up")

    if grid.n < 2:
        return unreliable("too few accelerometer samples")
    first_s, last_s = grid.t0_s, grid.t1_s

    good = np.isfinite(fix_t) & np.isfinite(gps)
    fix_t, gps = fix_t[good], gps[good] / KMH_PER_MS
    if fix_t.size < 2 or np.ptp(gps) * KMH_PER_MS < MIN_MOTION_KMH:
        return unreliable(
            f"no motion in the log (GPS speed varies by less than {MIN_MOTION_KMH:g} km/h)"
        )

    # consecutive fixes whose shifted interval lies inside the samples for every candidate
    start, end = fix_t[:-1], fix_t[1:]
    gap = end - start
    keep = (gap > 0) & (gap <= MAX_PAIR_GAP_S)
    keep &= (start - lags[-1] >= first_s - 1e-9) & (end <= last_s + 1e-9)
    if np.count_nonzero(keep) < MIN_PAIRS:
        return unreliable(
            f"too few GPS fix intervals overlap the accelerometer "
            f"(need {MIN_PAIRS}, {max_lag_s:g} s lag search)"
        )
    start, end, gap = start[keep], end[keep], gap[keep]
    observed = (gps[1:] - gps[:-1])[keep] / gap
    if not np.ptp(observed) > 0:
        return unreliable("no motion in the log (GPS speed never changes between fixes)")

    # the raw integral, not the centred one: the mean of the whole grid would bring the
    # samples after the last fix into the result (the correlation removes means anyway)
    if remember and grid.memo is None:
        grid.memo = _Predictions()
    memo = grid.memo if remember else None
    integral = grid.integral()
    rho = _correlation_curve(observed, start, end, lags, first_s, step_s, integral, memo)

    peak, lag_s = _peak(lags, rho)
    confidence = _confidence(rho, peak)
    if not rho[peak] > 0:
        return unreliable("GPS speed changes do not follow the accelerometer", rho, confidence)
    if confidence < min_confidence:
        return unreliable(
            f"no clear correlation peak (confidence {confidence:.2f} < {min_confidence:g})",
            rho,
            confidence,
        )
    if peak == lags.size - 1 and lags.size > 1:
        return unreliable(
            f"best lag at the search limit {max_lag_s:g} s: the lag may be larger", rho, confidence
        )
    return LagEstimate(float(np.clip(lag_s, 0.0, lags[-1])), confidence, True, None, lags, rho)
