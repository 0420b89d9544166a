"""Road grade from GPS altitude against distance travelled (issue 7).

On a slope the accelerometer's forward axis also reads the component of gravity
along the road, g * sin(theta): a 1 % grade is 0.098 m/s^2, about 0.6 counts of
the thesis sensor (64 counts per g), more than its static bias, and it changes
along the road. Left in through a 30 s outage, a 1 % grade is 2.9 m/s (10.6 km/h)
of speed error. This module estimates the grade so the methods can subtract it.

Method. Distance d is the trapezoid integral of the GPS speed (SOG is horizontal,
so d is the horizontal run). The grade at a fix is the slope dh/dd of a straight
line fitted by least squares to the fixes whose distance lies within `window_m`
behind it; tan(theta) = rise over run, so theta = atan(grade).

- Causal, not centred: the estimate at a fix uses only fixes at or before it.
  It is what is carried into an outage, and at an outage's start a centred
  window would need altitude from inside the outage, which the methods must
  not see. The value carried is then one the rule also produces while GPS is
  present, so it can be checked there. The price is a lag: after a change of
  grade the estimate needs one window of travel to reach it.
- Window length. With n independent fixes of altitude noise sigma_h spread
  evenly over L metres, the slope's 1-sigma error is sigma_h / sqrt(n L^2 / 12);
  at 1 Hz and speed v, n = L / v, so it falls as L^-1.5 and grows as sqrt(v).
  For sigma_h = 1.5 m (tests/test_grade.py measures the same) L = 100 m gives
  1.9 % at 50 km/h and 2.7 % at 100 km/h: worse than no compensation on most
  roads. 300 m gives 0.37 / 0.53 %, 500 m 0.17 / 0.24 %. 0.5 % at two sigma on
  the highway needs about 500 m. Road grade changes over hundreds of metres to
  kilometres, and a 30 s outage at 100 km/h covers 830 m, so a longer window
  would describe the road ahead no better. Hence window_m = 500.
- Real altitude is worse than white noise: it wanders. On the shared iPhone
  drive (../shared/data/ikhyd_iphone_car, urban, 1 Hz) GPS altitude moves
  only 0.3-0.5 m from fix to fix, yet wanders by about 2 m RMS against the
  phone's barometer. Over 500 m windows the grade from GPS differs from the
  barometer's by about 1 % RMS (2 % at 200 m), 6-8 times the sigma below.
- Weights. Every fix has the same altitude sigma (alt_sigma_m), so weighted
  least squares with weights 1/alt_sigma_m^2 is the ordinary fit; the weights
  set sigma = alt_sigma_m / sqrt(sum (d_i - mean d)^2). That sigma assumes
  independent fixes; real GPS altitude error is correlated over seconds to
  minutes (see above), so it is a lower bound.
- Standing still. A fix joins the fit only when the distance grew by at least
  MIN_POINT_SPACING_M since the last one joined: GPS altitude error is
  correlated in time, so a minute spent at one spot must not weigh like a
  minute of driving. Where no fix joins, the estimate is held.
- Not enough travel. Where the fixes in the window span less than
  `min_distance_m`, the previous estimate is held (NaN before the first).
- No GPS. An epoch with no GPS speed or no altitude (outage, gap) adds no fix;
  the last estimate and its sigma are held and the epoch is flagged `carried`.
  Sigma is held rather than grown: growing it needs a model of how grade varies
  along the road, which a caller can apply from the distance covered since.
  Distance is bridged across such gaps by the trapezoid of the speeds on either
  side; after a long outage the window then holds only fixes from after it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gpsg_viz.units import KMH_PER_MS

MIN_POINT_SPACING_M = 1.0  # a fix joins the fit only this far past the last one that joined


@dataclass(frozen=True)
class GradeEstimate:
    """The grade along the drive, per epoch, with its uncertainty."""

    grade: np.ndarray  # rise over run (0.01 = 1 %), NaN where unknown
    sigma: np.ndarray  # 1-sigma of grade for independent fixes (a lower bound), NaN with it
    distance_m: np.ndarray  # cumulative horizontal distance from the GPS speed (trapezoid)
    carried: np.ndarray  # bool: no GPS speed or altitude here, the last estimate is held


def cumulative_distance_m(time_s: np.ndarray, gps_kmh: np.ndarray) -> np.ndarray:
    """Trapezoid integral of the GPS speed over consecutive fixes that have one.

    Across epochs without speed the distance is held, and the next fix adds the
    trapezoid of the speeds on either side of the gap: exact for a steady change
    of speed, and it keeps fixes before a short gap at the right distance.
    """
    distance_m = np.zeros(time_s.shape, dtype=float)
    have = np.flatnonzero(np.isfinite(gps_kmh))
    if have.size == 0:
        return distance_m
    speed_ms = gps_kmh[have] / KMH_PER_MS
    steps_m = 0.5 * (speed_ms[1:] + speed_ms[:-1]) * np.diff(time_s[have])
    at_fix_m = np.concatenate(([0.0], np.cumsum(steps_m)))
    # every epoch takes the distance of the last fix with a speed at or before it
    last = np.searchsorted(have, np.arange(time_s.size), side="right") - 1
    distance_m[last >= 0] = at_fix_m[last[last >= 0]]
    return distance_m


def estimate_grade(
    time_s: np.ndarray,
    gps_kmh: np.ndarray,
    alt_m: np.ndarray,
    window_m: float = 500.0,
    min_distance_m: float = 30.0,
    alt_sigma_m: float = 2.0,
) -> GradeEstimate:
    """Grade per epoch by a causal least-squares fit of altitude against distance.

    `gps_kmh` is the GPS speed the methods may see (NaN in outages and gaps);
    `alt_m` the GPS altitude per epoch, NaN where there is none (the caller masks
    it inside outages). See the module docstring for the rules and the window.
    """
    time_s = np.asarray(time_s, dtype=float)
    gps_kmh = np.asarray(gps_kmh, dtype=float)
    alt_m = np.asarray(alt_m, dtype=float)
    if not (time_s.shape == gps_kmh.shape == alt_m.shape and time_s.ndim == 1):
        raise ValueError("time_s, gps_kmh and alt_m must be 1-D arrays of the same length")
    if not (window_m > 0 and 0 < min_distance_m <= window_m and alt_sigma_m > 0):
        raise ValueError("need window_m > 0, 0 < min_distance_m <= window_m, alt_sigma_m > 0")

    n = time_s.size
    distance_m = cumulative_distance_m(time_s, gps_kmh)
    fix = np.isfinite(gps_kmh) & np.isfinite(alt_m)
    grade = np.full(n, np.nan)
    sigma = np.full(n, np.nan)
    point_d: list[float] = []  # distance and altitude of the fixes that joined the fit
    point_h: list[float] = []
    first = 0  # index into point_d of the oldest fix inside the window
    value, value_sigma = np.nan, np.nan
    for k in range(n):
        if fix[k] and (not point_d or distance_m[k] - point_d[-1] >= MIN_POINT_SPACING_M):
            point_d.append(float(distance_m[k]))
            point_h.append(float(alt_m[k]))
            while point_d[-1] - point_d[first] > window_m:
                first += 1
            d = np.asarray(point_d[first:])
            if d[-1] - d[0] >= min_distance_m:
                h = np.asarray(point_h[first:])
                d_c = d - d.mean()  # centred: the slope does not depend on the intercept
                sxx = float(d_c @ d_c)
                value = float(d_c @ (h - h.mean())) / sxx
                value_sigma = alt_sigma_m / math.sqrt(sxx)
        grade[k], sigma[k] = value, value_sigma
    return GradeEstimate(grade=grade, sigma=sigma, distance_m=distance_m, carried=~fix)


def grade_correction_counts(grade: np.ndarray, counts_per_g: float) -> np.ndarray:
    """Counts to subtract from the forward axis: counts_per_g * sin(atan(grade)).

    Uphill, the forward axis reads +g * sin(theta) on top of the car's
    acceleration (the road pushes back against gravity). Where the grade is
    unknown (NaN) the correction is 0: no compensation rather than a NaN that
    would stop the integration.
    """
    grade = np.asarray(grade, dtype=float)
    return np.nan_to_num(counts_per_g * np.sin(np.arctan(grade)), nan=0.0)
