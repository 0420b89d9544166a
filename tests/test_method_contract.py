"""Every registered method keeps the estimator contract, as scikit-learn's check_estimator.

Deterministic; the method and a run part-way through pickle; a run snapshotted at
any epoch and resumed equals the uninterrupted run; nothing a method computes
reads the GPS inside an outage; nothing at an epoch depends on what comes after
it (but for the reference rule's window); every event is of a kind the method
declares, drawn where it says.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import pickle

import numpy as np
import pytest

from gpsg_viz.calibration.products import BAROMETER, STANDSTILL, Barometer, Standstill
from gpsg_viz.config import PredictorParams
from gpsg_viz.method.base import EVENT_KINDS, PlanContext, SpeedMethod, Trace
from gpsg_viz.method.inputs import EpochInputs
from gpsg_viz.method.predict import ls_turns
from gpsg_viz.method.registry import METHODS, SENSOR, make_method, parse_method

# every registered method at its example, and variants that take other code paths
SPECS = [cls.parse(cls.example) for cls in METHODS.values()] + [
    parse_method(text)
    for text in (
        "vd:5",
        "ad:4",
        "kf:gate_sigma=2",
        "kf:zero_speed_updates=false,barometer_grade=off",
        "kf:baro_delay_s=2",  # settled two epochs behind, carried on to the present
    )
]
N_EPOCHS = 160
OUTAGE = slice(90, 130)


def test_every_registered_method_is_checked_here():
    assert {spec.kind for spec in SPECS} == set(METHODS) and SENSOR in SPECS


def drive(seed: int) -> EpochInputs:
    """A random drive: accelerations in counts, GPS with gaps and glitches, one outage."""
    rng = np.random.default_rng(seed)
    # phases of steady acceleration (so the AD rule's counter is often mid-run) and noise
    levels = rng.normal(0.0, 5.0, N_EPOCHS)[np.cumsum(rng.random(N_EPOCHS) < 0.15)]
    accel = levels + rng.normal(0.0, 0.4, N_EPOCHS)
    accel[rng.integers(0, N_EPOCHS, 5)] = np.nan  # epochs without a sample
    speed_kmh = np.abs(np.cumsum(np.nan_to_num(accel) * 0.55))  # 1 count = 0.55 km/h/s
    gps = speed_kmh + rng.normal(0, 1, N_EPOCHS)
    gps[rng.integers(0, N_EPOCHS, 8)] = np.nan  # fixes without a speed
    gps[rng.integers(0, N_EPOCHS, 3)] += 60.0  # glitches the filter's gate sees
    time_s = np.cumsum(rng.uniform(0.9, 1.1, N_EPOCHS))
    outage = np.zeros(N_EPOCHS, dtype=bool)
    outage[OUTAGE] = True
    standstill = np.repeat(rng.random(N_EPOCHS // 8) < 0.3, 8)  # stops of 8 epochs
    start = int(rng.integers(0, 10))
    baro_height_m = np.cumsum(rng.normal(0.0, 0.3, N_EPOCHS))  # hills, for the filter's grade
    own = {STANDSTILL: Standstill(standstill), BAROMETER: Barometer(baro_height_m)}
    return EpochInputs(time_s, accel, gps, outage, start, 0.3, 64.0, 0.4, own=own)


PREDICTOR = PredictorParams(min_departure_kmh=1.0)  # turns on most drives: many predictions


def plan_of(method: SpeedMethod, inputs: EpochInputs):
    sensor = make_method(SENSOR).run(inputs).speed_kmh
    ls = ls_turns(inputs.time_s, sensor, inputs.start, PREDICTOR)
    return method.plan(PlanContext(inputs, ls.turns, PREDICTOR))


def same_events(a, b) -> bool:
    """Events equal field by field, NaN equal to NaN (a float's repr is exact)."""
    return repr(tuple(a)) == repr(tuple(b))


def assert_same(a: Trace, b: Trace) -> None:
    np.testing.assert_array_equal(a.speed_kmh, b.speed_kmh)
    assert same_events(a.events, b.events)
    assert a.extras.keys() == b.extras.keys()
    for key in a.extras:
        np.testing.assert_array_equal(a.extras[key], b.extras[key])


@pytest.fixture(params=SPECS, ids=[spec.name for spec in SPECS])
def method(request) -> SpeedMethod:
    return make_method(request.param)


@pytest.mark.parametrize("seed", range(4))
def test_deterministic(method, seed):
    inputs = drive(seed)
    plan = plan_of(method, inputs)
    assert_same(method.run(inputs, plan), make_method(method.spec).run(drive(seed), plan))


def test_method_and_spec_pickle(method):
    copied = pickle.loads(pickle.dumps(method))
    assert copied.spec == method.spec and copied.name == method.name
    inputs = drive(0)
    assert_same(
        copied.run(inputs, plan_of(method, inputs)), method.run(inputs, plan_of(method, inputs))
    )


@pytest.mark.parametrize("seed", range(4))
def test_snapshot_then_resume_equals_an_uninterrupted_run(method, seed):
    inputs = drive(seed)
    plan = plan_of(method, inputs)
    whole = method.run(inputs, plan)
    rng = np.random.default_rng(100 + seed)
    for cut in [*sorted(rng.integers(inputs.start, N_EPOCHS, 3)), int(OUTAGE.start)]:
        run = method.start(inputs)
        method.advance(run, inputs, plan, int(cut) + 1)
        snapshot = pickle.loads(pickle.dumps(run))  # a run in another process
        twin = copy.deepcopy(run)
        method.advance(run, inputs, plan, N_EPOCHS)  # the original carries on unharmed...
        assert_same(method.trace(run), whole)
        for resumed in (snapshot, twin):  # ...and so does each copy, on its own
            method.advance(resumed, inputs, plan, N_EPOCHS)
            assert_same(method.trace(resumed), whole)


@pytest.mark.parametrize("seed", range(4))
def test_reads_no_gps_inside_an_outage(method, seed):
    inputs = drive(seed)
    changed_gps = inputs.gps_kmh.copy()
    changed_gps[OUTAGE] = np.random.default_rng(seed).uniform(0, 200, OUTAGE.stop - OUTAGE.start)
    changed = dataclasses.replace(inputs, gps_kmh=changed_gps)
    assert_same(
        method.run(inputs, plan_of(method, inputs)), method.run(changed, plan_of(method, changed))
    )


@pytest.mark.parametrize("seed", range(4))
def test_nothing_at_an_epoch_depends_on_what_follows_its_window(method, seed):
    """Epoch k sees inputs up to k + w only, w = the reference rule's half window: the
    thesis compares the accelerations a[p-w..p+w] around a predicted point p."""
    inputs = drive(seed)
    cut = 100  # inside the outage: the plan too may use only what came before
    lookahead = PREDICTOR.ref_half_window
    rng = np.random.default_rng(seed)
    later = slice(cut + 1 + lookahead, None)
    size = N_EPOCHS - cut - 1 - lookahead
    accel, gps = inputs.accel_counts.copy(), inputs.gps_kmh.copy()
    accel[later] = rng.normal(0, 10, size)
    gps[later] = rng.uniform(0, 150, size)
    changed = dataclasses.replace(inputs, accel_counts=accel, gps_kmh=gps)
    a = method.run(inputs, plan_of(method, inputs))
    b = method.run(changed, plan_of(method, changed))
    np.testing.assert_array_equal(a.speed_kmh[: cut + 1], b.speed_kmh[: cut + 1])
    assert same_events(
        [e for e in a.events if e.epoch <= cut], [e for e in b.events if e.epoch <= cut]
    )


@pytest.mark.parametrize("seed", range(4))
def test_events_are_declared_drawn_and_described(method, seed):
    inputs = drive(seed)
    trace = method.run(inputs, plan_of(method, inputs))
    entities = {marker.entity for marker in method.markers()}
    assert "corrections" in entities  # every method's speed view has its reset marker
    for event in trace.events:
        kind = method.event_kinds[event.kind]  # declared by the method itself
        assert EVENT_KINDS[event.kind] is kind
        assert kind.level in ("DEBUG", "INFO", "WARN", "ERROR")
        if kind.marker is not None:
            assert kind.marker.entity in entities
            assert math.isfinite(getattr(event, kind.marker.value_field))
        # the numbers that decided first, where it happened last
        text = event.describe()
        assert text.endswith(f"epoch {event.epoch}, t={event.time_s:.1f} s)")
        assert text[0] in "|vwr", text
    assert set(trace.extras) <= set(method.series)


@pytest.mark.parametrize("seed", range(4))
def test_its_own_way_through_an_outage_equals_a_run_with_that_outage(method, seed):
    """What a sweep asks of a method at each window: from a copy of a run without GPS
    withheld, standing at the window's first epoch - 1, `through_outage` gives the speeds a
    run with that outage has there, with its plan and without (the run being discarded
    afterwards, as the sweep does, on lists it may write over)."""
    inputs = drive(seed)
    first, last = OUTAGE.start, OUTAGE.stop - 1
    seen = dataclasses.replace(inputs, outage=np.zeros(N_EPOCHS, dtype=bool))
    passed = method.start(seen)
    method.advance(passed, seen, {}, first)
    for plan in (plan_of(method, inputs), {}):
        branch = copy.deepcopy(passed)
        inside = method.through_outage(branch, inputs, plan, first, last)
        expected = method.run(inputs, plan).speed_kmh[first : last + 1]
        np.testing.assert_array_equal(inside, expected)


def test_a_method_sets_nothing_before_its_start(method):
    inputs = drive(1)
    trace = method.run(inputs, plan_of(method, inputs))
    assert np.isnan(trace.speed_kmh[: inputs.start]).all()
    assert np.isfinite(trace.speed_kmh[inputs.start :]).all()


@pytest.mark.parametrize("seed", range(2))
def test_a_method_that_integrates_through_reads_the_lists_alone(method, seed):
    """A method that declares it integrates through an outage (`integrates_through`) gives
    the same speeds from a run without a state, on lists stepped past the window (a sweep
    makes such a pass at once), and writes none of them (a sweep hands it the pass's)."""
    if not method.integrates_through:
        pytest.skip("it steps through an outage from its state")
    inputs = drive(seed)
    first, last = OUTAGE.start, OUTAGE.stop - 1
    seen = dataclasses.replace(inputs, outage=np.zeros(N_EPOCHS, dtype=bool))
    passed = method.start(seen)
    method.advance(passed, seen, {}, N_EPOCHS)
    kept = copy.deepcopy(passed)
    for plan in (plan_of(method, inputs), {}):
        branch = dataclasses.replace(passed, epoch=first - 1, state=None, events=[])
        inside = method.through_outage(branch, inputs, plan, first, last)
        expected = method.run(inputs, plan).speed_kmh[first : last + 1]
        np.testing.assert_array_equal(inside, expected)
        assert branch.speed_kmh == kept.speed_kmh and branch.before_kmh == kept.before_kmh
        assert branch.extras == kept.extras
