"""The screen a recording opens on: a tree shaped like the layout it produces."""

from __future__ import annotations

import rerun as rr
import rerun.blueprint as rrb


def whole_run(duration_s: float) -> rrb.TimeAxis:
    """Keep the whole log in view instead of a window around the time cursor."""
    return rrb.TimeAxis(
        view_range=rr.TimeRange(
            start=rrb.TimeRangeBoundary.absolute(seconds=0.0),
            end=rrb.TimeRangeBoundary.absolute(seconds=max(duration_s, 1.0)),
        )
    )


def replay_blueprint(duration_s: float) -> rrb.Blueprint:
    """Speed, acceleration and the LS detector on the left; map, events, metrics on the right."""
    axis = whole_run(duration_s)
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.TimeSeriesView(
                    name="Speed (km/h)",
                    origin="/speed",
                    axis_x=axis,
                    plot_legend=rrb.PlotLegend(corner="LeftTop"),
                ),
                rrb.TimeSeriesView(
                    name="Forward acceleration (counts) and AD counter",
                    origin="/accel",
                    contents=["/accel/**", "/ad/**"],
                    axis_x=axis,
                    plot_legend=rrb.PlotLegend(corner="LeftTop"),
                ),
                rrb.TimeSeriesView(
                    name="Least-squares turn detector (km/h/s)",
                    origin="/ls",
                    axis_x=axis,
                    plot_legend=rrb.PlotLegend(corner="LeftTop"),
                ),
                rrb.TimeSeriesView(name="GPS withheld", origin="/outage", axis_x=axis),
                row_shares=[5, 3, 3, 1],
            ),
            rrb.Vertical(
                rrb.MapView(name="Track", origin="/map", zoom=15.0),
                rrb.TextLogView(name="Decisions", origin="/events"),
                rrb.Tabs(
                    rrb.TextDocumentView(name="Metrics", origin="/metrics"),
                    rrb.TextDocumentView(name="Diagnostics", origin="/diagnostics"),
                ),
                row_shares=[3, 4, 2],
            ),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(timeline="time", expanded=True),
        collapse_panels=True,
    )
