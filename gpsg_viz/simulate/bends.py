"""The road's bends: a curvature along its length, and the track and heading it builds.

A straight road (the default) leaves every simulated value as it was. A winding one
turns the car: at speed v on curvature k (1/m, left > 0) it feels v^2 k toward the
bend's centre (the car's left axis for a left bend) and yaws at v k about its up axis,
and its course (clockwise from north) falls at the same rate. The profile is a table of
segments (straights and arcs) that repeats, turning back to the heading it began with
at the end of each period, so the road meanders on for a drive of any length.

The heading is the exact integral of the curvature (piecewise constant); the track
(how far ahead and to the left of the start the road has gone) is integrated once per
period on a fine grid and repeats with the period's displacement.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

TRACK_STEP_M = 0.25  # the track's grid along one period


@dataclass(frozen=True)
class BendProfile:
    """Segments of constant curvature along the road, repeating every `period_m`.

    `segments`: (length m, curvature 1/m, left > 0); their turns must sum to zero."""

    name: str
    segments: tuple[tuple[float, float], ...] = ()
    _knots_m: np.ndarray = field(init=False, repr=False, compare=False)
    _heading_rad: np.ndarray = field(init=False, repr=False, compare=False)
    _curvature: np.ndarray = field(init=False, repr=False, compare=False)  # per segment
    _track_m: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        lengths = np.array([length for length, _ in self.segments], dtype=np.float64)
        curvature = np.array([k for _, k in self.segments], dtype=np.float64)
        if lengths.size and (np.any(lengths <= 0) or not np.all(np.isfinite(curvature))):
            raise ValueError("a bend profile's segments need lengths > 0 and finite curvatures")
        if lengths.size and abs(float(lengths @ curvature)) > 1e-9:
            raise ValueError("a bend profile must turn back to its heading each period")
        knots = np.r_[0.0, np.cumsum(lengths)]
        heading = np.r_[0.0, np.cumsum(lengths * curvature)]  # at each knot, left > 0
        object.__setattr__(self, "_knots_m", knots)
        object.__setattr__(self, "_curvature", curvature)
        object.__setattr__(self, "_heading_rad", heading)
        object.__setattr__(self, "_track_m", self._period_track())

    @property
    def is_straight(self) -> bool:
        return not any(k for _, k in self.segments)

    @property
    def period_m(self) -> float:
        return float(self._knots_m[-1])

    def _wrap(self, distance_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s = np.asarray(distance_m, dtype=np.float64)
        n = np.floor(s / self.period_m)
        local = s - n * self.period_m
        seg = np.clip(
            np.searchsorted(self._knots_m, local, side="right") - 1, 0, len(self.segments) - 1
        )
        return n, local, seg

    def curvature_per_m(self, distance_m: np.ndarray) -> np.ndarray:
        """Curvature (1/m, left > 0) at distances along the road."""
        if self.is_straight:
            return np.zeros(np.shape(distance_m))
        _, _, seg = self._wrap(distance_m)
        return self._curvature[seg]

    def heading_rad(self, distance_m: np.ndarray) -> np.ndarray:
        """How far the road has turned left of its first heading (rad) at distances."""
        if self.is_straight:
            return np.zeros(np.shape(distance_m))
        _, local, seg = self._wrap(distance_m)
        curvature = self._curvature
        return self._heading_rad[seg] + curvature[seg] * (local - self._knots_m[seg])

    def _period_track(self) -> np.ndarray:
        """(ahead, left) of the start at every TRACK_STEP_M of one period, (m, 2)."""
        if not self.segments:
            return np.zeros((1, 2))
        s = np.linspace(0.0, self.period_m, math.ceil(self.period_m / TRACK_STEP_M) + 1)
        if self.is_straight:
            return np.stack([s, np.zeros_like(s)], axis=-1)
        _, local, seg = self._wrap(np.minimum(s, np.nextafter(self.period_m, 0.0)))
        curvature = self._curvature
        psi = self._heading_rad[seg] + curvature[seg] * (local - self._knots_m[seg])
        step = np.diff(s)[:, None]
        direction = np.stack([np.cos(psi), np.sin(psi)], axis=-1)
        track = np.zeros((s.size, 2))
        np.cumsum(step * (direction[1:] + direction[:-1]) / 2.0, axis=0, out=track[1:])
        return track

    def track_m(self, distance_m: np.ndarray) -> np.ndarray:
        """(ahead, left) of the start (m, (n, 2)), along the first heading, at distances."""
        s = np.asarray(distance_m, dtype=np.float64)
        if self.is_straight or not self.segments:
            return np.stack([s, np.zeros_like(s)], axis=-1)
        n, local, _ = self._wrap(s)
        grid = np.linspace(0.0, self.period_m, self._track_m.shape[0])
        one = np.stack([np.interp(local, grid, self._track_m[:, i]) for i in range(2)], -1)
        return one + n[:, None] * self._track_m[-1]


def _arc(radius_m: float, turn_deg: float) -> tuple[float, float]:
    """An arc turning `turn_deg` (left > 0) on `radius_m`: (length, curvature)."""
    return radius_m * math.radians(abs(turn_deg)), math.copysign(1.0 / radius_m, turn_deg)


STRAIGHT = BendProfile("straight")
BEND_PROFILES: dict[str, BendProfile] = {
    "straight": STRAIGHT,
    # a town road: a sharp left (80 m radius, 70 degrees), then two gentler rights
    # (150 m, 40 degrees; 100 m, 30 degrees) between straights: 0.9-2.4 m/s^2 at 50 km/h
    "winding": BendProfile(
        "winding",
        (
            (120.0, 0.0),
            _arc(80.0, 70.0),
            (80.0, 0.0),
            _arc(150.0, -40.0),
            (60.0, 0.0),
            _arc(100.0, -30.0),
        ),
    ),
}


def bend_profile(name: str) -> BendProfile:
    """The named profile; a ValueError naming the profiles otherwise."""
    profile = BEND_PROFILES.get(name)
    if profile is None:
        raise ValueError(f"unknown bend profile {name!r}: give one of {', '.join(BEND_PROFILES)}")
    return profile
