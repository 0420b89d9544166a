"""From a log's samples and fixes to per-epoch values: sums, means, spread, the GPS shifted by
its lag, the outage mask (METHOD.md section 9)."""

from __future__ import annotations

import numpy as np


def epoch_sums(
    values: np.ndarray, epoch: np.ndarray, n_epochs: int
) -> tuple[np.ndarray, np.ndarray]:
    """Sum and number of the samples of each epoch. Samples past the end drop.

    Sums of consecutive blocks of samples add up: a long log goes block by block.
    """
    if epoch.size and epoch.max() >= n_epochs:  # (copies of every sample: only when needed)
        inside = epoch < n_epochs
        epoch, values = epoch[inside], values[inside]
    sums = np.bincount(epoch, weights=values, minlength=n_epochs)
    return sums, np.bincount(epoch, minlength=n_epochs)


class SpreadSums:
    """Per-epoch sums of each axis and of its square, block by block, for the spread of
    the samples within each epoch: the car's vibration, which tells a standstill."""

    def __init__(self, n_epochs: int):
        self.n_epochs = n_epochs
        self.count = np.zeros(n_epochs, dtype=np.int64)
        self.sum = np.zeros((n_epochs, 3))
        self.square = np.zeros((n_epochs, 3))

    def add(self, counts: np.ndarray, epoch: np.ndarray) -> None:
        """One block of samples (counts (m, 3), epoch (m,)), in time order.

        Samples come sorted by epoch, so each epoch is one run: `reduceat` sums the
        runs in one pass (a day at 125 Hz: ~0.1 s, where six `bincount`s take ~1 s).
        """
        inside = epoch < self.n_epochs
        if not inside.all():
            counts, epoch = counts[inside], epoch[inside]
        ok = np.isfinite(counts).all(axis=1)
        if not ok.all():
            counts, epoch = counts[ok], epoch[ok]
        if epoch.size == 0:
            return
        if np.any(np.diff(epoch) < 0):  # out of order: sort this block (rare)
            order = np.argsort(epoch, kind="stable")
            counts, epoch = counts[order], epoch[order]
        starts = np.flatnonzero(np.r_[True, epoch[1:] != epoch[:-1]])
        runs = epoch[starts]
        self.count[runs] += np.diff(np.r_[starts, epoch.size])  # runs are distinct epochs
        self.sum[runs] += np.add.reduceat(counts, starts, axis=0)
        self.square[runs] += np.add.reduceat(counts * counts, starts, axis=0)

    def mean_counts(self) -> np.ndarray:
        """(n_epochs, 3) mean reading of each epoch; NaN for an epoch with no sample.

        Any forward axis projects it (a projection commutes with a mean), so one pass
        over the samples serves every refit of the axis."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(self.count[:, None] > 0, self.sum / self.count[:, None], np.nan)

    def spread_counts(self) -> np.ndarray:
        """sqrt of the summed per-axis variance in each epoch; NaN with fewer than 2 samples."""
        return _spread(self.sum, self.square, self.count)

    def trailing(self, epochs: int) -> tuple[np.ndarray, np.ndarray]:
        """(spread, samples) of the samples of each epoch and the `epochs - 1` before it:
        an accelerometer read once a fix has no spread within an epoch, and its readings
        from one second to the next are the vibration (a standing car's steady, a moving
        one's not). Causal: each window ends at its epoch."""

        def summed(values: np.ndarray) -> np.ndarray:
            total = np.cumsum(values, axis=0)
            out = total.copy()
            out[epochs:] -= total[:-epochs]
            return out

        count = summed(self.count)
        return _spread(summed(self.sum), summed(self.square), count), count


def _spread(total: np.ndarray, square: np.ndarray, count: np.ndarray) -> np.ndarray:
    """sqrt of the summed per-axis variance of samples given their sums, their squares'
    sums and their number; NaN with fewer than 2."""
    with np.errstate(invalid="ignore", divide="ignore"):
        n = count[:, None].astype(np.float64)
        variance = square / n - (total / n) ** 2
        spread = np.sqrt(np.clip(variance, 0.0, None).sum(axis=1))
    return np.where(count >= 2, spread, np.nan)


def means_of(sums: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Per-epoch mean from `epoch_sums`; NaN for an epoch with no sample."""
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)


def shift_gps(
    time_s: np.ndarray, speed_kmh: np.ndarray, lag_s: float, stop: int | None = None
) -> np.ndarray:
    """GPS speed used at t_k is the one reported at t_k + lag (METHOD.md section 9).

    Between two fixes the speed is interpolated linearly; where either neighbour
    is missing, or the shifted time falls outside the log, the result is NaN. Columns
    of a 2-D `speed_kmh` (n, k) are shifted alike (position and course: one search).
    With `stop`, only epochs before it are computed (and returned).
    """
    if lag_s == 0:
        return speed_kmh[:stop].copy()
    target = time_s[:stop] + lag_s
    right = np.clip(np.searchsorted(time_s, target, side="left"), 0, time_s.size - 1)
    left = np.clip(right - 1, 0, time_s.size - 1)
    # a target within rounding of a fix takes that fix's speed alone (no 0-weight NaN neighbour)
    on_right = np.isclose(time_s[right], target, rtol=0.0, atol=1e-6)
    on_left = np.isclose(time_s[left], target, rtol=0.0, atol=1e-6)
    t_left, t_right = time_s[left], time_s[right]
    span = np.where(t_right > t_left, t_right - t_left, 1.0)
    weight = np.clip((target - t_left) / span, 0.0, 1.0)
    outside = (target < time_s[0] - 1e-9) | (target > time_s[-1] + 1e-9)
    if speed_kmh.ndim == 2:
        weight, on_left, on_right = weight[:, None], on_left[:, None], on_right[:, None]
        outside = outside[:, None]
    shifted = speed_kmh[left] * (1 - weight) + speed_kmh[right] * weight
    shifted = np.where(on_left, speed_kmh[left], np.where(on_right, speed_kmh[right], shifted))
    return np.where(outside, np.nan, shifted)


def outage_mask(time_s: np.ndarray, outages: tuple) -> np.ndarray:
    """True at epochs inside any outage (START <= t <= END, no END = to the end)."""
    mask = np.zeros(time_s.shape, dtype=bool)
    for outage in outages:
        end_s = np.inf if outage.end_s is None else outage.end_s
        mask |= (time_s >= outage.start_s) & (time_s <= end_s)
    return mask
