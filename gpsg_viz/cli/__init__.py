"""The `gpsg-viz` command: options into one configuration, then read, replay, record.

One module per command (gpsg_viz.cli.commands), the options declared once
(options), what an invocation prints (output); process-wide settings, signals
and exit codes belong to gpsg_viz.runtime, at the entry point.
"""

from __future__ import annotations

from typing import Annotated

import typer

from gpsg_viz import __version__

from .commands import compare, fleet, info, replay, report, simulate
from .conventions import CONTEXT_SETTINGS, Command, Group, ReplayCommand
from .output import Session

app = typer.Typer(
    name="gpsg-viz",
    help="Replay GPS + G-sensor car-navigation logs through the thesis speed-correction "
    "method and save every intermediate as a Rerun recording (.rrd).",
    no_args_is_help=True,
    add_completion=True,  # --install-completion, --show-completion (docs/reference/options.md)
    pretty_exceptions_enable=False,
    cls=Group,
    context_settings=CONTEXT_SETTINGS,  # -h as --help, on every command
    rich_markup_mode=None,  # plain help and errors (conventions.py)
)


def _print_version(value: bool) -> None:
    if value:
        typer.echo(f"gpsg-viz {__version__}")
        raise typer.Exit(0)


@app.callback()
def _global(
    ctx: typer.Context,
    debug: Annotated[
        bool, typer.Option("--debug", help="Show Python tracebacks on errors.")
    ] = False,
    version: Annotated[
        bool,
        typer.Option(
            "--version", callback=_print_version, is_eager=True, help="Print the version and exit."
        ),
    ] = False,
) -> None:
    ctx.obj = Session(debug=debug)  # one per invocation: nothing carries over to the next


# the command list of `gpsg-viz --help`, one line each at 80 columns
app.command(cls=ReplayCommand)(replay.replay)
app.command(cls=Command, short_help="Score every method on each LOG; no recording.")(
    compare.compare
)
app.command(cls=Command, short_help="Describe LOG: format, rates, GPS gaps, warnings.")(info.info)
app.command(cls=Command, short_help="Write a seeded synthetic drive like the thesis's.")(
    simulate.simulate
)
app.command(cls=Command, short_help="Score every method on many logs on Dask, resumably.")(
    fleet.fleet
)
app.command(cls=Command, short_help="Rebuild a fleet folder's report.html (no replay).")(
    report.report
)


def main() -> None:
    """Run the app on sys.argv (the process itself is set up by gpsg_viz.runtime)."""
    app()
