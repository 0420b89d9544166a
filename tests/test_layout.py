"""The house's rules that no single module can check: entity paths declared once and true
to the README, imports running one way with no cycle."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest
import rrd
from conftest import ROOT

from gpsg_viz.record import paths

PACKAGE = ROOT / "gpsg_viz"


def readme_view_paths() -> set[str]:
    """The entity paths the README's table of views names (its second column)."""
    text = (ROOT / "README.md").read_text()
    table = text.split("## Opening the recording", 1)[1].split("\n\n## ", 1)[0]
    found: set[str] = set()
    for line in table.splitlines():
        cells = line.split(" | ")
        if line.startswith("| **") and len(cells) >= 3:
            found |= set(re.findall(r"`(/[^`]*)`", cells[1]))
    return found


def matches(path: str, template: str) -> bool:
    pattern = re.escape(template).replace(re.escape("<method>"), r"[^/]+")
    pattern = pattern.replace(re.escape("<marker>"), r"[^/]+").replace(
        re.escape("<series>"), r"[^/]+"
    )
    pattern = pattern.replace(re.escape("<window>"), r"[^/]+")
    return re.fullmatch(pattern, path) is not None


def test_the_readme_table_names_every_declared_path_and_no_other():
    named = readme_view_paths()
    assert set(paths.DOCUMENTED) <= named
    for path in named:
        assert any(matches(path, t) for t in paths.DOCUMENTED), path


@pytest.mark.parametrize("recording", ["sample_replay", "sweep_replay"])
def test_every_path_of_a_recording_is_declared(recording, request):
    for entity in rrd.entities(request.getfixturevalue(recording)["rrd"]):
        if entity.startswith("/__properties"):
            continue
        assert any(matches(entity, t) for t in paths.DOCUMENTED), entity


LAYERS = {  # a module may import from its own layer and those below it
    "units": 0,
    "errors": 0,
    "atomic": 0,
    "sinks": 0,
    "json_text": 0,
    "logs": 1,
    "scoring": 2,
    "calibration": 3,
    "method": 4,
    "config": 5,
    "simulate": 5,
    "pipeline": 6,
    "replay_report": 7,
    "export": 7,
    "record": 7,
    "fleet": 8,
    "cli": 9,
    "runtime": 9,
    "__main__": 10,
}


def imports_of(file: Path) -> set[str]:
    """The gpsg_viz modules a file imports at its top level or inside functions."""
    tree = ast.parse(file.read_text())
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            if node.module.startswith("gpsg_viz"):
                found.add(node.module)
                found |= {f"{node.module}.{a.name}" for a in node.names}
        elif isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.startswith("gpsg_viz")}
    return found


def module_name(file: Path) -> str:
    parts = file.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def test_imports_run_one_way():
    for file in PACKAGE.rglob("*.py"):
        own = module_name(file).split(".")
        layer = LAYERS[own[1]] if len(own) > 1 else 10
        for target in imports_of(file):
            parts = target.split(".")
            if len(parts) < 2 or parts[1] not in LAYERS:
                continue
            assert LAYERS[parts[1]] <= layer, f"{module_name(file)} imports {target}"


def test_no_import_cycle():
    modules = {module_name(f): f for f in PACKAGE.rglob("*.py")}
    graph = {
        name: {t for t in imports_of(f) if t in modules and t != name}
        for name, f in modules.items()
    }
    # a package's __init__ importing its own submodules is how packages re-export
    for name in graph:
        graph[name] = {t for t in graph[name] if not t.startswith(name + ".")}
    state: dict[str, int] = {}

    def visit(node: str, stack: list[str]) -> None:
        state[node] = 1
        for nxt in graph[node]:
            if state.get(nxt) == 1:
                cycle = [*stack[stack.index(nxt) :], nxt] if nxt in stack else [node, nxt]
                raise AssertionError("import cycle: " + " -> ".join(cycle))
            if nxt not in state:
                visit(nxt, [*stack, nxt])
        state[node] = 2

    for name in graph:
        if name not in state:
            visit(name, [name])
