"""Map a `Replay` to Rerun entities and write the .rrd (columns in bulk, atomically)."""

from __future__ import annotations

import contextlib
import hashlib
import os
import threading
import uuid
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import rerun as rr

from gpsg_viz import __version__
from gpsg_viz.atomic import atomic_output
from gpsg_viz.errors import GpsgError
from gpsg_viz.logs.model import AXES, AccelSamples, Log
from gpsg_viz.method.base import SpeedMethod
from gpsg_viz.method.registry import make_method
from gpsg_viz.method.replay import Replay
from gpsg_viz.method.sweep import SweepResult
from gpsg_viz.record import paths, styles
from gpsg_viz.record.blueprint import replay_blueprint
from gpsg_viz.report import bias_json, forward_json, lag_json, markdown_table

APP_ID = "gpsg-viz"
BLOCK_ROWS = 100_000  # Rerun writes fastest in columns of about this many rows
# how a whole .rrd ends: the file sink writes its footer last, and (Rerun 0.41) the footer
# closes with this magic and a u32 (tested against rerun_bindings.check_for_rrd_footer)
RRD_END_MAGIC = b"RRF2FOOT"
RRD_END_BYTES = len(RRD_END_MAGIC) + 4
SAMPLE_FLUSH_BLOCKS = 20  # raw-sample columns (2 M rows) Rerun may hold before writing them


def recording_id(sha256: str, config_json: str) -> str:
    """Same input and options -> same recording id (content-identical recordings)."""
    digest = hashlib.sha256(f"{sha256}\n{config_json}".encode()).digest()
    return str(uuid.UUID(bytes=digest[:16]))


class _Writer:
    """Thin helpers over one RecordingStream: per-epoch columns, raw columns, styles."""

    def __init__(self, rec: rr.RecordingStream, time_s: np.ndarray):
        self.rec = rec
        self.time_s = time_s
        self.epoch = np.arange(time_s.size)

    def _indexes(self, rows: np.ndarray) -> list[rr.TimeColumn]:
        return [
            rr.TimeColumn("epoch", sequence=self.epoch[rows]),
            rr.TimeColumn("time", duration=self.time_s[rows]),
        ]

    def epoch_series(self, path: str, values: np.ndarray) -> None:
        """One scalar per epoch where the value exists (NaN epochs are left out, not drawn as 0)."""
        rows = np.flatnonzero(np.isfinite(values))
        if rows.size:
            self.rec.send_columns(
                path, indexes=self._indexes(rows), columns=rr.Scalars.columns(scalars=values[rows])
            )

    def epoch_text(self, path: str, rows: list[int], texts: list[str], levels: list[str]) -> None:
        if rows:
            index = np.asarray(rows)
            self.rec.send_columns(
                path,
                indexes=self._indexes(index),
                columns=rr.TextLog.columns(text=texts, level=levels),
            )

    def line(self, path: str, name: str | list[str], color, width: float = 1.5) -> None:
        names = name if isinstance(name, list) else [name]
        colors = color if isinstance(color, list) else [color]
        self.rec.log(
            path,
            rr.SeriesLines(names=names, colors=colors, widths=[width] * len(names)),
            static=True,
        )

    def points(self, path: str, name: str, color, marker: str, size: float = 6.0) -> None:
        self.rec.log(
            path,
            rr.SeriesPoints(names=[name], colors=[color], markers=[marker], marker_sizes=[size]),
            static=True,
        )


def _rows_of(values: np.ndarray) -> rr.ComponentColumnList:
    """Scalars columns with one row of `values.shape[1]` series per time.

    The row lengths go to `partition` as a numpy array: a list of 100k ints
    costs Rerun ~3 ms to convert per block, the array ~0.3 ms.
    """
    rows, width = values.shape
    return rr.Scalars.columns(scalars=values).partition(np.full(rows, width, dtype=np.int32))


def record_samples(
    rec: rr.RecordingStream,
    accel: AccelSamples,
    flush_every: int | None = None,
    cancel: threading.Event | None = None,
) -> None:
    """Every raw sample, on the `time` timeline only, in columns of BLOCK_ROWS rows.

    With `flush_every`, waits for Rerun to write what it has every that many
    columns, so that it never holds more than those in memory. Stops between two
    columns once `cancel` is set.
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
            rec.flush()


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
        w.points(path, f"{name} {marker.label}", color, marker.shape, marker.size)
        w.epoch_series(path, values)
    for key, values in trace.extras.items():
        series = method.series[key]
        w.line(paths.series(name, series.entity), f"{name} {series.label}", color, 1.5)
        w.epoch_series(paths.series(name, series.entity), values)
    w.epoch_text(
        paths.events(name),
        [e.epoch for e in trace.events],
        [f"[{name}] {e.describe()}" for e in trace.events],
        [kinds[e.kind].level for e in trace.events],
    )


def record_standstill(w: _Writer, replay: Replay) -> None:
    """Where the vibration says the car stands: the per-epoch spread against its threshold,
    and 1 at the standing epochs (logs with a few samples per epoch only)."""
    standstill = replay.standstill
    if standstill is None or not np.isfinite(standstill.spread_counts).any():
        return
    rows = np.flatnonzero(np.isfinite(standstill.spread_counts))
    w.line(
        paths.CALIBRATION_VIBRATION,
        ["vibration (sample spread), counts", "standstill threshold, counts"],
        [styles.SLOPE, styles.THRESHOLD],
        1.5,
    )
    band = np.column_stack(
        [standstill.spread_counts[rows], np.full(rows.size, standstill.threshold_counts)]
    )
    w.rec.send_columns(
        paths.CALIBRATION_VIBRATION, indexes=w._indexes(rows), columns=_rows_of(band)
    )
    w.line(paths.CALIBRATION_STANDSTILL, "standing (1 = yes)", styles.OUTAGE, 1.5)
    w.epoch_series(
        paths.CALIBRATION_STANDSTILL,
        np.where(np.isfinite(standstill.spread_counts), standstill.mask.astype(float), np.nan),
    )


def record_calibration(w: _Writer, replay: Replay) -> None:
    """How the GPS lag and the forward axis were chosen, with the lag's correlation curve.

    Fields that do not apply are left out rather than logged as NaN, which would
    make two identical recordings compare unequal.
    """
    lag = replay.lag
    if lag is not None:
        w.rec.log(
            paths.CALIBRATION_LAG,
            rr.BarChart(lag.correlation, abscissa=lag.lags_s, color=styles.SLOPE),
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
        w.epoch_series(paths.position_error(name), position.error_m)
        w.line(paths.position_error(name), f"{name} position error, m", color, 1.5)


def record_documents(w: _Writer, log: Log, replay: Replay, swept: SweepResult | None) -> None:
    """The metrics table and what the reader skipped, as static documents."""
    w.rec.log(
        paths.METRICS,
        rr.TextDocument(markdown_table(replay, swept), media_type="text/markdown"),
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


def _extent(replay: Replay) -> tuple[float, tuple[float, float]]:
    """The log's duration and the range of every speed shown, for the blueprint's axes."""
    speeds = [replay.inputs.gps_kmh] + [r.trace.speed_kmh for r in replay.methods.values()]
    finite = np.concatenate([s[np.isfinite(s)] for s in speeds] + [np.zeros(1)])
    return float(replay.inputs.time_s[-1]), (float(finite.min()), float(finite.max()))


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

    def __init__(self, rec: rr.RecordingStream, log: Log):
        self.rec = rec
        self.log = log
        self.complete = False
        self._sender: threading.Thread | None = None
        self._sender_error: BaseException | None = None
        self._cancel = threading.Event()

    def record_samples(self) -> None:
        """Start sending the raw samples; `record_replay` waits for them."""
        if self._sender is not None:
            return  # already on their way

        def send() -> None:
            try:
                record_samples(self.rec, self.log.accel, SAMPLE_FLUSH_BLOCKS, self._cancel)
            except BaseException as exc:  # handed to the thread that waits for it
                self._sender_error = exc

        self._sender = threading.Thread(target=send, name="gpsg-rrd-samples", daemon=True)
        self._sender.start()

    def abort(self) -> None:
        """Stop the samples' thread and close the stream, for a recording that failed.

        Left running, the thread went on sending to a stream whose file was already
        removed, and a later recording in the same process could wait on Rerun's
        locks behind it.
        """
        self._cancel.set()
        if self._sender is not None:
            self._sender.join()
        self.rec.disconnect()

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
        record_documents(writer, self.log, replay, swept)
        series_methods = [m.name for m in methods_of(replay) if m.series]
        self.rec.send_blueprint(
            replay_blueprint(*_extent(replay), series_methods), make_active=False, make_default=True
        )
        self.complete = True


@contextlib.contextmanager
def open_recording(
    out: Path | str, log: Log, config_json: str, sha256: str, input_name: str
) -> Iterator[Recording]:
    """A `Recording` written to a temporary file, renamed over `out` once the block has
    called `record_replay` and Rerun has flushed: a failure leaves any `out` untouched."""
    with atomic_output(out) as temporary:
        rec = rr.RecordingStream(
            APP_ID, recording_id=recording_id(sha256, config_json), send_properties=False
        )
        if not rec.is_enabled():
            raise GpsgError("Rerun logging is disabled (is RERUN=off set?): nothing would be saved")
        rec.set_log_time_enabled(False)  # no wall clock in the data: same input, same content
        rec.set_log_tick_enabled(False)
        try:
            rec.save(temporary)
        except RuntimeError as exc:  # Rerun's error for a file it cannot start (a full disk)
            raise GpsgError(f"Rerun cannot write the recording ({exc})", out) from None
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
        recording = Recording(rec, log)
        try:
            yield recording
            if not recording.complete:
                raise RuntimeError("open_recording: the block ended without record_replay")
        except BaseException:
            recording.abort()
            raise
        rec.flush()
        rec.disconnect()
        if not written_whole(temporary):
            raise GpsgError(
                "Rerun could not write the whole recording (is the disk full?); nothing was saved",
                out,
            )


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
