"""A call run in a forked copy of this process, for work split across this machine's CPUs.

A sweep's refits are independent of each other and read the same large arrays (the
log, its pass over the samples): a forked child has them at no cost (the pages are
shared until written), where a new interpreter or a Dask worker would be sent them,
hundreds of MB for a day's log, and import the replay first. So a sweep hands some of
its refits to forked children and does the rest itself (sweep.py); the fleet's own
parallelism is its Dask workers, which fork nothing (their tasks sweep in-process).

Only where `fork` is the platform's own (Linux): elsewhere a sweep stays in its process.
A child ignores Ctrl-C and SIGTERM (the parent, told too, ends it), dies with its
parent, writes nothing to the terminal, and ends at once, running nothing the parent set
up for its own exit (runtime.py: `forked_child_set_up`, `forked_child_exit`); whatever
goes wrong in it, the parent runs the call itself (`result`).
"""

from __future__ import annotations

import math
import multiprocessing
import os
import signal
import sys
import time
from collections.abc import Callable
from typing import Generic, TypeVar

from gpsg_viz import runtime

T = TypeVar("T")


def can_fork() -> bool:
    """Whether calls may be forked here: Linux, where fork is the default start method."""
    return sys.platform.startswith("linux") and "fork" in multiprocessing.get_all_start_methods()


def usable_cpus() -> int:
    """The CPUs this process may run on (its affinity, which a container or taskset sets)."""
    try:
        return len(os.sched_getaffinity(0)) or 1
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


class Forked(Generic[T]):
    """`call` running in a forked child from construction on; `result` waits for its value.

    Use as a context manager (or call `close`): a child still running when the caller
    leaves (an error, a Ctrl-C) is killed, not waited for."""

    def __init__(self, call: Callable[[], T]):
        self.call = call
        self.failure: str | None = None  # why the child gave no value (the call then ran here)
        self.elapsed_s = math.nan  # the call's time in the child
        context = multiprocessing.get_context("fork")
        self._receive, send = context.Pipe(duplex=False)
        # a Ctrl-C (or SIGTERM) between the fork and the child's own handling would reach
        # the child: blocked over the fork, it reaches the parent once unblocked
        blocked = signal.pthread_sigmask(signal.SIG_BLOCK, runtime.FORKED_SIGNALS)
        try:
            args = (call, send, os.getpid())
            self._process = context.Process(target=_child, args=args, daemon=True)
            self._process.start()
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
        send.close()

    def result(self) -> T:
        """The call's value from the child; where the child failed or died, the call run
        here (the same value, later), with the reason kept in `failure`."""
        try:
            status, value, self.elapsed_s = self._receive.recv()
        except (EOFError, OSError) as exc:  # died without a word (killed, out of memory)
            status, value = "lost", f"the child ended without a result ({exc or 'EOF'})"
        finally:
            self.close()
        if status == "ok":
            return value
        self.failure = value
        return self.call()

    def close(self) -> None:
        process = self._process
        if process.is_alive():
            process.kill()
        process.join()
        self._receive.close()

    def __enter__(self) -> Forked[T]:
        return self

    def __exit__(self, *_exc) -> None:
        self.close()


def _child(call: Callable[[], object], send, parent: int) -> None:
    """In the child: the call's value, or why there is none, sent back; then out at once."""
    runtime.forked_child_set_up(parent)
    started = time.perf_counter()
    try:
        outcome = ("ok", call(), time.perf_counter() - started)
    except BaseException as exc:  # told to the parent, which runs the call again
        outcome = ("failed", f"{type(exc).__name__}: {exc}", time.perf_counter() - started)
    try:
        send.send(outcome)
    except BaseException:  # the parent reads an EOF and runs the call itself
        pass
    finally:
        runtime.forked_child_exit()
