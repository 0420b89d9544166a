"""The synthetic thesis drive and its native log: determinism, format, physics."""

from __future__ import annotations

import dataclasses
import random
from pathlib import Path

import numpy as np
import pynmea2
import pytest

from gpsg_viz.errors import GpsgError
from gpsg_viz.simulate import native_writer as native_write
from gpsg_viz.simulate.drive import (
    GRADE_PROFILES,
    DriveParams,
    GradeProfileError,
    Mount,
    SimulatedDrive,
    accel_bias_counts,
    road_grade_rad,
    simulate_drive,
    true_altitude_m,
    true_motion,
)
from gpsg_viz.simulate.native_writer import nmea_checksum, write_native_log, write_truth_csv

G = 9.81
SHIPPED_LOG = Path(__file__).resolve().parent.parent / "recordings" / "thesis_drive.log"


@pytest.fixture(scope="module")
def drive_1hz() -> tuple[DriveParams, SimulatedDrive]:
    params = DriveParams(seed=2009)
    return params, simulate_drive(params)


@pytest.fixture(scope="module")
def drive_125hz() -> tuple[DriveParams, SimulatedDrive]:
    params = DriveParams(seed=7, accel_hz=125)
    return params, simulate_drive(params)


def _write(tmp_path: Path, params: DriveParams, name: str = "drive.log") -> Path:
    path = tmp_path / name
    write_native_log(path, simulate_drive(params), params)
    return path


def test_same_seed_same_bytes_different_seed_differs(tmp_path: Path) -> None:
    a = _write(tmp_path, DriveParams(seed=3, accel_hz=5), "a.log").read_bytes()
    b = _write(tmp_path, DriveParams(seed=3, accel_hz=5), "b.log").read_bytes()
    c = _write(tmp_path, DriveParams(seed=4, accel_hz=5), "c.log").read_bytes()
    assert a == b
    assert a != c


def test_checksum_matches_pynmea2() -> None:
    rng = random.Random(1)
    alphabet = "GPRMCAC,.-0123456789NESW"
    for _ in range(200):
        body = "".join(rng.choice(alphabet) for _ in range(rng.randint(1, 80)))
        assert nmea_checksum(body.encode()) == pynmea2.NMEASentence.checksum(body)


def test_every_sentence_parses_with_valid_checksum(tmp_path: Path) -> None:
    params = DriveParams(seed=11, accel_hz=5)
    drive = simulate_drive(params)
    path = tmp_path / "drive.log"
    write_native_log(path, drive, params)
    lines = path.read_text(encoding="ascii").splitlines()

    header = [ln for ln in lines if ln.startswith("#")]
    assert header == [
        "# format: gpsg-native/1",
        "# counts_per_g: 64",
        "# forward_axis: +x",
        "# accel_hz: 5",
        "# device: gpsg-viz simulate",
        "# seed: 11",
        "# gps_lag_s: 5.0",
    ]
    body = lines[len(header) :]
    acc, rmc = [], []
    for ln in body:
        msg = pynmea2.parse(ln, check=True)
        (rmc if isinstance(msg, pynmea2.types.talker.RMC) else acc).append(msg)
    assert len(rmc) == len(drive.epoch_time_s) == 126
    assert len(acc) == 126 * 5
    # layout: each epoch's 5 samples, then its fix
    kinds = "".join("R" if ln.startswith("$GPRMC") else "a" for ln in body)
    assert kinds == "aaaaaR" * 126
    # samples parse back exactly
    got = np.array([[int(v) for v in m.data[1:]] for m in acc])
    np.testing.assert_array_equal(got[:, :3], drive.accel_counts)
    np.testing.assert_array_equal(got[:, 3], drive.accel_tick_ms)


def test_rmc_fields_parse_back(tmp_path: Path, drive_1hz) -> None:
    params, drive = drive_1hz
    path = tmp_path / "drive.log"
    write_native_log(path, drive, params)
    rmc = [
        pynmea2.parse(ln, check=True)
        for ln in path.read_text().splitlines()
        if ln.startswith("$GPRMC")
    ]
    speed_kmh = np.array([float(m.spd_over_grnd) * 1.852 for m in rmc])
    np.testing.assert_allclose(speed_kmh, drive.gps_speed_kmh, atol=0.005 * 1.852 + 1e-9)
    assert all(m.status == "A" and m.mode_indicator == "A" for m in rmc)
    assert all(float(m.true_course) == 90.0 for m in rmc)
    assert rmc[0].timestamp.strftime("%H:%M:%S") == "08:00:00"
    assert rmc[-1].timestamp.strftime("%H:%M:%S") == "08:02:05"
    assert {m.datestamp.isoformat() for m in rmc} == {"2009-03-01"}
    lat = np.array([m.latitude for m in rmc])
    lon = np.array([m.longitude for m in rmc])
    np.testing.assert_allclose(lat, 24.78, atol=1e-4 / 60)
    np.testing.assert_allclose(lon, drive.gps_lon_deg, atol=1e-4 / 60)
    assert lon[-1] > lon[0]  # drove east


def test_date_rolls_over_at_midnight(tmp_path: Path) -> None:
    params = DriveParams(duration_s=3, start_utc="2009-03-01T23:59:58")
    rmc = [
        pynmea2.parse(ln, check=True)
        for ln in _write(tmp_path, params).read_text().splitlines()
        if ln.startswith("$GPRMC")
    ]
    stamps = [(m.datestamp.isoformat(), m.timestamp.strftime("%H:%M:%S")) for m in rmc]
    assert stamps == [
        ("2009-03-01", "23:59:58"),
        ("2009-03-01", "23:59:59"),
        ("2009-03-02", "00:00:00"),
        ("2009-03-02", "00:00:01"),
    ]


def test_true_speed_has_the_thesis_shape(drive_1hz) -> None:
    params, drive = drive_1hz
    t, v = drive.epoch_time_s, drive.true_speed_kmh
    assert np.all(v[t <= 18] == 0)
    assert v[19] > 0
    assert abs(v.max() - 45) < 5
    assert abs(v[(t > 35) & (t < 55)].mean() - 45) < 5  # first cruise
    assert abs(v[(t > 95) & (t < 108)].mean() - 45) < 5  # second cruise
    assert np.all(v[(t >= 68) & (t <= 80)] == 0)  # stopped near 70, stands to 80
    assert v[81] > 0
    assert np.all(v[t >= 120] == 0)  # stopped before the end
    fine_t = np.linspace(0, 125, 12501)
    accel, _, _ = true_motion(fine_t, params)
    assert 1.2 <= accel[fine_t < 40].max() <= 1.5
    assert 1.2 <= accel[(fine_t > 75) & (fine_t < 100)].max() <= 1.5
    assert -2.0 <= accel.min() < -1.0


def test_gps_speed_is_true_speed_delayed_by_the_lag(drive_1hz) -> None:
    params, drive = drive_1hz
    lag = int(params.gps_lag_s)
    true_kmh, gps_kmh = drive.true_speed_kmh, drive.gps_speed_kmh
    assert np.all(gps_kmh[: lag + 19] == 0)  # car starts at 18 s, GPS sees it 5 s later
    assert np.all(gps_kmh >= 0)
    delayed = true_kmh[:-lag]
    np.testing.assert_allclose(gps_kmh[lag:], delayed, atol=5 * params.gps_speed_noise_kmh)
    assert np.all(gps_kmh[lag:][delayed == 0] == 0)  # a standing car reads exactly 0
    # the lag is what cross-correlating the speed changes finds
    d_true, d_gps = np.diff(true_kmh), np.diff(gps_kmh)
    xcorr = [np.dot(d_true[: len(d_true) - s], d_gps[s:]) for s in range(15)]
    assert int(np.argmax(xcorr)) == lag


def test_static_bias_before_gear_change(drive_125hz) -> None:
    params, drive = drive_125hz
    t = drive.accel_time_s
    x = drive.accel_counts[:, 0]
    assert abs(x[t < params.gear_change_s].mean() - params.static_bias_counts) < 0.06
    in_gear_standing = (t >= params.gear_change_s) & (t <= 18)
    assert abs(x[in_gear_standing].mean() - params.drive_bias_counts) < 0.06
    # flat road: lateral is noise, vertical is 1 g
    assert abs(drive.accel_counts[:, 1].mean()) < 0.05
    assert abs(drive.accel_counts[:, 2].mean() - params.counts_per_g) < 0.05
    assert np.all(road_grade_rad(drive.true_east_m, params) == 0)


def test_125hz_gives_125_samples_per_epoch(drive_125hz) -> None:
    _, drive = drive_125hz
    n_ep = len(drive.epoch_time_s)
    assert drive.samples_per_epoch == 125
    assert drive.accel_counts.shape == (n_ep * 125, 3)
    assert drive.accel_counts.dtype.kind == "i"
    t = drive.accel_time_s.reshape(n_ep, 125)
    epoch_t = drive.epoch_time_s
    assert np.all(t > (epoch_t - 1)[:, None])  # samples in (t_(k-1), t_k]
    assert np.all(t <= epoch_t[:, None] + 1e-9)
    np.testing.assert_array_equal(drive.accel_tick_ms[124::125], (epoch_t + 1) * 1000)
    assert np.all(np.diff(drive.accel_tick_ms) == 8)


def test_integrated_accel_tracks_true_speed(drive_125hz) -> None:
    params, drive = drive_125hz
    t = drive.accel_time_s
    x = drive.accel_counts[:, 0].astype(float)
    step_mps = (x - accel_bias_counts(t, params)) * G / params.counts_per_g / params.accel_hz
    v_int = np.cumsum(step_mps)[124::125]  # speed at each epoch's fix
    assert np.max(np.abs(v_int - drive.true_speed_mps)) < 0.6


def test_long_drive_repeats_the_cycle() -> None:
    params = DriveParams(duration_s=250, seed=5)
    drive = simulate_drive(params)
    assert len(drive.epoch_time_s) == 251
    np.testing.assert_allclose(drive.true_speed_mps[125:], drive.true_speed_mps[:126], atol=1e-9)
    assert np.all(np.diff(drive.true_east_m) >= 0)
    lap_m = drive.true_east_m[125]
    np.testing.assert_allclose(drive.true_east_m[250], 2 * lap_m)
    assert 500 < lap_m < 1200


def test_truth_csv(tmp_path: Path, drive_1hz) -> None:
    _, drive = drive_1hz
    path = tmp_path / "truth.csv"
    write_truth_csv(path, drive)
    lines = path.read_text().splitlines()
    assert lines[0] == "epoch,time_s,true_speed_kmh,gps_speed_kmh"
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    assert data.shape == (126, 4)
    np.testing.assert_array_equal(data[:, 0], np.arange(126))
    np.testing.assert_allclose(data[:, 2], drive.true_speed_kmh, atol=1e-3)
    np.testing.assert_allclose(data[:, 3], drive.gps_speed_kmh, atol=1e-3)


def test_writes_are_atomic(tmp_path: Path, drive_1hz, monkeypatch) -> None:
    params, drive = drive_1hz
    path = tmp_path / "drive.log"
    path.write_text("old\n")

    def fail(*_args: object) -> None:
        raise RuntimeError("disk on fire")

    with monkeypatch.context() as m:  # fail after the header is already written
        m.setattr(native_write, "_rmc_lines", fail)
        with pytest.raises(RuntimeError):
            write_native_log(path, drive, params)
    assert path.read_text() == "old\n"  # a failed write leaves the old file alone
    assert [p.name for p in tmp_path.iterdir()] == ["drive.log"]  # temp removed
    broken = dataclasses.replace(drive, accel_tick_ms=drive.accel_tick_ms[:-1])
    with pytest.raises(ValueError):
        write_native_log(path, broken, params)
    write_native_log(path, drive, params)
    assert path.read_text().startswith("# format: gpsg-native/1\n")
    assert [p.name for p in tmp_path.iterdir()] == ["drive.log"]
    with pytest.raises(GpsgError, match="does not exist"):
        write_truth_csv(tmp_path / "missing" / "truth.csv", drive)


def test_params_are_validated() -> None:
    with pytest.raises(ValueError):
        DriveParams(accel_hz=0)
    with pytest.raises(ValueError):
        DriveParams(duration_s=-1)
    with pytest.raises(ValueError, match="gps_alt_noise_m"):
        DriveParams(gps_alt_noise_m=-1)
    with pytest.raises(ValueError, match="gga"):
        DriveParams(gga=1)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"unknown grade profile 'alps'.*flat, hills"):
        DriveParams(grade="alps")


# --- road grade, altitude and GGA ------------------------------------------------------------


def _sentences(path: Path, talker: str) -> list:
    return [
        pynmea2.parse(ln, check=True)
        for ln in path.read_text(encoding="ascii").splitlines()
        if ln.startswith(talker)
    ]


def test_flat_default_is_byte_identical_to_the_shipped_sample(tmp_path: Path) -> None:
    params = DriveParams(seed=2009)
    assert params.grade == "flat" and not params.writes_gga
    log = _write(tmp_path, params).read_bytes()
    assert log == SHIPPED_LOG.read_bytes()
    assert b"GGA" not in log and b"grade" not in log


def test_flat_logs_have_no_gga_unless_asked(tmp_path: Path) -> None:
    flat = _write(tmp_path, DriveParams(seed=4, accel_hz=3), "flat.log").read_text()
    assert "GGA" not in flat
    asked = _write(tmp_path, DriveParams(seed=4, accel_hz=3, gga=True), "gga.log").read_text()
    # forcing GGA on adds exactly the GGA lines: everything else is byte for byte the same
    assert [ln for ln in asked.splitlines() if not ln.startswith("$GPGGA")] == flat.splitlines()
    assert asked.count("$GPGGA") == 126
    hills_off = _write(tmp_path, DriveParams(seed=4, grade="hills", gga=False), "off.log")
    assert "GGA" not in hills_off.read_text()


def test_sign_convention_steady_climb_offsets_the_forward_axis_at_rest() -> None:
    """Standing on a +2 % slope the forward axis reads +g sin(atan 0.02) = +1.28 counts."""
    offset = 64 * np.sin(np.arctan(0.02))
    assert abs(offset - 1.28) < 0.001
    for grade, sign in (("steady", +1), ("descent", -1)):
        params = DriveParams(seed=7, accel_hz=125, duration_s=18, grade=grade)
        drive = simulate_drive(params)
        t, x = drive.accel_time_s, drive.accel_counts[:, 0]
        assert np.all(drive.true_speed_mps == 0)  # standing the whole time
        neutral = x[t < params.gear_change_s].mean() - params.static_bias_counts
        in_gear = x[t >= params.gear_change_s].mean() - params.drive_bias_counts
        assert abs(neutral - sign * offset) < 0.06
        assert abs(in_gear - sign * offset) < 0.06
        z = drive.accel_counts[:, 2].mean()
        assert abs(z - 64 * np.cos(np.arctan(0.02))) < 0.05
        np.testing.assert_allclose(drive.true_grade_rad, sign * np.arctan(0.02))


def test_grade_leaves_speed_and_noise_alone(drive_1hz) -> None:
    """The driver holds the same speeds uphill; hills change only what gravity touches."""
    params, flat = drive_1hz
    hills = simulate_drive(dataclasses.replace(params, grade="hills"))
    for name in ("true_speed_mps", "gps_speed_mps", "true_east_m", "gps_east_m", "gps_lon_deg"):
        np.testing.assert_array_equal(getattr(hills, name), getattr(flat, name))
    np.testing.assert_array_equal(hills.accel_counts[:, 1], flat.accel_counts[:, 1])
    assert np.any(hills.accel_counts[:, 0] != flat.accel_counts[:, 0])


def test_steady_altitude_rises_by_two_percent_of_the_distance() -> None:
    params = DriveParams(seed=5, grade="steady", duration_s=250)
    drive = simulate_drive(params)
    climb = drive.true_alt_m - params.start_alt_m
    np.testing.assert_allclose(climb, 0.02 * drive.true_east_m, rtol=2e-4, atol=1e-9)
    np.testing.assert_allclose(climb, np.sin(np.arctan(0.02)) * drive.true_east_m, rtol=1e-12)
    assert drive.true_alt_m[0] == params.start_alt_m
    # GPS altitude: the true one 5 s late, exact at rest, ~1.5 m noise while moving
    lag = int(params.gps_lag_s)
    late = np.concatenate([np.full(lag, params.start_alt_m), drive.true_alt_m[:-lag]])
    err = drive.gps_alt_m - late
    moving = np.concatenate([np.zeros(lag), drive.true_speed_mps[:-lag]]) > 0
    assert np.all(err[~moving] == 0)
    assert 1.0 < err[moving].std() < 2.0
    descent = simulate_drive(dataclasses.replace(params, grade="descent"))
    np.testing.assert_allclose(descent.true_alt_m - params.start_alt_m, -climb, rtol=1e-12)


def test_hills_grade_varies_and_altitude_integrates_it() -> None:
    params = DriveParams(grade="hills")
    s = np.linspace(0.0, 5000.0, 500_001)
    grade_pct = 100 * np.tan(road_grade_rad(s, params))
    assert 2.5 < grade_pct.max() <= 3.0 and -3.0 <= grade_pct.min() < -2.5
    assert grade_pct[0] == 0.0  # starts level
    np.testing.assert_allclose(grade_pct[s >= 1200][:1000], grade_pct[:1000], atol=1e-9)
    # altitude is the integral of sin(pitch) over distance (trapezoid on a 1 cm grid)
    sin_p = np.sin(road_grade_rad(s, params))
    numeric = np.concatenate([[0.0], np.cumsum((sin_p[1:] + sin_p[:-1]) / 2 * np.diff(s))])
    np.testing.assert_allclose(true_altitude_m(s, params) - 100.0, numeric, atol=1e-6)
    # within a 30 s outage at cruise the grade really changes
    drive = simulate_drive(DriveParams(seed=3, grade="hills", duration_s=250))
    for start_s in (30, 155):  # the first cruise of each cycle: 30 s of driving
        cruise = slice(start_s, start_s + 30)
        assert drive.true_speed_kmh[cruise].min() > 30
        assert np.ptp(100 * np.tan(drive.true_grade_rad[cruise])) > 3.0
    assert np.ptp(drive.true_alt_m) > 1.0


def test_gga_sentences_parse_and_carry_the_gps_altitude(tmp_path: Path) -> None:
    params = DriveParams(seed=8, grade="hills", accel_hz=2)
    assert params.writes_gga
    drive = simulate_drive(params)
    path = tmp_path / "hills.log"
    write_native_log(path, drive, params)
    text = path.read_text(encoding="ascii")
    assert "# grade: hills\n" in text and "# start_alt_m: 100.0\n" in text
    body = [ln for ln in text.splitlines() if not ln.startswith("#")]
    kinds = "".join({"$GPRMC": "R", "$GPGGA": "G"}.get(ln[:6], "a") for ln in body)
    assert kinds == "aaRG" * 126  # each fix's GGA right after its RMC
    rmc, gga = _sentences(path, "$GPRMC"), _sentences(path, "$GPGGA")
    assert len(gga) == len(rmc) == 126
    assert all(isinstance(m, pynmea2.types.talker.GGA) for m in gga)
    assert [m.timestamp for m in gga] == [m.timestamp for m in rmc]
    assert [(m.lat, m.lon) for m in gga] == [(m.lat, m.lon) for m in rmc]
    assert {(m.gps_qual, m.num_sats, m.horizontal_dil, m.altitude_units) for m in gga} == {
        (1, "08", "0.9", "M")
    }
    alt = np.array([m.altitude for m in gga])
    np.testing.assert_allclose(alt, drive.gps_alt_m, atol=0.05 + 1e-9)
    assert alt[0] == 100.0


def _write_csv(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


def test_csv_profile_round_trips(tmp_path: Path) -> None:
    path = _write_csv(
        tmp_path / "road.csv",
        "# a hand-made road\ndistance_m,grade_percent\n0,0\n100,4\n\n300,-2\n500,-2\n",
    )
    params = DriveParams(grade=str(path), duration_s=60)
    s = np.array([0.0, 50.0, 100.0, 200.0, 300.0, 400.0, 500.0, 1000.0])
    expected_pct = np.array([0.0, 2.0, 4.0, 1.0, -2.0, -2.0, -2.0, -2.0])  # last value holds
    np.testing.assert_allclose(100 * np.tan(road_grade_rad(s, params)), expected_pct, atol=1e-12)
    # the closed-form altitude: ~0.02 * 100 / 2 up the ramp, then past the crest downhill
    alt = true_altitude_m(s, params)
    assert abs(alt[2] - 102.0) < 0.001
    assert abs((alt[-1] - alt[-2]) / 500 + 0.02) < 1e-4
    # the hills table written out as a CSV gives the same road as the named profile
    hills = DriveParams(grade="hills").profile
    rows = "".join(
        f"{d!r},{g!r}\n"
        for d, g in zip(hills.distance_m.tolist(), hills.grade_percent.tolist(), strict=True)
    )
    csv = _write_csv(tmp_path / "hills.csv", "distance_m,grade_percent\n" + rows)
    named, loaded = DriveParams(grade="hills"), DriveParams(grade=csv)  # a Path is fine too
    assert loaded.grade == str(csv) and loaded.writes_gga
    inside = np.linspace(0.0, 1200.0, 2401)
    np.testing.assert_array_equal(road_grade_rad(inside, loaded), road_grade_rad(inside, named))
    np.testing.assert_allclose(
        true_altitude_m(inside, loaded), true_altitude_m(inside, named), atol=1e-9
    )
    a = simulate_drive(dataclasses.replace(named, duration_s=90))
    b = simulate_drive(dataclasses.replace(loaded, duration_s=90))  # 90 s stays inside 1200 m
    np.testing.assert_array_equal(a.accel_counts, b.accel_counts)
    np.testing.assert_allclose(a.gps_alt_m, b.gps_alt_m, atol=1e-9)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "empty"),
        ("0,1\n100,2\n", "header 'distance_m,grade_percent'"),
        ("distance,grade\n0,1\n", "header"),
        ("distance_m,grade_percent\n", "no rows"),
        ("distance_m,grade_percent\n0,1\n100\n", "expected 2 values"),
        ("distance_m,grade_percent\n0,1,2\n", "expected 2 values"),
        ("distance_m,grade_percent\n0,steep\n", "not a number"),
        ("distance_m,grade_percent\n0,nan\n", "finite"),
        ("distance_m,grade_percent\n0,1\n100,2\n100,3\n", "increase strictly"),
        ("distance_m,grade_percent\n0,1\n50,2\n20,3\n", "increase strictly"),
        ("distance_m,grade_percent\n0,150\n", "steeper than 100 %"),
    ],
)
def test_bad_csv_profile_raises_value_error(tmp_path: Path, text: str, message: str) -> None:
    path = _write_csv(tmp_path / "bad.csv", text)
    with pytest.raises(ValueError, match=message) as info:
        DriveParams(grade=str(path))
    assert str(path) in str(info.value)  # names the file (and line) for the CLI's one-liner
    assert isinstance(info.value, GradeProfileError) and isinstance(info.value, GpsgError)


def test_bad_csv_names_the_line_and_missing_files_are_reported(tmp_path: Path) -> None:
    path = _write_csv(tmp_path / "bad.csv", "distance_m,grade_percent\n0,1\n10,x\n")
    with pytest.raises(ValueError, match=r"bad\.csv:3: not a number"):
        DriveParams(grade=str(path))
    with pytest.raises(ValueError, match="unknown grade profile"):
        DriveParams(grade=str(tmp_path / "missing.csv"))
    (tmp_path / "latin1.csv").write_bytes(b"distance_m,grade_percent\n0,1 \xb0\n")
    with pytest.raises(ValueError, match="UTF-8"):
        DriveParams(grade=str(tmp_path / "latin1.csv"))
    assert set(GRADE_PROFILES) == {"flat", "hills", "steady", "descent", "rolling"}


def test_truth_csv_gains_altitude_columns_on_a_graded_road(tmp_path: Path) -> None:
    params = DriveParams(seed=2, grade="steady", duration_s=40)
    drive = simulate_drive(params)
    path = tmp_path / "truth.csv"
    write_truth_csv(path, drive)
    lines = path.read_text().splitlines()
    assert lines[0] == "epoch,time_s,true_speed_kmh,gps_speed_kmh,true_alt_m,grade_percent"
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    np.testing.assert_allclose(data[:, 4], drive.true_alt_m, atol=5e-4)
    np.testing.assert_allclose(data[:, 5], 2.0, atol=1e-9)


# --- other drives and sensors (the device classes' building blocks) ---------------------------


def test_rolling_grade_stays_within_five_percent_and_repeats() -> None:
    params = DriveParams(grade="rolling")
    s = np.linspace(0.0, 2 * 12_600.0, 252_001)
    grade_pct = 100 * np.tan(road_grade_rad(s, params))
    assert 4.0 < grade_pct.max() <= 4.5 and -4.5 <= grade_pct.min() < -4.0
    assert grade_pct[0] == 0.0  # starts level
    np.testing.assert_allclose(grade_pct[s >= 12_600][:5000], grade_pct[:5000], atol=1e-9)


def test_cycle_start_enters_the_cycle_there_with_the_distance_from_the_log_start() -> None:
    base, later = DriveParams(), DriveParams(cycle_start_s=25.0)
    t = np.linspace(-1.0, 400.0, 4011)
    a0, v0, x0 = true_motion(t + 25.0, base)
    a1, v1, x1 = true_motion(t, later)
    np.testing.assert_allclose(v1, v0, atol=1e-12)
    np.testing.assert_allclose(a1, a0, atol=1e-12)
    np.testing.assert_allclose(x1, x0 - true_motion(np.array([25.0]), base)[2], atol=1e-9)
    assert true_motion(np.array([0.0]), later)[2][0] == pytest.approx(0.0, abs=1e-12)
    assert v1[t == 0.0][0] > 5.0  # moving at the first fix


def test_highway_cycle_never_stops_and_cruises_on_before_the_log() -> None:
    params = DriveParams(cycle="highway", cruise_speed_kmh=100.0)
    t = np.linspace(-10.0, 1000.0, 10_101)
    accel, speed, dist = true_motion(t, params)
    speed_kmh = speed * 3.6
    assert speed_kmh.min() == pytest.approx(90.0) and speed_kmh.max() == pytest.approx(110.0)
    assert np.abs(accel).max() < 0.5  # gentle highway changes
    before = t < 0
    np.testing.assert_allclose(dist[before], t[before] * 100.0 / 3.6, atol=1e-9)
    # the distance integrates the speed (trapezoid on a 0.1 s grid)
    numeric = np.concatenate([[0.0], np.cumsum((speed[1:] + speed[:-1]) / 2 * np.diff(t))])
    np.testing.assert_allclose(dist - dist[0], numeric, atol=1e-3)


def test_stopgo_cycle_stands_a_third_of_the_time() -> None:
    params = DriveParams(cycle="stopgo", cruise_speed_kmh=30.0)
    t = np.arange(0.0, 900.0, 0.1)
    _, speed, _ = true_motion(t, params)
    assert 0.3 < np.mean(speed == 0.0) < 0.37
    assert speed.max() * 3.6 == pytest.approx(30.0)
    assert np.all(np.diff(true_motion(t, params)[2]) > -1e-9)  # never reverses (round-off)


def test_unknown_cycle_and_bad_mounts_are_refused() -> None:
    with pytest.raises(ValueError, match="unknown drive cycle 'rally'"):
        DriveParams(cycle="rally")
    with pytest.raises(ValueError, match="cycle_start_s"):
        DriveParams(cycle_start_s=-1.0)
    mirror = ((1.0, 0.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, 1.0))
    with pytest.raises(ValueError, match="right-handed"):
        Mount(mirror)
    with pytest.raises(ValueError, match="orthonormal"):
        Mount(((1.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0)))
    with pytest.raises(ValueError, match="both"):
        Mount(slip_s=10.0)


def test_a_mount_turns_the_readings_and_a_slip_turns_them_again() -> None:
    quiet = {"accel_noise_standing_counts": 0.0, "accel_noise_driving_counts": 0.0}
    car = simulate_drive(DriveParams(seed=5, accel_hz=5, integer_counts=False, **quiet))
    flat = ((0.0, -1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0))  # x right, y forward, z up
    c, s = np.cos(np.radians(30)), np.sin(np.radians(30))
    yawed = tuple(tuple(r) for r in np.asarray(flat) @ np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]]))
    mount = Mount(flat, slip_s=60.0, slipped=yawed)
    phone = simulate_drive(
        DriveParams(seed=5, accel_hz=5, integer_counts=False, mount=mount, **quiet)
    )
    assert phone.accel_counts.dtype == np.float64 and car.accel_counts.dtype == np.float64
    before = car.accel_time_s < 60.0
    np.testing.assert_allclose(
        phone.accel_counts[before], car.accel_counts[before] @ np.asarray(flat).T
    )
    np.testing.assert_allclose(
        phone.accel_counts[~before], car.accel_counts[~before] @ np.asarray(yawed).T
    )
    np.testing.assert_allclose(
        phone.accel_counts[before, 1], car.accel_counts[before, 0]
    )  # y forward
    np.testing.assert_allclose(phone.true_speed_mps, car.true_speed_mps)
    with pytest.raises(ValueError, match="whole counts"):
        write_native_log(Path("never.log"), phone, DriveParams(integer_counts=False, mount=mount))


def test_gps_noise_at_rest_only_adds_jitter_where_the_car_stands() -> None:
    still = simulate_drive(DriveParams(seed=6, accel_hz=2))
    jittery = simulate_drive(DriveParams(seed=6, accel_hz=2, gps_noise_at_rest=True))
    standing = still.gps_speed_mps == 0
    assert standing.sum() > 20
    assert np.all(still.gps_east_m[:10] == 0.0) and np.ptp(jittery.gps_east_m[:10]) > 0.1
    assert np.all(np.diff(jittery.gps_alt_m[standing]) != 0)
    moving = ~standing
    np.testing.assert_array_equal(jittery.gps_east_m[moving], still.gps_east_m[moving])
    np.testing.assert_array_equal(jittery.gps_speed_mps, still.gps_speed_mps)
    np.testing.assert_array_equal(jittery.accel_counts, still.accel_counts)


# ---- the phone's gyroscope ----------------------------------------------------------------------


def test_the_car_pitch_rate_integrates_to_the_road_grade() -> None:
    """On the rolling highway the pitch rate (nose up: negative about left) integrated over
    the drive is the change of the road's pitch under the car; no yaw, no roll."""
    from gpsg_viz.simulate.devices import device_class
    from gpsg_viz.simulate.drive import car_rotation_rate, sample_times_s

    params = device_class("highway", seed=2, duration_s=300.0).params()
    t = sample_times_s(params)
    rate = car_rotation_rate(t, params)
    assert np.all(rate[:, [0, 2]] == 0.0)
    pitch = -np.concatenate([[0.0], np.cumsum(np.diff(t) * (rate[1:, 1] + rate[:-1, 1]) / 2)])
    grade = road_grade_rad(true_motion(t, params)[2], params)
    assert np.ptp(grade) > np.radians(2)  # the road climbs and falls
    assert np.abs(pitch - (grade - grade[0])).max() < np.radians(0.05)


def test_the_gyroscope_is_the_car_rate_through_the_mount_plus_its_own_noise() -> None:
    from gpsg_viz.simulate.devices import device_class
    from gpsg_viz.simulate.drive import (
        GYRO_BIAS_SIGMA_RAD_S,
        GYRO_NOISE_SIGMA_RAD_S,
        car_rotation_rate,
        sample_times_s,
        simulate_gyro,
    )

    params = device_class("dash", seed=4, duration_s=200.0).params()
    gyro = simulate_gyro(params)
    t = sample_times_s(params)
    assert gyro.shape == (len(t), 3) and len(t) == len(simulate_drive(params).accel_tick_ms)
    exact = simulate_gyro(params, bias_sigma_rad_s=0.0, noise_sigma_rad_s=0.0)
    np.testing.assert_allclose(exact, params.mount.apply(t, car_rotation_rate(t, params)))
    error = gyro - exact
    bias = error.mean(axis=0)
    assert np.all(np.abs(bias) < 4 * GYRO_BIAS_SIGMA_RAD_S) and np.any(bias != 0)
    np.testing.assert_allclose(error.std(axis=0), GYRO_NOISE_SIGMA_RAD_S, rtol=0.05)
    np.testing.assert_array_equal(simulate_gyro(params), gyro)  # seeded
    other = dataclasses.replace(params, seed=5)
    assert not np.allclose(simulate_gyro(other), gyro)


def test_the_phone_csv_carries_the_gyroscope_beside_unchanged_columns(tmp_path: Path) -> None:
    """The gyro columns follow the others; those are what they were before the gyroscope
    (the drive's values, written as before: the gyro has a random stream of its own)."""
    from gpsg_viz.logs import read_log
    from gpsg_viz.simulate.devices import device_class
    from gpsg_viz.simulate.drive import simulate_gyro
    from gpsg_viz.simulate.phone_writer import HEADER

    cls = device_class("stopgo", seed=6, duration_s=30.0)
    path = tmp_path / "phone.csv"
    drive = cls.write(path)
    assert HEADER[-3:] == tuple(f"gyroRotation{a}(rad/s)" for a in "XYZ")
    log = read_log(path)
    np.testing.assert_allclose(log.gyro.rate_rad_s, simulate_gyro(cls.params()), atol=5e-7)
    np.testing.assert_allclose(log.accel.counts, -np.asarray(drive.accel_counts), atol=1e-3)
    last = path.read_text().splitlines()[-1].split(",")  # the last sample, at the last fix
    assert float(last[5]) == pytest.approx(drive.gps_speed_mps[-1], abs=1e-3)
    assert float(last[7]) == pytest.approx(-drive.accel_counts[-1, 0] / 64, abs=1e-5)
