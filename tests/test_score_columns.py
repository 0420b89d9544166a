"""Outage scores by column: the same scores, summaries and JSON records as the objects."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from gpsg_viz import json_text
from gpsg_viz.replay_report import _marks, _number, _numbers, _pairs, score_records
from gpsg_viz.scoring.columns import ScoreColumns, summarise
from gpsg_viz.scoring.outages import OutageScore
from gpsg_viz.scoring.record_text import integer_cells, number_cells, score_lines

NAN = math.nan
values = st.floats(0.0, 1e4, allow_nan=False)
marks = st.dictionaries(st.sampled_from([10, 30, 60]), values, max_size=3)
by_second = st.lists(st.none() | values, max_size=8).map(tuple)
scores = st.builds(
    OutageScore,
    start_epoch=st.integers(0, 10**6),
    end_epoch=st.integers(0, 10**6),
    start_s=values,
    duration_s=values,
    rmse_kmh=values | st.just(NAN),
    max_abs_kmh=values | st.just(NAN),
    end_abs_kmh=values | st.just(NAN),
    speed_error_at_kmh=marks,
    drift_m=st.none() | values | st.just(NAN),
    drift_at_m=marks,
    speed_error_by_s_kmh=by_second,
)


def _same(a: OutageScore, b: OutageScore) -> bool:
    """Field by field, NaN equal to NaN (dataclass equality has NaN != NaN)."""
    for name in OutageScore.__dataclass_fields__:
        x, y = getattr(a, name), getattr(b, name)
        if isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y):
            continue
        if x != y or type(x) is not type(y):
            return False
    return True


def _record(score: OutageScore) -> dict:
    """One outage's JSON record written out field by field, as the document defines it."""
    return {
        "start_s": _number(score.start_s),
        "duration_s": _number(score.duration_s),
        "start_epoch": score.start_epoch,
        "end_epoch": score.end_epoch,
        "rmse_kmh": _number(score.rmse_kmh),
        "max_abs_kmh": _number(score.max_abs_kmh),
        "end_abs_kmh": _number(score.end_abs_kmh),
        "speed_error_at_kmh": _marks(score.speed_error_at_kmh),
        "drift_m": None if score.drift_m is None else _number(score.drift_m),
        "drift_at_m": _marks(score.drift_at_m),
        "speed_error_by_s_kmh": [
            None if v is None else _number(v) for v in score.speed_error_by_s_kmh
        ],
    }


@given(st.lists(scores, max_size=12))
def test_columns_give_back_every_score(listed):
    columns = ScoreColumns.from_scores(listed)
    assert len(columns) == len(listed)
    assert all(_same(a, b) for a, b in zip(columns, listed, strict=True))
    assert columns == listed and columns == ScoreColumns.from_scores(list(columns))


@given(st.lists(scores, max_size=12), st.lists(scores, max_size=12), st.randoms())
def test_joined_parts_in_an_order_are_the_scores_in_that_order(a, b, random):
    order = list(range(len(a) + len(b)))
    random.shuffle(order)
    joined = ScoreColumns.joined(
        [ScoreColumns.from_scores(a), ScoreColumns.from_scores(b)], np.array(order, dtype=int)
    )
    both = a + b
    assert all(_same(joined[k], both[i]) for k, i in enumerate(order))


@given(st.lists(scores, max_size=12))
def test_records_are_each_score_written_field_by_field(listed):
    records = score_records(listed)
    assert records == [_record(s) for s in listed]
    assert [list(r) for r in records] == [list(_record(s)) for s in listed]  # the key order
    assert score_records(ScoreColumns.from_scores(listed)) == score_records(listed)


@given(st.lists(scores, min_size=1, max_size=12))
def test_the_summary_is_the_mean_and_worst_of_the_listed_values(listed):
    summary = summarise(ScoreColumns.from_scores(listed))
    rmse = [s.rmse_kmh for s in listed if math.isfinite(s.rmse_kmh)]
    assert summary.outages == len(listed)
    if rmse:
        assert summary.mean_rmse_kmh == float(np.mean(rmse))
        assert summary.worst_rmse_kmh == max(rmse)
    else:
        assert math.isnan(summary.mean_rmse_kmh)
    assert summary.rmse_outages == len(rmse)
    assert summary.end_abs_outages == sum(math.isfinite(s.end_abs_kmh) for s in listed)
    for mark in (10, 30, 60):
        at = [s.speed_error_at_kmh[mark] for s in listed if mark in s.speed_error_at_kmh]
        if at:
            assert summary.mean_speed_error_at_kmh[mark] == float(np.mean(at))
            assert summary.worst_speed_error_at_kmh[mark] == max(at)
            assert summary.speed_error_at_outages[mark] == len(at)  # the n of that mean
        else:
            assert mark not in summary.mean_speed_error_at_kmh
            assert mark not in summary.speed_error_at_outages


def test_an_index_past_the_end_and_a_slice():
    listed = [
        OutageScore(3, 5, 3.0, 2.0, 1.0, 2.0, 0.5, {10: 0.25}, None, {}),
        OutageScore(8, 9, 8.0, 1.0, NAN, NAN, NAN, {}, NAN, {30: 7.0}),
    ]
    columns = ScoreColumns.from_scores(listed)
    assert columns[-1].drift_at_m == {30: 7.0} and columns[-1].drift_m is not None
    assert columns[0].drift_m is None and columns[0].speed_error_at_kmh == {10: 0.25}
    tail = columns[1:]
    assert len(tail) == 1 and _same(tail[0], listed[1])
    with pytest.raises(IndexError):
        columns[2]


def _halves(draw_k: int, ulps: int) -> float:
    """A value ulps steps from the half (k + 0.5) / 10^4: where rounding is delicate."""
    value = (draw_k + 0.5) / 1e4
    step = math.inf if ulps > 0 else -math.inf
    for _ in range(abs(ulps)):
        value = math.nextafter(value, step)
    return value


delicate = st.builds(_halves, st.integers(-(10**7), 10**7), st.integers(-6, 6))
any_float = st.floats(allow_nan=True, allow_infinity=True)


@given(st.lists(any_float | delicate | values, max_size=40))
def test_numbers_are_pythons_own_rounding(listed):
    expected = [repr(round(v, 4)) if math.isfinite(v) else "None" for v in listed]
    assert [repr(v) for v in _numbers(np.array(listed, dtype=np.float64))] == expected


def _texts(cells) -> list[str]:
    """The kept bytes of each cell (cells flattened to rows)."""
    chars = cells.chars.reshape(-1, cells.chars.shape[-1])
    keep = cells.keep.reshape(-1, cells.keep.shape[-1])
    return [bytes(row[kept]).decode("ascii") for row, kept in zip(chars, keep, strict=True)]


one_line = json_text._one_line(None)
signed = st.floats(-1e13, 1e13, allow_nan=False) | st.sampled_from([0.0, -0.0, 1e-5, -4e-5])


@given(st.lists(any_float | delicate | values | signed, max_size=40))
def test_numbers_are_written_as_the_json_module_writes_their_rounding(listed):
    array = np.array(listed, dtype=np.float64)
    assert _texts(number_cells(array)) == [one_line(v) for v in _numbers(array)]
    square = np.resize(array, (len(listed) // 2, 2)) if len(listed) >= 2 else array[:0, None]
    by_row = _texts(number_cells(square))  # any shape: row after row
    assert by_row == [one_line(v) for v in _numbers(square)]


@given(st.lists(st.integers(-(2**62), 2**62), max_size=30))
def test_integers_are_written_as_the_json_module_writes_them(listed):
    assert _texts(integer_cells(np.array(listed, dtype=np.int64))) == [str(v) for v in listed]


@given(st.lists(scores, max_size=12))
def test_lines_are_the_json_text_of_each_record(listed):
    columns = ScoreColumns.from_scores(listed)
    assert score_lines(columns).lines == [one_line(r) for r in score_records(columns)]


def test_lines_of_scores_with_every_kind_of_gap():
    """No drift, a NaN drift, marks missing, an empty error by second, values to round."""
    listed = [
        OutageScore(0, 5, 1.00005, 4.0, NAN, -0.0, 1e-5, {}, None, {}, ()),
        OutageScore(3, 40, 17.0, 30.0, 1.25, 2.5, 0.3, {30: 0.125}, NAN, {10: 3.5}, (None, 1.0)),
        OutageScore(
            9,
            99,
            -2.5,
            1e12,
            123456.78915,
            5e-5,
            9.99995,
            {10: 1.0, 30: 2.0},
            75.8772,
            {10: 49.1735, 30: 75.8772},
            (0.3876, None, 8.32745, 2.0),
        ),
    ]
    columns = ScoreColumns.from_scores(listed)
    assert score_lines(columns).lines == [one_line(r) for r in score_records(listed)]
    assert score_lines(columns[:0]).lines == []


@given(st.lists(st.tuples(any_float | delicate | values, any_float | delicate | values)))
def test_window_pairs_are_each_bound_rounded(windows):
    written = _pairs(_numbers(np.array(windows, dtype=np.float64)))
    assert repr(written) == repr([[_number(s), _number(e)] for s, e in windows])
