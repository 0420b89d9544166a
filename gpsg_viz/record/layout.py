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

from gpsg_viz.method.replay import Replay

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


@dataclass(frozen=True)
class ViewPlan:
    """The numbers and choices of one recording's blueprint."""

    duration_s: float
    time_end_s: float  # the time axes' end: past the log's end by the legend's strip
    side_time_end_s: float  # the same for the narrower plots of the right column
    speed_range_kmh: tuple[float, float]
    map_zoom: float
    series_methods: tuple[str, ...] = ()  # methods with internal series (filter state)
    grade: bool = False
    standstill: bool = False
    lag_chart: bool = False
    position_error: bool = False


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


def plan_views(
    replay: Replay,
    lat_deg: np.ndarray,
    lon_deg: np.ndarray,
    labels: list[str],
    side_labels: list[str],
    series_methods: list[str],
) -> ViewPlan:
    """The blueprint's plan for this replay: only tabs that something feeds.

    `labels`: the legend labels of the left column's plots (speed, acceleration, LS);
    `side_labels`: those of the right column's.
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
        series_methods=tuple(series_methods),
        grade=grade is not None and bool(np.isfinite(grade.grade).any()),
        standstill=standstill is not None and bool(np.isfinite(standstill.spread_counts).any()),
        lag_chart=replay.lag is not None,
        position_error=any(r.position is not None for r in replay.methods.values()),
    )
