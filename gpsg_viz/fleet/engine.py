"""Where tasks run: Dask worker processes (a LocalCluster, or a scheduler's), or in-process.

Every engine maps a function over items and yields (item, result) as each finishes, so
the caller has one loop whatever runs the work. The cluster starts on the first map:
a run that has nothing to do (all reused) starts none.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
from collections.abc import Callable, Iterable, Iterator
from typing import Any, Protocol

from gpsg_viz import __version__
from gpsg_viz.errors import GpsgError

# Dask's nanny sets MALLOC_TRIM_THRESHOLD_=65536 in every worker so that freed memory goes
# back to the system at once; setting it at all also stops glibc from raising its mmap
# threshold, so each large numpy array of a replay is mapped and faulted in afresh:
# 17-20 % more CPU in a prototype of this fleet. None unsets it (Dask's own convention);
# the workers are replaced per run, so what they keep in between costs nothing lasting.
WORKER_ENVIRON = {
    "MALLOC_TRIM_THRESHOLD_": None,
    "OPENBLAS_NUM_THREADS": "1",  # one thread a worker: the worker count is the parallelism
    "OMP_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
}
WORKER_PRELOAD = "gpsg_viz.runtime"  # its dask_setup: a local worker ignores SIGINT
QUIET_LOGGERS = ("distributed", "tornado", "bokeh")  # their lines would break the progress line


class Engine(Protocol):
    name: str
    workers: int

    def map_unordered(
        self, fn: Callable[[Any], Any], items: Iterable[Any]
    ) -> Iterator[tuple[Any, Any]]: ...

    def describe(self) -> dict: ...

    def __enter__(self) -> Engine: ...

    def __exit__(self, kind, value, traceback) -> None: ...


class SerialEngine:
    """The tasks one after another in this process (`--workers 0`): the reference the
    clusters must match, and a run with no Dask at all."""

    name = "serial"
    workers = 0

    def map_unordered(self, fn, items):
        for item in items:
            yield item, fn(item)

    def describe(self) -> dict:
        return {"engine": self.name, "workers": 0}

    def __enter__(self) -> SerialEngine:
        return self

    def __exit__(self, kind, value, traceback) -> None:
        pass


class DaskEngine:
    """A LocalCluster of `workers` processes with one thread each, or the cluster behind
    `scheduler` (tcp://HOST:8786). Workers of another gpsg-viz version are refused."""

    name = "dask"

    def __init__(
        self,
        workers: int | None = None,
        scheduler: str | None = None,
        *,
        malloc_trim: bool = False,
        connect_timeout_s: float = 10.0,
    ):
        self.scheduler = scheduler
        self.connect_timeout_s = connect_timeout_s
        self.workers = workers or (0 if scheduler else default_workers())
        self.malloc_trim = malloc_trim  # Dask's default environment, for the benchmark
        self.threads: list = [1]  # threads per worker (a scheduler's workers say theirs)
        self._cluster = None
        self._client = None
        self._executor = None

    def _start(self):
        if self._client is not None:
            return self._client
        _quiet_dask_logs()
        from distributed import Client

        try:
            if self.scheduler is None:
                self._cluster = self._local_cluster()
                self._client = Client(self._cluster, set_as_default=False)
            else:
                self._client = Client(
                    self.scheduler, timeout=self.connect_timeout_s, set_as_default=False
                )
        except OSError as exc:
            self.close()
            where = self.scheduler or "a local cluster"
            raise GpsgError(f"cannot reach the Dask scheduler at {where}: {exc}") from None
        try:
            check_versions(self._client, self.scheduler or "the local cluster")
        except BaseException:
            self.close()
            raise
        if self.scheduler is not None:
            found = self._client.scheduler_info(n_workers=-1)["workers"].values()
            self.workers = len(found)
            self.threads = sorted({w.get("nthreads") for w in found}, key=str)
        self._executor = self._client.get_executor(pure=False)
        return self._client

    def _local_cluster(self):
        import dask
        from distributed import LocalCluster

        environ = {} if self.malloc_trim else WORKER_ENVIRON
        settings = {f"distributed.nanny.pre-spawn-environ.{k}": v for k, v in environ.items()}
        with dask.config.set(settings):
            return LocalCluster(
                n_workers=self.workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address=":0",  # a free port: 8787 may be another cluster's
                scheduler_port=0,
                silence_logs=logging.ERROR,
                preload=[WORKER_PRELOAD],
            )

    def map_unordered(self, fn, items):
        from concurrent.futures import as_completed

        from distributed import KilledWorker

        self._start()
        futures = {self._executor.submit(fn, item): item for item in items}
        try:
            for future in as_completed(futures):
                item = futures.pop(future)
                try:
                    outcome = future.result()
                except KilledWorker as exc:  # the item's own fault, likely: the run goes on
                    outcome = WorkerLost(item, str(exc))
                except Exception as exc:  # tasks return their errors: this is the cluster's
                    where = self.scheduler or "the local cluster"
                    raise GpsgError(
                        f"the Dask cluster at {where} failed: {type(exc).__name__}: {exc}"
                    ) from None
                yield item, outcome
        finally:
            if futures:  # interrupted: nothing left running for nobody
                _silence_dask_logs()  # the cancelled futures' tracebacks are no news
            for future in futures:
                future.cancel()

    def describe(self) -> dict:
        import dask
        import distributed

        return {
            "engine": self.name,
            "workers": self.workers,
            "threads_per_worker": self.threads[0] if len(self.threads) == 1 else self.threads,
            "scheduler": self.scheduler or "LocalCluster",
            "dask": dask.__version__,
            "distributed": distributed.__version__,
            "malloc_trim_threshold": self._malloc_trim_note(),
        }

    def _malloc_trim_note(self) -> str:
        if self.scheduler is not None:
            return "the workers' own"  # set where they were started, not here
        return "dask default" if self.malloc_trim else "unset"

    def __enter__(self) -> DaskEngine:
        return self

    def __exit__(self, kind, value, traceback) -> None:
        """Close the client and any cluster of ours; on Ctrl-C stop our workers at once (a
        graceful close waits seconds for a busy worker, and its result is not wanted)."""
        if kind is not None and issubclass(kind, KeyboardInterrupt):
            _silence_dask_logs()
            self._kill_local_workers()
        self.close()

    def _kill_local_workers(self) -> None:
        if self._cluster is None:
            return  # a scheduler's workers are not ours to stop; their tasks are cancelled
        with contextlib.suppress(Exception):
            if self._client is not None:
                self._client.close()
        for nanny in list(self._cluster.workers.values()):
            with contextlib.suppress(Exception):
                if nanny.pid:
                    os.kill(nanny.pid, signal.SIGKILL)

    def close(self) -> None:
        for closing in (self._client, self._cluster):
            if closing is not None:
                with contextlib.suppress(Exception):
                    closing.close()
        self._client = self._cluster = self._executor = None


class WorkerLost(Exception):
    """Dask gave up on an item: its workers died every time they ran it (yielded as the
    item's result, so one poisonous log does not end the run)."""

    def __init__(self, item: Any, reason: str):
        self.item = item
        super().__init__(reason)


def default_workers() -> int:
    """One worker a core this process may use."""
    try:
        return len(os.sched_getaffinity(0)) or 1
    except AttributeError:
        return os.cpu_count() or 1


def _worker_version() -> str:
    import gpsg_viz

    return gpsg_viz.__version__


def check_versions(client, where: str) -> None:
    """Refuse a cluster whose workers run another gpsg-viz (or none): their results would not
    be this version's."""
    found = client.run(_worker_version, on_error="return")
    if not found:
        raise GpsgError(f"the Dask cluster at {where} has no workers")
    wrong = {
        address: (v if isinstance(v, str) else f"none importable ({type(v).__name__}: {v})")
        for address, v in found.items()
        if v != __version__
    }
    if wrong:
        address, version = sorted(wrong.items())[0]
        more = f" (and {len(wrong) - 1} more)" if len(wrong) > 1 else ""
        raise GpsgError(
            f"Dask worker {address}{more} runs gpsg-viz {version}, this is gpsg-viz "
            f"{__version__}: install the same version on every worker"
        )


def _silence_dask_logs() -> None:
    """After a Ctrl-C: Dask and tornado log each cancelled future's traceback at ERROR,
    which would stand between the user and the one "interrupted" line."""
    for name in (*QUIET_LOGGERS, "asyncio"):
        logging.getLogger(name).setLevel(logging.CRITICAL + 1)


def _quiet_dask_logs() -> None:
    for name in QUIET_LOGGERS:
        logging.getLogger(name).setLevel(logging.ERROR)


def make_engine(workers: int | None, scheduler: str | None) -> Engine:
    """`--workers 0`: in-process; `--scheduler`: that cluster; else a LocalCluster."""
    if scheduler is None and workers == 0:
        return SerialEngine()
    return DaskEngine(workers, scheduler)
