"""The ranking names a best method only where the outages tell it from the others.

Scores are constructed: every method's error at each outage's end, as a sweep scores them
(one per window, the same windows for all), ranked as `compare` ranks them.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from gpsg_viz.pipeline.sweep import MethodSweep, SweepResult
from gpsg_viz.replay_report import ranking, ranking_line
from gpsg_viz.scoring.columns import ScoreColumns
from gpsg_viz.scoring.outages import OutageScore
from gpsg_viz.scoring.paired import paired_differences, tied

OLD_KEYS = {
    "method", "against", "outages", "end_abs_kmh_mean", "end_abs_kmh_worst", "rmse_kmh_mean",
    "speed_error_kmh", "drift_m", "rank",
}  # fmt: skip


def _swept(ends: dict[str, np.ndarray]) -> SweepResult:
    """A sweep whose windows end with these errors, method by method."""
    methods = {}
    for name, errors in ends.items():
        scores = ScoreColumns.from_scores(
            [
                OutageScore(10 * i, 10 * i + 30, 10.0 * i, 30.0, e, e, e, {30: e}, None, {})
                for i, e in enumerate(errors.tolist())
            ]
        )
        methods[name] = MethodSweep(scores, scores)
    count = len(next(iter(ends.values())))
    return SweepResult(tuple((10.0 * i, 10.0 * i + 30) for i in range(count)), methods)


def _ranked(ends: dict[str, np.ndarray]) -> list[dict]:
    return ranking(SimpleNamespace(reference=None, methods={}), _swept(ends))


def _android_like() -> dict[str, np.ndarray]:
    """kf a little lower on the mean than hold (by under 1 km/h over 30 outages, the errors
    spread by several km/h), its worst outage worse than hold's."""
    rng = np.random.default_rng(7)
    hold = rng.gamma(3.0, 5.0, 30)
    kf = hold + rng.normal(0.0, 4.0, 30)
    kf[np.argmax(hold)] = hold.max() + 3.5
    kf += (hold.mean() - 0.67) - kf.mean()
    return {"kf": np.abs(kf), "hold": hold}


def test_a_lower_mean_within_the_noise_is_a_tie_not_a_win():
    ends = _android_like()
    assert ends["kf"].mean() < ends["hold"].mean() and ends["kf"].max() > ends["hold"].max()
    kf, hold = _ranked(ends)
    assert (kf["method"], kf["rank"], hold["rank"]) == ("kf", 1, 2)  # the order is kept
    assert kf["verdict"] == "tied" and kf["tied_with"] == ["hold"]
    assert hold["verdict"] == "tied" and hold["tied_with"] == ["kf"]
    versus = hold["vs_best"]
    low, high = versus["mean_diff_interval_kmh"]
    assert versus["method"] == "kf" and versus["outages"] == 30
    assert low < 0 < high and low < versus["mean_diff_kmh"] < high
    assert versus["worst_diff_kmh"] == pytest.approx(ends["hold"].max() - ends["kf"].max(), 1e-3)
    line = ranking_line([kf, hold])
    assert line.startswith("no clear best by the mean error at the outages' end (30 outages): kf ")
    assert "tied with hold " in line and "paired bootstrap" in line
    assert set(kf) >= OLD_KEYS and set(hold) >= OLD_KEYS


def test_a_method_better_on_every_outage_is_best():
    hold = _android_like()["hold"]
    kf, following = _ranked({"hold": hold, "kf": hold / 4})
    assert kf["method"] == "kf" and kf["verdict"] == "best" and kf["tied_with"] == []
    assert following["verdict"] == "behind" and following["vs_best"]["tied_on"] == []
    low, high = following["vs_best"]["mean_diff_interval_kmh"]
    assert 0 < low < following["vs_best"]["mean_diff_kmh"] < high
    line = ranking_line([kf, following])
    assert line.startswith("best by the mean error at the outages' end (30 outages): kf ")
    assert "ahead of hold by +" in line and "95 % interval +" in line


def test_a_best_mean_with_a_worse_worst_beyond_its_interval_is_a_tie():
    other = np.full(30, 20.0) + np.linspace(-1.0, 1.0, 30)
    best = np.full(30, 5.0)
    best[[3, 9, 14, 20, 27]] = 25.0  # five outages where it does worse than the other's worst
    first, second = _ranked({"best": best, "other": other})
    assert first["method"] == "best" and first["verdict"] == "tied"
    assert second["vs_best"]["tied_on"] == ["worst"]  # the mean alone would have been a win
    assert second["vs_best"]["mean_diff_interval_kmh"][0] > 0
    assert "its worst -4.00 km/h" in ranking_line([first, second])


def test_the_intervals_are_seeded_and_paired_over_the_same_outages():
    ends = _android_like()
    ends["vd9"] = ends["hold"] + 1.0
    ends["vd9"][[0, 5]] = np.nan  # not scored in two windows: every comparison drops them
    once = paired_differences(ends["kf"], {"hold": ends["hold"], "vd9": ends["vd9"]})
    again = paired_differences(ends["kf"], {"hold": ends["hold"], "vd9": ends["vd9"]})
    assert once == again and once["hold"].outages == once["vd9"].outages == 28
    shifted = paired_differences(ends["hold"], {"plus": ends["hold"] + 2.5})["plus"]
    assert shifted.mean_low_kmh == pytest.approx(2.5) == shifted.mean_high_kmh
    assert not tied(shifted) and tied(None)


def test_too_few_outages_have_no_verdict():
    ends = {name: errors[:2] for name, errors in _android_like().items()}
    ranked = _ranked(ends)
    assert all(e["rank"] is None and e["verdict"] is None for e in ranked)
    assert all(e["vs_best"] is None and e["tied_with"] == [] for e in ranked)
    assert ranking_line(ranked).startswith("too few outages to rank (2; ")
