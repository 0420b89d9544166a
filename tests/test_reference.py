"""Reference speed: reading the three formats, the clock offset, and scoring against it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import ROOT, SHARED

from gpsg_viz.errors import LogFormatError
from gpsg_viz.logs.reference_file import read_reference
from gpsg_viz.scoring.against_reference import (
    align_reference,
    resample,
    score_against_reference,
    start_epoch_s,
)

IPHONE = SHARED / "data" / "ikhyd_iphone_car"
needs_iphone = pytest.mark.skipif(not IPHONE.is_dir(), reason=f"{IPHONE} absent")


def _write(tmp_path, text: str, name: str = "ref.csv"):
    path = tmp_path / name
    path.write_text(text)
    return path


# ---- reading ---------------------------------------------------------------------------------


@pytest.mark.parametrize("altitude", [False, True])
def test_truth_csv_round_trips_the_simulator(tmp_path, altitude):
    from gpsg_viz.simulate import DriveParams, simulate_drive
    from gpsg_viz.simulate.native_writer import write_truth_csv

    drive = simulate_drive(DriveParams(seed=5, duration_s=40.0))
    path = tmp_path / "truth.csv"
    write_truth_csv(path, drive, altitude=altitude)
    ref = read_reference(path)
    assert (ref.kind, ref.clock, ref.diagnostics) == ("truth", "log", ())
    np.testing.assert_allclose(ref.time_s, drive.epoch_time_s, atol=0.005)
    np.testing.assert_allclose(ref.speed_kmh, drive.true_speed_kmh, atol=0.0005)
    assert not np.allclose(ref.speed_kmh, drive.gps_speed_kmh, atol=0.5)  # the true column


def test_shipped_truth_csv():
    ref = read_reference(ROOT / "recordings" / "thesis_drive_truth.csv")
    assert ref.kind == "truth" and len(ref.time_s) == 126
    assert ref.time_s[-1] == 125.0 and ref.speed_kmh.max() == pytest.approx(45.5)


OBD = """\
1558739321455;010D;0.0
1558739321535;gps;41.66250333333334:-91.53803500000001:0.0:1558739323000:211.5:1.0:0.0
1558739321642;010D;12.0
1558739321700;010C;812.5
1558739322470;gps;41.66250333333334:-91.53803500000001:0.0:1558739324000:211.5:0.9:0.0
1558739322575;010d;14
"""


def test_obd_log_reads_the_speed_rows_and_passes_over_the_others(tmp_path):
    ref = read_reference(_write(tmp_path, OBD, "trip.txt"))
    assert (ref.kind, ref.clock, ref.diagnostics) == ("obd", "epoch_ms", ())
    np.testing.assert_array_equal(ref.time_s, [1558739321.455, 1558739321.642, 1558739322.575])
    np.testing.assert_array_equal(ref.speed_kmh, [0.0, 12.0, 14.0])


def test_obd_log_with_a_broken_first_line_is_still_found(tmp_path):
    ref = read_reference(_write(tmp_path, "garbage here\n" + OBD, "trip.txt"))
    assert ref.kind == "obd" and len(ref.time_s) == 3
    assert [(d.line, d.reason[:14]) for d in ref.diagnostics] == [(1, "not an OBD-II ")]


@pytest.mark.parametrize(
    ("header", "kmh_per_unit"),
    [
        ("time_s,speed_kmh", 1.0),
        ("t,speed_mps", 3.6),
        ("time,speed(m/s)", 3.6),
        ("Time (s), Speed [knots]", 1.852),
        ("time;speed_mph", 1.609344),
        ("elapsed\tvelocity_kmh", 1.0),
    ],
)
def test_plain_csv_takes_the_unit_from_the_header(tmp_path, header, kmh_per_unit):
    delimiter = next(d for d in ";\t," if d in header)
    rows = [f"{t}{delimiter}{v}" for t, v in [(0, 0), (0.5, 10), (1.5, 20)]]
    ref = read_reference(_write(tmp_path, "\n".join([header, *rows]) + "\n"))
    assert (ref.kind, ref.clock) == ("plain", "seconds")
    np.testing.assert_array_equal(ref.time_s, [0.0, 0.5, 1.5])
    np.testing.assert_allclose(ref.speed_kmh, np.array([0, 10, 20]) * kmh_per_unit)


@pytest.mark.parametrize(
    ("header", "first_time", "want_s"),
    [
        ("time,speed_kmh", "1558739321.5", 1558739321.5),  # Unix seconds, by magnitude
        ("time,speed_kmh", "1558739321500", 1558739321.5),  # Unix ms, by magnitude
        ("time_ms,speed_kmh", "1558739321500", 1558739321.5),  # from the header
        ("time_ms,speed_kmh", "2500", 2.5),  # ms of an unknown origin
    ],
)
def test_plain_csv_time_unit_and_clock(tmp_path, header, first_time, want_s):
    ref = read_reference(_write(tmp_path, f"{header}\n{first_time},30\n"))
    assert ref.time_s[0] == pytest.approx(want_s, abs=1e-6)
    assert ref.clock == ("epoch_ms" if want_s > 1e8 else "seconds")


def test_bad_rows_are_skipped_with_their_line_and_reason(tmp_path):
    text = (
        "time_s,speed_kmh\n"  # line 1
        "0,10\n"
        "1,ten\n"  # not a number
        "2,-3\n"  # negative
        "3,501\n"  # above 500 km/h
        "4,40\n"
        "4,41\n"  # same time as line 6
        "5,50\n"
        "3.5,35\n"  # goes back
        "5\n"  # too few fields
        "1e9,50\n"  # far from the others
        "6,60\n"
    )
    ref = read_reference(_write(tmp_path, text))
    np.testing.assert_array_equal(ref.time_s, [0, 4, 5, 6])
    np.testing.assert_array_equal(ref.speed_kmh, [10, 40, 50, 60])
    reasons = {d.line: d.reason for d in ref.diagnostics}
    assert sorted(reasons) == [3, 4, 5, 7, 9, 10, 11]
    assert reasons[3].startswith("speed is not a number")
    assert reasons[4].startswith("speed is negative")
    assert reasons[5].startswith("speed is above 500 km/h")
    assert reasons[7] == "same time as line 6: dropped"
    assert reasons[9].startswith("time goes back")
    assert reasons[10].startswith("row has 1 fields")
    assert reasons[11].startswith("time is far")


def test_one_time_far_ahead_costs_one_row_not_the_rest(tmp_path):
    rows = "".join(f"{t},{t}\n" for t in [0, 1, 90, 3, 4, 5])  # 90: a corrupt digit
    ref = read_reference(_write(tmp_path, "time_s,speed_kmh\n" + rows))
    np.testing.assert_array_equal(ref.time_s, [0, 1, 3, 4, 5])
    assert [d.line for d in ref.diagnostics] == [4]


@pytest.mark.parametrize(
    ("content", "needle", "line"),
    [
        ("", "the file is empty", None),
        ("\n  \n# only a comment\n", "the file is empty", None),
        ("hello world\n1 2 3\n", "not a reference speed file", 1),
        ("time,speed\n0,1\n", "does not name its unit", 1),
        ("time_s,speed_kmh\n", "no usable time,speed row", 1),
        ("time_s,speed_kmh\n0,abc\n1,-1\n", "no usable time,speed row (first: line 2", 2),
        ("1;gps;1:2:3\n2;010D;x\n", "no usable OBD-II speed (010D) row", 2),
    ],
)
def test_unusable_files_are_one_line_errors(tmp_path, content, needle, line):
    path = _write(tmp_path, content)
    with pytest.raises(LogFormatError) as caught:
        read_reference(path)
    assert needle in caught.value.message
    assert (caught.value.path, caught.value.line) == (str(path), line)
    assert "\n" not in str(caught.value)


def test_missing_path_and_directory_are_refused(tmp_path):
    with pytest.raises(LogFormatError, match="no such file"):
        read_reference(tmp_path / "missing.csv")
    with pytest.raises(LogFormatError, match="is a directory"):
        read_reference(tmp_path)


# ---- alignment -------------------------------------------------------------------------------


def test_resample_is_linear_and_leaves_gaps_and_outside_empty():
    time_s = np.array([0.0, 1.0, 2.0, 5.0, 6.0])  # 2 -> 5: a 3 s gap
    speed = np.array([0.0, 10.0, 20.0, 50.0, 60.0])
    at = np.array([0.5, 1.5, 2.0, 3.0, 5.0, 5.5, -1.0, 7.0])
    got = resample(time_s, speed, at)
    np.testing.assert_array_equal(got, [5, 15, 20, np.nan, 50, 55, np.nan, np.nan])


def _profile_kmh(t: np.ndarray) -> np.ndarray:
    """A drive with stops: speed rises and falls unevenly, so only one shift fits."""
    v = 30 + 20 * np.sin(t / 9.0) + 8 * np.sin(t / 3.1 + 1.0) + 5 * np.sin(t / 1.7)
    return np.clip(v, 0, None) * (np.sin(t / 23.0) > -0.6)


def _synthetic(offset_s: float, clock: str):
    """A 10 Hz reference on its own clock and the log's 1 Hz GPS of the same drive."""
    from gpsg_viz.logs.reference_file import ReferenceSpeed

    ref_time = offset_s - 40.0 + np.arange(0, 280.0, 0.1)  # starts 40 s before the log
    reference = ReferenceSpeed("ref", "plain", ref_time, _profile_kmh(ref_time - offset_s), clock)
    fix_time = np.arange(0.0, 200.0)
    return reference, fix_time, _profile_kmh(fix_time)


@pytest.mark.parametrize(
    ("clock", "guess_error_s", "how"),
    [
        ("epoch_ms", 12.35, "log_start"),  # the log's clock 12.35 s off
        ("epoch_ms", -5 * 3600 + 7.4, "log_start_zone"),  # a naive local start, UTC-5
        ("epoch_ms", None, "search"),  # no log start known
        ("seconds", None, "search"),
    ],
)
def test_a_shifted_profile_recovers_its_offset(clock, guess_error_s, how):
    true_offset = 1_600_000_000.0 + 3.7 if clock == "epoch_ms" else 517.3
    reference, fix_time, gps = _synthetic(true_offset, clock)
    start = None if guess_error_s is None else true_offset - guess_error_s
    aligned = align_reference(reference, fix_time, gps, start)
    assert aligned.how == how
    assert abs(aligned.offset_s - true_offset) <= 0.05 + 1e-6
    assert aligned.correlation > 0.999
    np.testing.assert_allclose(aligned.speed_kmh, gps, atol=1.5)
    if start is not None:
        assert aligned.guess_s == start


def test_log_clock_is_given_and_resampled_on_the_epochs():
    from gpsg_viz.logs.reference_file import ReferenceSpeed

    reference = ReferenceSpeed(
        "t", "truth", np.array([0.0, 1, 2, 3]), np.array([0.0, 2, 4, 6]), "log"
    )
    aligned = align_reference(reference, np.array([0.5, 2.0, 3.5]), np.array([1.0, 3, 5]), None)
    assert (aligned.how, aligned.offset_s, aligned.guess_s) == ("given", 0.0, 0.0)
    np.testing.assert_array_equal(aligned.speed_kmh, [1.0, 4.0, np.nan])


def test_start_epoch_from_the_log_metadata():
    assert start_epoch_s({"start_time": "2023-11-14T22:13:20.000Z"}) == 1_700_000_000.0
    assert start_epoch_s({"start_time": "2023-11-14T17:13:20-05:00"}) == 1_700_000_000.0
    assert start_epoch_s({"start_time": "2023-11-14T22:13:20.250"}) == 1_700_000_000.25
    assert start_epoch_s({}) is None and start_epoch_s({"start_time": "soon"}) is None


# ---- scoring ---------------------------------------------------------------------------------


def test_score_equals_the_hand_computed_errors():
    time_s = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    speed = np.array([10.0, 12.0, np.nan, 20.0, 7.0])
    reference = np.array([10.0, 10.0, 5.0, 16.0, np.nan])
    outage = np.array([False, True, True, True, True])
    score = score_against_reference(time_s, speed, reference, outage)
    # scored: epochs 0, 1, 3 with errors 0, 2, 4; inside the outage 1 and 3
    assert score.drive.rmse_kmh == pytest.approx(math.sqrt((0 + 4 + 16) / 3))
    assert score.drive.mean_abs_kmh == pytest.approx(2.0)
    assert (score.drive.max_abs_kmh, score.drive.max_abs_time_s, score.drive.epochs) == (4, 3, 3)
    assert score.outage.rmse_kmh == pytest.approx(math.sqrt((4 + 16) / 2))
    assert score.outage.mean_abs_kmh == pytest.approx(3.0)
    assert (score.outage.max_abs_kmh, score.outage.epochs) == (4.0, 2)


def test_score_without_outage_or_overlap_is_empty_not_an_error():
    time_s = np.arange(3.0)
    score = score_against_reference(time_s, np.ones(3), np.full(3, np.nan), None)
    for part in (score.drive, score.outage):
        assert part.epochs == 0 and math.isnan(part.rmse_kmh) and math.isnan(part.max_abs_kmh)
    with pytest.raises(ValueError, match="differ in length"):
        score_against_reference(time_s, np.ones(2), np.ones(3), None)


# ---- the real OBD-II log beside the iPhone CSV ------------------------------------------------


@needs_iphone
def test_real_obd_log_reads_every_speed_row_and_no_gps_row():
    path = IPHONE / "trip2_with_obd.txt"
    lines = path.read_text().splitlines()
    speed_rows = [line for line in lines if line.split(";")[1] == "010D"]
    assert len(speed_rows) == 487 and len(lines) - len(speed_rows) == 135  # the gps rows
    ref = read_reference(path)
    assert (ref.kind, ref.clock, ref.diagnostics, len(ref.time_s)) == ("obd", "epoch_ms", (), 487)
    assert ref.time_s[0] == 1558739321.455 and ref.speed_kmh.max() == 47.0


@needs_iphone
@pytest.mark.parametrize("zone_s", [0.0, 5 * 3600.0])  # the start as the CSV has it, or in UTC
def test_real_obd_speed_aligns_with_the_iphone_gps(zone_s):
    from gpsg_viz.logs import read_log

    log = read_log(IPHONE / "trip2_with_obd.csv")
    start = start_epoch_s(log.metadata)
    assert log.metadata["start_time"] == "2019-05-24T18:08:41.197"  # local time, CDT
    reference = read_reference(IPHONE / "trip2_with_obd.txt")
    aligned = align_reference(reference, log.fixes.time_s, log.fixes.speed_kmh, start + zone_s)
    assert aligned.how == ("log_start" if zone_s else "log_start_zone")
    assert aligned.correlation > 0.95
    utc_start = start + 5 * 3600
    assert -3.0 < aligned.offset_s - utc_start < 0.0  # the GPS speed lags the car's by ~1.75 s
    score = score_against_reference(log.fixes.time_s, log.fixes.speed_kmh, aligned.speed_kmh, None)
    assert score.drive.epochs > 120 and score.drive.rmse_kmh < 2.0


def test_replay_with_the_truth_as_reference_scores_every_method_and_draws_it(tmp_path):
    """The shipped drive with its truth CSV: clock given, every method and GPS scored,
    /speed/reference holding the truth per epoch, compare ranking against it."""
    import json

    import rrd
    from conftest import SAMPLE, run_cli

    truth = SAMPLE.with_name("thesis_drive_truth.csv")
    out, metrics = tmp_path / "r.rrd", tmp_path / "m.json"
    args = ["--reference", truth, "--outage", "74", "--method", "kf", "--method", "hold"]
    result = run_cli("replay", SAMPLE, *args, "--save", out, "--metrics-json", metrics, "-q")
    assert result.exit_code == 0, result.output
    block = json.loads(metrics.read_text())["reference"]
    assert block["kind"] == "truth" and block["how"] == "given" and block["offset_s"] == 0
    assert block["correlation"] > 0.7  # against GPS as reported, 5 s late on this device
    rows = np.loadtxt(truth, delimiter=",", skiprows=1)
    epochs, values = rrd.scalars(out, "/speed/reference")
    np.testing.assert_allclose(values, rows[epochs, 2], atol=1e-9)
    for name in ("sensor", "kf", "hold"):
        scored = block["methods"][name]
        assert scored["drive"]["epochs"] > 100 and scored["outage"]["epochs"] > 40
    # GPS is 5 s late on the simulated device: as reported it is well off the truth
    assert block["gps"]["drive"]["rmse_kmh"] > 2.0
    ranked = json.loads(
        run_cli(
            "compare", SAMPLE, *args, "--outage-every", "10", "--outage-length", "30", "--json"
        ).stdout
    )[0]["ranking"]
    assert {e["against"] for e in ranked} == {"reference"}


def test_a_bad_reference_file_is_one_line_and_exit_1(tmp_path):
    from conftest import SAMPLE, run_cli

    bad = tmp_path / "ref.csv"
    bad.write_text("nothing,here\n1,2\n")
    result = run_cli("replay", SAMPLE, "--reference", bad, "--outage", "74")
    assert result.exit_code == 1
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and str(bad) in lines[0] and "Traceback" not in result.output
