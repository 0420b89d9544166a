"""The track in local metres, east and north of the first fix, with a scale: readable with
no map tiles (offline), and the only view where a drift of 20 m is a length one can read.

Rerun's 2-D views put y downwards (image rows), so north is drawn as -y.
"""

from __future__ import annotations

import math

import numpy as np
import rerun as rr

from gpsg_viz.logs.model import Log
from gpsg_viz.pipeline.replay import Replay
from gpsg_viz.record import paths, styles
from gpsg_viz.record.layout import SCALE_GAP
from gpsg_viz.record.writer import Writer
from gpsg_viz.scoring.metrics import outage_intervals
from gpsg_viz.scoring.position import local_east_north_m


def outage_ends(outage: np.ndarray) -> np.ndarray:
    """The first epoch after each outage: where a dead-reckoned position stops showing."""
    ends = np.array([last + 1 for _, last in outage_intervals(outage)], dtype=np.int64)
    return ends[ends < outage.size]


def scale_length_m(span_m: float) -> float:
    """A round length (1, 2 or 5 times a power of ten) near a fifth of the track's span."""
    target = max(span_m / 5.0, 1.0)
    power = 10.0 ** math.floor(math.log10(target))
    return next(step * power for step in (5.0, 2.0, 1.0) if step * power <= target)


def _xy(east_m: np.ndarray, north_m: np.ndarray) -> np.ndarray:
    return np.column_stack([east_m, -north_m])


def record_track(w: Writer, log: Log, replay: Replay) -> None:
    """The GPS track, the fix at the cursor, each method's dead reckoning and a scale bar."""
    fixes = log.fixes
    located = np.flatnonzero(np.isfinite(fixes.lat_deg) & np.isfinite(fixes.lon_deg))
    if not located.size:
        return
    lat0, lon0 = float(fixes.lat_deg[located[0]]), float(fixes.lon_deg[located[0]])
    xy = _xy(*local_east_north_m(fixes.lat_deg[located], fixes.lon_deg[located], lat0, lon0))
    w.rec.log(
        paths.TRACK_GPS,
        rr.LineStrips2D([xy], colors=[styles.GPS_WITHHELD], radii=[rr.Radius.ui_points(1.5)]),
        static=True,
    )
    w.rec.send_columns(
        paths.TRACK_GPS_POSITION,
        indexes=w._indexes(located),
        columns=rr.Points2D.columns(
            positions=xy,
            colors=[styles.GPS] * located.size,
            radii=[rr.Radius.ui_points(5.0)] * located.size,
        ),
    )
    low, high = xy.min(axis=0), xy.max(axis=0)
    length = scale_length_m(float(max(high - low)))
    start = np.array([low[0], high[1] + SCALE_GAP * max(float(max(high - low)), 1.0)])
    w.rec.log(
        paths.TRACK_SCALE,
        rr.LineStrips2D(
            [np.stack([start, start + np.array([length, 0.0])])],
            colors=[styles.THRESHOLD],
            radii=[rr.Radius.ui_points(2.0)],
            labels=[f"{length:g} m"],
            show_labels=True,
        ),
        static=True,
    )
    ends = outage_ends(replay.inputs.outage)
    for name, result in replay.methods.items():
        position = result.position
        if position is None:
            continue
        rows = np.flatnonzero(
            replay.inputs.outage & np.isfinite(position.lat_deg) & np.isfinite(position.lon_deg)
        )
        if not rows.size:
            continue
        points = _xy(
            *local_east_north_m(position.lat_deg[rows], position.lon_deg[rows], lat0, lon0)
        )
        color = styles.method_color(name)
        path = paths.track_dead_reckoning(name)
        w.rec.send_columns(
            path,
            indexes=w._indexes(rows),
            columns=rr.Points2D.columns(
                positions=points,
                colors=[color] * rows.size,
                radii=[rr.Radius.ui_points(4.0)] * rows.size,
                labels=[name] * rows.size,
            ),
        )
        w.breaks(path, ends)
