"""`gpsg-viz compare`: score every method on each log, as a table or one JSON document."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from gpsg_viz import json_text
from gpsg_viz.config import ALL_METHODS
from gpsg_viz.pipeline.orchestrate import plan_log, run_log

from .. import inputs
from ..contradictions import bias_warning, unit_warnings
from ..options import (
    InputOptions,
    MethodOptions,
    OutageOptions,
    ScoringOptions,
    build_config,
    methods_shown,
    with_option_groups,
)
from ..output import session

# Without outage options, compare (and fleet) sweep 30 s outages every 10 s: the sweep the
# published scores use (benchmarks/real_scores.py, the README's real drives and
# docs/device_matrix.md), 30 s being the thesis's outage and mark, and 10 s apart giving
# enough outages to rank on a two-minute drive (8 on the shipped sample); each window is
# replayed alone, so they may overlap.
DEFAULT_SWEEP: tuple[float, float] = (10.0, 30.0)  # (every_s, length_s)


def default_sweep_line() -> str:
    """The one line that says a default sweep is run, and the options that ask for it."""
    every_s, length_s = DEFAULT_SWEEP
    return (
        f"no --outage or --outage-every given: sweeping {length_s:g} s outages every "
        f"{every_s:g} s (--outage-every {every_s:g} --outage-length {length_s:g})"
    )


def sweep_defaults() -> dict[str, str]:
    """The outage options' defaults as compare's and the fleet's --help show them."""
    every_s, length_s = DEFAULT_SWEEP
    return {
        "outage_every": f"{every_s:g}, unless --outage",
        "outage_length": f"{length_s:g}, unless --outage",
    }


@with_option_groups(defaults={"method": methods_shown(ALL_METHODS), **sweep_defaults()})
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

    Default methods: vd:1 vd:5 vd:9 ad kf hold (plus the uncorrected sensor). Without
    --outage or --outage-every: 30 s outages every 10 s. For regression checks in scripts.

    Examples:

      gpsg-viz compare recordings/thesis_drive.log --outage-every 10 --outage-length 30

      gpsg-viz compare a.log b.log --outage 60:90 --json > scores.json
    """
    from gpsg_viz.replay_report import (
        metrics_document,
        ranking,
        ranking_line,
        reference_summary,
        summary_rows,
        sweep_rows,
        text_table,
    )

    run = session(ctx)
    run.quiet = as_json
    options = source.reader_options()
    config = build_config(methods, outages, default_methods=ALL_METHODS)
    swept = outages.sweep()
    default = not outages.outage and swept is None
    if default:
        swept = DEFAULT_SWEEP
    documents = []
    with run.user_errors():
        # every log read and checked (its windows found) before any is replayed: a log no
        # window fits is refused before the work on the others
        planned = []
        for path in logs:
            log, sha256 = inputs.read_hashed(run, path, source.log_format, options)
            for line in (*unit_warnings(log, options), bias_warning(log, config.bias_counts)):
                if line:
                    run.note(line)
            planned.append((path, log, sha256, plan_log(log, config, swept), list(run.notes)))
            run.notes.clear()
        if default:
            planned[0][4].insert(0, default_sweep_line())
        reference = inputs.read_reference(run, scoring.reference, scoring.reference_columns)
        for path, log, sha256, plan, notes in planned:
            run.notes.extend(notes)
            outcome = run_log(plan, reference, outages.processes())
            run.note_warnings(log.path, outcome.warnings)
            result, sweep_result = outcome.replay, outcome.sweep
            run.flush_notes()
            ranked = ranking(result, sweep_result)
            if as_json:
                document = metrics_document(
                    result, str(path), sha256, log.format, sweep_result, as_text=True
                )
                if default:
                    every_s, length_s = DEFAULT_SWEEP
                    document["sweep"]["default"] = {"every_s": every_s, "length_s": length_s}
                document["ranking"] = ranked
                documents.append(document)
                continue
            typer.echo(f"== {path} ({len(log.fixes)} epochs, GPS lag {result.gps_lag_s:.2f} s)")
            if (aligned := reference_summary(result)) is not None:
                typer.echo(aligned)
            typer.echo(text_table(*summary_rows(result)))
            if sweep_result is not None:
                typer.echo(f"outage sweep: {len(sweep_result.windows)} windows")
                typer.echo(text_table(*sweep_rows(sweep_result)))
            typer.echo(ranking_line(ranked))
            typer.echo("")
    if as_json:
        typer.echo(json_text.dumps(documents))
