"""Standstill from the accelerometer's vibration: the car stands where its samples are still.

Within one epoch the samples of a standing car spread by the sensor's noise alone;
a moving car adds the road's and the engine's vibration. Measured on the iPhone
drives in ../shared/data (1 count = 1/64 g, spread = sqrt of the summed per-axis
variance of an epoch's samples): standing 0.4-1.0 counts (95th percentile 0.66
and 0.96), moving 2.6 counts and more (1st percentile). The simulator's noise
model gives 1.0 standing and 1.8 moving. The threshold, 0.02 g = 1.28 counts,
lies between both. It needs a few samples per epoch: a 1 Hz accelerometer (the
thesis's own log) tells nothing, and no epoch is called standing there.

An epoch stands only when it and the `min_epochs - 1` before it are all still: at
10 samples an epoch, a moving car's spread dips under the threshold now and then
(the simulator's cruise: 1 epoch in 40), two in a row far more rarely. The rule
looks at those epochs' own samples only, so it is causal and keeps working inside
a GPS outage, where it matters most: a stop ends the drift of the integration.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Standstill:
    """Which epochs stand, and the vibration that decided it."""

    mask: np.ndarray  # bool per epoch
    spread_counts: np.ndarray  # per-epoch spread of the samples, NaN with too few
    threshold_counts: float


@dataclass(frozen=True)
class StandstillDetector:
    """An epoch stands when its samples spread by less than `max_spread_g` (at least
    `min_samples` of them), and so did the `min_epochs - 1` epochs before it."""

    max_spread_g: float = 0.02
    min_samples: int = 4
    min_epochs: int = 2

    def fit(
        self, spread_counts: np.ndarray, sample_count: np.ndarray, counts_per_g: float
    ) -> Standstill:
        threshold = self.max_spread_g * counts_per_g
        enough = sample_count >= self.min_samples
        spread = np.where(enough, spread_counts, np.nan)
        with np.errstate(invalid="ignore"):
            still = enough & (spread < threshold)
        mask = still.copy()
        for back in range(1, self.min_epochs):  # and the epochs before it
            mask[back:] &= still[:-back]
            mask[:back] = False
        return Standstill(mask, spread, threshold)
