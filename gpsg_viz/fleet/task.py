"""One task on a worker: read the log, replay it, sweep its outages, and return the document.

A log that cannot be used gives an error result with its one line, never an exception:
Dask would retry it, and the same bytes fail the same way. Only a dying worker is
worth a retry, and Dask does that by itself.
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import replace
from typing import TYPE_CHECKING

from gpsg_viz import __version__
from gpsg_viz.config import ReplayConfig
from gpsg_viz.errors import ConfigError, GpsgError
from gpsg_viz.logs import Log, read_log

from .plan import Configuration, Task
from .results import ERROR, TaskResult

if TYPE_CHECKING:  # the method layer loads in the task, not when the fleet imports
    from gpsg_viz.pipeline.prepare import LogPass
from .sources import file_sha256, local_file


def run_task(task: Task) -> TaskResult:
    """Score one log under one configuration (the function the engines map)."""
    started = time.monotonic()
    base = TaskResult(task.key, task.source, task.configuration.key, __version__)
    if task.version != __version__:
        return _error(base, f"this worker runs gpsg-viz {__version__}, not {task.version}")
    path = None
    try:
        with local_file(task.source) as path:
            try:  # the reader's refusal first: it says best what is wrong with the file
                log = _read(path, task.configuration)
            finally:
                with contextlib.suppress(GpsgError):  # the bytes a failure is about, too
                    base = _with(base, sha256=file_sha256(path))
        base = _with(base, log_format=log.format, duration_s=round(log.duration_s, 3))
        document, windows = score_log(log, task.source, base.sha256, task.configuration)
    except GpsgError as exc:
        return _error(base, _named(exc, path, task.source), started)
    except Exception as exc:  # a bug of ours on this log: its row says so, the run goes on
        return _error(base, f"{task.source}: internal error: {type(exc).__name__}: {exc}", started)
    return _with(base, document=document, windows=windows, elapsed_s=time.monotonic() - started)


def _read(path, configuration: Configuration) -> Log:
    return read_log(path, configuration.log_format, options=configuration.reader)


def score_log(log: Log, source: str, sha256: str, configuration: Configuration) -> tuple[dict, int]:
    """The `compare --json` document of the log under the configuration, and its windows."""
    from gpsg_viz.pipeline.prepare import LogPass
    from gpsg_viz.pipeline.replay import replay
    from gpsg_viz.replay_report import metrics_document, ranking

    windows = outage_windows(log, configuration)
    passed = LogPass.of(log, configuration.config)  # the samples read once for both
    result = replay(log, configuration.config, None, passed)
    swept = None
    if windows is not None:
        swept = score_windows(log, configuration.config, windows, passed)
    document = metrics_document(result, source, sha256, log.format, swept)
    document["ranking"] = ranking(result, swept)
    count = len(windows) if windows is not None else len(configuration.config.outages)
    return document, count


def outage_windows(log: Log, configuration: Configuration) -> list | None:
    """The sweep's windows on this log (None without a sweep), checked as `compare` does."""
    from gpsg_viz.pipeline.prepare import check_config
    from gpsg_viz.pipeline.sweep import sweep_windows

    check_config(log, configuration.config)
    if configuration.sweep is None:
        return None
    every_s, length_s = configuration.sweep
    found = sweep_windows(log, configuration.config, every_s, length_s)
    if not found:
        raise ConfigError(
            f"no {length_s:g} s outage fits in the log after --start ({log.duration_s:g} s long)",
            log.path,
        )
    return found


def score_windows(log: Log, config: ReplayConfig, windows: list, passed: LogPass | None = None):
    """Every method scored in every window, in one pass per refit (method.sweep)."""
    from gpsg_viz.pipeline.sweep import sweep

    return sweep(log, config, windows, passed=passed)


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
