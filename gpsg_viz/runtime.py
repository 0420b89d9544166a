"""Everything the `gpsg-viz` command changes for its whole process, in one place.

Only the entry point (`gpsg_viz.__main__.run`) calls `run`; library calls
(read_log, replay, Recording) change nothing process-wide. Each setting says
what it was measured to buy on a simulated 6 h log at 125 Hz (71 MB, 2.7 M
samples), 2 CPUs shared with other work: `gpsg-viz replay LOG --save OUT.rrd -q`
as a whole process with the setting undone, 10 to 12 paired runs, medians.
Dropped for paying nothing measurable: `gc.freeze()` of the imported modules
(every collection of a 6 h read, replay and recording together takes 22 to 30 ms,
frozen or not; CPU time of the command -0.05 to +0.03 s).
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
from collections.abc import Callable
from typing import NoReturn

INTERRUPTED_EXIT = 130  # the shell's code for "ended by SIGINT"; SIGTERM exits with it too
INTERRUPTED_LINE = "gpsg-viz: interrupted; no output was changed"

# The reader's numpy workers, the input's hashing thread and the thread sending
# samples to Rerun drop the GIL for their work but take it back at every call,
# while the main thread runs Python (pynmea2, the method) and holds it; at
# Python's default 5 ms switch interval each of those calls can wait 5 ms. Set once
# for the whole command (it was switched on and off from the reader and the recorder).
# 0.1 ms against 5 ms: the command 0.03 to 0.09 s sooner; in one process, 8 paired
# runs, the read 0.12 s sooner and the method beside the sample thread 0.04 s.
SWITCH_INTERVAL_S = 1e-4

# numpy's OpenBLAS would start a thread per CPU for each `@` on a block of samples;
# they spin between calls, against the reader's workers and Rerun's encoder. A value
# the user already set is kept. One thread against one per CPU (2), 12 paired runs:
# 1.3 CPU-s less and 1.0 to 1.4 s sooner (a day, before: 1.3 CPU-s, 0.5 s).
OPENBLAS_THREADS = "1"


class _Interruption:
    """The one record of a SIGINT or SIGTERM: whether it came and whether it was told."""

    signalled = False  # stays set where a library swallows the KeyboardInterrupt
    told = False  # its one line is on stderr


def _on_signal(_signum: int, _frame: object) -> None:
    """SIGINT and SIGTERM: KeyboardInterrupt, so temporary outputs are removed on the way out.

    The flag stays set even when the KeyboardInterrupt is swallowed (pynmea2
    converts fields under a bare `except:`, the import system may drop it), and
    `check_interrupted` raises it again before any output is written.
    """
    _Interruption.signalled = True
    raise KeyboardInterrupt


def check_interrupted() -> None:
    """Raise KeyboardInterrupt again if a signal came and was swallowed since."""
    if _Interruption.signalled:
        raise KeyboardInterrupt


def tell_interrupted(line: str = INTERRUPTED_LINE) -> None:
    """Print the interruption's one line on stderr, once for the whole process."""
    if not _Interruption.told:
        _Interruption.told = True
        sys.stderr.write(line + "\n")


def _unraisable(hook_args) -> None:
    """A KeyboardInterrupt swallowed in a callback (import locks) is no traceback to show."""
    if not issubclass(hook_args.exc_type, KeyboardInterrupt):
        sys.__unraisablehook__(hook_args)


def _ignore_signals() -> None:
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, signal.SIG_IGN)


def set_up() -> None:
    """The process-wide settings, before the CLI (numpy, typer) is imported: the entry
    point's alone (and a benchmark's that times the command's parts)."""
    signal.signal(signal.SIGINT, _on_signal)  # first: the imports take half a second
    signal.signal(signal.SIGTERM, _on_signal)
    sys.unraisablehook = _unraisable
    os.environ.setdefault("OPENBLAS_NUM_THREADS", OPENBLAS_THREADS)  # before numpy loads
    sys.setswitchinterval(SWITCH_INTERVAL_S)


def dask_setup(_worker: object) -> None:
    """A `gpsg-viz fleet` LocalCluster worker process, set up before any task (Dask's preload
    of this module): SIGINT ignored. Ctrl-C in a terminal reaches the workers too; the
    command alone decides what it does (keeps what finished, stops the workers at once),
    and without this each worker printed a traceback of its event loop."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def run(load_main: Callable[[], Callable[[], object]]) -> NoReturn:
    """Set the process up, import the CLI with `load_main`, run it, and exit with its code.

    Interruptible throughout: a signal while importing, parsing or working exits
    130 with one line, and every temporary output is removed on the way.
    """
    try:
        set_up()
        main = load_main()
        check_interrupted()
        main()
    except KeyboardInterrupt:  # while importing, or outside the command's own handling
        _exit_interrupted()
    except SystemExit as exc:  # how a typer app ends, whatever the outcome
        if exc.code == INTERRUPTED_EXIT:  # the command's, or typer's while parsing
            _exit_interrupted()
        _ignore_signals()  # the run is over: a signal now would only hide its exit status
        _exit_at_once(exc.code)
    _ignore_signals()
    _exit_at_once(0)


def _exit_interrupted() -> NoReturn:
    """Say it once and exit 130 at once.

    os._exit, not sys.exit: a KeyboardInterrupt that once passed through C code
    evaluating Python (imports of numpy) makes CPython end the process with
    SIGINT after a clean sys.exit, whatever signal it was. Temporary outputs are
    already removed on the way here.
    """
    _ignore_signals()  # exiting anyway: a second signal must not interrupt the exit
    with contextlib.suppress(Exception):
        tell_interrupted()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    os._exit(INTERRUPTED_EXIT)


def _exit_at_once(code: object) -> NoReturn:
    """Exit with `code` without the interpreter's teardown, which has nothing left to do.

    By now every output is closed and renamed into place, the samples' temporary
    file is unlinked and Rerun's stream is flushed and disconnected; the teardown
    would only collect and free every object left: 0.25 to 0.32 CPU-s and 0.27 s
    after a 6 h replay. Where stdout or stderr
    cannot be flushed (a closed pipe), or the code is a message, Python's own
    exit handles it as it always has.
    """
    if code is not None and not isinstance(code, int):
        raise SystemExit(code)
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except BaseException:
        raise SystemExit(code) from None
    os._exit(code or 0)
