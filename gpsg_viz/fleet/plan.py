"""Sources and options -> tasks: one per (log, configuration), minus what a run already did.

A configuration is everything besides the log that decides a result: the replay
configuration, the sweep (every, length), the forced format and the reader options.
Its key reads as the sweep and ends in a hash of all of it, so a per-log JSON under
that key can only be reused by a run with the same options.
"""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

from gpsg_viz import __version__
from gpsg_viz.config import ReplayConfig
from gpsg_viz.errors import GpsgError
from gpsg_viz.logs.options import ReaderOptions
from gpsg_viz.redact import redact

from .results import TaskResult, document_path, load_result
from .sources import settled, source_identity, source_sha256

KEY_HASH_CHARS = 8
_UNSAFE = re.compile(r"[^A-Za-z0-9_.-]+")


@dataclass(frozen=True)
class Configuration:
    """One way of scoring a log; `key` names it in the outputs."""

    key: str
    config: ReplayConfig
    sweep: tuple[float, float] | None  # (every_s, length_s), or None: the config's outages
    log_format: str | None = None
    reader: ReaderOptions = field(default_factory=ReaderOptions)


@dataclass(frozen=True)
class Task:
    """One log under one configuration: what a worker needs, and nothing it must not carry."""

    source: str
    log_key: str
    configuration: Configuration
    version: str = __version__  # a worker of another version refuses it
    # DIR/logs (absolute) when the worker sees this machine's files: it writes the per-log
    # files there itself and gives back only its rows; None: the whole document comes back
    write_to: str | None = None

    @property
    def key(self) -> str:
        return f"{self.log_key}__{self.configuration.key}"


@dataclass(frozen=True)
class Plan:
    tasks: tuple[Task, ...]  # to run
    reused: tuple[TaskResult, ...]  # done by an earlier run with the same log and options
    logs: int  # sources planned
    notes: tuple[str, ...] = ()  # cached entries found unusable, so scored again
    # reused entries whose log was hashed again and found the same, with its identity now:
    # their metadata is written anew, so the next run need not hash it
    restamped: tuple[TaskResult, ...] = ()
    hashed: int = 0  # sources read to be hashed


def configurations(
    config: ReplayConfig,
    every_s: float | None,
    lengths_s: Sequence[float],
    log_format: str | None = None,
    reader: ReaderOptions | None = None,
) -> list[Configuration]:
    """One configuration per sweep length (one without a sweep when no length is given)."""
    reader = reader or ReaderOptions()
    sweeps: list[tuple[float, float] | None] = (
        [(every_s, length) for length in lengths_s] if every_s is not None else [None]
    )
    return [
        Configuration(
            configuration_key(config, sweep, log_format, reader), config, sweep, log_format, reader
        )
        for sweep in sweeps
    ]


def configuration_key(
    config: ReplayConfig,
    sweep: tuple[float, float] | None,
    log_format: str | None,
    reader: ReaderOptions,
) -> str:
    """`every60s-len30s-1a2b3c4d`, or `outages-...` without a sweep."""
    everything = {
        "config": json.loads(config.to_json()),
        "sweep": list(sweep) if sweep is not None else None,
        "format": log_format,
        "reader": asdict(reader),
    }
    text = json.dumps(everything, sort_keys=True, default=str)
    digest = hashlib.sha256(text.encode()).hexdigest()[:KEY_HASH_CHARS]
    name = "outages" if sweep is None else f"every{sweep[0]:g}s-len{sweep[1]:g}s"
    return f"{name}-{digest}"


def log_key(source: str) -> str:
    """A file name for the source: its name, and a hash of the whole source (two folders may
    hold the same name). The name is taken with credentials masked: a URL's last part may be
    its `user:password@host`."""
    stem = redact(source).rstrip("/").rsplit("/", 1)[-1] or "log"
    stem = _UNSAFE.sub("_", stem)[:60].strip("._") or "log"
    return f"{stem}-{hashlib.sha256(source.encode()).hexdigest()[:KEY_HASH_CHARS]}"


def make_plan(
    sources: Iterable[str],
    configs: Sequence[Configuration],
    logs_dir: Path | None,
    *,
    rehash: bool = False,
) -> Plan:
    """The tasks; with `logs_dir` an earlier run's result is reused where its per-log files
    are intact (results.load_result), name the same source, configuration and tool version,
    and the log is the same bytes. An entry found damaged is scored again, with a note.

    The same bytes: the identity the entry keeps (size, times and inode) is the log's now,
    as git's index trusts a file's stat; else (or with `rehash`) its SHA-256 matches, read
    once a log for all its configurations.
    """
    tasks: list[Task] = []
    reused: list[TaskResult] = []
    restamped: list[TaskResult] = []
    notes: list[str] = []
    checks: dict[str, _Check] = {}
    sources = list(sources)
    for source in sources:
        for configuration in configs:
            task = Task(source, log_key(source), configuration)
            cached = load_result(logs_dir, task.key) if logs_dir is not None else None
            earlier = cached.result if cached is not None else None
            if cached is not None and cached.problem is not None:
                where = document_path(logs_dir, task.key)
                notes.append(f"{where}: cached result unusable, scored again: {cached.problem}")
            if earlier is None or not _same_entry(earlier, task):
                tasks.append(task)
                continue
            if source not in checks:  # looked up once for all its configurations
                checks[source] = _Check(source)
            check = checks[source]
            trusted = not rehash and settled(earlier.identity, cached.written_ns)
            if not check.same_bytes(earlier, trusted):
                tasks.append(task)
                continue
            result = replace(earlier, source=task.source)  # the files mask credentials
            if check.hashed and check.identity is not None:  # not hashed again next time
                result = replace(result, identity=check.identity)
                restamped.append(result)
            reused.append(result)
    hashed = sum(c.hashed for c in checks.values())
    return Plan(tuple(tasks), tuple(reused), len(sources), tuple(notes), tuple(restamped), hashed)


def _same_entry(earlier: TaskResult, task: Task) -> bool:
    return (earlier.source, earlier.configuration, earlier.version) == (
        redact(task.source),
        task.configuration.key,
        task.version,
    )


class _Check:
    """Whether a source is still the bytes an entry was scored on: its identity looked up
    once, its SHA-256 read once and only when the identity does not say."""

    def __init__(self, source: str):
        self.source = source
        self.identity = source_identity(source)
        self._sha256: str | None = None
        self.hashed = False

    def sha256(self) -> str | None:
        if not self.hashed:
            self.hashed = True
            try:
                self._sha256 = source_sha256(self.source)
            except GpsgError:
                self._sha256 = None
            if source_identity(self.source) != self.identity:  # changed while hashed
                self.identity = None
        return self._sha256

    def same_bytes(self, earlier: TaskResult, trusted: bool) -> bool:
        """Whether the source is the bytes `earlier` was scored on: by its identity, when that
        is unchanged and `trusted`, else by its SHA-256."""
        if trusted and self.identity is not None and earlier.identity == self.identity:
            return True
        return self.sha256() == earlier.sha256
