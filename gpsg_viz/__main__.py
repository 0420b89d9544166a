"""`python -m gpsg_viz` and the `gpsg-viz` script: the CLI, run by gpsg_viz.runtime."""

from __future__ import annotations

from collections.abc import Callable

from gpsg_viz import runtime


def _load_main() -> Callable[[], object]:
    """Import the CLI (about half a second: numpy, typer) once the process is set up."""
    from gpsg_viz.cli import main

    return main


def run() -> None:
    """The entry point: process-wide settings, signals and exit codes all in gpsg_viz.runtime."""
    runtime.run(_load_main)


if __name__ == "__main__":
    run()
