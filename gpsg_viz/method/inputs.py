"""What every method steps over at each epoch: the per-epoch inputs (METHOD.md section 9)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Any, NamedTuple

import numpy as np

from gpsg_viz.units import GRAVITY_MS2, KMH_PER_MS


class EpochLists(NamedTuple):
    """The per-epoch inputs as Python lists, for the methods' per-epoch loops.

    Indexing a list is several times cheaper than indexing a numpy array one
    element at a time; converted once per inputs, shared by every method.
    """

    time_s: list[float]
    accel_counts: list[float]
    gps_seen_kmh: list[float]
    speed_step_kmh: list[float]


@dataclass(frozen=True)
class EpochInputs:
    """What a method sees at each epoch k (the k-th fix).

    `gps_kmh` is the GPS speed after lag compensation, NaN where there is none;
    `outage` marks epochs where it is withheld from the methods (but still scored).
    The derived arrays are computed once (methods read them at every epoch). Every
    method shares these fields; what one method needs beyond them is in `own`.
    """

    time_s: np.ndarray
    accel_counts: np.ndarray  # mean forward counts of the epoch's samples (bias not removed)
    gps_kmh: np.ndarray
    outage: np.ndarray  # bool
    start: int  # first used epoch s
    bias_counts: float
    counts_per_g: float
    bias_sigma_counts: float = math.nan  # how well the bias is known (NaN: not estimated)
    fix_interval_s: float = math.nan  # the log's typical interval (NaN: from `time_s`)
    # what the calibrations this method declared give it (calibration/products.py), by name:
    # one method's inputs, never read by another
    own: Mapping[str, Any] = field(default_factory=dict)

    @property
    def n(self) -> int:
        return int(self.time_s.shape[0])

    @cached_property
    def typical_interval_s(self) -> float:
        """The median interval between fixes (1 s without two fixes): epochs per second."""
        if math.isfinite(self.fix_interval_s):
            return self.fix_interval_s
        steps = np.diff(self.time_s)
        steps = steps[np.isfinite(steps) & (steps > 0)]
        return float(np.median(steps)) if steps.size else 1.0

    def head(self, stop: int) -> EpochInputs:
        """The epochs before `stop` alone, for a sweep that steps no further: a method's
        steps there read no later epoch, so they are the same (the typical interval
        stays the whole log's)."""
        return replace(
            self,
            time_s=self.time_s[:stop],
            accel_counts=self.accel_counts[:stop],
            gps_kmh=self.gps_kmh[:stop],
            outage=self.outage[:stop],
            fix_interval_s=self.typical_interval_s,
            own={name: product.head(stop) for name, product in self.own.items()},
        )

    def with_outage(self, outage: np.ndarray) -> EpochInputs:
        """The same inputs with GPS withheld where `outage` holds. What the mask does not
        decide (the integration steps, the lists of times, accelerations and steps) is
        these inputs' own, computed once: a sweep makes such a copy at every refit, and a
        day's lists cost each one a conversion of every epoch."""
        out = replace(self, outage=outage)
        out.__dict__["speed_step_kmh"] = self.speed_step_kmh  # (cached_property's slot)
        lists = self.lists._replace(gps_seen_kmh=out.gps_seen_kmh.tolist())
        out.__dict__["lists"] = lists
        return out

    @cached_property
    def gps_seen_kmh(self) -> np.ndarray:
        """The GPS speed as the methods see it: NaN inside outages."""
        return np.where(self.outage, np.nan, self.gps_kmh)

    @cached_property
    def lists(self) -> EpochLists:
        return EpochLists(
            self.time_s.tolist(),
            self.accel_counts.tolist(),
            self.gps_seen_kmh.tolist(),
            self.speed_step_kmh.tolist(),
        )

    @cached_property
    def speed_step_kmh(self) -> np.ndarray:
        """Integration step per epoch, km/h: (a[k] - b) * g / counts_per_g * dt, 0 at k <= s."""
        dt_s = np.diff(self.time_s, prepend=self.time_s[0])
        accel_ms2 = (self.accel_counts - self.bias_counts) * GRAVITY_MS2 / self.counts_per_g
        step = np.nan_to_num(accel_ms2 * dt_s) * KMH_PER_MS
        step[: self.start + 1] = 0.0
        return step
