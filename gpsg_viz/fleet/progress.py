"""One progress line on stderr: logs and windows done, the rate, and the time left.

Redrawn in place on a terminal; elsewhere (a CI log, a file) a line at most every
PLAIN_EVERY_S, so a long run shows it is alive without filling the log.
"""

from __future__ import annotations

import sys
import time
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
    """Counts finished tasks; `line()` says how far the run is."""

    def __init__(self, total: int, *, stream: TextIO | None = None, enabled: bool = True):
        self.total = total
        self.stream = stream or sys.stderr
        self.enabled = enabled and total > 0
        self.tty = self.enabled and self.stream.isatty()
        self.done = self.errors = self.windows = 0
        self.started = time.monotonic()
        self._shown_at = self.started

    def add(self, result: TaskResult) -> None:
        self.done += 1
        self.errors += result.status != OK
        self.windows += result.windows
        now = time.monotonic()
        if self.tty or now - self._shown_at >= PLAIN_EVERY_S or self.done == self.total:
            self._shown_at = now
            self._show()

    def line(self) -> str:
        elapsed = max(time.monotonic() - self.started, 1e-9)
        parts = [f"fleet: {self.done}/{self.total} logs", f"{self.windows} windows"]
        if self.errors:
            parts[0] += f" ({self.errors} not scored)"
        parts.append(f"{self.windows / elapsed:.1f} windows/s")
        if self.done < self.total and self.done:
            parts.append(f"about {_duration(elapsed / self.done * (self.total - self.done))} left")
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
