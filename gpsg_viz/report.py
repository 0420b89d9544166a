"""What a replay reports: the `--metrics-json` document, the printed table, the /metrics table."""

from __future__ import annotations

import math

import numpy as np

from gpsg_viz import __version__
from gpsg_viz.method.metrics import OutageError
from gpsg_viz.method.replay import MethodResult, Replay
from gpsg_viz.method.scoring import OutageScore, ScoreSummary, summarise
from gpsg_viz.method.sweep import SweepResult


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


def _marks(values: dict[int, float]) -> dict[str, float | None]:
    return {f"{mark}s": _number(value) for mark, value in sorted(values.items())}


def score_json(score: OutageScore) -> dict:
    """One outage of one method: where it was and how far the method went wrong."""
    return {
        "start_s": _number(score.start_s),
        "duration_s": _number(score.duration_s),
        "start_epoch": score.start_epoch,
        "end_epoch": score.end_epoch,
        "rmse_kmh": _number(score.rmse_kmh),
        "max_abs_kmh": _number(score.max_abs_kmh),
        "end_abs_kmh": _number(score.end_abs_kmh),
        "speed_error_at_kmh": _marks(score.speed_error_at_kmh),
        "drift_m": _number(score.drift_m) if score.drift_m is not None else None,
        "drift_at_m": _marks(score.drift_at_m),
    }


def summary_json(summary: ScoreSummary | None) -> dict | None:
    """Mean and worst over all outages of one method."""
    if summary is None:
        return None
    return {
        "outages": summary.outages,
        "mean_speed_error_at_kmh": _marks(summary.mean_speed_error_at_kmh),
        "worst_speed_error_at_kmh": _marks(summary.worst_speed_error_at_kmh),
        "mean_rmse_kmh": _number(summary.mean_rmse_kmh),
        "worst_rmse_kmh": _number(summary.worst_rmse_kmh),
        "mean_drift_at_m": _marks(summary.mean_drift_at_m),
        "worst_drift_at_m": _marks(summary.worst_drift_at_m),
    }


def forward_json(replay: Replay) -> dict:
    """The forward axis used, and for `auto` how well it explains the GPS speed changes."""
    from gpsg_viz.method.orientation import axis_label

    block = {
        "mode": "given" if replay.forward is None else "auto",
        "label": axis_label(replay.forward_vector),
        "vector": [round(float(c), 4) for c in replay.forward_vector],
    }
    if replay.forward is not None:
        block |= {
            "correlation": _number(replay.forward.correlation),
            "reliable": replay.forward.reliable,
            "reason": replay.forward.reason,
        }
    return block


def grade_json(replay: Replay) -> dict:
    """Whether road grade was compensated, and its range over the log."""
    grade = replay.grade
    if grade is None or not np.isfinite(grade.grade).any():
        return {"compensated": False}
    values = grade.grade[np.isfinite(grade.grade)] * 100.0
    return {
        "compensated": True,
        "min_percent": _number(float(values.min())),
        "max_percent": _number(float(values.max())),
        "mean_abs_percent": _number(float(np.mean(np.abs(values)))),
    }


def lag_json(replay: Replay) -> dict:
    """How the applied lag was chosen: given, or estimated with its confidence."""
    if replay.lag is None:
        return {"mode": "given", "lag_s": _number(replay.gps_lag_s)}
    return {
        "mode": "auto",
        "lag_s": _number(replay.gps_lag_s),
        "estimate_s": _number(replay.lag.lag_s),
        "confidence": _number(replay.lag.confidence),
        "reliable": replay.lag.reliable,
        "reason": replay.lag.reason,
    }


def metrics_document(
    replay: Replay, input_path: str, sha256: str, log_format: str, swept: SweepResult | None = None
) -> dict:
    """The `--metrics-json` document (keys are an interface: scripts read them)."""
    document = {
        "tool": {"name": "gpsg-viz", "version": __version__},
        "input": {"path": input_path, "sha256": sha256, "format": log_format},
        "epochs": replay.inputs.n,
        "start_epoch": replay.inputs.start,
        "bias_counts": _number(replay.bias.counts),
        "gps_lag_s": _number(replay.gps_lag_s),
        "gps_lag": lag_json(replay),
        "forward": forward_json(replay),
        "grade": grade_json(replay),
        "config": replay.config.to_dict(),
        "warnings": list(replay.warnings),
        "methods": {
            name: {
                "corrections": result.trace.corrections,
                "predicted": result.trace.predicted,
                "outage": outage_json(result),
                "outages": [score_json(score) for score in result.scores],
                "outages_no_prediction": [score_json(s) for s in result.scores_no_prediction],
                "summary": summary_json(summarise(list(result.scores))),
            }
            for name, result in replay.methods.items()
        },
    }
    if swept is not None:
        document["sweep"] = sweep_json(swept)
    return document


def _cell(error: OutageError | None, field: str) -> str:
    return "-" if error is None else f"{getattr(error, field):.2f}"


def _mark_cell(summary: ScoreSummary | None, field: str, mark: int) -> str:
    value = None if summary is None else getattr(summary, field).get(mark)
    return "-" if value is None or not math.isfinite(value) else f"{value:.2f}"


def summary_rows(replay: Replay) -> tuple[list[str], list[list[str]]]:
    """Header and rows of the per-method summary, shared by the terminal and the recording."""
    has_outage = bool(replay.inputs.outage.any())
    header = ["method", "corrections", "predicted"]
    if has_outage:
        header += ["outage RMSE", "max abs", "end abs", "RMSE w/o pred."]
        header += ["err@10s", "err@30s", "drift@30s m"]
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
            summary = summarise(list(result.scores))
            row += [
                _mark_cell(summary, "mean_speed_error_at_kmh", 10),
                _mark_cell(summary, "mean_speed_error_at_kmh", 30),
                _mark_cell(summary, "mean_drift_at_m", 30),
            ]
        rows.append(row)
    return header, rows


def markdown_table(replay: Replay, swept: SweepResult | None = None) -> str:
    """The /metrics document: the summary table, errors in km/h against the withheld GPS."""
    tables = [markdown(*summary_rows(replay))]
    if swept is not None:
        tables.append(
            f"**Outage sweep**: {len(swept.windows)} windows, each replayed alone; "
            "speed errors in km/h, drift in m\n\n" + markdown(*sweep_rows(swept))
        )
    forward = forward_json(replay)
    fit = f", r = {forward['correlation']:.2f}" if forward.get("correlation") is not None else ""
    notes = [
        f"forward axis {forward['label']} ({forward['mode']}{fit}), "
        f"bias {replay.bias.counts:+.3f} counts, GPS lag {replay.gps_lag_s:.2f} s"
        f"{' (estimated)' if replay.lag is not None else ''}, "
        f"start epoch {replay.inputs.start}",
    ]
    if replay.inputs.outage.any():
        notes.append("errors in km/h against the withheld GPS speed, over the outage epochs")
    return "\n\n".join(tables + notes) + "\n"


def sweep_json(result: SweepResult) -> dict:
    """The `sweep` block of the metrics: windows, and per method the summary and each outage."""
    return {
        "windows_s": [[_number(s), _number(e)] for s, e in result.windows],
        "methods": {
            name: {
                "summary": summary_json(method.summary),
                "summary_no_prediction": summary_json(method.summary_no_prediction),
                "outages": [score_json(score) for score in method.scores],
            }
            for name, method in result.methods.items()
        },
    }


def _at(values: dict[int, float], mark: int) -> str:
    value = values.get(mark)
    return "-" if value is None or not math.isfinite(value) else f"{value:.2f}"


def sweep_rows(result: SweepResult) -> tuple[list[str], list[list[str]]]:
    """Per method over all swept outages: mean and worst speed error at 10 s and 30 s, drift."""
    header = [
        "method",
        "outages",
        "mean@10s",
        "worst@10s",
        "mean@30s",
        "worst@30s",
        "drift@30s m",
        "worst drift m",
        "mean@30s w/o pred.",
    ]
    rows = []
    for name, method in result.methods.items():
        summary, bare = method.summary, method.summary_no_prediction
        if summary is None:
            rows.append([name, "0", *["-"] * (len(header) - 2)])
            continue
        rows.append(
            [
                name,
                str(summary.outages),
                _at(summary.mean_speed_error_at_kmh, 10),
                _at(summary.worst_speed_error_at_kmh, 10),
                _at(summary.mean_speed_error_at_kmh, 30),
                _at(summary.worst_speed_error_at_kmh, 30),
                _at(summary.mean_drift_at_m, 30),
                _at(summary.worst_drift_at_m, 30),
                "-" if bare is None else _at(bare.mean_speed_error_at_kmh, 30),
            ]
        )
    return header, rows


def markdown(header: list[str], rows: list[list[str]]) -> str:
    """A markdown table (for the recording's documents)."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return "\n".join(lines + ["| " + " | ".join(row) + " |" for row in rows])


def text_table(header: list[str], rows: list[list[str]]) -> str:
    """A right-aligned plain-text table for the terminal."""
    widths = [max(len(str(c)) for c in column) for column in zip(header, *rows, strict=True)]
    return "\n".join(
        "  ".join(str(c).rjust(w) for c, w in zip(row, widths, strict=True))
        for row in [header, *rows]
    )


def ranking(replay: Replay, swept: SweepResult | None = None, mark_s: int = 30) -> list[dict]:
    """Methods from best to worst by mean speed error `mark_s` s into the outages.

    Ties (to 0.01 km/h) are broken by the mean position drift at the same mark.
    The sweep's scores are used when there is one, else the replay's own outages.
    Methods without a score at the mark are left out.
    """
    if swept is not None:
        summaries = {name: method.summary for name, method in swept.methods.items()}
    else:
        summaries = {name: summarise(list(r.scores)) for name, r in replay.methods.items()}
    entries = []
    for name, summary in summaries.items():
        error = None if summary is None else summary.mean_speed_error_at_kmh.get(mark_s)
        if error is None or not math.isfinite(error):
            continue
        drift = summary.mean_drift_at_m.get(mark_s)
        entries.append(
            {
                "method": name,
                "speed_error_kmh": _number(error),
                "drift_m": None if drift is None else _number(drift),
            }
        )
    entries.sort(
        key=lambda e: (
            round(e["speed_error_kmh"], 2),
            math.inf if e["drift_m"] is None else e["drift_m"],
        )
    )
    return entries


def ranking_line(entries: list[dict], mark_s: int = 30) -> str:
    """`best: kf (1.87 km/h at 30 s, 25.3 m); hold 2.10 km/h is the baseline`."""
    if not entries:
        return f"no method has a score {mark_s} s into an outage"

    def describe(entry: dict) -> str:
        drift = entry["drift_m"]
        where = "" if drift is None else f", drift {drift:.1f} m"
        return f"{entry['speed_error_kmh']:.2f} km/h{where}"

    best = entries[0]
    line = f"best at {mark_s} s into the outages: {best['method']} ({describe(best)})"
    hold = next((e for e in entries if e["method"] == "hold"), None)
    if hold is not None and hold is not best:
        line += f"; baseline hold: {describe(hold)}"
    return line
