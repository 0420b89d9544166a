"""The README as a reader pastes it: every command of its shell blocks runs, in a folder of its
own, and its two set-up commands are the ones .ci/run runs; its links lead somewhere."""

from __future__ import annotations

import itertools
import os
import re
import shlex
import shutil
import subprocess
import sys
import unicodedata
from pathlib import Path

import pytest
from conftest import ROOT

README = ROOT / "README.md"
CI_RUN = ROOT / ".ci" / "run"
BIN = Path(sys.executable).parent  # the virtualenv the tests run in: the README's .venv/bin
SHELL_LANGUAGES = {"sh", "bash", "shell", "console", ""}
SETUP_START = "python3 -m venv .venv && "
INSTALL = SETUP_START + ".venv/bin/pip install -e . && "  # the first set-up command, then a run
ACTIVATE = "source .venv/bin/activate"
COMMAND_TIMEOUT_S = 120  # a tour command takes a few seconds; a hang fails with its output
MAX_LINES = 160  # "at most about 150": the manual is docs/, the README its front page
# options whose value is a file or folder the command writes (compare's --json is a flag)
OUTPUT_OPTIONS = {"--save", "--out", "--truth", "--metrics-json", "--export"}
SHELL_OPERATORS = {"|", "||", "&&", ";", ">", ">>", "<", "&"}


def shell_commands(text: str) -> list[str]:
    """Each command of the fenced shell blocks, in order: continuation lines joined, blank
    lines and comments dropped."""
    commands: list[str] = []
    for language, body in re.findall(r"^```(\w*)\n(.*?)^```", text, re.M | re.S):
        if language not in SHELL_LANGUAGES:
            continue
        for line in body.replace("\\\n", " ").splitlines():
            line = line.split(" # ", 1)[0].strip()
            if line and not line.startswith("#"):
                commands.append(" ".join(line.split()))
    return commands


def setup_commands(commands: list[str]) -> list[str]:
    return [c for c in commands if c.startswith(SETUP_START)]


def tour(commands: list[str]) -> list[list[str]]:
    """The commands to run, as argument lists: the gpsg-viz ones, with the gpsg-viz run that
    closes the first set-up command (the venv and the install are this test's own)."""
    runs = []
    for command in commands:
        if command.startswith(INSTALL):
            command = command.removeprefix(INSTALL)
        elif command.startswith(SETUP_START) or command == ACTIVATE:
            continue
        runs.append(shlex.split(command))
    return runs


def program(argv: list[str]) -> str:
    """The program a command runs, without the `.venv/bin/` the README may put before it."""
    return argv[0].removeprefix(".venv/bin/")


def written(argv: list[str]) -> list[str]:
    """The files and folders a gpsg-viz command names as its outputs."""
    found = [value for option, value in itertools.pairwise(argv) if option in OUTPUT_OPTIONS]
    if len(argv) > 2 and argv[1] == "simulate":
        found.append(argv[2])
    return found


def slug(heading: str) -> str:
    """A heading's anchor as the docs site (Python-Markdown's toc) makes it."""
    text = unicodedata.normalize("NFKD", heading).encode("ascii", "ignore").decode()
    text = re.sub(r"[^\w\s-]", "", text).strip().lower()
    return re.sub(r"[-\s]+", "-", text)


def anchors(page: Path) -> set[str]:
    text = re.sub(r"^```.*?^```", "", page.read_text(), flags=re.M | re.S)
    return {slug(h) for h in re.findall(r"^#+ (.+?)\s*$", text, re.M)}


@pytest.fixture(scope="module")
def commands() -> list[str]:
    return shell_commands(README.read_text())


def test_the_two_setup_commands_are_the_ones_ci_runs(commands):
    setups = setup_commands(commands)
    assert len(setups) == 2, setups
    install_and_run, install_and_test = setups
    ci_lines = [line.strip() for line in CI_RUN.read_text().splitlines()]
    assert install_and_test in ci_lines, "the README's test command is not what .ci/run runs"
    assert install_and_run.startswith(INSTALL)  # the same venv, the package without extras
    assert program(shlex.split(install_and_run.removeprefix(INSTALL))) == "gpsg-viz"
    assert install_and_test.startswith(SETUP_START + ".venv/bin/pip install -e '.[test]' && ")


def test_the_readme_shows_only_commands_this_test_checks(commands):
    for argv in tour(commands):
        assert program(argv) in {"gpsg-viz", "rerun"}, f"not checked here: {shlex.join(argv)}"
        assert not SHELL_OPERATORS & set(argv), f"one command a line, please: {shlex.join(argv)}"
    assert ACTIVATE in commands  # the tour's bare commands need it, and say so once


def test_every_command_of_the_readme_runs(commands, tmp_path):
    if not (BIN / "gpsg-viz").is_file():
        pytest.skip(f"gpsg-viz is not installed beside {sys.executable}")
    shutil.copytree(ROOT / "recordings", tmp_path / "recordings")  # the repository's inputs
    env = {**os.environ, "PATH": f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}", "CI": "1"}
    viewed = []
    for argv in tour(commands):
        shown = shlex.join(argv)
        if program(argv) == "rerun":  # the viewer needs a screen: check what it would open
            assert (BIN / "rerun").is_file(), "rerun-sdk installs no rerun command"
            viewed += argv[1:]
            continue
        done = subprocess.run(
            [str(BIN / "gpsg-viz"), *argv[1:]],
            cwd=tmp_path,
            env=env,
            capture_output=True,
            text=True,
            timeout=COMMAND_TIMEOUT_S,
        )
        assert done.returncode == 0, f"{shown}\n{done.stdout[-2000:]}\n{done.stderr[-2000:]}"
        for target in written(argv):
            assert (tmp_path / target).exists(), f"{shown} did not write {target}"
    for target in viewed:
        assert (tmp_path / target).is_file(), f"the tour opens {target} before making it"


def test_the_readme_stays_a_front_page():
    lines = README.read_text().splitlines()
    assert len(lines) <= MAX_LINES, f"{len(lines)} lines: move the detail into docs/"


def test_the_readme_links_lead_to_files_and_headings():
    text = README.read_text()
    links = re.findall(r"\]\(([^)\s]+)\)", text)
    local = [link for link in links if not re.match(r"[a-z]+:", link)]
    assert local, "the README links into the docs"
    for link in local:
        path, _, anchor = link.partition("#")
        target = README.parent / path
        assert target.exists(), link
        if anchor:
            assert anchor in anchors(target), link


def test_the_parsers_read_blocks_setups_and_outputs():
    text = "\n".join(
        [
            "```sh",
            "python3 -m venv .venv && .venv/bin/pip install -e . && .venv/bin/gpsg-viz info a.log",
            "# a comment",
            "gpsg-viz replay a.log \\",
            "    --save out.rrd   # the recording",
            "```",
            "```python",
            "gpsg-viz not-a-shell-block",
            "```",
            "```",
            "gpsg-viz simulate b.log --truth t.csv",
            "```",
        ]
    )
    found = shell_commands(text)
    assert found == [
        "python3 -m venv .venv && .venv/bin/pip install -e . && .venv/bin/gpsg-viz info a.log",
        "gpsg-viz replay a.log --save out.rrd",
        "gpsg-viz simulate b.log --truth t.csv",
    ]
    assert setup_commands(found) == found[:1]
    runs = tour(found)
    assert runs[0] == [".venv/bin/gpsg-viz", "info", "a.log"] and program(runs[0]) == "gpsg-viz"
    assert [written(argv) for argv in runs] == [[], ["out.rrd"], ["t.csv", "b.log"]]
    assert slug("A real drive") == "a-real-drive" and slug("`compare --json`") == "compare-json"
