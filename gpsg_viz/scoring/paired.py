"""Two methods compared over the same outages: can their errors be told apart?

A mean over a few dozen outages moves by more than the gap between two methods: a
ranking that names the lower mean "best" names noise as often as not. Every method is
scored on the same outages, so the comparison is paired: the outages are resampled
(a bootstrap, the same draws for every method) and the interval of the difference in
the mean, and in the worst, is read off the resamples. Seeded: the same scores give the
same intervals on every run and machine.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

RESAMPLES = 2000
SEED = 2009
CONFIDENCE = 0.95
DRAWS_PER_CHUNK = 1 << 21  # outage indices drawn at once: bounds the memory for long sweeps


@dataclass(frozen=True)
class PairedDifference:
    """`other` minus `best` over the outages both were scored on, with a bootstrap interval
    (`CONFIDENCE`) for each difference; positive: `other` is worse."""

    outages: int
    mean_kmh: float
    mean_low_kmh: float
    mean_high_kmh: float
    worst_kmh: float
    worst_low_kmh: float
    worst_high_kmh: float

    @property
    def mean_apart(self) -> bool:
        """`best` is better on the mean, and its interval excludes 0."""
        return self.mean_low_kmh > 0.0

    @property
    def best_worst_is_worse(self) -> bool:
        """`best`'s worst outage is worse than `other`'s beyond the interval."""
        return self.worst_high_kmh < 0.0


def paired_differences(
    best_kmh: np.ndarray,
    others_kmh: Mapping[str, np.ndarray],
    resamples: int = RESAMPLES,
    seed: int = SEED,
    confidence: float = CONFIDENCE,
) -> dict[str, PairedDifference | None]:
    """Per other method, the paired bootstrap of `other - best`, outage by outage (the arrays
    are aligned: entry i is the same outage for all), over the outages where every method has
    a value, with the same draws for all; None for each where there is no such outage."""
    best = np.asarray(best_kmh, dtype=float)
    names = list(others_kmh)
    stacked = np.vstack([best, *(np.asarray(others_kmh[n], dtype=float) for n in names)])
    if stacked.shape[1] != best.size:
        raise ValueError("paired scores must be over the same outages")
    values = stacked[:, np.isfinite(stacked).all(axis=0)]
    n = int(values.shape[1])
    if not n or not names:
        return dict.fromkeys(names)
    means = np.empty((len(values), resamples))
    worst = np.empty((len(values), resamples))
    rng = np.random.default_rng(seed)
    chunk = max(1, DRAWS_PER_CHUNK // n)
    for lo in range(0, resamples, chunk):
        hi = min(resamples, lo + chunk)
        drawn = rng.integers(0, n, size=(hi - lo, n))  # a resample of the outages a row
        for k, row in enumerate(values):
            taken = np.take(row, drawn)
            means[k, lo:hi] = taken.mean(axis=1)
            worst[k, lo:hi] = taken.max(axis=1)
    tail = (1.0 - confidence) / 2.0
    mean_bounds = np.quantile(means[1:] - means[0], [tail, 1.0 - tail], axis=1)
    worst_bounds = np.quantile(worst[1:] - worst[0], [tail, 1.0 - tail], axis=1)
    out: dict[str, PairedDifference | None] = {}
    for k, name in enumerate(names):
        other = values[k + 1]
        out[name] = PairedDifference(
            outages=n,
            mean_kmh=float(np.mean(other - values[0])),
            mean_low_kmh=float(mean_bounds[0, k]),
            mean_high_kmh=float(mean_bounds[1, k]),
            worst_kmh=float(np.max(other) - np.max(values[0])),
            worst_low_kmh=float(worst_bounds[0, k]),
            worst_high_kmh=float(worst_bounds[1, k]),
        )
    return out


def tied(difference: PairedDifference | None) -> bool:
    """Whether `best` cannot be told better than `other`: the interval of the mean difference
    reaches 0, or `best`'s worst is worse than `other`'s beyond its interval (no outage in
    common: nothing tells them apart either)."""
    if difference is None or not math.isfinite(difference.mean_low_kmh):
        return True
    return not difference.mean_apart or difference.best_worst_is_worse
