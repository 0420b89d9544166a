"""Static bias of the forward axis (METHOD.md section 2, rule in section 9), and its
least-squares estimate for drives that never stand still before their first outage.

Where the car stands at the start, the mean forward reading there is the bias
(the thesis's rule). A drive that starts moving has no such window; the bias is
then what the accelerometer reads beyond what the GPS speed changes explain:
per fix interval, a[k] - dv/dt, averaged over every interval seen so far (the
GPS lag compensated, the withheld GPS never used). Its sigma is the standard
error of that mean, so the Kalman filter starts from it as wide as it is known.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gpsg_viz.units import GRAVITY_MS2, KMH_PER_MS

NO_BIAS_SIGMA_COUNTS = 5.0  # how little a bias of 0, used for want of any estimate, is known
MIN_LS_INTERVALS = 5  # fix intervals the least-squares bias needs (a 5 s history at 1 Hz)


@dataclass(frozen=True)
class BiasEstimate:
    """The bias in counts and the epochs it was averaged over (empty when it fell back to 0)."""

    counts: float
    first_epoch: int
    last_epoch: int  # inclusive; last < first when no window was found
    warning: str | None = None
    sigma_counts: float = math.nan  # standard error of the estimate (NaN: given, not estimated)
    how: str = "stationary"  # "stationary", "least squares", "given" or "none"


def stationary_bias(
    accel_counts: np.ndarray,
    gps_kmh: np.ndarray,
    start: int,
    max_speed_kmh: float = 0.5,
    steady_counts: float = 3.0,
    min_epochs: int = 3,
) -> BiasEstimate:
    """Mean forward counts over the stationary window that opens the used epochs.

    The window runs from the start epoch while GPS reads standing
    (<= max_speed_kmh) and each epoch's counts stay within steady_counts of the
    window's running mean: GPS lags the car, so the first seconds of motion
    still read 0 km/h, and the steadiness test keeps them out of the bias.
    """
    values: list[float] = []
    k = start
    while k < accel_counts.size:
        speed, counts = gps_kmh[k], accel_counts[k]
        if not (np.isfinite(speed) and speed <= max_speed_kmh and np.isfinite(counts)):
            break
        if values and abs(counts - np.mean(values)) > steady_counts:
            break
        values.append(float(counts))
        k += 1
    if len(values) < min_epochs:
        return BiasEstimate(
            0.0,
            start,
            start - 1,
            warning=f"no stationary window of {min_epochs}+ epochs after the start: bias 0 used",
            sigma_counts=NO_BIAS_SIGMA_COUNTS,
            how="none",
        )
    sigma = float(np.std(values, ddof=1) / math.sqrt(len(values)))
    return BiasEstimate(float(np.mean(values)), start, start + len(values) - 1, None, sigma)


def least_squares_bias(
    accel_counts: np.ndarray,
    gps_seen_kmh: np.ndarray,
    time_s: np.ndarray,
    start: int,
    counts_per_g: float,
    min_intervals: int = MIN_LS_INTERVALS,
) -> BiasEstimate | None:
    """The mean of a[k] - dv/dt over the fix intervals from the start with GPS at both ends
    (counts); None with fewer than `min_intervals` of them. `gps_seen_kmh` must already
    be lag-compensated and NaN where the methods may not see GPS."""
    counts_per_ms2 = counts_per_g / GRAVITY_MS2
    dt = np.diff(time_s[start:])
    with np.errstate(invalid="ignore", divide="ignore"):
        dv_counts = np.diff(gps_seen_kmh[start:]) / KMH_PER_MS / dt * counts_per_ms2
    residual = accel_counts[start + 1 :] - dv_counts
    ok = np.flatnonzero(np.isfinite(residual) & (dt > 0))
    if ok.size < min_intervals:
        return None
    values = residual[ok]
    sigma = float(np.std(values, ddof=1) / math.sqrt(values.size))
    first, last = start + 1 + int(ok[0]), start + 1 + int(ok[-1])
    return BiasEstimate(float(values.mean()), first, last, None, sigma, "least squares")


WALK_HORIZON_S = 30.0  # the span over which the bias's wander is measured: an outage's


def bias_walk(
    accel_counts: np.ndarray,
    gps_seen_kmh: np.ndarray,
    time_s: np.ndarray,
    start: int,
    counts_per_g: float,
    horizon_s: float = WALK_HORIZON_S,
) -> float:
    """How fast the reading beyond the GPS speed changes wanders, counts/sqrt(s) (NaN: too
    little history): a random walk's rate fitted to the change of its mean from one
    `horizon_s` span to the next, less what the reading's own noise gives.

    Where nothing measures the road's grade, g sin(grade) is in that reading: the bias
    the filter learns before an outage is then the grade there, and it wanders as the
    road does. A filter told the bias walks 0.02 counts/sqrt(s) on a hilly road is sure
    of a bias that is 4 counts off 30 s on (the phone highway class of the device
    matrix): this is the rate it can honestly claim."""
    counts_per_ms2 = counts_per_g / GRAVITY_MS2
    t = time_s[start:]
    dt = np.diff(t)
    with np.errstate(invalid="ignore", divide="ignore"):
        dv_counts = np.diff(gps_seen_kmh[start:]) / KMH_PER_MS / dt * counts_per_ms2
    residual = accel_counts[start + 1 :] - dv_counts
    ok = np.isfinite(residual) & (dt > 0)
    if ok.sum() < 4:
        return math.nan
    at, values = t[1:][ok], residual[ok]
    span = np.floor((at - at[0]) / horizon_s).astype(np.int64)
    count = np.bincount(span)
    sums = np.bincount(span, weights=values)
    full = count >= max(3, int(0.5 * horizon_s / max(float(np.median(dt[dt > 0])), 1e-9)))
    if full.sum() < 2:
        return math.nan
    means = sums[full] / count[full]
    spans = np.flatnonzero(full)
    consecutive = np.diff(spans) == 1
    if not consecutive.any():
        return math.nan
    change = np.diff(means)[consecutive]
    noise_var = float(np.var(np.diff(values))) / 2.0  # white noise: var(r1 - r0) = 2 var
    per_mean = noise_var / float(np.median(count[full]))
    wander = float(np.mean(change * change)) - 2.0 * per_mean
    return math.sqrt(max(wander, 0.0) / horizon_s)
