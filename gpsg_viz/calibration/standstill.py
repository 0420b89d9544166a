"""Standstill from the accelerometer's vibration: the car stands where its samples are still.

Within one epoch the samples of a standing car spread by the sensor's noise alone;
a moving car adds the road's and the engine's vibration. Measured on the iPhone
drives in ../shared/data (1 count = 1/64 g, spread = sqrt of the summed per-axis
variance of an epoch's samples): standing 0.4-1.0 counts (95th percentile 0.66
and 0.96), moving 2.6 counts and more (1st percentile). The simulator's noise
model gives 1.0 standing and 1.8 moving. The threshold, 0.02 g = 1.28 counts,
lies between both. It needs a few samples per epoch: an accelerometer read about
once a fix (the thesis's own 1 Hz log) is given the spread of each epoch's and the 4
before's samples instead (prepare.LogPass, samples.SpreadSums.trailing).

The threshold is checked against the log's own history: at each refit, against the
vibration of the epochs GPS saw moving (10 km/h and more) and standing (at most
0.5 km/h) before it. It may call at most 5 % of the motion standing: where the
motion's quietest 5 % lie above 0.02 g it stays; where they lie under it, the threshold
drops to them if it still catches half the stops seen, and the detector is off where
it does not (a smooth car on a coarse sensor: the thesis's own, 64 counts/g, moves at
0.9 counts) and says why.

An epoch stands only when it and the `min_epochs - 1` before it are all still: at
10 samples an epoch, a moving car's spread dips under the threshold now and then
(the simulator's cruise: 1 epoch in 40), two in a row far more rarely. The rule
looks at those epochs' own samples only, so it is causal and keeps working inside
a GPS outage, where it matters most: a stop ends the drift of the integration.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

STANDING_MAX_KMH = 0.5  # GPS at or below this: the car stands (the bias window's rule)
MOVING_MIN_KMH = 10.0  # GPS at or above this: the car moves, its vibration the road's
MIN_STOPS = 5  # standing epochs seen before a stop's vibration is taken as known
MIN_MOVING = 10  # moving epochs seen before the motion's is
FALSE_STOPS = 0.05  # the share of moving epochs a threshold may call standing
MIN_CAUGHT = 0.5  # the share of the stops seen it must catch to be worth having


@dataclass(frozen=True)
class Standstill:
    """Which epochs stand, the vibration that decided it, and why the threshold is what
    it is (NaN: the detector is off)."""

    mask: np.ndarray  # bool per epoch
    spread_counts: np.ndarray  # per-epoch spread of the samples, NaN with too few
    threshold_counts: float
    reason: str = ""
    sure: bool = False  # the motion seen lies clear above the threshold (Threshold.sure)

    @property
    def on(self) -> bool:
        return math.isfinite(self.threshold_counts)


class Threshold(NamedTuple):
    """The detector's threshold (counts, NaN: off), why, and whether the history vouches
    for it: the motion seen lies clear above it, so a moving car is rarely called
    standing. Where it is the motion's own quietest, or not yet checked, it is not."""

    counts: float
    reason: str
    sure: bool = False


@dataclass(frozen=True)
class StandstillDetector:
    """An epoch stands when its samples spread by less than the threshold (at least
    `min_samples` of them), and so did the `min_epochs - 1` epochs before it. The
    threshold's prior is `max_spread_g`; `threshold` checks it against a history."""

    max_spread_g: float = 0.02
    min_samples: int = 4
    min_epochs: int = 2

    def threshold(
        self,
        spread_counts: np.ndarray,
        sample_count: np.ndarray,
        gps_kmh: np.ndarray,
        counts_per_g: float,
    ) -> Threshold:
        """The threshold (counts, NaN: off) and why, from the epochs whose GPS speed is
        known (`gps_kmh`, NaN elsewhere: what a refit may not see)."""
        prior = self.max_spread_g * counts_per_g
        enough = sample_count >= self.min_samples
        if not enough.any():
            return Threshold(math.nan, f"off: fewer than {self.min_samples} samples per epoch")
        with np.errstate(invalid="ignore"):
            known = enough & np.isfinite(spread_counts) & np.isfinite(gps_kmh)
            standing = spread_counts[known & (gps_kmh <= STANDING_MAX_KMH)]
            moving = spread_counts[known & (gps_kmh >= MOVING_MIN_KMH)]
        if moving.size < MIN_MOVING:
            return Threshold(prior, f"{self.max_spread_g:g} g: too little motion seen to check it")
        low = float(np.quantile(moving, FALSE_STOPS))  # the motion's quietest
        seen = f"{standing.size} standing and {moving.size} moving epochs seen"
        if prior <= low:
            reason = f"{self.max_spread_g:g} g, under the motion's {low:.2f} counts ({seen})"
            return Threshold(prior, reason, True)
        caught = float(np.mean(standing < low)) if standing.size >= MIN_STOPS else 0.0
        if caught >= MIN_CAUGHT:
            return Threshold(
                low,
                (
                    f"{low:.2f} counts, the motion's quietest, under which {caught:.0%} of the "
                    f"stops lie ({seen})"
                ),
            )
        return Threshold(
            math.nan,
            (
                f"off: the motion's vibration ({low:.2f} counts) is under {prior:.2f} and "
                f"tells no stop apart ({seen})"
            ),
        )

    def fit(
        self,
        spread_counts: np.ndarray,
        sample_count: np.ndarray,
        counts_per_g: float,
        threshold: Threshold | None = None,
    ) -> Standstill:
        """The standing epochs with `threshold` (None: the prior, unchecked)."""
        enough = sample_count >= self.min_samples
        if threshold is None:
            threshold = Threshold(
                self.max_spread_g * counts_per_g, f"{self.max_spread_g:g} g (prior)"
            )
            if not enough.any():
                threshold = Threshold(
                    math.nan, f"off: fewer than {self.min_samples} samples per epoch"
                )
        limit, reason, sure = threshold
        spread = np.where(enough, spread_counts, np.nan)
        with np.errstate(invalid="ignore"):
            still = enough & (spread < limit)  # NaN: never
        mask = still.copy()
        for back in range(1, self.min_epochs):  # and the epochs before it
            mask[back:] &= still[:-back]
            mask[:back] = False
        return Standstill(mask, spread, limit, reason, sure)
