"""The sweep's reference search finds what the thesis's scan finds (METHOD.md 7b)."""

from __future__ import annotations

import numpy as np
import pytest

from gpsg_viz.method import reference_epochs
from gpsg_viz.method.predict import PredictorParams, nearest_reference, plan_predictions
from gpsg_viz.method.reference_epochs import GrowingReferences, SweepReferences, WindowReferences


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


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("half_window", [1, 4])  # 3 terms, and 9: numpy's pairwise sum
@pytest.mark.parametrize("stretch", [1, 7, 1000])  # a stretch per bound, a few, one for all
@pytest.mark.parametrize("first_chunk", [1, 32])  # bands wider than the guess's, or within it
@pytest.mark.parametrize("growth", [2, 8])  # wide bands searched again from more candidates
def test_many_queries_at_once_find_what_the_scan_finds(
    monkeypatch, seed, half_window, stretch, first_chunk, growth
):
    monkeypatch.setattr(reference_epochs, "STRETCH_CANDIDATES", stretch)
    monkeypatch.setattr(reference_epochs, "BAND_GROWTH", growth)
    rng = np.random.default_rng(100 + seed)
    n = 500
    accel = rng.normal(0.0, 3.0, n)
    if seed % 2 == 0:  # quantised: ties common
        accel = np.round(accel)
    accel[rng.choice(n, 12, replace=False)] = np.nan
    candidates = rng.random(n) < 0.6
    search = GrowingReferences(accel, candidates, half_window, 37, first_chunk)
    search.admit(40)  # bounds from there on, asked in no order, points anywhere
    found_some = 0
    for _ in range(3):
        low = search.bound
        bounds = rng.integers(low, n, 60)
        points = np.clip(bounds + rng.integers(-5, 30, 60), 0, n - 1)
        points[:3] = (0, n - 1, int(bounds[3]))  # the log's ends, a point on its bound
        index, distance = search.nearest_many(points, bounds)
        for p, b, i, d in zip(points, bounds, index, distance, strict=True):
            expected = nearest_reference(accel, int(p), np.flatnonzero(candidates[:b]), half_window)
            assert (None if i < 0 else (int(i), float(d))) == expected, (p, b)
            found_some += i >= 0
    assert found_some > 100


def test_the_sweep_plans_every_window_as_the_scan_does():
    # plan_predictions on each window of two refits, with the sweep's search (its refit's
    # windows answered at once) and with the scan over the whole history
    rng = np.random.default_rng(7)
    n, start = 400, 5
    accel = np.round(rng.normal(0.0, 2.0, n) * 2) / 2
    gps = rng.uniform(0.0, 90.0, n)
    gps[rng.choice(n, 30, replace=False)] = np.nan
    known = np.isfinite(gps)
    known[: start + 1] = False
    fires = rng.random(n) < 0.15
    fires[:60] = False  # the AD rule fires with GPS only from 60: earlier windows ask all
    turns = tuple(sorted(rng.choice(np.arange(start - 2, n), 50, replace=False).tolist()))
    params = PredictorParams()
    searches = SweepReferences(accel, known, params.ref_half_window)
    scanned = []
    scan = searches.scan
    searches.scan = lambda *args: scanned.append(args) or scan(*args)
    refits = [[(first, first + 24) for first in range(20, 200, 9)]]
    refits.append([(first, first + 24) for first in range(205, n - 25, 9)])
    planned = 0
    for windows in refits:
        searches.refit(windows, turns, start)
        for first, last in windows:
            outage = np.zeros(n, dtype=bool)
            outage[first : last + 1] = True
            seen = np.where(outage, np.nan, gps)
            inside = tuple(p for p in turns if first <= p <= last)
            for rule in (None, fires):
                search = searches.window("ad" if rule is not None else None, rule, first)
                args = (accel, seen, outage, start, inside, rule, params)
                expected = plan_predictions(*args)
                assert plan_predictions(*args, search, (first, last)) == expected, first
                planned += len(expected)
    assert planned > 100
    # the scan only for the AD rule's own points before it fired with GPS: the rest answered
    assert 0 < len(scanned) < planned / 10
