"""What the blueprint needs to know of a replay: axis ranges, legend room, map zoom, which
tabs have something to show. Pure numbers, no Rerun, so the tests can hold them directly.

The viewer gives a legend no place outside the plot, only a corner of it. So the
time axes run on past the log's end by the legend's width, and the legend sits in
that empty strip (right top): it covers no data however the speeds go. Its width
is estimated from the longest label in the pixels of the default window
(1600x1000); a wider window only leaves more room.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gpsg_viz.pipeline.replay import Replay
from gpsg_viz.scoring.position import local_east_north_m

# the default window's time-series plots, in logical pixels (measured on screenshots):
# the left column's, and the right column's tabs
PLOT_WIDTH_PX = 900.0
SIDE_PLOT_WIDTH_PX = 560.0
LEGEND_CHAR_PX = 6.8  # one character of a legend label
LEGEND_FRAME_PX = 40.0  # the colour swatch, padding and margins around the labels
MAX_LEGEND_SHARE = 0.45  # at most this share of the plot's width goes to the legend
SPEED_MARGIN = 0.06  # of the GPS range, above and below it
MIN_SPEED_SPAN_KMH = 10.0
# the map pane in the default window, pixels; and the tile size of the web map
MAP_PANE_PX = (600.0, 260.0)
TILE_PX = 256.0
MAX_ZOOM = 18.0
SCALE_GAP = 0.06  # the scale bar's distance south of the track, in shares of its span
TRACK_MARGIN = 0.08  # room around the track in its 2-D view, the same shares


@dataclass(frozen=True)
class ViewPlan:
    """The numbers and choices of one recording's blueprint."""

    duration_s: float
    time_end_s: float  # the time axes' end: past the log's end by the legend's strip
    side_time_end_s: float  # the same for the narrower plots of the right column
    speed_range_kmh: tuple[float, float]
    map_zoom: float
    track_bounds: tuple[float, float, float, float] | None = None  # x0, x1, y0, y1 in m
    series_methods: tuple[str, ...] = ()  # methods with internal series (filter state)
    grade: bool = False
    standstill: bool = False
    lag_chart: bool = False
    position_error: bool = False
    sweep_windows: int = 0  # an outage sweep's windows, drawn on the GPS-withheld plot
    sweep_recorded: int | None = None  # the one of them the replay withheld GPS in (from 1)


def legend_share(labels: list[str], plot_px: float = PLOT_WIDTH_PX) -> float:
    """The share of a plot's width its legend takes, from its longest label."""
    if not labels:
        return 0.0
    width = max(len(label) for label in labels) * LEGEND_CHAR_PX + LEGEND_FRAME_PX
    return min(width / plot_px, MAX_LEGEND_SHARE)


def time_end(duration_s: float, share: float) -> float:
    """The axis end that leaves `share` of the plot's width empty after the log's end."""
    duration = max(duration_s, 1.0)
    return duration / (1.0 - share)


def speed_range(gps_kmh: np.ndarray, fallback: list[np.ndarray]) -> tuple[float, float]:
    """The GPS speed's range with a margin: a method that drifts off it leaves the view
    rather than squashing the others (the range of the methods only without any GPS)."""
    finite = gps_kmh[np.isfinite(gps_kmh)]
    if not finite.size:
        parts = [s[np.isfinite(s)] for s in fallback]
        finite = np.concatenate([*parts, np.zeros(1)])
    low, high = float(min(finite.min(), 0.0)), float(finite.max())
    span = max(high - low, MIN_SPEED_SPAN_KMH)
    return low - SPEED_MARGIN * span, high + SPEED_MARGIN * span


def map_zoom(lat_deg: np.ndarray, lon_deg: np.ndarray) -> float:
    """The web-map zoom at which the whole track fits the map pane (16 with no track)."""
    ok = np.isfinite(lat_deg) & np.isfinite(lon_deg)
    if not ok.any():
        return 16.0
    lat, lon = lat_deg[ok], lon_deg[ok]
    # web-mercator y of the latitudes, in units of the world's width
    y = np.log(np.tan(np.pi / 4 + np.radians(np.clip(lat, -85, 85)) / 2)) / (2 * np.pi)
    span_x = (float(lon.max() - lon.min()) / 360.0) * 1.15
    span_y = float(y.max() - y.min()) * 1.15
    # the map centres on the position at the cursor, not on the track: room for the whole
    # track on either side of it (one zoom level out)
    span_x, span_y = 2.0 * span_x, 2.0 * span_y
    zooms = [MAX_ZOOM]
    if span_x > 0:
        zooms.append(math.log2(MAP_PANE_PX[0] / (TILE_PX * span_x)))
    if span_y > 0:
        zooms.append(math.log2(MAP_PANE_PX[1] / (TILE_PX * span_y)))
    return float(np.clip(min(zooms), 1.0, MAX_ZOOM))


DEAD_RECKONING_REACH = 1.0  # dead-reckoned points further than this many spans are left out


def track_xy(
    lat_deg: np.ndarray, lon_deg: np.ndarray, origin: tuple[float, float] | None = None
) -> np.ndarray:
    """Located points in the 2-D view's frame: metres east and south (the view's y points
    down) of `origin`, by default the first located point; (0, 2) with none."""
    ok = np.isfinite(lat_deg) & np.isfinite(lon_deg)
    if not ok.any():
        return np.zeros((0, 2))
    lat, lon = lat_deg[ok], lon_deg[ok]
    lat0, lon0 = origin or (float(lat[0]), float(lon[0]))
    east, north = local_east_north_m(lat, lon, lat0, lon0)
    return np.column_stack([east, -north])


def track_bounds(
    xy: np.ndarray, dead_reckoned: np.ndarray | None = None
) -> tuple[float, float, float, float] | None:
    """The 2-D view's bounds: the GPS track with its scale bar below it, the dead-reckoned
    points near it, and a margin (a point thrown kilometres away would shrink the track to
    a dot: it is left outside)."""
    if not xy.size:
        return None
    low, high = xy.min(axis=0), xy.max(axis=0)
    span = max(float(max(high - low)), 1.0)
    bottom = high[1] + SCALE_GAP * span
    if dead_reckoned is not None and dead_reckoned.size:
        reach = DEAD_RECKONING_REACH * span
        near = dead_reckoned[
            np.all((dead_reckoned >= low - reach) & (dead_reckoned <= high + reach), axis=1)
        ]
        if near.size:
            low, high = np.minimum(low, near.min(axis=0)), np.maximum(high, near.max(axis=0))
            bottom = max(bottom, float(high[1]))
            span = max(float(max(high - low)), 1.0)
    margin = TRACK_MARGIN * span
    return (low[0] - margin, high[0] + margin, low[1] - margin, bottom + 1.5 * margin)


def _track_bounds(
    replay: Replay, lat_deg: np.ndarray, lon_deg: np.ndarray
) -> tuple[float, float, float, float] | None:
    ok = np.flatnonzero(np.isfinite(lat_deg) & np.isfinite(lon_deg))
    if not ok.size:
        return None
    origin = (float(lat_deg[ok[0]]), float(lon_deg[ok[0]]))
    outage = replay.inputs.outage
    dead = [
        track_xy(np.where(outage, r.position.lat_deg, np.nan), r.position.lon_deg, origin)
        for r in replay.methods.values()
        if r.position is not None
    ]
    return track_bounds(track_xy(lat_deg, lon_deg), np.concatenate([np.zeros((0, 2)), *dead]))


def plan_views(
    replay: Replay,
    lat_deg: np.ndarray,
    lon_deg: np.ndarray,
    labels: list[str],
    side_labels: list[str],
    series_methods: list[str],
    sweep_windows: int = 0,
    sweep_recorded: int | None = None,
) -> ViewPlan:
    """The blueprint's plan for this replay: only tabs that something feeds.

    `labels`: the legend labels of the left column's plots (speed, acceleration, LS);
    `side_labels`: those of the right column's; `sweep_windows`: how many windows an
    outage sweep has, `sweep_recorded`: the one of them the replay withheld GPS in.
    """
    duration = float(replay.inputs.time_s[-1]) if replay.inputs.n else 0.0
    methods = [r.trace.speed_kmh for r in replay.methods.values()]
    standstill = replay.standstill
    grade = replay.grade
    return ViewPlan(
        duration_s=duration,
        time_end_s=time_end(duration, legend_share(labels)),
        side_time_end_s=time_end(duration, legend_share(side_labels, SIDE_PLOT_WIDTH_PX)),
        speed_range_kmh=speed_range(replay.inputs.gps_kmh, methods),
        map_zoom=map_zoom(lat_deg, lon_deg),
        track_bounds=_track_bounds(replay, lat_deg, lon_deg),
        series_methods=tuple(series_methods),
        grade=grade is not None and bool(np.isfinite(grade.grade).any()),
        standstill=standstill is not None and bool(np.isfinite(standstill.spread_counts).any()),
        lag_chart=replay.lag is not None,
        position_error=any(r.position is not None for r in replay.methods.values()),
        sweep_windows=sweep_windows,
        sweep_recorded=sweep_recorded,
    )
