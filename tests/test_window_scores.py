"""Many sweep windows scored at once (scoring/windows.py): for every method's speeds the
scores a single window's functions give, window by window."""

from __future__ import annotations

import numpy as np

from gpsg_viz.scoring.columns import ScoreColumns
from gpsg_viz.scoring.outages import windows_marks
from gpsg_viz.scoring.windows import Track, Window, WindowScorer, _one, score_windows


def _case(seed: int):
    rng = np.random.default_rng(seed)
    n = 300
    time_s = np.cumsum(rng.uniform(0.9, 1.1, n))
    lat = 45.0 + np.cumsum(rng.normal(0.0, 1e-5, n))
    lon = 7.0 + np.cumsum(rng.normal(0.0, 1e-5, n))
    lat[[60, 61]] = np.nan  # no fix just before the window from 62: it reckons from 59
    course = rng.uniform(0.0, 360.0, n)
    truth = rng.uniform(0.0, 100.0, n)
    truth[200] = np.nan  # a window with a truth missing: scored alone
    track = Track(time_s, lat, lon, course)
    spans = [(first, first + length) for first in range(10, 260, 13) for length in (20, 30)]
    spans.append((62, 80))
    firsts, lasts = [a for a, _ in spans], [b for _, b in spans]
    marks = windows_marks(time_s, firsts, lasts, 0.5)
    fix = np.where(np.isfinite(lat), np.arange(n), -1)
    fix = np.maximum.accumulate(fix)
    windows = [
        Window(a, b, int(fix[a - 1]), a - 1, m) for (a, b), m in zip(spans, marks, strict=True)
    ]
    methods = []
    for m in range(4):
        speeds = []
        for w in windows:
            lo = min(w.first, max(0, w.fix))
            speed = truth[lo : w.last + 1] + rng.normal(0.0, 3.0 + m, w.last + 1 - lo)
            speed = np.nan_to_num(speed, nan=50.0)
            if m == 2 and w.first == 23:
                speed[-3] = np.nan  # one method's speed missing in one window
            speeds.append((lo, speed))
        methods.append(speeds)
    return track, truth, windows, methods


def test_every_methods_windows_are_scored_as_each_alone():
    for seed in range(3):
        track, truth, windows, methods = _case(seed)
        for reckon in (True, False):
            scorer = WindowScorer(track, truth, windows, reckon)
            found = scorer.score_many(methods)
            for speeds, scores in zip(methods, found, strict=True):
                alone = [
                    _one(track, truth, w, *s, reckon) for w, s in zip(windows, speeds, strict=True)
                ]
                assert scores == ScoreColumns.from_scores(alone), (seed, reckon)
                assert score_windows(track, truth, windows, speeds, reckon) == scores
            assert len(found[2]) == len(windows)
