"""The two baselines every method is measured against: the bare sensor and holding GPS."""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from gpsg_viz.method.base import Run, SpeedMethod, integrate_through
from gpsg_viz.method.inputs import EpochInputs
from gpsg_viz.method.predict import Reference


class SensorOnly(SpeedMethod):
    """`sensor`: the bias-corrected integration with no GPS correction at all."""

    kind = "sensor"
    description = "uncorrected"
    integrates_through = True  # (`through_outage`)

    def advance(
        self, run: Run, inputs: EpochInputs, plan: Mapping[int, Reference], stop: int
    ) -> None:
        """The same sums as the stepping loop, in one accumulate (sequential, so bit-identical)."""
        first = run.epoch
        if stop <= first + 1:
            return
        sums = np.empty(stop - first)
        sums[0] = run.speed_kmh[first]
        sums[1:] = inputs.speed_step_kmh[first + 1 : stop]
        np.add.accumulate(sums, out=sums)
        values = sums[1:].tolist()
        run.speed_kmh[first + 1 : stop] = values
        run.before_kmh[first + 1 : stop] = values
        run.epoch = stop - 1

    def through_outage(
        self, run: Run, inputs: EpochInputs, plan: Mapping[int, Reference], first: int, last: int
    ) -> np.ndarray:
        """It never reads GPS: an outage is its plain integration."""
        return integrate_through(run, inputs, {}, first, last)


class HoldLastGps(SpeedMethod):
    """`hold`: the last GPS speed held through each outage, no accelerometer at all.

    The baseline every accelerometer method must beat to be worth its cost: on
    real roads grade leaks gravity into the forward axis, and holding can win.
    """

    kind = "hold"
    description = "last GPS speed"

    def advance(
        self, run: Run, inputs: EpochInputs, plan: Mapping[int, Reference], stop: int
    ) -> None:
        gps, speed, before = inputs.lists.gps_seen_kmh, run.speed_kmh, run.before_kmh
        last, isfinite = speed[run.epoch], math.isfinite
        for k in range(run.epoch + 1, stop):
            if isfinite(gps[k]):
                last = gps[k]
            speed[k] = before[k] = last
        run.epoch = max(run.epoch, stop - 1)
