"""benchmarks/attitude_sources.py, the measurement behind the choice of our own gyroscope
integration over an attitude filter: on a simulated hilly drive, whose accelerometer reads
exactly the gravity share the gyroscope's pitch gives, that pitch follows the unexplained
counts at slope 1 and takes out most of their spread; the per-epoch means are those of the
samples in each epoch's interval."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import script_module

from gpsg_viz.logs import read_log
from gpsg_viz.simulate.devices import device_class

SCRIPT = Path(__file__).resolve().parent.parent / "benchmarks" / "attitude_sources.py"


def _script():
    return script_module(SCRIPT)


def test_epoch_means_are_each_intervals_samples(tmp_path):
    log_path = tmp_path / "highway.csv"
    device_class("highway", 1, duration_s=20.0).write(log_path)
    log = read_log(str(log_path))
    time_s = log.fixes.time_s
    samples_s = np.array([time_s[1] - 0.5, time_s[1], time_s[2] - 0.1, time_s[3] - 0.2])
    values = np.array([[1.0, 0, 0], [3.0, 0, 0], [5.0, 0, 0], [7.0, 0, 0]])
    means = _script().epoch_means(log, samples_s, values)
    assert means[1, 0] == pytest.approx(2.0)  # (t0, t1]: the two at and before t1
    assert means[2, 0] == pytest.approx(5.0)
    assert means[3, 0] == pytest.approx(7.0)
    assert np.isnan(means[0, 0]) and np.isnan(means[4, 0])


def test_on_a_hilly_drive_the_gyroscopes_pitch_follows_the_counts_at_slope_one(tmp_path):
    log_path = tmp_path / "highway.csv"
    device_class("highway", 1, duration_s=300.0).write(log_path)
    rows = {name: (slope, rms) for name, slope, rms in _script().sources(log_path)}
    slope, rms = rows["gyro pitch"]
    spread = rows["(none: the counts' own spread)"][1]
    assert slope == pytest.approx(1.0, abs=0.1)
    assert rms < 0.8 * spread
