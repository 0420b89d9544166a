"""The filter's fused loop (kalman_fused.py, no barometer) against its epoch-by-epoch path.

A sweep steps the filter through every refit's pass and every window, so without a
barometer it runs one loop on local floats; the result must be the one `step`,
`_record` and `_hold_over` give, bit for bit, speeds, series and events, through gated
glitches, overrides, outages, stops, holds, a leaking axis and a gyroscope.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from gpsg_viz.calibration.grade.gyro import GyroPitch
from gpsg_viz.calibration.hold_growth import LAGS_S, HoldGrowth
from gpsg_viz.calibration.products import (
    AXIS,
    GYRO,
    HOLD,
    RECKONING,
    STANDSTILL,
    AxisFit,
    Standstill,
)
from gpsg_viz.method import kalman
from gpsg_viz.method.inputs import EpochInputs
from gpsg_viz.method.kalman import KalmanParams, KalmanSpeed

CPG = 64.0


def _drive(seed: int, n: int = 900) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Random forward counts, a GPS speed with glitches and gaps, outages, stops."""
    rng = np.random.default_rng(seed)
    accel_ms2 = np.convolve(rng.normal(0.0, 1.0, n), np.ones(8) / 8, mode="same")
    speed_kmh = np.maximum(np.cumsum(accel_ms2) * 3.6 + 30.0, 0.0)
    standing = rng.random(n) < 0.05
    speed_kmh[standing] = 0.0
    accel = accel_ms2 / 9.81 * CPG + 0.7 + rng.normal(0.0, 0.5, n)
    accel[rng.random(n) < 0.02] = math.nan
    gps = speed_kmh + rng.normal(0.0, 0.3, n)
    for at in rng.integers(20, n - 10, 12):  # glitches: some rejected, some overridden
        gps[at : at + rng.integers(1, 6)] += rng.choice([-40.0, 40.0])
    gps[rng.random(n) < 0.02] = math.nan
    outage = np.zeros(n, dtype=bool)
    for at in rng.integers(30, n - 40, 6):
        outage[at : at + rng.integers(5, 35)] = True
    return accel, gps, outage, standing


def _inputs(seed: int, products: str) -> EpochInputs:
    accel, gps, outage, standing = _drive(seed)
    n = accel.size
    rng = np.random.default_rng(seed + 100)
    time_s = np.cumsum(rng.uniform(0.9, 1.1, n))
    own: dict = {}
    if "stops" in products:
        own[STANDSTILL] = Standstill(standing, sure="doubtful" not in products)
    if "hold" in products:
        own[HOLD] = HoldGrowth(LAGS_S, tuple(0.4 * lag**0.7 for lag in LAGS_S))
        own[RECKONING] = HoldGrowth(LAGS_S, tuple(0.5 * lag**0.6 for lag in LAGS_S))
    if "untrusted" in products:  # a rotation fit that explains nothing: held until a stop
        own[AXIS] = AxisFit(accel, 0.7, 0.3, 0.0, sigma_deg=math.inf)
    if "axis" in products:
        lateral = rng.normal(0.0, 3.0, n)
        own[AXIS] = AxisFit(accel, 0.7, 0.3, 0.8, sigma_deg=3.0, lateral_counts=lateral)
    if "gyro" in products:
        own[GYRO] = GyroPitch(rng.normal(0.0, 0.05, n), 0.0, 0.002, "stops")
    return EpochInputs(time_s, accel, gps, outage, 3, 0.7, CPG, own=own)


def _traces(inputs: EpochInputs, params: KalmanParams, cut: int) -> list:
    """The filter's trace run in two pieces (cut at `cut`), on each path."""
    out = []
    for flat in (True, False):
        kalman._FLAT = flat
        try:
            method = KalmanSpeed(KalmanSpeed.spec(params))
            run = method.start(inputs)
            method.advance(run, inputs, {}, cut)
            method.advance(run, inputs, {}, inputs.n)
            out.append((method.trace(run), run.state))
        finally:
            kalman._FLAT = True
    return out


@pytest.mark.parametrize("seed", [1, 2, 3])
@pytest.mark.parametrize(
    "products",
    [
        "",
        "stops",
        "stops doubtful hold",
        "stops hold untrusted",
        "stops hold axis",
        "stops hold axis gyro",
    ],
)
def test_the_fused_loop_equals_the_stepwise_path(seed, products):
    inputs = _inputs(seed, products)
    (flat, flat_state), (stepped, stepped_state) = _traces(inputs, KalmanParams(), 400)
    np.testing.assert_array_equal(flat.speed_kmh, stepped.speed_kmh)
    assert repr(flat.events) == repr(stepped.events)  # (repr: NaN fields alike)
    assert flat.extras.keys() == stepped.extras.keys()
    for key, values in flat.extras.items():
        np.testing.assert_array_equal(values, stepped.extras[key], err_msg=key)
    assert _same(flat_state, stepped_state)


def test_every_kind_of_event_is_met():
    """The drives above exercise what the loop writes out (else the test proves little)."""
    kinds = set()
    for seed in (1, 2, 3):
        (flat, _), _ = _traces(_inputs(seed, "stops hold"), KalmanParams(), 400)
        kinds |= {event.kind for event in flat.events}
    assert kinds >= {"gated", "gate_override", "standstill", "held"}


def _same(a: kalman.KalmanState, b: kalman.KalmanState) -> bool:
    """Equal states, NaN equal to NaN."""
    for field in dataclasses.fields(a):
        x, y = getattr(a, field.name), getattr(b, field.name)
        if x != y and not (isinstance(x, float) and math.isnan(x) and math.isnan(y)):
            return False
    return True
