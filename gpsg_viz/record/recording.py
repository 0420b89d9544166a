"""Map a `Replay` to Rerun entities and write the .rrd (columns in bulk, atomically)."""

from __future__ import annotations

import contextlib
import hashlib
import os
import threading
import time
import uuid
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import rerun as rr

from gpsg_viz import __version__, runtime
from gpsg_viz.atomic import atomic_output
from gpsg_viz.errors import GpsgError
from gpsg_viz.logs.model import AXES, AccelSamples, Log
from gpsg_viz.method.base import SpeedMethod
from gpsg_viz.method.registry import make_method
from gpsg_viz.method.vd import vd_margin_kmh
from gpsg_viz.pipeline.replay import Replay
from gpsg_viz.pipeline.sweep import SweepResult
from gpsg_viz.record import paths, styles
from gpsg_viz.record.blueprint import replay_blueprint
from gpsg_viz.record.decisions import record_ls_turns
from gpsg_viz.record.header import RunInfo, header_markdown, properties
from gpsg_viz.record.layout import ViewPlan, plan_views
from gpsg_viz.record.sweep import record_sweep
from gpsg_viz.record.track import outage_ends, record_track
from gpsg_viz.record.writer import Writer as _Writer
from gpsg_viz.record.writer import rows_of as _rows_of
from gpsg_viz.replay_report import bias_json, forward_json, lag_json, markdown_table
from gpsg_viz.sinks import DEFAULT_PORT, Sinks, StdoutPipe, check_viewer, viewer_gone

APP_ID = "gpsg-viz"
BLOCK_ROWS = 100_000  # Rerun writes fastest in columns of about this many rows
# how a whole .rrd ends: the file sink writes its footer last, and (Rerun 0.41) the footer
# closes with this magic and a u32 (tested against rerun_bindings.check_for_rrd_footer)
RRD_END_MAGIC = b"RRF2FOOT"
RRD_END_BYTES = len(RRD_END_MAGIC) + 4
SAMPLE_FLUSH_BLOCKS = 20  # raw-sample columns (2 M rows) Rerun may hold before writing them

# Every wait on a sink is bounded, and the main thread never sits in a Rerun call that can
# block on a peer: Python runs the SIGINT/SIGTERM handler only between instructions, and
# Rerun 0.41 waits for ever where a viewer went away (disconnect and set_sinks wait on
# the gRPC stream's flush: "will keep waiting..."). flush() takes a timeout: it is called in
# slices, so a signal ends the wait within one. The limits are for a sink that stopped
# taking data: a flush carries at most SAMPLE_FLUSH_BLOCKS columns (~50 MB), written to a
# local viewer in about a second.
FLUSH_SLICE_S = 0.25
FLUSH_LIMIT_S = 60.0
ATTACH_LIMIT_S = 15.0  # set_sinks / save: the first connection to the viewer
SPAWN_LIMIT_S = 30.0  # Rerun's spawn waits up to ~6 s for the viewer's port itself
DISCONNECT_LIMIT_S = 30.0  # after a flush that succeeded: the file's footer
ABORT_LIMIT_S = 3.0  # stopping a failed recording's thread and stream
PIPE_CLOSE_S = 10.0  # standard output's copy taking what Rerun wrote last
NO_SPACE_LEFT_BYTES = 1 << 20  # a failed write with less than this free: the disk is full
# a wait on a viewer that lasts: is anything still listening at its address? (Rerun's client
# retries a viewer that was killed for ever; a refused connection says it is gone)
PEER_CHECK_S = 2.0
SPAWNED_URL = f"rerun+http://127.0.0.1:{DEFAULT_PORT}/proxy"
# streams given up on while a sink still blocks them: kept referenced, so that their
# finaliser (which flushes and disconnects) never runs in the main thread
_abandoned: list[rr.RecordingStream] = []


def flush_within(
    rec: rr.RecordingStream,
    where: str,
    limit_s: float | None = None,
    cancel: threading.Event | None = None,
    peers: tuple[str, ...] = (),
) -> None:
    """Wait for Rerun to hand everything logged to its sinks, at most `limit_s` (default
    FLUSH_LIMIT_S); return early once `cancel` is set. A sink that failed, a viewer of
    `peers` gone (checked every PEER_CHECK_S of waiting) or a sink that took nothing in
    time is the GpsgError naming `where`."""
    limit_s = FLUSH_LIMIT_S if limit_s is None else limit_s
    started = time.monotonic()
    deadline, checked = started + limit_s, started
    while True:
        try:
            rec.flush(timeout_sec=FLUSH_SLICE_S)
            return
        except RuntimeError as exc:
            if "timed out" not in str(exc).lower():
                raise GpsgError(f"{where} failed: {_first_line(exc)}; nothing was saved") from None
        if cancel is not None and cancel.is_set():
            return
        if peers and time.monotonic() - checked >= PEER_CHECK_S:
            checked = time.monotonic()
            _check_peers(where, peers)
        if time.monotonic() >= deadline:
            raise GpsgError(
                f"{where} did not take the recording within {limit_s:g} s (is it still "
                "running?); nothing was saved"
            )


def recording_id(sha256: str, config_json: str) -> str:
    """Same input and options -> same recording id (content-identical recordings)."""
    digest = hashlib.sha256(f"{sha256}\n{config_json}".encode()).digest()
    return str(uuid.UUID(bytes=digest[:16]))


def _check_peers(where: str, peers: tuple[str, ...]) -> None:
    """The GpsgError for a viewer of `peers` where nothing listens any more."""
    if any(viewer_gone(url) for url in peers):
        raise GpsgError(f"{where} went away (nothing listens there any more); nothing was saved")


def record_samples(
    rec: rr.RecordingStream,
    accel: AccelSamples,
    flush_every: int | None = None,
    cancel: threading.Event | None = None,
    where: str = "the recording's sink",
    peers: tuple[str, ...] = (),
) -> None:
    """Every raw sample, on the `time` timeline only, in columns of BLOCK_ROWS rows.

    With `flush_every`, waits for Rerun to write what it has every that many
    columns (at most FLUSH_LIMIT_S: a GpsgError naming `where`), so that it never
    holds more than those in memory. Stops between two columns once `cancel` is set.
    """
    rec.log(
        paths.ACCEL_RAW,
        rr.SeriesLines(
            names=[f"raw {a}" for a in AXES],
            colors=list(styles.AXES),
            widths=[1.0] * 3,
            visible_series=[True, True, False],  # z carries gravity: off until asked for
        ),
        static=True,
    )
    for number, block in enumerate(accel.blocks(BLOCK_ROWS), start=1):
        if cancel is not None and cancel.is_set():
            return
        rec.send_columns(
            paths.ACCEL_RAW,
            indexes=[rr.TimeColumn("time", duration=block.time_s)],
            columns=_rows_of(block.counts),
        )
        if flush_every and number % flush_every == 0:
            flush_within(rec, where, cancel=cancel, peers=peers)


def record_log(w: _Writer, log: Log, replay: Replay) -> None:
    """GPS speed (as used, withheld, as reported), outage flag and the map track."""
    inputs = replay.inputs
    w.line(paths.SPEED_GPS, "GPS (lag-compensated)" if replay.gps_lag_s else "GPS", styles.GPS, 2.5)
    w.epoch_series(paths.SPEED_GPS, inputs.gps_seen_kmh)
    w.line(paths.SPEED_GPS_WITHHELD, "GPS (withheld)", styles.GPS_WITHHELD, 2.5)
    w.epoch_series(paths.SPEED_GPS_WITHHELD, np.where(inputs.outage, inputs.gps_kmh, np.nan))
    if replay.gps_lag_s != 0:
        w.line(
            paths.SPEED_GPS_REPORTED,
            f"GPS as reported ({replay.gps_lag_s:.2f} s late)",
            styles.GPS_REPORTED,
            1.0,
        )
        w.epoch_series(
            paths.SPEED_GPS_REPORTED, np.where(log.fixes.valid, log.fixes.speed_kmh, np.nan)
        )
    reference = replay.reference
    if reference is not None:
        label = f"reference ({reference.kind}, clock offset {reference.how})"
        w.line(paths.SPEED_REFERENCE, label, styles.REFERENCE, 2.0)
        w.epoch_series(paths.SPEED_REFERENCE, reference.speed_kmh)
    w.line(paths.OUTAGE, "GPS withheld (1 = yes)", styles.OUTAGE, 2.0)
    w.epoch_series(paths.OUTAGE, inputs.outage.astype(np.float64))

    fixes = log.fixes
    located = np.flatnonzero(np.isfinite(fixes.lat_deg) & np.isfinite(fixes.lon_deg))
    if located.size:
        lat_lon = np.column_stack([fixes.lat_deg[located], fixes.lon_deg[located]])
        w.rec.log(
            paths.MAP_GPS_TRACK,
            rr.GeoLineStrings(
                lat_lon=[lat_lon], colors=[styles.GPS_WITHHELD], radii=[rr.Radius.ui_points(2.0)]
            ),
            static=True,
        )
        w.rec.send_columns(
            paths.MAP_GPS,
            indexes=w._indexes(located),
            columns=rr.GeoPoints.columns(
                positions=lat_lon,
                colors=[styles.GPS] * located.size,
                radii=[rr.Radius.ui_points(6.0)] * located.size,
            ),
        )


def record_method(w: _Writer, replay: Replay) -> None:
    """Forward acceleration, AD counter, LS traces, and each method's speed, markers, events."""
    inputs = replay.inputs
    used = np.arange(inputs.n) >= inputs.start
    w.line(paths.ACCEL_FORWARD, "forward - bias (epoch mean)", styles.FORWARD, 2.0)
    w.epoch_series(
        paths.ACCEL_FORWARD, np.where(used, inputs.accel_counts - inputs.bias_counts, np.nan)
    )
    w.line(paths.AD_COUNT, "AD steady counter", styles.AD_COUNT, 1.0)
    w.epoch_series(paths.AD_COUNT, np.where(used, replay.ad_count.astype(np.float64), np.nan))

    ls = replay.ls
    w.line(paths.LS_SLOPE, "slope m_k, km/h/s", styles.SLOPE, 1.5)
    w.epoch_series(paths.LS_SLOPE, ls.slope_kmh_s)
    w.line(paths.LS_SLOPE_DIFF, "slope diff d_k, km/h/s", styles.SLOPE_DIFF, 1.5)
    w.epoch_series(paths.LS_SLOPE_DIFF, ls.slope_diff_kmh_s)
    w.line(paths.LS_DEPARTURE, "departure r_k, km/h", styles.DEPARTURE, 1.5)
    w.epoch_series(paths.LS_DEPARTURE, ls.departure_kmh)
    limit = replay.config.predictor.min_departure_kmh
    w.line(
        paths.LS_THRESHOLD,
        ["turn threshold, km/h", "-turn threshold, km/h"],
        [styles.THRESHOLD] * 2,
        1.0,
    )
    rows = np.flatnonzero(used)
    if rows.size:
        w.rec.send_columns(
            paths.LS_THRESHOLD,
            indexes=w._indexes(rows),
            columns=_rows_of(np.tile([limit, -limit], (rows.size, 1))),
        )
    w.points(paths.LS_PREDICTED, "turn (predicted point)", styles.TURN, "diamond", 8.0)
    turns = np.zeros(inputs.n, dtype=bool)
    turns[list(ls.turns)] = True
    w.epoch_series(paths.LS_PREDICTED, np.where(turns, ls.departure_kmh, np.nan))

    for method in methods_of(replay):
        record_speed_method(w, method, replay)


def methods_of(replay: Replay) -> list[SpeedMethod]:
    """The method objects of a replay, in its order: the recorder asks them how to draw."""
    return [make_method(spec) for spec in replay.config.all_methods]


def record_speed_method(w: _Writer, method: SpeedMethod, replay: Replay) -> None:
    """One method's speed, its markers, its internal series and its decisions' log."""
    name = method.name
    result = replay.methods[name]
    trace = result.trace
    color = styles.method_color(name)
    w.line(paths.speed(name), method.legend_label, color, 1.5)
    w.epoch_series(paths.speed(name), trace.speed_kmh)
    kinds = method.event_kinds
    for number, marker in enumerate(method.markers()):
        # the reset marker's styles always, so the entity exists even when none fired
        if number and not (trace.events or result.plan):
            continue
        values = np.full(replay.inputs.n, np.nan)
        for event in trace.events:
            if kinds[event.kind].marker == marker:
                values[event.epoch] = getattr(event, marker.value_field)
        path = paths.marker(name, marker.entity)
        # the method's own name: the legend merges them into one entry that toggles both
        w.points(path, method.legend_label, color, marker.shape, marker.size)
        w.epoch_series(path, values, broken=False)
    for key, values in trace.extras.items():
        series = method.series[key]
        w.line(paths.series(name, series.entity), f"{name} {series.label}", color, 1.5)
        w.epoch_series(paths.series(name, series.entity), values)
    threshold = method.margin_threshold_kmh()
    if threshold is not None:
        margin = vd_margin_kmh(trace.speed_kmh, replay.inputs)
        w.line(paths.vd_margin(name), [f"{name} |v-gps|", f"{name} T"], [color, color], 1.5)
        w.epoch_rows(
            paths.vd_margin(name), np.column_stack([margin, np.full(margin.size, threshold)])
        )
    own = [e for e in trace.events if not (e.kind == "prediction" and "LS" in e.rules)]
    w.epoch_text(  # the LS turns have one line for all methods, under /events/ls
        paths.events(name),
        [e.epoch for e in own],
        [f"[{name}] {e.describe()}" for e in own],
        [kinds[e.kind].level for e in own],
    )


def record_standstill(w: _Writer, replay: Replay) -> None:
    """Where the vibration says the car stands: the per-epoch spread against its threshold,
    and 1 at the standing epochs (where a spread is known: a few samples an epoch, or over
    a few fixes for an accelerometer read once a fix; the threshold where the detector is on)."""
    standstill = replay.standstill
    if standstill is None or not np.isfinite(standstill.spread_counts).any():
        return
    rows = np.flatnonzero(np.isfinite(standstill.spread_counts))
    names = ["vibration (sample spread), counts", "standstill threshold, counts"]
    colors = [styles.SLOPE, styles.THRESHOLD]
    columns = [standstill.spread_counts[rows], np.full(rows.size, standstill.threshold_counts)]
    if not np.isfinite(standstill.threshold_counts):  # the detector off: its spread alone
        names, colors, columns = names[:1], colors[:1], columns[:1]
    w.line(paths.CALIBRATION_VIBRATION, names, colors, 1.5)
    band = np.column_stack(columns)
    w.rec.send_columns(
        paths.CALIBRATION_VIBRATION, indexes=w._indexes(rows), columns=_rows_of(band)
    )
    w.line(paths.CALIBRATION_STANDSTILL, "standing (1 = yes)", styles.OUTAGE, 1.5)
    w.epoch_series(
        paths.CALIBRATION_STANDSTILL,
        np.where(np.isfinite(standstill.spread_counts), standstill.mask.astype(float), np.nan),
    )


LAG_MARK_WIDTH_S = 0.05  # the applied lag's line, s: half a candidate's bar (0.1 s)
LAG_MARK_OVERSHOOT = 0.08  # and how far past the curve it reaches, up and down, in its spans


def lag_mark(correlation: np.ndarray) -> list[float]:
    """The applied lag's line as two bars at it, one up and one down: across the correlation
    curve from below 0 to above its highest bar."""
    high = max(float(np.max(correlation, initial=0.0)), 0.0)
    low = min(float(np.min(correlation, initial=0.0)), 0.0)
    reach = LAG_MARK_OVERSHOOT * (high - low if high > low else 1.0)
    return [high + reach, low - reach]


def bar_widths(abscissa: np.ndarray) -> np.ndarray:
    """One candidate's spacing for every bar: Rerun's default width (1 in x) made the 0.1 s
    bars overlap ten deep, a white block that hid anything drawn over it."""
    step = float(np.min(np.diff(abscissa))) if abscissa.size > 1 else 1.0
    return np.full(abscissa.size, step)


def record_calibration(w: _Writer, replay: Replay) -> None:
    """How the GPS lag and the forward axis were chosen, with the lag's correlation curve.

    Fields that do not apply are left out rather than logged as NaN, which would
    make two identical recordings compare unequal.
    """
    lag = replay.lag
    if lag is not None:
        w.rec.log(
            paths.CALIBRATION_LAG,
            rr.BarChart(
                lag.correlation,
                abscissa=lag.lags_s,
                widths=bar_widths(lag.lags_s),
                color=styles.SLOPE,
            ),
            static=True,
        )
        # a line at the lag applied (the estimate, refined between two candidates; 0 when it
        # is not reliable): the curve's candidates rarely hold it exactly
        w.rec.log(
            paths.CALIBRATION_LAG_APPLIED,
            rr.BarChart(
                lag_mark(lag.correlation),
                abscissa=[replay.gps_lag_s] * 2,
                widths=[LAG_MARK_WIDTH_S] * 2,
                color=styles.TURN,
            ),
            static=True,
        )
    w.rec.log(
        paths.CALIBRATION_LAG_CHOSEN,
        rr.AnyValues(**{k: v for k, v in lag_json(replay).items() if v is not None}),
        static=True,
    )
    if replay.grade is not None:
        grade = replay.grade
        w.line(
            paths.CALIBRATION_GRADE,
            ["grade, %", "grade - 1 sigma, %", "grade + 1 sigma, %"],
            [styles.SLOPE, styles.THRESHOLD, styles.THRESHOLD],
            1.5,
        )
        rows = np.flatnonzero(np.isfinite(grade.grade))
        if rows.size:
            band = (
                np.column_stack(
                    [
                        grade.grade[rows],
                        grade.grade[rows] - grade.sigma[rows],
                        grade.grade[rows] + grade.sigma[rows],
                    ]
                )
                * 100.0
            )
            w.rec.send_columns(
                paths.CALIBRATION_GRADE,
                indexes=w._indexes(rows),
                columns=_rows_of(band),
            )
    w.rec.log(
        paths.CALIBRATION_BIAS,
        rr.AnyValues(**{k: v for k, v in bias_json(replay).items() if v is not None}),
        static=True,
    )
    forward = forward_json(replay)
    forward["vector"] = ",".join(f"{c:.4f}" for c in forward["vector"])
    w.rec.log(
        paths.CALIBRATION_FORWARD,
        rr.AnyValues(**{k: v for k, v in forward.items() if v is not None}),
        static=True,
    )


def record_dead_reckoning(w: _Writer, replay: Replay) -> None:
    """Each method's dead-reckoned position through outages, beside /map/gps."""
    for name, result in replay.methods.items():
        position = result.position
        if position is None:
            continue
        rows = np.flatnonzero(
            replay.inputs.outage & np.isfinite(position.lat_deg) & np.isfinite(position.lon_deg)
        )
        if not rows.size:
            continue
        lat_lon = np.column_stack([position.lat_deg[rows], position.lon_deg[rows]])
        color = styles.method_color(name)
        w.rec.send_columns(
            paths.dead_reckoning(name),
            indexes=w._indexes(rows),
            columns=rr.GeoPoints.columns(
                positions=lat_lon,
                colors=[color] * rows.size,
                radii=[rr.Radius.ui_points(4.0)] * rows.size,
            ),
        )
        w.breaks(paths.dead_reckoning(name), outage_ends(replay.inputs.outage))
        w.epoch_series(paths.position_error(name), position.error_m)
        w.line(paths.position_error(name), f"{name} position error, m", color, 1.5)


def record_documents(
    w: _Writer,
    log: Log,
    replay: Replay,
    swept: SweepResult | None,
    recorded_window: int | None = None,
) -> None:
    """The metrics table and what the reader skipped, as static documents."""
    w.rec.log(
        paths.METRICS,
        rr.TextDocument(markdown_table(replay, swept, recorded_window), media_type="text/markdown"),
        static=True,
    )
    lines = [f"{len(log.diagnostics)} lines skipped of {log.lines_read} read"]
    lines += [f"- line {d.line}: {d.reason}" for d in log.diagnostics[:50]]
    lines += [f"- {warning}" for warning in replay.warnings]
    w.rec.log(
        paths.DIAGNOSTICS,
        rr.TextDocument("\n".join(lines), media_type="text/markdown"),
        static=True,
    )


def view_plan(
    log: Log, replay: Replay, swept: SweepResult | None = None, recorded_window: int | None = None
) -> ViewPlan:
    """The blueprint's plan: the legends' labels (for their room) and what feeds each tab."""
    methods = methods_of(replay)
    labels = [m.legend_label for m in methods]
    labels += ["GPS (lag-compensated)", f"GPS as reported ({replay.gps_lag_s:.2f} s late)"]
    labels += ["forward - bias (epoch mean)", "slope diff d_k, km/h/s"]
    side = [f"{m.name} position error, m" for m in methods]
    side += [f"{m.name} {s.label}" for m in methods for s in m.series.values()]
    return plan_views(
        replay,
        log.fixes.lat_deg,
        log.fixes.lon_deg,
        labels,
        side,
        [m.name for m in methods if m.series],
        0 if swept is None else len(swept.windows),
        recorded_window,
    )


class Recording:
    """One .rrd being written: the raw samples first, then a replay of them.

    The raw samples are most of a recording (10.8 M rows for a day at 125 Hz)
    and need only the log, so they are sent before the method runs, from a
    thread: Rerun encodes and writes them meanwhile, and the thread waits for
    it every SAMPLE_FLUSH_BLOCKS columns, so Rerun never holds more than those
    (a day's samples queued at once took ~400 MB. Measured on a day, against
    sending them all first: every 20 columns, 200 MB less at the peak and as
    fast; every 10, 300 MB less and 0.3 s slower). The blueprint, whose axes
    need the replay's speeds, comes last (the viewer applies it on load).
    """

    def __init__(
        self,
        rec: rr.RecordingStream,
        log: Log,
        run: RunInfo | None = None,
        live: bool = False,
        where: str = "the recording's sink",
        peers: tuple[str, ...] = (),
    ):
        self.rec = rec
        self.live = live  # a viewer watches: the layout becomes its active one
        self.log = log
        self.run = run or RunInfo()
        self.where = where  # the sink, as an error names it
        self.peers = peers  # the viewers' URLs: a wait on them asks whether they are still there
        self.complete = False
        self.closed = False  # disconnected: the stream is done with
        self._sender: threading.Thread | None = None
        self._sender_error: BaseException | None = None
        self._cancel = threading.Event()

    def record_samples(self) -> None:
        """Start sending the raw samples; `record_replay` waits for them."""
        if self._sender is not None:
            return  # already on their way

        def send() -> None:
            try:
                record_samples(
                    self.rec,
                    self.log.accel,
                    SAMPLE_FLUSH_BLOCKS,
                    self._cancel,
                    self.where,
                    self.peers,
                )
            except BaseException as exc:  # handed to the thread that waits for it
                self._sender_error = exc

        self._sender = threading.Thread(target=send, name="gpsg-rrd-samples", daemon=True)
        self._sender.start()

    def abort(self) -> None:
        """Stop the samples' thread and close the stream, for a recording that failed.

        Left running, the thread went on sending to a stream whose file was already
        removed, and a later recording in the same process could wait on Rerun's
        locks behind it. Each wait is bounded (ABORT_LIMIT_S): a stream whose viewer
        stopped answering is given up on, not waited for.
        """
        self._cancel.set()
        # (a Ctrl-C can land between the thread's creation and its start: nothing to wait for)
        if self._sender is not None and self._sender.ident is not None:
            self._sender.join(ABORT_LIMIT_S)
        if self.closed:
            return
        self.closed = True
        try:
            runtime.wait_bounded(self.rec.disconnect, ABORT_LIMIT_S, "gpsg-rrd-disconnect")
        except TimeoutError:
            _abandoned.append(self.rec)
        except RuntimeError:
            pass  # the stream failed already: that failure is the one reported

    def close(self) -> None:
        """Flush and disconnect, each bounded: the sinks have everything, the file its footer."""
        flush_within(self.rec, self.where, peers=self.peers)
        try:
            runtime.wait_bounded(self.rec.disconnect, DISCONNECT_LIMIT_S, "gpsg-rrd-disconnect")
        except TimeoutError:
            _abandoned.append(self.rec)
            self.closed = True
            raise GpsgError(
                f"{self.where} did not finish within {DISCONNECT_LIMIT_S:g} s; nothing was saved"
            ) from None
        self.closed = True

    def _samples_sent(self) -> None:
        """Wait for the samples (sent here and now if `record_samples` was not called)."""
        if self._sender is None:
            self.record_samples()
        self._sender.join()
        if self._sender_error is not None:
            raise self._sender_error

    def record_replay(self, replay: Replay, swept: SweepResult | None = None) -> None:
        """Everything derived from the replay, and the blueprint; then the file is complete."""
        self._samples_sent()
        writer = _Writer(self.rec, replay.inputs.time_s)
        record_log(writer, self.log, replay)
        record_method(writer, replay)
        record_calibration(writer, replay)
        record_standstill(writer, replay)
        record_dead_reckoning(writer, replay)
        window = self.run.sweep_window if swept is not None else None
        record_documents(writer, self.log, replay, swept, window)
        record_track(writer, self.log, replay)
        record_ls_turns(writer, replay)
        if swept is not None:
            record_sweep(writer, swept.windows, window)
        header = header_markdown(self.run, self.log, replay, swept)
        self.rec.log(paths.HEADER, rr.TextDocument(header, media_type="text/markdown"), static=True)
        self.rec.send_property("run", rr.AnyValues(**properties(self.run, replay, swept)))
        self.rec.send_blueprint(
            replay_blueprint(view_plan(self.log, replay, swept, window)),
            make_active=self.live,
            make_default=True,
        )
        self.complete = True


@contextlib.contextmanager
def open_recording(
    out: Path | str | None,
    log: Log,
    config_json: str,
    sha256: str,
    input_name: str,
    run: RunInfo | None = None,
    *,
    sinks: Sinks | None = None,
    temporary: Path | None = None,
) -> Iterator[Recording]:
    """A `Recording` written to a temporary file, renamed over `out` once the block has
    called `record_replay` and Rerun has flushed: a failure leaves any `out` untouched.

    `sinks` adds a viewer (spawned or running) or standard output; `out` may then be None.
    With `temporary` (a file beside `out` the caller made), the recording is written there
    and the rename is the caller's: a run's outputs are renamed together.
    """
    sinks = sinks or Sinks()
    with contextlib.ExitStack() as stack:
        if temporary is None and out is not None:
            temporary = stack.enter_context(atomic_output(out))
        rec = rr.RecordingStream(
            APP_ID, recording_id=recording_id(sha256, config_json), send_properties=False
        )
        if not rec.is_enabled():
            raise GpsgError("Rerun logging is disabled (is RERUN=off set?): nothing would be saved")
        rec.set_log_time_enabled(False)  # no wall clock in the data: same input, same content
        rec.set_log_tick_enabled(False)
        run = run or RunInfo(input_name=input_name, sha256=sha256)
        viewers = [SPAWNED_URL] if sinks.spawn else []
        viewers += [] if sinks.connect is None else [sinks.connect]
        peers = tuple(dict.fromkeys(viewers))
        recording = Recording(rec, log, run, live=sinks.live, where=_where(sinks, out), peers=peers)
        pipe: StdoutPipe | None = None
        try:
            pipe = _attach_sinks(rec, temporary, sinks, out, recording)
            rec.send_property(
                "tool",
                rr.AnyValues(
                    name=APP_ID,
                    version=__version__,
                    input_name=input_name,
                    input_sha256=sha256,
                    input_format=log.format,
                    config=config_json,
                ),
            )
            yield recording
            if not recording.complete:
                raise RuntimeError("open_recording: the block ended without record_replay")
            if pipe is not None:
                pipe.check()  # a reader gone already: no need to wait for the flush
            try:
                recording.close()
            except GpsgError:
                if temporary is not None and _disk_full(temporary):
                    raise GpsgError(f"no space left on device writing {out}") from None
                raise
            if pipe is not None:
                pipe.close(PIPE_CLOSE_S)
                pipe.check()
        except BaseException:
            recording.abort()
            if pipe is not None:
                pipe.close(0.0)
            raise
        if temporary is not None and not written_whole(temporary):
            if _disk_full(temporary):
                raise GpsgError(f"no space left on device writing {out}")
            raise GpsgError(
                "Rerun could not write the whole recording (is the disk full?); nothing was saved",
                out,
            )


def _where(sinks: Sinks, out: Path | str | None) -> str:
    """The sink an error names: the viewer, standard output, else the file."""
    if sinks.connect is not None:
        return f"--connect: the viewer at {sinks.connect}"
    if sinks.spawn:
        return "--spawn: the viewer"
    if sinks.stdout:
        return "--stdout: standard output"
    return f"writing {out}"


def _disk_full(path: Path) -> bool:
    """Whether the file system holding `path` has (almost) no room left."""
    try:
        found = os.statvfs(path.parent if str(path.parent) else ".")
    except OSError:
        return False
    return found.f_bavail * found.f_frsize < NO_SPACE_LEFT_BYTES


def _first_line(exc: BaseException) -> str:
    return (str(exc).strip().splitlines() or [type(exc).__name__])[0].rstrip(". ")


def _spawn_viewer(rec: rr.RecordingStream) -> str:
    """Start a viewer on our own port (Rerun's `spawn` uses one already there) and return its
    URL once it answers; a viewer that cannot start (no screen) is the GpsgError saying so.

    `recording=rec`: without it Rerun looks for a global recording, finds none, prints
    "Rerun is disabled - spawn() call ignored" and starts nothing.
    """
    url = SPAWNED_URL
    try:
        runtime.wait_bounded(
            lambda: rr.spawn(
                port=DEFAULT_PORT, connect=False, hide_welcome_screen=True, recording=rec
            ),
            SPAWN_LIMIT_S,
            "gpsg-rerun-spawn",
        )
        check_viewer(url)
    except (RuntimeError, TimeoutError, GpsgError) as exc:
        reason = _first_line(exc) if isinstance(exc, RuntimeError) else "it does not answer"
        raise GpsgError(
            f"--spawn: no viewer could start here ({reason}); use --save OUT.rrd"
        ) from None
    return url


def _attach_sinks(
    rec: rr.RecordingStream,
    temporary: Path | None,
    sinks: Sinks,
    out: Path | str | None,
    recording: Recording,
) -> StdoutPipe | None:
    """The stream's sinks: a file alone through `save` (as ever), standard output alone
    (through a pipe of ours, `StdoutPipe`), else a file and viewers teed by `set_sinks`.
    Each attached on a thread of its own, waited for at most ATTACH_LIMIT_S."""
    viewers = []
    if sinks.spawn:
        viewers.append(_spawn_viewer(rec))
    if sinks.connect is not None:
        viewers.append(sinks.connect)
    viewers = list(dict.fromkeys(viewers))  # --spawn and --connect to it: one sink
    pipe = None
    if sinks.stdout and not StdoutPipe.available():  # no /dev/fd (Windows): Rerun's own sink

        def attach() -> None:
            rec.stdout()
    elif sinks.stdout:
        pipe = StdoutPipe(on_stop=recording._cancel.set)
        target = pipe.path

        def attach() -> None:
            rec.save(target)
    elif not viewers:
        if temporary is None:
            return None

        def attach() -> None:
            rec.save(temporary)
    else:
        files = [] if temporary is None else [rr.FileSink(temporary)]

        def attach() -> None:
            rec.set_sinks(*files, *(rr.GrpcSink(url) for url in viewers))

    try:
        runtime.wait_bounded(
            attach,
            ATTACH_LIMIT_S,
            "gpsg-rerun-attach",
            check=lambda: _check_peers(recording.where, recording.peers),
            check_every_s=PEER_CHECK_S,
        )
    except TimeoutError:
        _abandoned.append(rec)
        raise GpsgError(
            f"{recording.where} did not take the stream within {ATTACH_LIMIT_S:g} s (did it go "
            "away?); nothing was saved"
        ) from None
    except RuntimeError as exc:  # Rerun's error for a file it cannot start (a full disk)
        if pipe is not None:
            pipe.close(0.0)
        if temporary is not None and _disk_full(temporary):
            raise GpsgError(f"no space left on device writing {out}") from None
        raise GpsgError(f"Rerun cannot write the recording ({_first_line(exc)})", out) from None
    return pipe


def written_whole(path: Path | str) -> bool:
    """Whether the .rrd at `path` ends with its footer, the last thing Rerun writes.

    A write that fails (a full disk) is only a log line of Rerun's, never an
    error in Python: without this check the cut file would replace `out`.
    Reads the last RRD_END_BYTES only (Rerun's own check_for_rrd_footer reads
    the footer's whole manifest: 0.24 s for a day at 125 Hz).
    """
    with open(path, "rb") as handle:
        size = handle.seek(0, os.SEEK_END)
        if size < RRD_END_BYTES:
            return False
        handle.seek(size - RRD_END_BYTES)
        return handle.read(len(RRD_END_MAGIC)) == RRD_END_MAGIC


def save_recording(
    out: Path | str,
    log: Log,
    replay: Replay,
    sha256: str,
    input_name: str,
    swept: SweepResult | None = None,
) -> Path:
    """Write the replay as an .rrd at `out`; a failure leaves any existing `out` untouched."""
    with open_recording(out, log, replay.config.to_json(), sha256, input_name) as recording:
        recording.record_samples()
        recording.record_replay(replay, swept)
    return Path(out)
