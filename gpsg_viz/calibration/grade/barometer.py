"""Road grade from a barometer against the method's own distance, through GPS outages.

GPS altitude is gone in an outage and, where present, wanders by metres (grade.py);
a phone's barometer keeps measuring, steady to a few centimetres over a minute. The
grade at epoch k is the barometric height gained over the last `window_m` of
distance, divided by that distance: (h_k - h_j) / (s_k - s_j), with j the latest
epoch at least `window_m` behind. The distance s is the method's own (its speed
integrated), so the rule works the same with GPS and without it.

- The window is as short as the barometer's noise allows (`window_for_noise`): its
  noise over the window, sigma_h / window_m, is held to MAX_GRADE_NOISE (0.25 % of
  grade, 0.025 m/s^2, under 1 km/h over a 30 s outage), between 10 m and 40 m. A
  longer window only adds lag: half its length behind the car, 2 s at 36 km/h. The
  40 m of before suit a height noisy at 0.1 m; the iPhone's altimeter, which the
  phone filters itself, is noisy at 0.02-0.03 m (second differences of the drives
  in ../shared/data), so 10 m: on those drives (30 s outages every 2 s, each
  calibrated on what came before it) the filter's mean error at the outages' end
  went 10.2 -> 8.1 km/h on trip2 and 6.3 -> 4.9 on sample_trip.
- Slow or standing: where the last `window_m` took more than `max_epochs`, or the
  last step was shorter than `window_m / max_epochs` (the pace at which it would),
  the grade is held: the car has not moved enough to tell, and a standing car's
  barometer drifts with the weather, the ventilation and the tail of its own
  filtering. That drift is left out of the heights (`drift_m`), so it is no climb
  moving off either. Recomputed over the same run, it became grade (trip2: 4.3 ->
  5.1 % in 8 s standing, 0.34 m), which the filter's standstill updates, reading the
  bias as the reading minus the grade, learnt as bias (-1.9 -> -3.3 counts).
- The result is clipped to +-`max_grade` (15 %): no road is steeper, and the
  barometer jumps when a door or window opens.

Two things a barometer in a car reads besides the road, both estimated from the drive
before an outage with GPS (`estimate_baro_delay`) and undone by the filter:

- Delay. A phone reports its height filtered: the iPhone's climb rate trails what
  the accelerometer and GPS say by 3 s. A grade applied 3 s late costs g * 3 s * the
  change of grade at each end of a hill: a 10 % hill, 10 km/h.
- The cabin's pressure falls with the speed (the air flowing past the car draws on
  its vents): the barometer reads a climb of kappa * v^2 / 2g as the car speeds up,
  kappa 0.12-0.16 on the iPhone drives (1 m at 45 km/h): a phantom 1-2 % of grade
  while accelerating from a stop, the opposite while braking.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from gpsg_viz.units import GRAVITY_MS2, KMH_PER_MS

MAX_GRADE_NOISE = 0.0025  # the grade's error from the height's noise over the window
WINDOW_RANGE_M = (10.0, 40.0)


@dataclass(frozen=True)
class BaroGradeParams:
    window_m: float = 40.0
    max_epochs: int = 30
    max_grade: float = 0.15


def height_noise_m(height_m: np.ndarray) -> float:
    """The white noise of a barometric height, m, from consecutive readings: their
    second differences (a road's climb curves little from one reading to the next),
    median absolute deviation for a robust sigma, over sqrt(6) (the second difference
    of white noise). NaN with fewer than 10 readings."""
    h = np.asarray(height_m, dtype=np.float64)
    h = h[np.isfinite(h)]
    if h.size < 10:
        return math.nan
    second = np.diff(h, 2)
    mad = float(np.median(np.abs(second - np.median(second))))
    return 1.4826 * mad / math.sqrt(6.0)


def window_for_noise(noise_m: float) -> float:
    """The grade window for a height this noisy: noise / MAX_GRADE_NOISE, within
    WINDOW_RANGE_M; the longest where the noise is not known."""
    low, high = WINDOW_RANGE_M
    if not math.isfinite(noise_m):
        return high
    return float(min(max(noise_m / MAX_GRADE_NOISE, low), high))


@dataclass
class BaroGrade:
    """The tracker's state: recent (distance, height) pairs and the grade it last found.

    Small and copyable, so it travels inside a method's snapshot.
    """

    params: BaroGradeParams = field(default_factory=BaroGradeParams)
    distance_m: float = 0.0
    grade: float = 0.0
    history: deque = field(default_factory=deque)
    drift_m: float = 0.0  # the height's change read standing, which is no road's
    last_height_m: float = math.nan

    def update(self, step_m: float, height_m: float) -> float:
        """Advance by `step_m` of travel to a barometric height; the grade (rise over run)."""
        p = self.params
        self.distance_m += max(step_m, 0.0)
        if not math.isfinite(height_m):
            return self.grade
        last_m, self.last_height_m = self.last_height_m, height_m
        if step_m < p.window_m / p.max_epochs and math.isfinite(last_m):
            self.drift_m += height_m - last_m  # standing or creeping: held
            return self.grade
        height_m -= self.drift_m
        history = self.history
        history.append((self.distance_m, height_m))
        while len(history) > p.max_epochs:
            history.popleft()
        # the latest pair at least window_m behind
        behind = None
        for distance, height in reversed(history):
            if self.distance_m - distance >= p.window_m:
                behind = (distance, height)
                break
        if behind is not None:
            run_m = self.distance_m - behind[0]
            grade = (height_m - behind[1]) / run_m
            self.grade = min(max(grade, -p.max_grade), p.max_grade)
        return self.grade


MAX_DELAY_S = 8.0  # the longest barometer delay searched for
MIN_DELAY_PAIRS = 20  # fix intervals the estimate needs
MIN_DELAY_FIT = 0.5  # least R^2 of the barometer's climb rate on the accelerometer's
DELAY_GAIN_RANGE = (0.5, 2.0)  # the barometer's climb over the accelerometer's: 1 in theory
MAX_KAPPA = 0.5  # |kappa| beyond this is no cabin's: a fit that found something else
MAX_CLIMB_NOISE_MS = 0.05  # the barometer's climb rate's noise over the delay fit's span
MAX_SPAN_INTERVALS = 5


@dataclass(frozen=True)
class BaroDelay:
    """How late the barometer reports the height, how much it reads the car's speed,
    and the evidence for both (`estimate_baro_delay`)."""

    delay_s: float  # NaN where it could not be estimated
    kappa: float  # apparent height per v^2 / 2g (the cabin's pressure); NaN with delay_s
    fit: float  # R^2 of the barometer's climb rate at that delay
    gain: float  # the barometer's climb per metre of the accelerometer's (1 in theory)
    pairs: int


def estimate_baro_delay(
    time_s: np.ndarray,
    gps_kmh: np.ndarray,
    accel_counts: np.ndarray,
    height_m: np.ndarray,
    counts_per_g: float,
    max_delay_s: float = MAX_DELAY_S,
    span_intervals: int | None = None,
) -> BaroDelay:
    """The barometer's delay behind the road's height, and its reading of the speed,
    from a drive with GPS (the module docstring says why).

    Over each fix interval the forward reading beyond GPS's dv/dt is g sin(grade) plus
    the bias b, so c_a = v (a - dv/dt) / g is the climb rate plus v b / g. The
    barometer's climb rate at interval k, c_b = dh/dt, is regressed by least squares on
    c_a, v and d(v^2 / 2g)/dt at k - d, and a constant, for every d up to
    `max_delay_s`: c_b = gain c_a + beta v + kappa d(v^2/2g)/dt + const. The delay is
    the d of the best fit; kappa that fit's. On the iPhone drives in ../shared/data the
    best d is 3-4 s (R^2 0.8-0.9), kappa 0.12-0.13.

    Each rate is over `span_intervals` fix intervals (a window starting at every one;
    None: as many as the history's height noise wants, `delay_span_intervals`). A height
    noisy at 0.1-0.2 m, differenced over one second, is a climb rate noisy at 0.15-0.3
    m/s, against 0.6 m/s up 4.5 % at 50 km/h: on the device matrix's barometer class the
    one-second fit fell under MIN_DELAY_FIT on two seeds of three (R^2 0.43-0.46: no
    delay, where the phone's filter was 1.6-2.1 s late), and found a cabin of 0.14 on the
    third (0.10 drawn). Over the span the noise wants they fit at R^2 0.82-0.94, 2 s late,
    kappa 0.08-0.11 (0.08-0.10 drawn); kf went 5.96 -> 3.70 km/h mean. The iPhones'
    altimeter (0.02-0.03 m) keeps one interval.

    Not estimated (NaN) with fewer than MIN_DELAY_PAIRS intervals, a fit under
    MIN_DELAY_FIT (a flat road says nothing of either), a gain outside
    DELAY_GAIN_RANGE or |kappa| over MAX_KAPPA. `gps_kmh` and `height_m` must be NaN
    wherever the methods may not see them (the history only); `accel_counts` is the
    forward reading, counts.
    """
    t = np.asarray(time_s, dtype=np.float64)
    v_ms = np.asarray(gps_kmh, dtype=np.float64) / KMH_PER_MS
    h = np.asarray(height_m, dtype=np.float64)
    a_ms2 = np.asarray(accel_counts, dtype=np.float64) * (GRAVITY_MS2 / counts_per_g)
    step_s = np.diff(t)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_ms = 0.5 * (v_ms[1:] + v_ms[:-1])
        # per interval, each as a change over it (the rates' sums over a span are then
        # their changes over the span: the heights' noise differenced once, not per step)
        climbed_accel = mean_ms * (a_ms2[1:] * step_s - np.diff(v_ms)) / GRAVITY_MS2
        climbed_baro = np.diff(h)
        kinetic_m = np.diff(v_ms * v_ms) / (2.0 * GRAVITY_MS2)
    if span_intervals is None:
        span_intervals = delay_span_intervals(height_noise_m(h))
    span = min(span_intervals, max(step_s.size, 1))
    dt = span_sums(step_s, span)
    with np.errstate(invalid="ignore", divide="ignore"):
        climb_accel = span_sums(climbed_accel, span) / dt
        climb_baro = span_sums(climbed_baro, span) / dt
        kinetic = span_sums(kinetic_m, span) / dt
        mean_ms = span_sums(mean_ms * step_s, span) / dt
    steps = step_s[np.isfinite(step_s) & (step_s > 0)]
    epoch_s = float(np.median(steps)) if steps.size else 1.0
    best = BaroDelay(math.nan, math.nan, math.nan, math.nan, 0)
    # a delay of d epochs pairs the last dt.size - d intervals: no more delays than
    # intervals (a log shorter than max_delay_s; also a rate too fast to loop over)
    for d in range(min(int(max_delay_s / epoch_s) + 1, dt.size)):
        y = climb_baro[d:]
        columns = [x[: x.size - d] for x in (climb_accel, mean_ms, kinetic)]
        ok = np.isfinite(y) & np.logical_and.reduce([np.isfinite(x) for x in columns])
        n = int(np.count_nonzero(ok))
        spread = float(np.var(y[ok])) if n else 0.0
        if n < MIN_DELAY_PAIRS or not spread > 0:
            continue
        design = np.stack([x[ok] for x in columns] + [np.ones(n)], axis=1)
        coef = np.linalg.lstsq(design, y[ok], rcond=None)[0]
        fit = 1.0 - float(np.var(y[ok] - design @ coef)) / spread
        if not fit <= best.fit:  # the first, or better
            best = BaroDelay(d * epoch_s, float(coef[2]), fit, float(coef[0]), n)
    low, high = DELAY_GAIN_RANGE
    plausible = low <= best.gain <= high and abs(best.kappa) <= MAX_KAPPA
    if best.fit >= MIN_DELAY_FIT and plausible:
        return best
    return BaroDelay(math.nan, math.nan, best.fit, best.gain, best.pairs)


def delay_span_intervals(noise_m: float) -> int:
    """The fix intervals the delay fit's climb rates span: as few as hold the height's
    noise, differenced over them, to MAX_CLIMB_NOISE_MS (at 1 Hz: one interval for the
    iPhones' 0.02-0.03 m, five for 0.17 m), at most MAX_SPAN_INTERVALS; one where the
    noise is unknown."""
    if not math.isfinite(noise_m):
        return 1
    return int(
        min(max(math.ceil(math.sqrt(2.0) * noise_m / MAX_CLIMB_NOISE_MS), 1), MAX_SPAN_INTERVALS)
    )


def span_sums(values: np.ndarray, span: int) -> np.ndarray:
    """The sums of `span` consecutive values, one per window start (NaN where any is)."""
    if values.size < span:
        return np.empty(0)
    finite = np.isfinite(values)
    total = np.r_[0.0, np.cumsum(np.where(finite, values, 0.0))]
    gaps = np.r_[0, np.cumsum(~finite)]
    sums = total[span:] - total[:-span]
    return np.where(gaps[span:] - gaps[:-span] == 0, sums, np.nan)
