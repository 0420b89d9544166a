"""METHOD.md sections 4-7 and the precise rules of section 9, on tiny hand-built epochs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gpsg_viz.calibration.bias import stationary_bias
from gpsg_viz.calibration.samples import outage_mask, shift_gps
from gpsg_viz.config import SENSOR, Outage, parse_method, parse_outage
from gpsg_viz.method.base import Event, SpeedMethod
from gpsg_viz.method.inputs import EpochInputs
from gpsg_viz.method.predict import ad_counter
from gpsg_viz.method.registry import make_method
from gpsg_viz.scoring.metrics import outage_error, outage_intervals

NAN = math.nan
# km/h gained per count per second at 1 g = 64 counts: 9.81 / 64 * 3.6 = 0.5518125
KMH_PER_COUNT_64 = 0.5518125
# with counts_per_g = 9.81 * 3.6 one count for one second adds 1 km/h: easy hand arithmetic
UNIT_CPG = 9.81 * 3.6


def make_inputs(
    accel,
    gps,
    *,
    times=None,
    outage=None,
    start: int = 0,
    bias: float = 0.0,
    cpg: float = 64.0,
) -> EpochInputs:
    accel = np.asarray(accel, dtype=float)
    n = accel.size
    time_s = np.arange(n, dtype=float) if times is None else np.asarray(times, dtype=float)
    mask = np.zeros(n, dtype=bool) if outage is None else np.asarray(outage, dtype=bool)
    return EpochInputs(time_s, accel, np.asarray(gps, dtype=float), mask, start, bias, cpg)


# --- integration (METHOD 4, 9) ---------------------------------------------------------


def test_thesis_step_81_to_82():
    # METHOD 4: a = 4 counts, b = -0.137: (4 + 0.137) * 9.81 / 64 = 40.58397 / 64
    # = 0.634124 m/s per 1 s step, i.e. 0.634124 * 3.6 = 2.282848 km/h
    inputs = make_inputs([0, 4], [0, NAN], bias=-0.137)
    step_kmh = inputs.speed_step_kmh[1]
    assert step_kmh / 3.6 == pytest.approx(0.634124, abs=1e-6)
    assert round(step_kmh / 3.6, 2) == 0.63
    assert step_kmh == pytest.approx(2.282848, abs=1e-6)
    trace = make_method(SENSOR).run(inputs)
    assert trace.speed_kmh[1] == pytest.approx(2.282848, abs=1e-6)


def test_step_formula_with_bias():
    # (a - b) * 9.81 / 64 * 3.6 with a = 10, b = 2: 8 * 0.5518125 = 4.4145 km/h
    inputs = make_inputs([0, 10, 2, -6], [0, NAN, NAN, NAN], bias=2.0)
    np.testing.assert_allclose(inputs.speed_step_kmh, [0.0, 4.4145, 0.0, -4.4145], atol=1e-12)


def test_non_uniform_dt_doubles_the_step():
    # times 0, 1, 3: dt = 1 then 2, same acceleration -> the second step is twice the first
    inputs = make_inputs([0, 4, 4], [0, NAN, NAN], times=[0, 1, 3], bias=-0.137)
    step = inputs.speed_step_kmh
    assert step[1] == pytest.approx(2.282848, abs=1e-6)
    assert step[2] == pytest.approx(2 * 2.282848, abs=1e-6)


def test_steps_up_to_start_are_zero_and_speed_starts_at_gps():
    # start s = 2: steps at k = 0, 1, 2 are 0; step 3 = 5 * 0.5518125 = 2.7590625
    inputs = make_inputs([5, 5, 5, 5], [1, 2, 7.5, NAN], start=2)
    np.testing.assert_allclose(inputs.speed_step_kmh, [0, 0, 0, 2.7590625], atol=1e-12)
    speed = make_method(parse_method("vd:9")).run(inputs).speed_kmh
    assert np.isnan(speed[:2]).all()  # before the start: recorded, not used
    assert speed[2] == 7.5  # v[s] = GPS at s
    assert speed[3] == pytest.approx(7.5 + 2.7590625, abs=1e-12)


def test_speed_starts_at_zero_without_gps_at_start():
    # v[s] = 0 when GPS is missing at s; then 2 counts: 2 * 0.5518125 = 1.103625
    inputs = make_inputs([0, 0, 2], [NAN, NAN, NAN], start=1)
    speed = make_method(SENSOR).run(inputs).speed_kmh
    assert speed[1] == 0.0
    assert speed[2] == pytest.approx(1.103625, abs=1e-12)


def test_sensor_accumulate_equals_the_stepping_loop_bit_for_bit():
    # SensorOnly sums in one accumulate; the generic loop adds step by step: same floats
    rng = np.random.default_rng(7)
    accel = rng.normal(0.0, 9.0, 500)
    accel[[40, 41, 300]] = NAN  # epochs without samples: step 0, speed held
    gps = np.where(rng.random(500) < 0.5, rng.uniform(0, 90, 500), NAN)
    inputs = make_inputs(accel, gps, times=np.cumsum(rng.uniform(0.5, 1.5, 500)), start=3)
    fast = make_method(SENSOR).run(inputs).speed_kmh
    stepped = SpeedMethod(SENSOR).run(inputs).speed_kmh
    assert np.isnan(fast[:3]).all() and np.isnan(stepped[:3]).all()
    assert np.array_equal(fast[3:], stepped[3:])
    assert fast[3] == gps[3] if np.isfinite(gps[3]) else fast[3] == 0.0


@pytest.mark.parametrize("name", [None, "vd:5", "ad", "kf", "hold"])  # None: the sensor
def test_the_first_epochs_alone_step_every_method_the_same(name):
    # a sweep steps each refit only as far as its last window: over the inputs' head
    rng = np.random.default_rng(11)
    accel = rng.normal(0.0, 6.0, 300)
    gps = np.where(rng.random(300) < 0.8, rng.uniform(0, 90, 300), NAN)
    times = np.cumsum(rng.uniform(0.8, 1.3, 300))
    inputs = make_inputs(accel, gps, times=times, outage=(times > 100) & (times < 130), start=4)
    head = inputs.head(170)
    assert head.n == 170 and head.typical_interval_s == inputs.typical_interval_s
    for whole, part in zip(inputs.lists, head.lists, strict=True):
        assert np.array_equal(part, whole[:170], equal_nan=True)
    method = make_method(SENSOR if name is None else parse_method(name))
    assert np.array_equal(
        method.run(head).speed_kmh, method.run(inputs).speed_kmh[:170], equal_nan=True
    )


# --- VD(T): strictly greater (METHOD 5, 9) ------------------------------------------------


def test_vd_difference_equal_to_threshold_does_not_correct():
    # zero steps (a = b = 0), v stays 10: |10 - 19| = 9 and |10 - 1| = 9 are not > 9;
    # |10 - 0.999| = 9.001 > 9 corrects; then 4 counts: 0.999 + 4 * 0.5518125 = 3.20625
    inputs = make_inputs([0, 0, 0, 0, 0, 4], [10, 19, 1, 0.999, NAN, NAN])
    trace = make_method(parse_method("vd:9")).run(inputs)
    assert trace.corrections == [3]
    (event,) = trace.events
    assert event.epoch == 3
    assert event.time_s == 3.0
    assert event.kind == "correction"
    assert event.rules == ("VD",)
    assert event.speed_before_kmh == 10.0
    assert event.speed_after_kmh == 0.999
    assert event.gps_kmh == 0.999
    assert event.threshold_kmh == 9.0
    assert event.difference_kmh == pytest.approx(9.001, abs=1e-12)
    np.testing.assert_allclose(trace.speed_kmh, [10, 10, 10, 0.999, 0.999, 3.20625], atol=1e-12)


@pytest.mark.parametrize(("gps_1", "corrected"), [(11.20, False), (11.22, True)])
def test_vd_threshold_after_integration(gps_1, corrected):
    # v[1] = 0 + 4 * 0.5518125 = 2.20725; |2.20725 - 11.20| = 8.99275 <= 9 (kept),
    # |2.20725 - 11.22| = 9.01275 > 9 (corrected); v[2] = v[1] + 2.20725
    inputs = make_inputs([0, 4, 4], [0, gps_1, NAN])
    trace = make_method(parse_method("vd:9")).run(inputs)
    v1 = gps_1 if corrected else 2.20725
    assert trace.corrections == ([1] if corrected else [])
    assert trace.speed_kmh[1] == pytest.approx(v1, abs=1e-12)
    assert trace.speed_kmh[2] == pytest.approx(v1 + 2.20725, abs=1e-12)


# --- AD (METHOD 6, 9) ---------------------------------------------------------------------

THESIS_AD = [13, 4, 5, 4, 3, 2, 1, -1, -2, -2]


def test_ad_counter_thesis_example():
    # |da| = 9, 1, 1, 1, 1, 1, 2, 1, 0 from k = 1: c = 0, 1, 2, 3 -> fire + reset, 1, 2,
    # 0 (|da| = 2), 1, 2; the only fire is at index 4 (the value 3, the fifth value)
    counter = ad_counter(np.array(THESIS_AD, dtype=float), start=0)
    assert np.flatnonzero(counter.fires).tolist() == [4]
    assert counter.count.tolist() == [0, 0, 1, 2, 0, 1, 2, 0, 1, 2]


def test_ad_counter_fires_every_third_steady_epoch():
    # constant accel: c = 1, 2, 3 (fire, 0), 1, 2, 3 (fire, 0), ...
    counter = ad_counter(np.zeros(10), start=0)
    assert np.flatnonzero(counter.fires).tolist() == [3, 6, 9]


def test_ad_counter_starts_at_the_start_epoch():
    # start 2: only k = 3, 4, 5 count -> the first fire is at 5, not at 3
    counter = ad_counter(np.zeros(6), start=2)
    assert np.flatnonzero(counter.fires).tolist() == [5]
    assert counter.count.tolist() == [0, 0, 0, 1, 2, 0]


def test_ad_counter_resets_on_a_larger_difference():
    # |da| = 1, 1, 1.5 (reset), 1, 1, 1 -> fires at 6 only
    counter = ad_counter(np.array([0, 1, 2, 3.5, 4.5, 5.5, 6.5]), start=0)
    assert counter.count.tolist() == [0, 1, 2, 0, 1, 2, 0]
    assert np.flatnonzero(counter.fires).tolist() == [6]


def test_ad_alone_corrects_where_vd_does_not():
    # thesis sequence, b = 0, v[0] = 0; cumulative counts at k = 4: 4+5+4+3 = 16,
    # v[4] = 16 * 0.5518125 = 8.829; |8.829 - 10| = 1.171 <= 9 so VD is quiet, AD fires
    gps = [0, NAN, NAN, NAN, 10, NAN, NAN, NAN, NAN, NAN]
    inputs = make_inputs(THESIS_AD, gps)
    ad = make_method(parse_method("ad")).run(inputs)
    (event,) = ad.events
    assert (event.epoch, event.kind, event.rules) == (4, "correction", ("AD",))
    assert event.speed_before_kmh == pytest.approx(8.829, abs=1e-12)
    assert event.speed_after_kmh == 10.0
    assert event.accel_step_counts == 1.0  # |3 - 4|
    # integration continues from 10: k = 5 adds 2 counts -> 10 + 1.103625
    assert ad.speed_kmh[5] == pytest.approx(11.103625, abs=1e-12)
    # plain VD9 on the same inputs does nothing
    assert make_method(parse_method("vd:9")).run(inputs).events == ()


def test_vd_and_ad_firing_together_make_one_event():
    # same as above with gps 20: |8.829 - 20| = 11.171 > 9 and AD fires -> one event
    gps = [0, NAN, NAN, NAN, 20, NAN, NAN, NAN, NAN, NAN]
    trace = make_method(parse_method("ad")).run(make_inputs(THESIS_AD, gps))
    (event,) = trace.events
    assert event.epoch == 4
    assert event.rules == ("VD", "AD")
    assert event.threshold_kmh == 9.0
    assert event.difference_kmh == pytest.approx(8.829 - 20, abs=1e-12)
    assert trace.corrections == [4]


def test_ad_method_vd_alone_names_only_vd():
    # k = 7 (accel -1 after 1): |da| = 2 so AD is quiet; v[7] = (4+5+4+3+2+1-1) counts
    # = 18 * 0.5518125 = 9.932625; gps 30: |9.932625 - 30| > 9 -> VD alone
    gps = [0, NAN, NAN, NAN, NAN, NAN, NAN, 30, NAN, NAN]
    trace = make_method(parse_method("ad")).run(make_inputs(THESIS_AD, gps))
    (event,) = trace.events
    assert (event.epoch, event.rules) == (7, ("VD",))
    assert event.speed_before_kmh == pytest.approx(9.932625, abs=1e-12)


def test_ad_counter_runs_through_an_outage():
    # constant accel, so the counter fires at 3, 6, 9; epochs 2-5 are an outage.
    # At 3 AD fires with no GPS seen -> no correction; at 6 (after the outage) it fires
    # again only because the counter kept counting through the outage.
    n = 10
    outage = [False, False, True, True, True, True, False, False, False, False]
    inputs = make_inputs(np.zeros(n), np.full(n, 0.0), outage=outage)
    method = make_method(parse_method("ad"))
    assert np.flatnonzero(method.ad_fires(inputs)).tolist() == [3, 6, 9]
    trace = method.run(inputs)
    assert trace.corrections == [6, 9]
    assert all(e.rules == ("AD",) for e in trace.events)


# --- outage masking and metrics (METHOD 7, 9) ----------------------------------------------


def _outage_case(gps):
    # unit steps of 1 km/h (cpg = 9.81 * 3.6, a = 1 count), outage at epochs 3-5
    return make_inputs(
        [0, 1, 1, 1, 1, 1], gps, outage=[False, False, False, True, True, True], cpg=UNIT_CPG
    )


def test_no_method_sees_gps_inside_an_outage():
    # VD(0.5): k=1: v=1, gps 1 ok; k=2: v=2 vs 1 -> corrected to 1; k=3,4,5 (outage):
    # 2, 3, 4 although the withheld GPS 5 is > 0.5 away
    inputs = _outage_case([0, 1, 1, 5, 5, 5])
    assert np.isnan(inputs.gps_seen_kmh[3:]).all()
    assert inputs.gps_seen_kmh[:3].tolist() == [0, 1, 1]
    trace = make_method(parse_method("vd:0.5")).run(inputs)
    assert trace.corrections == [2]
    np.testing.assert_allclose(trace.speed_kmh, [0, 1, 1, 2, 3, 4], atol=1e-9)
    # without the outage VD(0.5) corrects at every one of those epochs
    open_sky = make_inputs([0, 1, 1, 1, 1, 1], [0, 1, 1, 5, 5, 5], cpg=UNIT_CPG)
    assert make_method(parse_method("vd:0.5")).run(open_sky).corrections == [2, 3, 4, 5]


def test_outage_error_scores_against_the_withheld_gps():
    # errors over the outage: 2-5, 3-5, 4-5 = -3, -2, -1
    # RMSE = sqrt((9 + 4 + 1) / 3) = sqrt(14/3) = 2.160247; max 3; end |-1| = 1
    inputs = _outage_case([0, 1, 1, 5, 5, 5])
    speed = make_method(parse_method("vd:0.5")).run(inputs).speed_kmh
    err = outage_error(speed, inputs.gps_kmh, inputs.outage)
    assert err is not None
    assert err.rmse_kmh == pytest.approx(math.sqrt(14 / 3), abs=1e-9)
    assert err.max_abs_kmh == pytest.approx(3.0, abs=1e-9)
    assert err.end_abs_kmh == pytest.approx(1.0, abs=1e-9)
    assert err.epochs == 3


def test_outage_error_skips_epochs_without_gps():
    # gps missing at 4: errors -3 and -1 -> RMSE sqrt(10/2) = sqrt(5); max 3; end 1
    inputs = _outage_case([0, 1, 1, 5, NAN, 5])
    speed = make_method(parse_method("vd:0.5")).run(inputs).speed_kmh
    err = outage_error(speed, inputs.gps_kmh, inputs.outage)
    assert err.rmse_kmh == pytest.approx(math.sqrt(5), abs=1e-9)
    assert err.max_abs_kmh == pytest.approx(3.0, abs=1e-9)
    assert err.end_abs_kmh == pytest.approx(1.0, abs=1e-9)
    assert err.epochs == 2


def test_outage_error_none_without_outage():
    assert outage_error(np.ones(3), np.ones(3), np.zeros(3, dtype=bool)) is None


def test_outage_intervals():
    mask = np.array([False, True, True, False, True, False, True])
    assert outage_intervals(mask) == [(1, 2), (4, 4), (6, 6)]
    assert outage_intervals(np.zeros(4, dtype=bool)) == []
    assert outage_intervals(np.ones(3, dtype=bool)) == [(0, 2)]


def test_outage_mask_inclusive_and_open_ended():
    time_s = np.arange(11, dtype=float)
    mask = outage_mask(time_s, (Outage(3, 5), Outage(8)))
    assert np.flatnonzero(mask).tolist() == [3, 4, 5, 8, 9, 10]
    assert not outage_mask(time_s, ()).any()


# --- GPS lag (METHOD 3, 9) -----------------------------------------------------------------


def test_shift_gps_lag_zero_is_identity():
    time_s = np.arange(4, dtype=float)
    speed = np.array([1.0, NAN, 3.0, 4.0])
    shifted = shift_gps(time_s, speed, 0)
    np.testing.assert_array_equal(shifted, speed)
    shifted[0] = 99  # a copy, not the caller's array
    assert speed[0] == 1.0


def test_shift_gps_two_epochs():
    # gps used at t_k is the one reported at t_k + 2; the last two have none
    time_s = np.arange(5, dtype=float)
    shifted = shift_gps(time_s, np.array([10.0, 20, 30, 40, 50]), 2.0)
    np.testing.assert_array_equal(shifted, [30, 40, 50, NAN, NAN])


def test_shift_gps_half_epoch_interpolates():
    # t_k + 0.5 lies midway: (10 + 20) / 2 = 15, (20 + 30) / 2 = 25, past the end -> NaN
    time_s = np.arange(3, dtype=float)
    shifted = shift_gps(time_s, np.array([10.0, 20, 30]), 0.5)
    np.testing.assert_allclose(shifted, [15, 25, NAN])


def test_shift_gps_missing_neighbour_is_missing():
    time_s = np.arange(4, dtype=float)
    shifted = shift_gps(time_s, np.array([10.0, NAN, 30, 40]), 0.5)
    np.testing.assert_allclose(shifted, [NAN, NAN, 35, NAN])


def test_shift_gps_fix_at_shifted_time_is_used_despite_float_round_off():
    # 10 Hz fixes: t_2 + 0.1 = 0.30000000000000004, the fix at t_3 = 0.3 reported 4;
    # METHOD 9: the GPS speed used at t_2 is the one reported at t_2 + L, i.e. 4
    time_s = np.array([0.0, 0.1, 0.2, 0.3, 0.4])
    shifted = shift_gps(time_s, np.array([1.0, 2, 3, 4, NAN]), 0.1)
    np.testing.assert_allclose(shifted[:4], [2, 3, 4, NAN])


def test_shift_gps_shifts_the_columns_of_a_track_as_each_alone():
    time_s = np.array([0.0, 0.95, 2.0, 2.95, 4.1, 5.0])
    columns = np.array(
        [[1.0, 10, 0.5], [2, NAN, 0.25], [4, 30, 1], [7, 40, NAN], [8, 50, 2], [9, 60, 3]]
    )
    for lag_s in (0.0, 0.4, 1.05, -0.7):
        together = shift_gps(time_s, columns, lag_s)
        for k in range(columns.shape[1]):
            np.testing.assert_array_equal(together[:, k], shift_gps(time_s, columns[:, k], lag_s))
        for stop in (0, 2, 6):  # the first epochs alone: the same values
            np.testing.assert_array_equal(shift_gps(time_s, columns, lag_s, stop), together[:stop])


# --- static bias (METHOD 2, 9) -------------------------------------------------------------


def test_stationary_bias_mean_of_the_leading_window():
    # start 1 (epoch 0 = 50 is not used); window 1, 2, 0, 2 (mean 1.25); 10 leaves
    # 1.25 +- 3 -> stop; later values do not matter
    accel = np.array([50, 1, 2, 0, 2, 10, 1, 1])
    gps = np.array([0, 0, 0, 0.5, 0.4, 0, 0, 0])
    bias = stationary_bias(accel, gps, start=1)
    assert bias.counts == pytest.approx(1.25)
    assert (bias.first_epoch, bias.last_epoch, bias.warning) == (1, 4, None)


def test_stationary_bias_stops_when_gps_moves():
    # gps 0.6 > 0.5 at epoch 3 -> window 0..2, mean (1 + 2 + 3) / 3 = 2
    bias = stationary_bias(np.array([1.0, 2, 3, 2, 2]), np.array([0, 0, 0, 0.6, 0]), start=0)
    assert bias.counts == pytest.approx(2.0)
    assert bias.last_epoch == 2


@pytest.mark.parametrize(("fourth", "included"), [(4.0, True), (4.2, False)])
def test_stationary_bias_steadiness_boundary(fourth, included):
    # running mean of 1, 2, 0 is 1: |4 - 1| = 3 stays (not > 3), |4.2 - 1| = 3.2 leaves
    accel = np.array([1.0, 2, 0, fourth, 1])
    bias = stationary_bias(accel, np.zeros(5), start=0)
    if included:
        # window 1, 2, 0, 4 -> mean 1.75; then |1 - 1.75| <= 3 keeps 1 -> 8 / 5 = 1.6
        assert bias.counts == pytest.approx(1.6)
        assert bias.last_epoch == 4
    else:
        assert bias.counts == pytest.approx(1.0)
        assert bias.last_epoch == 2


def test_stationary_bias_short_window_falls_back_to_zero():
    # only 2 standing epochs before GPS moves -> bias 0, a warning, empty window
    bias = stationary_bias(np.array([5.0, 5, 5, 5]), np.array([0, 0, 3, 3]), start=0)
    assert bias.counts == 0.0
    assert bias.warning
    assert bias.last_epoch < bias.first_epoch


# --- configuration parsing -----------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "name", "kind", "threshold"),
    [
        ("vd:9", "vd9", "vd", 9.0),
        ("vd:2.5", "vd2_5", "vd", 2.5),
        ("VD:1", "vd1", "vd", 1.0),
        ("ad", "ad", "ad", 9.0),
        ("ad:5", "ad5", "ad", 5.0),
    ],
)
def test_parse_method(text, name, kind, threshold):
    spec = parse_method(text)
    assert (spec.name, spec.kind, spec.params.threshold_kmh) == (name, kind, threshold)


@pytest.mark.parametrize("text", ["vd", "vd:-1", "vd:0", "xx", "", "vd:9:1", "vd:abc", "ad:"])
def test_parse_method_rejects(text):
    with pytest.raises(ValueError):
        parse_method(text)


def test_parse_outage():
    assert parse_outage("74") == Outage(74.0, None)
    assert parse_outage("74:104") == Outage(74.0, 104.0)
    assert parse_outage("74:") == Outage(74.0, None)
    assert parse_outage("74:104").covers(104.0)
    assert not parse_outage("74:104").covers(104.5)
    assert parse_outage("74").covers(1e6)


@pytest.mark.parametrize("text", ["", "abc", "74:x", "-1", "74:74", "74:70", ":5"])
def test_parse_outage_rejects(text):
    with pytest.raises(ValueError):
        parse_outage(text)


def test_parse_outage_rejects_nan():
    with pytest.raises(ValueError):
        parse_outage("nan")


@pytest.mark.parametrize(
    ("event", "text"),
    [
        (
            Event(7, 7.0, "correction", ("VD",), 23.456, 20.0, gps_kmh=20.0, threshold_kmh=1.0),
            "|v-gps| 3.46 > 1 km/h: v 23.46 -> gps 20.00 km/h (VD reset; epoch 7, t=7.0 s)",
        ),
        (
            Event(8, 8.25, "correction", ("AD",), 20.1, 20.0, gps_kmh=20.0, accel_step_counts=0.5),
            "|da| 0.50 counts, steady run complete: v 20.10 -> gps 20.00 km/h "
            "(AD reset; epoch 8, t=8.2 s)",
        ),
        (
            Event(9, 9.0, "correction", ("VD", "AD"), 15.0, 20.0, 20.0, 2.5, 0.25),
            "|v-gps| 5.00 > 2.5 km/h, |da| 0.25 counts, steady run complete: "
            "v 15.00 -> gps 20.00 km/h (VD+AD reset; epoch 9, t=9.0 s)",
        ),
        (
            Event(10, 10.0, "gated", ("KF",), 30.0, 30.0, gps_kmh=50.0, threshold_kmh=12.345),
            "|gps-v| 20.00 > 12.35 km/h: GPS 50.00 rejected, v stays 30.00 km/h "
            "(KF gate; epoch 10, t=10.0 s)",
        ),
        (
            Event(11, 11.0, "gate_override", ("KF",), 30.0, 50.0, gps_kmh=50.0),
            "v := gps 50.00 km/h (KF gate override after repeated rejections; epoch 11, t=11.0 s)",
        ),
        (
            Event(
                80,
                80.0,
                "prediction",
                ("LS", "AD"),
                40.0,
                37.5,
                reference_epoch=60,
                reference_distance_counts=1.234,
                offset_kmh=2.5,
            ),
            "window distance 1.23 counts, offset +2.50 km/h, virtual SOG 37.50 km/h "
            "= 40.00 - (+2.50) (LS+AD predicted point, reference epoch 60; epoch 80, t=80.0 s)",
        ),
    ],
    ids=["vd", "ad", "vd+ad", "gated", "gate-override", "prediction"],
)
def test_each_kind_of_event_describes_its_numbers(event, text):
    assert event.describe() == text
