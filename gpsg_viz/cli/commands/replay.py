"""`gpsg-viz replay`: one log through every method, into a recording and a metrics file."""

from __future__ import annotations

import contextlib
import json
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from gpsg_viz import runtime
from gpsg_viz.atomic import atomic_output, check_output
from gpsg_viz.config import DEFAULT_METHODS, ReplayConfig
from gpsg_viz.logs import Log
from gpsg_viz.logs.options import ReaderOptions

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
from ..output import Session, session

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
    methods: MethodOptions,
    outages: OutageOptions,
    metrics_json: Annotated[
        Path | None,
        typer.Option("--metrics-json", help="Write the metrics as JSON here (or --json)."),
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

      gpsg-viz replay drive.log --outage-every 10 --outage-length 30 --method kf
    """
    run = session(ctx)
    run.quiet = quiet
    if json_path is not None:
        if metrics_json is not None and metrics_json != json_path:
            raise typer.BadParameter("give --metrics-json or --json, not both", param_hint="--json")
        metrics_json = json_path
    _check_targets(save, metrics_json)
    options = source.reader_options()
    config = build_config(methods, outages, predictor, default_methods=DEFAULT_METHODS)
    swept = outages.sweep()
    with run.user_errors():
        _run(
            run,
            log,
            config,
            swept,
            save,
            metrics_json,
            source.log_format,
            options,
            scoring.reference,
        )


def _check_targets(save: Path | None, metrics_json: Path | None) -> None:
    """Outputs that cannot both be written are a usage error, before any work (exit 2)."""
    for option, target in (("--save", save), ("--metrics-json", metrics_json)):
        if target is not None and str(target) == "-":
            raise typer.BadParameter(
                "'-' is not a file: give a path (standard output would mix with the tables)",
                param_hint=option,
            )
    if save is not None and metrics_json is not None and save.resolve() == metrics_json.resolve():
        raise typer.BadParameter(
            f"the recording and the metrics would both be written to {save}",
            param_hint="--metrics-json",
        )


@contextlib.contextmanager
def _recording(
    save: Path | None,
    log: Log,
    config: ReplayConfig,
    sha256: str,
    input_name: str,
    options: ReaderOptions,
) -> Iterator[Recording | None]:
    """The .rrd being written for `--save`, or None without it."""
    if save is None:
        yield None
        return
    from gpsg_viz.record import open_recording
    from gpsg_viz.record.header import RunInfo

    run = RunInfo(tuple(sys.argv), input_name, sha256, options.to_dict())
    with open_recording(save, log, config.to_json(), sha256, input_name, run) as recording:
        yield recording


def _run(
    run: Session,
    path: Path,
    config: ReplayConfig,
    swept: tuple[float, float] | None,
    save: Path | None,
    metrics_json: Path | None,
    log_format: str | None,
    options: ReaderOptions,
    reference: Path | None = None,
) -> None:
    from gpsg_viz.report import (
        calibration_summary,
        metrics_document,
        summary_rows,
        sweep_rows,
        text_table,
    )

    for target in (save, metrics_json):  # before the work: a second output failing late
        if target is not None:  # would leave the first one written
            check_output(target)
    pending_sha256 = inputs.sha256_in_background(path)
    if save is not None:
        # Rerun's import (~0.3 s, one CPU) while the input is hashed, rather than
        # after the read, whose workers already keep both CPUs busy
        import gpsg_viz.record  # noqa: F401
    log = inputs.read(run, path, log_format, options)
    sha256 = pending_sha256()
    windows = pipeline.windows(log, config, swept)
    with _recording(save, log, config, sha256, path.name, options) as recording:
        if recording is not None:
            recording.record_samples()  # Rerun writes them while the method runs
        result, sweep_result = pipeline.replay_and_sweep(run, log, config, windows, reference)
        runtime.check_interrupted()
        if recording is not None:
            recording.record_replay(result, sweep_result)
    if save is not None:
        run.written.append(save)
    if metrics_json is not None:
        document = metrics_document(result, str(path), sha256, log.format, sweep_result)
        with atomic_output(metrics_json) as temporary:
            temporary.write_text(json.dumps(document, indent=2) + "\n")
        run.written.append(metrics_json)
    run.flush_notes()
    if not run.quiet:
        typer.echo(text_table(*summary_rows(result)))
        if sweep_result is not None:
            typer.echo(f"\noutage sweep: {len(sweep_result.windows)} windows of {swept[1]:g} s")
            typer.echo(text_table(*sweep_rows(sweep_result)))
        tail = f"saved {save}" if save is not None else "no recording saved (use --save OUT.rrd)"
        run.say(f"{len(log.fixes)} epochs; {calibration_summary(result)}; {tail}")
