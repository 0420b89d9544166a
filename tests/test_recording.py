"""The recording is a contract: entity paths, values and properties read back from the .rrd."""

from __future__ import annotations

import hashlib
import json
import subprocess

import numpy as np
import pytest
import rrd
from conftest import SAMPLE, rerun_cli, run_cli

from gpsg_viz.config import ReplayConfig, parse_method, parse_outage
from gpsg_viz.logs import read_log
from gpsg_viz.pipeline.replay import replay
from gpsg_viz.record import save_recording

REQUIRED = {
    "/accel/raw",
    "/accel/forward",
    "/speed/gps",
    "/speed/gps_withheld",
    "/speed/sensor",
    "/ls/slope",
    "/ls/slope_diff",
    "/ls/predicted",
    "/outage",
    "/map/gps",
    "/metrics",
    "/header",
    "/events/ls",
    "/track/gps",
    "/track/gps/position",
    "/track/scale",
}
METHODS = ("vd1", "vd5", "vd9", "ad")


@pytest.fixture(scope="module")
def expected():
    """The same replay computed in-process, to compare the recording's values with."""
    return replay(read_log(SAMPLE), ReplayConfig(outages=(parse_outage("74"),), gps_lag_s=None))


def test_every_contract_entity_is_present(sample_replay):
    found = rrd.entities(sample_replay["rrd"])
    missing = REQUIRED - found
    assert not missing
    for name in METHODS:
        assert {f"/speed/{name}", f"/speed/{name}/corrections", f"/vd_margin/{name}"} <= found
        assert f"/track/dead_reckoning/{name}" in found
    # every method that predicts in the outage has its predicted markers
    assert {f"/speed/{name}/predicted" for name in METHODS} <= found


def test_gps_speed_is_split_at_the_outage_and_matches_the_log(sample_replay, expected):
    log = read_log(SAMPLE)
    seen_epochs, seen = rrd.scalars(sample_replay["rrd"], "/speed/gps")
    withheld_epochs, withheld = rrd.scalars(sample_replay["rrd"], "/speed/gps_withheld")
    t = log.fixes.time_s
    assert np.all(t[seen_epochs] < 74) and np.all(t[withheld_epochs] >= 74)
    # the GPS speed as the methods compare it: the reported speed shifted by the lag
    lag_s = sample_replay["metrics"]["gps_lag_s"]
    shifted = np.interp(t + lag_s, t, log.fixes.speed_kmh, right=np.nan)
    np.testing.assert_array_equal(
        np.concatenate([seen_epochs, withheld_epochs]), np.flatnonzero(np.isfinite(shifted))
    )
    np.testing.assert_allclose(seen, shifted[seen_epochs], atol=1e-3)
    np.testing.assert_allclose(withheld, shifted[withheld_epochs], atol=1e-3)
    # and as reported, so the lag is visible
    reported_epochs, reported = rrd.scalars(sample_replay["rrd"], "/speed/gps_reported")
    np.testing.assert_array_equal(reported_epochs, np.arange(len(log.fixes)))
    np.testing.assert_allclose(reported, log.fixes.speed_kmh)
    outage_epochs, flag = rrd.scalars(sample_replay["rrd"], "/outage")
    np.testing.assert_array_equal(flag, (t[outage_epochs] >= 74).astype(float))


def test_method_speeds_equal_the_replay(sample_replay, expected):
    for name in ("sensor", *METHODS):
        epochs, values = rrd.scalars(sample_replay["rrd"], f"/speed/{name}")
        speed = expected.methods[name].trace.speed_kmh
        np.testing.assert_array_equal(epochs, np.flatnonzero(np.isfinite(speed)))
        np.testing.assert_allclose(values, speed[epochs])
        assert epochs[0] == expected.inputs.start  # nothing before --start


def test_correction_and_prediction_markers_match_metrics(sample_replay, expected):
    methods = sample_replay["metrics"]["methods"]
    for name in METHODS:
        epochs, values = rrd.scalars(sample_replay["rrd"], f"/speed/{name}/corrections")
        assert epochs.tolist() == methods[name]["corrections"]
        gps = expected.inputs.gps_kmh
        np.testing.assert_allclose(values, gps[epochs])  # a correction sets v := gps
        epochs, values = rrd.scalars(sample_replay["rrd"], f"/speed/{name}/predicted")
        assert epochs.tolist() == methods[name]["predicted"]
        assert all(expected.inputs.outage[e] for e in epochs)
        virtual = {e.epoch: e.speed_after_kmh for e in expected.methods[name].trace.events}
        np.testing.assert_allclose(values, [virtual[e] for e in epochs])


def test_event_lines_carry_the_numbers(sample_replay, expected):
    """A method's own decisions under /events/<method>; an LS turn once, under /events/ls,
    with every method's virtual SOG in its one line."""
    path = sample_replay["rrd"]
    for name in ("vd1", "ad"):
        lines = rrd.texts(path, f"/events/{name}", "TextLog:text")
        events = [
            e
            for e in expected.methods[name].trace.events
            if not (e.kind == "prediction" and "LS" in e.rules)
        ]
        assert len(lines) == len(events) > 0
        for line, event in zip(lines, events, strict=True):
            assert line.startswith(f"[{name}] ")
            assert line.endswith(f"epoch {event.epoch}, t={event.time_s:.1f} s)")
            if event.kind == "correction" and "VD" in event.rules:
                assert f"{event.gps_kmh:.2f}" in line
    turns = rrd.texts(path, "/events/ls", "TextLog:text")
    assert len(turns) == len(expected.ls.turns)
    for line, k in zip(turns, expected.ls.turns, strict=True):
        assert line.startswith("[ls] r_k ") and f"epoch {k}," in line
        predictions = {
            name: e
            for name, result in expected.methods.items()
            for e in result.trace.events
            if e.epoch == k and e.kind == "prediction" and "LS" in e.rules
        }
        for name, event in predictions.items():
            assert f"{name} {event.speed_after_kmh:.2f} (offset" in line
            assert f"reference epoch {event.reference_epoch})" in line
    assert len([line for line in turns if "virtual SOG" in line]) == 4  # 81, 89, 110, 119


def test_event_levels_mean_something(sample_replay):
    """Decisions are INFO (an LS turn with GPS seen, DEBUG): nothing routine is a warning."""
    path = sample_replay["rrd"]
    for name in ("vd1", "ad", "ls"):
        levels = set(rrd.texts(path, f"/events/{name}", "TextLog:level"))
        assert levels and levels <= {"DEBUG", "INFO"}, (name, levels)


def test_vd_margin_is_plotted_against_the_threshold(sample_replay, expected):
    epochs, values = rrd.scalars(sample_replay["rrd"], "/vd_margin/vd9")
    assert values.shape[1] == 2 and np.all(values[:, 1] == 9.0)
    events = {e.epoch: e for e in expected.methods["vd9"].trace.events if e.kind == "correction"}
    margin = dict(zip(epochs.tolist(), values[:, 0], strict=True))
    for k, event in events.items():  # a reset is where the margin passed T
        assert margin[k] == pytest.approx(abs(event.speed_before_kmh - event.gps_kmh))
        assert margin[k] > 9.0
    fired = {k for k, m in margin.items() if m > 9.0}
    assert fired == set(events)


def test_gps_line_breaks_where_gps_was_not_seen(tmp_path):
    """A Clear at the first epoch of every gap: the viewer breaks the line there instead of
    drawing it straight across the outage."""
    log = read_log(SAMPLE)
    config = ReplayConfig(outages=(parse_outage("30:50"), parse_outage("74:90")), gps_lag_s=0.0)
    result = replay(log, config)
    out = save_recording(tmp_path / "gaps.rrd", log, result, "0" * 64, SAMPLE.name)
    cleared = rrd.clears(out, "/speed/gps")
    t = log.fixes.time_s
    assert [float(t[k]) for k in cleared] == [float(t[t >= 30][0]), float(t[t >= 74][0])]
    # and a dead-reckoned position stops showing once its outage ends
    for entity in ("/map/dead_reckoning/vd9", "/track/dead_reckoning/vd9"):
        assert [float(t[k]) for k in rrd.clears(out, entity)] == [
            float(t[t > 50][0]),
            float(t[t > 90][0]),
        ]


def test_raw_samples_are_all_there_on_the_time_timeline(sample_replay):
    log = read_log(SAMPLE)
    times_ns, values = rrd.scalars(sample_replay["rrd"], "/accel/raw", timeline="time")
    assert values.shape == (len(log.accel), 3)
    np.testing.assert_array_equal(values, log.accel.counts)
    np.testing.assert_allclose(times_ns / 1e9, log.accel.time_s, atol=1e-6)


def test_ls_traces_and_predicted_points(sample_replay, expected):
    epochs, slope = rrd.scalars(sample_replay["rrd"], "/ls/slope")
    np.testing.assert_allclose(slope, expected.ls.slope_kmh_s[epochs])
    epochs, _ = rrd.scalars(sample_replay["rrd"], "/ls/predicted")
    assert tuple(epochs.tolist()) == expected.ls.turns


def test_metrics_table_and_properties(sample_replay):
    table = rrd.texts(sample_replay["rrd"], "/metrics", "TextDocument:text", static=True)[0]
    for name in ("sensor", *METHODS):
        assert f"| {name} |" in table
    props = rrd.property_values(sample_replay["rrd"])
    assert props["input_sha256"] == hashlib.sha256(SAMPLE.read_bytes()).hexdigest()
    assert props["input_name"] == SAMPLE.name
    config = json.loads(props["config"])
    assert config["methods"] == ["sensor", *METHODS]
    assert config["outages"] == [{"start_s": 74.0, "end_s": None}]
    from gpsg_viz import __version__

    assert props["version"] == __version__


def test_rerun_verifies_the_file(sample_replay):
    done = subprocess.run(
        [*rerun_cli(), "rrd", "verify", str(sample_replay["rrd"])],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr


def test_the_layout_is_the_files_default_blueprint(sample_replay):
    # sent after the data (its axes need the replay's speeds): still the default on load
    done = subprocess.run(
        [*rerun_cli(), "rrd", "print", "-vvv", str(sample_replay["rrd"])],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    activations = [line for line in done.stdout.splitlines() if "BlueprintActivation" in line]
    assert activations and all('"gpsg-viz"' in line for line in activations)
    assert all("make_default: true" in line for line in activations)
    for view in ("Speed (km/h)", "Least-squares turn detector", "Track"):
        assert view in done.stdout


def test_same_input_same_content(sample_replay, tmp_path):
    again = tmp_path / "again.rrd"
    result = run_cli("replay", sample_replay["log"], "--save", again, "--outage", "74", "-q")
    assert result.exit_code == 0
    compare = [*rerun_cli(), "rrd", "compare", "--unordered", str(sample_replay["rrd"]), str(again)]
    done = subprocess.run(compare, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    # and a different configuration really is different content
    other = tmp_path / "other.rrd"
    assert run_cli("replay", sample_replay["log"], "--save", other, "-q").exit_code == 0
    compare[-1] = str(other)
    assert subprocess.run(compare, capture_output=True, timeout=120).returncode != 0


def _left_unfinished(rec) -> None:
    rec.record_samples()  # and no record_replay


def _failing_method(rec) -> None:
    rec.record_samples()
    raise ValueError("method failed")


@pytest.mark.parametrize(
    ("body", "error", "message"),
    [
        (_left_unfinished, RuntimeError, "without record_replay"),
        (_failing_method, ValueError, "method failed"),
    ],
)
def test_a_recording_without_its_replay_is_not_saved(tmp_path, body, error, message):
    # the raw samples go out first; without the replay after them OUT keeps its bytes
    from gpsg_viz.record import open_recording

    out = tmp_path / "out.rrd"
    out.write_bytes(b"earlier")
    log = read_log(SAMPLE)
    config_json = ReplayConfig().to_json()
    with (
        pytest.raises(error, match=message),
        open_recording(out, log, config_json, "0" * 64, SAMPLE.name) as recording,
    ):
        body(recording)
    assert out.read_bytes() == b"earlier"
    assert [p.name for p in tmp_path.iterdir()] == ["out.rrd"]


def test_an_error_while_sending_the_samples_reaches_the_caller(tmp_path, monkeypatch):
    # the samples go out on a thread; its failure must not pass as a complete recording
    from gpsg_viz.record import open_recording
    from gpsg_viz.record import recording as recording_module

    def broken(*_args):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(recording_module, "record_samples", broken)
    out = tmp_path / "out.rrd"
    out.write_bytes(b"earlier")
    log = read_log(SAMPLE)
    result = replay(log, ReplayConfig())
    with (
        pytest.raises(OSError, match="No space left"),
        open_recording(out, log, result.config.to_json(), "0" * 64, SAMPLE.name) as recording,
    ):
        recording.record_samples()
        recording.record_replay(result)
    assert out.read_bytes() == b"earlier"
    assert [p.name for p in tmp_path.iterdir()] == ["out.rrd"]


def test_record_replay_alone_still_writes_every_raw_sample(tmp_path):
    from gpsg_viz.record import open_recording

    out = tmp_path / "out.rrd"
    log = read_log(SAMPLE)
    result = replay(log, ReplayConfig())
    with open_recording(out, log, result.config.to_json(), "0" * 64, SAMPLE.name) as recording:
        recording.record_replay(result)  # no record_samples() first
    _, counts = rrd.scalars(out, "accel/raw", timeline="time")
    np.testing.assert_array_equal(counts, log.accel.counts)


def test_the_end_check_agrees_with_rerun_on_whole_and_cut_files(sample_replay, tmp_path):
    import rerun_bindings

    from gpsg_viz.record.recording import written_whole

    whole = sample_replay["rrd"]
    cut = tmp_path / "cut.rrd"
    for size in (len(whole.read_bytes()) - 7, 4096, 5):
        cut.write_bytes(whole.read_bytes()[:size])
        assert not written_whole(cut) and not rerun_bindings.check_for_rrd_footer(str(cut))
    assert written_whole(whole) and rerun_bindings.check_for_rrd_footer(str(whole))


def test_a_recording_rerun_could_not_finish_replaces_nothing(tmp_path, monkeypatch):
    # a full disk shows only as an error line of Rerun's, and a file without its footer
    import rerun as rr

    disconnect = rr.RecordingStream.disconnect

    def cut_short(self):
        disconnect(self)
        for temporary in tmp_path.glob(".out.rrd.*.tmp"):
            data = temporary.read_bytes()
            temporary.write_bytes(data[: len(data) // 2])

    monkeypatch.setattr(rr.RecordingStream, "disconnect", cut_short)
    out = tmp_path / "out.rrd"
    out.write_bytes(b"the recording of yesterday")
    result = run_cli("replay", SAMPLE, "--save", out, "-q")
    assert result.exit_code == 1
    assert result.stderr.strip().splitlines() == [
        f"gpsg-viz: error: {out}: Rerun could not write the whole recording (is the disk full?); "
        "nothing was saved"
    ]
    assert out.read_bytes() == b"the recording of yesterday"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.rrd"]


def test_a_recording_rerun_cannot_start_is_one_clear_error(tmp_path, monkeypatch):
    import rerun as rr

    def full(self, path, *args, **kwargs):
        raise RuntimeError("Failed to write: No space left on device (os error 28)")

    monkeypatch.setattr(rr.RecordingStream, "save", full)
    out = tmp_path / "out.rrd"
    result = run_cli("replay", SAMPLE, "--save", out, "-q")
    assert result.exit_code == 1
    (line,) = result.stderr.strip().splitlines()
    assert line.startswith(f"gpsg-viz: error: {out}: Rerun cannot write the recording")
    assert "No space left on device" in line and not list(tmp_path.iterdir())


def test_filter_gate_events_are_not_drawn_as_virtual_sog(tmp_path):
    """A gated GPS speed is marked at its own value under /speed/kf/gated, a gate override
    as a reset under /speed/kf/corrections; neither is a "virtual SOG" (/speed/kf/predicted),
    which only the thesis's predictions inside an outage set."""
    out = tmp_path / "kf.rrd"
    result = run_cli("replay", SAMPLE, "--gps-lag", "0", "--method", "kf", "--save", out, "-q")
    assert result.exit_code == 0, result.output
    expected = replay(read_log(SAMPLE), ReplayConfig(methods=(parse_method("kf"),)))
    events = expected.methods["kf"].trace.events
    gated = sorted(e.epoch for e in events if e.kind == "gated")
    overridden = sorted(e.epoch for e in events if e.kind == "gate_override")
    assert gated and overridden  # GPS 5 s late: the filter rejects and then restarts
    found = rrd.entities(out)
    assert "/speed/kf/predicted" not in found
    epochs, values = rrd.scalars(out, "/speed/kf/gated")
    assert epochs.tolist() == gated
    by_epoch = {e.epoch: e.gps_kmh for e in events if e.kind == "gated"}
    np.testing.assert_allclose(values, [by_epoch[k] for k in gated])
    epochs, _ = rrd.scalars(out, "/speed/kf/corrections")
    assert epochs.tolist() == overridden


def test_standstill_and_bias_are_recorded(tmp_path):
    """A 25 Hz drive: the vibration per epoch, its threshold and the standing epochs."""
    from gpsg_viz.simulate import DriveParams, simulate_drive
    from gpsg_viz.simulate.native_writer import write_native_log

    log_path, out = tmp_path / "sim.log", tmp_path / "sim.rrd"
    params = DriveParams(seed=11, accel_hz=25, duration_s=60)
    write_native_log(log_path, simulate_drive(params), params)
    metrics = tmp_path / "m.json"
    result = run_cli("replay", log_path, "--save", out, "--metrics-json", metrics, "-q")
    assert result.exit_code == 0, result.output
    expected = replay(read_log(log_path), ReplayConfig(gps_lag_s=None))
    standing = expected.standstill.mask
    assert 0 < standing.sum() < standing.size  # the drive stands, then drives
    epochs, values = rrd.scalars(out, "/calibration/standstill")
    np.testing.assert_array_equal(values, standing[epochs].astype(float))
    epochs, vibration = rrd.scalars(out, "/calibration/vibration")
    np.testing.assert_allclose(vibration[:, 0], expected.standstill.spread_counts[epochs])
    assert np.all(vibration[:, 1] == pytest.approx(0.02 * 64))
    document = json.loads(metrics.read_text())
    assert document["standstill"]["epochs"] == int(standing.sum())
    assert document["bias"]["how"] == "stationary" and document["bias"]["sigma_counts"] > 0
    recorded = rrd.property_values(out, "tool")  # resolved values are in the metrics
    assert recorded["input_format"] == "native"


def test_the_lag_mark_sits_at_the_applied_lag(sample_replay):
    """The applied lag is refined between the 0.1 s candidates, so no bar of the curve holds
    it: a line of its own at it, from below 0 to above the curve, which the curve's bars (one
    candidate wide, not overlapping) leave visible."""
    path = sample_replay["rrd"]
    applied_s = float(rrd.property_values(path, "run")["gps_lag_s"])
    assert applied_s == pytest.approx(sample_replay["metrics"]["gps_lag_s"], abs=1e-4)
    curve = rrd.static_values(path, "/calibration/lag")
    lags = np.asarray(curve["BarChart:abscissa"]["buffer"])
    correlation = np.asarray(curve["BarChart:values"]["buffer"])
    assert not np.isclose(lags, applied_s).any()  # off the grid: no bar of its own
    assert curve["BarChart:widths"] == pytest.approx(lags[1] - lags[0])
    mark = rrd.static_values(path, "/calibration/lag/applied")
    np.testing.assert_array_equal(mark["BarChart:abscissa"]["buffer"], [applied_s, applied_s])
    top, bottom = mark["BarChart:values"]["buffer"]
    assert top > correlation.max() and bottom < min(correlation.min(), 0.0)
    assert mark["BarChart:widths"] < lags[1] - lags[0]


def test_the_lag_mark_spans_a_flat_curve():
    from gpsg_viz.record.recording import lag_mark

    top, bottom = lag_mark(np.zeros(11))  # an unreliable estimate: 0 s applied, no curve
    assert top > 0 > bottom
