"""Write a simulated drive as a Sensor Logger export, the kind gpsg_viz.logs.sensorlogger reads.

Sensor Logger (the Android and iOS app) exports a recording as a folder, or a .zip of
it, of one CSV per sensor, each row `time` (ns since the epoch), `seconds_elapsed` (s
since the recording began) and the sensor's values:

- `Location.csv`: the GPS fixes, speed in m/s, bearing in degrees, altitude in m;
- `TotalAcceleration.csv` (Android): the accelerometer with gravity, m/s^2, columns
  `z, y, x` in that order, the specific force (a phone lying face up reads z = +9.81);
  on iOS there is none: `Accelerometer.csv` (gravity removed) and `Gravity.csv` instead,
  both in iOS's sign (minus the specific force), whose sum is the accelerometer;
- `Gyroscope.csv`: rad/s, right-handed about the same axes (drive.simulate_gyro);
- `Orientation.csv`: the phone's attitude, `qz, qy, qx, qw` (sensor -> a frame with z up,
  here east-north-up) and `roll, pitch, yaw` in the platform's own signs;
- `Barometer.csv` where asked for (or `DriveParams.barometer`): `relativeAltitude` (m from
  its first reading) and `pressure` (hPa), once a second: the true altitude plus the
  cabin's apparent height, through the phone's first-order filter, plus noise of its own
  stream (`barometer_height_m`);
- `Metadata.csv`: one row naming the platform, the sensors and their sampling periods.

Every sensor is sampled at the accelerometer's times, the fixes at theirs. The values of a
seed are the simulator's (the gyroscope's and the barometer's noise have streams of their
own); files appear atomically (gpsg_viz.atomic).
"""

from __future__ import annotations

import contextlib
import os
import zipfile
from collections.abc import Callable
from datetime import datetime
from pathlib import Path
from typing import BinaryIO

import numpy as np

from gpsg_viz.errors import GpsgError
from gpsg_viz.simulate.drive import (
    DriveParams,
    SimulatedDrive,
    road_grade_rad,
    simulate_gyro,
    true_altitude_m,
    true_motion,
)
from gpsg_viz.simulate.native_writer import _atomic_open, course_cell
from gpsg_viz.units import BARO_EXPONENT, BARO_HEIGHT_SCALE_M, GRAVITY_MS2

PLATFORMS = ("android", "ios")
EXPORT_FILES = (
    "Metadata.csv",
    "Location.csv",
    "TotalAcceleration.csv",
    "Accelerometer.csv",
    "Gravity.csv",
    "Gyroscope.csv",
    "Orientation.csv",
    "Barometer.csv",
)
SEA_LEVEL_HPA = 1013.25
_BARO_STREAM = 4  # SeedSequence child of the seed (drive.py's streams are 0 to 3)
_ROWS_PER_BLOCK = 1 << 16
_XYZ_HEADER = "time,seconds_elapsed,z,y,x"

Rows = Callable[[int, int], list[str]]  # rows lo..hi of a file, as text lines


def write_sensorlogger(
    path: str | os.PathLike[str],
    drive: SimulatedDrive,
    params: DriveParams,
    *,
    platform: str = "android",
    barometer: bool = False,
) -> None:
    """Write `drive` as a Sensor Logger export: a folder at `path`, or a .zip where `path`
    ends in .zip. `platform` is "android" (TotalAcceleration.csv) or "ios"
    (Accelerometer.csv and Gravity.csv, iOS's signs); `barometer` adds Barometer.csv.

    In a folder that exists the export's files are replaced, and export files this one
    does not have (an earlier run's Barometer.csv) are removed; nothing else is touched.
    """
    if platform not in PLATFORMS:
        raise ValueError(f"platform must be one of {', '.join(PLATFORMS)}, not {platform!r}")
    files = _export(drive, params, platform, barometer or params.barometer)
    target = Path(path)
    if target.suffix.lower() == ".zip":
        with (
            _atomic_open(target) as handle,
            zipfile.ZipFile(handle, "w", zipfile.ZIP_DEFLATED) as z,
        ):
            stamp = _zip_time(params.start_utc)  # not the clock's: same params, same bytes
            for name, (header, count, rows) in files.items():
                member_info = zipfile.ZipInfo(name, date_time=stamp)
                member_info.compress_type = zipfile.ZIP_DEFLATED
                with z.open(member_info, "w") as member:
                    _write_rows(member, header, count, rows)
        return
    if target.exists() and not target.is_dir():
        raise GpsgError("exists and is not a folder: a Sensor Logger export is a folder", target)
    target.mkdir(exist_ok=True)
    for name, (header, count, rows) in files.items():
        with _atomic_open(target / name) as handle:
            _write_rows(handle, header, count, rows)
    for stale in set(EXPORT_FILES) - set(files):
        with contextlib.suppress(FileNotFoundError):
            (target / stale).unlink()


def _zip_time(start_utc: str) -> tuple[int, int, int, int, int, int]:
    """A zip member's date and time: the recording's start (zip dates begin in 1980)."""
    start = datetime.fromisoformat(start_utc).replace(tzinfo=None)
    start = max(start, datetime(1980, 1, 1))
    return (start.year, start.month, start.day, start.hour, start.minute, start.second)


def _write_rows(handle: BinaryIO, header: str, count: int, rows: Rows) -> None:
    handle.write((header + "\n").encode())
    for lo in range(0, count, _ROWS_PER_BLOCK):
        handle.write("".join(rows(lo, min(count, lo + _ROWS_PER_BLOCK))).encode())


def _export(
    drive: SimulatedDrive, params: DriveParams, platform: str, barometer: bool
) -> dict[str, tuple[str, int, Rows]]:
    """File name -> (header, rows, rows lo..hi) of the export, Metadata.csv first."""
    start_ns = int(np.datetime64(params.start_utc, "ns").astype(np.int64))
    sample_ns = start_ns + (drive.accel_tick_ms.astype(np.int64) - 1000) * 1_000_000
    fix_ns = start_ns + np.round(drive.epoch_time_s * 1e9).astype(np.int64)
    began_ns = int(min(sample_ns[0], fix_ns[0]))
    sample_t = (sample_ns - start_ns) / 1e9  # on the drive's clock, 0 at the first fix
    specific = np.asarray(drive.accel_counts, dtype=np.float64) / params.counts_per_g * GRAVITY_MS2
    rotation = _sensor_to_world(sample_t, params)  # (n, 3, 3)
    up = rotation[:, 2, :]  # the world's up in the sensor's axes
    n, n_fix = len(sample_ns), len(fix_ns)

    def stamped(ns: np.ndarray, lo: int, hi: int) -> list[str]:
        return [f"{t},{(t - began_ns) / 1e9:.6f}" for t in ns[lo:hi].tolist()]

    def xyz(values: np.ndarray, ns: np.ndarray = sample_ns) -> Rows:
        def rows(lo: int, hi: int) -> list[str]:
            return [
                f"{head},{z:.6f},{y:.6f},{x:.6f}\n"
                for head, (x, y, z) in zip(stamped(ns, lo, hi), values[lo:hi].tolist(), strict=True)
            ]

        return rows

    def location(lo: int, hi: int) -> list[str]:
        cells = zip(
            stamped(fix_ns, lo, hi),
            drive.gps_speed_mps[lo:hi].tolist(),
            drive.course_deg[lo:hi].tolist(),
            drive.gps_alt_m[lo:hi].tolist(),
            drive.gps_lon_deg[lo:hi].tolist(),
            drive.gps_lat_deg[lo:hi].tolist(),
            strict=True,
        )
        return [
            f"{head},0,0.5,3,5,{v:.3f},{course_cell(course)},{alt:.3f},{lon:.8f},{lat:.8f}\n"
            for head, v, course, alt, lon, lat in cells
        ]

    quaternion = _quaternion(rotation)
    angles = _angles(rotation, platform)

    def orientation(lo: int, hi: int) -> list[str]:
        return [
            f"{head},{qz:.7f},{qy:.7f},{qx:.7f},{qw:.7f},{roll:.6f},{pitch:.6f},{yaw:.6f}\n"
            for head, (qw, qx, qy, qz), (roll, pitch, yaw) in zip(
                stamped(sample_ns, lo, hi),
                quaternion[lo:hi].tolist(),
                angles[lo:hi].tolist(),
                strict=True,
            )
        ]

    files: dict[str, tuple[str, int, Rows]] = {}
    period_ms = round(1000 / params.accel_hz)
    sensors = ["Location"]
    if platform == "android":
        sensors.append("TotalAcceleration")
    else:
        sensors += ["Accelerometer", "Gravity"]
    sensors += ["Gyroscope", "Orientation"] + (["Barometer"] if barometer else [])
    rates = "|".join("1000" if s in ("Location", "Barometer") else str(period_ms) for s in sensors)
    recorded = np.datetime_as_string(np.datetime64(began_ns, "ns"), unit="s")
    recorded = recorded.replace("T", "_").replace(":", "-")
    metadata = (
        f"3,gpsg-viz simulate,{began_ns // 1_000_000},{recorded},"
        f"UTC,{platform},simulated,,{'|'.join(sensors)},{rates},false,0\n"
    )
    files["Metadata.csv"] = (
        "version,device name,recording epoch time,recording time,recording timezone,platform,"
        "appVersion,device id,sensors,sampleRateMs,standardisation,platform version",
        1,
        lambda lo, hi: [metadata],
    )
    files["Location.csv"] = (
        "time,seconds_elapsed,bearingAccuracy,speedAccuracy,verticalAccuracy,"
        "horizontalAccuracy,speed,bearing,altitude,longitude,latitude",
        n_fix,
        location,
    )
    if platform == "android":
        files["TotalAcceleration.csv"] = (_XYZ_HEADER, n, xyz(specific))
    else:  # iOS's signs: minus the specific force, gravity pointing down
        gravity = -GRAVITY_MS2 * up
        files["Accelerometer.csv"] = (_XYZ_HEADER, n, xyz(-specific - gravity))
        files["Gravity.csv"] = (_XYZ_HEADER, n, xyz(gravity))
    files["Gyroscope.csv"] = (_XYZ_HEADER, n, xyz(simulate_gyro(params)))
    files["Orientation.csv"] = (
        "time,seconds_elapsed,qz,qy,qx,qw,roll,pitch,yaw",
        n,
        orientation,
    )
    if barometer:
        files["Barometer.csv"] = (
            "time,seconds_elapsed,relativeAltitude,pressure",
            n_fix,
            _barometer_rows(drive, params, fix_ns, stamped),
        )
    return files


def _barometer_rows(
    drive: SimulatedDrive,
    params: DriveParams,
    fix_ns: np.ndarray,
    stamped: Callable[[np.ndarray, int, int], list[str]],
) -> Rows:
    """The barometer once a second, at the fixes' times (`barometer_height_m`)."""
    height = barometer_height_m(drive, params)
    relative = height - height[0]
    pressure = SEA_LEVEL_HPA * (1.0 - height / BARO_HEIGHT_SCALE_M) ** (1.0 / BARO_EXPONENT)

    def rows(lo: int, hi: int) -> list[str]:
        return [
            f"{head},{h:.4f},{p:.5f}\n"
            for head, h, p in zip(
                stamped(fix_ns, lo, hi),
                relative[lo:hi].tolist(),
                pressure[lo:hi].tolist(),
                strict=True,
            )
        ]

    return rows


def _sensor_to_world(t_s: np.ndarray, params: DriveParams) -> np.ndarray:
    """Rotation matrices (n, 3, 3) taking the sensor's axes to east-north-up at t_s: the
    car's (forward, left, up) on the road's pitch, heading along the course, and the
    mount of the moment (its rows are the sensor's axes in the car's)."""
    _, _, distance = true_motion(t_s, params)
    pitch = road_grade_rad(distance, params)
    course = np.radians(params.course_deg) - params.bend.heading_rad(distance)  # left > 0
    zero = np.zeros_like(course)
    ahead = np.stack([np.sin(course), np.cos(course), zero], axis=-1)
    left = np.stack([-np.cos(course), np.sin(course), zero], axis=-1)
    vertical = np.array([0.0, 0.0, 1.0])
    forward = np.cos(pitch)[:, None] * ahead + np.sin(pitch)[:, None] * vertical
    up = -np.sin(pitch)[:, None] * ahead + np.cos(pitch)[:, None] * vertical
    car = np.stack([forward, left, up], axis=-1)  # columns
    mount = np.eye(3) if params.mount is None else np.asarray(params.mount.rotation)
    out = car @ mount.T
    if params.mount is not None and params.mount.slip_s is not None:
        after = t_s >= params.mount.slip_s
        out[after] = car[after] @ np.asarray(params.mount.slipped).T
    return out


def _quaternion(rotation: np.ndarray) -> np.ndarray:
    """Unit quaternions (n, 4) (w, x, y, z) of rotation matrices, w >= 0."""
    r = rotation
    trace = r[:, 0, 0] + r[:, 1, 1] + r[:, 2, 2]
    candidates = np.stack(
        [
            np.stack(
                [
                    1 + trace,
                    r[:, 2, 1] - r[:, 1, 2],
                    r[:, 0, 2] - r[:, 2, 0],
                    r[:, 1, 0] - r[:, 0, 1],
                ],
                -1,
            ),
            np.stack(
                [
                    r[:, 2, 1] - r[:, 1, 2],
                    1 + 2 * r[:, 0, 0] - trace,
                    r[:, 0, 1] + r[:, 1, 0],
                    r[:, 0, 2] + r[:, 2, 0],
                ],
                -1,
            ),
            np.stack(
                [
                    r[:, 0, 2] - r[:, 2, 0],
                    r[:, 0, 1] + r[:, 1, 0],
                    1 + 2 * r[:, 1, 1] - trace,
                    r[:, 1, 2] + r[:, 2, 1],
                ],
                -1,
            ),
            np.stack(
                [
                    r[:, 1, 0] - r[:, 0, 1],
                    r[:, 0, 2] + r[:, 2, 0],
                    r[:, 1, 2] + r[:, 2, 1],
                    1 + 2 * r[:, 2, 2] - trace,
                ],
                -1,
            ),
        ],
        axis=1,
    )  # each row is 4|q| * q times one of its components: take the best conditioned
    best = np.argmax(np.stack([trace, r[:, 0, 0], r[:, 1, 1], r[:, 2, 2]], -1), axis=1)
    q = candidates[np.arange(len(r)), best]
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return np.where(q[:, :1] < 0, -q, q)


def _angles(rotation: np.ndarray, platform: str) -> np.ndarray:
    """(roll, pitch, yaw) (n, 3) of R = Rz(yaw) Rx(pitch) Ry(roll), right-handed; Android
    writes its pitch and yaw with the opposite signs."""
    r = rotation
    pitch = np.arcsin(np.clip(r[:, 2, 1], -1.0, 1.0))
    roll = np.arctan2(-r[:, 2, 0], r[:, 2, 2])
    yaw = np.arctan2(-r[:, 0, 1], r[:, 1, 1])
    if platform == "android":
        pitch, yaw = -pitch, -yaw
    return np.stack([roll, pitch, yaw], axis=-1)


def barometer_height_m(drive: SimulatedDrive, params: DriveParams) -> np.ndarray:
    """The barometer's height at each fix, m: the true altitude plus `baro_cabin` v^2 / 2g
    (the cabin's pressure falls as the car's speed draws air out of it, and reads as
    height), through a first-order filter of time constant `baro_smoothing_s` (what makes
    a phone's barometer late), plus `baro_noise_m` white noise from the barometer's stream."""
    apparent = true_altitude_m(drive.true_east_m, params)
    apparent = apparent + params.baro_cabin * drive.true_speed_mps**2 / (2.0 * GRAVITY_MS2)
    if params.baro_smoothing_s > 0:
        step_s = np.diff(drive.epoch_time_s, prepend=drive.epoch_time_s[0])
        keep = np.exp(-step_s / params.baro_smoothing_s)  # what the filter keeps a step
        filtered = np.empty_like(apparent)
        level = float(apparent[0])
        for k, (value, kept) in enumerate(zip(apparent.tolist(), keep.tolist(), strict=True)):
            level = kept * level + (1.0 - kept) * value
            filtered[k] = level
        apparent = filtered
    rng = np.random.default_rng(np.random.SeedSequence(params.seed).spawn(_BARO_STREAM + 1)[-1])
    return apparent + rng.normal(0.0, params.baro_noise_m, apparent.size)
