"""Per-outage scores, their summary over a log, and the outage sweep (hand-computed numbers)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gpsg_viz.calibration.samples import outage_mask
from gpsg_viz.config import Outage
from gpsg_viz.scoring.columns import summarise
from gpsg_viz.scoring.outages import OutageScore, score_outages, score_single_outage, sweep_outages

NAN = math.nan


def _mask(n: int, *runs: tuple[int, int]) -> np.ndarray:
    mask = np.zeros(n, dtype=bool)
    for first, last in runs:
        mask[first : last + 1] = True
    return mask


def _ramp(n: int = 201, start: int = 100, last: int = 140):
    """1 Hz, outage epochs start..last, speed error 0.1 km/h per second into the outage."""
    time_s = np.arange(float(n))
    truth = np.full(n, 50.0)
    speed = truth + np.where((time_s >= start) & (time_s <= last), 0.1 * (time_s - start), 0.0)
    return time_s, speed, truth, _mask(n, (start, last))


# --- one outage -------------------------------------------------------------------------------


def test_rmse_max_end_of_a_tiny_outage():
    time_s = np.arange(10.0)
    truth = np.full(10, 50.0)
    speed = truth.copy()
    speed[3:7] += (-2.0, 1.0, 2.0, 4.0)
    (score,) = score_outages(time_s, speed, truth, _mask(10, (3, 6)), marks_s=(1, 2, 3, 4))
    assert score.rmse_kmh == pytest.approx(2.5)  # sqrt((4 + 1 + 4 + 16) / 4)
    assert score.max_abs_kmh == 4.0 and score.end_abs_kmh == 4.0
    assert (score.start_epoch, score.end_epoch, score.start_s, score.duration_s) == (3, 6, 3.0, 3.0)
    assert score.speed_error_at_kmh == {1: 1.0, 2: 2.0, 3: 4.0}  # 4 s: past the end, left out
    assert score.drift_m is None and score.drift_at_m == {}


def test_end_error_is_at_the_last_epoch_with_truth():
    time_s = np.arange(10.0)
    truth = np.full(10, 50.0)
    truth[6] = NAN
    speed = truth + np.array([0, 0, 0, 1, -2, 0.5, 9, 0, 0, 0])
    (score,) = score_outages(time_s, speed, truth, _mask(10, (3, 6)))
    assert score.end_abs_kmh == 0.5 and score.max_abs_kmh == 2.0
    assert score.rmse_kmh == pytest.approx(math.sqrt((1 + 4 + 0.25) / 3))


def test_error_at_10_and_30_s_and_60_left_out_of_a_40_s_outage():
    time_s, speed, truth, outage = _ramp()
    (score,) = score_outages(time_s, speed, truth, outage)
    assert score.duration_s == 40.0
    assert score.speed_error_at_kmh == pytest.approx({10: 1.0, 30: 3.0})
    assert score.end_abs_kmh == pytest.approx(4.0) and score.max_abs_kmh == pytest.approx(4.0)


def test_marks_left_out_of_a_short_outage():
    time_s, speed, truth, outage = _ramp(start=100, last=105)
    (score,) = score_outages(time_s, speed, truth, outage)
    assert score.speed_error_at_kmh == {} and score.duration_s == 5.0
    assert score.end_abs_kmh == pytest.approx(0.5)


def test_marks_take_the_closest_epoch_within_half_an_epoch():
    time_s, speed, truth, outage = _ramp()
    time_s[101:] += 0.4  # fixes late by 0.4 s: 10 s in is the epoch at 110.4
    speed[101:141] += 0.04
    keep = np.ones(time_s.size, dtype=bool)
    keep[130] = False  # the fix 30 s in is missing: 129.4 and 131.4 are 1 s from 130
    time_s, speed, truth, outage = time_s[keep], speed[keep], truth[keep], outage[keep]
    (score,) = score_outages(time_s, speed, truth, outage)
    assert score.speed_error_at_kmh == pytest.approx({10: 1.04})


def test_marks_left_out_where_truth_or_speed_is_nan():
    time_s, speed, truth, outage = _ramp(last=170)
    truth[110] = NAN
    speed[130] = NAN
    (score,) = score_outages(time_s, speed, truth, outage)
    assert score.speed_error_at_kmh == pytest.approx({60: 6.0})


def test_no_epoch_with_both_speeds_gives_nan_errors():
    time_s = np.arange(10.0)
    speed = np.full(10, NAN)  # the method had not started
    (score,) = score_outages(time_s, speed, np.full(10, 50.0), _mask(10, (2, 4)))
    assert math.isnan(score.rmse_kmh) and math.isnan(score.end_abs_kmh)
    assert score.speed_error_at_kmh == {}


def test_two_outages_scored_separately():
    time_s = np.arange(10.0) * 0.5
    truth = np.full(10, 20.0)
    speed = truth + np.array([0, 0, 3, 4, 0, 0, 0, -1, -1, 0])
    outage = _mask(10, (2, 3), (7, 8))
    first, second = score_outages(time_s, speed, truth, outage, marks_s=(1,))
    assert (first.start_epoch, first.end_epoch, first.start_s, first.duration_s) == (2, 3, 1, 0.5)
    assert first.rmse_kmh == pytest.approx(math.sqrt(12.5)) and first.end_abs_kmh == 4
    assert (second.start_epoch, second.start_s, second.rmse_kmh) == (7, 3.5, 1.0)
    assert first.speed_error_at_kmh == {} and second.speed_error_at_kmh == {}  # 0.5 s long


def test_position_drift_at_the_end_and_at_marks():
    time_s, speed, truth, outage = _ramp()
    error_m = np.where(outage, (time_s - 99) ** 2, NAN)  # from the last fix at 99 s
    error_m[140] = NAN  # the last withheld fix is missing: drift is at 139 s
    error_m[130] = NAN
    (score,) = score_outages(time_s, speed, truth, outage, position_error_m=error_m)
    assert score.drift_m == 40.0**2
    assert score.drift_at_m == {10: 11.0**2}
    (nothing,) = score_outages(time_s, speed, truth, outage, position_error_m=np.full(201, NAN))
    assert math.isnan(nothing.drift_m) and nothing.drift_at_m == {}


def test_single_outage_on_a_swept_window_matches_the_mask():
    time_s, speed, truth, _ = _ramp()
    mask = outage_mask(time_s, (Outage(100.0, 140.0),))
    first, last = np.flatnonzero(mask)[[0, -1]]
    assert (
        score_single_outage(time_s, speed, truth, first, last)
        == score_outages(time_s, speed, truth, mask)[0]
    )
    with pytest.raises(ValueError, match="outside"):
        score_single_outage(time_s, speed, truth, 150, 250)


# --- summary ----------------------------------------------------------------------------------


def _score(rmse: float, speed_at: dict[int, float], drift_at: dict[int, float]) -> OutageScore:
    return OutageScore(0, 1, 0.0, 1.0, rmse, rmse, rmse, speed_at, None, drift_at)


def test_summary_mean_and_worst_over_the_outages_that_reach_each_mark():
    scores = [
        _score(1.0, {10: 2.0, 30: 4.0}, {10: 5.0}),
        _score(3.0, {10: 4.0}, {10: 15.0, 30: 40.0}),
        _score(NAN, {}, {}),  # no epoch scored: counted, but not in the means
    ]
    summary = summarise(scores)
    assert summary.outages == 3
    assert (summary.mean_rmse_kmh, summary.worst_rmse_kmh) == (2.0, 3.0)
    assert summary.mean_speed_error_at_kmh == {10: 3.0, 30: 4.0}
    assert summary.worst_speed_error_at_kmh == {10: 4.0, 30: 4.0}
    assert summary.mean_drift_at_m == {10: 10.0, 30: 40.0}
    assert summary.worst_drift_at_m == {10: 15.0, 30: 40.0}


def test_summary_of_nothing():
    assert summarise([]) is None
    only_nan = summarise([_score(NAN, {}, {})])
    assert only_nan.outages == 1 and math.isnan(only_nan.mean_rmse_kmh)


# --- sweep ------------------------------------------------------------------------------------


def test_sweep_starts_one_period_in_and_keeps_outages_inside_the_log():
    assert sweep_outages(300, 60, 30) == [(60, 90), (120, 150), (180, 210), (240, 270)]
    assert sweep_outages(269.9, 60, 30)[-1] == (180, 210)  # 240..270 does not fit
    assert sweep_outages(280, 60, 30, first_s=10)[-1] == (250, 280)  # fits exactly
    assert sweep_outages(279, 60, 30, first_s=10) == [(10, 40), (70, 100), (130, 160), (190, 220)]
    assert sweep_outages(50, 60, 30) == []


def test_sweep_float_steps_do_not_lose_the_last_outage():
    windows = sweep_outages(1.0, 0.1, 0.05, first_s=0.0)
    assert len(windows) == 10 and windows[-1] == pytest.approx((0.9, 0.95))


@pytest.mark.parametrize("every_s", [20.0, 30.0])
def test_sweep_refuses_overlapping_or_touching_outages(every_s):
    with pytest.raises(ValueError, match="overlap"):
        sweep_outages(300, every_s, 30)


@pytest.mark.parametrize(
    ("args", "kwargs"),
    [((300, 60, 0), {}), ((300, 60, 30), {"first_s": -1}), ((math.inf, 60, 30), {})],
)
def test_sweep_refuses_bad_arguments(args, kwargs):
    with pytest.raises(ValueError):
        sweep_outages(*args, **kwargs)


@pytest.mark.parametrize("seed", range(3))
def test_many_windows_marks_are_each_windows_own(seed):
    from gpsg_viz.scoring.outages import MARKS_S, _mark_epochs, windows_marks

    rng = np.random.default_rng(seed)
    time_s = np.cumsum(rng.choice([0.5, 0.95, 1.0, 1.0, 1.05, 2.0], 400))  # gaps, jitter
    firsts = rng.integers(0, 300, 40).tolist()
    lasts = [f + int(rng.integers(0, 90)) for f in firsts]
    half = 0.5
    pairs = list(zip(firsts, lasts, strict=True))
    # nominal windows that start on the first epoch and last a whole number of seconds
    windows = [(time_s[a], time_s[a] + int(rng.integers(1, 95))) for a, _ in pairs]
    windows = [(s, e) for (s, e), (a, b) in zip(windows, pairs, strict=True)]
    for marks in (MARKS_S, None):
        # as the single outage's scoring finds them in the whole log, less the window's start
        expected = [
            {t: k - a for t, k in _mark_epochs(time_s, a, b, marks, half).items()} for a, b in pairs
        ]
        assert windows_marks(time_s, firsts, lasts, half, marks) == expected
        lengths = [e - s for s, e in windows]
        expected = [
            {t: k - a for t, k in _mark_epochs(time_s, a, b, marks, half, length).items()}
            for (a, b), length in zip(pairs, lengths, strict=True)
        ]
        assert windows_marks(time_s, firsts, lasts, half, marks, windows) == expected
    found = windows_marks(time_s, firsts, lasts, half, MARKS_S)
    assert any(len(m) == 3 for m in found) and any(len(m) < 3 for m in found)


# --- the mark at an outage's length: its last epoch ---------------------------------------------


def _x95(n: int = 200):
    """A 1 Hz log whose fixes fall at x.95 s, as phones log them; error 0.1 km/h per s."""
    time_s = np.arange(float(n)) + 0.95
    truth = np.full(n, 50.0)
    return time_s, truth + 0.1 * time_s, truth


def test_a_30_s_outage_whose_fixes_end_29_s_in_has_its_30_s_mark_at_its_last_epoch():
    time_s, speed, truth = _x95()
    window = (60.0, 90.0)  # --outage 60:90: fixes 60.95 .. 89.95, the last 29 s in
    mask = outage_mask(time_s, (Outage(*window),))
    (bare,) = score_outages(time_s, speed, truth, mask)  # a mask alone: 29 s long
    assert 30 not in bare.speed_error_at_kmh and len(bare.speed_error_by_s_kmh) == 29
    (score,) = score_outages(time_s, speed, truth, mask, windows_s=[window])
    assert (score.start_s, score.duration_s) == pytest.approx((60.95, 29.0))
    assert score.speed_error_at_kmh[30] == score.end_abs_kmh == pytest.approx(0.1 * 89.95)
    assert score.speed_error_at_kmh[10] == pytest.approx(0.1 * 70.95)  # 10 s in, as ever
    assert len(score.speed_error_by_s_kmh) == 30
    assert score.speed_error_by_s_kmh[29] == score.speed_error_at_kmh[30]


def test_the_mark_where_a_fix_falls_on_it_and_shorter_outages_are_as_before():
    time_s = np.arange(200.0)
    truth = np.full(200, 50.0)
    speed = truth + 0.1 * time_s
    for window, expected in (((60.0, 90.0), 90), ((60.0, 89.0), None), ((60.0, 89.5), None)):
        mask = outage_mask(time_s, (Outage(*window),))
        (score,) = score_outages(time_s, speed, truth, mask, windows_s=[window])
        (bare,) = score_outages(time_s, speed, truth, mask)
        assert score == bare  # a fix 30 s in, or an outage shorter than 30 s: the epochs say it
        if expected is None:  # 29 s (or 29.5 s) long: no 30 s mark, and 29 s of error by second
            assert 30 not in score.speed_error_at_kmh and len(score.speed_error_by_s_kmh) == 29
        else:
            assert score.speed_error_at_kmh[30] == pytest.approx(0.1 * expected)


def test_every_second_of_an_outage_has_its_error_up_to_its_length():
    time_s, speed, truth = _x95()
    window = (40.0, 100.0)
    mask = outage_mask(time_s, (Outage(*window),))
    truth = truth.copy()
    truth[69] = NAN  # 29 s in (69.95 - 40.95): no value there, the others still count
    (score,) = score_outages(time_s, speed, truth, mask, windows_s=[window])
    by_s = score.speed_error_by_s_kmh
    assert len(by_s) == 60 and by_s[28] is None
    assert [v is None for v in by_s].count(True) == 1
    for second in (10, 30, 60):
        assert by_s[second - 1] == score.speed_error_at_kmh[second]
    assert by_s[59] == pytest.approx(0.1 * 99.95)  # 60 s: the last fix, 59 s in


def test_how_long_an_outage_lasts_from_its_windows():
    from gpsg_viz.scoring.metrics import outage_intervals
    from gpsg_viz.scoring.outages import outage_lengths_s

    time_s = np.arange(100.0) + 0.5
    windows = [(10.0, 20.0), (20.2, 30.0), (50.0, None), (95.0, 120.0), (40.1, 40.2)]
    runs = outage_intervals(outage_mask(time_s, tuple(Outage(*w) for w in windows)))
    assert runs == [(10, 29), (50, 99)]  # touching windows are one run; 40.1-40.2 has no fix
    # 10-30: the two windows; from 50 to the end, and 95-120, end at the log's last fix
    assert outage_lengths_s(time_s, runs, windows) == pytest.approx([20.0, 49.5])
    assert outage_lengths_s(time_s, [(0, 3)], windows) == [None]


def test_summary_counts_the_outages_behind_each_mean():
    scores = [
        _score(1.0, {10: 2.0, 30: 4.0}, {10: 5.0}),
        _score(3.0, {10: 4.0}, {10: 15.0, 30: 40.0}),
        _score(NAN, {}, {}),
    ]
    summary = summarise(scores)
    assert summary.outages == 3
    assert summary.speed_error_at_outages == {10: 2, 30: 1}
    assert summary.drift_at_outages == {10: 2, 30: 1}
    assert summary.rmse_outages == 2 and summary.end_abs_outages == 2
