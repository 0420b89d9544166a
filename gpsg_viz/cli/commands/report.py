"""`gpsg-viz report`: rebuild a fleet output's report.html from its table and per-log JSON."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ..output import session


def report(
    ctx: typer.Context,
    out: Annotated[Path, typer.Argument(metavar="DIR", help="A `gpsg-viz fleet --out` folder.")],
    stills: Annotated[
        bool,
        typer.Option(
            "--stills",
            help="Also picture each worst recording's speed view in the headless Rerun viewer "
            "(needs a source checkout and Mesa's Vulkan; stills made before are always reused).",
        ),
    ] = False,
    stills_limit: Annotated[
        float,
        typer.Option(
            "--stills-limit", metavar="SECONDS", min=1.0, help="Seconds allowed for all the stills."
        ),
    ] = 120.0,
) -> None:
    """Write DIR/report.html from DIR/fleet.parquet, DIR/logs and DIR/worst; nothing is replayed.

    Example:

      gpsg-viz report fleet --stills
    """
    from gpsg_viz.fleet.report import write_report

    run = session(ctx)
    with run.user_errors():
        target = write_report(out, stills=stills, stills_limit_s=stills_limit, say=run.say)
    typer.echo(f"wrote {target}")
