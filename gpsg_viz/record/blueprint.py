"""The screen a recording opens on: a tree shaped like the layout it produces.

Only views that something feeds are laid out (`ViewPlan`): a replay without a
filter has no filter tab, a log without altitude no grade tab.
"""

from __future__ import annotations

import rerun as rr
import rerun.blueprint as rrb
from rerun.blueprint.encodings import TextLogColumn, TimelineColumn

from gpsg_viz.record import paths
from gpsg_viz.record.layout import ViewPlan

# the legend's corner: the time axes run past the log's end, leaving the right strip empty
LEGEND = rrb.PlotLegend(corner="RightTop")
OUTAGE_SHARE = 1.2  # the GPS-withheld plot's height beside the speed plot's 9
SWEEP_SHARE = 2.6  # the same with a sweep's windows in it, one above the other


def outage_share(plan: ViewPlan) -> float:
    """The GPS-withheld plot's row share: room for the sweep's windows, if any."""
    return SWEEP_SHARE if plan.sweep_windows else OUTAGE_SHARE


def time_axis(end_s: float) -> rrb.TimeAxis:
    """Keep the whole log in view (instead of a window around the time cursor), and the
    empty strip after its end where the legend sits."""
    return rrb.TimeAxis(
        view_range=rr.TimeRange(
            start=rrb.TimeRangeBoundary.absolute(seconds=0.0),
            end=rrb.TimeRangeBoundary.absolute(seconds=max(end_s, 1.0)),
        )
    )


def _plot(name: str, axis: rrb.TimeAxis, **where) -> rrb.TimeSeriesView:
    return rrb.TimeSeriesView(name=name, axis_x=axis, plot_legend=LEGEND, **where)


def outage_title(plan: ViewPlan) -> str:
    """The GPS-withheld plot's title; with a sweep, how to read its windows."""
    if not plan.sweep_windows:
        return "GPS withheld"
    title = f"GPS withheld; sweep windows 1-{plan.sweep_windows} from the bottom"
    if plan.sweep_recorded is not None:
        title += f", window {plan.sweep_recorded} recorded (red)"
    return title


def outage_axis(plan: ViewPlan) -> rrb.ScalarAxis | None:
    """With a sweep, every window's height (its number) in view, and a little room."""
    if not plan.sweep_windows:
        return None
    return rrb.ScalarAxis(range=(-0.5, plan.sweep_windows + 0.5))


def _side_tabs(plan: ViewPlan) -> rrb.Tabs:
    """Run header first (open by default), then the metrics and what the replay fed."""
    axis = time_axis(plan.side_time_end_s)
    tabs: list = [
        rrb.TextDocumentView(name="Run", origin=f"/{paths.HEADER}"),
        rrb.TextDocumentView(name="Metrics", origin=f"/{paths.METRICS}"),
        _plot("VD margin |v - gps| (km/h)", axis, origin=f"/{paths.VD_MARGIN}"),
    ]
    if plan.position_error:
        tabs.append(_plot("Position error (m)", axis, origin=f"/{paths.POSITION_ERROR}"))
    if plan.series_methods:
        tabs.append(
            _plot(
                "Kalman filter state",
                axis,
                origin="/",
                contents=[f"/{name}/**" for name in plan.series_methods],
            )
        )
    if plan.grade:
        tabs.append(_plot("Road grade (%)", axis, origin=f"/{paths.CALIBRATION_GRADE}"))
    if plan.standstill:
        tabs.append(
            _plot(
                "Standstill (vibration, counts)",
                axis,
                origin="/",
                contents=[f"/{paths.CALIBRATION_VIBRATION}", f"/{paths.CALIBRATION_STANDSTILL}"],
            )
        )
    if plan.lag_chart:
        tabs.append(
            rrb.BarChartView(
                name="GPS lag: correlation per lag (s)",
                origin=f"/{paths.CALIBRATION_LAG}",
                plot_legend=LEGEND,
            )
        )
    tabs.append(rrb.TextDocumentView(name="Diagnostics", origin=f"/{paths.DIAGNOSTICS}"))
    return rrb.Tabs(*tabs, active_tab=0)


def _track_view(plan: ViewPlan) -> rrb.Spatial2DView:
    """The track in metres, bounded by the GPS track (not by a point dead reckoning threw far)."""
    bounds = None
    if plan.track_bounds is not None:
        x0, x1, y0, y1 = plan.track_bounds
        bounds = rrb.VisualBounds2D(x_range=[x0, x1], y_range=[y0, y1])
    return rrb.Spatial2DView(
        name="Track (east/north, m)", origin=f"/{paths.TRACK}", visual_bounds=bounds
    )


def replay_blueprint(plan: ViewPlan) -> rrb.Blueprint:
    """Speed, acceleration and the LS detector on the left; track, decisions and the run's
    header, metrics and calibrations on the right."""
    axis = time_axis(plan.time_end_s)
    low, high = plan.speed_range_kmh
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                _plot(
                    "Speed (km/h)",
                    axis,
                    origin=f"/{paths.SPEED}",
                    axis_y=rrb.ScalarAxis(range=(low, high)),
                ),
                _plot(
                    "Acceleration (counts) and AD counter",
                    axis,
                    origin="/",
                    contents=[f"/{paths.ACCEL}/**", f"/{paths.AD}/**"],
                ),
                _plot("Least-squares turn detector", axis, origin=f"/{paths.LS}"),
                rrb.TimeSeriesView(
                    name=outage_title(plan),
                    origin=f"/{paths.OUTAGE}",
                    axis_x=axis,
                    axis_y=outage_axis(plan),
                    plot_legend=rrb.PlotLegend(visible=False),
                ),
                row_shares=[9, 4, 4, outage_share(plan)],
            ),
            rrb.Vertical(
                rrb.Tabs(
                    rrb.MapView(name="Track", origin=f"/{paths.MAP}", zoom=plan.map_zoom),
                    _track_view(plan),
                    active_tab=0,
                ),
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
                _side_tabs(plan),
                row_shares=[3, 4, 4],
            ),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(timeline="time", state="collapsed"),
        collapse_panels=True,
    )
