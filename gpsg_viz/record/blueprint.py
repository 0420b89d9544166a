"""The screen a recording opens on: a tree shaped like the layout it produces."""

from __future__ import annotations

import rerun as rr
import rerun.blueprint as rrb
from rerun.blueprint.encodings import TextLogColumn, TimelineColumn

from gpsg_viz.record import paths


def whole_run(duration_s: float) -> rrb.TimeAxis:
    """Keep the whole log in view instead of a window around the time cursor."""
    return rrb.TimeAxis(
        view_range=rr.TimeRange(
            start=rrb.TimeRangeBoundary.absolute(seconds=0.0),
            end=rrb.TimeRangeBoundary.absolute(seconds=max(duration_s, 1.0)),
        )
    )


def speed_axis(low_kmh: float, high_kmh: float) -> rrb.ScalarAxis:
    """Headroom above the fastest speed, so the legend (top left) covers no data."""
    span = max(high_kmh - low_kmh, 10.0)
    return rrb.ScalarAxis(range=(low_kmh - 0.05 * span, high_kmh + 1.0 * span))


def replay_blueprint(
    duration_s: float, speed_range_kmh: tuple[float, float], series_methods: list[str]
) -> rrb.Blueprint:
    """Speed, acceleration and the LS detector on the left; map, decisions, metrics on the right.

    `series_methods`: the methods that record internal series (the filter's state tab).
    """
    axis = whole_run(duration_s)
    legend = rrb.PlotLegend(corner="LeftTop")
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.TimeSeriesView(
                    name="Speed (km/h)",
                    origin=f"/{paths.SPEED}",
                    axis_x=axis,
                    axis_y=speed_axis(*speed_range_kmh),
                    plot_legend=legend,
                ),
                rrb.TimeSeriesView(
                    name="Acceleration (counts) and AD counter",
                    origin="/",
                    contents=[f"/{paths.ACCEL}/**", f"/{paths.AD}/**"],
                    axis_x=axis,
                    plot_legend=legend,
                ),
                rrb.TimeSeriesView(
                    name="Least-squares turn detector",
                    origin=f"/{paths.LS}",
                    axis_x=axis,
                    plot_legend=legend,
                ),
                rrb.TimeSeriesView(
                    name="GPS withheld",
                    origin=f"/{paths.OUTAGE}",
                    axis_x=axis,
                    plot_legend=rrb.PlotLegend(visible=False),
                ),
                row_shares=[9, 4, 4, 1.2],
            ),
            rrb.Vertical(
                rrb.MapView(name="Track", origin=f"/{paths.MAP}", zoom=16.0),
                rrb.TextLogView(
                    name="Decisions",
                    origin=f"/{paths.EVENTS}",
                    columns=rrb.TextLogColumns(
                        timeline_columns=[
                            TimelineColumn("epoch"),
                            TimelineColumn("time", visible=False),
                        ],
                        text_log_columns=[
                            TextLogColumn("LogLevel"),
                            TextLogColumn("EntityPath", visible=False),
                            TextLogColumn("Body"),
                        ],
                    ),
                ),
                rrb.Tabs(
                    rrb.TextDocumentView(name="Metrics", origin=f"/{paths.METRICS}"),
                    rrb.TimeSeriesView(
                        name="Position error (m)",
                        origin=f"/{paths.POSITION_ERROR}",
                        axis_x=axis,
                        plot_legend=legend,
                    ),
                    rrb.TimeSeriesView(
                        name="Kalman filter state",
                        origin="/",
                        contents=[f"/{name}/**" for name in series_methods],
                        axis_x=axis,
                        plot_legend=legend,
                    ),
                    rrb.TimeSeriesView(
                        name="Road grade (%)",
                        origin=f"/{paths.CALIBRATION_GRADE}",
                        axis_x=axis,
                        plot_legend=legend,
                    ),
                    rrb.TimeSeriesView(
                        name="Standstill (vibration, counts)",
                        origin="/",
                        contents=[
                            f"/{paths.CALIBRATION_VIBRATION}",
                            f"/{paths.CALIBRATION_STANDSTILL}",
                        ],
                        axis_x=axis,
                        plot_legend=legend,
                    ),
                    rrb.BarChartView(
                        name="GPS lag: correlation per lag (s)", origin=f"/{paths.CALIBRATION}"
                    ),
                    rrb.TextDocumentView(name="Diagnostics", origin=f"/{paths.DIAGNOSTICS}"),
                ),
                row_shares=[3, 5, 3],
            ),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(timeline="time", state="collapsed"),
        collapse_panels=True,
    )
