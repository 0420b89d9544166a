"""`python -m gpsg_viz`: the CLI. Ctrl-C or SIGTERM while it is still starting up exits 130 too."""

import os
import signal
import sys


def _interrupt(_signum: int, _frame: object) -> None:
    raise KeyboardInterrupt


def run() -> None:
    """Import the CLI (about half a second: numpy, typer) and run it, interruptible throughout."""
    signal.signal(signal.SIGTERM, _interrupt)  # main() installs its own handlers once imported
    try:
        from gpsg_viz.cli import main

        main()
    except KeyboardInterrupt:  # while importing, or before main() is ready for it
        sys.stderr.write("gpsg-viz: interrupted; no output was changed\n")
        sys.stderr.flush()
        os._exit(130)  # not sys.exit: see gpsg_viz.cli._exit_interrupted


if __name__ == "__main__":
    run()
