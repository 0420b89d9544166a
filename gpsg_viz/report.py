"""What a replay reports: the `--metrics-json` document, the printed table, the /metrics table."""

from __future__ import annotations

import math

from gpsg_viz import __version__
from gpsg_viz.method.metrics import OutageError
from gpsg_viz.method.replay import MethodResult, Replay


def _number(value: float) -> float | None:
    return None if value is None or not math.isfinite(value) else round(float(value), 4)


def outage_json(result: MethodResult) -> dict | None:
    """The outage block of one method, or None when nothing was scored."""
    scored, bare = result.outage, result.outage_no_prediction
    if scored is None:
        return None
    block = {
        "rmse_kmh": _number(scored.rmse_kmh),
        "max_abs_kmh": _number(scored.max_abs_kmh),
        "end_abs_kmh": _number(scored.end_abs_kmh),
        "epochs": scored.epochs,
    }
    if bare is not None:
        block |= {
            "rmse_kmh_no_prediction": _number(bare.rmse_kmh),
            "max_abs_kmh_no_prediction": _number(bare.max_abs_kmh),
            "end_abs_kmh_no_prediction": _number(bare.end_abs_kmh),
        }
    return block


def metrics_document(replay: Replay, input_path: str, sha256: str, log_format: str) -> dict:
    """The `--metrics-json` document (keys are an interface: scripts read them)."""
    return {
        "tool": {"name": "gpsg-viz", "version": __version__},
        "input": {"path": input_path, "sha256": sha256, "format": log_format},
        "epochs": replay.inputs.n,
        "start_epoch": replay.inputs.start,
        "bias_counts": _number(replay.bias.counts),
        "gps_lag_s": _number(replay.config.gps_lag_s),
        "config": replay.config.to_dict(),
        "warnings": list(replay.warnings),
        "methods": {
            name: {
                "corrections": result.trace.corrections,
                "predicted": result.trace.predicted,
                "outage": outage_json(result),
            }
            for name, result in replay.methods.items()
        },
    }


def _cell(error: OutageError | None, field: str) -> str:
    return "-" if error is None else f"{getattr(error, field):.2f}"


def summary_rows(replay: Replay) -> tuple[list[str], list[list[str]]]:
    """Header and rows of the per-method summary, shared by the terminal and the recording."""
    has_outage = bool(replay.inputs.outage.any())
    header = ["method", "corrections", "predicted"]
    if has_outage:
        header += ["outage RMSE", "max abs", "end abs", "RMSE w/o pred."]
    rows = []
    for name, result in replay.methods.items():
        row = [name, str(len(result.trace.corrections)), str(len(result.trace.predicted))]
        if has_outage:
            row += [
                _cell(result.outage, "rmse_kmh"),
                _cell(result.outage, "max_abs_kmh"),
                _cell(result.outage, "end_abs_kmh"),
                _cell(result.outage_no_prediction, "rmse_kmh"),
            ]
        rows.append(row)
    return header, rows


def markdown_table(replay: Replay) -> str:
    """The /metrics document: the summary table, errors in km/h against the withheld GPS."""
    header, rows = summary_rows(replay)
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    notes = [
        f"bias {replay.bias.counts:+.3f} counts, GPS lag {replay.config.gps_lag_s:g} s, "
        f"start epoch {replay.inputs.start}",
    ]
    if replay.inputs.outage.any():
        notes.append("errors in km/h against the withheld GPS speed, over the outage epochs")
    return "\n".join(lines) + "\n\n" + "\n\n".join(notes) + "\n"
