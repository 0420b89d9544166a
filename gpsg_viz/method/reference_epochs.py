"""The thesis's reference rule (METHOD.md 7b) for a sweep: the nearest earlier epoch by
acceleration window, found without a scan of the whole history per point.

`predict.nearest_reference` compares the point's window a[p-w..p+w] with every
candidate's: fine once per replay, but a sweep plans every window, and on a day's
log that scan was most of its time. Here the candidates' windows are kept sorted by
their projection on the diagonal u = (1, ..., 1) / sqrt(2w + 1), along which the
windows of a smooth acceleration lie; the distance is at least the gap between two
projections (a projection on a unit vector never lengthens), so the search guesses
from the candidates nearest in projection, then scans those whose projections lie
within the guess of the point's. The answer is the same candidate and the same
distance as the scan (ties to the latest epoch, tests/test_references.py), and the
cost depends on how close the neighbours are, not on the length of the log.

A sweep's windows come in time order and a window's candidates are the epochs with
GPS before its start, so the index grows as the windows go (`admit`).
"""

from __future__ import annotations

import math

import numpy as np

from gpsg_viz.method.predict import nearest_reference

FIRST_CHUNK = 32  # candidates taken on each side of the projection for the first guess
# admitted candidates kept aside (and scanned by every search) until this many, then
# inserted into the sorted arrays (which costs their whole length): 1/40 of the
# candidates, within 512..2048 (a day's 86,000 epochs with GPS: 2048; its 20,000 AD
# fires: 518); the day's sweep spent 0.45 s admitting and merging at 512
MERGE_FRACTION, MERGE_MIN, MERGE_MAX = 1 / 40, 512, 2048


class GrowingReferences:
    """Candidates (a mask over epochs) admitted in index order; the nearest by window."""

    def __init__(
        self,
        accel_counts: np.ndarray,
        candidates: np.ndarray,
        half_window: int,
        merge_at: int | None = None,
        first_chunk: int = FIRST_CHUNK,
    ):
        self.accel = np.asarray(accel_counts, dtype=np.float64)
        self.w = int(half_window)
        self.offsets = np.arange(-self.w, self.w + 1)
        self.diagonal = np.full(2 * self.w + 1, 1.0 / math.sqrt(2 * self.w + 1))
        n = self.accel.size
        index = np.flatnonzero(candidates)
        self.pending = index[(index - self.w >= 0) & (index + self.w < n)]  # by index
        self.every = index  # every candidate, for the points near the log's ends
        self.admitted = 0  # pending[:admitted] are in the sorted arrays
        self.bound = 0
        self.key = np.zeros(0)
        # the windows by column (one row per offset): a distance is then a few passes over
        # contiguous rows, where numpy's sum over short rows pays per row
        self.columns = np.zeros((2 * self.w + 1, 0))
        self.index = np.zeros(0, dtype=np.int64)
        if merge_at is None:
            merge_at = int(np.clip(index.size * MERGE_FRACTION, MERGE_MIN, MERGE_MAX))
        self.merge_at = max(1, int(merge_at))
        # admitted, not merged yet (scanned): the first `recent` slots of a buffer
        self._buffer_index = np.zeros(self.merge_at, dtype=np.int64)
        self._buffer_columns = np.zeros((2 * self.w + 1, self.merge_at))
        self.recent = 0
        self.answers: dict[int, tuple[int, float, int]] = {}  # point -> (bound, best, index)
        self.first_chunk = first_chunk
        # every epoch's window, and whether it is whole and finite (else the scan's rules)
        epochs = np.arange(n)
        whole = (epochs >= self.w) & (epochs < n - self.w)
        self.point_windows = self.accel[
            np.clip(epochs[:, None] + self.offsets[None, :], 0, max(0, n - 1))
        ]
        self.point_fits = whole & np.all(np.isfinite(self.point_windows), axis=1)
        # every candidate with a finite window, by epoch: those admitted since a bound
        finite = self.point_fits[self.pending]
        self.finite_epochs = self.pending[finite]
        self.finite_windows = self.point_windows[self.finite_epochs]

    def admit(self, bound: int) -> None:
        """Take in every candidate before epoch `bound` (bounds never go back).

        New candidates wait in a short list, searched by the scan, and join the sorted
        arrays MERGE_AT at a time: an insert into those costs their whole length."""
        if bound < self.bound:
            raise ValueError("GrowingReferences: bounds must not go back")
        self.bound = bound
        if len(self.answers) > 4096:  # a point before the bound is never asked for again
            self.answers = {p: a for p, a in self.answers.items() if p >= bound}
        stop = int(np.searchsorted(self.pending, bound))
        new = self.pending[self.admitted : stop]
        self.admitted = stop
        if new.size == 0:
            return
        new = new[self.point_fits[new]]  # a window with a NaN is never nearest
        if self.recent + new.size >= self.merge_at:
            self._merge(new)
        elif new.size:
            end = self.recent + new.size
            self._buffer_index[self.recent : end] = new
            self._buffer_columns[:, self.recent : end] = self.point_windows[new].T
            self.recent = end

    @property
    def recent_index(self) -> np.ndarray:
        return self._buffer_index[: self.recent]

    @property
    def recent_columns(self) -> np.ndarray:
        return self._buffer_columns[:, : self.recent]

    def _merge(self, new: np.ndarray) -> None:
        """The buffer and `new` into the sorted arrays; the buffer empty again."""
        columns = np.concatenate((self.recent_columns, self.point_windows[new].T), axis=1)
        new = np.concatenate((self.recent_index, new))
        self.recent = 0
        key = self.diagonal @ columns
        order = np.argsort(key, kind="stable")  # equal slots keep this order
        new, columns, key = new[order], columns[:, order], key[order]
        at = np.searchsorted(self.key, key)
        self.key = np.insert(self.key, at, key)
        self.columns = np.insert(self.columns, at, columns, axis=1)
        self.index = np.insert(self.index, at, new)

    def any_before(self, bound: int) -> bool:
        return bool(self.every.size) and int(self.every[0]) < bound

    def nearest(self, points: list[int]) -> list[tuple[int, float] | None]:
        """Per point, the admitted candidate nearest to its window and the distance, as
        `nearest_reference` (None: no candidate).

        Windows overlap, so a point is asked for again with a later bound: the answer
        then is the better of the last one and the candidates admitted since, for every
        such point at once; a point asked again at the same bound has its answer."""
        asked = list(dict.fromkeys(points))
        at = np.asarray(asked, dtype=np.int64)
        targets, inside = self.point_windows[at], self.point_fits[at]
        found: dict[int, tuple[int, float] | None] = {}
        since: dict[int, list[int]] = {}  # the bound of the last answer -> rows
        for row, (point, fits) in enumerate(zip(asked, inside.tolist(), strict=True)):
            known = self.answers.get(point)
            if not fits:
                # by the ends of the log the windows are cut, and a NaN in the point's own
                # window leaves its component out: the scan's rules, on the same candidates
                candidates = self.every[self.every < self.bound]
                found[point] = nearest_reference(self.accel, point, candidates, self.w)
            elif known is None:
                self._keep(point, *self._search(targets[row]))
            elif known[0] != self.bound:
                since.setdefault(known[0], []).append(row)
        for bound, rows in since.items():
            self._since([asked[row] for row in rows], targets[rows], bound)
        for point in asked:
            if point not in found:
                _, best, best_index = self.answers[point]
                found[point] = (best_index, best) if best_index >= 0 else None
        return [found[point] for point in points]

    def _keep(self, point: int, best: float, best_index: int) -> None:
        self.answers[point] = (self.bound, best, best_index)

    def _since(self, points: list[int], targets: np.ndarray, bound: int) -> None:
        """The answers at `bound` brought up to the present bound: the candidates admitted
        since, each later than the answer, so it takes a tie."""
        lo, hi = np.searchsorted(self.finite_epochs, [bound, self.bound])
        if hi > lo:
            windows, epochs = self.finite_windows[lo:hi], self.finite_epochs[lo:hi]
            # per pair the scan's sum of squares over the window, then the root
            distance = np.sqrt(((windows[None, :, :] - targets[:, None, :]) ** 2).sum(axis=2))
            nearest = distance.min(axis=1)
            latest = np.where(distance == nearest[:, None], epochs[None, :], -1).max(axis=1)
        for r, point in enumerate(points):
            _, best, best_index = self.answers[point]
            if hi > lo and nearest[r] <= best:
                best, best_index = float(nearest[r]), int(latest[r])
            self._keep(point, best, best_index)

    def _search(self, target: np.ndarray) -> tuple[float, int]:
        """The nearest of every admitted candidate: a guess from the sorted candidates
        nearest in projection, then one scan of the buffer and of the band of projections
        within the guess's distance.

        A pass costs a few numpy calls, more than its rows, hence two at most."""
        step = self.first_chunk
        c0 = float(target @ self.diagonal)
        at = int(self.key.searchsorted(c0))
        lo, hi = max(0, at - step), min(self.key.size, at + step)
        guess = math.inf
        if hi > lo:
            guess = math.sqrt(float(_squares(self.columns[:, lo:hi], target).min()))
        # past a gap beyond the best every distance exceeds it (a margin for the rounding
        # of the projections, so a tie is never missed)
        limit = guess + 1e-9 * (1.0 + guess)
        first, last = self.key.searchsorted((c0 - limit, c0 + limit)).tolist()
        columns = np.concatenate((self.columns[:, first:last], self.recent_columns), axis=1)
        if columns.shape[1] == 0:
            return math.inf, -1
        index = np.concatenate((self.index[first:last], self.recent_index))
        return _better(math.inf, -1, np.sqrt(_squares(columns, target)), index)


def _squares(columns: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Per column, the sum of squares of its difference from the target window, bit for
    bit the scan's ((windows - target) ** 2).sum(axis=1): numpy sums fewer than 8 terms a
    row from left to right, as here; longer rows are summed its own (pairwise) way."""
    if columns.shape[0] >= 8:
        return ((np.ascontiguousarray(columns.T) - target) ** 2).sum(axis=1)
    squares = columns - target[:, None]
    squares *= squares
    total = squares[0]
    for row in squares[1:]:
        total += row
    return total


def _better(
    best: float, best_index: int, distance: np.ndarray, index: np.ndarray
) -> tuple[float, int]:
    """The best of (best, best_index) and the candidates given; ties: the latest epoch."""
    d = float(distance.min())
    if d > best:
        return best, best_index
    latest = int(index[distance == d].max())
    if d < best or latest > best_index:
        return d, latest
    return best, best_index


class WindowReferences:
    """The reference search of one sweep window: candidates before its first epoch,
    those where the AD rule fired for a point only the AD rule found (`plan_predictions`)."""

    def __init__(self, general: GrowingReferences, ad: GrowingReferences | None, bound: int):
        general.admit(bound)
        if ad is not None and ad.any_before(bound):
            ad.admit(bound)
        else:
            ad = None
        self.general, self.ad, self.bound = general, ad, bound

    def nearest(self, points: list[int], ad_only: list[bool]) -> list[tuple[int, float] | None]:
        """Per point, its reference epoch and distance (None: none), as the scan finds them."""
        use_ad = [only and self.ad is not None for only in ad_only]
        if not any(use_ad):
            return self.general.nearest(points)
        general = self.general.nearest([p for p, a in zip(points, use_ad, strict=True) if not a])
        ad = self.ad.nearest([p for p, a in zip(points, use_ad, strict=True) if a])
        general_of, ad_of = iter(general), iter(ad)
        return [next(ad_of) if a else next(general_of) for a in use_ad]
