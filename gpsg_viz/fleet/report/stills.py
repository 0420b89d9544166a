"""Stills of the worst recordings' speed view, from the headless Rerun viewer, when it works.

The renderer is benchmarks/screenshot.py (the real viewer on Mesa's software Vulkan);
it ships with a source checkout, not with the package, so without it there are no
stills and the page draws a plain chart instead. Each still is kept beside its
recording (worst/<name>.rrd.jpg), so `gpsg-viz report` reuses it without the viewer,
and a still is never allowed more than its share of the time limit.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterable
from pathlib import Path

from gpsg_viz.atomic import atomic_output

RENDERER = Path(__file__).resolve().parents[3] / "benchmarks" / "screenshot.py"
SIZE = (1000, 600)
SPEED_VIEW = (0.0, 0.06, 0.6, 0.5)  # the speed plot's box in the viewer's default layout
JPEG_QUALITY = 72


def still_path(worst_dir: Path, name: str) -> Path:
    return worst_dir / f"{name}.jpg"


def kept_stills(worst_dir: Path, names: Iterable[str]) -> dict[str, bytes]:
    """The stills already made for these recordings (newer than the recording itself)."""
    found = {}
    for name in names:
        still, rrd = still_path(worst_dir, name), worst_dir / name
        if still.is_file() and rrd.is_file() and still.stat().st_mtime >= rrd.stat().st_mtime:
            found[name] = still.read_bytes()
    return found


def _crop(png: Path) -> bytes:
    import io

    from PIL import Image

    with Image.open(png) as image:
        width, height = image.size
        left, top, right, bottom = SPEED_VIEW
        box = (int(left * width), int(top * height), int(right * width), int(bottom * height))
        out = io.BytesIO()
        image.convert("RGB").crop(box).save(out, "JPEG", quality=JPEG_QUALITY, optimize=True)
        return out.getvalue()


def make_stills(
    worst_dir: Path,
    windows: Iterable[tuple[str, float]],
    limit_s: float = 120.0,
    say: Callable[[str], None] | None = None,
) -> dict[str, bytes]:
    """A still for each (recording name, time of its outage's end), within `limit_s` in all;
    one that fails or runs out of time is left out, with a word through `say`."""
    say = say or (lambda _message: None)
    if not RENDERER.is_file():
        say(f"report: no stills, the renderer {RENDERER.name} is not here (a source checkout)")
        return {}
    deadline = time.monotonic() + limit_s
    made: dict[str, bytes] = {}
    for name, time_s in windows:
        left = deadline - time.monotonic()
        if left < 5:
            say("report: the stills' time limit is up; the rest are plain charts")
            break
        with tempfile.TemporaryDirectory(prefix="gpsg-still-") as folder:
            png = Path(folder) / "still.png"
            command = [sys.executable, str(RENDERER), str(worst_dir / name), str(png),
                       "--size", f"{SIZE[0]}x{SIZE[1]}", "--time-s", f"{time_s:g}",
                       "--timeout", f"{left:.0f}"]  # fmt: skip
            try:
                done = subprocess.run(command, capture_output=True, text=True, timeout=left + 10)
            except subprocess.TimeoutExpired:
                say(f"report: no still of {name}: the viewer took too long")
                break
            if done.returncode != 0 or not png.is_file():
                reason = (done.stderr.strip().splitlines() or ["no reason given"])[-1]
                say(f"report: no still of {name}: {reason}")
                continue
            made[name] = _crop(png)
        with atomic_output(still_path(worst_dir, name)) as temporary:
            temporary.write_bytes(made[name])
    return made
