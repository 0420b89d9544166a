"""The API's keywords made into a ReplayConfig with the command line's defaults and its
checks (cli/options.py, build_config), each refusal a UsageError naming the keyword."""

from __future__ import annotations

import dataclasses
import math
import numbers
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from gpsg_viz.config import (
    GRADE_MODES,
    Outage,
    PredictorParams,
    ReplayConfig,
    parse_method,
    parse_outage,
)
from gpsg_viz.errors import UsageError

if TYPE_CHECKING:
    from gpsg_viz.logs.reference_file import ReferenceSpeed

MAX_GPS_LAG_S = 60.0  # `--gps-lag`'s bound


def _seconds(value: object) -> str:
    """A number of seconds as `--outage` writes it (exactly: repr of the float)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise UsageError(f"outages: expected seconds, got {value!r}", "outages")
    return repr(float(value))


def _outage(item: object) -> Outage:
    """An outage as `(start_s, end_s)` (end None: to the end), a start alone, or the text
    `--outage` takes ("74", "74:104")."""
    if isinstance(item, Outage):
        return item
    if isinstance(item, str):
        text = item
    elif isinstance(item, numbers.Real):
        text = _seconds(item)
    elif isinstance(item, Sequence) and len(item) == 2:
        start, end = item
        text = _seconds(start) + ("" if end is None else ":" + _seconds(end))
    else:
        raise UsageError(f"outages: expected (start_s, end_s) pairs, got {item!r}", "outages")
    try:
        return parse_outage(text)
    except ValueError as exc:
        raise UsageError(f"outages: {exc}", "outages") from None


def outages_of(outages: Iterable[object] | None) -> tuple[Outage, ...]:
    """The windows of `outages`; one pair given bare, `(74, 104)`, is refused rather than
    read as two outages from 74 s and from 104 s to the end."""
    if outages is None or isinstance(outages, str):
        outages = () if outages is None else [outages]
    bare = isinstance(outages, tuple) and len(outages) == 2
    if bare and all(v is None or isinstance(v, numbers.Real) for v in outages):
        raise UsageError(
            f"outages: a list of (start_s, end_s) pairs, e.g. [{outages!r}], got {outages!r}",
            "outages",
        )
    return tuple(_outage(item) for item in outages)


def _auto_or_number(value: float | str | None, name: str) -> float | None:
    """None for "auto" (or None), else the number."""
    if value is None or (isinstance(value, str) and value.strip().lower() == "auto"):
        return None
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise UsageError(f"{name}: expected 'auto' or a number, got {value!r}", name) from None
    if not math.isfinite(number):
        raise UsageError(f"{name}: expected a finite number, got {value!r}", name)
    return number


def sweep_of(sweep: Sequence[float] | None) -> tuple[float, float] | None:
    """`(every_s, length_s)` checked as `--outage-every` and `--outage-length` are."""
    if sweep is None:
        return None
    try:
        every_s, length_s = (float(v) for v in sweep)
    except (TypeError, ValueError):
        raise UsageError(f"sweep: expected (every_s, length_s), got {sweep!r}", "sweep") from None
    if not (every_s > 0 and length_s > 0 and math.isfinite(every_s + length_s)):
        raise UsageError(f"sweep: both must be more than 0 seconds, got {sweep!r}", "sweep")
    return every_s, length_s


def replay_config(
    methods: Iterable[str] | None,
    outages: Iterable[object],
    default_methods: tuple[str, ...],
    options: Mapping[str, Any],
) -> ReplayConfig:
    """The configuration the command line's options make (cli/options.py, build_config),
    with the same checks, each refusal naming the keyword."""
    known = {f.name for f in dataclasses.fields(_Options)}
    unknown = sorted(set(options) - known)
    if unknown:
        raise UsageError(
            f"unknown option {unknown[0]!r}; the options are {', '.join(sorted(known))}",
            unknown[0],
        )
    given = _Options(**options)
    if isinstance(methods, str):
        methods = [methods]
    try:
        specs = tuple(parse_method(m) for m in (methods or default_methods))
    except (ValueError, AttributeError) as exc:
        raise UsageError(f"methods: {exc}", "methods") from None
    windows = outages_of(outages)
    if given.forward is not None:
        from gpsg_viz.calibration.orientation import parse_forward

        try:
            parse_forward(given.forward)
        except (ValueError, AttributeError) as exc:
            raise UsageError(f"forward: {exc}", "forward") from None
    start = _auto_or_number(given.start, "start")
    if start is None or start < 0:
        raise UsageError(f"start: must be 0 or more seconds, got {given.start!r}", "start")
    grade = str(given.grade).strip().lower()
    if grade not in GRADE_MODES:
        raise UsageError(
            f"grade: expected one of {', '.join(GRADE_MODES)}, got {given.grade!r}", "grade"
        )
    lag = _auto_or_number(given.gps_lag, "gps_lag")
    if lag is not None and not 0 <= lag <= MAX_GPS_LAG_S:
        raise UsageError(f"gps_lag: must be 'auto' or 0 to 60 seconds, got {lag:g}", "gps_lag")
    for name, least in (("ls_min_points", 3), ("ls_min_departure", 0), ("ref_half_window", 0)):
        value = getattr(given, name)
        if not isinstance(value, int | float) or not value >= least:
            raise UsageError(f"{name}: must be {least} or more, got {value!r}", name)
    return ReplayConfig(
        methods=specs,
        start_s=start,
        bias_counts=_auto_or_number(given.bias, "bias"),
        gps_lag_s=lag,
        outages=windows,
        predict=bool(given.predict),
        grade=grade,
        forward_axis=given.forward,
        predictor=PredictorParams(
            int(given.ls_min_points), float(given.ls_min_departure), int(given.ref_half_window)
        ),
    )


@dataclass(frozen=True)
class _Options:
    """The options of `replay` and `compare` besides methods, outages and sweep, with the
    command line's defaults (its option names with `_` for `-`)."""

    start: float = 7.0
    bias: float | str = "auto"
    gps_lag: float | str = "auto"
    forward: str | None = None
    predict: bool = True
    grade: str = "auto"
    ls_min_points: int = PredictorParams.min_points
    ls_min_departure: float = PredictorParams.min_departure_kmh
    ref_half_window: int = PredictorParams.ref_half_window
    reference: str | os.PathLike[str] | None = None
    reference_columns: str | None = None
    # a sweep's processes (--jobs); here 1 unless asked: a notebook's process may hold
    # threads of its own, whose locks a fork would copy
    jobs: int = 1


def processes_of(options: Mapping[str, Any]) -> int:
    """`jobs`, the processes a sweep's refits are shared between (sweep.SweepSplit)."""
    jobs = options.get("jobs", _Options.jobs)
    if isinstance(jobs, bool) or not isinstance(jobs, numbers.Integral) or jobs < 1:
        raise UsageError(f"jobs: must be a whole number, 1 or more, got {jobs!r}", "jobs")
    return int(jobs)


def reference_speed(options: Mapping[str, Any]) -> ReferenceSpeed | None:
    """The `reference` speed file read (by its `reference_columns`), or None."""
    path, columns = options.get("reference"), options.get("reference_columns")
    if path is None:
        if columns is not None:
            raise UsageError("reference_columns: needs reference", "reference_columns")
        return None
    from gpsg_viz.logs.reference_file import parse_reference_columns, read_reference

    return read_reference(path, None if columns is None else parse_reference_columns(columns))
