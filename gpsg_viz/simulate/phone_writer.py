"""Write a simulated drive as a phone's CSV export, the kind gpsg_viz.logs.csv reads.

The layout is an iPhone logging app's (SensorLog's column names): one row per
accelerometer sample, the wall clock with its UTC offset, the last GPS fix repeated
on every row until the next one (sample-and-hold), accelerometer axes in g as iOS
reports them (minus the specific force: a phone lying face up reads z = -1 g). GPS
speed in m/s, latitude, longitude, course, altitude. The gyroscope follows
(`gyroRotationX(rad/s)`..., SensorLog's raw rates: drive.simulate_gyro, bias included),
right-handed about the same axes as on every phone. There is no barometer column,
so the replay has no barometric grade: the device classes emulate phones without one.

A fix starts on the row at its own time (the epoch's last sample, as in the native
log), so the reader's fix rule finds every fix where it was made. Rows before the
first fix have the GPS cells empty. Files appear atomically (gpsg_viz.atomic).
"""

from __future__ import annotations

import os

import numpy as np

from gpsg_viz.simulate.drive import DriveParams, SimulatedDrive, simulate_gyro
from gpsg_viz.simulate.native_writer import _atomic_open, course_cell

HEADER = (
    "loggingTime(txt)",
    "locationTimestamp_since1970(s)",
    "locationLatitude(WGS84)",
    "locationLongitude(WGS84)",
    "locationAltitude(m)",
    "locationSpeed(m/s)",
    "locationCourse(°)",
    "accelerometerAccelerationX(G)",
    "accelerometerAccelerationY(G)",
    "accelerometerAccelerationZ(G)",
    "gyroRotationX(rad/s)",
    "gyroRotationY(rad/s)",
    "gyroRotationZ(rad/s)",
)
_NO_FIX = "," * 5  # the six GPS cells, empty
_ROWS_PER_BLOCK = 1 << 16


def _fix_cells(drive: SimulatedDrive, params: DriveParams) -> list[str]:
    """The GPS cells of each fix, from locationTimestamp to locationCourse."""
    start_unix_s = float(np.datetime64(params.start_utc, "ms").astype(np.int64)) / 1000.0
    return [
        f"{start_unix_s + t:.3f},{lat:.8f},{lon:.8f},{alt:.3f},{v:.3f},{course_cell(course)}"
        for t, lat, lon, alt, v, course in zip(
            drive.epoch_time_s.tolist(),
            drive.gps_lat_deg.tolist(),
            drive.gps_lon_deg.tolist(),
            drive.gps_alt_m.tolist(),
            drive.gps_speed_mps.tolist(),
            drive.course_deg.tolist(),
            strict=True,
        )
    ]


def _clock(tick_ms: np.ndarray, params: DriveParams) -> list[str]:
    """`2019-05-24 18:11:23.018 +0000` per sample: the device tick on the GPS clock, in UTC."""
    stamp = np.datetime64(params.start_utc, "ms") + (tick_ms - 1000).astype("timedelta64[ms]")
    return [f"{s[:10]} {s[11:]} +0000" for s in np.datetime_as_string(stamp, unit="ms")]


def write_phone_csv(
    path: str | os.PathLike[str], drive: SimulatedDrive, params: DriveParams
) -> None:
    """Write `drive` as a phone's CSV export: a header row, then one row per sample.

    The drive's counts become g (counts / counts_per_g, negated as iOS reports them),
    written to 1e-5 g; the reader takes them back to counts with its counts_per_g. The
    gyroscope (`simulate_gyro` of the same params) is written to 1e-6 rad/s.
    """
    hz = drive.samples_per_epoch
    n_samples = len(drive.accel_tick_ms)
    if n_samples != len(drive.epoch_time_s) * hz:
        raise ValueError("drive must carry samples_per_epoch samples for every epoch")
    fixes = _fix_cells(drive, params)
    gyro = simulate_gyro(params)
    with _atomic_open(path) as f:
        f.write((",".join(HEADER) + "\n").encode("utf-8"))
        for lo in range(0, n_samples, _ROWS_PER_BLOCK):
            hi = min(lo + _ROWS_PER_BLOCK, n_samples)
            row = np.arange(lo, hi)
            fix = (row + 1) // hz - 1  # the last fix at or before the sample; -1: none yet
            accel_g = -np.asarray(drive.accel_counts[lo:hi], dtype=np.float64) / params.counts_per_g
            lines = [
                f"{clock},{fixes[k] if k >= 0 else _NO_FIX},{x:.5f},{y:.5f},{z:.5f},"
                f"{gx:.6f},{gy:.6f},{gz:.6f}\n"
                for clock, k, (x, y, z), (gx, gy, gz) in zip(
                    _clock(drive.accel_tick_ms[lo:hi], params),
                    fix.tolist(),
                    accel_g.tolist(),
                    gyro[lo:hi].tolist(),
                    strict=True,
                )
            ]
            f.write("".join(lines).encode("utf-8"))
