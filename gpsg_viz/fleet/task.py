"""One task on a worker: read the log, replay it, sweep its outages, and return the result.

A log that cannot be used gives an error result with its one line, never an exception:
Dask would retry it, and the same bytes fail the same way. Only a dying worker is
worth a retry, and Dask does that by itself.

Where the task may write DIR/logs (`Task.write_to`: in-process, or a LocalCluster's worker
on this machine), it writes the log's two files itself, atomically, and returns only its
table rows and outage errors: the document would otherwise be pickled, sent through the
scheduler, unpickled and written out by the command's process, which also runs the
scheduler. For a scheduler's workers, which may not see DIR, the document comes back whole.
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import replace
from pathlib import Path

from gpsg_viz import __version__
from gpsg_viz.errors import GpsgError
from gpsg_viz.logs import Log, read_log
from gpsg_viz.pipeline.orchestrate import Window, plan_log, run_log  # loads no method layer
from gpsg_viz.redact import redact

from .merge import rows
from .plan import Configuration, Task
from .results import ERROR, TaskResult, outage_ends, write_result
from .sources import file_sha256, local_file, source_identity


def run_task(task: Task) -> TaskResult:
    """Score one log under one configuration (the function the engines map)."""
    started = time.monotonic()
    base = TaskResult(task.key, task.source, task.configuration.key, __version__)
    if task.version != __version__:
        return _error(base, f"this worker runs gpsg-viz {__version__}, not {task.version}")
    path = None
    try:
        before = source_identity(task.source)
        with local_file(task.source) as path:
            try:  # the reader's refusal first: it says best what is wrong with the file
                log = _read(path, task.configuration)
            finally:
                with contextlib.suppress(GpsgError):  # the bytes a failure is about, too
                    base = _with(base, sha256=file_sha256(path))
        after = source_identity(task.source)
        if before is not None and after is not None and before != after:
            raise GpsgError("changed while it was scored: scored again next run", task.source)
        base = _with(base, log_format=log.format, duration_s=round(log.duration_s, 3))
        base = _with(base, identity=before)
        document, windows = score_log(log, task.source, base.sha256, task.configuration)
    except GpsgError as exc:
        return _error(base, _named(exc, path, task.source), started)
    except Exception as exc:  # a bug of ours on this log: its row says so, the run goes on
        return _error(base, f"{task.source}: internal error: {type(exc).__name__}: {exc}", started)
    result = _with(base, document=document, windows=windows)
    if task.write_to is not None:
        result = written(result, task)
    return _with(result, elapsed_s=time.monotonic() - started)


def written(result: TaskResult, task: Task) -> TaskResult:
    """The result's two files written under `task.write_to`, and the result without its
    document: its rows and outage errors instead. Where they cannot be written (a full
    disk), the result comes back whole: the command writes it, or says why it cannot, as it
    would have without the worker's help (a fault of DIR is no fault of the log's)."""
    result = _with(result, message=redact(result.message))
    try:
        write_result(Path(task.write_to), result)
    except (GpsgError, OSError):
        return result
    return _with(
        result,
        document=None,
        rows=tuple(rows(result, task.configuration)),
        outage_ends=outage_ends(result.document),
    )


def _read(path, configuration: Configuration) -> Log:
    return read_log(path, configuration.log_format, options=configuration.reader)


def score_log(log: Log, source: str, sha256: str, configuration: Configuration) -> tuple[dict, int]:
    """The `compare --json` document of the log under the configuration, and its windows."""
    from gpsg_viz.replay_report import metrics_document, ranking

    outcome = run_log(plan_log(log, configuration.config, configuration.sweep))
    document = metrics_document(outcome.replay, source, sha256, log.format, outcome.sweep)
    document["ranking"] = ranking(outcome.replay, outcome.sweep)
    windows = outcome.windows
    count = len(windows) if windows is not None else len(configuration.config.outages)
    return document, count


def outage_windows(log: Log, configuration: Configuration) -> tuple[Window, ...] | None:
    """The sweep's windows on this log (None without a sweep), checked as `compare` does."""
    return plan_log(log, configuration.config, configuration.sweep).windows


def _named(exc: GpsgError, path, source: str) -> str:
    """The error's one line, naming the source rather than a temporary copy of it."""
    if path is not None and exc.path == str(path) and str(path) != source:
        exc = GpsgError(exc.message, source, exc.line)
    return " ".join(str(exc).split())


def _with(result: TaskResult, **changes) -> TaskResult:
    return replace(result, **changes)


def _error(base: TaskResult, message: str, started: float | None = None) -> TaskResult:
    elapsed = 0.0 if started is None else time.monotonic() - started
    return _with(base, status=ERROR, message=" ".join(message.split()), elapsed_s=elapsed)
