"""What `info` reads of a log's drive: the standstill at its start, the track, the altitude.

Read from the log alone (the readers import nothing of the method), so the
method's defaults that decide are restated here: `--start` 7 s, and the
stationary bias window of calibration/bias.py (GPS at most 0.5 km/h for 3 epochs).
"""

from __future__ import annotations

import numpy as np

from gpsg_viz.logs.model import Log

DEFAULT_START_S = 7.0  # ReplayConfig.start_s: the thesis's neutral-gear seconds
STANDING_KMH = 0.5  # stationary_bias's max_speed_kmh
STANDING_EPOCHS = 3  # stationary_bias's min_epochs
EARTH_RADIUS_M = 6_371_008.8


def _standing_run(fixes, first: int) -> int:
    """Epochs from `first` on while GPS reads standing (a fix at most STANDING_KMH)."""
    standing = fixes.valid & (fixes.speed_kmh <= STANDING_KMH)
    moving = np.flatnonzero(~standing[first:])
    return int(moving[0]) if moving.size else len(fixes) - first


def standstill_at_start(log: Log, start_s: float = DEFAULT_START_S) -> dict:
    """Whether the drive opens standing, from the log's start and from `start_s`: where
    `--bias auto` can take the mean of a standstill instead of a least-squares fit."""
    fixes = log.fixes
    if not len(fixes):
        return {"from_start": False, "standing_s": 0.0, "epochs_from_start": 0, "start_s": start_s}
    first = int(np.searchsorted(fixes.time_s, start_s))
    head = _standing_run(fixes, 0)
    used = _standing_run(fixes, first) if first < len(fixes) else 0
    standing_s = float(fixes.time_s[head]) if head < len(fixes) else float(fixes.time_s[-1])
    return {
        "from_start": used >= STANDING_EPOCHS,
        "epochs_from_start": used,
        "start_s": start_s,
        "standing_s": round(standing_s if head else 0.0, 3),  # the log opens standing this long
    }


def _located(log: Log) -> np.ndarray:
    fixes = log.fixes
    return np.flatnonzero(fixes.valid & np.isfinite(fixes.lat_deg) & np.isfinite(fixes.lon_deg))


def distance_m(log: Log) -> tuple[float, str]:
    """The drive's length and how it was found: along the fixes' positions, else the GPS
    speed integrated over time (logs without positions)."""
    fixes = log.fixes
    located = _located(log)
    if located.size >= 2:
        lat = np.radians(fixes.lat_deg[located])
        lon = np.radians(fixes.lon_deg[located])
        a = (
            np.sin(np.diff(lat) / 2) ** 2
            + np.cos(lat[:-1]) * np.cos(lat[1:]) * np.sin(np.diff(lon) / 2) ** 2
        )
        return float(2 * EARTH_RADIUS_M * np.arcsin(np.sqrt(np.clip(a, 0, 1))).sum()), "positions"
    speed = np.where(fixes.valid & np.isfinite(fixes.speed_kmh), fixes.speed_kmh, 0.0) / 3.6
    if len(fixes) < 2:
        return 0.0, "speed"
    return float(np.sum(speed[1:] * np.diff(fixes.time_s))), "speed"


def extent(log: Log) -> dict | None:
    """The box the track fits in, in degrees and metres; None without positions."""
    located = _located(log)
    if not located.size:
        return None
    lat, lon = log.fixes.lat_deg[located], log.fixes.lon_deg[located]
    metres_per_deg = np.pi * EARTH_RADIUS_M / 180
    middle = np.radians((lat.min() + lat.max()) / 2)
    return {
        "lat_deg": [round(float(lat.min()), 6), round(float(lat.max()), 6)],
        "lon_deg": [round(float(lon.min()), 6), round(float(lon.max()), 6)],
        "north_south_m": round(float((lat.max() - lat.min()) * metres_per_deg), 1),
        "east_west_m": round(float((lon.max() - lon.min()) * metres_per_deg * np.cos(middle)), 1),
    }


def altitude(log: Log) -> dict | None:
    """How many fixes carry an altitude and its range; None without any."""
    alt = log.fixes.alt_m
    if alt is None or not np.isfinite(alt).any():
        return None
    finite = alt[np.isfinite(alt)]
    return {
        "fixes": int(finite.size),
        "range_m": [round(float(finite.min()), 2), round(float(finite.max()), 2)],
    }
