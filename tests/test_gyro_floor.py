"""The highway class's floor (benchmarks/gyro_floor.py): the filter given the simulator's
truths carries the grade with the gyroscope. With the simulated one it beats holding the
last GPS speed, a noiseless one does better still, and without one the grade learnt as
bias costs more than holding: the chain from the simulated rates to the filter's bias
works on a realistic drive, and the floor the note quotes is what it measures."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from conftest import script_module

from gpsg_viz.simulate.drive import GYRO_NOISE_SIGMA_RAD_S

SCRIPT = Path(__file__).resolve().parent.parent / "benchmarks" / "gyro_floor.py"


def _floor():
    return script_module(SCRIPT)


def test_given_the_truths_the_gyroscope_beats_holding_and_none_does_not():
    floor = _floor()
    simulated = floor.truths(1, GYRO_NOISE_SIGMA_RAD_S)
    with_gyro = np.mean(floor.window_errors(simulated, gyro=True))
    noiseless = np.mean(floor.window_errors(floor.truths(1, 0.0), gyro=True))
    without = np.mean(floor.window_errors(simulated, gyro=False))
    hold = np.mean(floor.hold_errors(simulated))
    assert noiseless < with_gyro < 0.8 * hold
    assert without > hold
