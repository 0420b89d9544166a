"""What a replay reports: the `--metrics-json` document, the printed table, the /metrics table."""

from __future__ import annotations

import datetime
import math
from collections.abc import Sequence

import numpy as np

from gpsg_viz import __version__
from gpsg_viz.calibration.orientation import LATERAL_WORDS, axis_label
from gpsg_viz.calibration.products import AXIS, BAROMETER, GYRO
from gpsg_viz.pipeline.replay import MethodResult, Replay
from gpsg_viz.pipeline.sweep import SweepResult
from gpsg_viz.scoring.columns import ScoreColumns, summarise
from gpsg_viz.scoring.metrics import OutageError
from gpsg_viz.scoring.outages import OutageScore, ScoreSummary
from gpsg_viz.scoring.paired import CONFIDENCE, PairedDifference, paired_differences, tied
from gpsg_viz.scoring.record_text import SCORE_KEYS, score_lines


def _number(value: float) -> float | None:
    return None if value is None or not math.isfinite(value) else round(float(value), 4)


_MARK_NAMES: dict[int, str] = {}  # 30 -> "30s": a sweep's document names marks 10^5 times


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


def _mark_name(mark: int) -> str:
    name = _MARK_NAMES.get(mark)
    if name is None:
        name = _MARK_NAMES[mark] = f"{mark}s"
    return name


def _marks(values: dict[int, float]) -> dict[str, float | None]:
    return {_mark_name(mark): _number(value) for mark, value in sorted(values.items())}


def score_records(scores: Sequence[OutageScore]) -> list[dict]:
    """Each outage of one method: where it was and how far the method went wrong. Made
    by column (a sweep writes one per window and method), each value as `_number` has it."""
    c = ScoreColumns.from_scores(scores)
    drift = zip(_numbers(c.drift_m), c.has_drift.tolist(), strict=True)
    values = (
        _numbers(c.start_s),
        _numbers(c.duration_s),
        c.start_epoch.tolist(),
        c.end_epoch.tolist(),
        _numbers(c.rmse_kmh),
        _numbers(c.max_abs_kmh),
        _numbers(c.end_abs_kmh),
        _mark_rows(c.marks_s, c.speed_error_at_kmh),
        [number if has else None for number, has in drift],
        _mark_rows(c.marks_s, c.drift_at_m),
        _second_rows(c.seconds, c.speed_error_by_s_kmh),
    )
    return [dict(zip(SCORE_KEYS, row, strict=True)) for row in zip(*values, strict=True)]


def _second_rows(seconds: np.ndarray, values: np.ndarray) -> list[list[float | None]]:
    """Each outage's error by second as a list (item s - 1: s s in; None: no value there)."""
    width = values.shape[1]
    numbers = _numbers(values) if width else []
    return [numbers[r * width : r * width + n] for r, n in enumerate(seconds.tolist())]


def _numbers(values: np.ndarray) -> list[float | None]:
    """`_number` of each value of an array (flattened): round(v, 4), or None.

    Python's round(v, 4) is the double nearest to v's correctly rounded 4-decimal value,
    k / 10^4; `rint(v * 10^4) / 10^4` is that same double whenever it finds the same k
    (a correctly rounded division of two exact doubles), which is certain unless v * 10^4
    lies within its rounding error of a half. Those few, and the huge, take round itself:
    the same numbers without a Python call per value (a sweep writes one per window,
    method and field; benchmarks/bench_sweep.py)."""
    flat = np.asarray(values, dtype=np.float64).ravel()
    with np.errstate(over="ignore", invalid="ignore"):  # inf and NaN go to round below
        scaled = flat * 1e4
        whole = np.rint(scaled)
        off_half = 0.5 - np.abs(scaled - whole)
        sure = (off_half > 4.0 * np.spacing(np.abs(scaled))) & (np.abs(scaled) < 2.0**52)
        out = (whole / 1e4).tolist()
    for i in np.flatnonzero(~sure).tolist():
        value = float(flat[i])
        out[i] = round(value, 4) if math.isfinite(value) else None
    return out


def _pairs(numbers: list[float | None]) -> list[list[float | None]]:
    """The numbers two by two (a sweep's windows, start and end)."""
    return [numbers[i : i + 2] for i in range(0, len(numbers), 2)]


def _mark_rows(marks: tuple[int, ...], values: np.ndarray) -> list[dict[str, float]]:
    """`_marks` of each row of a mark matrix (NaN: no value at that mark)."""
    names = [_mark_name(mark) for mark in marks]
    if not names:
        return [{} for _ in range(values.shape[0])]
    numbers, width = _numbers(values), len(names)
    rows = (numbers[r : r + width] for r in range(0, len(numbers), width))
    return [{name: v for name, v in zip(names, row, strict=True) if v is not None} for row in rows]


def summary_json(summary: ScoreSummary | None) -> dict | None:
    """Mean and worst over all outages of one method, each mean beside its count of outages
    (`*_outages`: those with a value there, of `outages`)."""
    if summary is None:
        return None
    return {
        "outages": summary.outages,
        "mean_speed_error_at_kmh": _marks(summary.mean_speed_error_at_kmh),
        "speed_error_at_outages": _counts(summary.speed_error_at_outages),
        "worst_speed_error_at_kmh": _marks(summary.worst_speed_error_at_kmh),
        "mean_end_abs_kmh": _number(summary.mean_end_abs_kmh),
        "end_abs_outages": summary.end_abs_outages,
        "worst_end_abs_kmh": _number(summary.worst_end_abs_kmh),
        "mean_rmse_kmh": _number(summary.mean_rmse_kmh),
        "rmse_outages": summary.rmse_outages,
        "worst_rmse_kmh": _number(summary.worst_rmse_kmh),
        "mean_drift_at_m": _marks(summary.mean_drift_at_m),
        "drift_at_outages": _counts(summary.drift_at_outages),
        "worst_drift_at_m": _marks(summary.worst_drift_at_m),
    }


def _counts(counts: dict[int, int]) -> dict[str, int]:
    return {_mark_name(mark): n for mark, n in sorted(counts.items())}


def forward_json(replay: Replay) -> dict:
    """The forward axis used, and for `auto` how well it explains the GPS speed changes."""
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
    rotation = replay.rotation
    if rotation is not None:  # the Kalman filter's own axis (calibrate.py, RotationCalibration)
        finite = bool(np.all(np.isfinite(rotation.vector)))
        block["filter"] = {
            "label": axis_label(rotation.vector) if finite else "none",
            "vector": [round(float(c), 4) for c in rotation.vector] if finite else None,
            "correlation": _number(rotation.correlation),
            "angle_sigma_deg": _number(rotation.angle_sigma_deg),
            "lateral": rotation.lateral or None,  # what gave the lateral acceleration
            "reason": rotation.reason,
            # from a stop without a fit, the filter integrates along each pull-away
            "pull_away": not finite,
            "mount_moves": [  # pull-aways turned from the fit, followed (pull_away.py)
                {"time_s": _number(move.time_s), "angle_deg": _number(move.angle_deg)}
                for move in _mount_moves(replay)
            ],
        }
    return block


def _mount_moves(replay: Replay) -> tuple:
    """The pull-aways the filter followed instead of its fitted axis (AxisFit.moves)."""
    axis = replay.products.get(AXIS)
    return getattr(axis, "moves", ()) if axis is not None else ()


def standstill_json(replay: Replay) -> dict | None:
    """How many epochs the vibration says the car stood, the detector's threshold, and
    why it is on or off (too few samples, a vibration that cannot tell stops apart)."""
    standstill = replay.standstill
    if standstill is None:
        return None
    return {
        "detector": "on" if standstill.on else "off",
        "reason": standstill.reason,
        "epochs": int(standstill.mask.sum()),
        "fraction": _number(float(standstill.mask.mean())) if standstill.mask.size else None,
        "threshold_counts": _number(standstill.threshold_counts),
    }


def grade_json(replay: Replay) -> dict:
    """Whether road grade was compensated, from what, and its range over the log; for the
    barometer, its delay, cabin coefficient and noise as calibrated (NaN: not known); for
    the gyroscope, its bias about the lateral axis, how it was found and the history's
    check (the Kalman filter's grade: the thesis's methods take none from either)."""
    if replay.grade_mode == "gyro":
        gyro = replay.products.get(GYRO)
        return {
            "compensated": True,
            "source": "gyro",
            "bias_deg_s": _number(math.nan if gyro is None else math.degrees(gyro.bias_rad_s)),
            "bias_sigma_deg_s": _number(
                math.nan if gyro is None else math.degrees(gyro.bias_sigma_rad_s)
            ),
            "bias_how": None if gyro is None else gyro.how,
            "slope": _number(math.nan if gyro is None else gyro.slope),
        }
    if replay.grade_mode == "baro":
        baro = replay.products.get(BAROMETER)
        return {
            "compensated": True,
            "source": "baro",
            "delay_s": _number(math.nan if baro is None else baro.delay_s),
            "cabin_kappa": _number(math.nan if baro is None else baro.kappa),
            "noise_m": _number(math.nan if baro is None else baro.noise_m),
        }
    grade = replay.grade
    if grade is None or not np.isfinite(grade.grade).any():
        return {"compensated": False, "source": None}
    values = grade.grade[np.isfinite(grade.grade)] * 100.0
    return {
        "compensated": True,
        "source": "gps",
        "min_percent": _number(float(values.min())),
        "max_percent": _number(float(values.max())),
        "mean_abs_percent": _number(float(np.mean(np.abs(values)))),
    }


def bias_json(replay: Replay) -> dict:
    """The bias used and how it was found: given, a stationary window, least squares."""
    bias = replay.bias
    return {
        "counts": _number(bias.counts),
        "sigma_counts": _number(bias.sigma_counts),
        "how": bias.how,
        "first_epoch": bias.first_epoch if bias.last_epoch >= bias.first_epoch else None,
        "last_epoch": bias.last_epoch if bias.last_epoch >= bias.first_epoch else None,
    }


def _speed_error(error) -> dict:
    return {
        "rmse_kmh": _number(error.rmse_kmh),
        "mean_abs_kmh": _number(error.mean_abs_kmh),
        "max_abs_kmh": _number(error.max_abs_kmh),
        "epochs": error.epochs,
    }


def reference_json(replay: Replay) -> dict | None:
    """Every method, and GPS itself, against the reference speed (None: none was given)."""
    reference = replay.reference
    if reference is None:
        return None

    def both(score) -> dict:
        return {"drive": _speed_error(score.drive), "outage": _speed_error(score.outage)}

    return {
        "path": reference.path,
        "kind": reference.kind,
        "offset_s": _number(reference.offset_s),
        "how": reference.how,
        "correlation": _number(reference.correlation),
        "epochs": int(np.isfinite(reference.speed_kmh).sum()),
        "gps": both(replay.gps_reference),
        "methods": {
            name: both(result.reference)
            | {"summary": summary_json(summarise(list(result.reference_scores)))}
            for name, result in replay.methods.items()
            if result.reference is not None
        },
    }


# the lag is estimated jointly with the forward axis: where the axis cannot be, neither is it
UNESTIMATED_LAG = "not estimated: the forward axis it is fitted with could not be; 0 used"


def lag_json(replay: Replay) -> dict:
    """How the applied lag was chosen: given, or estimated with its confidence (asked for,
    but not estimated: the axis it is estimated with could not be)."""
    if replay.lag is None and replay.config.gps_lag_s is None:
        return {
            "mode": "auto",
            "lag_s": _number(replay.gps_lag_s),
            "estimate_s": None,
            "confidence": None,
            "reliable": False,
            "reason": UNESTIMATED_LAG,
        }
    if replay.lag is None:
        return {"mode": "given", "lag_s": _number(replay.gps_lag_s)}
    return {
        "mode": "auto",
        "lag_s": _number(replay.gps_lag_s),
        "estimate_s": _number(replay.lag.lag_s),
        "confidence": _number(replay.lag.confidence),
        "reliable": replay.lag.reliable,
        "reason": replay.lag.reason,
        # where this refit's history showed no clear lag: the earlier refit's it kept
        "kept_from_s": _number(replay.lag.kept_from_s),
    }


def calibration_json(replay: Replay) -> dict:
    """When the calibration used was refitted (online.py): it knows the log before then."""
    return {"refitted_at_s": _number(replay.calibrated_at_s)}


def metrics_document(
    replay: Replay,
    input_path: str,
    sha256: str,
    log_format: str,
    swept: SweepResult | None = None,
    recorded_window: int | None = None,
    as_text: bool = False,
) -> dict:
    """The `--metrics-json` document (keys are an interface: scripts read them).

    `recorded_window`: the sweep's window (from 1) the replay withheld GPS in
    (`--sweep-window`), as `sweep.recorded_window`. `as_text`: the document is for
    `json_text.dumps` alone, and the sweep's outages come already written (`sweep_json`).
    """
    document = {
        "tool": {"name": "gpsg-viz", "version": __version__},
        "input": {"path": input_path, "sha256": sha256, "format": log_format},
        "epochs": replay.inputs.n,
        "start_epoch": replay.inputs.start,
        "bias_counts": _number(replay.bias.counts),
        "gps_lag_s": _number(replay.gps_lag_s),
        "bias": bias_json(replay),
        "gps_lag": lag_json(replay),
        "calibration": calibration_json(replay),
        "forward": forward_json(replay),
        "grade": grade_json(replay),
        "standstill": standstill_json(replay),
        "reference": reference_json(replay),
        "config": replay.config.to_dict(),
        "warnings": list(replay.warnings),
        "methods": {
            name: {
                "corrections": result.trace.corrections,
                "predicted": result.trace.predicted,
                "outage": outage_json(result),
                "outages": score_records(result.scores),
                "outages_no_prediction": score_records(result.scores_no_prediction),
                "summary": summary_json(summarise(list(result.scores))),
            }
            for name, result in replay.methods.items()
        },
    }
    if swept is not None:
        document["sweep"] = sweep_json(swept, as_text)
        if recorded_window is not None:
            document["sweep"]["recorded_window"] = recorded_window
    return document


def _cell(error: OutageError | None, field: str) -> str:
    return "-" if error is None else f"{getattr(error, field):.2f}"


def _mean_cell(value: float | None, count: int, outages: int) -> str:
    """A mean, with its n where it is over fewer outages than the row's `outages` column."""
    if value is None or not math.isfinite(value):
        return "-"
    return f"{value:.2f}" if count == outages else f"{value:.2f} (n={count})"


def _mark_mean(summary: ScoreSummary | None, mark: int, drift: bool = False) -> str:
    """The mean speed error (or drift) at a mark, with its n."""
    if summary is None:
        return "-"
    means, counts = (
        (summary.mean_drift_at_m, summary.drift_at_outages)
        if drift
        else (summary.mean_speed_error_at_kmh, summary.speed_error_at_outages)
    )
    return _mean_cell(means.get(mark), counts.get(mark, 0), summary.outages)


def summary_rows(replay: Replay) -> tuple[list[str], list[list[str]]]:
    """Header and rows of the per-method summary, shared by the terminal and the recording.

    With outages: how many, the error at their end (the mean over them: what ranks the
    methods), then the RMSE and max over all outage epochs together; the means at 10 and
    30 s say their n where it is not every outage's."""
    has_outage = bool(replay.inputs.outage.any())
    header = ["method", "corrections", "predicted"]
    if has_outage:
        header += ["outages", "err@end km/h", "outage RMSE km/h", "max abs km/h"]
        header += ["RMSE w/o pred. km/h", "err@10s km/h", "err@30s km/h", "drift@30s m"]
    rows = []
    for name, result in replay.methods.items():
        row = [name, str(len(result.trace.corrections)), str(len(result.trace.predicted))]
        if has_outage:
            summary = summarise(list(result.scores))
            outages = 0 if summary is None else summary.outages
            end = None if summary is None else summary.mean_end_abs_kmh
            row += [
                str(outages),
                _mean_cell(end, 0 if summary is None else summary.end_abs_outages, outages),
                _cell(result.outage, "rmse_kmh"),
                _cell(result.outage, "max_abs_kmh"),
                _cell(result.outage_no_prediction, "rmse_kmh"),
                _mark_mean(summary, 10),
                _mark_mean(summary, 30),
                _mark_mean(summary, 30, drift=True),
            ]
        rows.append(row)
    return header, rows


def transposed(header: list[str], rows: list[list[str]]) -> tuple[list[str], list[list[str]]]:
    """One column per method and one row per metric: a pane a third of the screen wide holds
    a handful of methods, not ten metrics side by side."""
    columns = [header, *rows]
    return [c[0] for c in columns], [[c[i] for c in columns] for i in range(1, len(header))]


def markdown_table(
    replay: Replay, swept: SweepResult | None = None, recorded_window: int | None = None
) -> str:
    """The /metrics document: the summary table, errors in km/h against the withheld GPS;
    with a sweep its summary and each window's errors (`recorded_window`: the one the
    replay above withheld GPS in)."""
    tables = [markdown(*transposed(*summary_rows(replay)))]
    if swept is not None:
        tables.append(
            f"**Outage sweep**: {len(swept.windows)} windows, each replayed alone; "
            "speed errors in km/h, drift in m\n\n" + markdown(*transposed(*sweep_rows(swept)))
        )
        tables.append(window_table(swept, recorded_window))
    notes = [f"{calibration_summary(replay)}, start epoch {replay.inputs.start}"]
    if replay.inputs.outage.any() or swept is not None:
        notes.append("errors in km/h against the withheld GPS speed, over the outage epochs")
        note = prediction_note(replay)
        if note:
            notes.append(note)
    return "\n\n".join(tables + notes) + "\n"


UNIX_CLOCK_S = 1e8  # an offset past this (1973) is a Unix clock's, not seconds of a run
ALIGNED_HOW = {
    "given": "given",
    "log_start": "from the log's start time",
    "log_start_zone": "from the log's start time, a time zone off",
    "search": "found by search",
}


def reference_summary(replay: Replay) -> str | None:
    """How the reference was aligned and how GPS compares with it, in one line (None: no
    reference): `reference trip2.txt (obd): offset +12.00 s (found by search, r = 0.98);
    GPS against it 1.23 km/h RMSE over 130 epochs`."""
    reference = replay.reference
    if reference is None:
        return None
    name = reference.path.replace("\\", "/").rsplit("/", 1)[-1] or "reference"
    how = ALIGNED_HOW.get(reference.how, reference.how)
    r = f", r = {reference.correlation:.2f}" if math.isfinite(reference.correlation) else ""
    gps = replay.gps_reference.drive if replay.gps_reference is not None else None
    against = "GPS never meets it"
    if gps is not None and gps.epochs:
        against = f"GPS against it {gps.rmse_kmh:.2f} km/h RMSE over {gps.epochs} epochs"
    kind = f" ({reference.kind})" if reference.kind else ""
    offset = f"offset {reference.offset_s:+.2f} s"
    if abs(reference.offset_s) > UNIX_CLOCK_S:  # a clock of Unix seconds: its date says more
        at = datetime.datetime.fromtimestamp(reference.offset_s, datetime.UTC)
        offset = f"the log's start at {at.isoformat(timespec='milliseconds')} on its clock"
    return f"reference {name}{kind}: {offset} ({how}{r}); {against}"


def calibration_summary(replay: Replay) -> str:
    """What the methods were calibrated with, each value said to be given or estimated:
    `forward -y (estimated, r = 0.87), bias +0.545 counts (stationary, sigma 0.031),
    GPS lag 5.19 s (estimated), grade: baro`."""
    forward = replay.forward
    axis = forward_json(replay)["label"]
    if forward is None:
        how = "given"
    elif forward.reliable:
        how = f"estimated, r = {forward.correlation:.2f}"
    else:
        how = f"not estimable ({forward.reason}): the log's axis"
    bias = replay.bias
    sigma = f", sigma {bias.sigma_counts:.3f}" if math.isfinite(bias.sigma_counts) else ""
    lag = replay.lag
    if lag is None:
        lag_how = "given" if replay.config.gps_lag_s is not None else UNESTIMATED_LAG
    elif lag.reliable and math.isfinite(lag.kept_from_s):
        lag_how = f"estimated at the refit of {lag.kept_from_s:.0f} s: none clear since"
    elif lag.reliable:
        lag_how = "estimated"
    else:
        lag_how = f"not estimable ({lag.reason})"
    filter_axis = filter_axis_text(replay)
    filter_axis = f"; {filter_axis}" if filter_axis else ""
    return (
        f"forward {axis} ({how}{filter_axis}), bias {bias.counts:+.3f} counts ({bias.how}{sigma}), "
        f"GPS lag {replay.gps_lag_s:.2f} s ({lag_how}), grade: {replay.grade_mode}"
    )


def filter_axis_text(replay: Replay) -> str:
    """`kf's -y (rotation fit on the gyroscope's yaw, sigma 2.0 deg)`, where the filter
    steps along its own axis ("" where not): the last line's and the Run tab's."""
    rotation = forward_json(replay).get("filter")
    if rotation is None:
        return ""
    sigma_deg = replay.rotation.angle_sigma_deg
    known = f"sigma {sigma_deg:.1f} deg" if math.isfinite(sigma_deg) else rotation["reason"]
    words = LATERAL_WORDS.get(rotation["lateral"])
    lateral = f" on {words}" if words else ""
    text = f"kf's {rotation['label']} (rotation fit{lateral}, {known})"
    if rotation["pull_away"]:
        text += ", from a stop the axis it pulls away on"
    moves = rotation["mount_moves"]
    if moves:
        turns = ", ".join(f"{m['time_s']:.0f} s ({m['angle_deg']:.0f} deg)" for m in moves[:3])
        more = f" and {len(moves) - 3} more" if len(moves) > 3 else ""
        text += f", pull-aways turned from it followed: at {turns}{more}"
    return text


def prediction_note(replay: Replay) -> str | None:
    """Where the thesis's LS prediction runs, what it costs once the GPS lag is compensated.

    Measured on the shipped drive and simulated ones: with the lag compensated, VD and
    AD without the prediction end their outages closer to GPS; it stays the thesis's
    default for them, and the tables show both ("w/o pred.").
    """
    predicting = [name for name, r in replay.methods.items() if r.trace_no_prediction is not None]
    if not predicting or not replay.config.predict:
        return None
    lag = f"the GPS lag is compensated ({replay.gps_lag_s:.2f} s): " if replay.gps_lag_s else ""
    return (
        f"{', '.join(predicting)} use the thesis's LS prediction inside outages (its default); "
        f"{lag}compare the columns without it, and --no-predict turns it off"
    )


def sweep_json(result: SweepResult, as_text: bool = False) -> dict:
    """The `sweep` block of the metrics: windows, and per method the summary and each outage.

    `as_text`: each method's outages as their lines of JSON (`record_text.score_lines`, the
    same text), for `json_text.dumps` alone: a day's sweep has some 60,000 of them."""
    records = score_lines if as_text else score_records
    return {
        "windows_s": _pairs(_numbers(np.asarray(result.windows, dtype=np.float64))),
        "methods": {
            name: {
                "summary": summary_json(method.summary),
                "summary_no_prediction": summary_json(method.summary_no_prediction),
                "outages": records(method.scores),
            }
            for name, method in result.methods.items()
        },
    }


def _at(values: dict[int, float], mark: int) -> str:
    return _value(values.get(mark))


def _value(value: float | None) -> str:
    return "-" if value is None or not math.isfinite(value) else f"{value:.2f}"


def sweep_rows(result: SweepResult) -> tuple[list[str], list[list[str]]]:
    """Per method over all swept outages: their number, the mean and worst error at their end
    (what ranks the methods), the speed error at 10 s and 30 s and the drift; a mean over
    fewer outages than the `outages` column says its n."""
    header = [
        "method",
        "outages",
        "mean@end km/h",
        "worst@end km/h",
        "mean@10s km/h",
        "worst@10s km/h",
        "mean@30s km/h",
        "worst@30s km/h",
        "drift@30s m",
        "worst drift m",
        "mean@30s w/o pred. km/h",
    ]
    rows = []
    for name, method in result.methods.items():
        summary, bare = method.summary, method.summary_no_prediction
        if summary is None:
            rows.append([name, "0", *["-"] * (len(header) - 2)])
            continue
        n = summary.outages
        rows.append(
            [
                name,
                str(n),
                _mean_cell(summary.mean_end_abs_kmh, summary.end_abs_outages, n),
                _value(summary.worst_end_abs_kmh),
                _mark_mean(summary, 10),
                _at(summary.worst_speed_error_at_kmh, 10),
                _mark_mean(summary, 30),
                _at(summary.worst_speed_error_at_kmh, 30),
                _mark_mean(summary, 30, drift=True),
                _at(summary.worst_drift_at_m, 30),
                _mark_mean(bare, 30),
            ]
        )
    return header, rows


WINDOW_ROWS = 200  # the most windows /metrics lists one by one (all are in the JSON)


def window_rows(
    result: SweepResult, recorded: int | None = None
) -> tuple[list[str], list[list[str]]]:
    """One row per swept window, numbered from 1 (as `--sweep-window` takes them): its
    times and each method's error at the outage's end, km/h."""
    names = list(result.methods)
    header = ["window", "s", *names]
    rows = []
    for number, (start_s, end_s) in enumerate(result.windows, start=1):
        # each method's scores, one a window in the windows' order (one outage a replay)
        ends = [result.methods[name].scores[number - 1].end_abs_kmh for name in names]
        cells = [f"{end:.2f}" if math.isfinite(end) else "-" for end in ends]
        label = f"**{number}** (recorded)" if number == recorded else str(number)
        rows.append([label, f"{start_s:.1f}-{end_s:.1f}", *cells])
    return header, rows


def window_table(result: SweepResult, recorded: int | None = None) -> str:
    """The sweep's windows one by one, for `--sweep-window N` to record a bad one."""
    header, rows = window_rows(result, recorded)
    intro = (
        "**Each window**: the error at its end, km/h; `--sweep-window N` records window N "
        "with GPS withheld"
    )
    if len(rows) > WINDOW_ROWS:
        intro += f" (the first {WINDOW_ROWS} of {len(rows)}; all in --metrics-json)"
    return intro + "\n\n" + markdown(header, rows[:WINDOW_ROWS])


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


RANK_MIN_OUTAGES = 3  # a ranking over fewer outages would be one or two points


def _scored(replay: Replay, swept: SweepResult | None, against: str) -> dict[str, Sequence]:
    """Each method's outage scores the ranking reads: the sweep's when there is one, else the
    replay's; against the reference where `against` says so. Aligned: entry i is the same
    outage for every method."""
    if swept is not None:
        if against == "reference":
            return {name: m.reference_scores for name, m in swept.methods.items()}
        return {name: m.scores for name, m in swept.methods.items()}
    if against == "reference":
        return {name: r.reference_scores for name, r in replay.methods.items()}
    return {name: r.scores for name, r in replay.methods.items()}


def _summary(swept: SweepResult | None, name: str, scores: Sequence, against: str):
    if swept is not None:  # the sweep's summaries are kept once made
        method = swept.methods[name]
        return method.reference_summary if against == "reference" else method.summary
    return summarise(list(scores))


def _interval(low: float, high: float) -> list[float | None]:
    return [_number(low), _number(high)]


def _versus(best: str, difference: PairedDifference | None) -> dict:
    """The `vs_best` block of a ranking entry: this method minus the best, outage by outage,
    and on what the two cannot be told apart (`tied_on`: "mean", "worst")."""
    if difference is None:
        return {"method": best, "outages": 0, "tied_on": ["mean"]}
    tied_on = [] if difference.mean_apart else ["mean"]
    tied_on += ["worst"] if difference.best_worst_is_worse else []
    return {
        "method": best,
        "outages": difference.outages,
        "mean_diff_kmh": _number(difference.mean_kmh),
        "mean_diff_interval_kmh": _interval(difference.mean_low_kmh, difference.mean_high_kmh),
        "worst_diff_kmh": _number(difference.worst_kmh),
        "worst_diff_interval_kmh": _interval(difference.worst_low_kmh, difference.worst_high_kmh),
        "tied_on": tied_on,
    }


def ranking(replay: Replay, swept: SweepResult | None = None) -> list[dict]:
    """Methods from best to worst by the mean error at the outages' end, over every outage,
    and which of them cannot be told apart from the first.

    Ties (to 0.01 km/h) go to the lower mean RMSE. The sweep's outages are used when
    there is one, else the replay's own; the errors are against the reference speed
    where one was given (`against`: "reference"), else against the withheld GPS.
    Each entry has `rank` (1 = best), or None for all when fewer than
    RANK_MIN_OUTAGES outages were scored: too few to rank.
    `speed_error_kmh` and `drift_m` are the mean errors 30 s into the outages; each mean has
    its n beside it (`end_abs_outages`, `speed_error_outages`, `drift_outages`).

    Every method is scored on the same outages, so each is compared with the first outage by
    outage (scoring.paired: a paired bootstrap over the outages every ranked method has a
    value in, seeded): `vs_best` holds its difference from the first in the mean and in the
    worst with their 95 % intervals. The first is `verdict` "best" only if every other is
    behind it on the mean with an interval excluding 0 and its own worst is not worse than
    theirs beyond the interval; else "tied", with those it cannot be told from in `tied_with`
    (their `verdict` "tied", the rest "behind"). With too few outages, None and [].
    """
    against = "reference" if replay.reference is not None else "gps"
    scored = _scored(replay, swept, against)
    entries = []
    ends: dict[str, np.ndarray] = {}
    for name, scores in scored.items():
        summary = _summary(swept, name, scores, against)
        if summary is None or not math.isfinite(summary.mean_end_abs_kmh):
            continue
        ends[name] = np.asarray(ScoreColumns.from_scores(scores).end_abs_kmh, dtype=float)
        speed_30 = summary.mean_speed_error_at_kmh.get(30)
        drift_30 = summary.mean_drift_at_m.get(30)
        entries.append(
            {
                "method": name,
                "against": against,
                "outages": summary.outages,
                "end_abs_kmh_mean": _number(summary.mean_end_abs_kmh),
                "end_abs_outages": summary.end_abs_outages,
                "end_abs_kmh_worst": _number(summary.worst_end_abs_kmh),
                "rmse_kmh_mean": _number(summary.mean_rmse_kmh),
                "speed_error_kmh": None if speed_30 is None else _number(speed_30),
                "speed_error_outages": summary.speed_error_at_outages.get(30, 0),
                "drift_m": None if drift_30 is None else _number(drift_30),
                "drift_outages": summary.drift_at_outages.get(30, 0),
            }
        )
    entries.sort(
        key=lambda e: (
            round(e["end_abs_kmh_mean"], 2),
            math.inf if e["rmse_kmh_mean"] is None else e["rmse_kmh_mean"],
        )
    )
    enough = bool(entries) and min(e["outages"] for e in entries) >= RANK_MIN_OUTAGES
    for number, entry in enumerate(entries, start=1):
        entry["rank"] = number if enough else None
        entry |= {"verdict": None, "tied_with": [], "vs_best": None}
    if not enough:
        return entries
    best, others = entries[0], entries[1:]
    differences = paired_differences(
        ends[best["method"]], {e["method"]: ends[e["method"]] for e in others}
    )
    level = []
    for entry in others:
        difference = differences[entry["method"]]
        entry["vs_best"] = _versus(best["method"], difference)
        if tied(difference):
            level.append(entry["method"])
            entry |= {"verdict": "tied", "tied_with": [best["method"]]}
        else:
            entry["verdict"] = "behind"
    best |= {"verdict": "tied" if level else "best", "tied_with": level}
    return entries


def ranking_line(entries: list[dict]) -> str:
    """`best by the mean error at the outages' end (12 outages): kf 3.21 km/h (worst 9.80,
    RMSE 2.10), ahead of vd9 by +1.10 km/h (95 % interval +0.40 to +1.90, paired over 12
    outages); baseline hold 15.30 km/h (worst 32.50, RMSE 9.12)`; `no clear best ...: kf ...
    tied with hold ...` where the intervals cannot tell them apart; or why there is no
    ranking."""
    if not entries:
        return "no method was scored in an outage: nothing to rank"

    def describe(entry: dict) -> str:
        rmse = entry["rmse_kmh_mean"]
        return (
            f"{entry['method']} {entry['end_abs_kmh_mean']:.2f} km/h "
            f"(worst {entry['end_abs_kmh_worst']:.2f}"
            + ("" if rmse is None else f", RMSE {rmse:.2f}")
            + ")"
        )

    hold = next((e for e in entries if e["method"] == "hold"), None)
    outages = min(e["outages"] for e in entries)
    if entries[0]["rank"] is None:
        shown = entries[:1] + ([hold] if hold is not None and hold is not entries[0] else [])
        return (
            f"too few outages to rank ({outages}; a ranking needs {RANK_MIN_OUTAGES}), "
            "error at the outages' end: " + "; ".join(describe(e) for e in shown)
        )
    best = entries[0]
    against = " against the reference" if best.get("against") == "reference" else ""
    percent = f"{CONFIDENCE * 100:g} %"
    shown_with = {best["method"]}
    if best["verdict"] == "best" and len(entries) > 1:
        following = entries[1]
        line = (
            f"best by the mean error at the outages' end{against} ({outages} outages): "
            f"{describe(best)}, ahead of {following['method']} by "
            f"{_apart(following.get('vs_best'), percent)}"
        )
        shown_with.add(following["method"])
    elif best["verdict"] == "best":
        line = (
            f"best by the mean error at the outages' end{against} ({outages} outages): "
            f"{describe(best)}"
        )
    else:
        level = [e for e in entries if e["method"] in best["tied_with"]]
        line = (
            f"no clear best by the mean error at the outages' end{against} ({outages} outages): "
            f"{describe(best)} tied with "
            + ", ".join(_tie(e, percent) for e in level)
            + f"; differences from {best['method']} over the same outages, paired bootstrap"
        )
        shown_with.update(e["method"] for e in level)
    if hold is not None and hold["method"] not in shown_with:
        line += f"; baseline {describe(hold)}"
    return line


def _signed(value: float | None) -> str:
    return "-" if value is None else f"{value:+.2f}"


def _apart(versus: dict | None, percent: str) -> str:
    """`+1.10 km/h (95 % interval +0.40 to +1.90, paired over 12 outages)`."""
    if not versus or versus.get("mean_diff_kmh") is None:
        return "- (no outage in common)"
    low, high = versus["mean_diff_interval_kmh"]
    return (
        f"{_signed(versus['mean_diff_kmh'])} km/h ({percent} interval {_signed(low)} to "
        f"{_signed(high)}, paired over {versus['outages']} outages)"
    )


def _tie(entry: dict, percent: str) -> str:
    """`hold 14.65 km/h (mean +0.67 km/h, 95 % interval -1.20 to +2.50; its worst -3.51 km/h,
    -9.10 to -0.40)`: the worst is shown where it is what ties them."""
    versus = entry.get("vs_best") or {}
    head = f"{entry['method']} {entry['end_abs_kmh_mean']:.2f} km/h"
    if versus.get("mean_diff_kmh") is None:
        return head + " (no outage in common)"
    low, high = versus["mean_diff_interval_kmh"]
    text = (
        f"{head} (mean {_signed(versus['mean_diff_kmh'])} km/h, {percent} interval "
        f"{_signed(low)} to {_signed(high)}"
    )
    if "worst" in versus.get("tied_on", ()):
        worst_low, worst_high = versus["worst_diff_interval_kmh"]
        text += (
            f"; its worst {_signed(versus['worst_diff_kmh'])} km/h, {_signed(worst_low)} to "
            f"{_signed(worst_high)}"
        )
    return text + ")"
