"""Task results -> one table, the same bytes whatever the workers or the order they finished in.

Rows are built from the per-log documents alone (a reused result and a fresh one give
the same row), sorted by (log, configuration, method), with no timing in them.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from itertools import groupby
from pathlib import Path

from gpsg_viz.atomic import atomic_output
from gpsg_viz.redact import redact

from .plan import Configuration
from .results import OK, TaskResult

# (column, arrow type name): the table's interface, in its order
COLUMNS: tuple[tuple[str, str], ...] = (
    ("log", "string"),
    ("sha256", "string"),
    ("format", "string"),
    ("duration_s", "float64"),
    ("configuration", "string"),
    ("outage_every_s", "float64"),
    ("outage_length_s", "float64"),
    ("method", "string"),
    ("status", "string"),
    ("message", "string"),
    ("outages", "int64"),
    ("end_abs_kmh_mean", "float64"),
    ("end_abs_kmh_worst", "float64"),
    ("err10_kmh_mean", "float64"),
    ("err30_kmh_mean", "float64"),
    ("err30_kmh_worst", "float64"),
    ("rmse_kmh_mean", "float64"),
    ("drift30_m_mean", "float64"),
    ("drift30_m_worst", "float64"),
    ("rank", "int64"),
)
BASELINE = "hold"


def summaries(document: dict) -> dict[str, dict | None]:
    """Each method's summary over the outages that were scored: the sweep's when there is one."""
    if document.get("sweep") is not None:
        return {name: m["summary"] for name, m in document["sweep"]["methods"].items()}
    return {name: m["summary"] for name, m in document["methods"].items()}


def rows(result: TaskResult, configuration: Configuration | None) -> list[dict]:
    """The result's rows: one per method, or one (no method) saying why the log was not scored."""
    every, length = (
        configuration.sweep if configuration is not None and configuration.sweep else (None, None)
    )
    common = {
        "log": redact(result.source),  # as every output names it: credentials masked
        "sha256": result.sha256,
        "format": result.log_format,
        "duration_s": result.duration_s,
        "configuration": result.configuration,
        "outage_every_s": every,
        "outage_length_s": length,
        "status": result.status,
        "message": redact(result.message),
    }
    if result.status != OK or result.document is None:
        return [{**dict.fromkeys(name for name, _ in COLUMNS), **common, "method": ""}]
    ranks = {entry["method"]: entry["rank"] for entry in result.document.get("ranking", [])}
    found = []
    for method, summary in sorted(summaries(result.document).items()):
        row = {**common, "method": method, "rank": ranks.get(method)}
        row |= _scores(summary)
        found.append(row)
    return found


def _scores(summary: dict | None) -> dict:
    if summary is None:
        return {"outages": 0}
    return {
        "outages": summary["outages"],
        "end_abs_kmh_mean": summary["mean_end_abs_kmh"],
        "end_abs_kmh_worst": summary["worst_end_abs_kmh"],
        "err10_kmh_mean": summary["mean_speed_error_at_kmh"].get("10s"),
        "err30_kmh_mean": summary["mean_speed_error_at_kmh"].get("30s"),
        "err30_kmh_worst": summary["worst_speed_error_at_kmh"].get("30s"),
        "rmse_kmh_mean": summary["mean_rmse_kmh"],
        "drift30_m_mean": summary["mean_drift_at_m"].get("30s"),
        "drift30_m_worst": summary["worst_drift_at_m"].get("30s"),
    }


def all_rows(
    results: Iterable[TaskResult], configurations: Mapping[str, Configuration]
) -> list[dict]:
    """Every row, sorted: the order of the table whatever order the results came in. A result
    that came back without its document brings its rows, made by `rows` where it was."""
    found = [
        row
        for r in results
        for row in (r.rows if r.rows is not None else rows(r, configurations.get(r.configuration)))
    ]
    found.sort(key=lambda row: (row["log"], row["configuration"], row["method"]))
    return found


def table(found: list[dict]):
    """The rows as a pyarrow Table with the declared column types."""
    import pyarrow as pa

    schema = pa.schema([(name, getattr(pa, kind)()) for name, kind in COLUMNS])
    return pa.Table.from_pylist(
        [{name: row.get(name) for name, _ in COLUMNS} for row in found], schema=schema
    )


def write_tables(found: list[dict], out_dir: Path) -> list[Path]:
    """DIR/fleet.parquet and DIR/fleet.csv, each written atomically."""
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    data = table(found)
    parquet, csv = out_dir / "fleet.parquet", out_dir / "fleet.csv"
    with atomic_output(parquet) as temporary:
        pq.write_table(data, temporary)
    with atomic_output(csv) as temporary:
        pacsv.write_csv(data, temporary)
    return [parquet, csv]


def _weighted(rows_: list[dict], column: str) -> float | None:
    pairs = [(r[column], r["outages"]) for r in rows_ if r.get(column) is not None and r["outages"]]
    total = sum(n for _, n in pairs)
    return sum(v * n for v, n in pairs) / total if total else None


def _fmt(value: float | None) -> str:
    return "-" if value is None or not math.isfinite(value) else f"{value:.2f}"


def fleet_tables(found: list[dict]) -> list[tuple[str, list[str], list[list[str]]]]:
    """Per configuration: a title, and per method its errors over every log's outages with
    the baseline's beside it (`hold`, on the same logs), and on how many logs it beat it."""
    tables = []
    by_configuration = sorted(found, key=lambda r: (r["configuration"], r["method"], r["log"]))
    for key, group in groupby(by_configuration, key=lambda r: r["configuration"]):
        group = list(group)
        ok = [r for r in group if r["status"] == OK]
        logs = sorted({r["log"] for r in ok})
        errors = sorted({r["log"] for r in group if r["status"] != OK})
        hold = {r["log"]: r for r in ok if r["method"] == BASELINE}
        header = [
            "method",
            "logs",
            "outages",
            "end mean",
            "end worst",
            "err@30s",
            "RMSE",
            "drift@30s m",
            f"{BASELINE} end mean",
            f"beats {BASELINE}",
        ]
        body = []
        for method, mine in groupby(ok, key=lambda r: r["method"]):
            mine = [r for r in mine if r["outages"]]
            if not mine:
                continue
            worst = [r["end_abs_kmh_worst"] for r in mine if r["end_abs_kmh_worst"] is not None]
            paired = [r for r in mine if r["log"] in hold]
            beats = sum(
                1
                for r in paired
                if None not in (r["end_abs_kmh_mean"], hold[r["log"]]["end_abs_kmh_mean"])
                and r["end_abs_kmh_mean"] < hold[r["log"]]["end_abs_kmh_mean"]
            )
            body.append(
                [
                    method,
                    str(len(mine)),
                    str(sum(r["outages"] for r in mine)),
                    _fmt(_weighted(mine, "end_abs_kmh_mean")),
                    _fmt(max(worst) if worst else None),
                    _fmt(_weighted(mine, "err30_kmh_mean")),
                    _fmt(_weighted(mine, "rmse_kmh_mean")),
                    _fmt(_weighted(mine, "drift30_m_mean")),
                    _fmt(_weighted([hold[r["log"]] for r in paired], "end_abs_kmh_mean")),
                    "-" if method == BASELINE or not paired else f"{beats}/{len(paired)}",
                ]
            )
        title = f"== {key}: {len(logs)} logs scored" + (
            f", {len(errors)} not scored" if errors else ""
        )
        tables.append((title, header, body))
    return tables
