"""METHOD.md section 7: least-squares turn points, reference epochs and virtual SOG."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gpsg_viz.config import PredictorParams, parse_method
from gpsg_viz.method.inputs import EpochInputs
from gpsg_viz.method.predict import (
    GrowingTurns,
    Reference,
    ls_turn_epochs,
    ls_turns,
    nearest_reference,
    plan_predictions,
    virtual_sog,
)
from gpsg_viz.method.registry import make_method

NAN = math.nan
UNIT_CPG = 9.81 * 3.6  # one count for one second adds 1 km/h

# --- virtual SOG (METHOD 7b table) -----------------------------------------------------------

# (p, r, v_mode[p], v_mode[r], v_gps[r], virtual SOG) and the arithmetic of each row
THESIS_ROWS = [
    (82, 19, 2.77, -8.03, 0.0, 10.80),  # 2.77 - (-8.03 - 0) = 10.80
    (87, 24, 23.63, 5.72, 3.8, 21.71),  # 23.63 - (5.72 - 3.8) = 23.63 - 1.92 = 21.71
    (112, 57, 34.73, 46.82, 45.6, 33.51),  # 34.73 - 1.22 = 33.51
    (117, 63, 18.44, 21.07, 15.1, 12.47),  # 18.44 - 5.97 = 12.47
    (92, 33, 31.93, 39.11, 42.0, 34.82),  # 31.93 - (-2.89) = 34.82
    (97, 39, 37.53, 41.67, 45.5, 41.36),  # 37.53 - (-3.83) = 41.36
    (100, 47, 41.42, 41.68, 45.8, 45.54),  # 41.42 - (-4.12) = 45.54
    (106, 52, 45.21, 46.52, 45.3, 43.99),  # 45.21 - 1.22 = 43.99
    (109, 55, 44.80, 46.32, 45.2, 43.68),  # 44.80 - 1.12 = 43.68
]


@pytest.mark.parametrize(("p", "r", "at_p", "at_r", "gps_r", "expected"), THESIS_ROWS)
def test_virtual_sog_thesis_table(p, r, at_p, at_r, gps_r, expected):
    assert virtual_sog(at_p, at_r, gps_r) == pytest.approx(expected, abs=0.01)


# --- nearest reference (METHOD 7b, thesis tables' windows) ---------------------------------


def _thesis_accel(n: int = 100) -> np.ndarray:
    """Cruise (0) everywhere, the thesis's windows at 81-83, 18-20, 86-88, 23-25, and decoys."""
    a = np.zeros(n)
    a[81:84] = (-8, 4, 9)  # point 82
    a[18:21] = (-9, 2, 10)  # its reference 19
    a[86:89] = (20, 17, 14)  # point 87
    a[23:26] = (21, 17, 16)  # its reference 24
    a[60:63] = (-8, -9, -8)  # decoy: braking
    a[40:43] = (15, 15, 15)  # decoy: steady acceleration
    return a


def test_nearest_reference_reproduces_the_thesis_choices():
    a = _thesis_accel()
    candidates = np.arange(1, 74)  # epochs before the thesis's outage at 74
    # 82: (-8, 4, 9) vs 19's (-9, 2, 10): sqrt(1 + 4 + 1) = sqrt(6); cruise gives
    # sqrt(64 + 16 + 81) = sqrt(161); braking 62 (-9, -8, 0): sqrt(1 + 144 + 81)
    ref, dist = nearest_reference(a, 82, candidates, half_window=1)
    assert ref == 19
    assert dist == pytest.approx(math.sqrt(6))
    # 87: (20, 17, 14) vs 24's (21, 17, 16): sqrt(1 + 0 + 4) = sqrt(5); the steady
    # acceleration decoy 41 (15, 15, 15): sqrt(25 + 4 + 1) = sqrt(30)
    ref, dist = nearest_reference(a, 87, candidates, half_window=1)
    assert ref == 24
    assert dist == pytest.approx(math.sqrt(5))


def test_nearest_reference_ties_go_to_the_latest():
    a = _thesis_accel()
    a[30:33] = (21, 17, 16)  # the same window as 24, later, centred on 31
    candidates = np.arange(1, 74)
    assert nearest_reference(a, 87, candidates, 1)[0] == 31
    assert nearest_reference(a, 87, candidates[::-1].copy(), 1)[0] == 31  # order-free
    assert nearest_reference(a, 87, candidates[candidates != 31], 1)[0] == 24


def test_nearest_reference_without_candidates():
    assert nearest_reference(_thesis_accel(), 82, np.array([], dtype=np.int64), 1) is None


# --- plan_predictions (METHOD 7, 9) ----------------------------------------------------------

N_PLAN, START, OUTAGE_FROM = 30, 3, 20


def _plan_case():
    a = np.zeros(N_PLAN)
    a[24:27] = (5, 6, 7)  # LS point 25
    a[1:4] = (5, 6, 7)  # identical window at 2: before the start, not used
    a[9:12] = (5, 6, 7)  # identical window at 10: no GPS there
    a[27:30] = (5, 6, 7)  # identical window at 28: after the point, inside the outage
    a[13:16] = (5, 6, 8)  # nearly the same at 14, GPS seen: distance 1
    a[21:24] = (-3, -3, -3)  # AD point 22
    a[16:19] = (-3, -3, -3)  # identical window at 17, GPS seen, AD did not fire there
    outage = np.arange(N_PLAN) >= OUTAGE_FROM
    gps = np.full(N_PLAN, 20.0)
    gps[10] = NAN
    gps_seen = np.where(outage, NAN, gps)
    return a, gps_seen, outage


def test_plan_only_points_inside_outages_with_seen_references():
    a, gps_seen, outage = _plan_case()
    plan = plan_predictions(a, gps_seen, outage, START, (12, 25), None, PredictorParams())
    assert set(plan) == {25}  # 12 is before the outage: GPS still corrects there
    ref = plan[25]
    assert (ref.point, ref.reference, ref.origins) == (25, 14, ("ls",))
    assert ref.distance_counts == pytest.approx(1.0)  # (5,6,7) vs (5,6,8)


def test_plan_ad_only_point_takes_an_ad_reference():
    a, gps_seen, outage = _plan_case()
    fires = np.zeros(N_PLAN, dtype=bool)
    fires[[7, 22]] = True  # 7 before the outage, 22 inside it
    plan = plan_predictions(a, gps_seen, outage, START, (), fires, PredictorParams())
    assert set(plan) == {22}
    # 17 matches exactly but AD did not fire there; 7 is cruise: sqrt(3 * 9) = sqrt(27)
    assert (plan[22].reference, plan[22].origins) == (7, ("ad",))
    assert plan[22].distance_counts == pytest.approx(math.sqrt(27))


def test_plan_point_from_both_rules_uses_every_reference():
    a, gps_seen, outage = _plan_case()
    fires = np.zeros(N_PLAN, dtype=bool)
    fires[[7, 22]] = True
    plan = plan_predictions(a, gps_seen, outage, START, (22,), fires, PredictorParams())
    assert (plan[22].reference, plan[22].origins) == (17, ("ls", "ad"))
    assert plan[22].distance_counts == 0.0


def test_plan_ad_point_falls_back_when_ad_never_fired_with_gps():
    a, gps_seen, outage = _plan_case()
    fires = np.zeros(N_PLAN, dtype=bool)
    fires[22] = True  # only inside the outage
    plan = plan_predictions(a, gps_seen, outage, START, (), fires, PredictorParams())
    assert (plan[22].reference, plan[22].origins) == (17, ("ad",))


# --- least-squares turns (METHOD 7a) ---------------------------------------------------------


def _piecewise_speed() -> np.ndarray:
    # 0 for k = 0..9; +5 km/h per epoch for k = 10..19 (5..50); flat 50 for k = 20..34;
    # -6 per epoch for k = 35..42 (44..2). Bends between 9|10, 19|20, 34|35.
    return np.concatenate(
        [np.zeros(10), 5.0 * np.arange(1, 11), np.full(15, 50.0), 50 - 6.0 * np.arange(1, 9)]
    )


BENDS = (9, 19, 34)  # last epoch of each linear piece


def test_ls_turns_on_piecewise_linear_speed():
    v = _piecewise_speed()
    t = np.arange(v.size, dtype=float)
    trace = ls_turns(t, v, 0, PredictorParams())
    # the first point of each new piece leaves the line by 5, -5, -6 km/h (>= 3)
    assert trace.turns == (10, 20, 35)
    # slopes inside the pieces are the pieces' slopes (a line fits a line exactly)
    assert trace.slope_kmh_s[5] == pytest.approx(0.0, abs=1e-12)
    assert trace.slope_kmh_s[15] == pytest.approx(5.0)
    assert trace.slope_kmh_s[30] == pytest.approx(0.0, abs=1e-9)
    assert trace.slope_kmh_s[40] == pytest.approx(-6.0)
    # departures: r_20 = 50 - (line of 10..19 at t=20 = 55) = -5; r_35 = 44 - 50 = -6;
    # r_10 = 5 - 0 = 5; inside a piece 0
    assert trace.departure_kmh[10] == pytest.approx(5.0)
    assert trace.departure_kmh[20] == pytest.approx(-5.0)
    assert trace.departure_kmh[35] == pytest.approx(-6.0)
    assert trace.departure_kmh[15] == pytest.approx(0.0, abs=1e-9)
    assert np.isnan(trace.departure_kmh[0])  # empty set before 0
    assert np.isnan(trace.departure_kmh[1])  # one point before 1: no line yet


def test_ls_slope_and_difference_by_hand():
    v = _piecewise_speed()
    trace = ls_turns(np.arange(v.size, dtype=float), v, 0, PredictorParams())
    # set 0..10 with y = 0 except y_10 = 5: x mean 5, Sxx = sum (x-5)^2 = 110,
    # Sxy = (10-5) * 5 = 25 -> m_10 = 25/110; m_9 = 0 -> d_10 = 25/110 = 0.22727
    assert trace.slope_kmh_s[10] == pytest.approx(25 / 110)
    assert trace.slope_diff_kmh_s[10] == pytest.approx(25 / 110)
    # the docstring's identity r = d n Sxx / ((n-1)(t_k - mean t_(k-1))):
    # 25/110 * 11 * 110 / (10 * (10 - 4.5)) = 275 / 55 = 5 = r_10
    d_10 = trace.slope_diff_kmh_s[10]
    assert trace.departure_kmh[10] == pytest.approx(d_10 * 11 * 110 / (10 * 5.5))
    # after the restart at 10 the set {10, 11} has a slope but no difference yet
    assert trace.slope_kmh_s[11] == pytest.approx(5.0)
    assert np.isnan(trace.slope_diff_kmh_s[11])
    assert trace.slope_diff_kmh_s[12] == pytest.approx(0.0, abs=1e-9)
    assert np.isnan(trace.slope_kmh_s[0])  # one point: no line


def test_ls_set_restarts_at_each_turn():
    v = _piecewise_speed()
    trace = ls_turns(np.arange(v.size, dtype=float), v, 0, PredictorParams())
    ss = trace.set_start
    assert ss[5] == 0
    assert ss[10] == 0  # the turn epoch itself is scored against the old set
    assert ss[11] == 10 and ss[19] == 10
    assert ss[21] == 20 and ss[34] == 20
    assert ss[36] == 35 and ss[42] == 35


@pytest.mark.parametrize("seed", range(5))
def test_ls_turns_with_noise_stay_near_the_bends(seed):
    # noise sigma 0.3 km/h: departures inside a piece stay well under 3 km/h, at a bend
    # they are 5-6 km/h; so exactly one turn per bend, 1-2 epochs after it
    rng = np.random.default_rng(seed)
    v = _piecewise_speed() + rng.normal(0.0, 0.3, 43)
    trace = ls_turns(np.arange(43, dtype=float), v, 0, PredictorParams())
    assert len(trace.turns) == 3
    for turn, bend in zip(trace.turns, BENDS, strict=True):
        assert 1 <= turn - bend <= 2


def test_ls_turns_start_and_missing_points():
    # start at 5: epochs before it get no set; a NaN speed is skipped, not a turn
    v = _piecewise_speed()
    v[15] = NAN
    trace = ls_turns(np.arange(v.size, dtype=float), v, 5, PredictorParams())
    assert (trace.set_start[:5] == -1).all()
    assert trace.set_start[5] == 5
    assert trace.turns == (10, 20, 35)
    assert np.isnan(trace.slope_kmh_s[15])
    assert trace.departure_kmh[16] == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("seed", range(4))
def test_the_turns_alone_are_those_of_the_trace(seed):
    rng = np.random.default_rng(seed)
    v = np.cumsum(rng.normal(0.0, 2.0, 400))
    v[rng.integers(0, 400, 12)] = NAN
    time_s = np.cumsum(rng.uniform(0.5, 1.5, 400))
    for stop in (None, 0, 37, 250, 400):
        expected = ls_turns(time_s, v, 3, PredictorParams(), stop).turns
        assert ls_turn_epochs(time_s, v, 3, PredictorParams(), stop) == expected
        if stop:  # the trace stops there too: its turns are the whole run's before it
            assert expected == tuple(
                t for t in ls_turns(time_s, v, 3, PredictorParams()).turns if t < stop
            )


def test_turns_found_on_from_a_stop_are_those_found_at_once():
    # a sweep's refits: the same speeds (or not) each a little further than the one before
    rng = np.random.default_rng(11)
    v = np.cumsum(rng.normal(0.0, 2.0, 600))
    v[rng.integers(0, 600, 15)] = NAN
    time_s = np.cumsum(rng.uniform(0.5, 1.5, 600))
    other = v.copy()
    other[100] += 50.0  # a refit that integrates differently before the last stop
    growing, params = GrowingTurns(), PredictorParams()
    for speed, stop in [(v, 50), (v, 50), (v, 180), (v, 420), (other, 500), (v, 600), (v, 90)]:
        expected = ls_turn_epochs(time_s, speed, 3, params, stop)
        assert growing.turns(time_s, speed, 3, params, stop) == expected, stop
    assert ls_turn_epochs(time_s, other, 3, params, 500) != ls_turn_epochs(
        time_s, v, 3, params, 500
    )
    assert growing.turns(time_s, v, 4, params, 600) == ls_turn_epochs(time_s, v, 4, params, 600)


# --- a full VD9 run with a plan (METHOD 7b, 9) -----------------------------------------------


def test_vd9_run_applies_virtual_sog_at_the_planned_point():
    # 1 km/h steps (a = 1 count, cpg = 9.81*3.6); v[0] = 0; outage from epoch 5.
    # k=1: 1, k=2: 2 (gps 1, 2: no correction); k=3: 3 vs gps 15 -> |3-15| = 12 > 9 ->
    # corrected to 15 (pre-correction speed at r=3 is 3); k=4: 16 (gps 16);
    # k=5,6,7 (outage): 17, 18, 19; p=7: virtual = 19 - (3 - 15) = 31; k=8: 32, k=9: 33
    n = 10
    outage = np.arange(n) >= 5
    gps = np.array([0, 1, 2, 15, 16, 40, 40, 40, 40, 40], dtype=float)
    inputs = EpochInputs(np.arange(n, dtype=float), np.ones(n), gps, outage, 0, 0.0, UNIT_CPG)
    plan = {7: Reference(7, 3, ("ls",), 0.5)}
    method = make_method(parse_method("vd:9"))
    trace = method.run(inputs, plan)
    assert trace.corrections == [3]
    assert trace.predicted == [7]
    event = trace.events[-1]
    assert event.kind == "prediction"
    assert event.rules == ("LS",)
    assert event.reference_epoch == 3
    assert event.reference_distance_counts == 0.5
    assert event.offset_kmh == pytest.approx(3 - 15)
    assert event.speed_before_kmh == pytest.approx(19.0)
    assert event.speed_after_kmh == pytest.approx(31.0)
    np.testing.assert_allclose(trace.speed_kmh, [0, 1, 2, 15, 16, 17, 18, 31, 32, 33], atol=1e-9)
    # without the plan the outage is bare integration: 17, 18, 19, 20, 21
    bare = method.run(inputs)
    assert bare.predicted == []
    np.testing.assert_allclose(bare.speed_kmh[5:], [17, 18, 19, 20, 21], atol=1e-9)
