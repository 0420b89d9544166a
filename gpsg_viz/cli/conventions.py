"""The command line's habits, the same on every command: what a usage error, `--help` and
the usage line look like.

A usage error is at most three lines (the usage, where help is, the error naming the
option), not a box drawn around a wrapped message; help is plain text wrapped to the
terminal (80 columns read well), examples kept as lines a shell takes when pasted; the usage
line names arguments as the help does (`LOG`, not `{LOG}`); a default given as words (the
methods a command runs by default) reads `[default: vd:1 vd:5]`, not `[default: (vd:1 vd:5)]`.
"""

from __future__ import annotations

import inspect
import re
import sys
import textwrap
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import typer
import typer.core
from typer import _click as click  # typer's own copy of click: its classes are not click's

HELP_OPTIONS = ["-h", "--help"]
CONTEXT_SETTINGS: dict[str, Any] = {"help_option_names": HELP_OPTIONS}
COMMANDS = ("gpsg-viz ", "rerun ")  # example lines that are commands: a wrapped one ends in \
CONTINUED_INDENT = 4  # a wrapped example's further lines, beyond its first


def usage_error_lines(error: click.ClickException) -> list[str]:
    """The error as at most three lines: the usage, where help is, the message on one line."""
    lines = []
    ctx = getattr(error, "ctx", None)
    if ctx is not None:
        lines.append(" ".join(ctx.get_usage().split()))
        if ctx.command.get_help_option(ctx) is not None:
            lines.append(f"Try '{ctx.command_path} --help' for help.")
    lines.append(f"Error: {' '.join(error.format_message().split())}")
    return lines


class HelpText:
    """The docstring under a command's usage line, as paragraph_lines lays it out."""

    help: str | None

    def format_help_text(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        text = inspect.cleandoc(self.help or "").partition("\f")[0]
        if not text:
            return
        formatter.write_paragraph()
        with formatter.indentation():
            width = max(formatter.width - formatter.current_indent, 40)
            margin = " " * formatter.current_indent
            paragraphs = re.split(r"\n[ \t]*\n", text)
            for number, paragraph in enumerate(paragraphs):
                if number:
                    formatter.write("\n")
                for line in paragraph_lines(paragraph, width):
                    formatter.write(f"{margin}{line}\n" if line else "\n")


class Group(HelpText, typer.core.TyperGroup):
    """The app: its usage errors as usage_error_lines says, exit 2."""

    def main(  # type: ignore[override]
        self,
        args: Sequence[str] | None = None,
        prog_name: str | None = None,
        complete_var: str | None = None,
        standalone_mode: bool = True,
        **extra: Any,
    ) -> Any:
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        try:
            code = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        except click.exceptions.NoArgsIsHelpError as exc:  # the bare command: its help
            exc.show()
            sys.exit(exc.exit_code)
        except click.ClickException as exc:
            click.echo("\n".join(usage_error_lines(exc)), err=True)
            sys.exit(exc.exit_code)
        except typer.Abort:
            click.echo("Aborted!", err=True)
            sys.exit(1)
        sys.exit(code if isinstance(code, int) else 0)


class Command(HelpText, typer.core.TyperCommand):
    """A command: its usage line without braces, its help text and defaults as plain text."""

    def collect_usage_pieces(self, ctx: click.Context) -> list[str]:
        pieces = super().collect_usage_pieces(ctx)
        return [p[1:-1] if p.startswith("{") and p.endswith("}") else p for p in pieces]

    def format_options(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        arguments, options = [], []
        for param in self.get_params(ctx):
            record = param.get_help_record(ctx)
            if record is None:
                continue
            name, text = record
            shown = getattr(param, "show_default", None)
            if isinstance(shown, str):  # typer writes a default given as words in brackets
                text = text.replace(f"default: ({shown})", f"default: {shown}")
            (arguments if param.param_type_name == "argument" else options).append((name, text))
        if arguments:
            with formatter.section("Arguments"):
                write_dl(formatter, arguments)
        if options:
            with formatter.section("Options"):
                write_dl(formatter, options)


def write_dl(
    formatter: click.HelpFormatter, rows: list[tuple[str, str]], col_max: int = 30, gap: int = 2
) -> None:
    """click's definition list (name, then its help beside it), wrapped at spaces only: an
    option named in a help text (`--outage-length`) is never broken at its hyphens."""
    first_col = min(max(len(name) for name, _ in rows), col_max) + gap
    margin = " " * formatter.current_indent
    width = max(formatter.width - first_col - 2, 10)
    for name, text in rows:
        formatter.write(f"{margin}{name}")
        lines = textwrap.wrap(text, width, break_on_hyphens=False, break_long_words=False)
        if not lines:
            formatter.write("\n")
            continue
        if len(name) <= first_col - gap:
            formatter.write(" " * (first_col - len(name)))
        else:
            formatter.write("\n" + " " * (first_col + formatter.current_indent))
        formatter.write(f"{lines[0]}\n")
        for line in lines[1:]:
            formatter.write(f"{margin}{' ' * first_col}{line}\n")


def paragraph_lines(paragraph: str, width: int) -> list[str]:
    """One paragraph of a docstring as help lines of at most `width` (where words allow).

    Prose is rewrapped. An indented paragraph (examples, a list) keeps its lines; one too
    long is broken at spaces, never inside an option (`--metrics-json`), its further lines
    indented beyond the first; an example command so broken ends each line but its last
    with ` \\`, so it still runs when pasted."""
    lines = paragraph.splitlines()
    if not lines[0][:1].isspace():
        return textwrap.wrap(" ".join(paragraph.split()), width, break_on_hyphens=False)
    out: list[str] = []
    for line in lines:
        indent = len(line) - len(line.lstrip())
        command = line.lstrip().startswith(COMMANDS) or (out and out[-1].endswith("\\"))
        if len(line) <= width:
            out.append(line.rstrip())
            continue
        further = " " * (indent + CONTINUED_INDENT)
        ending = " \\" if command else ""
        pieces = textwrap.wrap(
            line.strip(),
            width - len(ending),
            initial_indent=" " * indent,
            subsequent_indent=further,
            break_on_hyphens=False,
            break_long_words=False,
        )
        out += [f"{piece}{ending}" for piece in pieces[:-1]] + pieces[-1:]
    return out


class ReplayCommand(Command):
    """`replay`, where `--json PATH` still writes the metrics to PATH (deprecated): `--json`
    was --metrics-json's other name before it meant, as everywhere, the document on standard
    output."""

    old_option, new_option = "--json", "--metrics-json"

    def parse_args(self, ctx: click.Context, args: list[str]) -> list[str]:
        args, deprecated = self.old_json_path(ctx, list(args))
        said = ctx.resilient_parsing or {"-q", "--quiet"} & set(args)  # completing, or quiet
        if deprecated and not said:
            click.echo(
                f"gpsg-viz: warning: {self.old_option} PATH is deprecated: write "
                f"{self.new_option} PATH ({self.old_option} alone prints the metrics)",
                err=True,
            )
        return super().parse_args(ctx, args)

    def old_json_path(self, ctx: click.Context, args: list[str]) -> tuple[list[str], bool]:
        """`args` with `--json PATH` as `--metrics-json PATH` where PATH cannot be meant
        otherwise: `--json=PATH`, or a next argument that is no option and no log, and either
        ends in .json or is a second positional argument (replay takes one LOG)."""
        valued = {
            name
            for param in self.get_params(ctx)
            if param.param_type_name == "option"
            and not getattr(param, "is_flag", False)
            and not getattr(param, "count", False)
            for name in param.opts
        }
        positional: list[int] = []
        index = 0
        while index < len(args):
            arg = args[index]
            if arg == "--":
                positional += range(index + 1, len(args))
                break
            if arg in valued:
                index += 2
                continue
            if arg == "-" or not arg.startswith("-"):
                positional.append(index)
            index += 1
        out: list[str] = []
        deprecated = False
        skip = False
        for index, arg in enumerate(args):
            if skip:
                skip = False
                continue
            if arg == "--":
                out += args[index:]
                break
            if arg.startswith(f"{self.old_option}="):
                out.append(f"{self.new_option}={arg.split('=', 1)[1]}")
                deprecated = True
                continue
            following = index + 1
            if arg == self.old_option and following in positional:
                path = args[following]
                second = len(positional) >= 2
                if (path.lower().endswith(".json") or second) and not _is_log(path):
                    out += [self.new_option, path]
                    deprecated = skip = True
                    continue
            out.append(arg)
        return out, deprecated


def _is_log(path: str) -> bool:
    """Whether `path` is a file a reader recognises (then it is the LOG, not an output)."""
    from gpsg_viz.logs import FORMATS, SNIFF_BYTES

    try:
        if not Path(path).is_file():
            return False
        with open(path, "rb") as handle:
            head = handle.read(SNIFF_BYTES)
    except OSError:
        return False
    return bool(head) and any(spec.sniff(head) for spec in FORMATS.values())
