"""The sweep's reference search finds what the thesis's scan finds (METHOD.md 7b)."""

from __future__ import annotations

import numpy as np
import pytest

from gpsg_viz.method.predict import nearest_reference
from gpsg_viz.method.reference_epochs import GrowingReferences, WindowReferences


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("half_window", [1, 2, 4])  # 9 terms: numpy sums them pairwise
@pytest.mark.parametrize("merge_at", [1, 37, 10_000, None])  # at once, in batches, never, sized
@pytest.mark.parametrize("first_chunk", [1, 128])  # a poor guess (a wide band), a good one
def test_the_same_reference_and_distance_as_the_scan(seed, half_window, merge_at, first_chunk):
    rng = np.random.default_rng(seed)
    n = 600
    # quantised counts, so ties are common, or a phone's floats, whose sums of squares
    # differ by their order; some NaN (epochs without a sample)
    accel = rng.normal(0.0, 3.0, n)
    if seed % 3 < 2:
        accel = np.round(accel * (1 + seed % 3)) / (1 + seed % 3)
    accel[rng.choice(n, 15, replace=False)] = np.nan
    candidates = rng.random(n) < 0.7
    search = GrowingReferences(accel, candidates, half_window, merge_at, first_chunk)
    checked = 0
    again = rng.choice(np.arange(n // 2, n), 8).tolist()  # asked at every bound: the cache
    for bound in sorted(rng.choice(np.arange(1, n), 40, replace=False).tolist()):
        search.admit(bound)
        below = np.flatnonzero(candidates[:bound])
        points = [*rng.choice(np.arange(bound, n), 5).tolist(), 0, n - 1, bound, *again]
        points = [p for p in points if p < n]
        expected = [nearest_reference(accel, p, below, half_window) for p in points]
        assert search.nearest(points) == expected, bound  # all at once
        assert search.nearest(points[::-1]) == expected[::-1], bound  # again: the answers kept
        checked += sum(e is not None for e in expected)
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
    assert search.nearest([9]) == [(5, 0.0)]  # epochs 1 and 5 both match exactly: the later
    assert nearest_reference(accel, 9, np.arange(8), 1) == (5, 0.0)


def test_a_window_asks_the_ad_search_only_for_points_the_ad_rule_alone_found():
    accel = np.array([1.0, 2.0, 3.0, 9.0, 1.0, 2.0, 3.0, 9.0, 1.0, 2.0, 3.0, 0.0])
    fires = np.zeros(12, dtype=bool)
    fires[3] = True
    general = GrowingReferences(accel, np.ones(12, dtype=bool), 1)
    ad = GrowingReferences(accel, fires, 1)
    # [1, 2, 3] at 9 against [3, 9, 1] at 3: sqrt(4 + 49 + 4)
    window = WindowReferences(general, ad, 8)
    assert window.nearest([9, 9], [False, True]) == [(5, 0.0), (3, float(np.sqrt(57.0)))]
    # no AD candidate before the bound: the general search answers
    later = GrowingReferences(accel, np.ones(12, dtype=bool), 1)
    assert WindowReferences(later, GrowingReferences(accel, fires, 1), 3).nearest([9], [True]) == [
        (1, 0.0)
    ]
