"""The one shape every log reader produces, whatever the input format."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

AXES = ("x", "y", "z")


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
class Log:
    """A device log: fixes, samples, metadata and what the reader had to skip."""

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
