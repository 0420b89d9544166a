"""VD's and AD's own stepping loops (vd.py) against the base class's loop with `_decide`.

A sweep runs every VD threshold through every refit's pass, so `advance` writes the rule
out on local floats: the speeds, the speeds before any reset and the events must be the
base loop's, bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from gpsg_viz.config import parse_method
from gpsg_viz.method.base import SpeedMethod
from gpsg_viz.method.inputs import EpochInputs
from gpsg_viz.method.predict import Reference
from gpsg_viz.method.registry import make_method


def _inputs(seed: int, n: int = 3000) -> EpochInputs:
    rng = np.random.default_rng(seed)
    accel = np.round(np.convolve(rng.normal(0.0, 3.0, n), np.ones(5) / 5, mode="same"))
    accel[rng.random(n) < 0.01] = math.nan
    speed = np.abs(np.cumsum(np.nan_to_num(accel)) * 0.55 + 40.0)
    gps = speed + rng.normal(0.0, 2.0, n)
    gps[rng.random(n) < 0.03] = math.nan
    outage = np.zeros(n, dtype=bool)
    for at in rng.integers(50, n - 60, 20):
        outage[at : at + 30] = True
    time_s = np.cumsum(rng.uniform(0.9, 1.1, n))
    return EpochInputs(time_s, accel, gps, outage, 5, 0.3, 64.0)


def _plan(inputs: EpochInputs, seed: int) -> dict[int, Reference]:
    """Predicted points inside the outages, each on a random earlier epoch with GPS."""
    rng = np.random.default_rng(seed)
    known = np.flatnonzero(np.isfinite(inputs.gps_seen_kmh))
    known = known[known > inputs.start]
    points = rng.choice(np.flatnonzero(inputs.outage), 40, replace=False).tolist()
    return {
        p: Reference(p, int(rng.choice(known[known < p])), ("ls",), 0.5)
        for p in points
        if (known < p).any()
    }


def _both(name: str, inputs: EpochInputs, plan: dict, cuts: tuple[int, ...]):
    """The method stepped its own way and the base loop's, each in pieces cut at `cuts`."""
    out = []
    for stepper in ("own", "base"):
        method = make_method(parse_method(name))
        run = method.start(inputs)
        for stop in (*cuts, inputs.n):
            if stepper == "own":
                method.advance(run, inputs, plan, stop)
            else:
                SpeedMethod.advance(method, run, inputs, plan, stop)
        out.append(run)
    return out


@pytest.mark.parametrize("name", ["vd:1", "vd:5", "vd:9", "ad", "ad:5"])
@pytest.mark.parametrize("seed", [1, 2])
@pytest.mark.parametrize("planned", [False, True])
def test_own_loop_equals_the_base_loop(name, seed, planned):
    inputs = _inputs(seed)
    plan = _plan(inputs, seed) if planned else {}
    own, base = _both(name, inputs, plan, (6, 7, 700, 1900))
    np.testing.assert_array_equal(own.speed_kmh, base.speed_kmh)
    np.testing.assert_array_equal(own.before_kmh, base.before_kmh)
    assert repr(own.events) == repr(base.events)  # (repr: NaN fields alike, bit for bit)
    assert own.epoch == base.epoch and own.state == base.state
    assert len(own.events) > 3  # resets (and points) to compare


def test_an_infinite_gps_speed_is_never_compared():
    """Only a finite GPS speed is held against the threshold, as in the base loop."""
    inputs = _inputs(3)
    inputs.gps_kmh[100] = math.inf
    own, base = _both("vd:9", inputs, {}, ())
    np.testing.assert_array_equal(own.speed_kmh, base.speed_kmh)
    assert repr(own.events) == repr(base.events)  # (repr: NaN fields alike, bit for bit)
