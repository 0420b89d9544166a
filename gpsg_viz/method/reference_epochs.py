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
GPS before its start, so the index grows as the windows go (`admit`). The windows one
refit serves are known before any of them is planned, and so are their points (the LS
turns and the AD fires inside each): `SweepReferences` asks for all of them at once
(`GrowingReferences.nearest_many`), a few numpy calls per stretch of bounds where a
search per window cost a few per point, and each window's plan reads its answers.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from gpsg_viz.method.predict import nearest_reference

FIRST_CHUNK = 32  # candidates taken on each side of the projection for the first guess
# admitted candidates kept aside (and scanned by every search) until this many, then
# inserted into the sorted arrays (which costs their whole length): 1/40 of the
# candidates, within 512..2048 (a day's 86,000 epochs with GPS: 2048; its 20,000 AD
# fires: 518); the day's sweep spent 0.45 s admitting and merging at 512
MERGE_FRACTION, MERGE_MIN, MERGE_MAX = 1 / 40, 512, 2048
# `nearest_many` answers its queries by stretches of bounds with at most this many new
# candidates between the first bound and the last, each compared with every query of the
# stretch (the rest are in the sorted arrays, searched by projection)
STRETCH_CANDIDATES = 128
# a band of projections wider than this many times the candidates its guess came from is
# searched again from this many times as many (`_band_nearest`)
BAND_GROWTH = 8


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

    def nearest_many(self, points: np.ndarray, bounds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per query i, the candidate before `bounds[i]` nearest to the window of
        `points[i]` and the distance, as `nearest_reference` finds them among those
        candidates (index -1, distance inf: none). Every bound must be at or past the
        last one admitted; the candidates are admitted up to the stretch of the largest.

        The queries go by stretches of bounds (`STRETCH_CANDIDATES`): the candidates
        before a stretch's first bound are searched in the sorted arrays, by projection,
        for all its queries at once; those after it, up to each query's own bound, are
        compared with every query of the stretch."""
        points = np.asarray(points, dtype=np.int64)
        bounds = np.asarray(bounds, dtype=np.int64)
        best = np.full(points.size, math.inf)
        best_index = np.full(points.size, -1, dtype=np.int64)
        if points.size == 0:
            return best_index, best
        order = np.argsort(bounds, kind="stable")
        ordered = bounds[order]
        # finite candidates before each bound: a stretch ends where STRETCH_CANDIDATES more
        # have come since its first bound
        before = np.searchsorted(self.finite_epochs, ordered)
        at = 0
        while at < order.size:
            end = int(np.searchsorted(before, before[at] + STRETCH_CANDIDATES, side="right"))
            rows = order[at:end]
            self.admit(int(ordered[at]))
            best[rows], best_index[rows] = self._stretch(points[rows], bounds[rows])
            at = end
        return best_index, best

    def _stretch(self, points: np.ndarray, bounds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """`nearest_many` for queries whose bounds are at or past the one admitted."""
        best = np.full(points.size, math.inf)
        best_index = np.full(points.size, -1, dtype=np.int64)
        fits = self.point_fits[points]
        for r in np.flatnonzero(~fits).tolist():
            # a window cut by the log's ends or with a NaN: the scan's rules, on the same
            # candidates
            candidates = self.every[self.every < bounds[r]]
            found = nearest_reference(self.accel, int(points[r]), candidates, self.w)
            if found is not None:
                best_index[r], best[r] = found
        rows = np.flatnonzero(fits)
        if rows.size == 0:
            return best, best_index
        # a point's windows overlap, so most of its bounds are in one stretch: the search
        # before the stretch is made once per point
        unique, query_of = np.unique(points[rows], return_inverse=True)
        targets, limits = self.point_windows[unique], bounds[rows]
        c0 = targets @ self.diagonal
        found = [_band_nearest(self.key, self.columns, self.index, targets, c0, self.first_chunk)]
        if self.recent:  # admitted, not merged: sorted by projection here
            columns, index = self.recent_columns, self.recent_index
            key = self.diagonal @ columns
            by_key = np.argsort(key, kind="stable")
            sorted_parts = (key[by_key], columns[:, by_key], index[by_key])
            found.append(_band_nearest(*sorted_parts, targets, c0, self.first_chunk))
        found = [(distance[query_of], index[query_of]) for distance, index in found]
        targets = targets[query_of]
        # the candidates since the admitted bound, each before some query's bound
        lo, hi = np.searchsorted(self.finite_epochs, [self.bound, int(limits.max())]).tolist()
        if hi > lo:
            epochs = self.finite_epochs[lo:hi]
            distance = np.sqrt(_pair_squares(self.finite_windows[lo:hi], targets))
            distance[epochs[None, :] >= limits[:, None]] = math.inf
            nearest = distance.min(axis=1)
            latest = np.where(distance == nearest[:, None], epochs[None, :], -1).max(axis=1)
            latest[~np.isfinite(nearest)] = -1
            found.append((nearest, latest))
        distance, index = found[0]
        for other_distance, other_index in found[1:]:
            distance, index = _pick(distance, index, other_distance, other_index)
        best[rows], best_index[rows] = distance, index
        return best, best_index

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


def _pick(
    distance: np.ndarray, index: np.ndarray, other: np.ndarray, other_index: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Per row the better of two answers, as `_better`: the nearer, ties to the latest."""
    take = (other < distance) | ((other == distance) & (other_index > index))
    return np.where(take, other, distance), np.where(take, other_index, index)


def _pair_squares(windows: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """(targets, windows): each pair's sum of squares, bit for bit the scan's."""
    every = np.broadcast_to(np.arange(windows.shape[0]), (targets.shape[0], windows.shape[0]))
    return _gathered_squares(windows.T, every, targets)


def _band_nearest(
    key: np.ndarray,
    columns: np.ndarray,
    index: np.ndarray,
    targets: np.ndarray,
    c0: np.ndarray,
    chunk: int,
) -> tuple[np.ndarray, np.ndarray]:
    """Per target the nearest of the candidates sorted by projection `key` (distance inf,
    index -1: none), as `GrowingReferences._search` finds it, for all targets at once: a
    guess from the 2 * `chunk` candidates nearest in projection, then the band of
    projections within the guess (which holds every candidate as near), all bands in one
    flat pass. Where a band lies among the guess's candidates, the guess is the answer;
    where it is many times wider, a guess from BAND_GROWTH times as many candidates comes
    first (a day's widest bands held thousands, most of them farther than the nearest)."""
    rows = targets.shape[0]
    best = np.full(rows, math.inf)
    latest = np.full(rows, -1, dtype=np.int64)
    if key.size == 0:
        return best, latest
    todo, half = np.arange(rows), chunk
    while todo.size:
        width = min(2 * half, key.size)
        aimed, at = targets[todo], c0[todo]
        lo = np.clip(key.searchsorted(at) - half, 0, key.size - width)
        taken = lo[:, None] + np.arange(width)[None, :]
        distance = np.sqrt(_gathered_squares(columns, taken, aimed))
        guess = distance.min(axis=1)
        limit = guess + 1e-9 * (1.0 + guess)  # the margin of `_search`
        first, last = key.searchsorted(at - limit), key.searchsorted(at + limit)
        inside = (first >= lo) & (last <= lo + width)
        done = todo[inside]
        best[done] = guess[inside]
        ties = np.where(distance[inside] == guess[inside, None], index[taken[inside]], -1)
        latest[done] = ties.max(axis=1)
        last_round = width == key.size or half * BAND_GROWTH >= key.size
        flat = ~inside & ((last - first <= BAND_GROWTH * width) | last_round)
        if flat.any():
            rows_flat = todo[flat]
            best[rows_flat], latest[rows_flat] = _flat_bands(
                columns, index, aimed[flat], first[flat], last[flat]
            )
        todo, half = todo[~inside & ~flat], half * BAND_GROWTH
    return best, latest


def _flat_bands(
    columns: np.ndarray, index: np.ndarray, targets: np.ndarray, first: np.ndarray, last: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Per target, the nearest of the sorted candidates first..last - 1 (its band), every
    band in one flat pass; ties to the latest epoch."""
    first, last = first.copy(), last.copy()
    empty = last <= first  # (the guess's own candidate is in its band)
    first[empty], last[empty] = 0, columns.shape[1]
    lengths = last - first
    starts = np.cumsum(lengths) - lengths  # of each band in the flat pass
    owner = np.repeat(np.arange(lengths.size), lengths)
    position = np.arange(int(lengths.sum())) - starts[owner] + first[owner]
    flat = np.sqrt(_gathered_squares(columns, position, targets[owner]))
    nearest = np.minimum.reduceat(flat, starts)
    ties = np.where(flat == nearest[owner], index[position], -1)
    return nearest, np.maximum.reduceat(ties, starts)


def _gathered_squares(columns: np.ndarray, taken: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """The sums of squares of the candidates `columns[:, taken]` from their targets, bit
    for bit the scan's (as `_squares`). `taken` is (targets, candidates) with a target a
    row, or flat with a target an entry."""
    if taken.ndim == 2:
        targets = targets[:, None, :]
    if columns.shape[0] >= 8:
        return ((np.ascontiguousarray(columns.T)[taken] - targets) ** 2).sum(axis=-1)
    total = None
    for j in range(columns.shape[0]):
        step = columns[j][taken] - targets[..., j]
        step *= step
        if total is None:
            total = step
        else:
            total += step
    return total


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


class SweepReferences:
    """The reference searches of a sweep's windows, on one log's accelerations and epochs
    with GPS (`known`): among every candidate, and per AD rule among those where it fired.

    `refit` gives the windows one refit serves and its LS turns; the first window asked
    for a search (`window`) has the points of every window answered at once, per search,
    and each window then reads its own. The points are those `plan_predictions` asks for:
    in each window, its LS turns after the start (every candidate), and the AD rule's
    fires after the start that are no turn (the fires, once one came before the window).
    A point asked otherwise is found by the scan."""

    def __init__(self, accel_counts: np.ndarray, known: np.ndarray, half_window: int):
        self.accel, self.known, self.w = accel_counts, known, half_window
        self.general = GrowingReferences(accel_counts, known, half_window)
        self.ad: dict[object, GrowingReferences] = {}  # by the AD rule's key
        self.firsts = self.lasts = np.zeros(0, dtype=np.int64)
        self.turns = np.zeros(0, dtype=np.int64)
        self.start = 0
        # per search (its id), the answers of this refit's windows: (point, bound) -> answer
        self.found: dict[int, dict[tuple[int, int], tuple[int, float] | None]] = {}

    def refit(self, windows: Sequence[tuple[int, int]], turns: tuple[int, ...], start: int) -> None:
        """The windows (first, last epoch; in time order, after those of the refit before),
        the LS turns and the start of the next refit."""
        spans = np.array(windows, dtype=np.int64).reshape(-1, 2)
        self.firsts, self.lasts = spans[:, 0], spans[:, 1]
        self.turns = np.array(turns, dtype=np.int64)
        self.start = start
        self.found = {}

    def window(self, key, fires: np.ndarray | None, first: int) -> WindowAnswers:
        """The search of the window from `first`; with an AD rule's `fires` (`key`: the
        rule's, the same for every window of these accelerations), also among its fires."""
        if id(self.general) not in self.found:
            self._answer(self.general, self.turns[self.turns > self.start], self.firsts)
        ad = None
        if fires is not None:
            ad = self.ad.get(key)
            if ad is None:
                ad = self.ad[key] = GrowingReferences(self.accel, self.known & fires, self.w)
            if id(ad) not in self.found:
                fired = np.flatnonzero(fires)
                alone = fired[(fired > self.start) & ~np.isin(fired, self.turns)]
                # a window before the rule's first fire with GPS asks every candidate
                seen = self.firsts[self.firsts > ad.every[0]] if ad.every.size else self.firsts[:0]
                self._answer(ad, alone, seen)
            if not ad.any_before(first):
                ad = None
        return WindowAnswers(self, ad, first)

    def _answer(self, search: GrowingReferences, points: np.ndarray, firsts: np.ndarray) -> None:
        """`points` (ascending) inside each of this refit's windows that starts at one of
        `firsts`, answered with the window's start as the bound."""
        asked = np.isin(self.firsts, firsts)
        lo = np.searchsorted(points, self.firsts[asked], side="left")
        hi = np.searchsorted(points, self.lasts[asked], side="right")
        counts = hi - lo
        starts = np.cumsum(counts) - counts
        owner = np.repeat(np.arange(counts.size), counts)
        inside = points[np.arange(int(counts.sum())) - starts[owner] + lo[owner]]
        bounds = self.firsts[asked][owner]
        found: dict[tuple[int, int], tuple[int, float] | None] = {}
        if inside.size:
            index, distance = search.nearest_many(inside, bounds)
            pairs = zip(inside.tolist(), bounds.tolist(), strict=True)
            answers = [
                (i, d) if i >= 0 else None
                for i, d in zip(index.tolist(), distance.tolist(), strict=True)
            ]
            found = dict(zip(pairs, answers, strict=True))
        self.found[id(search)] = found

    def scan(self, search: GrowingReferences, point: int, bound: int) -> tuple[int, float] | None:
        candidates = search.every[search.every < bound]
        return nearest_reference(self.accel, point, candidates, self.w)


class WindowAnswers:
    """One window's references, as `WindowReferences` finds them, from the answers of its
    refit's windows (`SweepReferences`)."""

    def __init__(self, searches: SweepReferences, ad: GrowingReferences | None, bound: int):
        self.searches, self.ad, self.bound = searches, ad, bound

    def nearest(self, points: list[int], ad_only: list[bool]) -> list[tuple[int, float] | None]:
        """Per point, its reference epoch and distance (None: none), as the scan finds them."""
        searches, bound = self.searches, self.bound
        out = []
        for point, only in zip(points, ad_only, strict=True):
            search = self.ad if only and self.ad is not None else searches.general
            found = searches.found.get(id(search), {})
            answer = found.get((point, bound), _MISSING)
            if answer is _MISSING:
                answer = searches.scan(search, point, bound)
            out.append(answer)
        return out


_MISSING = object()  # an answer not asked for
