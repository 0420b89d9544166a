"""A fleet run from start to end: find, plan, score on the engine, merge, record the worst.

Each per-log result is written as soon as it is scored (by the task itself where the
workers see DIR, else here as it arrives), so an interrupted run keeps everything
finished and the next run with the same options picks up from there. The tables and
run.json are written once every task is in. One run at a time holds the output folder
(lock.py), so temporary files left in it by a worker killed mid-write are this run's to
remove; what it writes names sources with their credentials masked (redact.py).
"""

from __future__ import annotations

import json
import platform
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

from gpsg_viz import __version__, json_text
from gpsg_viz.atomic import atomic_output, check_output
from gpsg_viz.errors import GpsgError
from gpsg_viz.redact import redact, redact_all

from .engine import Engine, WorkerLost
from .lock import locked_out
from .merge import all_rows, write_tables
from .plan import Configuration, Plan, Task, make_plan
from .progress import Progress
from .results import ERROR, OK, TaskResult, write_result
from .sources import Found, find_logs, missing_inputs
from .task import run_task
from .worst import Recorded, WorstOutage, record_outage, worst_outages


@dataclass(frozen=True)
class FleetSpec:
    """What to score and where the outputs go."""

    inputs: tuple[str, ...]
    out_dir: Path
    configurations: tuple[Configuration, ...]
    worst: int = 5  # recordings of each method's worst outages
    stills: bool = False  # pictures of the worst recordings in report.html (the viewer)
    rehash: bool = False  # resuming: hash every log, whatever its identity says


@dataclass
class FleetOutcome:
    found: Found
    plan: Plan
    results: list[TaskResult]
    rows: list[dict]
    worst: list[WorstOutage]
    notes: list[str] = field(default_factory=list)
    report: Path | None = None  # report.html, once written

    @property
    def scored_logs(self) -> int:
        return len({r.source for r in self.results if r.status == OK})


class FleetRun:
    """One run; `finished` counts per-log results on disk, so an interruption can say it."""

    def __init__(
        self,
        spec: FleetSpec,
        engine: Engine,
        *,
        show_progress: bool = True,
        say: Callable[[str], None] | None = None,
        between_tasks: Callable[[], None] | None = None,
        execute: Callable[[Task], TaskResult] = run_task,
        record: Callable[[WorstOutage], Recorded] = record_outage,
    ):
        self.spec = spec
        self.engine = engine
        self.show_progress = show_progress
        self.say = say or (lambda _message: None)
        # the command's check for a Ctrl-C a library swallowed (runtime.check_interrupted)
        self.between_tasks = between_tasks or (lambda: None)
        self.execute = execute  # tests wrap it (a worker that dies once)
        self.record = record
        self.finished = 0
        self.submitted = 0
        self.timings: dict[str, float] = {}
        self.logs_dir = spec.out_dir / "logs"
        self.worst_dir = spec.out_dir / "worst"

    def run(self) -> FleetOutcome:
        started = time.monotonic()
        missing = missing_inputs(self.spec.inputs)
        if missing:  # before any work (a cluster started, a folder made): a typo, most likely
            more = f" (and {len(missing) - 1} more inputs)" if len(missing) > 1 else ""
            raise GpsgError(f"no such file or folder{more}", redact(missing[0]))
        self._make_out()
        lock_notes: list[str] = []
        with locked_out(self.spec.out_dir, lock_notes):
            return self._run(started, lock_notes)

    def _run(self, started: float, lock_notes: list[str]) -> FleetOutcome:
        self._prepare_out()
        found = find_logs(self.spec.inputs, exclude=self.spec.out_dir)
        if not found.sources:
            where = ", ".join(self.spec.inputs) + "".join(f"; {n}" for n in found.notes)
            raise GpsgError(redact(f"no log found in {where}"))
        self.timings["find_s"] = time.monotonic() - started
        mark = time.monotonic()
        plan = make_plan(
            found.sources, self.spec.configurations, self.logs_dir, rehash=self.spec.rehash
        )
        for result in plan.restamped:  # hashed and found the same: not again next time
            write_result(self.logs_dir, result)
        self.timings["plan_s"] = time.monotonic() - mark
        mark = time.monotonic()
        results = list(plan.reused) + self._score(plan)
        self.timings["score_s"] = time.monotonic() - mark
        mark = time.monotonic()
        configurations = {c.key: c for c in self.spec.configurations}
        rows = all_rows(results, configurations)
        write_tables(rows, self.spec.out_dir)
        self.timings["merge_s"] = time.monotonic() - mark
        mark = time.monotonic()
        notes = [redact(n) for n in (*lock_notes, *found.notes, *plan.notes)]
        outcome = FleetOutcome(found, plan, results, rows, [], notes)
        outcome.worst = self._record_worst(results, configurations, outcome.notes)
        self.timings["worst_s"] = time.monotonic() - mark
        self.timings["total_s"] = time.monotonic() - started
        self._write_run_json(outcome)
        self._write_report(outcome)
        return outcome

    def _write_report(self, outcome: FleetOutcome) -> None:
        """report.html last, from the files just written; a page that fails is a note, the
        tables stand (`gpsg-viz report DIR` tries again)."""
        from .report import write_report

        try:
            outcome.report = write_report(self.spec.out_dir, stills=self.spec.stills, say=self.say)
        except GpsgError as exc:
            outcome.notes.append(f"no report.html: {exc}")

    def _make_out(self) -> None:
        """DIR itself, which holds the lock (its own folder must exist, as any output's must)."""
        out = self.spec.out_dir
        if out.exists() and not out.is_dir():
            raise GpsgError("is not a folder, cannot write the fleet's outputs there", out)
        try:
            out.mkdir(exist_ok=True)
        except OSError as exc:
            raise GpsgError(f"cannot make the folder: {exc.strerror}", exc.filename) from None

    def _prepare_out(self) -> None:
        out = self.spec.out_dir
        try:
            for folder in (self.logs_dir, self.worst_dir):
                folder.mkdir(exist_ok=True)
        except OSError as exc:
            raise GpsgError(f"cannot make the folder: {exc.strerror}", exc.filename) from None
        for target in (out / "fleet.csv", self.logs_dir / "x.json", self.worst_dir / "x.rrd"):
            check_output(target)  # before any work: a read-only place is found out now
        remove_temporaries(self.logs_dir)  # of a run killed mid-write: we hold the lock

    def _score(self, plan: Plan) -> list[TaskResult]:
        results: list[TaskResult] = []
        if not plan.tasks:  # all reused: no cluster is started for nothing
            return results
        progress = Progress((task.source for task in plan.tasks), enabled=self.show_progress)
        self.submitted += len(plan.tasks)
        # the workers see DIR: each task writes its files, and its document stays there
        write_to = str(self.logs_dir.resolve()) if self.engine.local_files else None
        tasks = [replace(task, write_to=write_to) for task in plan.tasks]
        try:
            for task, outcome in self.engine.map_unordered(self.execute, tasks):
                self.between_tasks()
                result = _lost(task, outcome) if isinstance(outcome, WorkerLost) else outcome
                result = replace(result, message=redact(result.message))
                write_result(self.logs_dir, result)  # a document that came back whole
                self.finished += result.status == OK
                results.append(result)
                progress.add(result)
        except BaseException:
            if write_to is not None:  # no worker may be left writing what is removed
                self.engine.abandon()
                remove_temporaries(self.logs_dir)
            raise
        finally:
            progress.finish()
        return results

    def _record_worst(
        self, results: list[TaskResult], configurations: dict, notes: list[str]
    ) -> list[WorstOutage]:
        """Recordings of the worst windows; one kept from an earlier run is reused when its log's
        result was (same bytes, options and version: the same recording)."""
        worst = worst_outages(results, configurations, self.spec.worst)
        wanted = {w.name for w in worst}
        for stale in self.worst_dir.glob("*.rrd"):
            if stale.name not in wanted:
                stale.unlink(missing_ok=True)
        reused = {r.key for r in results if r.reused}
        todo = [
            w for w in worst if not ((self.worst_dir / w.name).is_file() and w.result_key in reused)
        ]
        self.submitted += len(todo)
        if todo:
            self.say(f"fleet: recording {len(todo)} of the worst outages in {self.worst_dir}")
        for item, recorded in self.engine.map_unordered(self.record, todo) if todo else ():
            self.between_tasks()
            if isinstance(recorded, WorkerLost) or recorded.data is None:
                reason = str(recorded) if isinstance(recorded, WorkerLost) else recorded.message
                where = f"{item.source}: no recording of the outage at {item.start_s:g} s"
                notes.append(redact(f"{where}: {reason}"))
                continue
            with atomic_output(self.worst_dir / recorded.name) as temporary:
                temporary.write_bytes(recorded.data)
        with atomic_output(self.worst_dir / "worst.json") as temporary:
            temporary.write_text(json_text.dumps([w.describe() for w in worst]) + "\n")
        return worst

    def _write_run_json(self, outcome: FleetOutcome) -> None:
        import numpy
        import pyarrow

        fresh = [r for r in outcome.results if not r.reused]
        document = {
            "tool": {"name": "gpsg-viz", "version": __version__},
            "versions": {
                "python": platform.python_version(),
                "numpy": numpy.__version__,
                "pyarrow": pyarrow.__version__,
            },
            "engine": self.engine.describe(),
            "inputs": list(self.spec.inputs),
            "logs": len(outcome.found.sources),
            "passed_over": list(outcome.found.passed_over),  # in the folders: of no known format
            "configurations": {c.key: _described(c) for c in self.spec.configurations},
            "tasks": {
                "submitted": self.submitted,
                "scored": sum(r.status == OK for r in fresh),
                "errors": sum(r.status == ERROR for r in outcome.results),
                "reused": len(outcome.plan.reused),
                "hashed": outcome.plan.hashed,  # logs read again to check an earlier result
                "windows": sum(r.windows for r in fresh),
            },
            "timings_s": {k: round(v, 3) for k, v in self.timings.items()}
            | {"task_sum_s": round(sum(r.elapsed_s for r in fresh), 3)},
            "worst": [w.describe() for w in outcome.worst],
            "notes": outcome.notes,
        }
        document = redact_all(json.loads(json.dumps(document, default=str)))
        with atomic_output(self.spec.out_dir / "run.json") as temporary:
            temporary.write_text(json_text.dumps(document) + "\n")


def remove_temporaries(folder: Path) -> None:
    """atomic_output's temporary files in `folder` (`.NAME.RANDOM.tmp`), which a process
    killed mid-write leaves behind."""
    for path in folder.glob(".*.tmp"):
        path.unlink(missing_ok=True)


def _described(configuration: Configuration) -> dict:
    sweep = configuration.sweep
    return {
        "sweep": None if sweep is None else {"every_s": sweep[0], "length_s": sweep[1]},
        "format": configuration.log_format,
        "config": configuration.config.to_dict(),
    }


def _lost(task: Task, lost: WorkerLost) -> TaskResult:
    base = TaskResult(task.key, task.source, task.configuration.key, __version__)
    message = f"{task.source}: the Dask worker died every time it ran this log ({lost})"
    return replace(base, status=ERROR, message=" ".join(message.split()))
