"""One progress line on stderr: logs done (each under every configuration), windows, the
rate, and the time left.

A log counts as done once it is scored under every configuration it runs under, so the
count is of logs, as the user gave them, not of (log, configuration) tasks.

Redrawn in place on a terminal; elsewhere (a CI log, a file) a line at most every
PLAIN_EVERY_S, so a long run shows it is alive without filling the log.
"""

from __future__ import annotations

import sys
import time
from collections import Counter
from collections.abc import Iterable
from typing import TextIO

from .results import OK, TaskResult

PLAIN_EVERY_S = 10.0


def _duration(seconds: float) -> str:
    if seconds < 60:
        return f"{seconds:.0f} s"
    if seconds < 3600:
        return f"{seconds // 60:.0f} min {seconds % 60:02.0f} s"
    return f"{seconds // 3600:.0f} h {seconds % 3600 // 60:02.0f} min"


class Progress:
    """Counts finished tasks by their log; `line()` says how far the run is."""

    def __init__(
        self, sources: Iterable[str], *, stream: TextIO | None = None, enabled: bool = True
    ):
        """`sources`: each task's log, once a task (a log under two configurations: twice)."""
        self.left = Counter(sources)  # per log, its tasks not yet finished
        self.tasks = sum(self.left.values())
        self.logs = len(self.left)
        self.stream = stream or sys.stderr
        self.enabled = enabled and self.tasks > 0
        self.tty = self.enabled and self.stream.isatty()
        self.done = self.logs_done = self.windows = 0
        self.failed: set[str] = set()  # logs with a task not scored
        self.started = time.monotonic()
        self._shown_at = self.started

    @property
    def total(self) -> int:
        """The tasks of the run."""
        return self.tasks

    def add(self, result: TaskResult) -> None:
        self.done += 1
        self.windows += result.windows
        if result.status != OK:
            self.failed.add(result.source)
        if self.left[result.source] > 0:
            self.left[result.source] -= 1
            self.logs_done += self.left[result.source] == 0
        now = time.monotonic()
        if self.tty or now - self._shown_at >= PLAIN_EVERY_S or self.done == self.tasks:
            self._shown_at = now
            self._show()

    def line(self) -> str:
        elapsed = max(time.monotonic() - self.started, 1e-9)
        logs = f"fleet: {self.logs_done}/{self.logs} logs"
        if self.failed:
            logs += f" ({len(self.failed)} not scored)"
        if self.tasks != self.logs:  # more than one configuration: say how far into them
            logs += f", {self.done}/{self.tasks} log-configurations"
        parts = [logs, f"{self.windows} windows", f"{self.windows / elapsed:.1f} windows/s"]
        if self.done < self.tasks and self.done:
            parts.append(f"about {_duration(elapsed / self.done * (self.tasks - self.done))} left")
        else:
            parts.append(f"{_duration(elapsed)}")
        return ", ".join(parts)

    def _show(self) -> None:
        if not self.enabled:
            return
        if self.tty:
            self.stream.write("\r\x1b[K" + self.line())
        else:
            self.stream.write(self.line() + "\n")
        self.stream.flush()

    def finish(self) -> None:
        """End the redrawn line, so what follows starts on its own."""
        if self.tty and self.done:
            self.stream.write("\n")
            self.stream.flush()
