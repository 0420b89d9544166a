"""`gpsg-viz info`: what a log holds, before replaying it."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from gpsg_viz import json_text
from gpsg_viz.logs import read_log

from ..contradictions import unit_warnings
from ..options import InputOptions, with_option_groups
from ..output import session


@with_option_groups
def info(
    ctx: typer.Context,
    log: Annotated[Path, typer.Argument(metavar="LOG", help="Device log to describe.")],
    *,
    source: InputOptions,
    as_json: Annotated[bool, typer.Option("--json", help="Print the summary as JSON.")] = False,
) -> None:
    """Describe LOG: format, duration, fixes and samples, rates, GPS gaps, skipped lines,
    and what its calibrations cannot do (warnings).

    Examples:

      gpsg-viz info recordings/thesis_drive.log

      gpsg-viz info drive.csv --json | jq .gps_gaps
    """
    from gpsg_viz.logs.info.summary import log_summary, summary_lines
    from gpsg_viz.pipeline.health import calibration_health

    options = source.reader_options()
    run = session(ctx)
    with run.user_errors():  # the printing too: a full or closed stdout is one line
        read = read_log(log, source.log_format, options=options)
        for line in unit_warnings(read, options):
            run.note(line)
        summary = log_summary(read)
        health = calibration_health(read)
        summary["suggested_options"] = health.pop("suggested")
        summary["calibration"] = health
        if as_json:
            typer.echo(json_text.dumps(summary))
        else:
            lines = summary_lines(summary)
            axis = summary["calibration"].get("filter_axis")
            if axis is not None:
                lines.append(f"{'kf axis':<28}{axis['text']}")
            lines += [f"warning: {line}" for line in summary["calibration"]["warnings"]]
            typer.echo("\n".join(lines))
