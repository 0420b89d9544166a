"""What the calibrations a method declares give it, beside the shared per-epoch inputs.

A method names the products it steps over (`SpeedMethod.calibrations`); the pipeline
fits them on each refit and hands each method its own inputs, with its products in
`EpochInputs.own` under these names. The shared record knows none of them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

AXIS = "axis"  # the forward axis the method steps along, and how well it is known
BAROMETER = "barometer"  # the barometric height per epoch, its delay, cabin and noise
STANDSTILL = "standstill"  # per epoch: the vibration says the car stands
HOLD = "hold"  # how far the speed moves in t seconds on this drive (hold_growth.py)
RECKONING = "reckoning"  # what integrating the reading errs in t seconds (hold_growth.py)
GYRO = "gyro"  # the gyroscope's pitch, the grade's change per epoch (grade/gyro.py)


@dataclass(frozen=True)
class AxisFit:
    """A method's own forward axis (calibrate.py's RotationCalibration for the filter): the
    epochs' mean forward counts along it, the bias along it, and how well it is known."""

    accel_counts: np.ndarray  # mean forward counts per epoch (bias not removed)
    bias_counts: float
    bias_sigma_counts: float
    correlation: float = math.nan  # how well it explains the GPS speed changes (NaN: given)
    sigma_deg: float = math.nan  # 1-sigma of its heading (NaN: not known, inf: no fit)
    # how fast the reading beyond the GPS speed changes wanders along it (bias.py's
    # bias_walk), counts/sqrt(s): the bias and, where nothing measures it, the grade
    walk_counts_per_sqrt_s: float = math.nan
    graded: bool = False  # a grade source (GPS altitude, the barometer) took the grade out
    # mean counts per epoch along the horizontal axis square to it (None: not known): a
    # heading off by d reads sin(d) of it as forward, the leak of `sigma_deg`
    lateral_counts: np.ndarray | None = None
    # the pull-aways whose axis the readings follow instead (pull_away.py's MountMove)
    moves: tuple = ()

    def head(self, stop: int) -> AxisFit:
        lateral = None if self.lateral_counts is None else self.lateral_counts[:stop]
        return replace(self, accel_counts=self.accel_counts[:stop], lateral_counts=lateral)


@dataclass(frozen=True)
class Barometer:
    """The barometer as calibrated (grade/barometer.py): the height per epoch, how late it is
    reported, the height it reads per v^2 / 2g (the cabin's pressure), its noise; NaN:
    not known."""

    height_m: np.ndarray
    delay_s: float = math.nan
    kappa: float = math.nan
    noise_m: float = math.nan

    def head(self, stop: int) -> Barometer:
        return Barometer(self.height_m[:stop], self.delay_s, self.kappa, self.noise_m)


@dataclass(frozen=True)
class Standstill:
    """Per epoch, whether the accelerometer's vibration says the car stands, and whether
    the history vouches for the detector (standstill.py's Threshold.sure)."""

    mask: np.ndarray  # bool
    sure: bool = True

    def head(self, stop: int) -> Standstill:
        return Standstill(self.mask[:stop], self.sure)
