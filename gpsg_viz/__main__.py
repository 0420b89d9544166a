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
    # numpy's OpenBLAS would start a thread per CPU for each `@` on a block of samples;
    # they spin between calls, against the reader's workers and Rerun's encoder (a day
    # at 125 Hz, 2 CPUs: 1.3 CPU-s more, 0.5 s slower). A value already set is kept.
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    try:
        from gpsg_viz.cli import main

        if _interrupted:
            raise KeyboardInterrupt
        main()
    except KeyboardInterrupt:  # while importing, or before main() is ready for it
        sys.stderr.write("gpsg-viz: interrupted; no output was changed\n")
        sys.stderr.flush()
        os._exit(130)  # not sys.exit: see gpsg_viz.cli._exit_interrupted
    except SystemExit as exc:  # how main() ends, whatever the outcome
        _exit_at_once(exc.code)


def _exit_at_once(code: object) -> None:
    """Exit with `code` without the interpreter's teardown, which has nothing left to do.

    By now every output is closed and renamed into place, the samples' temporary
    file is unlinked and Rerun's stream is flushed and disconnected; the teardown
    would only collect and free every object left (0.1 s after a day-long
    replay). Where stdout or stderr cannot be flushed (a closed pipe), or the code
    is a message, Python's own exit handles it as it always has.
    """
    if code is not None and not isinstance(code, int):
        raise SystemExit(code)
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except BaseException:
        raise SystemExit(code) from None
    os._exit(code or 0)


if __name__ == "__main__":
    run()
