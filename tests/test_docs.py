"""The options reference (docs/reference/options.md) held to the commands as they are: each
command's table names exactly the options the command has, with the defaults it uses."""

from __future__ import annotations

import re

import pytest
import typer
from conftest import ROOT

from gpsg_viz.cli import app

OPTIONS_PAGE = ROOT / "docs" / "reference" / "options.md"
GLOBAL = "(before the command)"  # the page's first table, of the app's own options


def documented_tables(text: str) -> dict[str, dict[str, str]]:
    """Per command (a `## name` section; GLOBAL before the first), each option its table
    names in a row's first cell (every `--name` and `-q` of it) -> that row's default cell
    ("" where the table has no default column). Only a section's first table counts."""
    tables: dict[str, dict[str, str]] = {}
    section, in_table, done = GLOBAL, False, set()
    for line in text.splitlines():
        heading = re.fullmatch(r"## (\w+)", line)
        if heading:
            section, in_table = heading.group(1), False
            continue
        if not line.startswith("|"):
            if in_table:
                done.add(section)  # the section's first table has ended
            in_table = False
            continue
        in_table = True
        if section in done or not line.startswith("| `-"):
            continue
        cells = [cell.strip() for cell in line.strip("|").split(" | ")]
        default = cells[1] if len(cells) >= 3 else ""
        for name in re.findall(r"`(--?[a-z][a-z-]*)", cells[0]):
            tables.setdefault(section, {})[name] = default
    return tables


def command_options() -> dict[str, dict[str, object]]:
    """Per command (GLOBAL for the app's own), each option name -> its default."""
    root = typer.main.get_command(app)  # typer's own click: its classes are not click's

    def options(params: list) -> dict[str, object]:
        return {
            name: param.default
            for param in params
            if param.param_type_name == "option"
            for name in (*param.opts, *param.secondary_opts)
            if name != "--help"
        }

    found = {GLOBAL: options(root.params)}
    for name, command in root.commands.items():  # type: ignore[attr-defined]
        found[name] = options(command.params)
    return found


def default_mismatch(default: object, cell: str) -> str | None:
    """Why a table's default cell does not say the command's default, or None."""
    if isinstance(default, bool):
        return None if (cell == "off") != bool(default) else f"{cell!r} for {default}"
    if isinstance(default, int | float):
        try:
            same = float(cell) == float(default)
        except ValueError:
            same = False
        return None if same else f"{cell!r} for {default}"
    if isinstance(default, str) and default:
        return None if cell.split()[0].strip("`") == default else f"{cell!r} for {default!r}"
    return None  # None: the page says what the command does instead (by content, the log's...)


@pytest.fixture(scope="module")
def documented() -> dict[str, dict[str, str]]:
    return documented_tables(OPTIONS_PAGE.read_text())


@pytest.mark.parametrize("command", [GLOBAL, *sorted(set(command_options()) - {GLOBAL})])
def test_the_options_page_names_each_option_of_the_command(documented, command):
    real = command_options()[command]
    named = documented.get(command, {})
    assert sorted(set(real) - set(named)) == [], f"{command}: options missing from the page"
    assert sorted(set(named) - set(real)) == [], f"{command}: options the command lacks"
    wrong = {
        name: why
        for name, default in real.items()
        if named[name] and (why := default_mismatch(default, named[name]))
    }
    assert wrong == {}, f"{command}: defaults the page gives wrongly"


def test_the_parser_reads_options_and_defaults_from_the_first_table_only():
    page = "\n".join(
        [
            "| `--debug` | x |",
            "## replay",
            "| option | default | meaning |",
            "|---|---|---|",
            "| `--save OUT`, `--json PATH` | none | a |",
            "| `--quiet`, `-q` | off | b |",
            "",
            "| `--not-this` | 1 | a second table |",
            "## info",
            "| `--json` | off | c |",
        ]
    )
    assert documented_tables(page) == {
        GLOBAL: {"--debug": ""},
        "replay": {"--save": "none", "--json": "none", "--quiet": "off", "-q": "off"},
        "info": {"--json": "off"},
    }


@pytest.mark.parametrize(
    ("default", "cell", "wrong"),
    [
        (7.0, "7", False),
        (7.0, "8", True),
        (False, "off", False),
        (False, "on", True),
        ("auto", "auto", False),
        ("flat", "hills", True),
        (None, "none", False),
    ],
)
def test_a_wrong_default_is_found(default, cell, wrong):
    assert (default_mismatch(default, cell) is not None) is wrong
