"""`gpsg-viz compare`: score every method on each log, as a table or one JSON document."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from gpsg_viz import json_text
from gpsg_viz.config import ALL_METHODS
from gpsg_viz.pipeline.orchestrate import plan_log, run_log

from .. import inputs
from ..options import (
    InputOptions,
    MethodOptions,
    OutageOptions,
    ScoringOptions,
    build_config,
    with_option_groups,
)
from ..output import session


@with_option_groups
def compare(
    ctx: typer.Context,
    logs: Annotated[list[Path], typer.Argument(metavar="LOG...", help="Logs to replay.")],
    *,
    methods: MethodOptions,
    outages: OutageOptions,
    source: InputOptions,
    scoring: ScoringOptions,
    as_json: Annotated[
        bool, typer.Option("--json", help="Print one metrics document per log as a JSON list.")
    ] = False,
) -> None:
    """Replay each LOG with every method and print the scores; no recording is written.

    Default methods: vd:1 vd:5 vd:9 ad kf hold (plus the uncorrected sensor). For regression
    checks in scripts.

    Examples:

      gpsg-viz compare recordings/thesis_drive.log --outage-every 10 --outage-length 30

      gpsg-viz compare a.log b.log --outage 60:90 --json > scores.json
    """
    from gpsg_viz.replay_report import (
        metrics_document,
        ranking,
        ranking_line,
        summary_rows,
        sweep_rows,
        text_table,
    )

    run = session(ctx)
    run.quiet = as_json
    options = source.reader_options()
    config = build_config(methods, outages, default_methods=ALL_METHODS)
    swept = outages.sweep()
    documents = []
    with run.user_errors():
        if not outages.outage and swept is None:
            run.note(
                "no --outage or --outage-every given: nothing will be scored against withheld GPS"
            )
        for path in logs:
            log = inputs.read(run, path, source.log_format, options)
            plan = plan_log(log, config, swept)
            outcome = run_log(plan, inputs.read_reference(run, scoring.reference))
            run.note_warnings(log.path, outcome.warnings)
            result, sweep_result = outcome.replay, outcome.sweep
            run.flush_notes()
            ranked = ranking(result, sweep_result)
            if as_json:
                sha256 = inputs.file_sha256(path)
                document = metrics_document(result, str(path), sha256, log.format, sweep_result)
                document["ranking"] = ranked
                documents.append(document)
                continue
            typer.echo(f"== {path} ({len(log.fixes)} epochs, GPS lag {result.gps_lag_s:.2f} s)")
            typer.echo(text_table(*summary_rows(result)))
            if sweep_result is not None:
                typer.echo(f"outage sweep: {len(sweep_result.windows)} windows")
                typer.echo(text_table(*sweep_rows(sweep_result)))
            typer.echo(ranking_line(ranked))
            typer.echo("")
    if as_json:
        typer.echo(json_text.dumps(documents))
