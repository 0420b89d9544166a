"""An outage sweep in the recording: every window on the GPS-withheld plot, read back."""

from __future__ import annotations

import numpy as np
import pytest
import rrd
from conftest import SAMPLE

from gpsg_viz.config import ReplayConfig
from gpsg_viz.logs import read_log
from gpsg_viz.method.sweep import sweep_windows


@pytest.fixture(scope="module")
def log():
    return read_log(SAMPLE)


@pytest.fixture(scope="module")
def windows(log):
    """The sweep's windows as the replay found them (`conftest.SWEEP`: 30 s every 10 s)."""
    return sweep_windows(log, ReplayConfig(), every_s=10.0, length_s=30.0)


def test_every_window_is_on_the_outage_plot_at_its_times(sweep_replay, log, windows):
    path, metrics = sweep_replay["rrd"], sweep_replay["metrics"]
    assert len(windows) == len(metrics["sweep"]["windows_s"]) == 8
    found = {e for e in rrd.entities(path) if e.startswith("/outage/sweep/")}
    assert found == {f"/outage/sweep/{n}" for n in range(1, len(windows) + 1)}
    t = log.fixes.time_s
    for number, (start_s, end_s) in enumerate(windows, start=1):
        entity = f"/outage/sweep/{number}"
        epochs, values = rrd.scalars(path, entity)
        # the epochs the window withholds, as the sweep's replay of it withholds them
        np.testing.assert_array_equal(epochs, np.flatnonzero((t >= start_s) & (t <= end_s)))
        assert t[epochs[0]] == pytest.approx(start_s) and t[epochs[-1]] <= end_s
        assert np.all(values == number)  # at the height of its number
        times_ns, _ = rrd.scalars(path, entity, timeline="time")
        np.testing.assert_allclose(times_ns / 1e9, t[epochs], atol=1e-6)
        static = rrd.static_values(path, entity)
        assert static["window"] == number and static["recorded"] is False
        assert static["start_s"] == pytest.approx(start_s)
        assert static["end_s"] == pytest.approx(end_s)
        assert [static["start_s"], static["end_s"]] == pytest.approx(
            metrics["sweep"]["windows_s"][number - 1], abs=1e-4
        )
        assert static["SeriesLines:names"] == f"window {number}: {start_s:g}-{end_s:.0f} s"
    # the recording's own replay withheld nothing: the flag stays 0
    _, flag = rrd.scalars(path, "/outage")
    assert flag.size == len(t) and not flag.any()


def test_the_outage_plot_makes_room_for_the_windows(sweep_replay, log):
    from gpsg_viz.method.replay import replay
    from gpsg_viz.method.sweep import SweepResult
    from gpsg_viz.record.blueprint import OUTAGE_SHARE, outage_axis, outage_share, outage_title
    from gpsg_viz.record.recording import view_plan

    result = replay(log, ReplayConfig())
    swept = SweepResult(windows=((17.0, 47.0), (27.0, 57.0), (37.0, 67.0)), methods={})
    plan = view_plan(log, result, swept)
    assert outage_share(plan) > OUTAGE_SHARE
    assert outage_title(plan) == "GPS withheld; sweep windows 1-3 from the bottom"
    low, high = outage_axis(plan).range.as_arrow_array().to_pylist()[0]
    assert low < 0 and high > 3
    bare = view_plan(log, result)
    assert outage_share(bare) == OUTAGE_SHARE and outage_title(bare) == "GPS withheld"
    assert outage_axis(bare) is None
