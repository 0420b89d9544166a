"""The one-pass sweep: each window's scores equal a replay of the log with that one outage.

A replay runs on the calibration refitted last before its first outage (prepare.py),
so up to a window's start it is the same as a replay without outages; the sweep
branches every window from one pass (sweep.Branches). These tests hold it to the
definition, window by window, on random drives and on a real phone drive.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import SAMPLE, SHARED

from gpsg_viz.config import Outage, ReplayConfig, parse_method
from gpsg_viz.logs import read_log
from gpsg_viz.logs.reference_file import read_reference
from gpsg_viz.method.registry import METHODS, SENSOR
from gpsg_viz.pipeline.replay import replay
from gpsg_viz.pipeline.sweep import sweep, sweep_windows
from gpsg_viz.scoring.against_reference import align_reference
from gpsg_viz.simulate import DriveParams, simulate_drive
from gpsg_viz.simulate.native_writer import write_native_log

IPHONE = SHARED / "data" / "ikhyd_iphone_car"
# every registered method at its example (a method added to the registry is swept here with
# no other change), and the thesis's other thresholds
EVERY_METHOD = tuple(
    cls.parse(cls.example) for kind, cls in METHODS.items() if kind != SENSOR.kind
) + tuple(parse_method(name) for name in ("vd:1", "vd:5"))


def _assert_same_as_alone(log, config, windows, reference=None, names=None):
    result = sweep(log, config, windows, reference)
    assert len(windows) >= 3
    for index, (start_s, end_s) in enumerate(windows):
        one = dataclasses.replace(config, outages=(Outage(start_s, end_s),))
        alone = replay(log, one, reference)
        for name in names or alone.methods:
            expected = alone.methods[name]
            swept = result.methods[name]
            where = (name, index, start_s)
            assert swept.scores[index] == expected.scores[0], where
            assert swept.scores_no_prediction[index] == expected.scores_no_prediction[0], where
            if reference is not None:
                assert swept.reference_scores[index] == expected.reference_scores[0], where
    return result


@pytest.mark.parametrize(
    "seed, accel_hz, grade, lag, bias",
    [
        (1, 1, "flat", None, None),
        (2, 10, "hills", None, None),
        (3, 5, "hills", 2.0, 0.5),
        (4, 1, "flat", 0.0, 0.0),
    ],
)
def test_every_window_equals_a_replay_with_that_one_outage(
    tmp_path, seed, accel_hz, grade, lag, bias
):
    params = DriveParams(seed=seed, duration_s=260.0, accel_hz=accel_hz, grade=grade)
    path = tmp_path / "drive.log"
    write_native_log(path, simulate_drive(params), params)
    log = read_log(path)
    config = ReplayConfig(methods=EVERY_METHOD, gps_lag_s=lag, bias_counts=bias)
    # windows of every refit: the dense ones at the start and the growing ones later
    windows = sweep_windows(log, config, every_s=13.0, length_s=30.0)
    _assert_same_as_alone(log, config, windows)


def test_every_registered_method_is_swept_here():
    assert {spec.kind for spec in EVERY_METHOD} | {SENSOR.kind} == set(METHODS)


def test_the_sample_with_its_truth_as_reference(tmp_path):
    log = read_log(SAMPLE)
    truth = tmp_path / "truth.csv"
    pairs = zip(log.fixes.time_s, log.fixes.speed_kmh, strict=True)
    rows = ["time_s,speed_kmh", *(f"{t:.3f},{v * 1.02:.3f}" for t, v in pairs)]
    truth.write_text("\n".join(rows) + "\n")
    config = ReplayConfig(methods=EVERY_METHOD, gps_lag_s=None)
    gps = np.where(log.fixes.valid, log.fixes.speed_kmh, np.nan)
    reference = align_reference(read_reference(truth), log.fixes.time_s, gps, None)
    windows = sweep_windows(log, config, every_s=10.0, length_s=30.0)
    _assert_same_as_alone(log, config, windows, reference)


@pytest.mark.skipif(not IPHONE.is_dir(), reason="../shared/data is absent")
def test_a_phone_drive_with_its_axis_estimated():
    log = read_log(IPHONE / "sample_trip.csv")
    config = ReplayConfig(methods=EVERY_METHOD, gps_lag_s=None, forward_axis="auto")
    every = sweep_windows(log, config, every_s=10.0, length_s=30.0)
    rng = np.random.default_rng(15)
    chosen = sorted(rng.choice(len(every), size=6, replace=False).tolist())
    _assert_same_as_alone(log, config, [every[i] for i in chosen])
