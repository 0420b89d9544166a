"""The one shape every log reader produces, whatever the input format."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

AXES = ("x", "y", "z")
# phone gyroscopes saturate at +-2000 or +-4000 deg/s (35 or 70 rad/s): a larger rate read
# is corrupt, and so is an attitude angle beyond a turn and a bit
MAX_GYRO_RAD_S = 100.0
MAX_ANGLE_RAD = 7.0


@dataclass(frozen=True)
class Diagnostic:
    """A line the reader skipped or doubted, with where and why."""

    line: int
    reason: str
    severity: str = "warning"


@dataclass(frozen=True)
class Fixes:
    """GPS fixes, one per epoch. Missing values are NaN; `valid` is the receiver's own status."""

    time_s: np.ndarray  # seconds since the first fix
    valid: np.ndarray  # bool
    speed_kmh: np.ndarray
    course_deg: np.ndarray
    lat_deg: np.ndarray
    lon_deg: np.ndarray
    line: np.ndarray  # 1-based line number of each fix in the input
    alt_m: np.ndarray | None = None  # altitude above mean sea level (GGA, phone logs); NaN gaps

    def __len__(self) -> int:
        return int(self.time_s.shape[0])


SAMPLE_BLOCK_ROWS = 1 << 20  # samples handled at a time by the method and the recorder


@dataclass(frozen=True)
class SampleBlock:
    """Consecutive samples `start`, `start + 1`, ... (see AccelSamples)."""

    start: int
    counts: np.ndarray  # (m, 3) float64
    time_s: np.ndarray  # (m,)
    epoch: np.ndarray  # (m,) int64


@dataclass(frozen=True)
class AccelSamples:
    """Raw accelerometer samples in sensor counts, each tagged with the epoch it belongs to.

    `epoch` is the index of the fix that closes the sample's epoch (METHOD.md section 9);
    samples after the last fix carry `epoch == len(fixes)` and belong to no epoch.
    """

    counts: np.ndarray  # (n, 3) float64, sensor axes x, y, z
    time_s: np.ndarray  # (n,) seconds on the fixes' timeline
    epoch: np.ndarray  # (n,) int64
    tick_ms: np.ndarray | None = None  # device tick, when the log carries it

    def __len__(self) -> int:
        return int(self.counts.shape[0])

    def blocks(self, rows: int = SAMPLE_BLOCK_ROWS) -> Iterator[SampleBlock]:
        """The samples in order, `rows` at a time (long logs keep them on disk: spill.py)."""
        for lo in range(0, len(self), rows):
            hi = min(len(self), lo + rows)
            yield SampleBlock(lo, self.counts[lo:hi], self.time_s[lo:hi], self.epoch[lo:hi])


@dataclass(frozen=True)
class Barometer:
    """Barometric height samples on the fixes' timeline: a phone's altimeter.

    It keeps measuring through a GPS outage, so road grade can be taken from it
    there. `height_m` is relative (its origin is arbitrary): only changes matter.
    """

    time_s: np.ndarray  # (n,) seconds since the first fix, increasing
    height_m: np.ndarray  # (n,) barometric height, m, NaN where unknown
    source: str  # what it was computed from: "relative altitude" or "pressure"

    def __len__(self) -> int:
        return int(self.time_s.shape[0])


@dataclass(frozen=True)
class Gyroscope:
    """A phone's gyroscope: its angular rate about its own axes, on the fixes' timeline.

    - Units and axes: `rate_rad_s[:, i]` is the rotation rate in rad/s about the sensor
      axis AXES[i], the same x, y, z as the accelerometer's counts, right-handed
      (positive is counterclockwise looking from the axis's tip): iOS and Android agree.
    - Times: `time_s` is seconds since the first fix, as AccelSamples.time_s, strictly
      increasing; the gyroscope has its own times (phones log it at the accelerometer's
      rate or their own): `at(accel.time_s)` puts it on the samples'.
    - Bias: as the log gives it; `source` says whether the phone took its own estimate
      off ("Gyro", "UncalGyro minus drift") or not ("UncalGyro").
    - `accel_sign`: how the log's accelerometer reads, on these axes: +1 the specific
      force (Android, the thesis board: a phone lying face up reads z = +1 g), -1 its
      negation (iOS: z = -1 g); None where neither the format nor an attitude says. A
      rate about the accelerometer's "up" is `rate_rad_s @ (accel_sign * mean_reading)`,
      normalised; the yaw rate's sign hangs on it, a rate about forward x up does not
      (both calibrated vectors flip together).
    """

    time_s: np.ndarray  # (n,) seconds since the first fix, strictly increasing
    rate_rad_s: np.ndarray  # (n, 3) rad/s about the sensor's x, y, z
    source: str  # what it was read from, for info and the metadata
    accel_sign: float | None = None

    def __len__(self) -> int:
        return int(self.time_s.shape[0])

    def at(self, time_s: np.ndarray) -> np.ndarray:
        """The rate (m, 3) at these times, linear between readings, NaN outside their span."""
        t = np.asarray(time_s, dtype=np.float64)
        return np.stack(
            [
                np.interp(t, self.time_s, self.rate_rad_s[:, i], left=np.nan, right=np.nan)
                for i in range(3)
            ],
            axis=-1,
        )


@dataclass(frozen=True)
class Attitude:
    """A phone's attitude as its own sensor fusion reports it, on the fixes' timeline.

    `quaternion[k]` is (w, x, y, z), unit: the rotation taking a vector in the sensor's
    axes (those of the accelerometer and the gyroscope) to a reference frame whose z is
    vertical, up; where its x points (north, or wherever the fusion began) differs by
    platform, so only the attitude's tilt and its changes are comparable across logs.
    A quaternion, not pitch/roll/yaw: platforms differ in their angles' signs (Android's
    pitch and yaw run against iOS's) and all use the yaw-pitch-roll order, which locks
    at pitch +-90 degrees, where a phone stands on its edge in a dash mount; a quaternion
    has neither trap, and `up()` and `rotation()` give what a grade needs.
    `time_s` as Gyroscope.time_s.
    """

    time_s: np.ndarray  # (n,) seconds since the first fix, strictly increasing
    quaternion: np.ndarray  # (n, 4) w, x, y, z; sensor -> reference (z up)
    source: str

    def __len__(self) -> int:
        return int(self.time_s.shape[0])

    def rotation(self) -> np.ndarray:
        """The rotation matrices (n, 3, 3): reference vector = R @ sensor vector."""
        return quaternion_matrix(self.quaternion)

    def up(self) -> np.ndarray:
        """The reference frame's up in the sensor's axes (n, 3): the third row of R."""
        return self.rotation()[:, 2, :]


def quaternion_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (n, 3, 3) of unit quaternions (n, 4) (w, x, y, z)."""
    w, x, y, z = (np.asarray(q, dtype=np.float64)[..., i] for i in range(4))
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


def quaternion_of_yaw_pitch_roll(
    yaw_rad: np.ndarray, pitch_rad: np.ndarray, roll_rad: np.ndarray
) -> np.ndarray:
    """Unit quaternions (n, 4) of right-handed Tait-Bryan angles in Apple's Core Motion
    order: yaw about z, then pitch about the new x, then roll about the newest y
    (R = Rz(yaw) Rx(pitch) Ry(roll)), sensor -> reference."""
    half = [np.asarray(a, dtype=np.float64) / 2 for a in (yaw_rad, pitch_rad, roll_rad)]
    (cy, sy), (cp, sp), (cr, sr) = ((np.cos(a), np.sin(a)) for a in half)
    return np.stack(
        [
            cy * cp * cr - sy * sp * sr,
            cy * sp * cr - sy * cp * sr,
            cy * cp * sr + sy * sp * cr,
            sy * cp * cr + cy * sp * sr,
        ],
        axis=-1,
    )


@dataclass(frozen=True)
class Log:
    """A device log: fixes, samples, metadata and what the reader had to skip.

    `gyro` and `attitude` are there where the log has them (phone logs; the native
    format has neither); see Gyroscope and Attitude for their units, axes and times.
    """

    path: str
    format: str
    fixes: Fixes
    accel: AccelSamples  # or SpilledSamples (spill.py), which behaves the same
    counts_per_g: float = 64.0
    forward_axis: str = "+x"
    metadata: dict[str, str] = field(default_factory=dict)
    diagnostics: tuple[Diagnostic, ...] = ()
    lines_read: int = 0
    barometer: Barometer | None = None  # where the log has one (phone logs)
    gyro: Gyroscope | None = None  # where the log has one (phone logs)
    attitude: Attitude | None = None  # where the phone logged its own fusion's attitude

    @property
    def duration_s(self) -> float:
        return float(self.fixes.time_s[-1]) if len(self.fixes) else 0.0


def parse_axis(spec: str) -> tuple[int, float]:
    """`+x`, `-y`, `z` -> (axis index, sign). Raises ValueError on anything else."""
    text = spec.strip().lower()
    sign = -1.0 if text.startswith("-") else 1.0
    name = text.lstrip("+-")
    if name not in AXES or len(text) - len(name) > 1:
        raise ValueError(f"forward axis {spec!r} is not one of +x, -x, +y, -y, +z, -z")
    return AXES.index(name), sign
