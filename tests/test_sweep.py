"""Outage sweeps and `gpsg-viz compare`: each window replayed alone, scored, summarised."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from conftest import SAMPLE, SHARED, run_cli
from hypothesis import given
from hypothesis import strategies as st

from gpsg_viz.calibration.samples import outage_mask
from gpsg_viz.config import Outage, ReplayConfig, parse_method
from gpsg_viz.logs import read_log
from gpsg_viz.pipeline.replay import replay
from gpsg_viz.pipeline.sweep import _window_epochs, sweep, sweep_windows


@pytest.fixture(scope="module")
def sample_log():
    return read_log(SAMPLE)


def test_windows_start_one_period_after_the_method_and_fit_the_log(sample_log):
    config = ReplayConfig(start_s=7.0)
    windows = sweep_windows(sample_log, config, every_s=10.0, length_s=30.0)
    # 17, 27, ... while start + 30 <= 125 s: the last one starts at 87; each starts on a fix
    expected = [(17.0 + 10 * i, 47.0 + 10 * i) for i in range(8)]
    assert windows == [pytest.approx(w, abs=1e-5) for w in expected]


def test_windows_start_on_a_fix_so_the_30_s_mark_exists(sample_log):
    import dataclasses

    # fixes at x.95 s, as phones log them: a window asked for at 17 s starts on the 17.95 s fix
    fixes = dataclasses.replace(sample_log.fixes, time_s=sample_log.fixes.time_s + 0.95)
    shifted = dataclasses.replace(sample_log, fixes=fixes)
    windows = sweep_windows(shifted, ReplayConfig(start_s=7.0), every_s=10.0, length_s=30.0)
    assert windows[0] == pytest.approx((17.95, 47.95), abs=1e-5)
    result = sweep(shifted, ReplayConfig(gps_lag_s=5.0), windows)
    assert all(30 in score.speed_error_at_kmh for score in result.methods["vd9"].scores)


@given(
    st.lists(st.floats(0.0, 100.0, allow_nan=False), min_size=1, max_size=40, unique=True),
    st.lists(st.tuples(st.floats(-5.0, 105.0), st.floats(0.0, 40.0)), max_size=12),
)
def test_window_epochs_are_those_of_the_outage_mask(times, spans):
    time_s = np.sort(np.asarray(times))
    windows = [(start, start + length) for start, length in spans]
    expected = []
    for i, window in enumerate(windows):
        epochs = np.flatnonzero(outage_mask(time_s, (Outage(*window),)))
        if epochs.size:
            expected.append((i, int(epochs[0]), int(epochs[-1])))
    assert _window_epochs(time_s, windows) == expected


def test_each_window_is_scored_as_if_replayed_alone(sample_log):
    config = ReplayConfig(gps_lag_s=5.0)
    windows = [(40.0, 70.0), (50.0, 80.0)]  # overlapping: only possible one at a time
    result = sweep(sample_log, config, windows)
    for index, (start_s, end_s) in enumerate(windows):
        alone = replay(sample_log, ReplayConfig(gps_lag_s=5.0, outages=(Outage(start_s, end_s),)))
        for name, method in result.methods.items():
            expected = alone.methods[name].scores[0]
            assert method.scores[index] == expected
            assert method.scores_no_prediction[index] == alone.methods[name].scores_no_prediction[0]
    summary = result.methods["vd9"].summary
    errors_30 = [s.speed_error_at_kmh[30] for s in result.methods["vd9"].scores]
    assert summary.outages == 2
    assert summary.mean_speed_error_at_kmh[30] == pytest.approx(np.mean(errors_30))
    assert summary.worst_speed_error_at_kmh[30] == pytest.approx(max(errors_30))


def test_replay_with_a_sweep_reports_it_in_json_and_table(tmp_path):
    metrics = tmp_path / "m.json"
    result = run_cli(
        "replay",
        SAMPLE,
        "--outage-every",
        "20",
        "--outage-length",
        "30",
        "--metrics-json",
        metrics,
        "--method",
        "vd:9",
        "--method",
        "kf",
    )
    assert result.exit_code == 0, result.output
    # first one period after --start (7 + 20 = 27 s), then every 20 s while it fits in 125 s
    assert "outage sweep: 4 windows of 30 s" in result.stdout
    doc = json.loads(metrics.read_text())
    windows = doc["sweep"]["windows_s"]
    assert windows == [[27.0, 57.0], [47.0, 77.0], [67.0, 97.0], [87.0, 117.0]]
    kf = doc["sweep"]["methods"]["kf"]
    assert kf["summary"]["outages"] == len(windows) == len(kf["outages"])
    assert set(kf["summary"]["mean_speed_error_at_kmh"]) == {"10s", "30s"}
    assert kf["summary"]["worst_drift_at_m"]["30s"] >= kf["summary"]["mean_drift_at_m"]["30s"]


def test_sweep_options_must_come_together():
    result = run_cli("replay", SAMPLE, "--outage-every", "10")
    assert result.exit_code == 2 and "--outage-length" in result.output


def test_a_sweep_that_does_not_fit_is_refused():
    result = run_cli("replay", SAMPLE, "--outage-every", "10", "--outage-length", "500")
    assert result.exit_code == 1 and "no 500 s outage fits" in result.output


def test_compare_prints_every_method_and_json_documents(tmp_path):
    result = run_cli("compare", SAMPLE, SAMPLE, "--outage", "74:104")
    assert result.exit_code == 0, result.output
    assert result.stdout.count(f"== {SAMPLE}") == 2
    for name in ("sensor", "vd1", "vd5", "vd9", "ad", "kf"):
        assert any(line.split()[:1] == [name] for line in result.stdout.splitlines())
    as_json = run_cli("compare", SAMPLE, "--outage", "74:104", "--json")
    documents = json.loads(as_json.stdout)
    assert len(documents) == 1 and set(documents[0]["methods"]) >= {"kf", "vd9"}
    outage = documents[0]["methods"]["kf"]["outages"][0]
    assert outage["start_epoch"] == 74 and outage["end_epoch"] == 104


def test_hold_keeps_the_last_gps_speed_through_the_outage(sample_log):
    assert "hold" not in replay(sample_log, ReplayConfig()).methods  # not a default method
    config = ReplayConfig(
        methods=(parse_method("hold"),), gps_lag_s=5.0, outages=(Outage(40.0, 60.0),)
    )
    result = replay(sample_log, config)
    inputs, speed = result.inputs, result.methods["hold"].trace.speed_kmh
    inside = np.flatnonzero(inputs.outage)
    last_seen = inside[0] - 1
    assert np.all(speed[inside] == inputs.gps_kmh[last_seen])
    seen = np.flatnonzero(~inputs.outage & np.isfinite(inputs.gps_kmh))
    seen = seen[seen >= inputs.start]
    np.testing.assert_array_equal(speed[seen], inputs.gps_kmh[seen])
    # where the lag-shifted GPS runs out at the end of the log, the last value is held too
    tail = np.flatnonzero(~np.isfinite(inputs.gps_kmh))
    assert tail.size and np.all(speed[tail] == inputs.gps_kmh[tail[0] - 1])
    assert result.methods["hold"].trace.events == ()


def test_compare_ranks_methods_by_the_mean_end_error_with_hold_as_the_baseline():
    result = run_cli("compare", SAMPLE, "--outage-every", "10", "--outage-length", "30", "--json")
    document = json.loads(result.stdout)[0]
    ranked = document["ranking"]
    names = [entry["method"] for entry in ranked]
    assert set(names) == {"sensor", "vd1", "vd5", "vd9", "ad", "kf", "hold"}
    keys = [(round(e["end_abs_kmh_mean"], 2), e["rmse_kmh_mean"]) for e in ranked]
    assert keys == sorted(keys)
    assert [e["rank"] for e in ranked] == list(range(1, len(ranked) + 1))
    for entry in ranked:  # the statistic is over every swept outage, not one point
        sweep = document["sweep"]["methods"][entry["method"]]
        ends = [o["end_abs_kmh"] for o in sweep["outages"]]
        assert entry["outages"] == len(ends) == len(document["sweep"]["windows_s"])
        assert entry["end_abs_kmh_mean"] == pytest.approx(np.mean(ends), abs=1e-3)
        assert sweep["summary"]["mean_end_abs_kmh"] == entry["end_abs_kmh_mean"]
    text = run_cli("compare", SAMPLE, "--outage-every", "10", "--outage-length", "30")
    windows = len(document["sweep"]["windows_s"])
    line = text.stdout.strip().splitlines()[-1]
    clear = "best" if ranked[0]["verdict"] == "best" else "no clear best"
    assert line.startswith(f"{clear} by the mean error at the outages' end ({windows} outages): ")
    assert line.split(": ", 1)[1].startswith(f"{names[0]} ")
    assert all(f"{name} " in line for name in ranked[0]["tied_with"])
    assert "hold " in line


def _jittered(log):
    """The sample with its fixes at x.95 s, each up to 60 ms early or late: a phone's clock.
    Of a window that starts on a fix, the fix 30 s later falls outside it about half the time."""
    import dataclasses

    rng = np.random.default_rng(3)
    time_s = log.fixes.time_s + 0.95 + rng.uniform(-0.06, 0.06, log.fixes.time_s.size)
    return dataclasses.replace(log, fixes=dataclasses.replace(log.fixes, time_s=time_s))


def test_every_30_s_window_has_its_30_s_mark_so_the_mean_is_over_all(sample_log):
    log = _jittered(sample_log)
    windows = sweep_windows(log, ReplayConfig(), every_s=10.0, length_s=30.0)
    epochs = _window_epochs(log.fixes.time_s, windows)
    short = [log.fixes.time_s[b] - log.fixes.time_s[a] < 29.5 for _, a, b in epochs]
    assert any(short) and not all(short)  # some windows' fixes end 29 s in
    result = sweep(log, ReplayConfig(gps_lag_s=5.0), windows)
    for method in result.methods.values():
        columns = method.scores
        summary = method.summary
        assert summary.outages == len(windows)
        assert summary.speed_error_at_outages[30] == summary.outages
        ends = columns.end_abs_kmh
        at_30 = [score.speed_error_at_kmh[30] for score in columns]
        assert at_30 == pytest.approx(ends.tolist())  # a 30 s outage's 30 s mark: its end
        assert summary.mean_speed_error_at_kmh[30] == pytest.approx(float(np.mean(ends)))
        assert set(columns.seconds.tolist()) == {30}  # every second, to the 30th, in each


def test_means_say_over_how_many_outages_in_json_and_tables():
    args = ("compare", SAMPLE, "--outage-every", "10", "--outage-length", "30")
    document = json.loads(run_cli(*args, "--json").stdout)[0]
    windows = len(document["sweep"]["windows_s"])
    for method in document["sweep"]["methods"].values():
        summary = method["summary"]
        assert summary["outages"] == summary["end_abs_outages"] == windows
        assert summary["speed_error_at_outages"] == {"10s": windows, "30s": windows}
        assert set(summary["drift_at_outages"]) == set(summary["mean_drift_at_m"])
        keys = list(summary)  # each count beside its mean
        assert keys.index("end_abs_outages") == keys.index("mean_end_abs_kmh") + 1
        for outage in method["outages"]:
            by_s = outage["speed_error_by_s_kmh"]
            assert len(by_s) == 30 and by_s[29] == outage["speed_error_at_kmh"]["30s"]
    for entry in document["ranking"]:
        assert entry["end_abs_outages"] == entry["outages"] == windows
    text = run_cli(*args).stdout.splitlines()
    header = next(line for line in text if line.lstrip().startswith("method  outages"))
    assert "mean@end km/h" in header and "worst@end km/h" in header
    columns = header.split()
    kf = next(line for line in text if line.split()[:2] == ["kf", str(windows)])
    mean_end = kf.split()[columns.index("mean@end")]
    kf_entry = next(e for e in document["ranking"] if e["method"] == "kf")
    assert mean_end == f"{kf_entry['end_abs_kmh_mean']:.2f}"  # the table shows what ranks


def _table(text: str) -> list[list[str]]:
    """The first printed table after the `==` line: header and rows, cell by cell."""
    lines = text.splitlines()
    return [re.split(r"\s{2,}", line.strip()) for line in lines[1:9]]


def test_a_replay_table_shows_the_mean_end_error_and_its_n():
    args = ("compare", SAMPLE, "--outage", "20:40", "--outage", "50:70")
    header, *rows = _table(run_cli(*args).stdout)
    document = json.loads(run_cli(*args, "--json").stdout)[0]
    assert header[3:5] == ["outages", "err@end km/h"]
    for row in rows:
        summary = document["methods"][row[0]]["summary"]
        assert summary["outages"] == 2
        assert row[3:5] == ["2", f"{summary['mean_end_abs_kmh']:.2f}"]  # the mean over both
        assert row[header.index("err@30s km/h")] == "-"  # no 30 s mark in a 20 s outage
    # a mean over fewer outages than the row's says its n: 30 s into 20:55, not into 60:70
    header, *rows = _table(
        run_cli("compare", SAMPLE, "--outage", "20:55", "--outage", "60:70").stdout
    )
    assert all(row[header.index("err@30s km/h")].endswith(" (n=1)") for row in rows)


IPHONE = SHARED / "data" / "ikhyd_iphone_car"
TRIP2 = IPHONE / "trip2_with_obd.csv"


@pytest.mark.skipif(not TRIP2.is_file(), reason="../shared/data is absent")
def test_trip2_outage_60_to_90_has_its_30_s_marks():
    """The phone logs its fixes off the whole second: its last fix in 60:90 is 29 s in."""
    result = run_cli("compare", TRIP2, "--outage", "60:90")
    assert result.exit_code == 0, result.output
    header, *rows = _table(result.stdout)
    assert len(rows) == 7
    for row in rows:
        at_30, drift_30 = row[header.index("err@30s km/h")], row[header.index("drift@30s m")]
        assert at_30 != "-" and drift_30 != "-" and "(n=" not in at_30, row
    document = json.loads(run_cli("compare", TRIP2, "--outage", "60:90", "--json").stdout)[0]
    for method in document["methods"].values():
        (outage,) = method["outages"]
        assert outage["duration_s"] < 29.5  # its fixes end before 30 s in
        assert outage["speed_error_at_kmh"]["30s"] == outage["end_abs_kmh"]
        assert len(outage["speed_error_by_s_kmh"]) == 30


@pytest.mark.skipif(not TRIP2.is_file(), reason="../shared/data is absent")
def test_trip2_sweep_means_at_30_s_are_over_every_window():
    log = read_log(TRIP2)
    config = ReplayConfig(gps_lag_s=None)
    windows = sweep_windows(log, config, every_s=10.0, length_s=30.0)
    result = sweep(log, config, windows)
    for method in result.methods.values():
        summary = method.summary
        assert summary.speed_error_at_outages[30] == summary.outages == len(windows)


def test_one_outage_is_too_few_to_rank():
    """`--outage 74` once ranked the bare sensor first by one point at 30 s."""
    result = run_cli("compare", SAMPLE, "--outage", "74", "--json")
    ranked = json.loads(result.stdout)[0]["ranking"]
    assert ranked and all(e["rank"] is None and e["outages"] == 1 for e in ranked)
    text = run_cli("compare", SAMPLE, "--outage", "74").stdout
    assert "too few outages to rank (1; a ranking needs 3)" in text
    assert "hold " in text.split("too few outages to rank", 1)[1]
