"""The sweep's reference search finds what the thesis's scan finds (METHOD.md 7b)."""

from __future__ import annotations

import numpy as np
import pytest

from gpsg_viz.method.predict import nearest_reference
from gpsg_viz.method.references import GrowingReferences


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("half_window", [1, 2])
@pytest.mark.parametrize("merge_at", [1, 37, 10_000])  # merged at once, in batches, never
@pytest.mark.parametrize("first_chunk", [1, 128])  # a walk of many steps, of one
def test_the_same_reference_and_distance_as_the_scan(seed, half_window, merge_at, first_chunk):
    rng = np.random.default_rng(seed)
    n = 600
    # quantised counts, so ties are common; some NaN (epochs without a sample)
    accel = np.round(rng.normal(0.0, 3.0, n) * (2 if seed % 2 else 1)) / (2 if seed % 2 else 1)
    accel[rng.choice(n, 15, replace=False)] = np.nan
    candidates = rng.random(n) < 0.7
    search = GrowingReferences(accel, candidates, half_window, merge_at, first_chunk)
    checked = 0
    again = rng.choice(np.arange(n // 2, n), 8).tolist()  # asked at every bound: the cache
    for bound in sorted(rng.choice(np.arange(1, n), 40, replace=False).tolist()):
        search.admit(bound)
        below = np.flatnonzero(candidates[:bound])
        for point in [*rng.choice(np.arange(bound, n), 5).tolist(), 0, n - 1, bound, *again]:
            if point >= n:
                continue
            expected = nearest_reference(accel, point, below, half_window)
            assert search.nearest(point) == expected, (bound, point)
            checked += expected is not None
    assert checked > 100


def test_bounds_never_go_back():
    search = GrowingReferences(np.zeros(10), np.ones(10, dtype=bool), 1)
    search.admit(5)
    with pytest.raises(ValueError):
        search.admit(4)


def test_ties_go_to_the_latest_epoch():
    accel = np.array([1.0, 2.0, 3.0, 9.0, 1.0, 2.0, 3.0, 9.0, 1.0, 2.0, 3.0, 0.0])
    search = GrowingReferences(accel, np.ones(12, dtype=bool), 1)
    search.admit(8)
    assert search.nearest(9) == (5, 0.0)  # epochs 1 and 5 both match exactly: the later
    assert nearest_reference(accel, 9, np.arange(8), 1) == (5, 0.0)
