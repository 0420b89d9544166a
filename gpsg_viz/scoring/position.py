"""Position through GPS outages by dead reckoning (METHOD.md section 8, thesis eq. 3).

The thesis carries position with x += s*sin(heading), y += s*cos(heading), the heading
being the last GPS course; s is the distance the method's own speed covers in an epoch.
Here that runs inside every outage from the last fix before it, so a method's speed
error shows up as distance on the map against the GPS track it was not allowed to see.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gpsg_viz.scoring.metrics import outage_intervals
from gpsg_viz.units import EARTH_RADIUS_M, KMH_PER_MS


def _wrap_lon_deg(lon_deg: np.ndarray) -> np.ndarray:
    """Longitude (difference) into [-180, 180), so a track across the antimeridian stays small."""
    return (lon_deg + 180.0) % 360.0 - 180.0


def local_east_north_m(
    lat_deg: np.ndarray, lon_deg: np.ndarray, lat0_deg: float, lon0_deg: float
) -> tuple[np.ndarray, np.ndarray]:
    """East and north of (lat0, lon0) in metres, equirectangular on a sphere.

    A car's outage covers a few km at most; within 100 km of the origin this flat
    projection is off by far less than a GPS fix, and it inverts exactly.
    """
    lat = np.asarray(lat_deg, dtype=float)
    lon = np.asarray(lon_deg, dtype=float)
    east_m = (
        EARTH_RADIUS_M * np.radians(_wrap_lon_deg(lon - lon0_deg)) * np.cos(np.radians(lat0_deg))
    )
    north_m = EARTH_RADIUS_M * np.radians(lat - lat0_deg)
    return east_m, north_m


def to_lat_lon(
    east_m: np.ndarray, north_m: np.ndarray, lat0_deg: float, lon0_deg: float
) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of `local_east_north_m`; longitude comes back in [-180, 180)."""
    east = np.asarray(east_m, dtype=float)
    north = np.asarray(north_m, dtype=float)
    lat_deg = lat0_deg + np.degrees(north / EARTH_RADIUS_M)
    lon_deg = _wrap_lon_deg(
        lon0_deg + np.degrees(east / (EARTH_RADIUS_M * np.cos(np.radians(lat0_deg))))
    )
    return lat_deg, lon_deg


@dataclass(frozen=True)
class DeadReckoning:
    """Per-epoch position: the GPS fix outside outages, dead-reckoned inside; NaN where unknown."""

    lat_deg: np.ndarray
    lon_deg: np.ndarray
    east_m: np.ndarray  # in the local frame of the first fix seen outside outages
    north_m: np.ndarray
    error_m: np.ndarray  # distance to the withheld GPS fix inside outages; NaN elsewhere


def dead_reckon(
    time_s: np.ndarray,
    speed_kmh: np.ndarray,
    course_deg: np.ndarray,
    lat_deg: np.ndarray,
    lon_deg: np.ndarray,
    outage: np.ndarray,
) -> DeadReckoning:
    """Carry position through each outage on the method's speed and the last GPS course.

    `speed_kmh` is the method's speed per epoch (NaN before it starts); `course_deg`,
    `lat_deg`, `lon_deg` are the GPS fix per epoch, NaN where the fix is invalid (the
    caller masks with `Fixes.valid`). Inside an outage they are read only to score.

    Rules, chosen to match the speed integration (METHOD.md section 9):

    - Start from the last fix j before the outage (outside any outage, lat and lon
      finite); heading = the last finite course before the outage, held fixed.
    - Step each epoch k after j by speed[k] * (t_k - t_(k-1)), the backward rectangle
      the speed integration uses. Epochs between j and the outage (fix missing
      there) step too, so the distance travelled since j is not lost.
    - NaN speed: no step (position held). Negative speed, which a drifting
      integrator produces, steps backwards along the course: that is the position
      the method's speed implies, so it is kept rather than clipped.
    - No fix or no course before an outage: NaN through it.
    - Each outage is reckoned in the local frame of its own start fix, so the error
      stays exact even when the log spans more than the 100 km a single frame suits.
    """
    time = np.asarray(time_s, dtype=float)
    speed = np.asarray(speed_kmh, dtype=float)
    course = np.asarray(course_deg, dtype=float)
    lat = np.asarray(lat_deg, dtype=float)
    lon = np.asarray(lon_deg, dtype=float)
    mask = np.asarray(outage, dtype=bool)
    shapes = {a.shape for a in (time, speed, course, lat, lon, mask)}
    if len(shapes) != 1 or time.ndim != 1:
        raise ValueError(f"dead_reckon: inputs must be 1-D of one length, got shapes {shapes}")

    seen = ~mask & np.isfinite(lat) & np.isfinite(lon)
    course_seen = np.where(mask, np.nan, course)
    out_lat = np.where(mask, np.nan, lat)
    out_lon = np.where(mask, np.nan, lon)
    error_m = np.full(time.shape, np.nan)

    for first, last in outage_intervals(mask):
        fixes = np.flatnonzero(seen[:first])
        courses = np.flatnonzero(np.isfinite(course_seen[:first]))
        if fixes.size == 0 or courses.size == 0:
            continue
        j = int(fixes[-1])
        span = slice(first, last + 1)
        out_lat[span], out_lon[span], error_m[span] = reckon_one(
            time, speed, lat, lon, float(course_seen[courses[-1]]), j, first, last
        )
    origins = np.flatnonzero(seen)
    if origins.size:
        east_m, north_m = local_east_north_m(out_lat, out_lon, lat[origins[0]], lon[origins[0]])
    else:
        east_m, north_m = np.full(time.shape, np.nan), np.full(time.shape, np.nan)
    return DeadReckoning(out_lat, out_lon, east_m, north_m, error_m)


def reckon_one(
    time_s: np.ndarray,
    speed_kmh: np.ndarray,
    lat_deg: np.ndarray,
    lon_deg: np.ndarray,
    course_deg: float,
    j: int,
    first: int,
    last: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One outage first..last reckoned from fix j on `course_deg` (`dead_reckon`'s rules):
    latitude, longitude and the error against GPS per epoch of it. Reads epochs j..last
    only, so a sweep reckons each window at the cost of its length."""
    dt_s = time_s[j + 1 : last + 1] - time_s[j:last]
    step_m = np.nan_to_num(speed_kmh[j + 1 : last + 1] / KMH_PER_MS * dt_s)  # NaN speed: hold
    heading = np.radians(course_deg)
    travelled_m = np.cumsum(step_m)[first - j - 1 :]
    east = travelled_m * np.sin(heading)
    north = travelled_m * np.cos(heading)
    lat, lon = to_lat_lon(east, north, lat_deg[j], lon_deg[j])
    gps_east, gps_north = local_east_north_m(
        lat_deg[first : last + 1], lon_deg[first : last + 1], lat_deg[j], lon_deg[j]
    )
    return lat, lon, np.hypot(east - gps_east, north - gps_north)


def track_course_deg(
    lat_deg: np.ndarray, lon_deg: np.ndarray, min_step_m: float = 2.0
) -> np.ndarray:
    """Course over ground from successive fixes, for logs that give positions but no course.

    The bearing from fix k-1 to fix k where the car moved at least `min_step_m`
    (shorter steps are GPS noise at a standstill: the previous course holds);
    NaN until the first such step.
    """
    lat = np.asarray(lat_deg, dtype=float)
    lon = np.asarray(lon_deg, dtype=float)
    course = np.full(lat.shape, np.nan)
    last = np.nan
    previous: int | None = None
    for k in range(lat.size):
        if not (np.isfinite(lat[k]) and np.isfinite(lon[k])):
            course[k] = last
            continue
        if previous is not None:
            east, north = local_east_north_m(lat[k], lon[k], lat[previous], lon[previous])
            if np.hypot(east, north) >= min_step_m:
                last = float(np.degrees(np.arctan2(east, north)) % 360.0)
                previous = k
        else:
            previous = k
        course[k] = last
    return course
