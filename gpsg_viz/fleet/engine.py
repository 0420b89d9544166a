"""Where tasks run: Dask worker processes (a LocalCluster, or a scheduler's), or in-process.

Every engine maps a function over items and yields (item, result) as each finishes, so
the caller has one loop whatever runs the work. The cluster starts on the first map
with items: a run that has nothing to do (all reused) starts none.

A LocalCluster costs little beside the work itself (benchmarks/bench_fleet.py measures it,
the whole process tree's CPU time): its workers are forked from one server process that
imported what a task needs (DASK_SETTINGS, FORKSERVER_PRELOAD), rather than each a new
interpreter importing Dask, numpy and the replay, and Dask's housekeeping that nobody reads
here (no dashboard) wakes seldom.

Dask's protocol unpickles what it receives, so whoever reaches a scheduler or a worker
runs code as its user: the LocalCluster listens on 127.0.0.1 alone, its dashboard off,
and a scheduler elsewhere is reached over tls:// with certificates (`--tls-*`).
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import os
import signal
import ssl
import urllib.parse
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

from gpsg_viz import __version__
from gpsg_viz.errors import GpsgError, UsageError
from gpsg_viz.redact import redact

if TYPE_CHECKING:  # distributed loads when a cluster is wanted, not with the CLI
    from distributed.security import Security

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
# Dask's own (distributed.nanny.pre-spawn-environ), for DaskEngine(malloc_trim=True)
DASK_WORKER_ENVIRON = {**WORKER_ENVIRON, "MALLOC_TRIM_THRESHOLD_": "65536"}
WORKER_PRELOAD = "gpsg_viz.runtime"  # its dask_setup: the entry point's settings
# Dask's defaults against these, a LocalCluster of 2 workers left idle 10 s, the process
# tree's CPU time: 1.3 CPU-s against 0.17. Each worker's profiler samples the task thread's
# stack every 10 ms; the tick wakes every scheduler, nanny and worker 50 times a second to
# time its own event loop; the system monitor polls psutil twice a second. The memory
# monitor (spill, pause, the nanny's restart at 95 %) still looks every second.
DASK_SETTINGS: dict[str, object] = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.worker.memory.monitor-interval": "1s",
}
# A spawned worker is a new interpreter that imports Dask, numpy and the replay before its
# first task: 1.5 CPU-s each, measured. Forked from a server that imported them once, two
# workers cost what one did. Not `fork` from this process, whose threads (the cluster's event
# loop) may hold a lock at the fork that the child then waits on for ever.
START_METHOD = "forkserver"
# what a task imports, the lazy imports of its first replay too (0.14 CPU-s a worker); a
# module left out is imported by each worker, one that is gone is passed over
FORKSERVER_PRELOAD = (
    "distributed",
    WORKER_PRELOAD,
    "gpsg_viz.fleet.task",
    "gpsg_viz.pipeline.replay",
    "gpsg_viz.pipeline.sweep",
    "gpsg_viz.replay_report",
)
QUIET_LOGGERS = ("distributed", "tornado", "bokeh")  # their lines would break the progress line
LOOPBACK = "127.0.0.1"  # where a LocalCluster listens: nobody else on the network reaches it
SCHEMES = ("tcp", "tls", "ws", "wss", "ucx")  # Dask's protocols between machines
TLS_SCHEMES = ("tls", "wss")


class Engine(Protocol):
    name: str
    workers: int

    def map_unordered(
        self, fn: Callable[[Any], Any], items: Iterable[Any]
    ) -> Iterator[tuple[Any, Any]]: ...

    def describe(self) -> dict: ...

    @property
    def local_files(self) -> bool:
        """Whether the tasks run where this process's files are (so may write DIR)."""
        ...

    def abandon(self) -> None:
        """Stop every task at once (the run is ending: nothing more is wanted of them)."""
        ...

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

    @property
    def local_files(self) -> bool:
        return True

    def abandon(self) -> None:
        pass  # nothing runs beside the caller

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
        security: Security | None = None,
        malloc_trim: bool = False,
        connect_timeout_s: float = 10.0,
    ):
        self.scheduler = scheduler
        self.security = security  # distributed.security.Security for tls://, else None
        self.connect_timeout_s = connect_timeout_s
        self.workers = workers or (0 if scheduler else default_workers())
        self.malloc_trim = malloc_trim  # Dask's default environment, for the benchmark
        self.threads: list = [1]  # threads per worker (a scheduler's workers say theirs)
        self._cluster = None
        self._client = None
        self._executor = None
        self._settings = None  # dask.config.set of a LocalCluster of ours, while it lives

    def _start(self):
        if self._client is not None:
            return self._client
        _quiet_dask_logs()
        if self.scheduler is None:
            _start_forkserver(DASK_WORKER_ENVIRON if self.malloc_trim else WORKER_ENVIRON)
        from distributed import Client

        try:
            if self.scheduler is None:
                self._cluster = self._local_cluster()
                self._client = Client(self._cluster, set_as_default=False)
            else:
                self._client = Client(
                    self.scheduler,
                    timeout=self.connect_timeout_s,
                    set_as_default=False,
                    security=self.security,
                )
        except OSError as exc:
            self.close()
            where = redact(self.scheduler or "a local cluster")
            raise GpsgError(redact(f"cannot reach the Dask scheduler at {where}: {exc}")) from None
        try:
            check_versions(self._client, redact(self.scheduler or "the local cluster"))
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
        settings |= DASK_SETTINGS
        if START_METHOD in multiprocessing.get_all_start_methods():
            settings["distributed.worker.multiprocessing-method"] = START_METHOD
        # for the cluster's life, not its start: a worker Dask starts again after one died
        # reads them then (a spawned interpreter with Dask's defaults, else)
        self._settings = dask.config.set(settings)
        return LocalCluster(
            n_workers=self.workers,
            threads_per_worker=1,
            processes=True,
            host=LOOPBACK,
            dashboard_address=None,  # no dashboard: it would show anyone the tasks
            # the scheduler's HTTP routes (health, metrics) stay up: on loopback, a free
            # port (8787 may be another cluster's)
            scheduler_kwargs={"dashboard_address": f"{LOOPBACK}:0"},
            scheduler_port=0,
            silence_logs=logging.ERROR,
            preload=[WORKER_PRELOAD],
        )

    def map_unordered(self, fn, items):
        items = list(items)
        if not items:  # nothing to run: no cluster started for it
            return
        self._start()  # first: it starts the fork server before this process imports Dask
        from concurrent.futures import as_completed

        from distributed import KilledWorker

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
                        redact(f"the Dask cluster at {where} failed: {type(exc).__name__}: {exc}")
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
            "scheduler": redact(self.scheduler) if self.scheduler else "LocalCluster",
            "tls": self.security is not None,
            "dask": dask.__version__,
            "distributed": distributed.__version__,
            "malloc_trim_threshold": self._malloc_trim_note(),
            "start_method": self._start_note(),
        }

    def _start_note(self) -> str:
        if self.scheduler is not None:
            return "the workers' own"
        if START_METHOD in multiprocessing.get_all_start_methods():
            return START_METHOD
        return "dask default"

    @property
    def local_files(self) -> bool:
        return self.scheduler is None  # a scheduler's workers may be other machines

    def abandon(self) -> None:
        _silence_dask_logs()
        self._kill_local_workers()
        self.close()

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
            self.abandon()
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
        if self._settings is not None:  # Dask's settings as they were before the cluster
            self._settings.__exit__(None, None, None)
            self._settings = None


class WorkerLost(Exception):
    """Dask gave up on an item: its workers died every time they ran it (yielded as the
    item's result, so one poisonous log does not end the run)."""

    def __init__(self, item: Any, reason: str):
        self.item = item
        super().__init__(reason)


def _start_forkserver(environ: dict[str, str | None]) -> None:
    """Start the fork server now, before this process imports Dask, so that the two import
    at once (the cluster is up 0.4 s sooner on two cores). It gets the environment a worker
    starts with, as the nanny gives a spawned one (a value the user set stays; numpy reads
    OPENBLAS_NUM_THREADS as it loads), and what to import first (FORKSERVER_PRELOAD). A
    server already running, an earlier LocalCluster's in this process, is kept."""
    if START_METHOD not in multiprocessing.get_all_start_methods():
        return
    from multiprocessing import forkserver

    for name, value in environ.items():
        if value is not None:
            os.environ.setdefault(name, value)
    multiprocessing.get_context(START_METHOD).set_forkserver_preload(list(FORKSERVER_PRELOAD))
    forkserver.ensure_running()


def default_workers() -> int:
    """One worker a core this process may use."""
    from gpsg_viz.pipeline.forked import usable_cpus

    return usable_cpus()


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
    which would stand between the user and the one "interrupted" line. Dask's logging
    configuration gives some of their loggers' children a level of their own, which the
    parent's does not reach (`tornado.application: error`, whose handler printed the
    InvalidStateError of a result Dask set on a future just cancelled): those too."""
    names = (*QUIET_LOGGERS, "asyncio")
    children = tuple(f"{name}." for name in names)
    known = [name for name in logging.root.manager.loggerDict if name.startswith(children)]
    for name in (*names, *known):
        logging.getLogger(name).setLevel(logging.CRITICAL + 1)


def _quiet_dask_logs() -> None:
    for name in QUIET_LOGGERS:
        logging.getLogger(name).setLevel(logging.ERROR)


@dataclass(frozen=True)
class TlsFiles:
    """`--tls-ca`, `--tls-cert`, `--tls-key`: the client's side of a tls:// scheduler."""

    ca: Path | None = None
    cert: Path | None = None
    key: Path | None = None

    def given(self) -> list[tuple[str, Path]]:
        named = (("--tls-ca", self.ca), ("--tls-cert", self.cert), ("--tls-key", self.key))
        return [(option, path) for option, path in named if path is not None]


def scheduler_address(text: str) -> str:
    """`--scheduler` as Dask takes it (`HOST:PORT` is tcp://, as in Dask), or a UsageError in
    one line: Dask's own errors for a bad address come late, as a ValueError or a TypeError."""
    shown = redact(text)
    scheme, separator, rest = text.partition("://")
    if not separator:
        scheme, rest = "tcp", text
    scheme = scheme.lower()
    expected = "expected tcp://HOST:PORT or tls://HOST:PORT"
    if scheme not in SCHEMES:
        raise UsageError(f"{shown}: unknown protocol {scheme!r} ({expected})", "--scheduler")
    parts = urllib.parse.urlsplit(f"{scheme}://{rest}")
    if "@" in parts.netloc:
        raise UsageError(
            f"{shown}: a Dask address takes no user or password (the scheduler authenticates "
            "by TLS certificates: tls:// with --tls-ca, --tls-cert and --tls-key)",
            "--scheduler",
        )
    try:
        port = parts.port
    except ValueError:
        port = None
    if not parts.hostname or not port or parts.path not in ("", "/") or parts.query:
        raise UsageError(f"{shown}: {expected}", "--scheduler")
    host = f"[{parts.hostname}]" if ":" in parts.hostname else parts.hostname
    return f"{scheme}://{host}:{port}"


def connection_security(address: str | None, tls: TlsFiles) -> Security | None:
    """Dask's Security for a tls:// scheduler (the files named, or Dask's own configuration),
    None for any other; a UsageError when TLS files and address do not go together. The files
    are loaded here, so a bad one is named before any work."""
    given = tls.given()
    scheme = address.split("://", 1)[0] if address is not None else None
    if scheme not in TLS_SCHEMES:
        if given:
            raise UsageError(
                "is only for a tls:// --scheduler (a LocalCluster stays on this machine)",
                given[0][0],
            )
        return None
    for option, path in given:
        if not path.is_file():
            what = "no such file" if not path.exists() else "is not a regular file"
            raise UsageError(f"{path}: {what}", option)
    from distributed.security import Security

    if given:
        missing = [o for o, p in (("--tls-ca", tls.ca), ("--tls-cert", tls.cert)) if p is None]
        if missing:
            raise UsageError(f"a tls:// scheduler needs {' and '.join(missing)} too", missing[0])
        files = {"tls_ca_file": str(tls.ca), "tls_client_cert": str(tls.cert)}
        if tls.key is not None:
            files["tls_client_key"] = str(tls.key)
        security = Security(require_encryption=True, **files)
    else:
        security = Security()  # Dask's configuration: distributed.comm.tls.*
        if not (security.tls_ca_file and security.tls_client_cert):
            raise UsageError(
                f"{redact(address)}: TLS needs --tls-ca and --tls-cert (and --tls-key unless "
                "the certificate's file holds the key), or Dask's distributed.comm.tls settings",
                "--scheduler",
            )
    if given:
        _check_tls_files(tls)
    try:  # Dask's context from them, as the client will make it
        security.get_connection_args("client")
    except (ssl.SSLError, OSError, ValueError) as exc:
        option = "--tls-cert" if given else "--scheduler"
        raise UsageError(f"cannot use the TLS files: {_tls_reason(exc)}", option) from None
    return security


def _check_tls_files(tls: TlsFiles) -> None:
    """Each file loaded on its own, so the one line names the one that is wrong."""
    try:
        ssl.create_default_context(ssl.Purpose.SERVER_AUTH, cafile=str(tls.ca))
    except (ssl.SSLError, OSError, ValueError) as exc:
        raise UsageError(f"{tls.ca}: no CA certificate ({_tls_reason(exc)})", "--tls-ca") from None
    try:
        ssl.SSLContext(ssl.PROTOCOL_TLS_CLIENT).load_cert_chain(
            str(tls.cert), None if tls.key is None else str(tls.key)
        )
    except (ssl.SSLError, OSError, ValueError) as exc:
        files = f"{tls.cert}" + ("" if tls.key is None else f" with {tls.key}")
        option = "--tls-key" if tls.key is not None and "KEY" in str(exc).upper() else "--tls-cert"
        raise UsageError(f"{files}: no certificate and key ({_tls_reason(exc)})", option) from None


def _tls_reason(exc: BaseException) -> str:
    """OpenSSL's reason ("key values mismatch"), without its source file and line."""
    if isinstance(exc, ssl.SSLError) and exc.reason:
        return exc.reason.replace("_", " ").lower()
    return getattr(exc, "strerror", None) or str(exc) or type(exc).__name__


def make_engine(workers: int | None, scheduler: str | None, tls: TlsFiles | None = None) -> Engine:
    """`--workers 0`: in-process; `--scheduler`: that cluster (checked now: a bad address or
    TLS file is a usage error before any work); else a LocalCluster."""
    address = scheduler_address(scheduler) if scheduler is not None else None
    security = connection_security(address, tls or TlsFiles())
    if address is None and workers == 0:
        return SerialEngine()
    return DaskEngine(workers, address, security=security)
