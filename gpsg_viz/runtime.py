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
import errno
import logging
import os
import select
import signal
import sys
import threading
import time
import traceback
from collections.abc import Callable, Iterator
from typing import NoReturn, TypeVar

INTERRUPTED_EXIT = 130  # the shell's code for "ended by SIGINT"; SIGTERM exits with it too
INTERRUPTED_LINE = "gpsg-viz: interrupted; no output was changed"
# a reader that went away (`gpsg-viz compare ... | head -1`): the status a shell gives a tool
# that SIGPIPE ended (128 + 13), so `set -o pipefail` and $PIPESTATUS read it as they would
# for `cat` or `yes`; quietly, as those tools do. 0 would tell a script that all was written.
BROKEN_PIPE_EXIT = 141
NO_SPACE = (errno.ENOSPC, errno.EDQUOT, errno.EFBIG)

T = TypeVar("T")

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

# Under an address-space limit (`ulimit -v`, RLIMIT_AS) what counts is address space
# reserved, not memory used: Rerun's allocator (mimalloc) reserves a 1 GiB arena when
# Rerun is imported, glibc 64 MiB per thread that allocates, OpenBLAS a buffer (~40 MiB)
# per thread that first calls it. Where that buffer cannot be mapped OpenBLAS ends the
# process itself, from C ("Memory allocation still failed after 10 retries, giving up":
# exit 1, or an abort), so no Python handler runs and the temporary output stays (the next
# run removes it, atomic.remove_stale); elsewhere it is a MemoryError or "can't start new
# thread", one line. With `ulimit -v 2000000` the sample replay failed 8 times in 8; with
# the arena reserved in 64 MiB pieces and glibc held to two arenas (only where a limit is
# set) it passed 12 in 12 (the sample and a 40-minute log) and the 40-minute log replays
# under `ulimit -v 800000`: VmPeak 3.1 GiB -> 0.7 GiB, resident peak the same (0.25 GiB),
# wall time within the noise of 4 paired runs.
LIMITED_ARENA_RESERVE = "64MiB"
LIMITED_MALLOC_ARENAS = 2
_M_ARENA_MAX = -8  # glibc's mallopt parameter number

# Rerun's own log lines (gRPC retries, "Broken pipe", file-writer errors) on stderr, several
# to a failure the command already names in one line: off unless the user sets RUST_LOG
# (or runs with --debug).
RERUN_LOG_DEFAULT = "off"

WAIT_SLICE_S = 0.1  # a bounded wait looks for a signal this often

# `python -m cProfile -m gpsg_viz ...` writes nothing: the command ends with os._exit,
# before cProfile's own exit code runs. With this set to a path, the entry point profiles
# the whole command (imports included) and writes the stats there (pstats' format) just
# before it exits, whatever the exit code: `GPSG_VIZ_PROFILE=out.prof gpsg-viz compare ...`.
PROFILE_ENV = "GPSG_VIZ_PROFILE"


class _Profile:
    """The command's profiler, where PROFILE_ENV asked for one, and where it is written."""

    profiler = None  # a cProfile.Profile while the command runs
    path = ""


def _start_profile() -> None:
    """Profile the rest of the process where PROFILE_ENV names a file."""
    path = os.environ.get(PROFILE_ENV, "")
    if not path or _Profile.profiler is not None:
        return
    import cProfile

    _Profile.path = path
    _Profile.profiler = cProfile.Profile()
    _Profile.profiler.enable()


def _write_profile() -> None:
    """Stop the profiler and write its stats, once; a path that cannot be written is one
    line on stderr, and the command's own exit code stands."""
    profiler, _Profile.profiler = _Profile.profiler, None
    if profiler is None:
        return
    profiler.disable()
    try:
        profiler.dump_stats(_Profile.path)
    except OSError as exc:
        with contextlib.suppress(Exception):
            sys.stderr.write(f"gpsg-viz: cannot write the profile {_Profile.path}: {exc}\n")


class _Interruption:
    """The one record of a SIGINT or SIGTERM: whether it came and whether it was told."""

    signalled = False  # stays set where a library swallows the KeyboardInterrupt
    told = False  # its one line is on stderr
    deferring = False  # inside `signals_deferred`: noted, raised at its end
    held = False  # one came while deferring


def _on_signal(_signum: int, _frame: object) -> None:
    """SIGINT and SIGTERM: KeyboardInterrupt, so temporary outputs are removed on the way out.

    The flag stays set even when the KeyboardInterrupt is swallowed (pynmea2
    converts fields under a bare `except:`, the import system may drop it), and
    `check_interrupted` raises it again before any output is written.
    """
    _Interruption.signalled = True
    if _Interruption.deferring:
        _Interruption.held = True
        return
    raise KeyboardInterrupt


def check_interrupted() -> None:
    """Raise KeyboardInterrupt again if a signal came and was swallowed since."""
    if _Interruption.signalled:
        raise KeyboardInterrupt


@contextlib.contextmanager
def signals_deferred() -> Iterator[None]:
    """SIGINT and SIGTERM held back for the block (the renames that commit a run's outputs
    together), then raised at its end: a signal between two renames would leave some
    outputs new and some old. Python runs the handler in the main thread whichever thread
    the OS handed the signal to, so blocking it with pthread_sigmask would not hold it.
    Nothing changes where the command's handler is not installed (a library call)."""
    if _Interruption.deferring or threading.current_thread() is not threading.main_thread():
        yield
        return
    _Interruption.deferring = True
    try:
        yield
    finally:
        _Interruption.deferring = False
    if _Interruption.held:  # one that came meanwhile; an earlier one was the caller's to handle
        _Interruption.held = False
        raise KeyboardInterrupt


def wait_bounded(
    call: Callable[[], T],
    limit_s: float,
    name: str = "gpsg-wait",
    check: Callable[[], None] | None = None,
    check_every_s: float = 1.0,
) -> T:
    """`call()` on a daemon thread, waited for at most `limit_s`, in slices so that SIGINT
    and SIGTERM end the wait (KeyboardInterrupt) within WAIT_SLICE_S; `check()` is called
    every `check_every_s` of waiting and may raise to end it sooner.

    For native calls that can block on a peer with no timeout of their own (Rerun's
    set_sinks, disconnect and spawn on a viewer that went away): the main thread must
    not sit inside them, as Python runs signal handlers only between instructions.
    Past `limit_s` raises TimeoutError; the call is left to finish on its own.
    """
    found: dict[str, object] = {}
    done = threading.Event()

    def work() -> None:
        try:
            found["value"] = call()
        except BaseException as exc:  # handed to the waiting thread
            found["error"] = exc
        finally:
            done.set()

    threading.Thread(target=work, name=name, daemon=True).start()
    started = time.monotonic()
    deadline, checked = started + limit_s, started
    while not done.wait(WAIT_SLICE_S):
        check_interrupted()
        if check is not None and time.monotonic() - checked >= check_every_s:
            checked = time.monotonic()
            check()
        if time.monotonic() >= deadline:
            raise TimeoutError(f"no answer in {limit_s:g} s")
    if "error" in found:
        raise found["error"]  # type: ignore[misc]
    return found["value"]  # type: ignore[return-value]


def stdout_closed(fd: int = 1) -> bool:
    """Whether `fd` is a pipe or socket whose reader has gone (poll says POLLERR or POLLHUP),
    as opposed to a write error of another kind."""
    try:
        poller = select.poll()
        poller.register(fd, select.POLLOUT)
        return any(events & (select.POLLERR | select.POLLHUP) for _, events in poller.poll(0))
    except (OSError, ValueError, AttributeError):
        return False


def quiet_stdout() -> None:
    """Standard output onto /dev/null: a closed pipe must not raise again at the exit's flush."""
    with contextlib.suppress(OSError):
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, 1)
        os.close(null)


def _from_echo(exc: BaseException) -> bool:
    """Whether the error came out of click's `echo` (what the commands print with)."""
    return any(
        frame.f_code.co_name == "echo" and "click" in frame.f_code.co_filename
        for frame, _ in traceback.walk_tb(exc.__traceback__)
    )


def os_error_line(exc: OSError) -> str | None:
    """A write error a user can act on, in words: a full disk or standard output that takes
    no more; None for others (a bug of ours, reported as such)."""
    if exc.errno in NO_SPACE:
        where = exc.filename or ("standard output" if _from_echo(exc) else "an output")
        return f"no space left on device writing {where}"
    if _from_echo(exc):
        return f"cannot write to standard output: {exc.strerror or exc}"
    return None


def _address_space_limit() -> int | None:
    """RLIMIT_AS's soft limit in bytes (`ulimit -v`), or None when unlimited."""
    try:
        import resource
    except ImportError:  # not POSIX
        return None
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    return None if soft == resource.RLIM_INFINITY else soft


def out_of_memory(exc: BaseException) -> bool:
    """A MemoryError, or what running out of address space looks like elsewhere: a thread
    that cannot start, a library that cannot be mapped."""
    if isinstance(exc, MemoryError):
        return True
    text = str(exc)
    if isinstance(exc, RuntimeError):
        return "can't start new thread" in text
    if isinstance(exc, (ImportError, OSError)):
        return "failed to map segment" in text or "Cannot allocate memory" in text
    return False


def out_of_memory_line(exc: BaseException) -> str:
    """The one line for `out_of_memory(exc)`, with the address-space limit where one is set."""
    detail = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    limit = _address_space_limit()
    if limit is not None:
        detail += f"; the address-space limit (ulimit -v) is {limit / 2**20:.0f} MiB"
    return f"out of memory ({detail})"


def _limited_address_space() -> None:
    """Reserve address space in small pieces where RLIMIT_AS is set (see LIMITED_ARENA_RESERVE)."""
    if _address_space_limit() is None:
        return
    os.environ.setdefault("MIMALLOC_ARENA_RESERVE", LIMITED_ARENA_RESERVE)  # before Rerun loads
    with contextlib.suppress(OSError, AttributeError):
        import ctypes

        libc = ctypes.CDLL(None)
        if hasattr(libc, "mallopt"):
            libc.mallopt(_M_ARENA_MAX, LIMITED_MALLOC_ARENAS)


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


FORKED_SIGNALS = {signal.SIGINT, signal.SIGTERM}  # blocked over a fork for a share of work
PR_SET_PDEATHSIG = 1  # Linux prctl: the signal a child gets when its parent ends


def forked_child_set_up(parent: int) -> None:
    """A child forked for a share of the work (pipeline/forked.py), before it starts: SIGINT
    and SIGTERM ignored (Ctrl-C reaches the whole process group; the parent, told too, ends
    it: `Forked.close`), then unblocked (the parent blocks them over the fork), and SIGKILL
    when the parent (pid `parent`) ends without a word."""
    _ignore_signals()
    signal.pthread_sigmask(signal.SIG_UNBLOCK, FORKED_SIGNALS)
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    except (OSError, AttributeError):
        pass
    if os.getppid() != parent:  # the parent ended before the prctl (the child re-parented)
        os._exit(0)


def forked_child_exit() -> NoReturn:
    """Out of a forked child at once: no flush of the streams it inherited (another of the
    parent's threads may have held their locks at the fork), no atexit of the parent's."""
    os._exit(0)


def set_up() -> None:
    """The process-wide settings, before the CLI (numpy, typer) is imported: the entry
    point's alone (and a benchmark's that times the command's parts)."""
    signal.signal(signal.SIGINT, _on_signal)  # first: the imports take half a second
    signal.signal(signal.SIGTERM, _on_signal)
    sys.unraisablehook = _unraisable
    os.environ.setdefault("OPENBLAS_NUM_THREADS", OPENBLAS_THREADS)  # before numpy loads
    if "--debug" not in sys.argv[1:]:
        os.environ.setdefault("RUST_LOG", RERUN_LOG_DEFAULT)  # read when Rerun loads
    _limited_address_space()
    sys.setswitchinterval(SWITCH_INTERVAL_S)


def dask_setup(_worker: object) -> None:
    """A `gpsg-viz fleet` worker process, set up before any task (Dask's preload of this
    module; `dask worker --preload gpsg_viz.runtime` sets up a scheduler's the same).

    SIGINT ignored: Ctrl-C in a terminal reaches the workers too; the command alone decides
    what it does (keeps what finished, stops the workers at once), and without this each
    worker printed a traceback of its event loop. The entry point's switch interval, which
    the reader's threads are timed with. OPENBLAS_NUM_THREADS is in the environment the
    worker starts with (fleet/engine.py), before numpy loads. On a LocalCluster's worker
    (its scheduler on 127.0.0.1), the heartbeat's traceback at the cluster's close dropped."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    scheduler = str(getattr(getattr(_worker, "scheduler", None), "address", ""))
    if "//127.0.0.1:" in scheduler:  # a LocalCluster's worker, whose stderr is the command's
        logging.getLogger("distributed.worker").addFilter(_drop_heartbeat_at_close)


HEARTBEAT_LOST = "Failed to communicate with scheduler during heartbeat"


def _drop_heartbeat_at_close(record: logging.LogRecord) -> bool:
    """False for the traceback a LocalCluster's worker logs when its heartbeat meets the
    scheduler just closed: the cluster's close races its workers' heartbeats, and the
    command's last lines are its own (a scheduler lost mid-run fails the run there)."""
    return not record.getMessage().startswith(HEARTBEAT_LOST)


def run(load_main: Callable[[], Callable[[], object]]) -> NoReturn:
    """Set the process up, import the CLI with `load_main`, run it, and exit with its code.

    Interruptible throughout: a signal while importing, parsing or working exits
    130 with one line, and every temporary output is removed on the way.
    """
    try:
        set_up()
        _start_profile()
        main = load_main()
        check_interrupted()
        main()
    except KeyboardInterrupt:  # while importing, or outside the command's own handling
        _exit_interrupted()
    except SystemExit as exc:  # how a typer app ends, whatever the outcome
        if exc.code == INTERRUPTED_EXIT:  # the command's, or typer's while parsing
            _exit_interrupted()
        code = exc.code
        if code == 1 and type(sys.stdout).__name__ == "PacifyFlushWrapper":
            code = BROKEN_PIPE_EXIT  # typer's own exit on EPIPE (it wraps stdout so)
        _ignore_signals()  # the run is over: a signal now would only hide its exit status
        _exit_at_once(code)
    except BrokenPipeError:  # printed outside a command's own handling
        _exit_broken_pipe()
    except Exception as exc:  # outside the command's handling: still one line, no traceback
        _exit_failed(exc)
    _ignore_signals()
    _exit_at_once(0)


def _exit_failed(exc: BaseException) -> NoReturn:
    """One line for an error no command handled (while importing the CLI, or printing the
    result after the command's own handling), exit 1; the traceback with --debug only."""
    _ignore_signals()
    if out_of_memory(exc):
        line = f"gpsg-viz: error: {out_of_memory_line(exc)}"
    elif isinstance(exc, OSError) and (said := os_error_line(exc)) is not None:
        line = f"gpsg-viz: error: {said}"
    else:
        line = (
            f"gpsg-viz: internal error: {type(exc).__name__}: {exc} "
            "(run with --debug for the traceback, and please report it)"
        )
    with contextlib.suppress(Exception):
        if "--debug" in sys.argv[1:]:
            traceback.print_exception(exc)
        sys.stderr.write(line + "\n")
        sys.stderr.flush()
    quiet_stdout()  # what could not be written must not be tried again
    _write_profile()
    os._exit(1)


def _exit_broken_pipe() -> NoReturn:
    """The reader of standard output went away: exit BROKEN_PIPE_EXIT quietly."""
    _ignore_signals()
    quiet_stdout()
    with contextlib.suppress(Exception):
        sys.stderr.flush()
    _write_profile()
    os._exit(BROKEN_PIPE_EXIT)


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
    _write_profile()
    os._exit(INTERRUPTED_EXIT)


def _exit_at_once(code: object) -> NoReturn:
    """Exit with `code` without the interpreter's teardown, which has nothing left to do.

    By now every output is closed and renamed into place, the samples' temporary
    file is unlinked and Rerun's stream is flushed and disconnected; the teardown
    would only collect and free every object left: 0.25 to 0.32 CPU-s and 0.27 s
    after a 6 h replay. Nor its exit handlers: Rerun's would wait, with no bound, on a
    viewer that went away. A message for a code is printed, as Python would, exit 1;
    a standard output whose reader went away is BROKEN_PIPE_EXIT, one that is full
    after a success is one line, exit 1.
    """
    if code is not None and not isinstance(code, int):
        with contextlib.suppress(Exception):
            sys.stderr.write(f"{code}\n")
        code = 1
    try:
        sys.stdout.flush()
    except BrokenPipeError:
        _exit_broken_pipe()
    except OSError as exc:  # a full disk under a redirected stdout
        if code == 0:
            _exit_failed(exc)
        quiet_stdout()
    with contextlib.suppress(Exception):
        sys.stderr.flush()
    _write_profile()
    os._exit(code or 0)
