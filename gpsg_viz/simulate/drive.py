"""Seeded synthetic replica of the thesis drive (METHOD.md sections 1-4).

A GPS + MMA7455L car log with a known truth, so every method can be scored
against the true speed. Pure numpy: the recorder and CLI live elsewhere.

The motion is described by a piecewise-linear acceleration (trapezoids: ramp up,
hold, ease off), so speed is piecewise ~linear like the thesis curves and every
quantity is evaluated in closed form at any time, vectorised, for logs of any
length. The 125 s cycle repeats back to back for longer drives.

The road can climb and fall (`DriveParams.grade`, see `grade_profile`): the
driver holds the same speeds uphill, the accelerometer feels the slope, and the
GPS reports altitude. Sign convention (an accelerometer measures specific force,
the reaction to gravity plus the kinematic acceleration): with the sensor's x
axis pointing forward along a road of pitch theta (uphill > 0),

    x = a_along_road + g * sin(theta)      z = g * cos(theta)

so a car standing on an uphill slope reads +g sin(theta) forward: the road's
reaction holding it (normal force plus braking friction) points straight up,
and the forward axis, tilted nose-up by theta, sees +g sin(theta) of it. On a
downhill slope the reading is negative; on the flat z reads +1 g.

The road can wind (`DriveParams.bends`, bends.py): the car then feels v^2 k toward the
bend's centre, yaws at v k, and its GPS reports the turning course (with the Doppler's
noise) and the winding track. A straight road (the default) leaves every value as it was.

A phone's gyroscope (`simulate_gyro`) sees the car turn: its pitch changes at
d(pitch)/dt = d(pitch)/ds * speed, about the car's left axis (nose up is negative about
left, right-handed), it yaws in bends, turned into the sensor's axes by the mount, plus
a constant bias and white noise drawn from a stream of their own: the other values of a
seed are the same with or without it.

Other devices (devices.py) reuse the same motion: another drive cycle (`DRIVE_CYCLES`,
entered anywhere with `cycle_start_s`), a sensor turned in the car (`Mount`, which may
slip once), readings kept as floats (a phone's, `integer_counts=False`) and a GPS whose
position jitters at rest too (`gps_noise_at_rest`). Their defaults are the thesis board's,
and leave its logs byte for byte as they were.
"""

from __future__ import annotations

import functools
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gpsg_viz.errors import GpsgError
from gpsg_viz.simulate.bends import BendProfile, bend_profile
from gpsg_viz.units import EARTH_RADIUS_M, GRAVITY_MS2, KMH_PER_MS

COUNTS_MIN, COUNTS_MAX = -128, 127  # MMA7455L 8-bit mode, +-2 g

# One cycle of the thesis drive [4.2.1]: (start_s, ramp_up_s, hold_s, ease_off_s,
# speed change as a fraction of the cruise speed). Standing 0-18 s, accelerate,
# cruise, brake to a stop near 68 s, stand, accelerate from 80 s, cruise, brake to
# a stop at 119.5 s, stand to the end of the cycle.
CYCLE_S = 125.0
_PHASES: tuple[tuple[float, float, float, float, float], ...] = (
    (18.0, 1.0, 5.0, 6.5, +1.0),  # 18-30.5 s: ~1.44 m/s^2, easing off into cruise
    (56.5, 1.5, 6.5, 3.0, -1.0),  # 56.5-67.5 s: brake ~1.44 m/s^2 to a stop
    (80.0, 1.0, 5.5, 6.5, +1.0),  # 80-93 s: ~1.37 m/s^2
    (109.0, 1.5, 6.0, 3.0, -1.0),  # 109-119.5 s: brake ~1.53 m/s^2; GPS reads 0 by 125 s
)


@dataclass(frozen=True)
class DriveCycle:
    """One repeating cycle of a drive: a piecewise-linear acceleration of trapezoids.

    `phases` are (start_s, ramp_up_s, hold_s, ease_off_s, speed change as a fraction of
    the cruise speed), in time order within [0, period_s); the changes sum to zero so the
    cycle repeats. The car enters the cycle at `start_fraction` of the cruise speed
    (0: standing) and, before it (t < 0 with no `cycle_start_s`), keeps that speed.
    """

    period_s: float
    phases: tuple[tuple[float, float, float, float, float], ...]
    start_fraction: float = 0.0


DRIVE_CYCLES: dict[str, DriveCycle] = {
    "thesis": DriveCycle(CYCLE_S, _PHASES),
    # cruising at the cruise speed, then +10 %, -20 %, +10 % (100 km/h: 110, 90, 100),
    # gently (0.2-0.3 m/s^2), never stopping
    "highway": DriveCycle(
        240.0,
        ((20.0, 4.0, 8.0, 6.0, +0.1), (80.0, 4.0, 14.0, 6.0, -0.2), (170.0, 4.0, 8.0, 6.0, +0.1)),
        start_fraction=1.0,
    ),
    # city traffic: stand 0-8 s, go to the cruise speed, stop at 37 s, stand to 48 s, go
    # to 70 % of it, stop at 79 s, stand to 90 s: a third of the time standing
    "stopgo": DriveCycle(
        90.0,
        (
            (8.0, 1.5, 3.0, 3.5, +1.0),
            (30.0, 1.0, 3.5, 2.5, -1.0),
            (48.0, 1.5, 2.5, 3.0, +0.7),
            (73.0, 1.0, 3.0, 2.0, -0.7),
        ),
    ),
}

Matrix3 = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]
CAR_AXES: Matrix3 = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


@dataclass(frozen=True)
class Mount:
    """How the sensor sits in the car, so a phone's axes need not be the car's.

    The rows of `rotation` are the sensor's x, y and z axes in the car's (forward, left,
    up) axes: a sensor reading is `rotation @ specific_force_in_car_axes`. From `slip_s`
    on (the phone slipped in its mount), `slipped` holds instead.
    """

    rotation: Matrix3 = CAR_AXES
    slip_s: float | None = None
    slipped: Matrix3 | None = None

    def __post_init__(self) -> None:
        if (self.slip_s is None) != (self.slipped is None):
            raise ValueError("a mount that slips needs both slip_s and slipped")
        for matrix in (self.rotation, self.slipped):
            if matrix is None:
                continue
            m = np.asarray(matrix, dtype=np.float64)
            if m.shape != (3, 3) or not np.allclose(m @ m.T, np.eye(3), atol=1e-9):
                raise ValueError("a mount's rotation must be a 3x3 orthonormal matrix")
            if np.linalg.det(m) < 0:
                raise ValueError("a mount's rotation must keep the axes right-handed")

    def apply(self, t_s: np.ndarray, car: np.ndarray) -> np.ndarray:
        """Readings (n, 3) in the sensor's axes of vectors (n, 3) in the car's, at times t_s."""
        out = car @ np.asarray(self.rotation, dtype=np.float64).T
        if self.slip_s is not None:
            after = np.asarray(t_s) >= self.slip_s
            out[after] = car[after] @ np.asarray(self.slipped, dtype=np.float64).T
        return out


class GradeProfileError(GpsgError, ValueError):
    """A grade profile that cannot be used: unknown name, unreadable or malformed CSV."""


GRADE_CSV_HEADER = ("distance_m", "grade_percent")
MAX_GRADE_PERCENT = 100.0  # 45 degrees: steeper is no road


class GradeProfile:
    """Road grade along the road, piecewise linear in distance, and the altitude it builds.

    Knots (distance_m, grade_percent) with grade_percent = 100 * tan(pitch), the
    road engineer's rise over run. Between knots the grade is linear in distance;
    before the first knot the first value holds, beyond the last the last value
    holds. With `period_m` the table covers [0, period_m] and repeats (the first
    and last knots are then at 0 and period_m).

    Altitude is the exact integral of sin(pitch) over distance along the road
    (closed form per linear piece), so it does not drift over day-long drives.
    """

    __slots__ = (
        "_cum_rise",
        "_p",
        "_period_rise",
        "distance_m",
        "grade_percent",
        "name",
        "period_m",
    )

    def __init__(
        self,
        name: str,
        distance_m: np.ndarray,
        grade_percent: np.ndarray,
        period_m: float | None = None,
    ) -> None:
        d = np.array(distance_m, dtype=np.float64)
        g = np.array(grade_percent, dtype=np.float64)
        if d.ndim != 1 or d.shape != g.shape or len(d) == 0:
            raise ValueError("a grade profile needs matching 1-D distance and grade arrays")
        if np.any(np.diff(d) <= 0):
            raise ValueError("grade profile distances must increase strictly")
        if period_m is not None and (d[0] != 0.0 or d[-1] != period_m):
            raise ValueError("a periodic grade profile's knots must span [0, period_m]")
        d.flags.writeable = False
        g.flags.writeable = False
        self.name = name
        self.distance_m = d
        self.grade_percent = g
        self.period_m = period_m
        self._p = g / 100.0  # tan(pitch)
        # rise over each linear piece: integral of p / sqrt(1 + p^2) ds
        self._cum_rise = np.concatenate([[0.0], np.cumsum(_piece_rise(np.diff(d), self._p))])
        self._period_rise = float(self._cum_rise[-1]) if period_m is not None else 0.0

    def __repr__(self) -> str:
        period = f", period {self.period_m:g} m" if self.period_m is not None else ""
        return f"GradeProfile({self.name!r}, {len(self.distance_m)} knots{period})"

    @property
    def is_flat(self) -> bool:
        return bool(np.all(self.grade_percent == 0.0))

    def _wrap(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(whole periods, distance within the table) for distances s along the road."""
        if self.period_m is None:
            return np.zeros_like(s), s
        n = np.floor(s / self.period_m)
        return n, s - n * self.period_m

    def grade_percent_at(self, distance_m: np.ndarray) -> np.ndarray:
        """Grade (%, uphill > 0) at distances along the road."""
        s = np.asarray(distance_m, dtype=np.float64)
        _, local = self._wrap(s)
        return np.interp(local, self.distance_m, self.grade_percent)

    def grade_rad(self, distance_m: np.ndarray) -> np.ndarray:
        """Road pitch (rad, uphill > 0) at distances along the road."""
        return np.arctan(self.grade_percent_at(distance_m) / 100.0)

    def _rise_from_first_knot(self, local: np.ndarray) -> np.ndarray:
        d, p = self.distance_m, self._p
        inside = np.clip(local, d[0], d[-1])
        seg = np.clip(np.searchsorted(d, inside, side="right") - 1, 0, max(len(d) - 2, 0))
        p_at = np.interp(inside, d, p)
        rise = self._cum_rise[seg] + _piece_rise(inside - d[seg], p[seg], p_at)
        # outside the table the end values hold: a straight slope
        below, above = np.minimum(local - d[0], 0.0), np.maximum(local - d[-1], 0.0)
        return rise + below * _sin_of_tan(p[0]) + above * _sin_of_tan(p[-1])

    def rise_m(self, distance_m: np.ndarray) -> np.ndarray:
        """Altitude gained (m) from distance 0 to distances along the road."""
        s = np.asarray(distance_m, dtype=np.float64)
        n, local = self._wrap(s)
        zero = self._rise_from_first_knot(np.zeros(1))[0]
        return n * self._period_rise + self._rise_from_first_knot(local) - zero


def _sin_of_tan(p: np.ndarray | float) -> np.ndarray:
    return np.asarray(p) / np.sqrt(1.0 + np.square(p))


def _piece_rise(ds: np.ndarray, p_a: np.ndarray, p_b: np.ndarray | None = None) -> np.ndarray:
    """Integral of sin(atan p) over ds of road where p runs linearly from p_a to p_b.

    With k = dp/ds it is (sqrt(1+p_b^2) - sqrt(1+p_a^2)) / k, rewritten without
    the division so it holds for k = 0 and does not cancel for small k.
    """
    if p_b is None:  # knot to knot: p_a is the whole knot series
        p_a, p_b = p_a[:-1], p_a[1:]
    return ds * (p_a + p_b) / (np.sqrt(1.0 + p_a**2) + np.sqrt(1.0 + p_b**2))


HILLS_WAVELENGTHS_M = (400.0, 300.0)  # rolling hills: 2 % and 1 % sines, repeating every 1200 m
HILLS_AMPLITUDES_PERCENT = (2.0, 1.0)
HILLS_PERIOD_M = 1200.0
HILLS_KNOT_SPACING_M = 5.0
# highway grades: 3 % and 1.5 % sines, within +-4.5 %, repeating every 12.6 km
ROLLING_WAVELENGTHS_M = (1800.0, 700.0)
ROLLING_AMPLITUDES_PERCENT = (3.0, 1.5)
ROLLING_PERIOD_M = 12600.0
ROLLING_KNOT_SPACING_M = 10.0


def _sine_profile(
    name: str,
    amplitudes_percent: tuple[float, ...],
    wavelengths_m: tuple[float, ...],
    period_m: float,
    spacing_m: float,
) -> GradeProfile:
    """A sum of sines tabulated every `spacing_m`, level at the period's ends so it repeats."""
    n_knots = round(period_m / spacing_m) + 1
    s = np.linspace(0.0, period_m, n_knots)
    g = sum(
        a * np.sin(2 * np.pi * s / w)
        for a, w in zip(amplitudes_percent, wavelengths_m, strict=True)
    )
    g[-1] = g[0] = 0.0  # exact zeros at the period's ends, so the table repeats seamlessly
    return GradeProfile(name, s, np.round(g, 12), period_m=period_m)


@functools.cache
def _named_profile(name: str) -> GradeProfile:
    if name == "flat":
        return GradeProfile("flat", [0.0], [0.0])
    if name == "steady":
        return GradeProfile("steady", [0.0], [2.0])
    if name == "descent":
        return GradeProfile("descent", [0.0], [-2.0])
    if name == "hills":
        return _sine_profile(
            "hills",
            HILLS_AMPLITUDES_PERCENT,
            HILLS_WAVELENGTHS_M,
            HILLS_PERIOD_M,
            HILLS_KNOT_SPACING_M,
        )
    if name == "rolling":
        return _sine_profile(
            "rolling",
            ROLLING_AMPLITUDES_PERCENT,
            ROLLING_WAVELENGTHS_M,
            ROLLING_PERIOD_M,
            ROLLING_KNOT_SPACING_M,
        )
    raise KeyError(name)


GRADE_PROFILES = ("flat", "hills", "steady", "descent", "rolling")


def load_grade_csv(path: str | os.PathLike[str]) -> GradeProfile:
    """Read a CSV of `distance_m,grade_percent` rows (header required) as a GradeProfile.

    Distances in metres along the road, strictly increasing; grades in percent
    (100 * tan(pitch), uphill > 0), finite, at most 100 % either way. Blank lines
    and lines starting with `#` are skipped. Raises GradeProfileError (a
    ValueError) naming the file and line of the first problem.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError:
        raise GradeProfileError("grade profile is not a UTF-8 text CSV", path) from None
    except OSError as exc:
        raise GradeProfileError(f"cannot read the grade profile: {exc.strerror}", path) from None
    header_seen = False
    dist: list[float] = []
    grade: list[float] = []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        cells = [c.strip() for c in line.split(",")]
        if not header_seen:
            if tuple(c.lower() for c in cells) != GRADE_CSV_HEADER:
                raise GradeProfileError(
                    f"grade profile must start with the header {','.join(GRADE_CSV_HEADER)!r}, "
                    f"got {line!r}",
                    path,
                    lineno,
                )
            header_seen = True
            continue
        if len(cells) != 2:
            raise GradeProfileError(
                f"expected 2 values (distance_m,grade_percent), got {len(cells)}: {line!r}",
                path,
                lineno,
            )
        try:
            d, g = float(cells[0]), float(cells[1])
        except ValueError:
            raise GradeProfileError(f"not a number: {line!r}", path, lineno) from None
        if not (math.isfinite(d) and math.isfinite(g)):
            raise GradeProfileError(f"values must be finite: {line!r}", path, lineno)
        if dist and d <= dist[-1]:
            raise GradeProfileError(
                f"distance_m must increase strictly: {d:g} after {dist[-1]:g}", path, lineno
            )
        if abs(g) > MAX_GRADE_PERCENT:
            raise GradeProfileError(
                f"grade {g:g} % is steeper than {MAX_GRADE_PERCENT:g} % (45 degrees)", path, lineno
            )
        dist.append(d)
        grade.append(g)
    if not header_seen:
        raise GradeProfileError(
            f"grade profile is empty: expected the header {','.join(GRADE_CSV_HEADER)!r} "
            "and at least one row",
            path,
        )
    if not dist:
        raise GradeProfileError("grade profile has a header but no rows", path)
    return GradeProfile(str(path), dist, grade)


def grade_profile(spec: str | os.PathLike[str]) -> GradeProfile:
    """The grade profile a `DriveParams.grade` names: a named profile or a CSV path.

    Named profiles (grade_percent = 100 * tan(pitch), uphill > 0):

    - "flat": 0 % everywhere (the thesis's road; logs stay byte-identical).
    - "hills": rolling hills, 2 % * sin(2 pi s / 400 m) + 1 % * sin(2 pi s / 300 m)
      at distance s along the road, within +-2.93 %, repeating every 1200 m
      (tabulated every 5 m and linear between). Starts level at s = 0, so the
      standing start and the static bias are unaffected; the grade changes
      along the road and within any 30 s outage at cruise, and the car stops on
      slopes later in the cycle. The altitude stays between the start and
      3.3 m above it.
    - "steady": a constant +2 % climb from the start (the car also stands on it),
      for testing a grade estimate on a steady slope: forward counts at rest are
      offset by 64 * sin(atan 0.02) = 1.28, altitude rises 0.019996 m per metre.
    - "descent": a constant -2 % (the mirror of "steady").
    - "rolling": highway grades, 3 % * sin(2 pi s / 1800 m) + 1.5 % * sin(2 pi s / 700 m),
      within +-4.5 %, repeating every 12.6 km (tabulated every 10 m). Starts level;
      at 100 km/h a 30 s outage crosses most of a 700 m wave.

    Constant slopes run on for the whole drive (an hour of "steady" climbs ~490 m).

    Anything else is read as a CSV path (`load_grade_csv`); an unknown name
    that is not a file raises GradeProfileError (a ValueError).
    """
    text = os.fspath(spec)
    if text in GRADE_PROFILES:
        return _named_profile(text)
    path = Path(text)
    if not path.is_file():
        raise GradeProfileError(
            f"unknown grade profile {text!r}: give one of {', '.join(GRADE_PROFILES)}, "
            "or the path of a CSV file of distance_m,grade_percent"
            + (" (this path is a directory)" if path.is_dir() else "")
        )
    return load_grade_csv(path)


@dataclass(frozen=True)
class DriveParams:
    """Everything that shapes a simulated drive; same params (seed included) give the same log.

    `grade` names the road's grade profile or a CSV of it (see `grade_profile`);
    a CSV is read when the params are made, so a bad file fails here, with a
    GradeProfileError (a ValueError). `gga` chooses whether the log carries a
    GGA sentence (altitude) after every RMC: None = only when `grade` is not
    "flat", so flat logs keep the thesis's RMC-only form byte for byte.
    """

    seed: int = 2009
    duration_s: float = 125.0
    accel_hz: int = 1  # accelerometer samples per 1 Hz GPS epoch
    gps_lag_s: float = 5.0  # GPS reports the true speed this late [4.2.1]
    counts_per_g: int = 64
    static_bias_counts: float = -0.137  # forward-axis bias in neutral [4.1]
    gear_change_s: float = 7.0  # neutral -> drive; the bias changes here
    drive_bias_counts: float = 0.6  # forward-axis bias in gear (engine vibration)
    accel_noise_standing_counts: float = 0.5  # noise sigma per sample, car at rest
    accel_noise_driving_counts: float = 1.0  # noise sigma per sample, car moving
    gps_speed_noise_kmh: float = 0.4
    gps_position_noise_m: float = 1.0  # only while moving, like a SiRF static filter
    cruise_speed_kmh: float = 45.5
    start_lat_deg: float = 24.78
    start_lon_deg: float = 121.0
    course_deg: float = 90.0  # the road runs east
    start_utc: str = "2009-03-01T08:00:00"  # first GPS fix
    grade: str = "flat"  # named grade profile or CSV path: see grade_profile()
    start_alt_m: float = 100.0  # true altitude (m above MSL) at the start
    gps_alt_noise_m: float = 1.5  # GPS vertical noise sigma, only while moving
    gga: bool | None = None  # write GGA (altitude) sentences; None = when grade != "flat"
    cycle: str = "thesis"  # the drive cycle that repeats: a name of DRIVE_CYCLES
    cycle_start_s: float = 0.0  # how far into the (repeating) cycle the log begins
    mount: Mount | None = None  # the sensor's axes in the car; None: x forward, y left, z up
    integer_counts: bool = True  # whole counts in 8 bits (the MMA7455L); False: a phone's floats
    gps_noise_at_rest: bool = False  # position and altitude jitter at rest too (a phone's GPS)
    bends: str = "straight"  # named bend profile: see bends.py (straight: the course holds)
    gps_course: bool = True  # the GPS reports its course (False: NaN, a log without one)
    # a barometer (written in Sensor Logger exports, sensorlogger_writer.py): its height is
    # the altitude plus the cabin's apparent height (`baro_cabin` * v^2 / 2g: the air the
    # car's motion draws out of it), low-passed with `baro_smoothing_s` (the phone's own
    # filter: a first-order lag, so a delay of about that much), plus `baro_noise_m` noise
    barometer: bool = False
    baro_noise_m: float = 0.1
    baro_smoothing_s: float = 0.0
    baro_cabin: float = 0.0
    profile: GradeProfile = field(init=False, repr=False, compare=False)
    bend: BendProfile = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.grade, str | os.PathLike):
            raise ValueError(f"grade must be a profile name or a CSV path, got {self.grade!r}")
        object.__setattr__(self, "grade", os.fspath(self.grade))
        object.__setattr__(self, "profile", grade_profile(self.grade))
        object.__setattr__(self, "bend", bend_profile(self.bends))
        if self.gga is not None and not isinstance(self.gga, bool):
            raise ValueError(f"gga must be True, False or None (auto), got {self.gga!r}")
        if not (math.isfinite(self.gps_alt_noise_m) and self.gps_alt_noise_m >= 0):
            raise ValueError(f"gps_alt_noise_m must be >= 0, got {self.gps_alt_noise_m}")
        if not math.isfinite(self.start_alt_m):
            raise ValueError(f"start_alt_m must be finite, got {self.start_alt_m}")
        if int(self.accel_hz) != self.accel_hz or self.accel_hz < 1:
            raise ValueError(f"accel_hz must be a positive integer, got {self.accel_hz}")
        if self.duration_s < 0:
            raise ValueError(f"duration_s must be >= 0, got {self.duration_s}")
        if self.counts_per_g <= 0:
            raise ValueError(f"counts_per_g must be > 0, got {self.counts_per_g}")
        if self.gps_lag_s < 0:
            raise ValueError(f"gps_lag_s must be >= 0, got {self.gps_lag_s}")
        if self.cycle not in DRIVE_CYCLES:
            raise ValueError(
                f"unknown drive cycle {self.cycle!r}: give one of {', '.join(DRIVE_CYCLES)}"
            )
        if not (math.isfinite(self.cycle_start_s) and self.cycle_start_s >= 0):
            raise ValueError(f"cycle_start_s must be >= 0, got {self.cycle_start_s}")
        for name in ("baro_noise_m", "baro_smoothing_s", "baro_cabin"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be >= 0, got {value}")
        if self.mount is not None and not isinstance(self.mount, Mount):
            raise ValueError(f"mount must be a Mount or None, got {self.mount!r}")

    @property
    def n_epochs(self) -> int:
        """GPS fixes at t = 0, 1, ..., floor(duration_s)."""
        return int(np.floor(self.duration_s)) + 1

    @property
    def writes_gga(self) -> bool:
        """Whether the native log carries a GGA sentence after each RMC."""
        return self.gga if self.gga is not None else self.grade != "flat"


@dataclass(frozen=True, eq=False)
class SimulatedDrive:
    """The drive's truth per epoch plus what the devices reported.

    Sample i belongs to epoch i // samples_per_epoch; its time is in
    (t_(k-1), t_k], the last one exactly at the fix (epoch 0's samples precede t=0).
    """

    epoch_time_s: np.ndarray  # (n_epochs,) float, 0, 1, 2, ...
    true_speed_mps: np.ndarray  # (n_epochs,)
    gps_speed_mps: np.ndarray  # (n_epochs,) delayed, noisy, >= 0, exactly 0 at rest
    true_east_m: np.ndarray  # (n_epochs,) distance along the road (east, where it is straight)
    gps_east_m: np.ndarray  # (n_epochs,) delayed (and noisy while moving)
    lat_deg: np.ndarray  # (n_epochs,) true: a straight road follows a parallel
    true_lon_deg: np.ndarray  # (n_epochs,)
    gps_lat_deg: np.ndarray  # (n_epochs,)
    gps_lon_deg: np.ndarray  # (n_epochs,)
    course_deg: np.ndarray  # (n_epochs,)
    true_grade_rad: np.ndarray  # (n_epochs,) road pitch under the car, uphill > 0
    true_alt_m: np.ndarray  # (n_epochs,) altitude above MSL
    gps_alt_m: np.ndarray  # (n_epochs,) delayed like the other GPS values, noisy while moving
    # (n_samples, 3) in the sensor's axes (no mount: x forward, y left, z up); int16 whole
    # counts, or float64 counts (1/counts_per_g g) where params.integer_counts is False
    accel_counts: np.ndarray
    accel_tick_ms: np.ndarray  # (n_samples,) int64 device tick, 1000 at t = 0
    samples_per_epoch: int

    @property
    def true_speed_kmh(self) -> np.ndarray:
        return self.true_speed_mps * KMH_PER_MS

    @property
    def gps_speed_kmh(self) -> np.ndarray:
        return self.gps_speed_mps * KMH_PER_MS

    @property
    def accel_time_s(self) -> np.ndarray:
        """Sample times on the GPS clock, from the device tick."""
        return (self.accel_tick_ms - 1000) / 1000.0


def _cycle_knots(params: DriveParams) -> tuple[np.ndarray, np.ndarray]:
    """Knot times and accelerations (m/s^2) of one cycle's piecewise-linear acceleration."""
    cruise_mps = params.cruise_speed_kmh / KMH_PER_MS
    cycle = DRIVE_CYCLES[params.cycle]
    times = [0.0]
    accels = [0.0]
    for start_s, up_s, hold_s, ease_s, dv_frac in cycle.phases:
        # trapezoid area = peak * (up/2 + hold + ease/2) must equal the speed change
        peak_mps2 = dv_frac * cruise_mps / (up_s / 2 + hold_s + ease_s / 2)
        times += [
            start_s,
            start_s + up_s,
            start_s + up_s + hold_s,
            start_s + up_s + hold_s + ease_s,
        ]
        accels += [0.0, peak_mps2, peak_mps2, 0.0]
    times.append(cycle.period_s)
    accels.append(0.0)
    return np.asarray(times), np.asarray(accels)


def true_motion(t_s: np.ndarray, params: DriveParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """True (acceleration m/s^2, speed m/s, distance m) at times t_s, in closed form.

    The log's t = 0 falls `cycle_start_s` into the drive cycle, and the distance counts
    from there. Before the cycle's own start the car stands (a standing start) or
    cruises on at its entry speed. Exact integration of the piecewise-linear
    acceleration keeps 24 h drives drift-free and vectorised.
    """
    accel, speed, dist = _cycle_motion(
        np.asarray(t_s, dtype=np.float64) + params.cycle_start_s, params
    )
    if params.cycle_start_s:
        dist = dist - _cycle_motion(np.array([params.cycle_start_s]), params)[2][0]
    return accel, speed, dist


def _cycle_motion(
    tau_s: np.ndarray, params: DriveParams
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`true_motion` at times tau_s on the cycle's own clock (0 at its first start)."""
    knot_t, knot_a = _cycle_knots(params)
    period_s = DRIVE_CYCLES[params.cycle].period_s
    v0 = DRIVE_CYCLES[params.cycle].start_fraction * params.cruise_speed_kmh / KMH_PER_MS
    dt_knot = np.diff(knot_t)
    slope = np.divide(np.diff(knot_a), dt_knot, out=np.zeros_like(dt_knot), where=dt_knot > 0)
    # speed and distance at each knot, exact for linear acceleration between knots
    knot_v = np.concatenate([[v0], v0 + np.cumsum((knot_a[:-1] + knot_a[1:]) / 2 * dt_knot)])
    dx = knot_v[:-1] * dt_knot + knot_a[:-1] * dt_knot**2 / 2 + slope * dt_knot**3 / 6
    knot_x = np.concatenate([[0.0], np.cumsum(dx)])
    cycle_m = knot_x[-1]

    t_pos = np.maximum(tau_s, 0.0)
    n_cycle = np.floor(t_pos / period_s)
    tau = t_pos - n_cycle * period_s
    seg = np.clip(np.searchsorted(knot_t, tau, side="right") - 1, 0, len(dt_knot) - 1)
    d = tau - knot_t[seg]
    a0, j = knot_a[seg], slope[seg]
    accel = a0 + j * d
    speed = knot_v[seg] + a0 * d + j * d**2 / 2
    dist = n_cycle * cycle_m + knot_x[seg] + knot_v[seg] * d + a0 * d**2 / 2 + j * d**3 / 6
    if v0:  # before the cycle the car cruises at its entry speed
        dist = dist + v0 * np.minimum(tau_s, 0.0)
    # float round-off must not leave a standing car creeping
    speed = np.where(speed < 1e-9, 0.0, speed)
    accel = np.where(speed == 0.0, np.maximum(accel, 0.0), accel)
    accel = np.where(np.abs(accel) < 1e-12, 0.0, accel)
    return accel, speed, dist


def road_grade_rad(east_m: np.ndarray, params: DriveParams) -> np.ndarray:
    """Road pitch (rad, uphill > 0) at distances travelled along the road (params.grade).

    The accelerometer model feeds it into the forward (+g sin) and vertical
    (g cos) axes; see the module docstring for the sign convention.
    """
    return params.profile.grade_rad(east_m)


def true_altitude_m(east_m: np.ndarray, params: DriveParams) -> np.ndarray:
    """Altitude (m) at distances travelled: start_alt_m + integral of sin(pitch) over distance.

    The simulator treats distance along the road as distance east (the road's
    horizontal projection, shorter by 1 - cos(pitch) < 0.05 % at 3 %, is ignored).
    """
    return params.start_alt_m + params.profile.rise_m(east_m)


def accel_bias_counts(t_s: np.ndarray, params: DriveParams) -> np.ndarray:
    """Forward-axis bias at t_s: static in neutral, engine-driven after the gear change."""
    t_s = np.asarray(t_s, dtype=np.float64)
    return np.where(t_s < params.gear_change_s, params.static_bias_counts, params.drive_bias_counts)


def _east_to_lon_deg(east_m: np.ndarray, params: DriveParams) -> np.ndarray:
    return params.start_lon_deg + np.degrees(
        east_m / (EARTH_RADIUS_M * np.cos(np.radians(params.start_lat_deg)))
    )


def _track_lat_lon(
    distance_m: np.ndarray, params: DriveParams, left_m: np.ndarray | float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Latitude and longitude of the winding road at distances along it, `left_m` to its
    left (a GPS's position noise across the road); its first heading is `course_deg`."""
    track = params.bend.track_m(distance_m)
    heading = params.bend.heading_rad(distance_m)  # left of the first heading
    track = track + np.asarray(left_m)[..., None] * np.stack(
        [-np.sin(heading), np.cos(heading)], axis=-1
    )
    course = math.radians(params.course_deg)
    east = track[:, 0] * math.sin(course) - track[:, 1] * math.cos(course)
    north = track[:, 0] * math.cos(course) + track[:, 1] * math.sin(course)
    lat = params.start_lat_deg + np.degrees(north / EARTH_RADIUS_M)
    return lat, _east_to_lon_deg(east, params)


def _gps_course_deg(
    distance_m: np.ndarray, speed_ms: np.ndarray, params: DriveParams
) -> tuple[np.ndarray, np.ndarray]:
    """The course a GPS reports on a winding road, as late as its speed (the road's heading
    plus the Doppler's noise, atan(speed noise / speed)), and its position's noise across
    the road (m; along it, simulate_drive's), from a stream of their own: a straight
    road's values stay as they were."""
    rng = np.random.default_rng(np.random.SeedSequence(params.seed).spawn(_COURSE_STREAM + 1)[-1])
    heading_deg = params.course_deg - np.degrees(params.bend.heading_rad(distance_m))
    noise_ms = params.gps_speed_noise_kmh / KMH_PER_MS
    sigma_deg = np.degrees(np.arctan2(noise_ms, np.maximum(speed_ms, 1e-3)))
    course = (heading_deg + rng.standard_normal(distance_m.size) * sigma_deg) % 360.0
    return course, rng.normal(0.0, params.gps_position_noise_m, distance_m.size)


_SAMPLE_BLOCK = 1 << 20  # samples per generation block: bounds float temporaries (~100 MB)


def simulate_drive(params: DriveParams) -> SimulatedDrive:
    """Simulate the drive: 1 Hz truth and GPS fixes, accel_hz accelerometer samples per epoch."""
    ss = np.random.SeedSequence(params.seed)
    # a third stream for altitude: the first two (and so flat logs) are unchanged by it,
    # and a drive with hills has the same speed and accelerometer noise as the flat one
    gps_rng, accel_rng, alt_rng = (np.random.default_rng(s) for s in ss.spawn(3))

    n_ep = params.n_epochs
    epoch_t = np.arange(n_ep, dtype=np.float64)
    _, true_v, true_x = true_motion(epoch_t, params)
    _, lag_v, lag_x = true_motion(epoch_t - params.gps_lag_s, params)

    moving = lag_v > 0
    jitters = moving | params.gps_noise_at_rest  # where position and altitude are noisy
    gps_v = lag_v + gps_rng.normal(0.0, params.gps_speed_noise_kmh / KMH_PER_MS, n_ep)
    gps_v = np.where(moving, np.maximum(gps_v, 0.0), 0.0)
    gps_x = lag_x + np.where(jitters, gps_rng.normal(0.0, params.gps_position_noise_m, n_ep), 0.0)
    true_alt = true_altitude_m(true_x, params)
    alt_noise = alt_rng.normal(0.0, params.gps_alt_noise_m, n_ep)
    gps_alt = true_altitude_m(lag_x, params) + np.where(jitters, alt_noise, 0.0)

    hz = int(params.accel_hz)
    n_s = n_ep * hz
    counts = np.empty((n_s, 3), dtype=np.int16 if params.integer_counts else np.float64)
    # tick in ms: epoch k's j-th sample at t = k - 1 + (j+1)/hz, tick = 1000 * (t + 1)
    sub_ms = (np.arange(1, hz + 1, dtype=np.int64) * 1000 + hz // 2) // hz
    tick = (np.arange(n_ep, dtype=np.int64)[:, None] * 1000 + sub_ms[None, :]).ravel()
    cpg = params.counts_per_g
    for lo in range(0, n_s, _SAMPLE_BLOCK):
        hi = min(lo + _SAMPLE_BLOCK, n_s)
        i = np.arange(lo, hi, dtype=np.int64)
        t = (i // hz - 1).astype(np.float64) + ((i % hz) + 1) / hz
        a, v, x = true_motion(t, params)
        grade = road_grade_rad(x, params)
        sigma = np.where(
            v > 0, params.accel_noise_driving_counts, params.accel_noise_standing_counts
        )
        noise = accel_rng.standard_normal((hi - lo, 3)) * sigma[:, None]
        fx = (a + GRAVITY_MS2 * np.sin(grade)) / GRAVITY_MS2 * cpg + accel_bias_counts(t, params)
        fz = np.cos(grade) * cpg
        block = noise  # in the car's axes (isotropic, so it may be turned with the signal)
        block[:, 0] += fx
        block[:, 2] += fz
        if not params.bend.is_straight:  # toward the bend's centre: v^2 k on the left axis
            block[:, 1] += v * v * params.bend.curvature_per_m(x) / GRAVITY_MS2 * cpg
        if params.mount is not None:
            block = params.mount.apply(t, block)
        if params.integer_counts:
            np.rint(block, out=block)
            np.clip(block, COUNTS_MIN, COUNTS_MAX, out=block)
        counts[lo:hi] = block

    lat = np.full(n_ep, params.start_lat_deg)
    true_lat, true_lon = lat, _east_to_lon_deg(true_x, params)
    gps_lat, gps_lon = lat.copy(), _east_to_lon_deg(gps_x, params)
    course = np.full(n_ep, params.course_deg)
    if not params.bend.is_straight:
        true_lat, true_lon = _track_lat_lon(true_x, params)
        course, across_m = _gps_course_deg(lag_x, lag_v, params)
        gps_lat, gps_lon = _track_lat_lon(gps_x, params, np.where(jitters, across_m, 0.0))
    if not params.gps_course:
        course = np.full(n_ep, np.nan)
    return SimulatedDrive(
        epoch_time_s=epoch_t,
        true_speed_mps=true_v,
        gps_speed_mps=gps_v,
        true_east_m=true_x,
        gps_east_m=gps_x,
        lat_deg=true_lat,
        true_lon_deg=true_lon,
        gps_lat_deg=gps_lat,
        gps_lon_deg=gps_lon,
        course_deg=course,
        true_grade_rad=road_grade_rad(true_x, params),
        true_alt_m=true_alt,
        gps_alt_m=gps_alt,
        accel_counts=counts,
        accel_tick_ms=tick,
        samples_per_epoch=hz,
    )


GYRO_BIAS_SIGMA_RAD_S = 0.004  # a phone gyroscope's residual bias per axis, ~0.2 deg/s
GYRO_NOISE_SIGMA_RAD_S = 0.003  # white noise per sample (sensor and engine vibration)
_GYRO_STREAM = 3  # SeedSequence child of the seed: simulate_drive's streams are 0, 1, 2
_COURSE_STREAM = 4  # the course's noise on a winding road
_PITCH_STEP_M = 0.01  # the road pitch's derivative is taken over this much road


def sample_times_s(params: DriveParams) -> np.ndarray:
    """The accelerometer samples' times, as simulate_drive computes them (exactly)."""
    hz = int(params.accel_hz)
    i = np.arange(params.n_epochs * hz, dtype=np.int64)
    return (i // hz - 1).astype(np.float64) + ((i % hz) + 1) / hz


def car_rotation_rate(t_s: np.ndarray, params: DriveParams) -> np.ndarray:
    """The car's true rotation rate (n, 3), rad/s, in its (forward, left, up) axes.

    The pitch rate is d(pitch)/ds * speed (a car pitching nose up turns negatively about
    its left axis); on a winding road the yaw rate is speed * curvature about up; no roll.
    """
    _, speed, distance = true_motion(t_s, params)
    ahead = road_grade_rad(distance + _PITCH_STEP_M, params)
    behind = road_grade_rad(distance - _PITCH_STEP_M, params)
    pitch_rate = (ahead - behind) / (2 * _PITCH_STEP_M) * speed
    rate = np.zeros((np.size(t_s), 3))
    rate[:, 1] = -pitch_rate
    if not params.bend.is_straight:
        rate[:, 2] = speed * params.bend.curvature_per_m(distance)
    return rate


def simulate_gyro(
    params: DriveParams,
    *,
    bias_sigma_rad_s: float = GYRO_BIAS_SIGMA_RAD_S,
    noise_sigma_rad_s: float = GYRO_NOISE_SIGMA_RAD_S,
) -> np.ndarray:
    """The phone's gyroscope at every accelerometer sample (n, 3), rad/s, sensor axes.

    The car's rotation rate (`car_rotation_rate`) turned by the mount of the moment, plus
    a bias per axis and white noise, both from the seed's own gyroscope stream. A mount
    that slips turns the axes at once: the slip itself is not in the rates.
    """
    t = sample_times_s(params)
    rate = car_rotation_rate(t, params)
    if params.mount is not None:
        rate = params.mount.apply(t, rate)
    rng = np.random.default_rng(np.random.SeedSequence(params.seed).spawn(_GYRO_STREAM + 1)[-1])
    bias = rng.normal(0.0, bias_sigma_rad_s, 3)
    return rate + bias + rng.standard_normal(rate.shape) * noise_sigma_rad_s
