"""Error of a method's speed against the GPS it was not allowed to see (METHOD.md section 7)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class OutageError:
    """Speed error against the withheld GPS over the outage epochs that have a GPS speed."""

    rmse_kmh: float
    max_abs_kmh: float
    end_abs_kmh: float  # at the last such epoch of the (last) outage
    epochs: int


def outage_intervals(outage: np.ndarray) -> list[tuple[int, int]]:
    """Contiguous runs of True as (first, last) epoch pairs, inclusive."""
    edges = np.diff(np.concatenate(([0], outage.astype(np.int8), [0])))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1, strict=True))


def outage_error(
    speed_kmh: np.ndarray, gps_kmh: np.ndarray, outage: np.ndarray
) -> OutageError | None:
    """RMSE, max and end error over the outage epochs where both speeds exist; None if none."""
    scored = outage & np.isfinite(gps_kmh) & np.isfinite(speed_kmh)
    if not scored.any():
        return None
    error = speed_kmh[scored] - gps_kmh[scored]
    return OutageError(
        rmse_kmh=float(np.sqrt(np.mean(error**2))),
        max_abs_kmh=float(np.max(np.abs(error))),
        end_abs_kmh=float(abs(error[-1])),
        epochs=int(scored.sum()),
    )
