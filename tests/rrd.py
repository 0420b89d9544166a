"""Reading a saved .rrd back in tests: entity values by timeline, as numpy arrays."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
from rerun.chunk import RrdReader


def entities(path: Path) -> set[str]:
    """Every entity path in the recording (static and temporal)."""
    summary = str(RrdReader(str(path)).store().summary())
    return {line.split(" ", 1)[0] for line in summary.splitlines() if line.startswith("/")}


def _batches(path: Path, entity: str, component: str | None, static: bool) -> list[pa.RecordBatch]:
    stream = (
        RrdReader(str(path)).stream().filter(content=entity, is_static=static, components=component)
    )
    return [chunk.to_record_batch() for chunk in stream]


def scalars(path: Path, entity: str, timeline: str = "epoch") -> tuple[np.ndarray, np.ndarray]:
    """(timeline values, scalars) of a Scalars entity, sorted by time; several series -> 2-D."""
    times, values = [], []
    for batch in _batches(path, entity, "Scalars:scalars", static=False):
        column = batch.column("Scalars:scalars")
        rows = [np.asarray(v.as_py(), dtype=np.float64) for v in column]
        values.extend(rows)
        raw = batch.column(timeline)
        times.extend(
            np.asarray(raw.cast(pa.int64()) if pa.types.is_duration(raw.type) else raw).tolist()
        )
    order = np.argsort(np.asarray(times, dtype=np.int64), kind="stable")
    stacked = np.array(values, dtype=np.float64)[order]
    if stacked.ndim == 2 and stacked.shape[1] == 1:
        stacked = stacked[:, 0]
    return np.asarray(times, dtype=np.int64)[order], stacked


def texts(path: Path, entity: str, component: str, static: bool = False) -> list[str]:
    """The strings of a text component (TextLog:text, TextDocument:text, ...)."""
    out: list[str] = []
    for batch in _batches(path, entity, component, static=static):
        flat = pc.list_flatten(batch.column(component))
        out.extend(str(v) for v in flat.to_pylist())
    return out


def property_values(path: Path, name: str = "tool") -> dict[str, str]:
    """The recording properties logged under /__properties/<name>."""
    return static_values(path, f"/__properties/{name}")


def static_values(path: Path, entity: str) -> dict:
    """The static values of an entity (its AnyValues and archetypes' components), by name."""
    result: dict = {}
    for batch in _batches(path, entity, None, static=True):
        for field in batch.schema.names:
            if field.startswith("rerun."):
                continue
            value = batch.column(field).to_pylist()[0]
            result[field] = value[0] if isinstance(value, list) and value else value
    return result


def clears(path: Path, entity: str, timeline: str = "epoch") -> list[int]:
    """The times (sorted) at which `entity` was cleared (a line break, a position ended)."""
    times: list[int] = []
    for batch in _batches(path, entity, "Clear:is_recursive", static=False):
        raw = batch.column(timeline)
        values = raw.cast(pa.int64()) if pa.types.is_duration(raw.type) else raw
        present = pc.is_valid(batch.column("Clear:is_recursive"))
        times.extend(np.asarray(values.filter(present)).tolist())
    return sorted(times)
