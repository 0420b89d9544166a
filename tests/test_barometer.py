"""Barometers of the text readers: pressure to height, held repeats, bad values, `info`."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import SAMPLE, SHARED, run_cli

from gpsg_viz.logs import ReaderOptions, read_log
from gpsg_viz.logs.barometer import BaroReadings, place_barometer, pressure_height_m
from gpsg_viz.logs.csv.reader import read_csv

DATA = Path(__file__).resolve().parent / "data"
EXCERPT = DATA / "iphone_trip2_excerpt.csv"
IPHONE = SHARED / "data" / "ikhyd_iphone_car"
HEADER = "time,ax,ay,az,speed"


def write(tmp_path: Path, header: str, rows: list[str], name: str = "baro.csv") -> Path:
    path = tmp_path / name
    path.write_text(header + "\n" + "".join(row + "\n" for row in rows))
    return path


def held_rows(values: list[str], hz: int = 10) -> list[str]:
    """`hz` rows a second, a fix per second; values[i] held over second i."""
    return [
        f"{s + k / hz:.2f},0,0,1,{s},{value}" for s, value in enumerate(values) for k in range(hz)
    ]


def test_pressure_height_by_hand():
    # 44330.8 * (1 - (101.225 / 101.325) ** 0.190263): (101.225 / 101.325) = 0.99901308,
    # ln = -0.00098741, * 0.190263 = -0.00018787, 1 - e^that = 0.00018785, * 44330.8 = 8.3275
    assert pressure_height_m(np.array([101.225]), 101.325)[0] == pytest.approx(8.3275, abs=1e-4)
    assert pressure_height_m(np.array([101.325]), 101.325)[0] == 0.0
    assert pressure_height_m(np.array([101.425]), 101.325)[0] < 0  # more pressure: lower


def test_excerpt_relative_altitude_by_hand():
    log = read_csv(EXCERPT)
    baro = log.barometer
    assert baro.source == "relative altitude" and len(baro) == 13  # one per update, not per row
    # line 393, 18:08:56.144, RelativeAltitude -10.6670; the first fix (line 7) at 18:08:41.197
    assert baro.time_s[-1] == pytest.approx(56.144 - 41.197, abs=1e-9)
    assert baro.height_m[-1] == -10.6670
    # line 2 holds the value from before the log; line 28, 18:08:42.017: the next update
    assert baro.time_s[:2].tolist() == pytest.approx([41.022 - 41.197, 42.017 - 41.197])
    assert baro.height_m[:2].tolist() == [-10.8573, -10.8890]
    assert log.metadata["barometer"] == (
        "relative altitude 'RelativeAltitude(meters)' (in m, header): 13 of 400 readings kept"
    )


def test_columns_option_picks_the_pressure(tmp_path):
    options = ReaderOptions.from_cli(columns="pressure=Pressure(kilopascals)")
    baro = read_log(EXCERPT, options=options).barometer
    assert baro.source == "pressure"
    # line 393: 98.6422 kPa against 98.6444 on the first row: by hand
    # 44330.8 * 0.190263 * 0.0022 / 98.6444 = 0.18811 m (the second order is under 1e-6 m)
    assert baro.height_m[-1] == pytest.approx(0.18811, abs=1e-5)
    assert baro.height_m[0] == 0.0 and baro.time_s[-1] == pytest.approx(14.947)
    # from the command line too: the same columns option
    result = run_cli("info", EXCERPT, "--json", "--columns", "pressure=Pressure(kilopascals)")
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout)["barometer"]["source"] == "pressure"


@pytest.mark.parametrize(
    ("name", "values", "unit", "how"),
    [
        ("pressure_hpa", ["1013.25", "1013.15"], "hPa", "column name"),
        ("pressure(hPa)", ["1013.25", "1013.15"], "hPa", "header"),
        ("Pressure (Pa)", ["101325", "101315"], "Pa", "header"),
        ("Air Pressure", ["101325", "101315"], "Pa", "guessed by magnitude"),
        ("baro", ["1013.25", "1013.15"], "hPa", "guessed by magnitude"),
        ("barometer", ["101.325", "101.315"], "kPa", "guessed by magnitude"),
    ],
)
def test_pressure_units_by_header_or_magnitude(tmp_path, name, values, unit, how):
    log = read_csv(write(tmp_path, f"{HEADER},{name}", held_rows(values)))
    assert log.barometer.source == "pressure"
    assert log.barometer.time_s.tolist() == [0.0, 1.0]
    # 0.01 kPa less: 44330.8 * (1 - (101.315 / 101.325) ** 0.190263) = 0.8325 m
    assert log.barometer.height_m[1] == pytest.approx(0.8325, abs=1e-4)
    assert f"(in {unit}, {how})" in log.metadata["barometer"]


@pytest.mark.parametrize(
    ("name", "factor"),
    [("baro_alt_m", 1.0), ("RelativeAltitude(meters)", 1.0), ("rel alt (ft)", 0.3048)],
)
def test_relative_altitude_is_preferred_to_the_pressure(tmp_path, name, factor):
    path = write(tmp_path, f"{HEADER},Pressure(kPa),{name}", held_rows(["101.3,2", "101.2,4"]))
    log = read_csv(path)
    assert log.barometer.source == "relative altitude"
    assert log.barometer.height_m.tolist() == pytest.approx([2 * factor, 4 * factor])
    mapped = read_csv(path, columns={"pressure": "Pressure(kPa)"})  # only the pressure named
    assert mapped.barometer.source == "pressure"


def test_held_values_collapse_to_one_sample_per_change(tmp_path):
    # 10 rows a second; the values change at 0, 1, 3 s (held through 2 s), then every 0.1 s
    values = ["1", "2", "2", "3"]
    rows = held_rows(values) + [f"{4 + k / 10:.2f},0,0,1,4,{5 + k}" for k in range(10)]
    baro = read_csv(write(tmp_path, f"{HEADER},rel_alt", rows)).barometer
    # the fast changes: at most one kept per 0.5 s, each at the first row after the interval
    assert baro.time_s.tolist() == pytest.approx([0.0, 1.0, 3.0, 4.0, 4.5])
    assert baro.height_m.tolist() == [1, 2, 3, 5, 10]
    assert np.all(np.diff(baro.time_s) >= 0.5)


def test_bad_barometer_values_are_counted_and_cost_only_the_value(tmp_path):
    rows = held_rows(["101.3", "101.29"], hz=2)
    rows[1] = rows[1].rsplit(",", 1)[0] + ",n/a"  # not a number
    rows[2] = rows[2].rsplit(",", 1)[0] + ",20.0"  # 20 kPa: no road is that high
    rows[3] = rows[3].rsplit(",", 1)[0] + ",100.0"  # 109 m up in 0.5 s: a jump
    rows.append("2.00,0,0,1,2,")  # empty: no reading, no complaint
    log = read_csv(write(tmp_path, f"{HEADER},pressure_kpa", rows))
    assert len(log.accel) == 5  # every row used for its other values
    reasons = [(d.line, d.reason) for d in log.diagnostics]
    assert reasons == [
        (3, "pressure is not a number ('pressure_kpa': 'n/a'): not used"),
        (4, "pressure is out of range ('pressure_kpa': 20 kPa; 30-110 kPa): not used"),
        (5, "pressure jumps +108.8 m from the reading before (more than 50 m): not used"),
    ]
    assert log.barometer.time_s.tolist() == [0.0]
    summary = json.loads(run_cli("info", log.path, "--json").stdout)
    assert summary["skipped_by_reason"]["pressure is out of range"] == 1


def test_an_absurd_relative_altitude_does_not_lock_out_the_rest(tmp_path):
    rows = held_rows(["1e308", "2", "3"], hz=2)
    log = read_csv(write(tmp_path, f"{HEADER},rel_alt", rows))
    assert log.barometer.height_m.tolist() == [2.0, 3.0]
    assert {d.reason for d in log.diagnostics} == {
        "relative altitude is out of range ('rel_alt': 1e+308 m; within 10000 m): not used"
    }


def test_readings_far_outside_the_fixes_are_dropped():
    readings = BaroReadings("relative altitude", "alt", unit="m")
    for t, h in ((0.0, 1.0), (1.0, 2.0), (1e9, 3.0)):  # a corrupt time: 30 years later
        readings.add(t, h, 1)
    diagnostics: list = []
    baro = place_barometer(readings, (0.0, 10.0), 1.0, 3600.0, diagnostics, {})
    assert baro.time_s.tolist() == [0.0, 1.0]
    assert [d.reason for d in diagnostics] == [
        "relative altitude reading far outside the fixes: not used"
    ]


def test_no_barometer_column_and_the_native_format(tmp_path):
    assert (
        read_csv(write(tmp_path, HEADER, [r[:-2] for r in held_rows(["1", "2"])])).barometer is None
    )
    assert read_log(SAMPLE).barometer is None
    info = json.loads(run_cli("info", SAMPLE, "--json").stdout)
    assert info["barometer"] is None
    rows = [line.split() for line in run_cli("info", SAMPLE).stdout.splitlines()]
    assert ["barometer", "none"] in rows


def test_info_describes_the_barometer():
    info = json.loads(run_cli("info", EXCERPT, "--json").stdout)
    assert info["barometer"] == {
        "samples": 13,
        "source": "relative altitude",
        "span_s": [-0.175, 14.947],
        "height_range_m": [-10.997, -10.667],
    }
    text = run_cli("info", EXCERPT).stdout
    assert "13 samples (relative altitude), -0.175 to 14.947 s, height -10.997 to -10.667 m" in text


@pytest.mark.skipif(not IPHONE.is_dir(), reason="../shared/data/ikhyd_iphone_car absent")
@pytest.mark.parametrize(
    ("name", "samples", "low_m", "high_m"),
    [("trip2_with_obd.csv", 124, -10.9973, 5.8395), ("sample_trip.csv", 165, -10.5323, 5.4115)],
)
def test_real_iphone_drives(name, samples, low_m, high_m):
    log = read_csv(IPHONE / name)
    baro = log.barometer
    assert baro.source == "relative altitude" and len(baro) == samples
    # about one a second over the whole drive (the altimeter's own rate), none closer than 0.5 s
    assert baro.time_s[0] < 1.0 and baro.time_s[-1] > log.duration_s - 1.0
    assert len(baro) / log.duration_s == pytest.approx(0.9, abs=0.1)
    assert np.diff(baro.time_s).min() >= 0.5 and np.diff(baro.time_s).max() < 3.5
    # a few metres of hills: the range of the column itself, about 16 m
    assert (baro.height_m.min(), baro.height_m.max()) == (low_m, high_m)
    steps = np.abs(np.diff(baro.height_m))
    assert steps.max() < 2.0  # a car climbs under 2 m between two readings
    # the pressure gives the same profile within a few decimetres
    pressure = read_csv(IPHONE / name, columns={"pressure": "Pressure(kilopascals)"}).barometer
    relative = np.interp(pressure.time_s, baro.time_s, baro.height_m - baro.height_m[0])
    assert np.abs(pressure.height_m - relative).max() < 0.5
