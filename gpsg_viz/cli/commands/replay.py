"""`gpsg-viz replay`: one log through every method, into a recording and a metrics file."""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from gpsg_viz import json_text, runtime
from gpsg_viz.atomic import Outputs, check_output, no_space_named
from gpsg_viz.config import DEFAULT_METHODS, ReplayConfig, format_outage
from gpsg_viz.errors import UsageError
from gpsg_viz.export import export_format, write_table
from gpsg_viz.logs.options import ReaderOptions
from gpsg_viz.pipeline.orchestrate import LogPlan, plan_log, run_log, window_plan
from gpsg_viz.redact import MASK, redact
from gpsg_viz.sinks import Sinks

from .. import inputs
from ..contradictions import bias_warning, suffix_warning, unit_warnings
from ..options import (
    InputOptions,
    MethodOptions,
    OutageOptions,
    PredictorOptions,
    Quiet,
    RecordingOptions,
    ReplayFileOptions,
    ScoringOptions,
    build_config,
    with_option_groups,
)
from ..output import Session, bad_parameter, session

if TYPE_CHECKING:
    from gpsg_viz.record import Recording


@dataclass(frozen=True)
class ReplayJob:
    """What one replay does: the log and how it is read, the configuration, the sweep (and
    its window to replay and record), the reference speed."""

    path: Path
    log_format: str | None
    reader: ReaderOptions
    config: ReplayConfig
    sweep: tuple[float, float] | None = None
    sweep_window: int | None = None
    reference: Path | None = None
    reference_columns: str | None = None  # --reference-columns: its columns by header name
    processes: int = 1  # --jobs: the sweep's


@dataclass(frozen=True)
class ReplayOutputs:
    """Where one replay goes: the recording's sinks, the metrics JSON, the per-epoch export."""

    sinks: Sinks
    metrics_json: Path | None = None
    export: Path | None = None
    print_json: bool = False  # --json: the metrics document on standard output, no tables

    def files(self) -> tuple[Path, ...]:
        """The files this replay writes (recording, metrics, export), each checked before the
        work."""
        named = (self.sinks.save, self.metrics_json, self.export)
        return tuple(target for target in named if target is not None)


@with_option_groups
def replay(
    ctx: typer.Context,
    log: Annotated[Path, typer.Argument(metavar="LOG", help="Device log to replay.")],
    *,
    recording: RecordingOptions,
    methods: MethodOptions,
    outages: OutageOptions,
    sweep_window: Annotated[
        int | None,
        typer.Option(
            "--sweep-window",
            metavar="N",
            show_default="none",
            help="With a sweep: replay and record its window N (counted from 1, as the "
            "metrics' sweep.windows_s lists them) with GPS withheld, the same as --outage "
            "START:END for it; the sweep is scored whole as ever.",
        ),
    ] = None,
    files: ReplayFileOptions,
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
    metrics_json = files.metrics_path()
    outputs = ReplayOutputs(recording.sinks(), metrics_json, files.export, files.as_json)
    _check_targets(outputs)
    _check_not_inputs(outputs, (("LOG", log), ("--reference", scoring.reference)))
    options = source.reader_options()
    config = build_config(methods, outages, predictor, default_methods=DEFAULT_METHODS)
    swept = outages.sweep()
    _check_sweep_window(sweep_window, swept, outages)
    job = ReplayJob(
        log,
        source.log_format,
        options,
        config,
        swept,
        sweep_window,
        scoring.reference,
        scoring.reference_columns,
        outages.processes(),
    )
    with run.user_errors():
        for line in (
            suffix_warning("--save", outputs.sinks.save, (".rrd",), "a Rerun recording"),
            suffix_warning("--metrics-json", metrics_json, (".json",), "JSON"),
        ):
            if line:
                run.note(line)
        _run(run, job, outputs)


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


def _window_plan(plan: LogPlan, number: int) -> LogPlan:
    """The plan with GPS withheld in the sweep's window `number` (from 1) alone (the sweep
    itself is planned whole)."""
    planned = window_plan(plan, number)
    if planned is None:
        raise UsageError(
            f"this log has {len(plan.windows or ())} sweep windows, not {number}",
            "--sweep-window",
        )
    return planned


def _check_targets(outputs: ReplayOutputs) -> None:
    """Outputs that cannot both be written are a usage error, before any work (exit 2)."""
    save, metrics_json, export = outputs.sinks.save, outputs.metrics_json, outputs.export
    if outputs.print_json and outputs.sinks.stdout:
        raise typer.BadParameter(
            "standard output carries the recording (--stdout): write the metrics with "
            "--metrics-json PATH",
            param_hint="--json",
        )
    for option, target in (("--save", save), ("--metrics-json", metrics_json)):
        if target is not None and str(target) == "-":
            if outputs.sinks.stdout:
                why = "standard output carries the recording (--stdout)"
            elif option == "--save":
                why = "use --stdout to stream the recording for `rerun -`"
            else:
                why = "--json prints the metrics to standard output"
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


def _same_file(output: Path, source: Path) -> bool:
    """Whether writing `output` would replace `source`: the same path once resolved, or the
    same file (device and inode) under another name, a symbolic or a hard link."""
    with contextlib.suppress(OSError):
        if output.resolve() == source.resolve():
            return True
    try:
        return os.path.samefile(output, source)
    except OSError:  # one of them does not exist (yet)
        return False


def _check_not_inputs(outputs: ReplayOutputs, sources: tuple[tuple[str, Path | None], ...]) -> None:
    """An output that is an input (`--save drive.log` for LOG drive.log) is a usage error,
    before any work (exit 2): it would be replaced by what is made from it."""
    named = (
        ("--save", outputs.sinks.save),
        ("--metrics-json", outputs.metrics_json),
        ("--export", outputs.export),
    )
    for option, target in named:
        if target is None:
            continue
        for what, source in sources:
            if source is not None and _same_file(target, source):
                raise typer.BadParameter(
                    f"{target} is the input {what}: it would be overwritten; give another path",
                    param_hint=option,
                )


def recorded_argv(argv: list[str]) -> tuple[str, ...]:
    """The command line as the recording keeps it: credentials masked, in URLs (`redact`) and
    in a --connect address given without a scheme (`user:secret@host:9876`)."""
    shown = []
    after_connect = False
    for arg in argv:
        prefix, value = ("", arg) if after_connect else ("--connect=", arg[len("--connect=") :])
        if (after_connect or arg.startswith(prefix)) and "@" in value and "://" not in value:
            arg = f"{prefix}{MASK}@{value.rpartition('@')[2]}"
        after_connect = arg == "--connect"
        shown.append(redact(arg))
    return tuple(shown)


@contextlib.contextmanager
def _recording(
    job: ReplayJob, plan: LogPlan, sinks: Sinks, sha256: str, temporary: Path | None
) -> Iterator[Recording | None]:
    """The recording being written (to `temporary`, renamed by the caller) or streamed, or
    None without a sink."""
    if not sinks.any:
        yield None
        return
    from gpsg_viz.record import open_recording
    from gpsg_viz.record.header import RunInfo

    name = job.path.name
    argv = recorded_argv(sys.argv)
    run = RunInfo(argv, name, sha256, job.reader.to_dict(), job.sweep, job.sweep_window)
    with open_recording(
        sinks.save,
        plan.log,
        plan.config.to_json(),
        sha256,
        name,
        run,
        sinks=sinks,
        temporary=temporary,
    ) as recording:
        yield recording


def _import_recorder() -> None:
    """Import the recorder (and Rerun) ahead of its use, to overlap the input's hashing."""
    import gpsg_viz.record  # noqa: F401


def _run(run: Session, job: ReplayJob, outputs: ReplayOutputs) -> None:
    from gpsg_viz.replay_report import (
        calibration_summary,
        metrics_document,
        reference_summary,
        summary_rows,
        sweep_rows,
        text_table,
    )

    sinks, metrics_json, export = outputs.sinks, outputs.metrics_json, outputs.export
    for target in outputs.files():  # before the work: a second output failing late
        check_output(target)  # would leave the first one written
    sinks.check_reachable()
    # Rerun's import (~0.3 s, one CPU) while the input is hashed, rather than after the
    # read, whose workers already keep both CPUs busy
    meanwhile = _import_recorder if sinks.any else None
    log, sha256 = inputs.read_hashed(run, job.path, job.log_format, job.reader, meanwhile)
    for line in (*unit_warnings(log, job.reader), bias_warning(log, job.config.bias_counts)):
        if line:
            run.note(line)
    plan = plan_log(log, job.config, job.sweep)
    if job.sweep_window is not None:
        plan = _window_plan(plan, job.sweep_window)
    staged = Outputs()  # every output written to its temporary file, then all renamed
    document: dict | None = None  # the metrics, for --metrics-json and --json
    try:
        recorded = None if sinks.save is None else staged.stage(sinks.save)
        with _recording(job, plan, sinks, sha256, recorded) as recording:
            if recording is not None:
                recording.record_samples()  # Rerun writes them while the method runs
            reference = inputs.read_reference(run, job.reference, job.reference_columns)
            outcome = run_log(plan, reference, job.processes)
            run.note_warnings(log.path, outcome.warnings)
            result, sweep_result = outcome.replay, outcome.sweep
            runtime.check_interrupted()
            if recording is not None:
                recording.record_replay(result, sweep_result)
        if metrics_json is not None or outputs.print_json:
            document = metrics_document(
                result,
                str(job.path),
                sha256,
                log.format,
                sweep_result,
                job.sweep_window,
                as_text=True,  # written by json_text alone, below
            )
        if metrics_json is not None:
            temporary = staged.stage(metrics_json)
            with no_space_named(metrics_json):
                temporary.write_text(json_text.dumps(document) + "\n")
        if export is not None:
            temporary = staged.stage(export)
            with no_space_named(export):
                write_table(temporary, export_format(export), result, log)
        runtime.check_interrupted()
        staged.commit()
    finally:
        run.written.extend(staged.committed)
        staged.discard()
    run.flush_notes()
    if document is not None and outputs.print_json:  # the document instead of the tables
        typer.echo(json_text.dumps(document))
        run.say(f"{len(log.fixes)} epochs; {calibration_summary(result)}; {sinks.described()}")
        if (aligned := reference_summary(result)) is not None:
            run.say(aligned)
    elif not run.quiet:
        aside = sinks.stdout  # standard output holds the recording: the tables go to stderr
        typer.echo(text_table(*summary_rows(result)), err=aside)
        if sweep_result is not None and job.sweep is not None:
            length_s = job.sweep[1]
            windows_line = f"\noutage sweep: {len(sweep_result.windows)} windows of {length_s:g} s"
            typer.echo(windows_line, err=aside)
            typer.echo(text_table(*sweep_rows(sweep_result)), err=aside)
            if job.sweep_window is not None:
                done = "replayed and recorded" if sinks.any else "replayed (the first table)"
                typer.echo(
                    f"{done} with GPS withheld: window {job.sweep_window} of "
                    f"{len(sweep_result.windows)} (the same as --outage "
                    f"{format_outage(plan.config.outages[0])})",
                    err=aside,
                )
        run.say(f"{len(log.fixes)} epochs; {calibration_summary(result)}; {sinks.described()}")
        if (aligned := reference_summary(result)) is not None:
            run.say(aligned)
