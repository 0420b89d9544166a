"""The synthetic thesis drive and its native log: determinism, format, physics."""

from __future__ import annotations

import dataclasses
import random
from pathlib import Path

import numpy as np
import pynmea2
import pytest

from gpsg_viz.errors import GpsgError
from gpsg_viz.logs import native_write
from gpsg_viz.logs.native_write import nmea_checksum, write_native_log, write_truth_csv
from gpsg_viz.simulate import (
    DriveParams,
    SimulatedDrive,
    accel_bias_counts,
    road_grade_rad,
    simulate_drive,
    true_motion,
)

G = 9.81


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
