"""`python -m gpsg_viz`: the CLI. Ctrl-C or SIGTERM while it is still starting up exits 130 too."""

import os
import signal
import sys

_interrupted = False


def _interrupt(_signum: int, _frame: object) -> None:
    global _interrupted
    _interrupted = True  # kept: the import system may swallow the KeyboardInterrupt
    raise KeyboardInterrupt


def _unraisable(hook_args) -> None:
    """A KeyboardInterrupt swallowed in a callback (import locks) is no traceback to show."""
    if not issubclass(hook_args.exc_type, KeyboardInterrupt):
        sys.__unraisablehook__(hook_args)


def run() -> None:
    """Import the CLI (about half a second: numpy, typer) and run it, interruptible throughout."""
    signal.signal(signal.SIGINT, _interrupt)  # main() installs its own handlers once imported
    signal.signal(signal.SIGTERM, _interrupt)
    sys.unraisablehook = _unraisable
    try:
        from gpsg_viz.cli import main

        if _interrupted:
            raise KeyboardInterrupt
        main()
    except KeyboardInterrupt:  # while importing, or before main() is ready for it
        sys.stderr.write("gpsg-viz: interrupted; no output was changed\n")
        sys.stderr.flush()
        os._exit(130)  # not sys.exit: see gpsg_viz.cli._exit_interrupted


if __name__ == "__main__":
    run()
