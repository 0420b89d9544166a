"""The per-epoch table as MCAP, the file Foxglove and PlotJuggler open.

One topic per entity (export.Topic: `/gps/speed`, `/method/kf/speed`, ...), a JSON message
per epoch whose fields are the table's columns under shorter names, each topic with its
JSON schema; log and publish times are the epoch's `time_s` in nanoseconds from the log's
start. A value the table has empty is left out of its message (a gap in a plot, as the
CSV's empty cell), and a message with nothing in it is not written. The calibrations are
one message at the first epoch, and also the file's metadata record `gpsg_viz`, as the
Parquet export keeps them.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from gpsg_viz import __version__

if TYPE_CHECKING:
    import pyarrow as pa

METADATA_NAME = "gpsg_viz"  # the metadata record holding the calibrations, as JSON


@dataclass(frozen=True)
class Topic:
    """Columns of the table that belong together, as one topic (export.export_topics):
    (field, column) pairs; `once`: constant columns, sent at the first epoch only."""

    name: str
    fields: tuple[tuple[str, str], ...]
    once: bool = False


def _schema(topic: Topic, table: pa.Table) -> bytes:
    """The topic's JSON schema: a number (an integer for the flags and the epoch) per field."""
    import pyarrow as pa

    properties = {}
    for field, column in topic.fields:
        integer = pa.types.is_integer(table.schema.field(column).type)
        properties[field] = {
            "type": "integer" if integer else "number",
            "description": f"the export's column {column}",
        }
    document = {"title": topic.name, "type": "object", "properties": properties}
    return json.dumps(document, sort_keys=True).encode()


def _cells(values: list) -> list:
    """A column's values as JSON takes them: None where empty or not finite."""
    return [None if isinstance(v, float) and not math.isfinite(v) else v for v in values]


def _messages(topic: Topic, table: pa.Table) -> list[bytes | None]:
    """The topic's message per epoch (None: nothing to send), as `json.dumps` would write
    each: it writes numbers by their repr, so the text is made without it, a few times
    faster on a long log's million messages."""
    keys = [json.dumps(field) + ": " for field, _ in topic.fields]
    cells = [_cells(table.column(column).to_pylist()) for _, column in topic.fields]
    if topic.once:
        cells = [values[:1] for values in cells]
    out: list[bytes | None] = []
    for row in zip(*cells, strict=True):
        parts = [k + repr(v) for k, v in zip(keys, row, strict=True) if v is not None]
        out.append(("{" + ", ".join(parts) + "}").encode() if parts else None)
    return out


def write_mcap(path: Path | str, table: pa.Table, topics: Sequence[Topic], metadata: dict) -> None:
    """Write `table` to `path` as MCAP, a topic per entry of `topics` (see the module)."""
    from mcap.writer import Writer

    times_s = np.asarray(table.column("time_s").to_numpy(zero_copy_only=False), dtype=float)
    times_ns = [max(0, int(t)) for t in np.rint(times_s * 1e9).tolist()]
    with open(path, "wb") as handle:
        writer = Writer(handle)
        writer.start(profile="", library=f"gpsg-viz {__version__}")
        channels = []
        for topic in topics:
            schema = writer.register_schema(
                name=topic.name.strip("/").replace("/", "."),
                encoding="jsonschema",
                data=_schema(topic, table),
            )
            channel = writer.register_channel(
                topic=topic.name, message_encoding="json", schema_id=schema
            )
            channels.append((channel, _messages(topic, table)))
        writer.add_metadata(METADATA_NAME, {"json": json.dumps(metadata, sort_keys=True)})
        add = writer.add_message
        for epoch, time_ns in enumerate(times_ns):  # in time order, epoch by epoch
            for channel, messages in channels:
                data = messages[epoch] if epoch < len(messages) else None
                if data is not None:
                    add(
                        channel_id=channel,
                        log_time=time_ns,
                        publish_time=time_ns,
                        sequence=epoch,
                        data=data,
                    )
        writer.finish()
