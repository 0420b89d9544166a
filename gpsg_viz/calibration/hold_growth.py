"""How far the speed moves in t seconds on this drive: the error holding GPS makes.

Holding the last GPS speed through an outage is wrong by v(t0 + t) - v(t0). How large
that is depends on the drive (a highway at a steady 100 km/h, a city street of stops),
and the log's own GPS history says it: the RMS of v(t + lag) - v(t) over the speeds seen
before the refit, at lags of 1 s to 2 min. A method that knows its own error can then
tell when holding would do better (the Kalman filter does: kalman.py).
"""

from __future__ import annotations

import math
from bisect import bisect_left
from dataclasses import dataclass

import numpy as np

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
