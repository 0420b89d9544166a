"""The thesis's reference rule (METHOD.md 7b) for a sweep: the nearest earlier epoch by
acceleration window, found without a scan of the whole history per point.

`predict.nearest_reference` compares the point's window a[p-w..p+w] with every
candidate's: fine once per replay, but a sweep plans every window, and on a day's
log that scan was most of its time. Here the candidates' windows are kept sorted by
their centre value a[c]; the distance is at least |a[c] - a[p]|, so the search walks
outward from a[p] in that order and stops once that gap exceeds the best distance
found. The answer is the same candidate and the same distance as the scan (ties to
the latest epoch, tests/test_references.py), and the cost depends on how close the
neighbours are, not on the length of the log.

A sweep's windows come in time order and a window's candidates are the epochs with
GPS before its start, so the index grows as the windows go (`admit`).
"""

from __future__ import annotations

import math

import numpy as np

from gpsg_viz.method.predict import nearest_reference

FIRST_CHUNK = 16  # candidates taken on each side at the first step; doubled at each next


class GrowingReferences:
    """Candidates (a mask over epochs) admitted in index order; the nearest by window."""

    def __init__(self, accel_counts: np.ndarray, candidates: np.ndarray, half_window: int):
        self.accel = np.asarray(accel_counts, dtype=np.float64)
        self.w = int(half_window)
        self.offsets = np.arange(-self.w, self.w + 1)
        n = self.accel.size
        index = np.flatnonzero(candidates)
        self.pending = index[(index - self.w >= 0) & (index + self.w < n)]  # by index
        self.every = index  # every candidate, for the points near the log's ends
        self.admitted = 0  # pending[:admitted] are in the sorted arrays
        self.bound = 0
        self.centre = np.zeros(0)
        self.windows = np.zeros((0, 2 * self.w + 1))
        self.index = np.zeros(0, dtype=np.int64)

    def admit(self, bound: int) -> None:
        """Take in every candidate before epoch `bound` (bounds never go back)."""
        if bound < self.bound:
            raise ValueError("GrowingReferences: bounds must not go back")
        self.bound = bound
        stop = int(np.searchsorted(self.pending, bound))
        new = self.pending[self.admitted : stop]
        self.admitted = stop
        if new.size == 0:
            return
        windows = self.accel[new[:, None] + self.offsets[None, :]]
        finite = np.all(np.isfinite(windows), axis=1)  # the others are never nearest
        new, windows = new[finite], windows[finite]
        order = np.argsort(windows[:, self.w], kind="stable")  # equal slots keep this order
        new, windows = new[order], windows[order]
        centre = windows[:, self.w]
        at = np.searchsorted(self.centre, centre)
        self.centre = np.insert(self.centre, at, centre)
        self.windows = np.insert(self.windows, at, windows, axis=0)
        self.index = np.insert(self.index, at, new)

    def any_before(self, bound: int) -> bool:
        return bool(self.every.size) and int(self.every[0]) < bound

    def nearest(self, point: int) -> tuple[int, float] | None:
        """The admitted candidate nearest to `point`'s window, as `nearest_reference`."""
        n = self.accel.size
        target = self.accel[point + self.offsets] if self.w <= point < n - self.w else None
        if target is None or not np.all(np.isfinite(target)):
            # by the ends of the log the windows are cut, and a NaN in the point's own
            # window leaves its component out: the scan's rules, on the same candidates
            candidates = self.every[self.every < self.bound]
            return nearest_reference(self.accel, point, candidates, self.w)
        m = self.centre.size
        if m == 0:
            return None
        c0 = float(target[self.w])
        lo = hi = int(np.searchsorted(self.centre, c0))
        best, best_index = math.inf, -1
        step = FIRST_CHUNK
        while True:
            new_lo, new_hi = max(0, lo - step), min(m, hi + step)
            for a, b in ((new_lo, lo), (hi, new_hi)):
                if b > a:
                    # (the scan's nansum: on finite windows, the same sums)
                    distance = np.sqrt(((self.windows[a:b] - target) ** 2).sum(axis=1))
                    i = int(np.argmin(distance))
                    d = float(distance[i])
                    if d <= best:  # ties: the latest epoch
                        ties = self.index[a:b][distance == d]
                        latest = int(ties.max())
                        if d < best or latest > best_index:
                            best, best_index = d, latest
            lo, hi = new_lo, new_hi
            gap_lo = c0 - self.centre[lo - 1] if lo > 0 else math.inf
            gap_hi = self.centre[hi] - c0 if hi < m else math.inf
            # past this gap every distance exceeds the best (a margin for the rounding
            # of sqrt(gap^2 + ...), so a tie is never missed)
            if min(gap_lo, gap_hi) > best + 1e-9 * (1.0 + best) or (lo == 0 and hi == m):
                break
            step *= 2
        return (best_index, best) if best_index >= 0 else None


class WindowReferences:
    """The reference search of one sweep window: candidates before its first epoch,
    those where the AD rule fired for a point only the AD rule found (`plan_predictions`)."""

    def __init__(self, general: GrowingReferences, ad: GrowingReferences | None, bound: int):
        general.admit(bound)
        if ad is not None:
            ad.admit(bound)
        self.general, self.ad, self.bound = general, ad, bound

    def nearest(self, point: int, ad_only: bool) -> tuple[int, float] | None:
        if ad_only and self.ad is not None and self.ad.any_before(self.bound):
            return self.ad.nearest(point)
        return self.general.nearest(point)
