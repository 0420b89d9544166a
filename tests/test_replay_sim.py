"""End to end on the simulator: simulate -> native log -> read_log -> replay."""

from __future__ import annotations

import dataclasses
import math
import pickle

import numpy as np
import pytest

from gpsg_viz.config import ReplayConfig, parse_outage
from gpsg_viz.logs import read_log
from gpsg_viz.pipeline.replay import replay
from gpsg_viz.simulate import DriveParams, simulate_drive
from gpsg_viz.simulate.native_writer import write_native_log

OUTAGE_S = 74.0


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    params = DriveParams(seed=2009)  # 125 s, 1 Hz, GPS 5 s late, bias 0.6 counts in gear
    drive = simulate_drive(params)
    path = tmp_path_factory.mktemp("sim") / "drive.log"
    write_native_log(path, drive, params)
    return drive, read_log(path)


def assert_same(a, b, where="replay"):
    """Deep equality over dataclasses, dicts, sequences and arrays, NaN equal to NaN."""
    if dataclasses.is_dataclass(a) and not isinstance(a, type):
        assert type(a) is type(b), where
        for f in dataclasses.fields(a):
            assert_same(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}")
    elif isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for key in a:
            assert_same(a[key], b[key], f"{where}[{key!r}]")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same(x, y, f"{where}[{i}]")
    elif isinstance(a, np.ndarray):
        assert a.dtype == b.dtype, where
        np.testing.assert_array_equal(a, b, err_msg=where)
    elif isinstance(a, float):
        assert (math.isnan(a) and math.isnan(b)) or a == b, where
    else:
        assert a == b, where


def test_replay_pickles(sim):
    _, log = sim
    result = replay(log, ReplayConfig(outages=(parse_outage("74"),)))
    back = pickle.loads(pickle.dumps(result))
    assert_same(result, back)
    # the comparison itself is not vacuous: a different replay differs
    with pytest.raises(AssertionError):
        assert_same(result, replay(log, ReplayConfig()))


def test_replay_is_deterministic(sim):
    _, log = sim
    config = ReplayConfig(outages=(parse_outage("74"),), gps_lag_s=5.0)
    assert_same(replay(log, config), replay(log, config))


def test_sensor_tracks_true_speed_before_drift(sim):
    drive, log = sim
    result = replay(log, ReplayConfig())
    assert result.inputs.start == 7  # --start 7 s at 1 Hz
    # the bias window is the standing time in gear, 7 s to 18 s (motion at 19 s)
    assert (result.bias.first_epoch, result.bias.last_epoch) == (7, 18)
    assert result.bias.counts == pytest.approx(0.6, abs=0.3)  # drive bias 0.6 counts
    speed = result.methods["sensor"].trace.speed_kmh
    # 7 s .. 56 s: standing, the first acceleration, cruise, before the first braking.
    # Bound 4 km/h: one 1 s step at the onset of the ramp samples the peak
    # (1.44 m/s^2 at the end of (18, 19]) though the mean is half that:
    # 0.72 m/s = 2.6 km/h; plus ~1 km/h of sample noise (1 count = 0.55 km/h per step)
    # and bias error. Later the random walk of noise and bias error grows past it.
    window = slice(7, 57)
    error = np.abs(speed[window] - drive.true_speed_kmh[window])
    assert error.max() < 4.0
    assert error[:12].max() < 1.0  # standing 7-18 s: only noise around the bias


def _used_gps(result):
    gps = result.inputs.gps_kmh
    return np.isfinite(gps) & (np.arange(gps.size) > result.inputs.start)


@pytest.mark.parametrize("name", ["vd5", "vd9"])
def test_gps_lag_compensation_cuts_corrections(sim, name):
    drive, log = sim
    thesis = replay(log, ReplayConfig(gps_lag_s=0.0)).methods[name].trace
    lag_result = replay(log, ReplayConfig(gps_lag_s=5.0))
    compensated = lag_result.methods[name].trace
    # GPS reports the truth 5 s late; shifted by 5 s it agrees with the sensor, so
    # the threshold is rarely crossed: at most a quarter of the corrections
    assert len(thesis.corrections) >= 8
    assert len(compensated.corrections) * 4 <= len(thesis.corrections)
    # the shifted GPS is the true speed plus noise, and the method follows it
    used = _used_gps(lag_result)
    true_err = np.abs(compensated.speed_kmh - drive.true_speed_kmh)[used]
    assert true_err.mean() < 4.0
    thesis_err = np.abs(thesis.speed_kmh - drive.true_speed_kmh)[used]
    assert true_err.mean() * 2 < thesis_err.mean()
    assert np.isnan(lag_result.inputs.gps_kmh[-5:]).all()  # nothing reported 5 s later


def test_outage_blocks_and_no_corrections_inside(sim):
    _, log = sim
    result = replay(log, ReplayConfig(outages=(parse_outage("74"),)))
    time_s = result.inputs.time_s
    inside = np.flatnonzero(result.inputs.outage)
    assert inside[0] == 74 and inside[-1] == time_s.size - 1
    assert set(result.methods) == {"sensor", "vd1", "vd5", "vd9", "ad"}
    for name, m in result.methods.items():
        assert m.outage is not None, name
        assert m.outage_no_prediction is not None, name
        assert m.outage.epochs == inside.size, name  # the sim has GPS at every epoch
        assert all(time_s[k] < OUTAGE_S for k in m.trace.corrections), name
        if m.trace_no_prediction is not None:
            assert all(time_s[k] < OUTAGE_S for k in m.trace_no_prediction.corrections)
        # predictions only inside the outage, each with a reference before it
        for e in m.trace.events:
            if e.kind == "prediction":
                assert result.inputs.outage[e.epoch], name
                assert e.reference_epoch < OUTAGE_S
    # the bare sensor has no plan and no predictions; the VD methods do predict
    assert result.methods["sensor"].plan == {}
    assert result.methods["vd9"].trace.predicted


def test_no_outage_no_error_blocks(sim):
    _, log = sim
    result = replay(log, ReplayConfig())
    for name, m in result.methods.items():
        assert m.outage is None, name
        assert m.plan == {}, name
        assert m.trace.predicted == [], name
