"""The CSV-export reader: columns by name, units, sample-and-hold fixes, epochs, gaps, bad rows."""

from __future__ import annotations

import csv
import datetime as dt
import random
import re
from pathlib import Path

import numpy as np
import pytest
from faults import damage

from gpsg_viz.errors import ConfigError, LogFormatError
from gpsg_viz.logs import gnsslogger
from gpsg_viz.logs.assemble import assign_epochs
from gpsg_viz.logs.csv import reader as csv_export
from gpsg_viz.logs.csv.reader import read_csv
from gpsg_viz.logs.gaps import fill_gaps
from gpsg_viz.logs.model import Fixes

DATA = Path(__file__).resolve().parent / "data"
EXCERPT = DATA / "iphone_trip2_excerpt.csv"
GNSS_SAMPLE = DATA / "gnsslogger_sample.txt"
SHARED_IPHONE = Path(__file__).resolve().parents[2] / "shared" / "data" / "ikhyd_iphone_car"
NATIVE = (
    "# format: gpsg-native/1\n"
    "$PGACC,0,0,64,1000*55\n"
    "$GPRMC,080000.00,A,2446.8000,N,12100.0000,E,0.00,90.0,010309,,,A*5A\n"
    "$PGACC,0,0,64,2000*56\n"
)


def write(tmp_path: Path, text: str | bytes, name: str = "log.csv") -> Path:
    path = tmp_path / name
    path.write_bytes(text.encode() if isinstance(text, str) else text)
    return path


def csv_text(header: str, rows: list[str]) -> str:
    return header + "\n" + "".join(row + "\n" for row in rows)


def check_epoch_rule(fix_t: np.ndarray, sample_t: np.ndarray, epoch: np.ndarray) -> None:
    """t_(k-1) < t <= t_k for every sample, 0 at/before the first fix, n after the last."""
    n = fix_t.size
    for t, k in zip(sample_t.tolist(), epoch.tolist(), strict=True):
        if k == 0:
            assert t <= fix_t[0]
        elif k == n:
            assert t > fix_t[-1]
        else:
            assert fix_t[k - 1] < t <= fix_t[k]


# ---- the committed excerpt of the real iPhone log -------------------------------------------


def excerpt_rows() -> tuple[list[str], list[list[str]]]:
    with EXCERPT.open(encoding="utf-8") as handle:
        rows = list(csv.reader(handle))
    return [name.strip() for name in rows[0]], rows[1:]


def iphone_seconds(text: str) -> float:
    moment = dt.datetime.strptime(text.strip(), "%d-%b-%Y %H:%M:%S.%f")
    return (moment - dt.datetime(1970, 1, 1)).total_seconds()


def test_excerpt_fixes_are_the_rows_where_gps_changes():
    header, rows = excerpt_rows()
    col = {name: header.index(name) for name in ("Speed(m/s)", "Lat", "Long", "Alt(m)")}
    gps = [tuple(r[i].strip() for i in col.values()) for r in rows]
    changes = [i for i in range(1, len(rows)) if gps[i] != gps[i - 1]]
    log = read_csv(EXCERPT)
    # the values of row 0 were held from before the log and change 5 rows (0.18 s) later
    assert changes[0] == 5 and "leading_hold" in log.metadata
    assert len(log.fixes) == len(changes)
    assert log.fixes.valid.all()
    assert log.fixes.line.tolist() == [i + 2 for i in changes]  # 1-based, after the header
    times = np.array([iphone_seconds(r[0]) for r in rows])
    t0 = times[changes[0]]
    np.testing.assert_allclose(log.fixes.time_s, times[changes] - t0, atol=1e-6)
    speed = np.array([float(rows[i][col["Speed(m/s)"]]) for i in changes]) * 3.6
    np.testing.assert_allclose(log.fixes.speed_kmh, speed)
    lat = [float(rows[i][col["Lat"]]) for i in changes]
    np.testing.assert_allclose(log.fixes.lat_deg, lat)
    assert np.isnan(log.fixes.course_deg).all()  # TrueHeading is the compass, not a GPS course
    assert log.fixes.speed_kmh.max() == pytest.approx(7.29 * 3.6)


def test_excerpt_samples_are_every_row_in_counts_of_one_64th_g():
    header, rows = excerpt_rows()
    log = read_csv(EXCERPT)
    assert len(log.accel) == len(rows) == 400
    assert (
        log.counts_per_g == 64.0 and log.forward_axis == "auto"
    )  # a phone log says nothing of its mount
    g = np.array([[float(r[header.index(f"accel{a}(g)")]) for a in "XYZ"] for r in rows])
    np.testing.assert_allclose(log.accel.counts, g * 64.0)
    times = np.array([iphone_seconds(r[0]) for r in rows])
    first_fix = times[5]
    np.testing.assert_allclose(log.accel.time_s, times - first_fix, atol=1e-6)
    check_epoch_rule(log.fixes.time_s, log.accel.time_s, log.accel.epoch)
    # by hand: rows 0-5 are at or before the first fix (row 5 is on it), row 6 opens epoch 1,
    # row 30 carries the second fix and closes epoch 1, row 31 opens epoch 2
    assert log.accel.epoch[:7].tolist() == [0, 0, 0, 0, 0, 0, 1]
    assert log.accel.epoch[30] == 1 and log.accel.epoch[31] == 2
    assert log.accel.epoch[-1] == len(log.fixes)  # after the last fix
    md = log.metadata
    assert md["accel_unit"] == "g (header)" and md["accel_columns"] == "gravity included"
    assert md["speed_unit"] == "m/s (header)"
    assert "ax='accelX(g)'" in md["columns"] and "speed='Speed(m/s)'" in md["columns"]
    assert md["gps_gaps"] == "none" and md["start_time"] == "2019-05-24T18:08:41.197"
    assert log.diagnostics == () and log.lines_read == 401


def test_excerpt_with_the_compass_as_course_and_other_counts_per_g():
    log = read_csv(EXCERPT, columns={"course": "TrueHeading"}, counts_per_g=1000)
    assert np.isfinite(log.fixes.course_deg).all()
    assert log.counts_per_g == 1000
    assert log.accel.counts[0, 2] == pytest.approx(-1.0334 * 1000)


@pytest.mark.skipif(not SHARED_IPHONE.is_dir(), reason="../shared/data/ikhyd_iphone_car absent")
@pytest.mark.parametrize(
    ("name", "fixes", "samples", "max_speed_ms"),
    [("trip2_with_obd.csv", 137, 3542, 13.11), ("sample_trip.csv", 185, 4776, 12.36)],
)
def test_real_iphone_logs(name, fixes, samples, max_speed_ms):
    path = SHARED_IPHONE / name
    assert csv_export.sniff(path.read_bytes()[:65536])
    log = read_csv(path)
    assert (len(log.fixes), len(log.accel)) == (fixes, samples)
    assert log.diagnostics == ()
    assert log.metadata["gps_gaps"] == "none"
    assert float(log.metadata["sample_rate_hz"]) == pytest.approx(25.6, abs=0.2)
    assert float(log.metadata["gps_rate_hz"]) == pytest.approx(1.0, abs=0.02)
    assert np.nanmax(log.fixes.speed_kmh) == pytest.approx(max_speed_ms * 3.6)
    assert np.nanmin(log.fixes.speed_kmh) == 0.0
    steps = np.diff(log.fixes.time_s)
    assert steps.min() > 0.85 and steps.max() < 1.15  # one fix per second, none spurious
    # gravity shows on -z (the phone lies flat): about -64 counts
    assert np.median(log.accel.counts[:, 2]) == pytest.approx(-64.0, abs=2.0)
    check_epoch_rule(log.fixes.time_s, log.accel.time_s, log.accel.epoch)


# ---- hand-made files -------------------------------------------------------------------------


def test_sample_and_hold_gives_one_fix_per_change(tmp_path):
    rows = []
    speed = {0: 5.0, 1: 5.0, 2: 6.0, 3: 6.0, 4: 6.0, 5: 6.0}  # value held from second s on
    lat = {0: 10.0, 1: 10.0, 2: 10.0, 3: 10.0001, 4: 10.0001, 5: 10.0001}
    alt = {0: 1.0, 1: 1.5, 2: 1.5, 3: 1.5, 4: 1.5, 5: 2.0}
    for k in range(24):  # 4 rows per second: the GPS part changes on whole seconds only
        t = k * 0.25
        s = int(t)
        rows.append(f"{t:.2f},0.1,0.0,1.0,{speed[s]},{lat[s]},20.0,{alt[s]}")
    path = write(tmp_path, csv_text("Time (s),ax (g),ay (g),az (g),Speed (mph),lat,lon,alt", rows))
    log = read_csv(path)
    # changes: second 1 (alt), 2 (speed), 3 (lat), 5 (alt); second 4 repeats second 3
    # 4 s -> no change, so 3 -> 5 is a 2 s interval: a gap of the 1 s median, filled
    assert log.fixes.time_s.tolist() == [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]
    assert log.fixes.valid.tolist() == [True, True, True, True, False, True]
    assert log.fixes.line.tolist() == [2, 6, 10, 14, 0, 22]
    mph = 1.609344
    np.testing.assert_allclose(
        log.fixes.speed_kmh[[0, 1, 2, 3, 5]], np.array([5, 5, 6, 6, 6]) * mph
    )
    assert log.metadata["speed_unit"] == "mph (header)"
    assert log.metadata["gps_gaps"] == "1 gap, 2 s, 1 invalid fixes inserted"
    assert "leading_hold" not in log.metadata  # the first hold lasts a whole interval
    np.testing.assert_allclose(log.accel.counts[0], [6.4, 0.0, 64.0])


def test_rows_with_empty_gps_cells_carry_samples_only(tmp_path):
    header = "timestamp_ms,AccelX (m/s^2),AccelY (m/s^2),AccelZ (m/s^2),speed_kmh,course"
    rows = [
        "1000,0,0,9.81,,",  # samples before any fix -> epoch 0
        "1500,0.981,0,9.81,,",
        "2000,0,0,9.81,36.0,90",  # fix 0 (its own sample is at the fix: epoch 0)
        "2500,0,0,9.81,,",  # epoch 1
        "3000,0,0,9.81,36.0,91",  # fix 1 with the same speed: new fix after blank cells
        "3000.5,0,0,9.81,,",  # epoch 2 = len(fixes) (after the last fix)
        "3000.75,,,,,",  # neither: skipped with a diagnostic
    ]
    log = read_csv(write(tmp_path, csv_text(header, rows)))
    assert log.fixes.time_s.tolist() == [0.0, 1.0]
    assert log.fixes.speed_kmh.tolist() == [36.0, 36.0]
    assert log.fixes.course_deg.tolist() == [90.0, 91.0]
    assert log.accel.time_s.tolist() == [-1.0, -0.5, 0.0, 0.5, 1.0, 1.0005]
    assert log.accel.epoch.tolist() == [0, 0, 0, 1, 1, 2]
    np.testing.assert_allclose(log.accel.counts[1], [6.4, 0.0, 64.0])
    assert log.metadata["accel_unit"] == "m/s^2 (header)"
    assert log.metadata["speed_unit"] == "km/h (column name)"
    assert log.metadata["time_column"] == "number in ms (unit from header)"
    assert [(d.line, d.reason) for d in log.diagnostics] == [(8, "no accelerometer or GPS values")]


def test_negative_speed_is_an_invalid_fix(tmp_path):
    rows = [f"{t},0,0,1,{s},41.5,-91.5" for t, s in ((0, 2.0), (1, -1), (2, 3.0), (3, "nan"))]
    log = read_csv(write(tmp_path, csv_text("time,accelX,accelY,accelZ,speed,lat,lon", rows)))
    assert log.fixes.valid.tolist() == [True, False, True, False]
    assert np.isnan(log.fixes.speed_kmh[[1, 3]]).all()
    assert log.fixes.lat_deg.tolist() == [41.5] * 4  # the position of an invalid fix is kept
    assert log.metadata["speed_unit"] == "m/s (assumed)"
    assert log.metadata["accel_unit"].startswith("g (guessed")


def test_implausible_fixes_are_epochs_without_gps(tmp_path):
    # the same rules as the native reader: a speed over 500 km/h, a jump no car makes
    rows = [f"{t},0,0,1,{s},{lat},-91.5" for t, s, lat in (
        (0, 10, 41.5), (1, 10, 41.5001), (2, 150, 41.5002), (3, 10, 42.5), (4, 10, 41.5004),
        (5, 10, 41.5005),
    )]  # fmt: skip
    log = read_csv(write(tmp_path, csv_text("time,accelX,accelY,accelZ,speed,lat,lon", rows)))
    assert log.fixes.valid.tolist() == [True, True, False, False, True, True]
    assert np.isnan(log.fixes.speed_kmh[[2, 3]]).all() and np.isnan(log.fixes.lat_deg[[2, 3]]).all()
    assert [(d.line, d.reason) for d in log.diagnostics] == [
        (4, "speed 540 km/h is not within 0-500: taken as no fix"),
        (5, "position jumps 111.2 km in 2 s: taken as no fix"),  # from the last valid fix
    ]
    assert log.metadata["fixes_valid"] == "4"
    assert len(log.fixes) == 6 and len(log.accel) == 6  # kept as epochs, samples and all


def test_the_held_first_row_takes_its_altitude_with_it():
    # the first row's GPS values were held from before the log; its altitude went with the
    # next fix (one fix off) before the rules were one
    log = read_csv(EXCERPT)
    assert "leading_hold" in log.metadata
    header, rows = excerpt_rows()
    alt, line = header.index("Alt(m)"), int(log.fixes.line[0])
    assert log.fixes.alt_m[0] == pytest.approx(float(rows[line - 2][alt]))
    assert log.fixes.alt_m[0] != pytest.approx(float(rows[0][alt]))


def test_duplicate_and_unsorted_fix_times(tmp_path):
    rows = ["0,0,0,1,1", "2,0,0,1,3", "1,0,0,1,2", "1,0,0,1,9", "3,0,0,1,4"]
    log = read_csv(write(tmp_path, csv_text("t,ax,ay,az,speed", rows)))
    assert log.fixes.time_s.tolist() == [0.0, 1.0, 2.0, 3.0]
    np.testing.assert_allclose(log.fixes.speed_kmh, np.array([1, 2, 3, 4]) * 3.6)
    assert [(d.line, d.reason) for d in log.diagnostics] == [
        (5, "fix at the same time as an earlier fix: dropped (line 4)")
    ]
    assert log.metadata["fixes_out_of_order"].startswith("1")
    assert log.accel.time_s.tolist() == [0, 1, 1, 2, 3]  # samples sorted by time too


def test_gravity_removed_columns_only_when_no_others(tmp_path):
    both = "time,accelX(g),accelY(g),accelZ(g),accelUserX(g),accelUserY(g),accelUserZ(g),speed"
    rows = [f"{t},0.1,0.2,-1.0,0.5,0.6,0.7,1" for t in range(3)]
    log = read_csv(write(tmp_path, csv_text(both, rows)))
    assert log.metadata["accel_columns"] == "gravity included"
    np.testing.assert_allclose(log.accel.counts[0], [6.4, 12.8, -64.0])
    user = "time,accelUserX(g),accelUserY(g),accelUserZ(g),speed"
    rows = [f"{t},0.5,0.25,0.75,1" for t in range(3)]
    log = read_csv(write(tmp_path, csv_text(user, rows)))
    assert log.metadata["accel_columns"] == "gravity removed"
    np.testing.assert_allclose(log.accel.counts[0], [32.0, 16.0, 48.0])
    rows = [f"{t},0.5,0.25,0.75,1" for t in range(3)]
    log = read_csv(
        write(tmp_path, csv_text("time,linear_acceleration_x,lin_y,lz,speed", rows)),
        columns={"ay": "lin_y", "az": "lz"},
        accel_unit="m/s^2",
    )
    np.testing.assert_allclose(log.accel.counts[0], np.array([0.5, 0.25, 0.75]) / 9.81 * 64)


def test_columns_option_maps_any_header(tmp_path):
    rows = [f"{t}; {t * 0.1:.1f}; 0; 1; 10" for t in range(4)]
    path = write(tmp_path, csv_text("when; fwd; side; up; v", rows))
    with pytest.raises(LogFormatError, match="no time, ax, ay, az, speed column"):
        read_csv(path)
    mapping = {"time": "when", "ax": "fwd", "ay": "side", "az": "up", "speed": "v"}
    log = read_csv(path, columns=mapping, speed_unit="knots", accel_unit="g")
    assert log.fixes.speed_kmh.tolist() == [18.52]  # held all along: one fix
    assert log.accel.counts[:, 0].tolist() == pytest.approx([0, 6.4, 12.8, 19.2])
    assert log.metadata["speed_unit"] == "knots (option)"
    assert log.metadata["delimiter"] == "';'"
    with pytest.raises(ConfigError, match="not in the header"):
        read_csv(path, columns={**mapping, "lat": "latitude"})
    with pytest.raises(ConfigError, match="unknown column role"):
        read_csv(path, columns={"speedy": "v"})
    with pytest.raises(ConfigError, match="speed_unit"):
        read_csv(path, columns=mapping, speed_unit="furlongs/fortnight")
    with pytest.raises(ConfigError, match="accel_unit"):
        read_csv(path, columns=mapping, accel_unit="N")
    with pytest.raises(ConfigError, match="counts_per_g"):
        read_csv(path, columns=mapping, counts_per_g=0)


@pytest.mark.parametrize(
    ("times", "expected", "kind"),
    [
        (
            ["2024-03-01T10:00:00Z", "2024-03-01T10:00:01.5Z", "2024-03-01T11:00:03+01:00"],
            [0.0, 1.5, 3.0],
            "ISO-8601",
        ),
        (["1709287200", "1709287201", "1709287202.25"], [0.0, 1.0, 2.25], "number in s"),
        (["1709287200000", "1709287200500", "1709287201000"], [0.0, 0.5, 1.0], "number in ms"),
        (["23:59:59.5", "00:00:00.250", "00:00:01"], [0.0, 0.75, 1.5], "wall clock %H:%M:%S.%f"),
        (
            ["05/24/2019 18:11:23", "05/24/2019 18:11:24", "05/24/2019 18:11:26"],
            [0.0, 1.0, 3.0],
            "wall clock %m/%d/%Y %H:%M:%S",
        ),
    ],
)
def test_time_formats(tmp_path, times, expected, kind):
    """Each row is a fix (the speed changes); times after the first are relative to it."""
    rows = [f"{t},0,0,1,{i}" for i, t in enumerate(times)]
    log = read_csv(write(tmp_path, csv_text("time,ax,ay,az,speed", rows)))
    np.testing.assert_allclose(log.fixes.time_s, expected, atol=1e-9)
    assert log.diagnostics == ()
    assert log.metadata["time_column"].startswith(kind)


def test_bad_rows_are_skipped_with_line_numbers(tmp_path):
    header = "time,ax,ay,az,speed,lat,lon,note"
    good = [f"{t},0,0,1,{t},41.5,-91.5,ok" for t in range(5)]
    lines = [
        header.encode(),
        good[0].encode(),
        b"0.5,0,0,1,0",  # 3: too few fields
        b"0.6,x,0,1,0,41.5,-91.5,ok",  # 4: accel not a number
        good[1].encode(),
        b"1.5,0,0,nan,1,41.5,-91.5,ok",  # 6: NaN accel
        b"1.6,0,0,1,fast,41.5,-91.5,ok",  # 7: speed not a number
        b"yesterday,0,0,1,1,41.5,-91.5,ok",  # 8: time unreadable
        b"1.7,0,\xff\xfe,1,1,41.5,-91.5,ok",  # 9: non-UTF-8 in a used column
        b"1.8,0,0,1,1,41.5,-91.5,caf\xe9",  # 10: non-UTF-8 in an unused column: fine
        b"1.9,0,0\x00,1,1,41.5,-91.5,ok",  # 11: NUL byte
        b"",  # 12: blank
        b"2.0,0,0,1,1,41.5,-91.5,ok,extra",  # 13: too many fields
        b",0,0,1,1,41.5,-91.5,ok",  # 14: empty time
        good[2].encode(),
        b'2.5,"0,0",1,2,41.5,-91.5,ok',  # 16: quoted comma -> 7 fields
        good[3].encode(),
        good[4].encode(),
    ]
    log = read_csv(write(tmp_path, b"\r\n".join(lines) + b"\r\n"))  # CRLF line ends
    reasons = {d.line: d.reason for d in log.diagnostics}
    assert sorted(reasons) == [3, 4, 6, 7, 8, 9, 11, 13, 14, 16]
    assert reasons[3] == "row has the wrong number of fields (5, the header has 8)"
    assert reasons[4] == "accelerometer value is not a number ('ax': 'x')"
    assert reasons[6] == "accelerometer value is not a number ('az': 'nan')"
    assert reasons[7] == "speed is not a number ('speed': 'fast')"
    assert reasons[8].startswith("time is not readable ('yesterday'")
    assert reasons[9].startswith("accelerometer value is not a number ('ay'")
    assert reasons[11] == "NUL bytes in line"
    assert reasons[14] == "time is empty"
    assert log.fixes.time_s.tolist() == [0.0, 1.0, 2.0, 3.0, 4.0]
    assert log.accel.time_s.tolist() == [0.0, 1.0, 1.8, 2.0, 3.0, 4.0]
    assert log.lines_read == 18
    assert log.metadata["rows"] == "16 data rows, 6 used"


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"", "the file is empty"),
        (b"\n\n# just a comment\n", "no header row"),
        (b"time,ax,ay,az,speed\n", "no data rows after the header"),
        (b"time,ax,ay,az,speed\nx,y,z,w,v\nbad\n", "none of the 2 data rows could be used"),
        (b"time,ax,ay,az\n0,0,0,1\n", "no speed column"),
        (b"time,speed,lat\n0,1,2\n", "no ax, ay, az column"),
        (b"time,ax,ay,az,speed\n0,0,0,1,\n1,0,0,1,\n", "no GPS fix"),
        (b"time,ax,ay,az,speed\n0,,,,1\n1,,,,2\n", "no accelerometer sample"),
        (b"\x00\x01\x02\xff\xfe garbage without any delimiter", "not a CSV export"),
        (NATIVE.encode(), "not a CSV export"),
    ],
)
def test_unusable_files_raise_log_format_error(tmp_path, content, message):
    with pytest.raises(LogFormatError, match=message):
        read_csv(write(tmp_path, content))


def test_other_formats_raise_log_format_error():
    with pytest.raises(LogFormatError):
        read_csv(GNSS_SAMPLE)


def test_no_exception_escapes_on_damaged_files(tmp_path):
    """Random damage to the excerpt: the reader returns a Log or raises LogFormatError."""
    original = EXCERPT.read_bytes()[:20000]
    rng = random.Random(11)
    for trial in range(40):
        data = bytearray(
            damage(original, rng, (b",", b"\n", b"nan", b"\x00", b'"', b"-1", b"\xc3"), max_cut=200)
        )
        path = write(tmp_path, bytes(data), f"damaged{trial}.csv")
        try:
            log = read_csv(path)
        except LogFormatError:
            continue
        check_epoch_rule(log.fixes.time_s, log.accel.time_s, log.accel.epoch)
        assert all(d.line >= 1 for d in log.diagnostics)


# ---- shared timeline helpers -----------------------------------------------------------------


def fixes_at(times: list[float]) -> Fixes:
    n = len(times)
    return Fixes(
        time_s=np.array(times, dtype=float),
        valid=np.ones(n, dtype=bool),
        speed_kmh=np.arange(n, dtype=float),
        course_deg=np.zeros(n),
        lat_deg=np.zeros(n),
        lon_deg=np.zeros(n),
        line=np.arange(1, n + 1),
    )


def test_fill_gaps_counts_and_spacing():
    # median 1 s; gaps: 1.4 (no), 1.6 (1 inserted), 2.6 (2), 10 (9)
    times = [0, 1, 2, 3, 4.4, 5.4, 7.0, 8, 10.6, 11.6, 12.6, 22.6, 23.6]
    filled, report = fill_gaps(fixes_at(times))
    assert (report.n_gaps, report.inserted) == (3, 12)
    assert report.gap_s == pytest.approx(1.6 + 2.6 + 10.0)
    inserted = filled.time_s[~filled.valid]
    expected = [6.2, 8 + 2.6 / 3, 8 + 5.2 / 3, *np.arange(13.6, 22.5, 1.0)]
    np.testing.assert_allclose(inserted, expected)
    assert np.isnan(filled.speed_kmh[~filled.valid]).all()
    assert (filled.line[~filled.valid] == 0).all()
    np.testing.assert_array_equal(filled.time_s[filled.valid], times)
    assert filled.speed_kmh[filled.valid].tolist() == list(range(len(times)))
    assert report.describe() == "3 gaps, 14.2 s, 12 invalid fixes inserted"


def test_assign_epochs_boundaries():
    fix_t = np.array([0.0, 1.0, 2.0])
    samples = np.array([-1.0, 0.0, 1e-9, 1.0, 1.5, 2.0, 2.0 + 1e-9, 5.0])
    assert assign_epochs(fix_t, samples).tolist() == [0, 0, 1, 1, 2, 2, 3, 3]


def test_sniffers_claim_only_their_own_format():
    excerpt_head = EXCERPT.read_bytes()[:65536]
    gnss_head = GNSS_SAMPLE.read_bytes()[:65536]
    native_head = NATIVE.encode()
    assert csv_export.sniff(excerpt_head)
    assert not csv_export.sniff(gnss_head)
    assert not csv_export.sniff(native_head)
    assert not gnsslogger.sniff(excerpt_head)
    assert not csv_export.sniff(b"")
    assert not csv_export.sniff(b"time,speed\n0,1\n")  # no accelerometer columns
    assert csv_export.sniff(
        b"# exported\nloggingTime(txt),accelerometerAccelerationX(G),"
        b"accelerometerAccelerationY(G),accelerometerAccelerationZ(G)\n"
    )


def test_time_format_option(tmp_path):
    rows = ["20240301-100000,0,0,1,1", "20240301-100002,0,0,1,2", "20240301-100001,0,0,1,3"]
    path = write(tmp_path, csv_text("stamp,ax,ay,az,speed", rows))
    log = read_csv(path, columns={"time": "stamp"}, time_format="%Y%m%d-%H%M%S")
    assert log.fixes.time_s.tolist() == [0.0, 1.0, 2.0]
    assert log.fixes.speed_kmh.tolist() == pytest.approx([3.6, 10.8, 7.2])
    assert log.metadata["time_column"] == "wall clock %Y%m%d-%H%M%S"
    rows = ["5,0,0,1,1", "6,0,0,1,2", "7,0,0,1,3"]
    log = read_csv(write(tmp_path, csv_text("time,ax,ay,az,speed", rows)), time_format="ms")
    assert log.fixes.time_s.tolist() == [0.0, 0.001, 0.002]
    assert log.metadata["time_column"] == "number in ms (unit from option)"


# ---- the gyroscope and the attitude ------------------------------------------------------------


def test_excerpt_gyroscope_and_attitude_are_every_row():
    """The iPhone's gyroX/Y/Z(rad/s) as written, at the rows' times; its Roll/Pitch/Yaw a
    Core Motion attitude whose up is where the accelerometer reads -1 g (iOS's sign)."""
    header, rows = excerpt_rows()
    log = read_csv(EXCERPT)
    gyro = np.array([[float(r[header.index(f"gyro{a}(rad/s)")]) for a in "XYZ"] for r in rows])
    np.testing.assert_array_equal(log.gyro.rate_rad_s, gyro)
    np.testing.assert_array_equal(log.gyro.time_s, log.accel.time_s)
    assert log.gyro.source == "'gyroX(rad/s)', 'gyroY(rad/s)', 'gyroZ(rad/s)'"
    assert log.metadata["gyroscope_columns"].endswith("(rad/s: header)")
    assert len(log.attitude) == len(rows) and log.gyro.accel_sign == -1.0
    up = log.attitude.up()
    reading = log.accel.counts / np.linalg.norm(log.accel.counts, axis=1, keepdims=True)
    assert np.median(np.einsum("ij,ij->i", up, reading)) < -0.99  # flat, face up: -1 g on z


def test_the_attitude_follows_core_motion_on_the_shared_drive():
    """On a real iPhone drive the attitude's up agrees with the low-passed accelerometer
    (within a few degrees) and its yaw's change with the gyroscope's z rate: the order and
    signs of Core Motion's angles, read right."""
    path = SHARED_IPHONE / "trip2_with_obd.csv"
    if not path.is_file():
        pytest.skip("../shared/data/ikhyd_iphone_car absent")
    log = read_csv(path)
    kernel = np.ones(51) / 51
    smooth = np.stack([np.convolve(c, kernel, mode="same") for c in log.accel.counts.T], axis=1)
    smooth = smooth[100:-100] / np.linalg.norm(smooth[100:-100], axis=1, keepdims=True)
    angle = np.degrees(
        np.arccos(np.clip(-np.einsum("ij,ij->i", log.attitude.up()[100:-100], smooth), -1, 1))
    )
    assert np.median(angle) < 3.0
    with path.open(encoding="utf-8") as handle:
        yaw = np.unwrap([float(r[12]) for r in list(csv.reader(handle))[1:]])
    yaw_rate = np.gradient(yaw, log.gyro.time_s)
    assert np.corrcoef(yaw_rate, log.gyro.rate_rad_s[:, 2])[0, 1] > 0.95


SENSORLOG = (
    "loggingTime(txt),accelerometerAccelerationX(G),accelerometerAccelerationY(G),"
    "accelerometerAccelerationZ(G),locationSpeed(m/s),gyroRotationX(rad/s),"
    "gyroRotationY(rad/s),gyroRotationZ(rad/s),motionRotationRateX(deg/s),"
    "motionRotationRateY(deg/s),motionRotationRateZ(deg/s)"
)


def test_the_phone_bias_free_rate_comes_first_and_degrees_are_converted(tmp_path):
    rows = [
        f"2019-05-24 18:11:{s:02d}.000 +0000,0,0,-1,{s},0.5,0.5,0.5,{s},-90,180" for s in range(4)
    ]
    log = read_csv(write(tmp_path, csv_text(SENSORLOG, rows)))
    assert log.gyro.source.startswith("'motionRotationRateX(deg/s)'")
    np.testing.assert_allclose(log.gyro.rate_rad_s[:, 1:], [[-np.pi / 2, np.pi]] * 4)
    np.testing.assert_allclose(log.gyro.rate_rad_s[:, 0], np.radians(np.arange(4)))
    assert log.attitude is None and log.gyro.accel_sign is None  # no attitude: not said


def test_a_bad_gyroscope_cell_costs_that_reading_not_the_row(tmp_path):
    rows = [f"{t},0,0,1,{t},0.1,0.2,0.3" for t in range(6)]
    rows[2] = "2,0,0,1,2,0.1,abc,0.3"
    rows[3] = "3,0,0,1,3,0.1,,0.3"
    rows[4] = "4,0,0,1,4,0.1,200,0.3"
    log = read_csv(write(tmp_path, csv_text("time,ax,ay,az,speed,gyro_x,gyro_y,gyro_z", rows)))
    assert len(log.accel) == 6 and len(log.fixes) == 6  # the rows were used
    assert len(log.gyro) == 3
    assert [(d.line, d.reason) for d in log.diagnostics] == [
        (4, "gyroscope value is not a number ('gyro_y': 'abc'): not used"),
        (5, "gyroscope value is missing ('gyro_y': ''): not used"),
        (6, "gyroscope value is out of range ('gyro_y': '200'): not used"),
    ]
    header = "time,ax,ay,az,speed,gyro_x,gyro_y,gyro_z"
    empty = read_csv(write(tmp_path, csv_text(header, [f"{t},0,0,1,{t},,," for t in range(4)])))
    assert empty.gyro is None and empty.diagnostics == ()  # empty cells: no gyroscope at all


def test_columns_name_the_gyroscope_all_three_or_none(tmp_path):
    """gx, gy, gz name the gyroscope's columns (the x one's unit for all three, as found by
    name); one or two of them are refused; a header the file lacks is refused as for ax."""
    from gpsg_viz.errors import UsageError
    from gpsg_viz.logs import ReaderOptions, read_log

    header = "time,ax,ay,az,speed,GyrA (deg/s),GyrB,GyrC,gyro_x,gyro_y,gyro_z"
    rows = ["0,0,0,1,5,90,0.5,-1,7,7,7", "1,0,0,1,5,-180,0,2,7,7,7", "2,0,0,1,5,45,-0.25,0,7,7,7"]
    path = write(tmp_path, csv_text(header, rows))
    assert read_csv(path).gyro.source == "'gyro_x', 'gyro_y', 'gyro_z'"  # none named: by name
    mapping = {"gx": "GyrA", "gy": "GyrB", "gz": "GyrC"}
    log = read_csv(path, columns=mapping)
    by_hand = [  # deg/s * pi / 180
        [1.5707963267948966, 0.008726646259971648, -0.017453292519943295],
        [-3.141592653589793, 0.0, 0.03490658503988659],
        [0.7853981633974483, -0.004363323129985824, 0.0],
    ]
    np.testing.assert_allclose(log.gyro.rate_rad_s, by_hand, rtol=1e-14)
    np.testing.assert_array_equal(log.gyro.time_s, [0.0, 1.0, 2.0])
    assert log.metadata["gyroscope_columns"] == "'GyrA (deg/s)', 'GyrB', 'GyrC' (rad/s: header)"
    assert log.metadata["columns"].endswith("gx='GyrA (deg/s)', gy='GyrB', gz='GyrC'")
    assert log.metadata["columns_mapped"] == "gx, gy, gz"
    # no unit in the x header: rad/s, as for the columns found by name
    bare = write(tmp_path, csv_text("t,ax,ay,az,v,GyrA,GyrB,GyrC", ["0,0,0,1,5,0.5,-1,2"]), "b.csv")
    log = read_log(bare, options={"columns": {**mapping, "time": "t", "speed": "v"}})
    np.testing.assert_array_equal(log.gyro.rate_rad_s, [[0.5, -1.0, 2.0]])
    assert log.metadata["gyroscope_columns"].endswith("(rad/s: assumed radians)")
    # one or two of three: refused, in one line
    message = "the gyroscope needs all three of gx, gy, gz (given only gx)"
    with pytest.raises(ConfigError, match=re.escape(f"columns: {message}")):
        read_csv(path, columns={"gx": "GyrA"})
    with pytest.raises(UsageError) as err:
        read_log(path, options=ReaderOptions.from_cli(columns="gx=GyrA,gz=GyrC"))
    assert err.value.option == "--columns"
    assert str(err.value) == f"--columns: {message.replace('only gx', 'only gx, gz')}"
    # a header the file lacks: as for any role
    with pytest.raises(UsageError, match="'Nope' for 'gz' is not in the header") as err:
        read_log(path, options=ReaderOptions.from_cli(columns="gx=GyrA,gy=GyrB,gz=Nope"))
    assert err.value.option == "--columns" and err.value.path == str(path)
    with pytest.raises(ConfigError, match="'Nope' for 'gz' is not in the header"):
        read_csv(path, columns={**mapping, "gz": "Nope"})


def test_a_header_the_file_lacks_names_the_closest_few_not_all_30():
    """A phone export has 30 columns: the error line names its size and the few nearest."""
    from gpsg_viz.errors import UsageError
    from gpsg_viz.logs import ReaderOptions, read_log

    def message(gz: str) -> str:
        options = ReaderOptions.from_cli(columns=f"gx=gyroX,gy=gyroY,gz={gz}")
        with pytest.raises(UsageError) as err:
            read_log(EXCERPT, options=options)
        return str(err.value)

    closest = "'gyroZ(rad/s)', 'gyroY(rad/s)', 'gyroX(rad/s)'"  # compared as looked up: no unit
    assert message("gyro_w").endswith(
        f"column 'gyro_w' for 'gz' is not in the header (30 columns; closest: {closest})"
    )
    assert message("Nope").endswith(
        "column 'Nope' for 'gz' is not in the header (30 columns; none close to it)"
    )
    assert "calMagZ" not in message("gyro_w")  # not the whole header
