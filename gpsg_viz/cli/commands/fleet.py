"""`gpsg-viz fleet`: score many logs on a Dask cluster into one table, resumable."""

from __future__ import annotations

import contextlib
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import typer

from gpsg_viz import runtime
from gpsg_viz.config import ALL_METHODS

from ..options import (
    FleetOutageOptions,
    InputOptions,
    MethodOptions,
    PredictorOptions,
    Quiet,
    build_config,
    methods_shown,
    with_option_groups,
)
from ..output import Session, session
from .compare import DEFAULT_SWEEP, default_sweep_line, sweep_defaults

ERRORS_SHOWN = 5  # logs not scored listed on stderr; fleet.csv has them all


@dataclass(frozen=True)
class SchedulerTlsOptions:
    """The client's certificates for a tls:// --scheduler (Dask's Security)."""

    tls_ca: Annotated[
        Path | None,
        typer.Option(
            "--tls-ca",
            metavar="PEM",
            show_default="none",
            help="tls:// scheduler: the cluster's CA certificate (PEM).",
        ),
    ] = None
    tls_cert: Annotated[
        Path | None,
        typer.Option(
            "--tls-cert",
            metavar="PEM",
            show_default="none",
            help="tls:// scheduler: this client's certificate (PEM).",
        ),
    ] = None
    tls_key: Annotated[
        Path | None,
        typer.Option(
            "--tls-key",
            metavar="PEM",
            show_default="in --tls-cert",
            help="tls:// scheduler: the certificate's key (PEM), unless in --tls-cert.",
        ),
    ] = None

    def files(self):
        from gpsg_viz.fleet.engine import TlsFiles

        return TlsFiles(self.tls_ca, self.tls_cert, self.tls_key)


@with_option_groups(defaults={"method": methods_shown(ALL_METHODS), **sweep_defaults()})
def fleet(
    ctx: typer.Context,
    inputs: Annotated[
        list[str],
        typer.Argument(
            metavar="INPUT...",
            help="Log files, folders (searched for logs of every known format), globs or "
            "fsspec URLs.",
        ),
    ],
    *,
    out: Annotated[
        Path,
        typer.Option(
            "--out", metavar="DIR", help="Folder for the table, per-log JSON and recordings."
        ),
    ],
    methods: MethodOptions,
    outages: FleetOutageOptions,
    predictor: PredictorOptions,
    source: InputOptions,
    workers: Annotated[
        int | None,
        typer.Option(
            "--workers",
            metavar="N",
            min=0,
            show_default="one a core",
            help="Local Dask worker processes, one thread each; 0 runs every log in this process.",
        ),
    ] = None,
    scheduler: Annotated[
        str | None,
        typer.Option(
            "--scheduler",
            metavar="ADDR",
            show_default="none",
            help="Use the Dask cluster of this scheduler (tcp://HOST:8786).",
        ),
    ] = None,
    tls: SchedulerTlsOptions,
    worst: Annotated[
        int,
        typer.Option(
            "--worst",
            metavar="N",
            min=0,
            help="Record each method's N worst outages (against hold).",
        ),
    ] = 5,
    stills: Annotated[
        bool,
        typer.Option(
            "--stills", help="Picture the worst recordings in report.html (the headless viewer)."
        ),
    ] = False,
    rehash: Annotated[
        bool,
        typer.Option(
            "--rehash",
            help="Resuming: hash every log to check it, even one whose size, times and inode "
            "are those its result was scored on.",
        ),
    ] = False,
    quiet: Quiet = False,
) -> None:
    """Score every method on every INPUT log under each configuration, on a Dask cluster.

    Writes OUT/fleet.parquet and OUT/fleet.csv (one row per log, configuration and method),
    OUT/logs/KEY.json (each log's `compare --json` document), OUT/worst/*.rrd, OUT/run.json and
    OUT/report.html (one page over it all; `gpsg-viz report OUT` rebuilds it).
    Running again with the same options reuses every log already scored. Without --outage
    or --outage-every: compare's 30 s outages every 10 s.

    Examples:

      gpsg-viz fleet drives/ --out fleet --outage-every 60 --outage-length 10,30,60

      gpsg-viz fleet 'drives/**/*.log' --out fleet --outage-every 60 \\
          --outage-length 30 --scheduler tcp://127.0.0.1:8786
    """
    from gpsg_viz.fleet.engine import make_engine
    from gpsg_viz.fleet.plan import configurations
    from gpsg_viz.fleet.run import FleetRun, FleetSpec

    run = session(ctx)
    run.quiet = quiet
    if workers is not None and scheduler is not None:
        raise typer.BadParameter("give --workers or --scheduler, not both", param_hint="--workers")
    options = source.reader_options()
    config = build_config(methods, outages, predictor, default_methods=ALL_METHODS)
    lengths = outages.lengths_s()
    every = outages.outage_every
    default = not outages.outage and not lengths
    if default:  # compare's default sweep: the fleet scores what compare would
        every, length = DEFAULT_SWEEP
        lengths = [length]
    spec = FleetSpec(
        tuple(inputs),
        out,
        tuple(configurations(config, every, lengths, source.log_format, options)),
        worst,
        stills,
        rehash=rehash,
    )
    with run.user_errors():
        if default:
            run.note(default_sweep_line())  # held: a refusal stays one line
        engine = make_engine(workers, scheduler, tls.files())
        fleet_run = FleetRun(
            spec,
            engine,
            show_progress=not quiet,
            say=run.say,
            between_tasks=runtime.check_interrupted,
        )
        with engine, _interrupted_keeps(fleet_run, out):
            outcome = fleet_run.run()
        for note in outcome.notes:
            run.note(note)
        _report(run, outcome, out)
        if not outcome.scored_logs:
            run.flush_notes()
            typer.echo(
                f"gpsg-viz: error: no log could be scored ({len(outcome.results)} errors; "
                f"see {out / 'fleet.csv'})",
                err=True,
            )
            raise typer.Exit(1)


@contextlib.contextmanager
def _interrupted_keeps(fleet_run, out: Path):
    """Ctrl-C: say what was kept (every finished per-log file) before the 130 exit."""
    try:
        yield
    except KeyboardInterrupt:
        runtime.tell_interrupted(
            f"gpsg-viz: interrupted; {fleet_run.finished} finished logs kept in "
            f"{out / 'logs'} (the same command resumes)"
        )
        raise


def _report(run: Session, outcome, out: Path) -> None:
    from gpsg_viz.fleet.merge import fleet_tables
    from gpsg_viz.replay_report import text_table

    run.flush_notes()
    errors = sorted({r.message for r in outcome.results if r.status != "ok"})
    for message in errors[:ERRORS_SHOWN]:  # one line a log (each configuration says the same)
        run.say(f"not scored: {message}")
    if len(errors) > ERRORS_SHOWN:
        more = len(errors) - ERRORS_SHOWN
        run.say(f"... and {more} more not scored (status 'error' in fleet.csv)")
    if run.quiet:
        return
    for title, header, body in fleet_tables(outcome.rows):
        typer.echo(title)
        if body:
            typer.echo(text_table(header, body))
        typer.echo("")
    reused = len(outcome.plan.reused)
    report = f", {outcome.report}" if outcome.report is not None else ""
    typer.echo(
        f"{outcome.scored_logs} of {len(outcome.found.sources)} logs scored"
        + (f" ({reused} results reused)" if reused else "")
        + f"; wrote {out / 'fleet.parquet'}, {out / 'fleet.csv'}, {out / 'logs'}/, "
        f"{len(outcome.worst)} recordings in {out / 'worst'}/{report}"
    )
