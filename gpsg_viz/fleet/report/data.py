"""A fleet output folder read back into what the report shows, without replaying anything.

The table (fleet.parquet) says which (log, configuration) pairs count; the per-log JSON
gives each outage's errors; run.json and worst/worst.json the run and its worst windows.
A per-log JSON the table does not name (left by an earlier run with other options) is
ignored, so the page always agrees with fleet.csv.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gpsg_viz.errors import GpsgError

from ..merge import BASELINE
from ..results import OK
from ..worst import NOT_RANKED


@dataclass
class Outages:
    """One configuration's outages over every log: per method, each outage's errors."""

    key: str
    every_s: float | None
    length_s: float | None
    end_abs_kmh: dict[str, list[float]] = field(default_factory=dict)
    # per method, per mark ("10s"): the error that far into each outage
    at_kmh: dict[str, dict[str, list[float]]] = field(default_factory=dict)
    # per method, the error at every second into each outage: row an outage, column s - 1
    # s s in (NaN past its length or where it has no value); empty for documents of a
    # version that did not write it
    by_s_kmh: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def seconds(self) -> int | None:
        """The seconds an outage of this configuration lasts (None: the --outage windows, of
        their own lengths): the curve stops there, where every outage still counts."""
        if not self.length_s:
            return None
        return math.floor(self.length_s + 1e-6)

    @property
    def count(self) -> int:
        return len(self.end_abs_kmh.get(BASELINE, next(iter(self.end_abs_kmh.values()), [])))


@dataclass(frozen=True)
class LogScore:
    """How hard one log was: its best method's mean end error against hold's."""

    log: str
    configuration: str
    best_method: str
    best_kmh: float
    hold_kmh: float


@dataclass(frozen=True)
class Worst:
    """One recorded worst window: worst.json's entry, and every method's end error in it."""

    file: str
    log: str
    configuration: str
    start_s: float
    picks: tuple[dict, ...]
    end_abs_kmh: dict[str, float]
    recorded: bool


@dataclass
class ReportData:
    run: dict
    rows: list[dict]
    configurations: list[Outages]
    logs: list[LogScore]
    worst: list[Worst]
    failures: list[tuple[str, list[str]]]  # (message without the log's name, the logs)


def _json(path: Path) -> object | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def _read_rows(out_dir: Path) -> list[dict]:
    import pyarrow as pa
    import pyarrow.parquet as pq

    table_path = out_dir / "fleet.parquet"
    if not out_dir.is_dir() or not table_path.is_file():
        raise GpsgError("is not a fleet output (no fleet.parquet in it)", out_dir)
    try:
        rows = pq.read_table(table_path).to_pylist()
    except (OSError, pa.ArrowException) as exc:
        raise GpsgError(f"cannot read the fleet table: {exc}", table_path) from None
    if rows and not {"log", "configuration", "method", "status"} <= set(rows[0]):
        raise GpsgError("is not a fleet table (no log, configuration, method, status)", table_path)
    for row in rows:  # the keys are sorted on: a null among them is an empty string
        for name in ("log", "configuration", "method", "status", "message"):
            row[name] = row.get(name) or ""
    return rows


def _outages(document: dict) -> dict[str, list[dict]]:
    scored = document.get("sweep") or document
    return {m: v.get("outages") or [] for m, v in (scored.get("methods") or {}).items()}


def _by_second(outages: list[dict], seconds: int | None) -> np.ndarray | None:
    """One log's outages' error at every second (those with an end error, as the rest of the
    page counts them), cut at `seconds`; None where the document has none."""
    rows = [
        o.get("speed_error_by_s_kmh")
        for o in outages
        if o.get("end_abs_kmh") is not None and isinstance(o.get("speed_error_by_s_kmh"), list)
    ]
    if not rows:
        return None
    width = seconds if seconds is not None else max(len(row) for row in rows)
    padded = [row[:width] + [None] * (width - len(row[:width])) for row in rows]
    try:
        return np.array(padded, dtype=np.float32).reshape(len(rows), width)
    except (TypeError, ValueError):  # a hand-edited document: its curve is left out
        return None


def _joined(blocks: list[np.ndarray]) -> np.ndarray:
    """Blocks of outages by second one under the other, NaN where one is shorter."""
    width = max(block.shape[1] for block in blocks)
    out = np.full((sum(block.shape[0] for block in blocks), width), np.nan, dtype=np.float32)
    row = 0
    for block in blocks:
        out[row : row + block.shape[0], : block.shape[1]] = block
        row += block.shape[0]
    return out


def _failures(rows: list[dict]) -> list[tuple[str, list[str]]]:
    """Logs not scored, grouped by their message with the log's own name taken off."""
    groups: dict[str, set[str]] = {}
    for row in rows:
        if row["status"] == OK:
            continue
        message = row.get("message") or "no message"
        prefix = f"{row['log']}: "
        reason = message[len(prefix) :] if message.startswith(prefix) else message
        groups.setdefault(reason, set()).add(row["log"])
    return sorted(((r, sorted(logs)) for r, logs in groups.items()), key=lambda g: -len(g[1]))


def _log_scores(rows: list[dict]) -> list[LogScore]:
    by_pair: dict[tuple[str, str], dict[str, float]] = {}
    for row in rows:
        if row["status"] == OK and row.get("end_abs_kmh_mean") is not None:
            pair = (row["log"], row["configuration"])
            by_pair.setdefault(pair, {})[row["method"]] = row["end_abs_kmh_mean"]
    scores = []
    for (log, configuration), errors in sorted(by_pair.items()):
        ranked = {m: e for m, e in errors.items() if m not in NOT_RANKED}
        if BASELINE not in errors or not ranked:
            continue
        best = min(sorted(ranked), key=ranked.__getitem__)
        scores.append(LogScore(log, configuration, best, ranked[best], errors[BASELINE]))
    return scores


def load_report_data(out_dir: Path) -> ReportData:
    """Everything the page needs from DIR; GpsgError when DIR is not a fleet output."""
    out_dir = Path(out_dir)
    rows = _read_rows(out_dir)
    run = _json(out_dir / "run.json")
    run = run if isinstance(run, dict) else {}
    wanted = {(r["log"], r["configuration"]) for r in rows if r["status"] == OK}
    configurations: dict[str, Outages] = {}
    for row in rows:
        if row["status"] == OK and row["configuration"] not in configurations:
            key = row["configuration"]
            configurations[key] = Outages(key, row["outage_every_s"], row["outage_length_s"])
    windows: dict[tuple[str, str, float], dict[str, float]] = {}
    curves: dict[str, dict[str, list[np.ndarray]]] = {}  # configuration -> method -> blocks
    for path in sorted((out_dir / "logs").glob("*.json")):
        if path.name.endswith(".meta.json"):
            continue
        document = _json(path)
        configuration = path.stem.rsplit("__", 1)[-1]
        if not isinstance(document, dict):
            continue
        source = (document.get("input") or {}).get("path")
        if (source, configuration) not in wanted:
            continue
        target = configurations[configuration]
        for method, outages in _outages(document).items():
            block = _by_second(outages, target.seconds)
            if block is not None:
                curves.setdefault(configuration, {}).setdefault(method, []).append(block)
            for outage in outages:
                end = outage.get("end_abs_kmh")
                if end is None:
                    continue
                target.end_abs_kmh.setdefault(method, []).append(end)
                windows.setdefault((source, configuration, outage["start_s"]), {})[method] = end
                marks = target.at_kmh.setdefault(method, {})
                for mark, error in (outage.get("speed_error_at_kmh") or {}).items():
                    if error is not None:
                        marks.setdefault(mark, []).append(error)
    for configuration, methods in curves.items():
        configurations[configuration].by_s_kmh = {
            method: _joined(blocks) for method, blocks in sorted(methods.items())
        }
    listed = _json(out_dir / "worst" / "worst.json")
    worst = [
        Worst(
            w["file"],
            w["log"],
            w["configuration"],
            w["start_s"],
            tuple(w.get("worst_for") or ()),
            windows.get((w["log"], w["configuration"], w["start_s"]), {}),
            (out_dir / "worst" / w["file"]).is_file(),
        )
        for w in (listed if isinstance(listed, list) else [])
        if isinstance(w, dict) and {"file", "log", "configuration", "start_s"} <= set(w)
    ]
    ordered = sorted(configurations.values(), key=lambda c: (c.length_s or 0, c.key))
    return ReportData(run, rows, ordered, _log_scores(rows), worst, _failures(rows))
