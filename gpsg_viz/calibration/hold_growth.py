"""How far the speed moves in t seconds on this drive: the error holding GPS makes.

Holding the last GPS speed through an outage is wrong by v(t0 + t) - v(t0). How large
that is depends on the drive (a highway at a steady 100 km/h, a city street of stops),
and the log's own GPS history says it: the RMS of v(t + lag) - v(t) over the speeds seen
before the refit, at lags of 1 s to 2 min. A method that knows its own error can then
tell when holding would do better (the Kalman filter does: kalman.py).

What integrating the reading errs is measured the same way (`reckoning_growth`): from
each epoch, the GPS speed carried on by the reading less the bias of the half minute
before (what a filter learns before an outage), against the GPS speed a lag on. Where
that errs less than holding, the filter need not hold, whatever its own sigma says.
"""

from __future__ import annotations

import math
from bisect import bisect_left
from dataclasses import dataclass

import numpy as np

from gpsg_viz.units import GRAVITY_MS2, KMH_PER_MS

LAGS_S = (1.0, 2.0, 4.0, 8.0, 15.0, 30.0, 60.0, 120.0)  # the horizons measured
RECENT_S = 1800.0  # the history looked at: the last half hour before the refit
MIN_PAIRS = 10  # speed pairs a lag needs to be measured


@dataclass(frozen=True)
class HoldGrowth:
    """The RMS error of a held GPS speed against the time held, at the lags the history
    measured (ascending; none: nothing measured). Python floats: the filter asks at every
    epoch of every outage."""

    lags_s: tuple[float, ...] = ()
    rms_kmh: tuple[float, ...] = ()

    def at(self, held_s: float) -> float:
        """The RMS error after `held_s` seconds: linear between the lags measured and
        before the first; NaN past the last. A short history says nothing of longer holds:
        10 s standing, or 10 s pulling away, then the car stops or pulls away again (the
        device matrix's thesis class: extrapolated, the filter held through it)."""
        lags, rms = self.lags_s, self.rms_kmh
        if not lags:
            return math.nan
        if not held_s > 0:
            return 0.0
        if held_s > lags[-1] + 1e-9:
            return math.nan
        i = bisect_left(lags, held_s)
        if i == 0:
            return rms[0] * held_s / lags[0]
        if i == len(lags):
            return rms[-1]
        w = (held_s - lags[i - 1]) / (lags[i] - lags[i - 1])
        return rms[i - 1] + w * (rms[i] - rms[i - 1])

    def head(self, stop: int) -> HoldGrowth:
        return self  # learnt from the history alone: no epoch to cut


def hold_growth(time_s: np.ndarray, gps_seen_kmh: np.ndarray, interval_s: float) -> HoldGrowth:
    """From the GPS speeds seen (NaN: not seen, or after the refit) on epochs `interval_s`
    apart: per lag, the RMS change of the speed over it, from the last `RECENT_S`."""
    seen = np.flatnonzero(np.isfinite(gps_seen_kmh))
    if seen.size < MIN_PAIRS or not interval_s > 0:
        return HoldGrowth()
    last_s = float(time_s[seen[-1]])
    first = int(np.searchsorted(time_s, last_s - RECENT_S))
    speed = gps_seen_kmh[first : seen[-1] + 1]
    lags: list[float] = []
    rms: list[float] = []
    for lag_s in LAGS_S:
        step = max(1, round(lag_s / interval_s))
        if step >= speed.size:
            break
        change = speed[step:] - speed[:-step]
        change = change[np.isfinite(change)]
        if change.size >= MIN_PAIRS:
            lags.append(lag_s)
            rms.append(math.sqrt(float(np.mean(change * change))))
    return HoldGrowth(tuple(lags), tuple(rms))


def reckoning_growth(
    time_s: np.ndarray,
    gps_seen_kmh: np.ndarray,
    accel_counts: np.ndarray,
    counts_per_g: float,
    interval_s: float,
    bias_window_s: float = 30.0,
) -> HoldGrowth:
    """What integrating the forward reading errs on this drive, as `hold_growth` says what
    holding does: from each epoch t of the last `RECENT_S` with GPS there, `bias_window_s`
    before and a lag on, the GPS speed at t carried by the reading less the bias of the
    window before it (what the filter learns before an outage), against the GPS speed a
    lag on; the RMS of that per lag. The reading as the filter takes it (its axis, its
    grade off), NaN epochs as no acceleration."""
    seen = np.flatnonzero(np.isfinite(gps_seen_kmh))
    if seen.size < MIN_PAIRS or not interval_s > 0:
        return HoldGrowth()
    c = GRAVITY_MS2 / counts_per_g
    dt = np.r_[0.0, np.diff(np.asarray(time_s, dtype=np.float64))]
    accel = np.nan_to_num(np.asarray(accel_counts, dtype=np.float64))
    integral = np.cumsum(accel * dt) * c  # m/s the reading adds from the first epoch
    speed = np.asarray(gps_seen_kmh, dtype=np.float64) / KMH_PER_MS
    last_s = float(time_s[seen[-1]])
    first = int(np.searchsorted(time_s, last_s - RECENT_S))
    window = max(1, round(bias_window_s / interval_s))
    stop = seen[-1] + 1
    starts = np.arange(max(first, window), stop)
    if starts.size < MIN_PAIRS:
        return HoldGrowth()
    elapsed_w = time_s[starts] - time_s[starts - window]
    # the bias of the window before t, m/s^2: what the reading added beyond the GPS change
    bias = (
        (integral[starts] - integral[starts - window]) - (speed[starts] - speed[starts - window])
    ) / np.where(elapsed_w > 0, elapsed_w, np.nan)
    lags: list[float] = []
    rms: list[float] = []
    for lag_s in LAGS_S:
        step = max(1, round(lag_s / interval_s))
        ok = starts + step < stop
        if not ok.any():
            break
        at, on = starts[ok], starts[ok] + step
        held = time_s[on] - time_s[at]
        error = (speed[at] + integral[on] - integral[at] - bias[ok] * held) - speed[on]
        error = error[np.isfinite(error)] * KMH_PER_MS
        if error.size >= MIN_PAIRS:
            lags.append(lag_s)
            rms.append(math.sqrt(float(np.mean(error * error))))
    return HoldGrowth(tuple(lags), tuple(rms))
