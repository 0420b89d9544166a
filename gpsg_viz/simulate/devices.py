"""Device classes: named, seeded recipes of a simulated drive and the log its device writes.

The method's defaults were set on the thesis drive and two iPhone trips; each class here
emulates another kind of device or drive, so every default can be judged on it
(benchmarks/device_matrix.py). A class is a small frozen dataclass whose `fields` table
says, row by row as pynmea2's sentence classes do, what it emulates and which
`DriveParams` field it sets to what. A value may be a `Draw`, taken from the class's own
random stream of the seed (a mount's tilt, a slip's angle): same class and seed, same
log. Rows apply in order, so a later row overrides an earlier one.

The thesis class writes the native log; the barometer class a Sensor Logger export from
an iPhone (sensorlogger_writer.py: the phone CSV has no barometer column); the others a
phone's CSV export (phone_writer.py), their axes in g as iOS reports them. Any class also
writes as a Sensor Logger export (`write(..., log_format=SENSORLOGGER)`).
"""

from __future__ import annotations

import math
import os
import zlib
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from gpsg_viz.simulate.drive import DriveParams, Matrix3, Mount, SimulatedDrive, simulate_drive
from gpsg_viz.simulate.native_writer import write_native_log, write_truth_csv
from gpsg_viz.simulate.phone_writer import write_phone_csv
from gpsg_viz.simulate.sensorlogger_writer import write_sensorlogger

NATIVE, PHONE_CSV = "native", "phone CSV"
SENSORLOGGER = "sensorlogger"  # a Sensor Logger export, whatever the class writes itself
LINE_CHARS = 76  # `name: summary` fits one line of --help (80 columns, indented)


@dataclass(frozen=True)
class Draw:
    """A value drawn from the class's own stream: `make(rng, fields_so_far)`; `span` says
    what it can be, for the docs."""

    span: str
    make: Callable[[np.random.Generator, dict[str, object]], object]


Field = tuple[str, str, object]  # (what it emulates, DriveParams field, value or Draw)


def _rotation(axis: str, deg: float) -> np.ndarray:
    """The rotation by `deg` about a car axis (forward, left, up), right-handed."""
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    i, j = {"forward": (1, 2), "left": (2, 0), "up": (0, 1)}[axis]
    m = np.eye(3)
    m[i, i] = m[j, j] = c
    m[i, j], m[j, i] = -s, s
    return m


def turned(rows: Matrix3, *turns: tuple[str, float]) -> Matrix3:
    """A mount's rows (sensor axes in car axes) after the phone is turned by `turns` in
    order, each (car axis, degrees): the axes r become Q r, the rows R Q^T."""
    m = np.asarray(rows, dtype=np.float64)
    for axis, deg in turns:
        m = m @ _rotation(axis, deg).T
    return tuple(tuple(float(v) for v in row) for row in m)  # type: ignore[return-value]


# a phone lying face up with its top forward: x to the right, y forward, z up
FLAT_Y_FORWARD: Matrix3 = ((0.0, -1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0))
# a phone on its edge in a dash mount, screen to the driver: x up, y left, z backward
DASH_EDGE: Matrix3 = ((0.0, 0.0, 1.0), (0.0, 1.0, 0.0), (-1.0, 0.0, 0.0))


def _dash_mount(rng: np.random.Generator, _: dict[str, object]) -> Mount:
    pitch, yaw = rng.uniform(3.0, 8.0), rng.uniform(-4.0, 4.0)
    return Mount(turned(DASH_EDGE, ("left", -pitch), ("up", yaw)))  # leaning back, askew


def _slip_mount(rng: np.random.Generator, so_far: dict[str, object]) -> Mount:
    angle = rng.uniform(20.0, 40.0) * rng.choice((-1.0, 1.0))
    half_s = float(so_far["duration_s"]) / 2  # type: ignore[arg-type]
    return Mount(FLAT_Y_FORWARD, slip_s=half_s, slipped=turned(FLAT_Y_FORWARD, ("up", angle)))


def _askew_mount(rng: np.random.Generator, _: dict[str, object]) -> Mount:
    angle = rng.uniform(5.0, 20.0) * rng.choice((-1.0, 1.0))
    return Mount(turned(FLAT_Y_FORWARD, ("up", angle)))  # lying on the console, turned


# the rows every phone class starts from (its own rows follow, and may override them)
PHONE_FIELDS: tuple[Field, ...] = (
    ("an iPhone's accelerometer, about 25 Hz", "accel_hz", 25),
    ("its readings as floats, not whole counts", "integer_counts", False),
    ("its noise: spread ~0.6 counts standing, ~3 moving", "accel_noise_standing_counts", 0.35),
    ("", "accel_noise_driving_counts", 1.8),
    ("a forward bias of 0.6 counts (0.01 g)", "static_bias_counts", 0.6),
    ("", "drive_bias_counts", 0.6),
    ("GPS speed 1 s late", "gps_lag_s", 1.0),
    ("GPS speed noise 0.5 km/h", "gps_speed_noise_kmh", 0.5),
    ("GPS position and altitude jitter, at rest too", "gps_noise_at_rest", True),
    ("", "gps_position_noise_m", 2.0),
    ("", "gps_alt_noise_m", 3.0),
    ("lying flat, y forward", "mount", Mount(FLAT_Y_FORWARD)),
    ("Iowa City, east", "start_lat_deg", 41.66),
    ("", "start_lon_deg", -91.54),
    ("", "start_utc", "2019-05-24T23:00:00"),
)
_CITY_CRUISE = Draw("40-60 km/h", lambda rng, _: float(rng.uniform(40.0, 60.0)))
_HIGHWAY: tuple[Field, ...] = (
    *PHONE_FIELDS,
    ("highway: 100 km/h, then 110, 90, 100, never stopping", "cycle", "highway"),
    ("", "cruise_speed_kmh", 100.0),
    (
        "entered anywhere in the 240 s cycle",
        "cycle_start_s",
        Draw("0-240 s", lambda r, _: float(r.uniform(0.0, 240.0))),
    ),
    ("grades within +-4.5 % (rolling)", "grade", "rolling"),
    ("600 s", "duration_s", 600.0),
)


@dataclass(frozen=True)
class DeviceClass:
    """A device class with its seed; `duration_s` None: the class's own length."""

    seed: int = 1
    duration_s: float | None = None

    name: ClassVar[str]
    summary: ClassVar[str]  # one line (`name: summary` in LINE_CHARS), for --help and docs
    writes: ClassVar[str]  # NATIVE, PHONE_CSV or SENSORLOGGER
    platform: ClassVar[str] = "android"  # whose Sensor Logger export it writes, as one
    fields: ClassVar[tuple[Field, ...]]

    def values(self) -> dict[str, object]:
        """The DriveParams fields the class sets, draws drawn, in the table's order."""
        stream = np.random.SeedSequence(self.seed, spawn_key=(1000, zlib.crc32(self.name.encode())))
        rng = np.random.default_rng(stream)
        out: dict[str, object] = {}
        for _, key, value in self.fields:
            if key == "duration_s" and self.duration_s is not None:
                value = self.duration_s
            out[key] = value.make(rng, out) if isinstance(value, Draw) else value
        if self.duration_s is not None:
            out["duration_s"] = self.duration_s
        return out

    @property
    def suffix(self) -> str:
        """The file name ending of the log the class writes itself."""
        return {NATIVE: ".log", SENSORLOGGER: ".zip"}.get(self.writes, ".csv")

    def params(self) -> DriveParams:
        return DriveParams(seed=self.seed, **self.values())  # type: ignore[arg-type]

    def write(
        self,
        path: str | os.PathLike[str],
        truth: str | os.PathLike[str] | None = None,
        log_format: str | None = None,
    ) -> SimulatedDrive:
        """Write the class's log to `path` (and the true speed per epoch to `truth`);
        `log_format` SENSORLOGGER writes it as a Sensor Logger export (a folder, or a .zip
        where `path` ends in .zip) instead of the class's own format."""
        params = self.params()
        drive = simulate_drive(params)
        if log_format == SENSORLOGGER or (log_format is None and self.writes == SENSORLOGGER):
            write_sensorlogger(path, drive, params, platform=self.platform)
        elif log_format is not None:
            raise ValueError(f"log_format must be None or {SENSORLOGGER!r}, not {log_format!r}")
        elif self.writes == NATIVE:
            write_native_log(path, drive, params, metadata={"device_class": self.name})
        else:
            write_phone_csv(path, drive, params)
        if truth is not None:
            write_truth_csv(truth, drive)
        return drive


@dataclass(frozen=True)
class Thesis(DeviceClass):
    name: ClassVar[str] = "thesis"
    summary: ClassVar[str] = "native board: 10 Hz counts, GPS 2 s late, bias 1.3, moving at start"
    writes: ClassVar[str] = NATIVE
    fields: ClassVar[tuple[Field, ...]] = (
        ("10 accelerometer samples per 1 Hz fix, whole counts, 64 per g", "accel_hz", 10),
        ("GPS speed 2 s late", "gps_lag_s", 2.0),
        ("a forward bias of 1.3 counts, in neutral and in gear", "static_bias_counts", 1.3),
        ("", "drive_bias_counts", 1.3),
        ("a smooth car: moving spread ~0.85 counts", "accel_noise_driving_counts", 0.4),
        ("", "accel_noise_standing_counts", 0.25),
        ("the thesis cycle entered at 25 s: moving at the first fix", "cycle_start_s", 25.0),
        ("500 s", "duration_s", 500.0),
    )


@dataclass(frozen=True)
class Dash(DeviceClass):
    name: ClassVar[str] = "dash"
    summary: ClassVar[str] = "phone on its edge in a dash mount: gravity on x, forward -z, tilted"
    writes: ClassVar[str] = PHONE_CSV
    fields: ClassVar[tuple[Field, ...]] = (
        *PHONE_FIELDS,
        (
            "on its edge, screen to the driver, leaning back 3-8 degrees, askew up to 4",
            "mount",
            Draw("pitch 3 to 8, yaw -4 to 4 degrees", _dash_mount),
        ),
        ("the thesis cycle in town", "cruise_speed_kmh", _CITY_CRUISE),
        ("500 s", "duration_s", 500.0),
    )


@dataclass(frozen=True)
class Highway(DeviceClass):
    name: ClassVar[str] = "highway"
    summary: ClassVar[str] = "flat phone, y forward, 90-110 km/h, grades +-5 %, no barometer"
    writes: ClassVar[str] = PHONE_CSV
    fields: ClassVar[tuple[Field, ...]] = _HIGHWAY


@dataclass(frozen=True)
class Segment(DeviceClass):
    name: ClassVar[str] = "segment"
    summary: ClassVar[str] = "the highway phone, a 60 s log, moving throughout"
    writes: ClassVar[str] = PHONE_CSV
    fields: ClassVar[tuple[Field, ...]] = (*_HIGHWAY, ("a 60 s segment", "duration_s", 60.0))


@dataclass(frozen=True)
class StopGo(DeviceClass):
    name: ClassVar[str] = "stopgo"
    summary: ClassVar[str] = "flat phone in stop-and-go city traffic, a third of the time standing"
    writes: ClassVar[str] = PHONE_CSV
    fields: ClassVar[tuple[Field, ...]] = (
        *PHONE_FIELDS,
        (
            "stand 8 s, go, stop at 37 s, stand 11 s, go, stop at 79 s, stand 11 s",
            "cycle",
            "stopgo",
        ),
        ("", "cruise_speed_kmh", Draw("25-40 km/h", lambda rng, _: float(rng.uniform(25.0, 40.0)))),
        ("450 s", "duration_s", 450.0),
    )


@dataclass(frozen=True)
class Accel1Hz(DeviceClass):
    name: ClassVar[str] = "accel1hz"
    summary: ClassVar[str] = "flat phone logging its accelerometer at 1 Hz: one sample per fix"
    writes: ClassVar[str] = PHONE_CSV
    fields: ClassVar[tuple[Field, ...]] = (
        *PHONE_FIELDS,
        ("one accelerometer sample per GPS fix", "accel_hz", 1),
        ("the thesis cycle in town", "cruise_speed_kmh", _CITY_CRUISE),
        ("500 s", "duration_s", 500.0),
    )


@dataclass(frozen=True)
class Slip(DeviceClass):
    name: ClassVar[str] = "slip"
    summary: ClassVar[str] = "flat phone that slips halfway: its axes turn 20-40 degrees about up"
    writes: ClassVar[str] = PHONE_CSV
    fields: ClassVar[tuple[Field, ...]] = (
        *PHONE_FIELDS,
        ("the thesis cycle in town", "cruise_speed_kmh", _CITY_CRUISE),
        ("500 s", "duration_s", 500.0),
        (
            "flat, y forward, then turned 20-40 degrees either way about the vertical at half time",
            "mount",
            Draw("+-20-40 degrees at duration / 2", _slip_mount),
        ),
    )


@dataclass(frozen=True)
class Winding(DeviceClass):
    name: ClassVar[str] = "winding"
    summary: ClassVar[str] = "flat phone turned 5-20 degrees, on a winding town road: bends"
    writes: ClassVar[str] = PHONE_CSV
    fields: ClassVar[tuple[Field, ...]] = (
        *PHONE_FIELDS,
        (
            "lying flat, turned 5-20 degrees either way about the vertical",
            "mount",
            Draw("+-5-20 degrees about up", _askew_mount),
        ),
        ("the thesis cycle in town", "cruise_speed_kmh", _CITY_CRUISE),
        ("bends of 80-150 m radius, 30-70 degrees: 0.9-2.4 m/s^2 at 50 km/h", "bends", "winding"),
        ("no GPS course, as the shared iPhone drives: the track's bearings", "gps_course", False),
        ("500 s", "duration_s", 500.0),
    )


def _uniform(low: float, high: float) -> Callable[[np.random.Generator, dict], float]:
    return lambda rng, _: float(rng.uniform(low, high))


@dataclass(frozen=True)
class Barometer(DeviceClass):
    name: ClassVar[str] = "barometer"
    summary: ClassVar[str] = "iPhone with a barometer (Sensor Logger), in town on rolling hills"
    writes: ClassVar[str] = SENSORLOGGER
    platform: ClassVar[str] = "ios"
    fields: ClassVar[tuple[Field, ...]] = (
        *PHONE_FIELDS,
        ("the thesis cycle in town", "cruise_speed_kmh", _CITY_CRUISE),
        ("grades within +-4.5 % (rolling): 700 m waves, 50 s at 50 km/h", "grade", "rolling"),
        ("a barometer, as the shared iPhones have", "barometer", True),
        ("its height's noise 0.05-0.2 m", "baro_noise_m", Draw("0.05-0.2 m", _uniform(0.05, 0.2))),
        (
            "its filter 1-4 s (a first-order lag: that late)",
            "baro_smoothing_s",
            Draw("1-4 s", _uniform(1.0, 4.0)),
        ),
        (
            "the cabin's pressure: 0.05-0.2 v^2/2g of apparent height",
            "baro_cabin",
            Draw("0.05-0.2", _uniform(0.05, 0.2)),
        ),
        ("500 s", "duration_s", 500.0),
    )


DEVICE_CLASSES: dict[str, type[DeviceClass]] = {
    cls.name: cls
    for cls in (Thesis, Dash, Highway, Segment, StopGo, Accel1Hz, Slip, Winding, Barometer)
}


def device_class(name: str, seed: int = 1, duration_s: float | None = None) -> DeviceClass:
    """The class called `name` with that seed; a ValueError naming the classes otherwise."""
    cls = DEVICE_CLASSES.get(name)
    if cls is None:
        raise ValueError(f"unknown device class {name!r}: give one of {', '.join(DEVICE_CLASSES)}")
    return cls(seed=seed, duration_s=duration_s)


_CAR_AXIS_NAMES = (("forward", "back"), ("left", "right"), ("up", "down"))


def _mount_text(mount: Mount) -> str:
    """`x right, y forward, z up` for a mount along the car's axes, else its rows."""
    names = []
    for axis, row in zip("xyz", mount.rotation, strict=True):
        exact = [i for i, v in enumerate(row) if abs(v) == 1.0]
        if not exact:
            return f"Mount{mount.rotation}"
        names.append(f"{axis} {_CAR_AXIS_NAMES[exact[0]][row[exact[0]] < 0]}")
    return ", ".join(names)


def describe(rows: Iterable[Field]) -> list[str]:
    """Rows of a class's table as lines `field = value: what it emulates` (draws by their
    span, mounts by their axes)."""
    lines = []
    for what, key, value in rows:
        if isinstance(value, Draw):
            shown = f"drawn from {value.span}"
        elif isinstance(value, Mount):
            shown = _mount_text(value)
        else:
            shown = repr(value)
        lines.append(f"{key} = {shown}" + (f": {what}" if what else ""))
    return lines


__all__ = [
    "DEVICE_CLASSES",
    "NATIVE",
    "PHONE_CSV",
    "PHONE_FIELDS",
    "SENSORLOGGER",
    "DeviceClass",
    "Draw",
    "describe",
    "device_class",
    "turned",
]
