"""What one invocation prints: notes held back until it succeeds, and errors as one line.

A `Session` is made per invocation (in the app's callback, reached through
typer's context), so nothing said or written by one command leaks into the next
run in the same process.
"""

from __future__ import annotations

import contextlib
import traceback
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import typer

from gpsg_viz import runtime
from gpsg_viz.errors import GpsgError, UsageError


def bad_parameter(error: UsageError) -> typer.BadParameter:
    """A UsageError as click's usage error (exit 2): "Invalid value for '--option': ..."."""
    text = str(error)
    prefix = f"{error.option}: "  # click names the option already
    if error.message.startswith(prefix):
        text = text.replace(prefix, "", 1)
    return typer.BadParameter(text, param_hint=[error.option])


@dataclass
class Session:
    """One invocation's output state: --debug, quietness, held notes, outputs written."""

    debug: bool = False
    quiet: bool = False
    notes: list[str] = field(default_factory=list)  # shown once the run succeeded
    written: list[Path] = field(default_factory=list)  # renamed into place in this run

    def say(self, message: str) -> None:
        """A message on stderr, unless quiet."""
        if not self.quiet:
            typer.echo(message, err=True)

    def note(self, message: str) -> None:
        """A notice (skipped lines, warnings), shown once the run succeeded, never before an error
        (a refusal is one line)."""
        self.notes.append(message)

    def note_warnings(self, path: str, warnings: tuple[str, ...]) -> None:
        """A run's warnings on the log at `path`, each a note naming it."""
        for warning in warnings:
            self.note(f"{path}: warning: {warning}")

    def flush_notes(self) -> None:
        while self.notes:
            self.say(self.notes.pop(0))

    def _written_aside(self) -> str:
        """A failure after the outputs were complete (printing the tables) says they were."""
        if not self.written:
            return ""
        return f" (already written: {', '.join(map(str, self.written))})"

    def interrupted_line(self) -> str:
        if self.written:  # the signal came after an output was complete: say so
            return f"gpsg-viz: interrupted; already written: {', '.join(map(str, self.written))}"
        return runtime.INTERRUPTED_LINE

    @contextlib.contextmanager
    def user_errors(self) -> Iterator[None]:
        """Errors a user can act on as one line and exit 1 (a bad option: exit 2); no traceback
        unless --debug."""
        self.notes.clear()
        self.written.clear()
        try:
            yield
        except UsageError as exc:  # before GpsgError, its base class
            self.notes.clear()
            raise bad_parameter(exc) from None
        except GpsgError as exc:
            self.notes.clear()
            if self.debug:
                traceback.print_exc()
            typer.echo(f"gpsg-viz: error: {exc}{self._written_aside()}", err=True)
            raise typer.Exit(1) from None
        except KeyboardInterrupt:
            self.notes.clear()
            runtime.tell_interrupted(self.interrupted_line())
            raise typer.Exit(runtime.INTERRUPTED_EXIT) from None
        except (typer.TyperException, typer.Exit, typer.Abort):
            self.notes.clear()
            raise  # usage errors (exit 2) and deliberate exits pass through
        except Exception as exc:  # a bug of ours: still one line, the traceback behind --debug
            self.notes.clear()
            if isinstance(exc, BrokenPipeError) and runtime.stdout_closed():
                # the reader of the tables went away (`| head -1`): quietly, as `cat` would
                runtime.quiet_stdout()
                raise typer.Exit(runtime.BROKEN_PIPE_EXIT) from None
            if self.debug:
                traceback.print_exc()
            typer.echo(f"gpsg-viz: {_failure_line(exc)}{self._written_aside()}", err=True)
            raise typer.Exit(1) from None
        self.flush_notes()


def _failure_line(exc: Exception) -> str:
    """What failed, in one line: out of memory, a full disk or standard output, else a bug."""
    if runtime.out_of_memory(exc):
        return f"error: {runtime.out_of_memory_line(exc)}"
    if isinstance(exc, OSError) and (said := runtime.os_error_line(exc)) is not None:
        return f"error: {said}"
    return (
        f"internal error: {type(exc).__name__}: {exc} "
        "(run with --debug for the traceback, and please report it)"
    )


def session(ctx: typer.Context) -> Session:
    """The invocation's Session (made by the app's callback; a bare command gets its own)."""
    return ctx.ensure_object(Session)
