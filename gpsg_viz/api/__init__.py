"""The Python API: read a log, replay it, and take the tables, scores and recording the
command line gives, from a notebook or another program.

The names follow the command line's: `read_log` takes `replay`'s reader options
(`--format`, `--columns`, ...) as keywords, `replay` and `compare` take `--method`,
`--outage`, `--outage-every`/`--outage-length` as `methods`, `outages` and `sweep`, and
the other options by their names (`gps_lag="auto"`, `start=7.0`). Both run the same
pipeline as the commands (pipeline/orchestrate.py) with the same defaults, so a number
here is the number `gpsg-viz replay --export` or `gpsg-viz compare --json` prints.
A value that cannot be used is a GpsgError of one line, as on the command line.
"""

from __future__ import annotations

import hashlib
import os
import warnings
import weakref
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from gpsg_viz.config import ALL_METHODS, DEFAULT_METHODS
from gpsg_viz.errors import GpsgError, UsageError
from gpsg_viz.logs.model import Log
from gpsg_viz.logs.options import ReaderOptions
from gpsg_viz.pipeline.orchestrate import LogPlan, plan_log, run_log, window_plan

from .options import outages_of, processes_of, reference_speed, replay_config, sweep_of
from .result import RANKING_COLUMNS, Result, frame, ranking_rows

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["Result", "compare", "read_log", "replay"]

# compare's sweep where no outage is given: `gpsg-viz compare`'s DEFAULT_SWEEP
# (cli/commands/compare.py, which this layer may not import; a test holds them equal)
COMPARE_SWEEP: tuple[float, float] = (10.0, 30.0)

# id(Log) -> the SHA-256 of the bytes `read_log` read it from, and its reader options (as
# a recording keeps them); dropped with the log
_read: dict[int, tuple[str, dict]] = {}


def _sha256(path: Path) -> str:
    try:
        with path.open("rb") as handle:
            return hashlib.file_digest(handle, "sha256").hexdigest()
    except OSError as exc:
        raise GpsgError(f"cannot read the file: {exc.strerror}", path) from None


def read_log(
    path: str | os.PathLike[str],
    *,
    format: str | None = None,
    columns: Mapping[str, str] | str | None = None,
    speed_unit: str | None = None,
    accel_unit: str | None = None,
    provider: str | None = None,
) -> Log:
    """Read a log of any supported format, as `gpsg-viz replay LOG` reads it.

    Args:
        path: The log file.
        format: Force the format by its name, as `--format` takes it (`native`, `csv`,
            ...); by default it is recognised from the content.
        columns: CSV logs: roles to header names, as a mapping (`{"speed": "GPS Speed"}`)
            or as `--columns` writes them (`"speed=GPS Speed,ax=AccX"`).
        speed_unit: CSV logs: the GPS speed's unit (m/s, km/h, knots, mph).
        accel_unit: CSV logs: the accelerometer's unit (g, m/s^2).
        provider: GnssLogger logs: the fix provider (GPS, FLP, NLP).

    Returns:
        The log: its fixes, samples and metadata, and the lines the reader skipped
        (`log.diagnostics`, also given as one warning).

    Raises:
        GpsgError: The file cannot be read, is of no known format, or an option does not
            fit it.
    """
    from gpsg_viz.logs import read_log as read_any

    if isinstance(columns, Mapping):
        options = ReaderOptions(tuple(columns.items()) or None, speed_unit, accel_unit, provider)
    else:
        options = ReaderOptions.from_cli(columns, speed_unit, accel_unit, provider)
    path = Path(path)
    log = read_any(path, format, options=options)
    _read[id(log)] = (_sha256(path), options.to_dict())
    weakref.finalize(log, _read.pop, id(log), None)
    if log.diagnostics:
        first = log.diagnostics[0]
        warnings.warn(
            f"{path}: {len(log.diagnostics)} of {log.lines_read} lines skipped (the first: "
            f"line {first.line}: {first.reason}; all in log.diagnostics)",
            stacklevel=2,
        )
    return log


def _log_of(log: Log | str | os.PathLike[str]) -> Log:
    return log if isinstance(log, Log) else read_log(log)


def _window_plan(plan: LogPlan, number: int) -> LogPlan:
    """The plan with GPS withheld in the sweep's window `number` (from 1) alone."""
    planned = window_plan(plan, number)
    if planned is None:
        raise UsageError(
            f"sweep_window: this log has {len(plan.windows or ())} sweep windows, not {number}",
            "sweep_window",
        )
    return planned


def _plan(
    log: Log,
    methods: Iterable[str] | None,
    outages: Iterable[object],
    sweep: Sequence[float] | None,
    sweep_window: int | None,
    default_methods: tuple[str, ...],
    options: Mapping[str, Any],
) -> LogPlan:
    """The log's plan, checked as `gpsg-viz replay` checks it before any work."""
    outages = outages_of(outages)
    config = replay_config(methods, outages, default_methods, options)
    swept = sweep_of(sweep)
    if sweep_window is not None:
        if swept is None:
            raise UsageError("sweep_window: needs a sweep", "sweep_window")
        if isinstance(sweep_window, bool) or not isinstance(sweep_window, int) or sweep_window < 1:
            raise UsageError(
                f"sweep_window: windows are counted from 1, got {sweep_window!r}", "sweep_window"
            )
        if outages:
            raise UsageError("sweep_window: give it or outages, not both", "sweep_window")
    plan = plan_log(log, config, swept)
    return plan if sweep_window is None else _window_plan(plan, sweep_window)


def replay(
    log: Log | str | os.PathLike[str],
    methods: Sequence[str] | None = None,
    outages: Iterable[object] = (),
    sweep: tuple[float, float] | None = None,
    *,
    sweep_window: int | None = None,
    **options: Any,
) -> Result:
    """Replay a log through the methods, as `gpsg-viz replay` does.

    Args:
        log: A log from `read_log`, or a path to read with its defaults.
        methods: Method names as `--method` takes them (`"kf"`, `"vd:9"`, `"ad"`,
            `"hold"`, `"kf:gate_sigma=4"`); by default `replay`'s: vd:1, vd:5, vd:9, ad.
            The uncorrected `sensor` is always included.
        outages: GPS withheld in each window: `(start_s, end_s)` pairs, seconds from the
            log's start (`end_s` None: to the end), as `--outage START:END`.
        sweep: `(every_s, length_s)`: an outage every `every_s` seconds, each `length_s`
            long, each replayed alone and scored, as `--outage-every` and
            `--outage-length`.
        sweep_window: With a sweep, replay (and record) its window N (from 1) with GPS
            withheld, as `--sweep-window N`.
        **options: The command line's other options by name, with its defaults:
            `start=7.0` (s), `bias="auto"` (or counts), `gps_lag="auto"` (or seconds),
            `forward=None` (the log's axis; `"+x"`, `"auto"`, ...), `predict=True`
            (False: `--no-predict`), `grade="auto"` (`"baro"`, `"gps"`, `"off"`),
            `ls_min_points=4`, `ls_min_departure=3.0` (km/h), `ref_half_window=1`,
            `reference=None` (a reference speed file), `reference_columns=None` and
            `jobs=1` (a sweep's processes, as `--jobs`, forked from this one).

    Returns:
        The replay, with its per-epoch table, scores and recording.

    Raises:
        GpsgError: An option that cannot be used, or one the log contradicts (an outage
            after its end, a sweep no outage of which fits).
    """
    processes = processes_of(options)
    log = _log_of(log)
    plan = _plan(log, methods, outages, sweep, sweep_window, DEFAULT_METHODS, options)
    reference = reference_speed(options)
    outcome = run_log(plan, reference, processes)
    for warning in outcome.warnings:
        warnings.warn(f"{log.path}: {warning}", stacklevel=2)
    sha256, reader_options = _read.get(id(log)) or (_file_sha256(log), {})
    return Result(
        log=log,
        replay=outcome.replay,
        sweep=outcome.sweep,
        sha256=sha256,
        reader_options=reader_options,
        sweep_spec=sweep_of(sweep),
        sweep_window=sweep_window,
    )


def _file_sha256(log: Log) -> str:
    """The SHA-256 of the log's file as it is now, for a log `read_log` did not read ("" if
    it is gone)."""
    path = Path(log.path)
    return _sha256(path) if path.is_file() else ""


def compare(
    paths: Iterable[str | os.PathLike[str] | Log],
    methods: Sequence[str] | None = None,
    outages: Iterable[object] = (),
    sweep: tuple[float, float] | None = None,
    *,
    format: str | None = None,
    columns: Mapping[str, str] | str | None = None,
    speed_unit: str | None = None,
    accel_unit: str | None = None,
    provider: str | None = None,
    **options: Any,
) -> pd.DataFrame:
    """Score every method on each log and rank them, as `gpsg-viz compare --json` does.

    Every log is read and checked before any is replayed, so a log no outage fits is
    refused before the work on the others.

    Args:
        paths: The logs: paths (read with the reader options below) or logs from
            `read_log`.
        methods: As `replay`'s; by default `compare`'s: vd:1, vd:5, vd:9, ad, kf, hold.
        outages: As `replay`'s.
        sweep: As `replay`'s; without outages or a sweep, 30 s outages every 10 s
            (`compare`'s default).
        format: Reader option, as `read_log`'s, for every path.
        columns: Reader option, as `read_log`'s.
        speed_unit: Reader option, as `read_log`'s.
        accel_unit: Reader option, as `read_log`'s.
        provider: Reader option, as `read_log`'s.
        **options: As `replay`'s (`gps_lag`, `start`, `reference`, ...).

    Returns:
        One row per log and method, best first within each log: `log` (the path), then
        the ranking's numbers as `compare --json` has them under `ranking`
        (`end_abs_kmh_mean`, `rank`, `verdict`, ...; `vs_best`'s block spread into
        `mean_diff_kmh`, `mean_diff_low_kmh`, ...).
    """
    import pandas as pd

    from gpsg_viz.replay_report import ranking

    processes = processes_of(options)
    outages = outages_of(outages)
    if sweep is None and not outages:
        sweep = COMPARE_SWEEP
    reader = {
        "format": format,
        "columns": columns,
        "speed_unit": speed_unit,
        "accel_unit": accel_unit,
        "provider": provider,
    }
    planned = []
    for item in paths if not isinstance(paths, str | os.PathLike) else [paths]:
        log = item if isinstance(item, Log) else read_log(item, **reader)
        planned.append(_plan(log, methods, outages, sweep, None, ALL_METHODS, options))
    reference = reference_speed(options)
    frames = []
    for plan in planned:
        outcome = run_log(plan, reference, processes)
        for warning in outcome.warnings:
            warnings.warn(f"{plan.log.path}: {warning}", stacklevel=2)
        entries = ranking(outcome.replay, outcome.sweep)
        rows = ranking_rows(entries, list(outcome.replay.methods))
        table = frame(rows, RANKING_COLUMNS)
        table.insert(0, "log", str(plan.log.path))
        frames.append(table)
    if not frames:
        return frame([], ("log", *RANKING_COLUMNS))
    return pd.concat(frames, ignore_index=True)
