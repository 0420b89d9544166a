"""The run's header: what was run on what, and every value a rerun needs, as resolved.

Shown as the /header document (open by default, in the manner of PX4 Flight
Review's header table) and stored in the recording's properties, where the
configuration alone says `null` for every `auto`.
"""

from __future__ import annotations

import json
import shlex
from dataclasses import dataclass, field

from gpsg_viz import __version__
from gpsg_viz.config import format_outage
from gpsg_viz.logs.model import Log
from gpsg_viz.pipeline.replay import Replay
from gpsg_viz.pipeline.sweep import SweepResult
from gpsg_viz.redact import redact
from gpsg_viz.replay_report import (
    bias_json,
    filter_axis_text,
    forward_json,
    grade_json,
    lag_json,
    reference_summary,
)

# what the rows of the metrics table mean, in the order the table has them
METRIC_NOTES = (
    ("corrections", "resets of the speed to GPS (VD, AD or the filter's gate override)"),
    ("predicted", "virtual SOG set at predicted points inside outages"),
    ("outage RMSE", "against the withheld GPS speed over the outage epochs"),
    ("max abs, end abs", "the largest error in the outages, and the error at their last epoch"),
    ("RMSE w/o pred.", "the same method with no prediction"),
    ("err@10s, err@30s", "speed error 10 and 30 s into each outage, mean over the outages"),
    ("drift@30s", "dead-reckoned position against the withheld fix 30 s in, mean"),
)


@dataclass(frozen=True)
class RunInfo:
    """What the command line knew that the replay does not: how it was called, on what."""

    argv: tuple[str, ...] = ()  # as the user typed it, program name first
    input_name: str = ""
    sha256: str = ""
    reader_options: dict = field(default_factory=dict)
    sweep: tuple[float, float] | None = None  # --outage-every, --outage-length
    sweep_window: int | None = None  # --sweep-window: the window (from 1) the replay withheld

    @property
    def shown_argv(self) -> list[str]:
        """The arguments as a recording keeps them: credentials in URLs masked (a recording is
        attached to reports; `--connect rerun+http://user:secret@host/proxy` must not be)."""
        return [redact(arg) for arg in self.argv]

    @property
    def command_line(self) -> str:
        return shlex.join(self.shown_argv)


def _requested(value: object) -> str:
    return "auto" if value is None else str(value)


def _calibrated(replay: Replay) -> str:
    """When the calibration used was refitted (calibration/online.py), in words."""
    at = replay.calibrated_at_s
    if at is None:
        return "the prior: given values, else the log's axis, lag 0, bias 0 (no data yet)"
    which = "in force when the first outage began" if replay.inputs.outage.any() else "the last"
    return f"refitted at {at:g} s from the log before it ({which})"


def _standstill(replay: Replay) -> str:
    """The stop detector's threshold and why it is what it is (or why it is off)."""
    found = replay.standstill
    if found is None:
        return "not known"
    if not found.on:
        return found.reason
    return f"{found.threshold_counts:.2f} counts: {found.reason}; {int(found.mask.sum())} epochs"


def resolved(replay: Replay) -> dict[str, str | float]:
    """The calibrations as used, beside what was asked for (the config stores `auto` as
    null): enough to rerun with every value fixed."""
    config = replay.config
    forward = forward_json(replay)
    return {
        "bias_counts": float(replay.bias.counts),
        "bias_requested": _requested(config.bias_counts),
        "gps_lag_s": float(replay.gps_lag_s),
        "gps_lag_requested": _requested(config.gps_lag_s),
        "forward_axis": forward["label"],
        "forward_vector": ",".join(f"{c:.4f}" for c in forward["vector"]),
        "forward_requested": config.forward_axis or "the log's",
        "grade": replay.grade_mode,
        "grade_requested": config.grade,
        "start_epoch": int(replay.inputs.start),
        "calibration_refitted_at_s": -1.0
        if replay.calibrated_at_s is None
        else float(replay.calibrated_at_s),
    }


def properties(
    run: RunInfo, replay: Replay, swept: SweepResult | None = None
) -> dict[str, str | float]:
    """The `/__properties/run` fields: how to run it again, with the resolved values; with a
    sweep its period, length and windows, and the window recorded (with its `--outage`)."""
    fields: dict[str, str | float] = {
        "command_line": run.command_line,
        "argv": json.dumps(run.shown_argv),
        "reader_options": json.dumps(run.reader_options, sort_keys=True),
        **resolved(replay),
    }
    if run.sweep is not None:
        fields["sweep_every_s"], fields["sweep_length_s"] = run.sweep
    if swept is not None:
        fields["sweep_windows"] = len(swept.windows)
    if run.sweep_window is not None:
        fields["sweep_window"] = run.sweep_window
        fields["sweep_window_outage"] = format_outage(replay.config.outages[0])
    return fields


def _sweep(run: RunInfo, replay: Replay, swept: SweepResult) -> str:
    """The header's sweep row: its windows, and the one recorded."""
    text = f"{len(swept.windows)} windows"
    if run.sweep is not None:
        text += f" of {run.sweep[1]:g} s every {run.sweep[0]:g} s"
    text += ", each replayed alone (tab Metrics); recorded: "
    if run.sweep_window is None:
        return text + "none (--sweep-window N records window N)"
    outage = format_outage(replay.config.outages[0])
    return text + f"window {run.sweep_window} (the same as --outage {outage})"


def _outages(replay: Replay, sweep_window: int | None = None) -> str:
    windows = replay.config.outages
    if not windows:
        return "none"
    text = ", ".join(
        f"{w.start_s:g}-{'end' if w.end_s is None else f'{w.end_s:g}'} s" for w in windows
    )
    return text if sweep_window is None else f"{text} (sweep window {sweep_window})"


def _plain(text: str) -> str:
    """Text shown as typed in markdown: its emphasis and link characters escaped."""
    return "".join("\\" + c if c in "\\`*_[]<>#" else c for c in text)


def _cell(text: object) -> str:
    """A table cell's text: pipes and line breaks would end the cell."""
    return str(text).replace("|", "\\|").replace("\n", " ")


def header_markdown(
    run: RunInfo, log: Log, replay: Replay, swept: SweepResult | None = None
) -> str:
    """The /header document: a two-column table, then what the metrics' rows mean."""
    bias, lag, forward, grade = (
        bias_json(replay),
        lag_json(replay),
        forward_json(replay),
        grade_json(replay),
    )
    config = replay.config
    inputs = replay.inputs
    bias_text = f"{bias['counts']:+.3f} counts ({bias['how']}"
    if bias.get("sigma_counts") is not None:
        bias_text += f", sigma {bias['sigma_counts']:.3f}"
    if bias.get("first_epoch") is not None:
        bias_text += f", epochs {bias['first_epoch']}-{bias['last_epoch']}"
    bias_text += f"); asked: {_requested(config.bias_counts)}"
    lag_text = f"{replay.gps_lag_s:.2f} s ({lag['mode']}"
    if lag.get("confidence") is not None:
        lag_text += f", confidence {lag['confidence']:.2f}"
    if lag.get("reason"):
        lag_text += f", {lag['reason']}"
    if lag.get("kept_from_s") is not None:
        lag_text += f", kept from the refit at {lag['kept_from_s']:.0f} s: none clear since"
    lag_text += f"); asked: {_requested(config.gps_lag_s)}"
    fit = forward.get("correlation")
    forward_text = f"{forward['label']} ({forward['mode']}"
    forward_text += f", r = {fit:.2f})" if fit is not None else ")"
    forward_text += f"; asked: {config.forward_axis or 'the log' + chr(39) + 's'}"
    if own := filter_axis_text(replay):
        forward_text += f"; {own}"
    grade_text = f"{replay.grade_mode}; asked: {config.grade}"
    if grade.get("min_percent") is not None:
        grade_text += f"; {grade['min_percent']:.1f} to {grade['max_percent']:.1f} %"
    if grade.get("source") == "gyro" and grade.get("bias_deg_s") is not None:
        sigma = grade.get("bias_sigma_deg_s")
        spread = f" +- {sigma:.3f}" if sigma is not None else ""
        grade_text = (
            f"gyro, the filter's; asked: {config.grade}; its bias {grade['bias_deg_s']:+.3f}"
            f"{spread} deg/s ({grade['bias_how']})"
        )
    duration = float(inputs.time_s[-1]) if inputs.n else 0.0
    rows = [
        ("tool", f"gpsg-viz {__version__}"),
        ("input", f"{run.input_name} ({log.format})"),
        ("SHA-256", f"`{run.sha256}`"),
        ("epochs", f"{inputs.n} over {duration:.1f} s; methods from epoch {inputs.start}"),
        ("methods", ", ".join(m.name for m in config.all_methods)),
        ("GPS withheld", _outages(replay, run.sweep_window)),
        *([("outage sweep", _sweep(run, replay, swept))] if swept is not None else []),
        ("calibration", _calibrated(replay)),
        ("bias", bias_text),
        ("GPS lag", lag_text),
        ("forward axis", forward_text),
        ("road grade", grade_text),
        *(
            [("reference", aligned.removeprefix("reference "))]
            if (aligned := reference_summary(replay))
            else []
        ),
        ("standstill", _standstill(replay)),
        ("prediction", "on" if config.predict else "off (--no-predict)"),
        ("reader options", json.dumps(run.reader_options, sort_keys=True) or "{}"),
        ("skipped lines", f"{len(log.diagnostics)} of {log.lines_read} (tab Diagnostics)"),
        ("warnings", "; ".join(replay.warnings) or "none"),
    ]
    # the command line as a paragraph: a table cell would not wrap it
    command = _plain(run.command_line) if run.argv else "(a library call, no command line)"
    lines = [f"**command**: {command}", "", "| run | |", "|---|---|"]
    lines += [f"| {name} | {_cell(value)} |" for name, value in rows]
    lines += ["", "**Metrics** (tab): one column per method; errors in km/h, drift in m", ""]
    lines += [f"- **{name}**: {meaning}" for name, meaning in METRIC_NOTES]
    return "\n".join(lines) + "\n"
