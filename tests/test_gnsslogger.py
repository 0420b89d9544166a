"""The GnssLogger reader, on the synthetic log of tests/data (make_gnsslogger_sample.py)."""

from __future__ import annotations

import random
from pathlib import Path

import numpy as np
import pytest
from conftest import script_module
from faults import damage

from gpsg_viz.errors import ConfigError, LogFormatError
from gpsg_viz.logs import gnsslogger
from gpsg_viz.logs.csv import reader as csv_export
from gpsg_viz.logs.gnsslogger import read_gnsslogger

DATA = Path(__file__).resolve().parent / "data"
SAMPLE = DATA / "gnsslogger_sample.txt"
CSV_EXCERPT = DATA / "iphone_trip2_excerpt.csv"
# the generator of the sample: its motion profile and constants are what the tests check
spec = script_module(DATA / "make_gnsslogger_sample.py")

NATIVE = (
    "# format: gpsg-native/1\n"
    "$PGACC,0,0,64,1000*55\n"
    "$GPRMC,080000.00,A,2446.8000,N,12100.0000,E,0.00,90.0,010309,,,A*5A\n"
    "$PGACC,0,0,64,2000*56\n"
)


@pytest.fixture(scope="module")
def log():
    return read_gnsslogger(SAMPLE)


@pytest.fixture(scope="module")
def lines() -> list[bytes]:
    return SAMPLE.read_bytes().split(b"\n")


def line_of(lines: list[bytes], text: str | bytes) -> int:
    """1-based number of the one line equal to `text`."""
    wanted = text.encode() if isinstance(text, str) else text
    hits = [i + 1 for i, line in enumerate(lines) if line == wanted]
    assert len(hits) == 1
    return hits[0]


def write(tmp_path: Path, text: str | bytes, name: str = "gnss_log.txt") -> Path:
    path = tmp_path / name
    path.write_bytes(text.encode() if isinstance(text, str) else text)
    return path


def test_sample_is_current(tmp_path, monkeypatch):
    """The committed log is what the generator writes."""
    monkeypatch.setattr(spec, "OUT", tmp_path / "again.txt")
    spec.main()
    assert (tmp_path / "again.txt").read_bytes() == SAMPLE.read_bytes()


def test_gps_fixes_become_epochs_with_the_outage_filled(log, lines):
    fixes = log.fixes
    assert fixes.time_s.tolist() == [float(s) for s in range(17)]
    real = [s in spec.GPS_SECONDS for s in range(17)]
    assert fixes.valid.tolist() == real  # 7 and 8 s: inserted for the outage
    assert (fixes.line[~fixes.valid] == 0).all()
    assert np.isnan(fixes.speed_kmh[~fixes.valid]).all()
    expected = [round(spec.speed_at(s), 2) * 3.6 for s in spec.GPS_SECONDS]
    np.testing.assert_allclose(fixes.speed_kmh[fixes.valid], expected)
    for second, line in zip(spec.GPS_SECONDS, fixes.line[fixes.valid].tolist(), strict=True):
        assert lines[line - 1].decode() == spec.fix_row("GPS", float(second), 3.0)
    # bearing only while moving; lat/lon as written
    moving = fixes.valid & (fixes.speed_kmh > 0.3)
    assert (fixes.course_deg[moving] == 90.0).all()
    assert np.isnan(fixes.course_deg[fixes.valid & ~moving]).all()
    assert fixes.lat_deg[0] == spec.LAT0 and fixes.lon_deg[-1] > spec.LON0
    assert log.metadata["gps_gaps"] == "1 gap, 3 s, 2 invalid fixes inserted"
    assert log.metadata["fixes_in_log"] == "15"


def test_samples_are_uncal_minus_bias_in_counts(log, lines):
    accel = log.accel
    assert len(accel) == 851  # the 50 Hz grid -0.5..16.5 s (the three bad rows are extra)
    assert (
        log.counts_per_g == 64.0 and log.forward_axis == "auto"
    )  # a phone log says nothing of its mount
    # parse the UncalAccel rows independently: the columns are fixed in this file
    rows = [line.split(b",") for line in lines if line.startswith(b"UncalAccel,")]
    good = [r for r in rows if len(r) == 9 and all(c[-1:].isdigit() for c in r[1:])]
    assert len(rows) - len(good) == 3  # too short, NaN, non-UTF-8
    values = np.array([[float(r[3 + i]) - float(r[6 + i]) for i in range(3)] for r in good])
    np.testing.assert_allclose(accel.counts, values / 9.81 * 64.0)
    elapsed = np.array([int(r[2]) for r in good])
    np.testing.assert_allclose(accel.time_s, (elapsed - spec.E0_NS) / 1e9, atol=1e-12)
    assert log.metadata["accel_source"] == "UncalAccel minus bias"
    assert log.metadata["time_base"].startswith("elapsedRealtimeNanos")
    assert float(log.metadata["sample_rate_hz"]) == pytest.approx(50.0)


def test_epochs_follow_the_rule_and_match_the_speed_changes(log):
    fix_t, t, epoch = log.fixes.time_s, log.accel.time_s, log.accel.epoch
    n = len(log.fixes)
    for ti, k in zip(t.tolist(), epoch.tolist(), strict=True):
        if k == 0:
            assert ti <= fix_t[0]
        elif k == n:
            assert ti > fix_t[-1]
        else:
            assert fix_t[k - 1] < ti <= fix_t[k]
    # by hand: the sample exactly on a fix closes that fix's epoch; the next opens the next
    on_fix = {round(x, 6): k for x, k in zip(t.tolist(), epoch.tolist(), strict=True)}
    assert on_fix[0.0] == 0 and on_fix[0.02] == 1
    assert on_fix[3.0] == 3 and on_fix[3.02] == 4
    assert on_fix[7.5] == 8  # inside the outage: an inserted epoch
    assert on_fix[-0.5] == 0 and on_fix[16.5] == n
    # the mean forward acceleration of each epoch integrates to the GPS speed change
    dv = []
    for k in range(1, n):
        mean_counts = log.accel.counts[epoch == k, 0].mean()
        dv.append(mean_counts * 9.81 / 64.0 * (fix_t[k] - fix_t[k - 1]))
    truth = np.diff([spec.speed_at(float(s)) for s in range(17)])
    np.testing.assert_allclose(dv, truth, atol=0.1)


def test_malformed_rows_have_diagnostics_with_line_numbers(log, lines):
    reasons = {d.line: d.reason for d in log.diagnostics}
    bad = spec.MALFORMED
    assert reasons.pop(line_of(lines, bad["bad_speed"])) == (
        "Fix speed is not a number ('SpeedMps': 'abc')"
    )
    assert reasons.pop(line_of(lines, bad["short_uncal"])) == (
        "UncalAccel row has too few fields (4, its header has 9)"
    )
    assert reasons.pop(line_of(lines, bad["nan_uncal"])) == (
        "UncalAccel value is not a number ('UncalAccelXMps2': 'NaN')"
    )
    assert reasons.pop(line_of(lines, spec.NON_UTF8)).startswith(
        "UncalAccel value is not a number ('UncalAccelXMps2'"
    )
    assert reasons.pop(line_of(lines, bad["garbage"])) == "not a GnssLogger row (no row type)"
    duplicate = spec.fix_row("GPS", float(spec.DUPLICATE_FIX_SECOND), 3.0).encode()
    first, second = [i + 1 for i, line in enumerate(lines) if line == duplicate]
    assert reasons.pop(second) == f"fix at the same time as an earlier fix: dropped (line {first})"
    assert reasons.pop(line_of(lines, bad["bad_pressure"])) == (
        "Pressure value is not a number ('pressure_hPa': 'n/a')"
    )
    assert reasons.pop(line_of(lines, bad["pressure_jump"])).startswith(
        "pressure jumps +83.19 m from the reading before (more than 50 m)"
    )
    assert reasons == {}  # nothing else: NMEA, Raw, Status, other providers are silent


def test_metadata_counts_what_was_skipped(log):
    md = log.metadata
    assert md["app"] == "GnssLogger v3.0.6.0, Android 13, Google Pixel 7"
    assert md["provider"] == "GPS (17 Fix rows)"
    assert md["providers_skipped"] == "FLP 17, NLP 5"
    assert md["nmea_rows"] == "30 (not parsed)"
    assert md["rows_ignored"] == "Accel 171, NMEA 30, OrientationDeg 17, Raw 34, Status 17"
    assert md["start_time"] == "2023-11-14T22:13:20.000Z"
    assert "speed='SpeedMps'" in md["columns"] and "bx='BiasXMps2'" in md["columns"]
    assert log.lines_read == len(SAMPLE.read_bytes().split(b"\n")) - 1


def test_pressure_rows_are_the_barometer_on_the_fixes_clock(log, lines):
    baro = log.barometer
    assert baro.source == "pressure"
    # 1 Hz rows 8 ms after each second; the stops (0-2 s, 14-16 s) repeat one value, kept once
    assert baro.time_s.tolist() == pytest.approx([0.008] + [s + 0.008 for s in range(3, 15)])
    # the height climbs GRADE of the distance driven (4 decimals of hPa: under 1 mm each)
    truth = [spec.GRADE * spec.distance_at(t) for t in baro.time_s.tolist()]
    np.testing.assert_allclose(baro.height_m, truth, atol=1e-3)
    assert baro.height_m[-1] == pytest.approx(spec.GRADE * 81.0, abs=1e-3)  # 81 m driven
    assert log.metadata["barometer"] == (
        "pressure 'pressure_hPa' (in hPa, column name), p0 100 kPa: 13 of 18 readings kept"
    )
    assert "pressure='pressure_hPa'" in log.metadata["columns"]
    utc = read_gnsslogger(SAMPLE, time_base="utc")  # the same times on the UTC clock
    np.testing.assert_allclose(utc.barometer.time_s, baro.time_s, atol=1e-9)


def test_pressure_rows_with_old_names_without_units_or_their_header(tmp_path):
    head = OLD_HEADER + "# Pressure,utcTimeMillis,Pressure\n"
    rows = [
        "Fix,gps,37.0,-122.0,5.0,2.5,3.0,1000000001000",
        "UncalAccel,7000000000,0.5,0.25,0.125,10.0,2.0,1.5,1000000001000",
        "Pressure,1000000001000,101.325",  # kPa, by its magnitude
        "Pressure,1000000001500,101.225",
        "Pressure,1000000001600,120.0",  # no road is that low: out of range
        "Fix,gps,37.0,-122.0,5.0,3.0,3.0,1000000002000",
    ]
    log = read_gnsslogger(write(tmp_path, head + "\n".join(rows) + "\n"))
    assert log.barometer.time_s.tolist() == [0.0, 0.5]
    # by hand: 44330.8 * (1 - (101.225 / 101.325) ** 0.190263) = 8.3275 m
    assert log.barometer.height_m.tolist() == pytest.approx([0.0, 8.3275], abs=1e-3)
    assert "(in kPa, guessed by magnitude)" in log.metadata["barometer"]
    assert [d.reason.split(" (")[0] for d in log.diagnostics] == ["pressure is out of range"]
    no_header = read_gnsslogger(write(tmp_path, OLD_HEADER + "\n".join(rows) + "\n", "b.txt"))
    assert no_header.barometer is None
    assert {d.reason for d in no_header.diagnostics} == {
        "Pressure row before any '# Pressure,...' header line"
    }
    without = read_gnsslogger(write(tmp_path, OLD_HEADER + rows[0] + "\n" + rows[1], "c.txt"))
    assert without.barometer is None


def test_options_provider_accel_and_time_base():
    flp = read_gnsslogger(SAMPLE, provider="fused")  # alias of FLP
    assert len(flp.fixes) == 17 and flp.fixes.valid.all()
    assert flp.metadata["providers_skipped"] == "GPS 17, NLP 5"
    nlp = read_gnsslogger(SAMPLE, provider="NLP")  # every 4 s
    assert nlp.fixes.time_s.tolist() == [0.0, 4.0, 8.0, 12.0, 16.0]
    with pytest.raises(LogFormatError, match=r"providers in the log: GPS 17, FLP 17, NLP 5"):
        read_gnsslogger(SAMPLE, provider="galileo-only")
    plain = read_gnsslogger(SAMPLE, accel="accel")
    assert len(plain.accel) == 171 and plain.metadata["accel_source"] == "Accel"
    assert plain.accel.counts[:, 2] == pytest.approx(64.0)
    utc = read_gnsslogger(SAMPLE, time_base="utc")
    assert utc.metadata["time_base"].startswith("UTC")
    # sensor wall clock runs 2 ms behind: the sample written "on" fix 3 now falls in epoch 3
    # still (2.998 s), the next one (3.018 s) in epoch 4
    t = utc.accel.time_s
    k = int(np.argmin(np.abs(t - 2.998)))
    assert t[k] == pytest.approx(2.998) and utc.accel.epoch[k] == 3
    for bad in ({"accel": "gyro"}, {"time_base": "gps"}, {"provider": ""}, {"counts_per_g": -1}):
        with pytest.raises(ConfigError):
            read_gnsslogger(SAMPLE, **bad)


def test_implausible_fixes_are_epochs_without_gps(tmp_path, lines):
    # the rules every format shares: a GPS fix at 600 m/s is kept as an epoch without GPS
    fix = next(i for i, line in enumerate(lines) if line.startswith(b"Fix,GPS,") and i > 60)
    fields = lines[fix].split(b",")
    fields[5] = b"600.0"  # SpeedMps
    damaged = [*lines[:fix], b",".join(fields), *lines[fix + 1 :]]
    log = read_gnsslogger(write(tmp_path, b"\n".join(damaged)))
    k = int(np.flatnonzero(log.fixes.line == fix + 1)[0])
    assert not log.fixes.valid[k] and np.isnan(log.fixes.speed_kmh[k])
    assert (fix + 1, "speed 2160 km/h is not within 0-500: taken as no fix") in [
        (d.line, d.reason) for d in log.diagnostics
    ]
    assert len(log.fixes) == len(read_gnsslogger(SAMPLE).fixes)


OLD_HEADER = """# Header Description:
# Version: v2.0.0.1 Platform: 10 Manufacturer: Google Model: Pixel 4
# Fix,Provider,Latitude,Longitude,Altitude,Speed,Accuracy,(UTC)TimeInMs
# UncalAccel,elapsedRealtimeNanos,BiasXMps2,BiasYMps2,BiasZMps2,\
UncalAccelZMps2,UncalAccelYMps2,UncalAccelXMps2,utcTimeMillis
# Accel,utcTimeMillis,elapsedRealtimeNanos,AccelXMps2,AccelYMps2,AccelZMps2
"""


def test_old_column_names_and_any_column_order(tmp_path):
    rows = [
        "Fix,gps,37.0,-122.0,5.0,2.5,3.0,1000000001000",
        "UncalAccel,7000000000,0.5,0.25,0.125,10.0,2.0,1.5,1000000001000",
        "NMEA,$GPGSA,A,3,01,02,03,,,,,,,,,,1.0,0.8,0.6*3C,1000000001500",
        "UncalAccel,7500000000,0.5,0.25,0.125,10.0,2.0,2.5,1000000001500",
        "Fix,network,37.1,-122.1,5.0,,30.0,1000000001700",
        "Fix,gps,37.0,-122.0,5.0,3.0,3.0,1000000002000",
        "Raw,these,fields,are,never,looked,at",
    ]
    log = read_gnsslogger(write(tmp_path, OLD_HEADER + "\n".join(rows) + "\n"))
    assert log.fixes.time_s.tolist() == [0.0, 1.0]
    assert log.fixes.speed_kmh.tolist() == [9.0, 10.8]
    assert np.isnan(log.fixes.course_deg).all()  # the old app writes no bearing
    # no elapsedRealtimeNanos on the fixes: UTC milliseconds for all
    assert log.metadata["time_base"].startswith("UTC")
    assert log.accel.time_s.tolist() == [0.0, 0.5]
    assert log.accel.epoch.tolist() == [0, 1]
    np.testing.assert_allclose(
        log.accel.counts, np.array([[1.0, 1.75, 9.875], [2.0, 1.75, 9.875]]) / 9.81 * 64
    )
    assert log.metadata["providers_skipped"] == "network 1"
    assert log.metadata["nmea_rows"] == "1 (not parsed)"
    assert log.metadata["app"] == "GnssLogger v2.0.0.1, Android 10, Google Pixel 4"
    assert log.diagnostics == ()


def test_rows_without_their_header_line(tmp_path):
    text = (
        "# Accel,utcTimeMillis,elapsedRealtimeNanos,AccelXMps2,AccelYMps2,AccelZMps2\n"
        "Fix,GPS,37.0,-122.0,5.0,2.5,3.0,,1000000001000\n"
        "Accel,1000000001000,5,0,0,9.81\n"
    )
    with pytest.raises(LogFormatError, match="no usable Fix row"):
        read_gnsslogger(write(tmp_path, text))


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"", "the file is empty"),
        (b"#\n# Header Description:\n#\n", "no Fix rows in the log"),
        (
            b"# Fix,Provider,LatitudeDegrees,LongitudeDegrees,SpeedMps,UnixTimeMillis\n"
            b"Fix,GPS,37,-122,1.0,1000\nFix,GPS,37,-122,1.0,2000\n",
            "no UncalAccel or Accel rows",
        ),
        (
            b"# Accel,utcTimeMillis,elapsedRealtimeNanos,AccelXMps2,AccelYMps2,AccelZMps2\n"
            b"Accel,1000,5,0,0,9.81\n",
            "no Fix rows in the log",
        ),
        (
            b"# Fix,Provider,LatitudeDegrees\nFix,GPS,37\n"
            b"# Accel,utcTimeMillis,AccelXMps2,AccelYMps2,AccelZMps2\nAccel,1000,0,0,9.81\n",
            "no usable Fix row",
        ),
        (bytes(range(256)) * 8, "no Fix rows in the log"),
        (NATIVE.encode(), "no Fix rows in the log"),
    ],
)
def test_unusable_files_raise_log_format_error(tmp_path, content, message):
    with pytest.raises(LogFormatError, match=message):
        read_gnsslogger(write(tmp_path, content))


def test_csv_export_is_not_a_gnsslogger_log():
    with pytest.raises(LogFormatError):
        read_gnsslogger(CSV_EXCERPT)


def test_no_exception_escapes_on_damaged_files(tmp_path):
    """Random damage: the reader returns a Log or raises LogFormatError, nothing else."""
    original = SAMPLE.read_bytes()[:40000]
    rng = random.Random(5)
    for trial in range(40):
        data = bytearray(
            damage(original, rng, (b",", b"\n", b"NaN", b"\x00", b"#", b"-1", b"\xc3"), max_cut=300)
        )
        try:
            log = read_gnsslogger(write(tmp_path, bytes(data), f"damaged{trial}.txt"))
        except LogFormatError:
            continue
        assert len(log.fixes) and len(log.accel)
        assert all(d.line >= 1 for d in log.diagnostics)


def test_sniffers_claim_only_their_own_format():
    head = SAMPLE.read_bytes()[:65536]
    assert gnsslogger.sniff(head)
    assert not csv_export.sniff(head)
    assert not gnsslogger.sniff(NATIVE.encode())
    assert not gnsslogger.sniff(CSV_EXCERPT.read_bytes()[:65536])
    assert not gnsslogger.sniff(b"")
    assert gnsslogger.sniff(OLD_HEADER.encode())
    assert gnsslogger.sniff(b"# \r\n# Header Description:\r\n")


@pytest.mark.parametrize("n_lines", [300, 500, 600])
def test_a_log_cut_short_with_a_barometer_replays(tmp_path, lines, n_lines):
    """Cut after 500 lines the sample has 7 fixes and 5 pressure readings: the barometer's
    delay fit (calibration/grade/barometer.py) paired 0 barometer intervals with 5 others at
    delays past the log's end (`ValueError: operands could not be broadcast`)."""
    from conftest import run_cli

    cut = write(tmp_path, b"\n".join(lines[:n_lines]) + b"\n", "cut.txt")
    log = read_gnsslogger(cut)
    baro = log.barometer
    assert baro is not None and baro.time_s.shape == baro.height_m.shape
    assert len(log.fixes) < 9  # fewer fix intervals than the delays searched (8 s at 1 Hz)
    result = run_cli("replay", cut, "--save", tmp_path / "out.rrd", "--start", "0")
    assert result.exit_code == 0, result.stderr
    assert "grade: baro" in result.stdout + result.stderr


def test_the_barometer_delay_of_fewer_intervals_than_delays_is_not_estimated():
    from gpsg_viz.calibration.grade.barometer import MAX_DELAY_S, estimate_baro_delay

    for n in range(0, int(MAX_DELAY_S) + 3):
        t = np.arange(n, dtype=np.float64)
        found = estimate_baro_delay(t, 20.0 + t, np.zeros(n), 0.1 * t, 64.0)
        assert np.isnan(found.delay_s) and found.pairs <= max(n - 1, 0)


# ---- the gyroscope ------------------------------------------------------------------------------

GYRO_HEADER = (
    b"# Gyro,utcTimeMillis,elapsedRealtimeNanos,GyroXRadPerSec,GyroYRadPerSec,GyroZRadPerSec"
)
UNCAL_GYRO_HEADER = (
    b"# UncalGyro,utcTimeMillis,elapsedRealtimeNanos,UncalGyroXRadPerSec,UncalGyroYRadPerSec,"
    b"UncalGyroZRadPerSec,DriftXRadPerSec,DriftYRadPerSec,DriftZRadPerSec"
)
GYRO_DRIFT = (0.002, -0.001, 0.0005)


def gyro_rate(elapsed_ns: int) -> tuple[float, float, float]:
    """The rates the rows below carry at a time: a slow wave per axis, rad/s."""
    t = elapsed_ns / 1e9
    return (round(0.01 * np.sin(t), 6), round(-0.02 * np.cos(t), 6), round(0.001 * t % 0.1, 6))


def with_gyro_rows(
    data: bytes, kinds: tuple[str, ...] = ("Gyro", "UncalGyro"), every: int = 1
) -> bytes:
    """The sample with a Gyro and/or UncalGyro row beside each UncalAccel row (its times;
    each `every`-th only), and their header lines after UncalAccel's."""
    out = []
    accel_rows = 0
    for line in data.split(b"\n"):
        out.append(line)
        if line.startswith(b"# UncalAccel,"):
            out += [GYRO_HEADER] * ("Gyro" in kinds) + [UNCAL_GYRO_HEADER] * ("UncalGyro" in kinds)
        elif line.startswith(b"UncalAccel,"):
            accel_rows += 1
            if (accel_rows - 1) % every:
                continue
            _, utc, elapsed = line.split(b",")[:3]
            rate = gyro_rate(int(elapsed))
            stamp = b"%s,%s" % (utc, elapsed)
            if "Gyro" in kinds:
                out.append(b"Gyro,%s,%.6f,%.6f,%.6f" % (stamp, *rate))
            if "UncalGyro" in kinds:
                uncal = [r + d for r, d in zip(rate, GYRO_DRIFT, strict=True)]
                out.append(b"UncalGyro,%s,%.6f,%.6f,%.6f,%g,%g,%g" % (stamp, *uncal, *GYRO_DRIFT))
    return b"\n".join(out)


def test_gyro_rows_are_the_gyroscope_on_the_fixes_clock(tmp_path, log):
    both = read_gnsslogger(write(tmp_path, with_gyro_rows(SAMPLE.read_bytes())))
    for name in ("time_s", "counts", "epoch"):  # the accelerometer as without them
        np.testing.assert_array_equal(getattr(both.accel, name), getattr(log.accel, name))
    np.testing.assert_array_equal(both.fixes.speed_kmh, log.fixes.speed_kmh)
    assert both.gyro.source == "Gyro (calibrated)" and both.gyro.accel_sign == 1.0
    # UncalAccel's times (the sample's malformed UncalAccel rows have theirs too)
    assert np.isin(np.round(both.accel.time_s, 6), np.round(both.gyro.time_s, 6)).all()
    assert len(both.gyro) == len(both.accel) + 3
    elapsed = np.round((both.gyro.time_s - both.gyro.time_s[0]) * 1e9) + 4999500000000
    expected = np.array([gyro_rate(int(e)) for e in elapsed])
    np.testing.assert_allclose(both.gyro.rate_rad_s, expected, atol=2e-6)
    ignored = both.metadata["rows_ignored"].split(", ")
    assert "UncalGyro 854" in ignored and not any(r.startswith("Gyro ") for r in ignored)
    assert "Gyro: utc_ms='utcTimeMillis'" in both.metadata["columns"]
    assert both.metadata["gyroscope"].startswith("Gyro (calibrated): 854 readings, 50 Hz")
    uncal = read_gnsslogger(write(tmp_path, with_gyro_rows(SAMPLE.read_bytes(), ("UncalGyro",))))
    assert uncal.gyro.source == "UncalGyro minus drift"
    np.testing.assert_allclose(uncal.gyro.rate_rad_s, both.gyro.rate_rad_s, atol=1e-9)
    assert log.gyro is None  # the sample itself has none


def test_bad_gyro_rows_have_diagnostics_with_line_numbers(tmp_path):
    lines = with_gyro_rows(SAMPLE.read_bytes(), ("Gyro",)).split(b"\n")
    rows = [i for i, line in enumerate(lines) if line.startswith(b"Gyro,")]
    lines[rows[3]] = lines[rows[3]].rsplit(b",", 2)[0] + b",x,0.1"
    lines[rows[4]] = lines[rows[4]].rsplit(b",", 1)[0] + b",1e300"
    log = read_gnsslogger(write(tmp_path, b"\n".join(lines)))
    found = {d.line: d.reason for d in log.diagnostics if d.reason.startswith("Gyro")}
    assert found == {
        rows[3] + 1: "Gyro value is not a number ('GyroYRadPerSec': 'x')",
        rows[4] + 1: "Gyro value is out of range ('GyroZRadPerSec': '1e300')",
    }
    assert len(log.gyro) == len(rows) - 2
