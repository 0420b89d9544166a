"""Static bias of the forward axis (METHOD.md section 2, rule in section 9)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class BiasEstimate:
    """The bias in counts and the epochs it was averaged over (empty when it fell back to 0)."""

    counts: float
    first_epoch: int
    last_epoch: int  # inclusive; last < first when no window was found
    warning: str | None = None


def stationary_bias(
    accel_counts: np.ndarray,
    gps_kmh: np.ndarray,
    start: int,
    max_speed_kmh: float = 0.5,
    steady_counts: float = 3.0,
    min_epochs: int = 3,
) -> BiasEstimate:
    """Mean forward counts over the stationary window that opens the used epochs.

    The window runs from the start epoch while GPS reads standing
    (<= max_speed_kmh) and each epoch's counts stay within steady_counts of the
    window's running mean: GPS lags the car, so the first seconds of motion
    still read 0 km/h, and the steadiness test keeps them out of the bias.
    """
    values: list[float] = []
    k = start
    while k < accel_counts.size:
        speed, counts = gps_kmh[k], accel_counts[k]
        if not (np.isfinite(speed) and speed <= max_speed_kmh and np.isfinite(counts)):
            break
        if values and abs(counts - np.mean(values)) > steady_counts:
            break
        values.append(float(counts))
        k += 1
    if len(values) < min_epochs:
        return BiasEstimate(
            0.0,
            start,
            start - 1,
            warning=f"no stationary window of {min_epochs}+ epochs after the start: bias 0 used",
        )
    return BiasEstimate(float(np.mean(values)), start, start + len(values) - 1)
