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
- Slow or standing: where the last `window_m` took more than `max_epochs`, the
  grade is held: the car has not moved enough to tell (and a standing car's
  barometer drifts with the weather and the ventilation).
- The result is clipped to +-`max_grade` (15 %): no road is steeper, and the
  barometer jumps when a door or window opens.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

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

    def update(self, step_m: float, height_m: float) -> float:
        """Advance by `step_m` of travel to a barometric height; the grade (rise over run)."""
        p = self.params
        self.distance_m += max(step_m, 0.0)
        if not math.isfinite(height_m):
            return self.grade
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
