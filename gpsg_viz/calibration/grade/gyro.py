"""The road's grade carried through outages by the gyroscope (`--grade gyro`).

Without a vertical reference the filter learns g sin(grade) as bias before an outage and
keeps it through, however the road changes. A gyroscope measures the car's pitch rate:
about the car's lateral axis l = f x r (f the forward axis as the accelerometer reads it,
r the direction of its mean reading), a nose-up turn is positive whichever way the sensor
reports gravity (iOS and Android flip f and r together). Gravity's share of the forward
reading, counts_per_g sin(pitch), then changes at counts_per_g cos(pitch) d(pitch)/dt:
the filter moves its bias by that much each epoch (kalman.py), GPS correcting what is
left. The sensor's pitch, not the road's: a nose that dives under braking tilts the
accelerometer as well.

What is learnt from the history alone (before the refit in force), as every calibration:
- the gyro's bias about l: from the fit below where its slope is known and fits (the
  bias in motion, where outages are: a raw gyroscope's differs from its bias standing,
  sample_trip -0.87 deg/s against -0.76), else the mean rate of the latest stop GPS saw
  (the car does not pitch there), its sigma the spread between stops (one stop: a
  phone's typical drift), else a prior;
- a check of the sign and scale: the counts GPS does not explain (forward counts less
  dv/dt) against counts_per_g times the integrated pitch, a linear trend beside (the
  gyro's bias), by least squares, with a covariance for residuals correlated in time
  (they difference GPS speeds). A slope far from 1, known well, says the gyroscope does
  not measure this accelerometer's pitch (other axes, another device): it is not used,
  and the reason says so. A history too flat to tell is trusted on the geometry; so is
  one whose integrated pitch is mostly the rate's own noise (a flat road), which the
  counts cannot follow. One too short for the check is not used yet: nothing vouches
  for it (sample_trip's first window, 17 s in: a raw gyroscope trusted there ended kf
  86 km/h off, 0 without it). A slope near 1, known well, is `verified`;
- the wander the bias must still follow once the gyroscope carries the grade (bias.py's
  bias_walk of the reading less the grade it gives, its angle random walk at least):
  where it is no less than the reading's own, the gyroscope does not pay (`auto` leaves
  it off, prepare.grade_in_force).

A bias error e (rad/s) left after that costs g e t^2 / 2 of speed after t s: its sigma
enters the filter's variance (kalman.py, as the axis's leak does).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from gpsg_viz.calibration.bias import bias_walk
from gpsg_viz.calibration.gyro_rates import RateIntegral
from gpsg_viz.logs.model import Gyroscope
from gpsg_viz.units import GRAVITY_MS2, KMH_PER_MS

STANDING_KMH = 0.5  # GPS speeds at or below this, at both ends of an epoch: standing
MIN_STOP_EPOCHS = 5  # the bias from stops wants this many standing epochs
MIN_FIT_EPOCHS = 30  # the history's check wants this many epochs with GPS
MAX_SLOPE_SE = 0.25  # a slope known to better than this is a verdict, else too flat to tell
SLOPE_RANGE = (0.6, 1.6)  # a slope in here fits the gyroscope measuring this pitch
MIN_RELIABILITY = 0.75  # at least this share of the pitch's spread the car's, for a verdict
# where nothing measured it: a phone's calibrated gyroscope drifts 0.01-0.05 deg/s
PRIOR_BIAS_SIGMA_RAD_S = math.radians(0.03)
MIN_BIAS_SIGMA_RAD_S = math.radians(0.002)  # the floor of a measured one (its noise)


@dataclass(frozen=True)
class GyroPitch:
    """The gyroscope's pitch as the filter takes it (products.GYRO), per epoch."""

    rate_counts_per_s: np.ndarray  # how fast gravity's share of the forward reading moves
    bias_rad_s: float  # the gyro's bias about the lateral axis, taken off
    bias_sigma_rad_s: float
    how: str  # where the bias came from: "stops", "history" or "prior"
    slope: float = math.nan  # the history's check: unexplained counts per gyro count (~1)
    slope_se: float = math.nan
    trusted: bool = True
    reason: str = ""
    source: str = ""  # the log's gyroscope (Gyroscope.source)
    # how fast the forward reading's wander beyond the GPS speed's changes and the
    # gyroscope's grade goes on (counts/sqrt(s)): what the filter's bias must still follow
    walk_counts_per_sqrt_s: float = math.nan

    @property
    def verified(self) -> bool:
        """The history's forward counts follow this gyroscope's pitch at a slope near 1,
        known well: the forward axis reads gravity as the pitch about f x r says it must,
        which an axis turned off the car's would not (it vouches for the axis where the
        grade swamps the speed's changes: the device matrix's highway class, r 0.2)."""
        return self.trusted and self.slope_se <= MAX_SLOPE_SE

    def takes_out_wander(self, raw_walk_counts_per_sqrt_s: float) -> bool:
        """Whether carrying the grade leaves the bias less to follow than the reading's own
        wander (bias.py's bias_walk): on a flat road the gyroscope only adds its noise and
        its bias's error (the device matrix's stopgo class, kf 0.45 -> 0.84 km/h with it),
        on a hilly one it takes out the grade's change. Too little history: no."""
        return self.trusted and self.walk_counts_per_sqrt_s < raw_walk_counts_per_sqrt_s

    def head(self, stop: int) -> GyroPitch:
        return replace(self, rate_counts_per_s=self.rate_counts_per_s[:stop])


def epoch_rates(gyro: Gyroscope, epoch_time_s: np.ndarray) -> np.ndarray:
    """The mean rate (n, 3) over each epoch's interval (t_(k-1), t_k] (the first epoch's:
    NaN), from the rate's running integral (gyro_rates.py): the readings of that interval
    alone, NaN where the gyroscope does not cover it."""
    return RateIntegral.of(gyro).mean_rates(epoch_time_s)


def pitch_axis(forward: np.ndarray, mean_reading: np.ndarray) -> np.ndarray | None:
    """l = f x r, unit, in the sensor frame: a positive rate about it turns the nose up
    (None: the two are parallel or unknown)."""
    lateral = np.cross(np.asarray(forward, np.float64), np.asarray(mean_reading, np.float64))
    norm = float(np.linalg.norm(lateral))
    if not (math.isfinite(norm) and norm > 1e-6):
        return None
    return lateral / norm


def fit_gyro_pitch(
    pitch_rad_s: np.ndarray,
    forward_counts: np.ndarray,
    gps_kmh: np.ndarray,
    time_s: np.ndarray,
    counts_per_g: float,
    source: str = "",
    start: int = 0,
) -> GyroPitch:
    """The pitch product from per-epoch pitch rates (rad/s, about `pitch_axis`), the epochs'
    mean forward counts and the GPS speed the history saw (NaN: unseen), from epoch
    `start` (the method's first)."""
    pitch = np.asarray(pitch_rad_s, dtype=np.float64)
    gps_ms = np.asarray(gps_kmh, dtype=np.float64) / KMH_PER_MS
    dt = np.r_[np.nan, np.diff(np.asarray(time_s, dtype=np.float64))]
    both = np.isfinite(gps_ms) & np.isfinite(np.r_[np.nan, gps_ms[:-1]]) & np.isfinite(pitch)
    standing = both & (gps_ms * KMH_PER_MS <= STANDING_KMH)
    standing &= np.r_[False, gps_ms[:-1] * KMH_PER_MS <= STANDING_KMH]
    check = _history_check(pitch, forward_counts, gps_ms, dt, both, counts_per_g)
    slope, slope_se, trend_bias, trend_se = check
    stops = _stop_means(pitch, standing)
    # the trend's bias means something only where the slope is known and fits: the counts
    # follow the pitch (on a flat road both read 0, and so would the bias)
    checked = slope_se <= MAX_SLOPE_SE and SLOPE_RANGE[0] <= slope <= SLOPE_RANGE[1]
    in_motion = checked and math.isfinite(trend_bias) and trend_se < PRIOR_BIAS_SIGMA_RAD_S
    if in_motion:  # outages are in motion, and a raw gyroscope's bias moving is not its
        bias, sigma, how = trend_bias, trend_se, "history"  # bias standing (sample_trip)
    elif stops:
        bias = stops[-1]  # the latest: a raw gyroscope's bias wanders with its temperature
        sigma = float(np.std(stops, ddof=1)) if len(stops) > 1 else PRIOR_BIAS_SIGMA_RAD_S
        how = "stops"
    else:
        bias, sigma, how = 0.0, PRIOR_BIAS_SIGMA_RAD_S, "prior"
    sigma = max(sigma, MIN_BIAS_SIGMA_RAD_S)
    trusted, reason = True, ""
    if math.isfinite(slope_se) and slope_se <= MAX_SLOPE_SE:
        if not SLOPE_RANGE[0] <= slope <= SLOPE_RANGE[1]:
            trusted = False
            reason = (
                f"the history's counts follow the gyroscope's pitch at {slope:+.2f} "
                f"(+-{slope_se:.2f}), not 1: it does not measure this accelerometer's pitch"
            )
    elif slope_se == math.inf:
        reason = (
            "too little grade to check the gyroscope on: the rate's noise (its suspension's "
            "pitching with it) is most of the pitch it integrated"
        )
    elif math.isfinite(slope_se):
        reason = f"a history too flat to check the gyroscope (slope sigma {slope_se:.2f})"
    else:
        trusted, reason = False, "too little history to check the gyroscope"
    rate = np.where(np.isfinite(pitch), (pitch - bias) * counts_per_g, 0.0)
    if not trusted:
        rate = np.zeros_like(rate)
    # the wander the filter's bias must still follow once the gyroscope carries the grade
    grade_counts = np.cumsum(np.where(np.isfinite(dt), rate * dt, 0.0))
    walk = bias_walk(
        np.asarray(forward_counts, np.float64) - grade_counts,
        np.asarray(gps_kmh, dtype=np.float64),
        np.asarray(time_s, dtype=np.float64),
        start,
        counts_per_g,
    )
    # the rate's own noise, integrated, walks the grade it carries (its angle random walk):
    # a floor where the history's wander is too noisy to show it
    arw = _rate_noise_rad_s(pitch[start:]) * counts_per_g * math.sqrt(_typical(dt[start:]))
    if trusted and math.isfinite(arw):
        walk = max(walk, arw) if math.isfinite(walk) else arw
    return GyroPitch(rate, bias, sigma, how, slope, slope_se, trusted, reason, source, walk)


def _rate_noise_rad_s(pitch: np.ndarray) -> float:
    """The per-epoch rate's white noise, rad/s, from its epoch-to-epoch changes, robustly
    (the median absolute change). In a car that counts the suspension's pitching too, a
    bound rather than the sensor's noise (trip2: 7.5 mrad/s so, 0.7 standing); the
    standing figure, taken instead, made the filter surer than the raw gyroscopes of the
    shared drives deserve (`--grade gyro`: trip2 4.90 -> 5.61 km/h mean)."""
    change = np.diff(pitch[np.isfinite(pitch)])
    if change.size < MIN_FIT_EPOCHS:
        return math.nan
    return 1.4826 * float(np.median(np.abs(change - np.median(change)))) / math.sqrt(2.0)


def _typical(dt: np.ndarray) -> float:
    ok = dt[np.isfinite(dt) & (dt > 0)]
    return float(np.median(ok)) if ok.size else math.nan


def _stop_means(pitch: np.ndarray, standing: np.ndarray) -> list[float]:
    """The mean rate of each stop of MIN_STOP_EPOCHS standing epochs or more, in order:
    their spread is how far the bias wanders from one stop to the next, which the noise
    within a stop does not say (sample_trip: 0.3 deg/s between stops, 0.003 within)."""
    means = []
    edges = np.flatnonzero(np.diff(np.r_[0, standing.astype(np.int8), 0]))
    for first, end in zip(edges[::2], edges[1::2], strict=True):
        if end - first >= MIN_STOP_EPOCHS:
            means.append(float(np.mean(pitch[first:end])))
    return means


def _history_check(
    pitch: np.ndarray,
    forward_counts: np.ndarray,
    gps_ms: np.ndarray,
    dt: np.ndarray,
    both: np.ndarray,
    counts_per_g: float,
) -> tuple[float, float, float, float]:
    """(slope, its sigma, the gyro bias the trend gives, its sigma) of the unexplained
    counts against counts_per_g times the integrated pitch; NaNs where too little."""
    nans = (math.nan,) * 4
    if both.sum() < MIN_FIT_EPOCHS:
        return nans
    counts_per_ms2 = counts_per_g / GRAVITY_MS2
    with np.errstate(invalid="ignore", divide="ignore"):
        dv = np.r_[np.nan, np.diff(gps_ms)] / dt
    unexplained = np.asarray(forward_counts, np.float64) - dv * counts_per_ms2
    turned = np.where(np.isfinite(pitch) & np.isfinite(dt), pitch * dt, 0.0)
    angle = np.cumsum(turned) - turned / 2.0  # the epoch's mean: its counts are a mean too
    elapsed = np.cumsum(np.where(np.isfinite(dt), dt, 0.0))
    use = both & np.isfinite(unexplained)
    if use.sum() < MIN_FIT_EPOCHS:
        return nans
    y = unexplained[use]
    x = np.column_stack([np.ones(y.size), elapsed[use], counts_per_g * angle[use]])
    x_mean = x[:, 1:].mean(axis=0)
    x[:, 1:] -= x_mean  # centred: the columns' scales stay apart
    coef, *_ = np.linalg.lstsq(x, y, rcond=None)
    residual = y - x @ coef
    steps = np.where(np.isfinite(dt[use]), dt[use], 0.0)
    # the integrated rate's own walk, counts^2 per second (NaN: its noise unknown)
    walk_var = (_rate_noise_rad_s(pitch[use]) * counts_per_g) ** 2 * _typical(dt[use])
    try:
        cov = differenced_covariance(x, residual, walk_var if walk_var > 0 else 0.0, steps)
    except np.linalg.LinAlgError:
        return nans
    slope, trend = float(coef[2]), float(coef[1])
    slope_se = math.sqrt(max(cov[2, 2], 0.0))
    if not (math.isfinite(slope) and slope_se > 0):
        return nans
    # e = b0 - counts_per_g slope bias t + counts_per_g slope angle: the trend is the bias
    # (the slope as fitted: the angle's own noise pulls it and the trend's share alike).
    # The angle grows by the bias each second, so trend and slope are known together far
    # better than apart: the bias's sigma from both and their covariance (first order)
    scale = counts_per_g * (slope if abs(slope) > 0.1 else 1.0)
    gradient = np.array([-1.0 / scale, trend / (scale * slope) if abs(slope) > 0.1 else 0.0])
    trend_se = math.sqrt(max(float(gradient @ cov[1:, 1:] @ gradient), 0.0))
    reliable = _reliability(x, walk_var)
    if reliable < MIN_RELIABILITY:
        slope_se = math.inf  # the slope says nothing of the gyroscope: too flat to tell
    else:  # the regressor's own noise pulls the slope toward 0 by this much
        slope, slope_se = slope / reliable, slope_se / reliable
    return slope, slope_se, -trend / scale, trend_se


def _reliability(x: np.ndarray, walk_var_per_s: float) -> float:
    """The share of the integrated pitch's spread (x's last column, beyond its line in time)
    that is the car's pitch, not the gyroscope's angle random walk: a walk of D per second
    spreads by D T / 15 about its line over T s (NaN D: none is the car's, as far as can
    be told). On a flat road the walk is all there is, and the counts do not follow it:
    the slope reads 0 (stopgo: +0.02 +- 0.13)."""
    line, *_ = np.linalg.lstsq(x[:, :2], x[:, 2], rcond=None)
    spread = float(np.var(x[:, 2] - x[:, :2] @ line))
    span = float(x[-1, 1] - x[0, 1])
    if not (spread > 0 and math.isfinite(walk_var_per_s)):
        return 0.0
    return max(1.0 - walk_var_per_s * span / 15.0 / spread, 0.0)


def differenced_covariance(
    x: np.ndarray,
    residual: np.ndarray,
    walk_var_per_s: float = 0.0,
    dt: np.ndarray | None = None,
) -> np.ndarray:
    """The least-squares coefficients' covariance where the residuals are white noise (the
    accelerometer's) plus differenced white noise (GPS speeds differenced: a lag-1
    autocovariance of at most half the variance, negative) plus a random walk of
    `walk_var_per_s` (the integrated gyroscope's noise: what `x`'s regressor misses).

    The first two from the residuals' own autocovariances at lags 0 and 1; the walk's,
    whose covariance is walk_var min(t_i, t_j), as the sum over epochs k of dt_k S_k S_k'
    with S_k the sum of x's rows from k on. The sum of differenced noise over a span
    telescopes, which white-noise, Newey-West and block formulas do not see: they read
    the simulated highway phone's gyro bias as known to 0.013-0.024 deg/s where it was
    0.0003 off."""
    n, k = x.shape
    lag0 = float(residual @ residual) / n
    lag1 = float(residual[1:] @ residual[:-1]) / n
    lag1 = min(max(lag1, -lag0 / 2.0), lag0 / 2.0)  # a covariance (tridiagonal, positive)
    meat = lag0 * (x.T @ x) + lag1 * (x[1:].T @ x[:-1] + x[:-1].T @ x[1:])
    if walk_var_per_s > 0 and dt is not None:
        tails = np.cumsum(x[::-1], axis=0)[::-1]
        meat = meat + walk_var_per_s * (tails * dt[:, None]).T @ tails
    bread = np.linalg.inv(x.T @ x)
    return bread @ meat @ bread * (n / max(n - k, 1))
