"""How far a log's calibrations can be trusted, before any replay: what `info` warns of.

The calibrations a replay would use at the log's end (the last refit, on the whole
history) are fitted as a replay fits them, and each weakness that measurably costs a
method is said in one line: a bias that could not be estimated, a forward axis that
explains the GPS speed changes poorly, a stop detector that cannot tell stops from
motion, no vertical reference (the road's grade is then learnt as bias), a log too short
to learn much from. Each is what the replay itself will meet; none is a guess.
"""

from __future__ import annotations

import dataclasses
import math

from gpsg_viz.config import ReplayConfig
from gpsg_viz.logs.model import Log

SHORT_LOG_S = 120.0  # a log this short refits on a minute or two of history at most
WEAK_AXIS_R = 0.5  # the filter's min_forward_correlation: under it, it holds, not integrates


def calibration_health(log: Log, config: ReplayConfig | None = None) -> dict:
    """The calibrations at the log's end, the warnings they give (`warnings`: lines) and
    the options that differ from the defaults with reason to help here (`suggested`).

    None of those `info` once suggested qualified: `--forward auto`, `--bias auto` and
    `--grade auto` are defaults; `--start 0` on a drive that stands only before 7 s took
    kf on trip2 from 5.21 / 14.26 to 6.99 / 26.18 km/h; `--grade gps` on a hilly phone
    drive without a barometer from 14.75 to 18.96 (benchmarks/real_scores.py)."""
    from gpsg_viz.calibration.calibrate import GradeCalibration
    from gpsg_viz.config import parse_method
    from gpsg_viz.pipeline.prepare import LogPass, calibrate, grade_in_force, wants_own_axis

    config = config or ReplayConfig(gps_lag_s=None)
    warnings: list[str] = []
    suggested: list[dict] = []
    if len(log.fixes) < 2:
        return {"warnings": ["too few fixes to calibrate anything"], "suggested": []}
    passed = LogPass.of(log, config)
    last = calibrate(log, config, passed, len(passed.refits_s))
    bias = last.bias
    if bias.how == "none":
        warnings.append("bias: no standstill after --start and too few fix intervals: 0 used")
        suggested.append(
            {
                "option": "--bias COUNTS",
                "why": "the bias cannot be estimated on this log: give it where it is known",
            }
        )
    source = GradeCalibration(config.grade).source(log)
    gyro, filtered = None, last  # the filter's calibration, on its own axis
    if log.gyro is not None and len(log.gyro) > 1:  # what `--grade gyro` would find of it
        if source != "gyro" or not wants_own_axis(config):
            asked = dataclasses.replace(config, grade="gyro", methods=(parse_method("kf"),))
            filtered = calibrate(log, asked, LogPass.of(log, asked), len(passed.refits_s))
        gyro = filtered.gyro
    grade = grade_in_force(source, config, filtered)
    own = filtered if filtered.rotation is not None else last
    if own.rotation is None and last.forward is not None:  # the axis kf would fit itself
        # (a log without a gyroscope here: the pass over its samples is the same for kf)
        asked = dataclasses.replace(config, methods=(parse_method("kf"),))
        own = calibrate(log, asked, passed, len(passed.refits_s))
    vouched = grade == "gyro" and gyro is not None and gyro.verified
    forward = last.rotation or last.forward
    correlation = math.nan if forward is None else float(forward.correlation)
    if forward is not None and not correlation >= WEAK_AXIS_R and not vouched:
        warnings.append(
            f"forward axis: it explains the GPS speed changes poorly (r {correlation:.2f} < "
            f"{WEAK_AXIS_R:g}): the filter holds the last GPS speed through outages"
        )
    threshold = last.standstill_threshold
    if threshold is not None and not math.isfinite(threshold.counts):
        warnings.append(f"standstill: detector {threshold.reason}")
    if grade == "off":
        warnings.append(
            "no vertical reference (no barometer, and no GPS altitude used): a grade is "
            "learnt as bias; the filter holds where it is less sure than holding GPS"
        )
    if log.gyro is not None and len(log.gyro) > 1 and gyro is None:
        warnings.append("gyroscope: no lateral axis to take its pitch about")
    elif gyro is not None and not gyro.trusted:
        warnings.append(f"gyroscope: --grade gyro would not use it: {gyro.reason}")
    if log.duration_s < SHORT_LOG_S:
        warnings.append(
            f"a short log ({log.duration_s:.0f} s): every calibration has little history"
        )
    return {
        "bias_counts": round(bias.counts, 4),
        "bias_how": bias.how,
        "forward_correlation": None if math.isnan(correlation) else round(correlation, 4),
        "standstill": None if threshold is None else threshold.reason,
        "grade": grade,
        "gyro": None if gyro is None else _gyro(gyro, grade, source, filtered.bias_walk),
        "filter_axis": _filter_axis(own.rotation),
        "warnings": warnings,
        "suggested": suggested,
    }


def _filter_axis(rotation) -> dict | None:
    """The Kalman filter's own axis at the log's end (the rotation fit), as the replay's
    metrics give it, and in words (`text`); None where the axis is given."""
    if rotation is None:
        return None
    from gpsg_viz.calibration.orientation import LATERAL_WORDS

    finite = all(math.isfinite(c) for c in rotation.vector)
    sigma = float(rotation.angle_sigma_deg)
    words = LATERAL_WORDS.get(rotation.lateral)
    known = f"sigma {sigma:.1f} deg" if math.isfinite(sigma) else rotation.reason
    return {
        "label": rotation.label if finite else "none",
        "correlation": round(float(rotation.correlation), 4),
        "angle_sigma_deg": round(sigma, 4) if math.isfinite(sigma) else None,
        "lateral": rotation.lateral or None,
        "text": f"{rotation.label} (rotation fit{f' on {words}' if words else ''}, {known})",
    }


def _gyro(gyro, grade: str, source: str, raw_walk: float) -> dict:
    """What `--grade gyro` finds of the gyroscope at the log's end (calibration/grade/
    gyro.py): its bias about the lateral axis, the history's check of it, whether the
    replay's grade is it (`used`: `grade`, of the log's `source`) and the bias's wander
    with it and without."""
    reason = gyro.reason
    used = grade == "gyro"
    left_off = gyro.trusted and source == "gyro" and not used  # by the refit, not the log
    if source not in ("gyro", "off") and not used:
        reason = reason or f"the grade is the {'barometer' if source == 'baro' else source}'s"
    elif left_off and not math.isfinite(raw_walk):
        reason = "too little history to measure the bias's wander: `auto` leaves it off"
    elif left_off and not gyro.takes_out_wander(raw_walk):
        reason = (
            f"the bias's wander over the history is {raw_walk:.3f} counts/sqrt(s) without it "
            f"and would be {gyro.walk_counts_per_sqrt_s:.3f} with it (a road too flat, or too "
            "little of it, for it to pay): `auto` leaves it off"
        )

    def walk(value: float) -> float | None:
        return None if math.isnan(value) else round(value, 4)

    return {
        "bias_deg_s": round(math.degrees(gyro.bias_rad_s), 4),
        "bias_sigma_deg_s": round(math.degrees(gyro.bias_sigma_rad_s), 4),
        "bias_how": gyro.how,
        "slope": None if math.isnan(gyro.slope) else round(gyro.slope, 3),
        "trusted": gyro.trusted,
        "used": used,
        "walk_counts_per_sqrt_s": walk(gyro.walk_counts_per_sqrt_s),
        "walk_without_counts_per_sqrt_s": walk(raw_walk),
        "reason": reason,
    }
