"""Reference speed: reading the three formats (a plain CSV's date-times, elapsed seconds and
chosen columns too), the clock offset, and scoring against it."""

from __future__ import annotations

import datetime as dt
import math

import numpy as np
import pytest
from conftest import ROOT, SHARED

from gpsg_viz.errors import LogFormatError, UsageError
from gpsg_viz.logs.options import RefutedOptionError
from gpsg_viz.logs.reference_file import (
    ReferenceColumns,
    parse_reference_columns,
    read_reference,
)
from gpsg_viz.scoring.against_reference import (
    align_reference,
    resample,
    score_against_reference,
    start_epoch_s,
)
from gpsg_viz.units import KMH_PER_MPH, KMH_PER_MS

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


# ---- plain CSV: date-times, elapsed seconds under any name, columns chosen by name -----------

UNIX_S = 1_700_000_000.25  # 2023-11-14T22:13:20.250Z


@pytest.mark.parametrize(
    "text",
    [
        "2023-11-14 22:13:20.250",  # a space, no zone: UTC
        "2023-11-14T22:13:20.25",
        "2023-11-14T22:13:20.250Z",
        "2023-11-15T00:13:20.250000+02:00",
        "2023-11-14T17:13:20.250-0500",
        "2023-11-15 00:13:20.250 +02:00",  # a space before the zone, as SensorLog writes
        "2023-11-14 17:13:20.25 -0500",
        "2023-11-14T22:13:20.2500000Z",  # 7 digits: a .NET export
    ],
)
def test_a_date_time_column_gives_unix_seconds(tmp_path, text):
    ref = read_reference(_write(tmp_path, f"Time,speed_kmh\n{text},10\n"))
    assert (ref.kind, ref.clock, ref.time_column, ref.speed_column) == (
        "plain",
        "epoch_ms",
        "Time",
        "speed_kmh",
    )
    assert ref.time_s[0] == pytest.approx(UNIX_S, abs=1e-6)


def test_date_times_keep_their_microseconds(tmp_path):
    rows = "".join(
        f"2018-04-08 10:31:{37 + i // 4:02d}.{250_000 * (i % 4) + 5628:06d},10\n" for i in range(8)
    )
    ref = read_reference(_write(tmp_path, "timestamp,speed_mph\n" + rows))
    np.testing.assert_allclose(np.diff(ref.time_s), 0.25, atol=1e-6)
    start = dt.datetime(2018, 4, 8, 10, 31, 37, 5628, tzinfo=dt.UTC).timestamp()
    assert ref.time_s[0] == pytest.approx(start, abs=1e-6)


@pytest.mark.parametrize(
    ("header", "s_per_unit"),
    [
        ("Seconds", 1.0),
        ("elapsed_s", 1.0),
        ("t", 1.0),
        ("time (s)", 1.0),
        ("Time [sec]", 1.0),
        ("secs", 1.0),
        ("ms", 1e-3),
        ("Elapsed time (ms)", 1e-3),
        ("t_ms", 1e-3),
    ],
)
def test_elapsed_time_under_any_name_that_says_so(tmp_path, header, s_per_unit):
    text = f"{header},Speed (km/h)\n0,0\n500,10\n1500,20\n"
    ref = read_reference(_write(tmp_path, text))
    assert (ref.clock, ref.time_column) == ("seconds", header)
    np.testing.assert_allclose(ref.time_s, np.array([0.0, 500.0, 1500.0]) * s_per_unit)


@pytest.mark.parametrize(
    ("header", "kmh_per_unit"),
    [
        ("Speed (MPH)", KMH_PER_MPH),
        ("speed_kmh", 1.0),
        ("km/h", 1.0),
        ("m/s", KMH_PER_MS),
        ("mph", KMH_PER_MPH),
        ("knots", 1.852),
        ("Vehicle Speed [km/h]", 1.0),
    ],
)
def test_the_speed_unit_comes_from_the_header(tmp_path, header, kmh_per_unit):
    ref = read_reference(_write(tmp_path, f"Time,{header}\n2023-11-14T22:13:20.25Z,10\n"))
    assert ref.speed_column == header
    assert ref.speed_kmh[0] == pytest.approx(10 * kmh_per_unit)


@pytest.mark.parametrize(
    ("header", "needle"),
    [
        ("Time,Speed", "the speed column 'Speed' does not name its unit"),
        ("Time,Speed (furlongs)", "names the unit 'furlongs', not one of m/s, km/h"),
        ("Time,Seconds,rpm", "its fields: 'Time', 'Seconds', 'rpm'"),
        ("Zeit,Speed (MPH)", "its fields: 'Zeit', 'Speed (MPH)'"),
    ],
)
def test_a_header_without_a_usable_speed_or_time_is_refused_naming_what_it_has(
    tmp_path, header, needle
):
    path = _write(tmp_path, f"{header}\n2023-11-14T22:13:20Z,1,10\n")
    with pytest.raises(LogFormatError) as caught:
        read_reference(path)
    assert needle in caught.value.message
    assert (caught.value.path, caught.value.line) == (str(path), 1)
    assert "\n" not in str(caught.value)


def test_rows_whose_date_time_does_not_read_are_skipped(tmp_path):
    text = (
        "Time,Speed (MPH)\n"
        "2023-11-14T22:13:20Z,10\n"
        "2023-11-14T22:13:21Z,11\n"
        "2023-02-30T22:13:22Z,12\n"  # no such day
        "1700000003,13\n"  # a number among date-times
        "2023-11-14T22:13:24+25:00,14\n"  # no such zone
        "2023-11-14T22:13:25Z,15\n"
    )
    ref = read_reference(_write(tmp_path, text))
    np.testing.assert_allclose(ref.time_s - ref.time_s[0], [0, 1, 5])
    reasons = {d.line: d.reason for d in ref.diagnostics}
    assert sorted(reasons) == [4, 5, 6]
    assert all(r.startswith("time is not an ISO 8601 date-time") for r in reasons.values())


def test_a_date_time_column_is_read_before_an_elapsed_one_and_says_why(tmp_path):
    text = (
        "Seconds,Time,Speed (MPH)\n0.0,2023-11-14 22:13:20.25,10\n0.5,2023-11-14 22:13:20.75,11\n"
    )
    ref = read_reference(_write(tmp_path, text))
    assert (ref.time_column, ref.clock) == ("Time", "epoch_ms")
    assert ref.time_s[0] == pytest.approx(UNIX_S)
    assert ref.time_choice.startswith("time from 'Time' (ISO 8601 date-times, UTC where")
    assert "not 'Seconds'" in ref.time_choice and "--reference-columns time=" in ref.time_choice
    chosen = read_reference(ref.path, parse_reference_columns("time=SECONDS"))
    assert (chosen.time_column, chosen.clock, chosen.time_choice) == ("Seconds", "seconds", "")
    np.testing.assert_array_equal(chosen.time_s, [0.0, 0.5])


def test_a_unix_time_column_is_read_before_an_elapsed_one(tmp_path):
    text = "elapsed_s,timestamp_ms,speed_kmh\n0,1700000000250,10\n1,1700000001250,11\n"
    ref = read_reference(_write(tmp_path, text))
    assert (ref.time_column, ref.clock) == ("timestamp_ms", "epoch_ms")
    assert ref.time_s[0] == pytest.approx(UNIX_S)
    assert "(Unix times), not 'elapsed_s'" in ref.time_choice


def test_a_time_column_that_does_not_read_gives_way_to_one_that_does(tmp_path):
    text = "Time,Seconds,Speed (MPH)\n10:31:37.005,0,10\n10:31:37.255,0.25,11\n"  # time of day
    ref = read_reference(_write(tmp_path, text))
    assert (ref.time_column, ref.clock) == ("Seconds", "seconds")
    np.testing.assert_array_equal(ref.time_s, [0.0, 0.25])
    assert ref.time_choice.startswith("time from 'Seconds', not 'Time', whose rows hold neither")


def test_one_time_column_makes_no_choice_to_report(tmp_path):
    ref = read_reference(_write(tmp_path, "time_s,speed_kmh\n0,1\n1,2\n"))
    assert ref.time_choice == ""


def test_columns_chosen_by_name_in_any_case(tmp_path):
    text = "Zeit (s);Tempo;v_gps_kmh\n0;10;99\n1;20;99\n"
    columns = parse_reference_columns("time=zeit (S), speed=TEMPO, unit=mph")
    assert columns == ReferenceColumns("zeit (S)", "TEMPO", "mph")
    ref = read_reference(_write(tmp_path, text), columns)
    assert (ref.time_column, ref.speed_column, ref.clock) == ("Zeit (s)", "Tempo", "seconds")
    np.testing.assert_allclose(ref.speed_kmh, np.array([10, 20]) * KMH_PER_MPH)


def test_a_unit_given_for_a_speed_column_found_by_its_header(tmp_path):
    path = _write(tmp_path, "time_s,speed\n0,10\n1,20\n")
    ref = read_reference(path, parse_reference_columns("unit=m/s"))
    np.testing.assert_allclose(ref.speed_kmh, np.array([10, 20]) * KMH_PER_MS)
    with pytest.raises(
        RefutedOptionError, match=r"unit=km/h, but the speed column 'Speed \(MPH\)'"
    ):
        read_reference(
            _write(tmp_path, "t,Speed (MPH)\n0,1\n", "mph.csv"), parse_reference_columns("unit=kph")
        )


@pytest.mark.parametrize(
    ("content", "columns", "needle"),
    [
        (
            "Time,Seconds,Speed (MPH)\n0,0,1\n",
            "time=clock",
            "no column 'clock' for the time in the header; its columns: 'Time', 'Seconds', "
            "'Speed (MPH)'",
        ),
        ("t,speed_kmh\n0,1\n", "speed=vel", "no column 'vel' for the speed in the header"),
        (OBD, "time=t", "the file is an OBD-II log"),
    ],
)
def test_a_column_the_file_lacks_is_one_line_naming_its_columns(tmp_path, content, columns, needle):
    path = _write(tmp_path, content)
    with pytest.raises(RefutedOptionError) as caught:
        read_reference(path, parse_reference_columns(columns))
    error = caught.value
    assert needle in error.message and error.option == "--reference-columns"
    assert error.path == str(path) and "\n" not in str(error)


def test_a_long_header_is_listed_in_part(tmp_path):
    header = ",".join(f"c{i}" for i in range(40)) + ",Seconds,Speed (MPH)"
    path = _write(tmp_path, header + "\n" + ",".join(["0"] * 42) + "\n")
    with pytest.raises(RefutedOptionError, match=r"'c23', \.\.\. \(42 in all\)$"):
        read_reference(path, parse_reference_columns("time=nope"))


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("time", "expected ROLE=NAME"),
        ("time=", "expected ROLE=NAME"),
        ("clock=Time", "unknown role 'clock'"),
        ("time=a,time=b", "'time' is given twice"),
        ("unit=furlongs", "unit 'furlongs' is not a speed unit"),
        ("time=Speed,speed=speed", "time and speed name the same column"),
    ],
)
def test_reference_columns_that_cannot_be_right(text, needle):
    with pytest.raises(UsageError) as caught:
        parse_reference_columns(text)
    assert needle in caught.value.message and caught.value.option == "--reference-columns"


def _can_export(path, params, clock_error_s: float, zone_s: float, lead_s: float) -> None:
    """A car's CAN export of the simulated drive, as loggers write it: `Time` the local wall
    clock without a zone (`zone_s` east of UTC, the logger's clock `clock_error_s` fast),
    `Seconds` since the logger started `lead_s` before the log, `Speed (MPH)` at 4 Hz."""
    from gpsg_viz.simulate.drive import true_motion

    n = 400
    since_start_s = 0.25 * np.arange(n) + 0.004 * (np.arange(n) % 7)
    _, speed_mps, _ = true_motion(since_start_s - lead_s, params)
    start = dt.datetime.fromisoformat(params.start_utc)
    rows = ["Time,Seconds,Speed (MPH)"]
    for elapsed_s, mps in zip(since_start_s.tolist(), speed_mps.tolist(), strict=True):
        wall = start + dt.timedelta(seconds=elapsed_s - lead_s + clock_error_s + zone_s)
        rows.append(
            f"{wall:%Y-%m-%d %H:%M:%S.%f},{elapsed_s:.3f},{mps * KMH_PER_MS / KMH_PER_MPH:.2f}"
        )
    path.write_text("\n".join(rows) + "\n")


@pytest.mark.parametrize("log_start_known", [False, True])
def test_a_can_export_in_mph_with_date_times_and_seconds_aligns_with_a_simulated_log(
    tmp_path, log_start_known
):
    """The CAN export once refused (`time is not a number`): its date-time clock is read, a
    local wall clock 2 h east of UTC and 7.3 s fast, and the offset is found."""
    from gpsg_viz.logs import read_log
    from gpsg_viz.simulate import DriveParams, simulate_drive
    from gpsg_viz.simulate.native_writer import write_native_log

    params = DriveParams(seed=11, duration_s=150.0, gps_lag_s=0.0, start_utc="2018-04-08T08:31:00")
    log_path, can_path = tmp_path / "drive.log", tmp_path / "can.csv"
    write_native_log(log_path, simulate_drive(params), params)
    _can_export(can_path, params, clock_error_s=7.3, zone_s=7200.0, lead_s=15.0)
    assert can_path.read_text().splitlines()[1].startswith("2018-04-08 10:30:52.300000,0.000,")
    log = read_log(log_path)
    reference = read_reference(can_path)
    assert (reference.kind, reference.clock, reference.diagnostics) == ("plain", "epoch_ms", ())
    assert (reference.time_column, reference.speed_column) == ("Time", "Speed (MPH)")
    assert len(reference.time_s) == 400 and "not 'Seconds'" in reference.time_choice
    utc_start_s = start_epoch_s({"start_time": params.start_utc})
    start = utc_start_s if log_start_known else start_epoch_s(log.metadata)
    aligned = align_reference(reference, log.fixes.time_s, log.fixes.speed_kmh, start)
    assert aligned.how == ("log_start_zone" if log_start_known else "search")
    assert abs(aligned.offset_s - (utc_start_s + 7200.0 + 7.3)) <= 0.1
    score = score_against_reference(log.fixes.time_s, log.fixes.speed_kmh, aligned.speed_kmh, None)
    assert score.drive.epochs >= 80 and score.drive.rmse_kmh < 1.0
    # the elapsed column instead: no absolute clock, the whole overlap searched
    elapsed = read_reference(can_path, parse_reference_columns("time=seconds"))
    assert elapsed.clock == "seconds"
    aligned = align_reference(elapsed, log.fixes.time_s, log.fixes.speed_kmh, start)
    assert aligned.how == "search" and abs(aligned.offset_s - 15.0) <= 0.1


def test_inputs_note_the_time_column_chosen_and_pass_the_columns(tmp_path):
    from gpsg_viz.cli import inputs
    from gpsg_viz.cli.output import Session

    path = _write(tmp_path, "Time,Seconds,Speed (MPH)\n2023-11-14T22:13:20Z,0,10\n")
    session = Session()
    assert inputs.read_reference(session, path).time_column == "Time"
    assert session.notes == [f"{path}: " + read_reference(path).time_choice]
    session = Session()
    assert inputs.read_reference(session, path, "time=Seconds").time_column == "Seconds"
    assert session.notes == []


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--reference-columns", "time=Seconds"], "needs --reference"),
        (["--reference", "REF", "--reference-columns", "time"], "expected ROLE=NAME"),
    ],
)
def test_reference_columns_refused_before_any_work(tmp_path, args, needle):
    from conftest import SAMPLE, run_cli

    ref = _write(tmp_path, "Time,Speed (MPH)\n2023-11-14T22:13:20Z,10\n")
    for command in ("replay", "compare"):
        result = run_cli(command, SAMPLE, *[ref if a == "REF" else a for a in args])
        assert result.exit_code == 2 and needle in result.stderr
        assert "--reference-columns" in result.stderr and "Traceback" not in result.output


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


def test_the_alignment_is_said_by_replay_and_compare_and_in_the_run_tab(tmp_path):
    """The offset, how it was found, the correlation and GPS against the reference: once
    only in --json; now a line of replay's and of compare's output and a row of /header."""
    import rrd
    from conftest import run_cli

    from gpsg_viz.simulate import DriveParams, simulate_drive
    from gpsg_viz.simulate.native_writer import write_native_log

    params = DriveParams(seed=11, duration_s=150.0, gps_lag_s=0.0, start_utc="2018-04-08T08:31:00")
    log_path, can_path = tmp_path / "drive.log", tmp_path / "can.csv"
    write_native_log(log_path, simulate_drive(params), params)
    _can_export(can_path, params, clock_error_s=7.3, zone_s=7200.0, lead_s=15.0)
    out = tmp_path / "out.rrd"
    replayed = run_cli("replay", log_path, "--reference", can_path, "--save", out)
    assert replayed.exit_code == 0, replayed.stderr
    (line,) = [x for x in replayed.stderr.splitlines() if x.startswith("reference can.csv")]
    # 08:31:00 UTC is 10:31:00 on a clock 2 h east of UTC, and 7.3 s fast
    assert "(plain): the log's start at 2018-04-08T10:31:07.3" in line
    # the native log has no start time: the whole overlap was searched
    assert float(line.split("(found by search, r = ")[1].split(")")[0]) >= 0.99
    rmse = float(line.split("GPS against it ")[1].split(" km/h")[0])
    assert 0.0 < rmse < 1.0
    header = rrd.texts(out, "/header", "TextDocument:text", static=True)[0]
    assert line.split("reference ", 1)[1] in header
    compared = run_cli("compare", log_path, "--reference", can_path, "--outage", "60:90")
    assert compared.exit_code == 0, compared.stderr
    assert line in compared.stdout.splitlines()
