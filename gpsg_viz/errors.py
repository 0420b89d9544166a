"""The errors a user sees: one line naming the file, the line and what was wrong."""

from __future__ import annotations

from pathlib import Path


class GpsgError(Exception):
    """An input or output problem the user can act on; the CLI prints it as one line, exit 1."""

    def __init__(self, message: str, path: Path | str | None = None, line: int | None = None):
        self.message = message
        self.path = None if path is None else str(path)
        self.line = line
        super().__init__(str(self))

    def __str__(self) -> str:
        where = ""
        if self.path is not None:
            where = self.path if self.line is None else f"{self.path}:{self.line}"
            where += ": "
        return where + self.message


class LogFormatError(GpsgError):
    """The log cannot be used: unknown format, no fixes, no samples, unreadable."""


class ConfigError(GpsgError):
    """The options contradict the log (e.g. an outage outside it, a start past its end)."""


class UsageError(GpsgError):
    """An option that cannot be used: a bad value, or one the input's format does not take.

    The CLI prints it as a usage error naming the option (exit 2), the same on every
    format; `option` is the option as the user typed it (`--speed-unit`).
    """

    def __init__(self, message: str, option: str, path: Path | str | None = None):
        self.option = option
        super().__init__(message, path)
