"""Calibration refitted as the drive goes: what a device in a car knows when an outage begins.

The calibrations (forward axis, GPS lag, bias) are refitted at fixed times of the
drive, each from the log before that time (calibrate.py's estimators), and each is in
force from its time until the next. A replay runs on the refit in force when its
first outage began, over the whole log (prepare.py): the methods enter the outage
with the state that calibration gives them, and use nothing from after its start.

The refit times depend on the log alone, never on the outages, so every window of a
sweep that one refit serves runs on the same inputs up to its start: the sweep runs
once per refit and branches at each window (sweep.py). They are every
`FIRST_STEP_S` for the first `DENSE_S`, then each `GROWTH` times the history of the
one before, `LATE_GROWTH` past `LATE_S`: an hour's log refits 82 times, a day's 90,
and the cost of all the refits stays a few times that of one fit on the whole log
(the first minute's are on a minute of data).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gpsg_viz.calibration.bias import BiasEstimate
from gpsg_viz.calibration.grade.barometer import BaroDelay
from gpsg_viz.calibration.grade.gyro import GyroPitch
from gpsg_viz.calibration.hold_growth import HoldGrowth
from gpsg_viz.calibration.lag import LagEstimate
from gpsg_viz.calibration.orientation import ForwardAxis
from gpsg_viz.calibration.standstill import Threshold

EPS_S = 1e-6  # a refit at r learns from t < r - EPS_S and is in force from t >= r - EPS_S
FIRST_STEP_S = 1.0  # refits every this many seconds at the start of the drive (cheap there)
DENSE_S = 60.0  # ... for this long
GROWTH = 1.2  # then each refit sees this much more history than the one before
LATE_S = 3600.0  # past this much history...
LATE_GROWTH = 1.5  # ... this much more (on a day's simulated drive, the sweep's mean
# end errors moved by 0.003 km/h and less, vd9's by 0.04, and the sweep took 28 % less)


@dataclass(frozen=True)
class Calibration:
    """One refit: what the methods use from `time_s` (data before it) until the next.

    The prior (time -inf) is what is known before any data: the given values, the
    log's forward axis, lag 0 and bias 0 (with a wide sigma).
    """

    time_s: float
    forward_vector: np.ndarray  # unit vector in the sensor frame
    forward: ForwardAxis | None  # the estimate (None: given)
    gps_lag_s: float
    lag: LagEstimate | None  # the estimate (None: given, or joint with the axis and none)
    bias: BiasEstimate
    # the filter's own axis (calibrate.py, RotationCalibration) and the bias along it;
    # None where the axis is given or nothing asks for it
    rotation: ForwardAxis | None = None
    rotation_bias: BiasEstimate | None = None
    baro_delay: BaroDelay | None = None  # the barometer's delay and cabin (grade/barometer.py)
    baro_noise_m: float = math.nan
    # the standstill detector's threshold from the vibration of the stops and the motion
    # seen before (counts, NaN: off; None: the prior's) and why
    standstill_threshold: Threshold | None = None
    bias_walk: float = math.nan  # the wander of the reading beyond GPS (bias.py's bias_walk)
    hold: HoldGrowth | None = None  # how far the speed moves in t s here (None: no history)
    gyro: GyroPitch | None = None  # the gyroscope's pitch (grade/gyro.py; None: not used)

    @property
    def forward_correlation(self) -> float:
        return math.nan if self.forward is None else float(self.forward.correlation)


def refresh_times_s(first_s: float, last_s: float) -> np.ndarray:
    """The refit times between the log's first and last fix (module docstring)."""
    times: list[float] = []
    history_s = FIRST_STEP_S
    while first_s + history_s <= last_s + 1e-9:
        times.append(first_s + history_s)
        if history_s < DENSE_S - 1e-9:
            history_s += FIRST_STEP_S
        else:
            history_s *= GROWTH if history_s < LATE_S else LATE_GROWTH
    return np.asarray(times, dtype=np.float64)


def refit_index(refits_s: np.ndarray, start_s: float) -> int:
    """The refit in force at `start_s`: 0 the prior, i the i-th refit time (1-based).

    The refit at r learns from the data before r - EPS_S and is in force from then on."""
    return int(np.searchsorted(refits_s, start_s + EPS_S, side="right"))
