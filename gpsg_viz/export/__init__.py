"""One row per epoch, every method side by side: the replay as a table for pandas, PlotJuggler or
Foxglove (CSV, Parquet, MCAP).

What `ulog2csv` is to PX4 users: the recording's per-epoch series without Rerun.
Missing values (GPS withheld or not seen, a method before its start) are nulls,
so CSV cells are empty and pandas reads NaN; flags are 1 or 0. The calibrations are constant
columns, numbers only (the forward axis as its unit vector; a CSV has nowhere
else for them) and, in Parquet, also the schema's metadata as JSON under
`gpsg_viz`, with the axis's label and how each was found.

The columns are a schema, stable for the same methods (and `--reference` given or not):
each method has a flag for every kind of event and a column for every series its class
declares, empty where the log gave it none (no barometer, no gated fix), so exports of
different logs concatenate. MCAP (mcap_file.py) carries the same columns as topics.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from gpsg_viz import __version__
from gpsg_viz.atomic import atomic_output
from gpsg_viz.errors import UsageError
from gpsg_viz.export.mcap_file import Topic

if TYPE_CHECKING:  # the CLI checks --export's name before pyarrow or the method are loaded
    import pyarrow as pa

    from gpsg_viz.logs.model import Log
    from gpsg_viz.pipeline.replay import Replay

FORMATS = {".csv": "csv", ".parquet": "parquet", ".mcap": "mcap"}
MARKED_KINDS = ("correction", "prediction")  # a column for each method, even with none fired


def export_format(target: Path | str) -> str:
    """ "csv", "parquet" or "mcap" from the name's extension; anything else is a usage error."""
    suffix = Path(target).suffix.lower()
    if str(target) == "-" or suffix not in FORMATS:
        raise UsageError(
            f"expected OUT.csv, OUT.parquet or OUT.mcap, got {str(target)!r}", "--export"
        )
    return FORMATS[suffix]


def method_schema(replay: Replay, name: str) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The event kinds and the series the method `name` has a column each for: those its
    class declares (the same on every log), then any it produced without declaring."""
    from gpsg_viz.method.registry import method_class

    trace = replay.methods[name].trace
    spec = next((s for s in replay.config.all_methods if s.name == name), None)
    kinds: tuple[str, ...] = ()
    series: tuple[str, ...] = ()
    if spec is not None:
        declared = method_class(spec.kind)
        kinds, series = tuple(declared.event_kinds), tuple(declared.series)
    kinds = tuple(dict.fromkeys((*MARKED_KINDS, *kinds, *(e.kind for e in trace.events))))
    return kinds, tuple(dict.fromkeys((*series, *trace.extras)))


def export_topics(replay: Replay) -> tuple[Topic, ...]:
    """The table's columns grouped into topics, one per entity, each column in one: what
    MCAP writes."""
    topics = [
        Topic(
            "/epoch",
            (
                ("epoch", "epoch"),
                ("time_s", "time_s"),
                ("outage", "outage"),
                ("used", "used"),
                ("standstill", "standstill"),
            ),
        ),
        Topic(
            "/gps/speed",
            (
                ("seen_kmh", "gps_seen_kmh"),
                ("withheld_kmh", "gps_withheld_kmh"),
                ("reported_kmh", "gps_reported_kmh"),
            ),
        ),
        Topic("/accel/forward", (("counts", "accel_forward_counts"),)),
    ]
    if replay.reference is not None:
        topics.append(Topic("/reference/speed", (("kmh", "reference_kmh"),)))
    for name in replay.methods:
        kinds, series = method_schema(replay, name)
        topics.append(Topic(f"/method/{name}/speed", (("kmh", f"{name}_kmh"),)))
        topics.append(Topic(f"/method/{name}/events", tuple((k, f"{name}_{k}") for k in kinds)))
        if series:
            topics.append(Topic(f"/method/{name}/state", tuple((s, f"{name}_{s}") for s in series)))
    constants = ("forward_x", "forward_y", "forward_z", "bias_counts", "bias_sigma_counts")
    fields = tuple((c, c) for c in (*constants, "gps_lag_s"))
    topics.append(Topic("/calibration", fields, once=True))
    return tuple(topics)


def _floats(values: np.ndarray) -> pa.Array:
    import pyarrow as pa

    return pa.array(np.asarray(values, dtype=np.float64), from_pandas=True)  # NaN -> null


def _flag(values: np.ndarray) -> pa.Array:
    """1 = yes, 0 = no: a number every plotting tool draws (PlotJuggler reads no `true`)."""
    import pyarrow as pa

    return pa.array(np.asarray(values, dtype=bool).astype(np.int8))


def _flags(n: int, epochs: list[int]) -> pa.Array:
    flags = np.zeros(n, dtype=bool)
    flags[epochs] = True
    return _flag(flags)


def calibration_metadata(replay: Replay) -> dict:
    """The calibrations as used, beside the configuration asked for."""
    from gpsg_viz.replay_report import bias_json, forward_json, lag_json

    return {
        "tool": {"name": "gpsg-viz", "version": __version__},
        "forward": forward_json(replay),
        "bias": bias_json(replay),
        "gps_lag": lag_json(replay),
        "grade": replay.grade_mode,
        "start_epoch": replay.inputs.start,
        "config": json.loads(replay.config.to_json()),
    }


def epoch_table(replay: Replay, log: Log) -> pa.Table:
    """Every per-epoch series of the replay, one row per epoch (GPS fix)."""
    import pyarrow as pa

    inputs = replay.inputs
    n = inputs.n
    used = np.arange(n) >= inputs.start
    fixes = log.fixes
    columns: dict[str, pa.Array] = {
        "epoch": pa.array(np.arange(n, dtype=np.int64)),
        "time_s": _floats(inputs.time_s),
        "gps_seen_kmh": _floats(inputs.gps_seen_kmh),
        "gps_withheld_kmh": _floats(np.where(inputs.outage, inputs.gps_kmh, np.nan)),
        "gps_reported_kmh": _floats(np.where(fixes.valid, fixes.speed_kmh, np.nan)),
        "outage": _flag(inputs.outage),
        "used": _flag(used),
        "accel_forward_counts": _floats(
            np.where(used, inputs.accel_counts - inputs.bias_counts, np.nan)
        ),
    }
    if replay.reference is not None:
        columns["reference_kmh"] = _floats(replay.reference.speed_kmh)
    standstill = replay.standstill
    columns["standstill"] = pa.nulls(n, pa.int8()) if standstill is None else _flag(standstill.mask)
    missing = np.full(n, np.nan)
    for name, result in replay.methods.items():
        trace = result.trace
        columns[f"{name}_kmh"] = _floats(trace.speed_kmh)
        kinds, series = method_schema(replay, name)
        for kind in kinds:
            epochs = [e.epoch for e in trace.events if e.kind == kind]
            columns[f"{name}_{kind}"] = _flags(n, epochs)
        for key in series:  # a filter's state: bias, speed variance, ...; empty where not kept
            values = trace.extras.get(key)
            columns[f"{name}_{key}"] = _floats(missing if values is None else values)
    constants = {
        **{
            f"forward_{axis}": _floats(np.full(n, float(component)))
            for axis, component in zip("xyz", replay.forward_vector, strict=True)
        },
        "bias_counts": _floats(np.full(n, replay.bias.counts)),
        "bias_sigma_counts": _floats(np.full(n, replay.bias.sigma_counts)),
        "gps_lag_s": _floats(np.full(n, replay.gps_lag_s)),
    }
    return pa.table(columns | constants)


def write_export(target: Path | str, replay: Replay, log: Log) -> Path:
    """The table at `target` (CSV, Parquet or MCAP by its extension), written atomically."""
    kind = export_format(target)
    with atomic_output(target) as temporary:
        write_table(temporary, kind, replay, log)
    return Path(target)


def write_table(path: Path | str, kind: str, replay: Replay, log: Log) -> None:
    """The table written to `path` as it is (`kind`: "csv", "parquet" or "mcap"): for a caller that
    renames it into place itself, with a run's other outputs."""
    table = epoch_table(replay, log)
    if kind == "mcap":
        from gpsg_viz.export.mcap_file import write_mcap

        write_mcap(path, table, export_topics(replay), calibration_metadata(replay))
        return
    metadata = {b"gpsg_viz": json.dumps(calibration_metadata(replay), sort_keys=True).encode()}
    if kind == "parquet":
        import pyarrow.parquet as pq

        pq.write_table(table.replace_schema_metadata(metadata), path)
    else:
        import pyarrow.csv as pacsv

        # numbers only, and the names bare (pyarrow would quote them): PlotJuggler reads
        # the header as it is
        with open(path, "wb") as handle:
            handle.write((",".join(table.column_names) + "\n").encode())
            options = pacsv.WriteOptions(include_header=False, quoting_style="none")
            pacsv.write_csv(table, handle, write_options=options)
