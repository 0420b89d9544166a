"""The house's rules that no single module can check: entity paths declared once and true
to the docs' table of views; imports running one way with no cycle, and rerun imported by
record/ only."""

from __future__ import annotations

import ast
import functools
import re
from collections.abc import Mapping
from pathlib import Path

import pytest
import rrd
from conftest import ROOT

from gpsg_viz.record import paths

PACKAGE = ROOT / "gpsg_viz"


VIEWS_PAGE = ROOT / "docs" / "reference" / "views.md"


def documented_view_paths() -> set[str]:
    """The entity paths the docs' table of views names (its second column)."""
    text = VIEWS_PAGE.read_text()
    table = text.split("\n## The views\n", 1)[1].split("\n## ", 1)[0]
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


def test_the_views_table_names_every_declared_path_and_no_other():
    named = documented_view_paths()
    assert set(paths.DOCUMENTED) <= named
    for path in named:
        assert any(matches(path, t) for t in paths.DOCUMENTED), path


@pytest.mark.parametrize("recording", ["sample_replay", "sweep_replay"])
def test_every_path_of_a_recording_is_declared(recording, request):
    for entity in rrd.entities(request.getfixturevalue(recording)["rrd"]):
        if entity.startswith("/__properties"):
            continue
        assert any(matches(entity, t) for t in paths.DOCUMENTED), entity


# Bottom-up: a module may import from its own layer and those below it. The keys are the
# top-level modules and packages of gpsg_viz; "__init__" is gpsg_viz itself (its __version__).
LAYERS = {
    "__init__": 0,
    "units": 0,
    "errors": 0,
    "json_text": 0,
    "redact": 0,  # credentials out of URLs: imports nothing of gpsg_viz
    "runtime": 0,  # process-wide settings: imports nothing of gpsg_viz (the CLI reads it)
    "atomic": 1,
    "sinks": 1,
    "logs": 2,
    "scoring": 3,
    "calibration": 4,
    "method": 5,
    "config": 6,
    "simulate": 7,
    "pipeline": 8,
    "replay_report": 9,
    "export": 10,
    "record": 10,
    "api": 11,  # the Python API: pipeline, export and record for notebooks
    "fleet": 11,
    "cli": 12,
    "__main__": 13,
}
RERUN_HOME = "record"  # the only top-level package that may import rerun, so the rest stays cheap


def package_of(file: Path) -> Path:
    """The top-level package holding a file: the highest folder of an unbroken __init__.py chain."""
    top = file.parent
    while (top.parent / "__init__.py").is_file():
        top = top.parent
    return top


def module_name(file: Path) -> str:
    """The dotted name a file is imported by (a package's __init__.py is the package)."""
    parts = file.relative_to(package_of(file).parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def is_module(name: str, top: Path) -> bool:
    """Whether a dotted name is a module or package of the top-level package `top`."""
    parts = name.split(".")
    if parts[0] != top.name:
        return False
    path = top.parent.joinpath(*parts)
    return path.with_suffix(".py").is_file() or (path / "__init__.py").is_file()


@functools.cache  # the three checks of gpsg_viz parse each file once
def import_sites(file: Path) -> tuple[tuple[int, str], ...]:
    """(line, module) for each import of a file, anywhere in it (functions and
    `if TYPE_CHECKING:` blocks too), relative imports made absolute against the file's own
    package, and `from X import name` read as X.name where that is a module of the package."""
    top = package_of(file)
    own = module_name(file).split(".")
    package = own if file.name == "__init__.py" else own[:-1]
    sites: list[tuple[int, str]] = []
    for node in ast.walk(ast.parse(file.read_text(), str(file))):
        if isinstance(node, ast.Import):
            sites += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level > len(package):
                raise ValueError(f"{file}:{node.lineno}: relative import above {top.name}")
            base = node.module or ""
            if node.level:  # level 1 is the file's package, level 2 its parent, ...
                base = ".".join([*package[: len(package) - node.level + 1], *filter(None, [base])])
            for alias in node.names:
                submodule = f"{base}.{alias.name}"
                sites.append((node.lineno, submodule if is_module(submodule, top) else base))
    return tuple(sorted(sites))


def imports_of(file: Path) -> set[str]:
    """Every module a file imports (gpsg_viz's and others'), resolved as import_sites says."""
    return {name for _, name in import_sites(file)}


def modules_of(root: Path) -> dict[str, Path]:
    """Each module of the package at `root`, by dotted name."""
    return {module_name(file): file for file in sorted(root.rglob("*.py"))}


def layer_key(module: str) -> str:
    """The LAYERS key of a module: its top-level name under the package, or the package's own."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def where(file: Path, root: Path) -> str:
    """A file as a violation names it: its path from the package's folder."""
    return file.relative_to(root.parent).as_posix()


def layer_violations(root: Path, layers: Mapping[str, int] = LAYERS) -> list[str]:
    """Modules without a layer, LAYERS keys without a module, and each import of the package
    (by any means) that reaches a layer above the importer's or a module of no layer."""
    modules = modules_of(root)
    found = [
        f"LAYERS names {key!r}, which {root.name} has no module of"
        for key in sorted(set(layers) - {layer_key(name) for name in modules})
    ]
    for name, file in modules.items():
        own = layers.get(layer_key(name))
        if own is None:
            found.append(f"{where(file, root)}: {name} has no layer in LAYERS")
            continue
        for line, target in import_sites(file):
            if target.split(".")[0] != root.name:
                continue
            theirs = layers.get(layer_key(target))
            if theirs is None:
                found.append(f"{where(file, root)}:{line}: {name} imports {target}, of no layer")
            elif theirs > own:
                found.append(
                    f"{where(file, root)}:{line}: {name} (layer {own}) imports {target}"
                    f" (layer {theirs})"
                )
    return found


def rerun_imports(root: Path) -> list[str]:
    """Each import of rerun outside the package's record/, at the top level or in a function."""
    home = f"{root.name}.{RERUN_HOME}"
    return [
        f"{where(file, root)}:{line}: {name} imports {target}; only {home} may"
        for name, file in modules_of(root).items()
        if name != home and not name.startswith(home + ".")
        for line, target in import_sites(file)
        if target == "rerun" or target.startswith("rerun.")
    ]


def import_cycles(root: Path) -> list[str]:
    """One shortest cycle through the first module of each group of modules that import one
    another round; a package's __init__ importing its own submodules is how packages
    re-export, and is no cycle."""
    modules = modules_of(root)
    graph = {
        name: sorted(
            {t for t in imports_of(file) if t in modules and not (t + ".").startswith(name + ".")}
        )
        for name, file in modules.items()
    }
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    groups: list[list[str]] = []

    def connect(node: str) -> None:  # Tarjan's strongly connected components
        index[node] = low[node] = len(index)
        stack.append(node)
        for nxt in graph[node]:
            if nxt not in index:
                connect(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            group = [stack.pop()]
            while group[-1] != node:
                group.append(stack.pop())
            if len(group) > 1:
                groups.append(sorted(group))

    for name in graph:
        if name not in index:
            connect(name)
    found = []
    for group in sorted(groups):
        start, members = group[0], set(group)
        came_from: dict[str, str] = {}
        frontier = [start]
        while start not in came_from:  # breadth first, inside the group, back to the start
            reached = []
            for node in frontier:
                for nxt in graph[node]:
                    if nxt in members and nxt not in came_from:
                        came_from[nxt] = node
                        reached.append(nxt)
            frontier = reached
        path = [start, came_from[start]]
        while path[-1] != start:
            path.append(came_from[path[-1]])
        found.append("import cycle: " + " -> ".join(reversed(path)))
    return found


def test_every_module_has_a_layer_and_imports_run_one_way():
    assert layer_violations(PACKAGE) == []


def test_only_record_imports_rerun():
    assert rerun_imports(PACKAGE) == []
    recorders = [f for name, f in modules_of(PACKAGE).items() if layer_key(name) == RERUN_HOME]
    assert any("rerun" in imports_of(f) for f in recorders)  # the rule reads the real imports


def test_no_import_cycle():
    assert import_cycles(PACKAGE) == []


MAX_MODULES = 12  # a room a reader takes in at a glance; past it, a room of its own inside


def crowded_rooms(root: Path) -> list[str]:
    """Every folder of the package with more than MAX_MODULES modules (its __init__ too),
    and every folder without the one-line docstring that says its job."""
    found = []
    for folder in [root, *(d for d in root.rglob("*") if d.is_dir())]:
        modules = sorted(folder.glob("*.py"))
        if not modules:
            continue
        if len(modules) > MAX_MODULES:
            found.append(f"{folder.relative_to(root.parent)}: {len(modules)} modules")
        face = folder / "__init__.py"
        if not (face.exists() and ast.get_docstring(ast.parse(face.read_text()))):
            found.append(f"{folder.relative_to(root.parent)}: no docstring saying its job")
    return found


def test_every_room_holds_at_most_a_dozen_modules_and_says_its_job():
    assert crowded_rooms(PACKAGE) == []


def test_a_crowded_room_is_found(tmp_path):
    room = tmp_path / "plant" / "busy"
    room.mkdir(parents=True)
    (tmp_path / "plant" / "__init__.py").write_text('"""The plant."""\n')
    (room / "__init__.py").write_text("")
    for i in range(MAX_MODULES):
        (room / f"m{i}.py").write_text("")
    found = crowded_rooms(tmp_path / "plant")
    assert found == ["plant/busy: 13 modules", "plant/busy: no docstring saying its job"]


# A small package planted under tmp_path, clean until a test plants one fault in it: each
# test then expects exactly that fault, so a checker that misses it, or flags more, fails.
PLANT_LAYERS = {key: LAYERS[key] for key in ("__init__", "units", "logs", "record", "cli")}
CLEAN_PLANT = {
    "__init__.py": '__version__ = "0"\n',
    "units.py": "KMH_PER_MS = 3.6\n",
    "logs/__init__.py": "from . import model\nfrom .model import Log\n",
    "logs/model.py": "from plant import __version__\n\nfrom .. import units\n\n\nclass Log: ...\n",
    "record/__init__.py": "import rerun as rr\n",
    "record/writer.py": "def blueprint():\n    import rerun.blueprint as rrb\n",
    "cli/__init__.py": "from plant.record import writer\n\nfrom ..logs import Log\n",
}


def write_plant(folder: Path, extra: Mapping[str, str] | None = None) -> Path:
    """The clean plant under `folder`, with `extra` files written over or beside it."""
    root = folder / "plant"
    for relative, text in {**CLEAN_PLANT, **(extra or {})}.items():
        (root / relative).parent.mkdir(parents=True, exist_ok=True)
        (root / relative).write_text(text)
    return root


def test_the_clean_plant_passes_and_its_relative_imports_resolve(tmp_path):
    root = write_plant(tmp_path)
    assert layer_violations(root, PLANT_LAYERS) == []
    assert rerun_imports(root) == []
    assert import_cycles(root) == []  # logs/__init__ importing logs.model is no cycle
    assert imports_of(root / "logs/__init__.py") == {"plant.logs.model"}
    assert imports_of(root / "logs/model.py") == {"plant", "plant.units"}
    assert imports_of(root / "cli/__init__.py") == {"plant.record.writer", "plant.logs"}
    assert imports_of(root / "record/writer.py") == {"rerun.blueprint"}


@pytest.mark.parametrize(
    "closing",
    [
        "from . import gaps\n",
        "def late():\n    from .gaps import GAP\n",
        "from typing import TYPE_CHECKING\n\nif TYPE_CHECKING:\n    from plant.logs import gaps\n",
    ],
)
def test_a_planted_cycle_is_found(tmp_path, closing):
    model = CLEAN_PLANT["logs/model.py"] + closing
    root = write_plant(tmp_path, {"logs/gaps.py": "from . import model\n", "logs/model.py": model})
    assert import_cycles(root) == [
        "import cycle: plant.logs.gaps -> plant.logs.model -> plant.logs.gaps"
    ]
    assert layer_violations(root, PLANT_LAYERS) == []  # one layer: only the cycle is wrong


@pytest.mark.parametrize(
    ("planted", "line", "target"),
    [
        ("from ..cli import x\n", 1, "plant.cli"),
        ("from plant.cli import x\n", 1, "plant.cli"),
        ("import plant.cli\n", 1, "plant.cli"),
        ("from .. import cli\n", 1, "plant.cli"),
        ("def late():\n    from ..cli import x\n", 2, "plant.cli"),
        (
            "from typing import TYPE_CHECKING\n\nif TYPE_CHECKING:\n    from plant import cli\n",
            4,
            "plant.cli",
        ),
        ("def late():\n    from ..record import writer\n", 2, "plant.record.writer"),
    ],
)
def test_a_planted_upward_import_is_found(tmp_path, planted, line, target):
    root = write_plant(tmp_path, {"logs/upward.py": planted})
    assert layer_violations(root, PLANT_LAYERS) == [
        f"plant/logs/upward.py:{line}: plant.logs.upward (layer {LAYERS['logs']}) imports"
        f" {target} (layer {LAYERS[layer_key(target)]})"
    ]


def test_a_planted_module_of_no_layer_is_named(tmp_path):
    stray = {"stray.py": "", "newthing/__init__.py": "", "newthing/deep.py": "X = 1\n"}
    assert layer_violations(write_plant(tmp_path, stray), PLANT_LAYERS) == [
        "plant/newthing/__init__.py: plant.newthing has no layer in LAYERS",
        "plant/newthing/deep.py: plant.newthing.deep has no layer in LAYERS",
        "plant/stray.py: plant.stray has no layer in LAYERS",
    ]


def test_an_import_of_a_module_of_no_layer_and_a_stale_layer_are_named(tmp_path):
    root = write_plant(tmp_path, {"units.py": "from plant.nowhere import X\n"})
    assert layer_violations(root, {**PLANT_LAYERS, "fleet": 11}) == [
        "LAYERS names 'fleet', which plant has no module of",
        "plant/units.py:1: plant.units imports plant.nowhere, of no layer",
    ]


@pytest.mark.parametrize(
    ("planted", "line", "target"),
    [
        ("import rerun as rr\n", 1, "rerun"),
        ("def show():\n    import rerun.blueprint as rrb\n", 2, "rerun.blueprint"),
        ("from rerun.blueprint.encodings import TextLogColumn\n", 1, "rerun.blueprint.encodings"),
        ("from rerun import blueprint\n", 1, "rerun"),
    ],
)
def test_a_planted_rerun_import_outside_record_is_found(tmp_path, planted, line, target):
    root = write_plant(tmp_path, {"logs/view.py": planted})
    assert rerun_imports(root) == [
        f"plant/logs/view.py:{line}: plant.logs.view imports {target}; only plant.record may"
    ]
