"""`gpsg-viz replay`: one log through every method, into a recording and a metrics file."""

from __future__ import annotations

import contextlib
import dataclasses
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from gpsg_viz import json_text, runtime
from gpsg_viz.atomic import atomic_output, check_output
from gpsg_viz.config import DEFAULT_METHODS, Outage, ReplayConfig, format_outage
from gpsg_viz.errors import UsageError
from gpsg_viz.export import export_format, write_export
from gpsg_viz.logs import Log
from gpsg_viz.logs.options import ReaderOptions
from gpsg_viz.sinks import Sinks, connect_url

from .. import inputs, pipeline
from ..options import (
    InputOptions,
    MethodOptions,
    OutageOptions,
    PredictorOptions,
    Quiet,
    ScoringOptions,
    build_config,
    with_option_groups,
)
from ..output import Session, bad_parameter, session

if TYPE_CHECKING:
    from gpsg_viz.record import Recording


@with_option_groups
def replay(
    ctx: typer.Context,
    log: Annotated[Path, typer.Argument(metavar="LOG", help="Device log to replay.")],
    *,
    save: Annotated[
        Path | None, typer.Option("--save", help="Write the Rerun recording here (.rrd).")
    ] = None,
    spawn: Annotated[
        bool, typer.Option("--spawn", help="Open a Rerun viewer and stream the recording to it.")
    ] = False,
    connect: Annotated[
        str | None,
        typer.Option(
            "--connect",
            metavar="ADDR",
            help="Stream the recording to a viewer running at HOST:PORT (or its rerun+http "
            "URL); with --save, both.",
        ),
    ] = None,
    stdout: Annotated[
        bool,
        typer.Option("--stdout", help="Write the recording to standard output, for `rerun -`."),
    ] = False,
    methods: MethodOptions,
    outages: OutageOptions,
    sweep_window: Annotated[
        int | None,
        typer.Option(
            "--sweep-window",
            metavar="N",
            help="With a sweep: replay and record its window N (counted from 1, as the "
            "metrics' sweep.windows_s lists them) with GPS withheld, the same as --outage "
            "START:END for it; the sweep is scored whole as ever.",
        ),
    ] = None,
    metrics_json: Annotated[
        Path | None,
        typer.Option("--metrics-json", help="Write the metrics as JSON here (or --json)."),
    ] = None,
    export: Annotated[
        Path | None,
        typer.Option(
            "--export",
            metavar="OUT.csv|OUT.parquet",
            help="Write one row per epoch (GPS, every method's speed and flags, the filter's "
            "state, the calibrations) as CSV or Parquet, by the extension.",
        ),
    ] = None,
    json_path: Annotated[  # compare's name for it; hidden, so --help's columns stay as they are
        Path | None, typer.Option("--json", hidden=True, help="Same as --metrics-json.")
    ] = None,
    source: InputOptions,
    scoring: ScoringOptions,
    predictor: PredictorOptions,
    quiet: Quiet = False,
) -> None:
    """Replay LOG through every method and save the recording.

    Default methods: vd:1 vd:5 vd:9 ad (plus the uncorrected sensor).

    Examples:

      gpsg-viz replay recordings/thesis_drive.log --save drive.rrd

      gpsg-viz replay drive.log --outage 74 --method vd:9 --method ad --metrics-json m.json

      gpsg-viz replay drive.log --outage 74 --spawn

      gpsg-viz replay drive.log --stdout | rerun -

      gpsg-viz replay drive.log --outage-every 10 --outage-length 30 --method kf

      gpsg-viz replay drive.log --outage-every 60 --outage-length 30 --sweep-window 3 --spawn
    """
    run = session(ctx)
    run.quiet = quiet
    if json_path is not None:
        if metrics_json is not None and metrics_json != json_path:
            raise typer.BadParameter("give --metrics-json or --json, not both", param_hint="--json")
        metrics_json = json_path
    sinks = _sinks(save, connect, spawn, stdout)
    _check_targets(save, metrics_json, stdout, export)
    options = source.reader_options()
    config = build_config(methods, outages, predictor, default_methods=DEFAULT_METHODS)
    swept = outages.sweep()
    _check_sweep_window(sweep_window, swept, outages)
    with run.user_errors():
        _run(
            run,
            log,
            config,
            swept,
            sinks,
            metrics_json,
            source.log_format,
            options,
            scoring.reference,
            export,
            sweep_window,
        )


def _check_sweep_window(
    number: int | None, swept: tuple[float, float] | None, outages: OutageOptions
) -> None:
    """`--sweep-window` without a sweep, below 1 or beside `--outage`: a usage error before any
    work (past the last window is one once the log says how many it has)."""
    if number is None:
        return
    if swept is None:
        why = "needs --outage-every and --outage-length"
    elif number < 1:
        why = f"windows are counted from 1, got {number}"
    elif outages.outage:
        why = "give it or --outage, not both"
    else:
        return
    raise typer.BadParameter(why, param_hint="--sweep-window")


def _window_config(config: ReplayConfig, windows: list, number: int) -> ReplayConfig:
    """The replay's configuration with GPS withheld in the sweep's window `number` (from 1),
    as the sweep replays it."""
    if number > len(windows):
        raise UsageError(
            f"this log has {len(windows)} sweep windows, not {number}",
            "--sweep-window",
        )
    return dataclasses.replace(config, outages=(Outage(*windows[number - 1]),))


def _sinks(save: Path | None, connect: str | None, spawn: bool, stdout: bool) -> Sinks:
    """The recording's sinks from the options; a pair Rerun cannot serve is a usage error."""
    try:
        url = None if connect is None else connect_url(connect)
        sinks = Sinks(save=save, connect=url, spawn=spawn, stdout=stdout)
        sinks.check_usage()
    except UsageError as exc:
        raise bad_parameter(exc) from None
    return sinks


def _check_targets(
    save: Path | None,
    metrics_json: Path | None,
    stdout: bool = False,
    export: Path | None = None,
) -> None:
    """Outputs that cannot both be written are a usage error, before any work (exit 2)."""
    for option, target in (("--save", save), ("--metrics-json", metrics_json)):
        if target is not None and str(target) == "-":
            if stdout:
                why = "standard output carries the recording (--stdout)"
            elif option == "--save":
                why = "use --stdout to stream the recording for `rerun -`"
            else:
                why = "standard output would mix with the tables"
            raise typer.BadParameter(f"'-' is not a file: give a path ({why})", param_hint=option)
    if export is not None:
        try:
            export_format(export)
        except UsageError as exc:
            raise bad_parameter(exc) from None
    named = [("--save", save), ("--metrics-json", metrics_json), ("--export", export)]
    given = [(option, target.resolve()) for option, target in named if target is not None]
    for number, (option, target) in enumerate(given):
        for earlier, other in given[:number]:
            if target == other:
                raise typer.BadParameter(
                    f"{earlier} and {option} would both be written to {target}",
                    param_hint=option,
                )


@contextlib.contextmanager
def _recording(
    sinks: Sinks,
    log: Log,
    config: ReplayConfig,
    sha256: str,
    input_name: str,
    options: ReaderOptions,
    sweep: tuple[float, float] | None = None,
    sweep_window: int | None = None,
) -> Iterator[Recording | None]:
    """The recording being written or streamed, or None without a sink."""
    if not sinks.any:
        yield None
        return
    from gpsg_viz.record import open_recording
    from gpsg_viz.record.header import RunInfo

    run = RunInfo(tuple(sys.argv), input_name, sha256, options.to_dict(), sweep, sweep_window)
    with open_recording(
        sinks.save, log, config.to_json(), sha256, input_name, run, sinks=sinks
    ) as recording:
        yield recording


def _run(
    run: Session,
    path: Path,
    config: ReplayConfig,
    swept: tuple[float, float] | None,
    sinks: Sinks,
    metrics_json: Path | None,
    log_format: str | None,
    options: ReaderOptions,
    reference: Path | None = None,
    export: Path | None = None,
    sweep_window: int | None = None,
) -> None:
    from gpsg_viz.replay_report import (
        calibration_summary,
        metrics_document,
        summary_rows,
        sweep_rows,
        text_table,
    )

    save = sinks.save
    for target in (save, metrics_json, export):  # before the work: a second output failing late
        if target is not None:  # would leave the first one written
            check_output(target)
    sinks.check_reachable()
    pending_sha256 = inputs.sha256_in_background(path)
    if sinks.any:
        # Rerun's import (~0.3 s, one CPU) while the input is hashed, rather than
        # after the read, whose workers already keep both CPUs busy
        import gpsg_viz.record  # noqa: F401
    log = inputs.read(run, path, log_format, options)
    sha256 = pending_sha256()
    windows = pipeline.windows(log, config, swept)
    if sweep_window is not None:
        config = _window_config(config, windows, sweep_window)
    with _recording(
        sinks, log, config, sha256, path.name, options, swept, sweep_window
    ) as recording:
        if recording is not None:
            recording.record_samples()  # Rerun writes them while the method runs
        result, sweep_result = pipeline.replay_and_sweep(run, log, config, windows, reference)
        runtime.check_interrupted()
        if recording is not None:
            recording.record_replay(result, sweep_result)
    if save is not None:
        run.written.append(save)
    if metrics_json is not None:
        document = metrics_document(
            result, str(path), sha256, log.format, sweep_result, sweep_window
        )
        with atomic_output(metrics_json) as temporary:
            temporary.write_text(json_text.dumps(document) + "\n")
        run.written.append(metrics_json)
    if export is not None:
        write_export(export, result, log)
        run.written.append(export)
    run.flush_notes()
    if not run.quiet:
        aside = sinks.stdout  # standard output holds the recording: the tables go to stderr
        typer.echo(text_table(*summary_rows(result)), err=aside)
        if sweep_result is not None:
            windows_line = f"\noutage sweep: {len(sweep_result.windows)} windows of {swept[1]:g} s"
            typer.echo(windows_line, err=aside)
            typer.echo(text_table(*sweep_rows(sweep_result)), err=aside)
            if sweep_window is not None:
                done = "replayed and recorded" if sinks.any else "replayed (the first table)"
                typer.echo(
                    f"{done} with GPS withheld: window {sweep_window} of "
                    f"{len(sweep_result.windows)} (the same as --outage "
                    f"{format_outage(config.outages[0])})",
                    err=aside,
                )
        run.say(f"{len(log.fixes)} epochs; {calibration_summary(result)}; {sinks.described()}")
