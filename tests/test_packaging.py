"""The package as others get it: `python -m build` makes a wheel of gpsg_viz alone, and the
wheel installed in a fresh virtualenv runs `simulate` and `replay` outside the source tree.

Under a minute (the build backend in its own environment, a venv), so it runs only with
GPSG_PACKAGING=1, as .ci/run sets. Its dependencies are then taken from this test's own
environment, checked against the versions the wheel asks for (installing them from the index
takes minutes and about 1 GB); GPSG_PACKAGING=full installs them from the index instead."""

from __future__ import annotations

import os
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest
from conftest import ROOT

MODE = os.environ.get("GPSG_PACKAGING", "")
pytestmark = pytest.mark.skipif(
    MODE not in {"1", "full"}, reason="builds and installs a wheel: set GPSG_PACKAGING=1"
)
BUILD_TIMEOUT_S = 300
RUN_TIMEOUT_S = 120
# what the fresh environment runs: every requirement the wheel declares (extras left out) is
# installed at a version it accepts, and gpsg_viz is imported from the wheel's copy
CHECK_REQUIREMENTS = """
import sys
from importlib.metadata import PackageNotFoundError, requires, version
from packaging.requirements import Requirement
import gpsg_viz
problems = []
for line in requires("gpsg-viz") or []:
    wanted = Requirement(line)
    if wanted.marker is not None and not wanted.marker.evaluate({"extra": ""}):
        continue
    try:
        found = version(wanted.name)
    except PackageNotFoundError:
        problems.append(f"{wanted.name}: not installed")
        continue
    if not wanted.specifier.contains(found, prereleases=True):
        problems.append(f"{wanted.name} {found}: the wheel asks for {wanted.specifier}")
print(gpsg_viz.__file__)
sys.exit("\\n".join(problems) or None)
"""


def run(argv: list[str | Path], cwd: Path, timeout_s: float = RUN_TIMEOUT_S) -> str:
    done = subprocess.run(
        [str(a) for a in argv],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=timeout_s,
        env={**os.environ, "CI": "1"},
    )
    assert done.returncode == 0, f"{argv}\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}"
    return done.stdout


def package_modules() -> set[str]:
    """The package's modules in the source tree, as a wheel lists them."""
    return {
        path.relative_to(ROOT).as_posix()
        for path in (ROOT / "gpsg_viz").rglob("*.py")
        if "__pycache__" not in path.parts
    }


def test_the_wheel_installs_in_a_fresh_venv_and_runs(tmp_path):
    dist = tmp_path / "dist"
    run([sys.executable, "-m", "build", "--outdir", dist, ROOT], ROOT, BUILD_TIMEOUT_S)
    (wheel,) = dist.glob("gpsg_viz-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    tops = {name.split("/", 1)[0] for name in names}
    assert tops == {"gpsg_viz", wheel.name.split("-py3")[0] + ".dist-info"}, tops
    assert package_modules() <= set(names)  # no package left out (a folder without __init__)

    venv = tmp_path / "venv"
    # without a pip of its own (ensurepip alone took 15 s on a loaded CI machine): this
    # environment's pip installs into it
    run([sys.executable, "-m", "venv", "--without-pip", venv], tmp_path)
    python, bin_dir = venv / "bin" / "python", venv / "bin"
    pip = [sys.executable, "-m", "pip", "--python", python, "install", "-q"]
    if MODE == "full":
        # packaging: for the check below (the test environment has it, by build)
        run([*pip, wheel, "packaging"], tmp_path, BUILD_TIMEOUT_S)
    else:
        run([*pip, "--no-deps", "--no-index", wheel], tmp_path)
        site = run(
            [python, "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"], tmp_path
        )
        # the dependencies, from this environment; its own gpsg_viz (an editable install) is
        # not on that path: its finder is a .pth file, which a path added this way does not run
        (Path(site.strip()) / "gpsg_viz_dependencies.pth").write_text(
            sysconfig.get_path("purelib") + "\n"
        )
    where = run([python, "-c", CHECK_REQUIREMENTS], tmp_path).strip()
    assert Path(where).is_relative_to(venv), f"gpsg_viz came from {where}, not the wheel"

    work = tmp_path / "work"  # outside the source tree, so nothing of it is on the path
    work.mkdir()
    run([bin_dir / "gpsg-viz", "simulate", "X.log"], work)
    run([bin_dir / "gpsg-viz", "replay", "X.log", "--save", "X.rrd", "-q"], work)
    assert (work / "X.rrd").stat().st_size > 0
