"""DIR/report.html from what a fleet run left in DIR: read, (optionally) render stills, write."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from gpsg_viz.atomic import atomic_output

from .data import load_report_data
from .page import build_page
from .stills import kept_stills, make_stills, still_path

REPORT = "report.html"


def write_report(
    out_dir: Path,
    *,
    stills: bool = False,
    stills_limit_s: float = 120.0,
    say: Callable[[str], None] | None = None,
) -> Path:
    """Write DIR/report.html atomically and return its path; GpsgError when DIR is not a
    fleet output. Stills made earlier are reused; `stills` makes the missing ones."""
    out_dir = Path(out_dir)
    data = load_report_data(out_dir)
    worst_dir = out_dir / "worst"
    recorded = [w for w in data.worst if w.recorded]
    for stale in worst_dir.glob("*.rrd.jpg"):  # the recording it showed is gone
        if not (worst_dir / stale.name[: -len(".jpg")]).is_file():
            stale.unlink(missing_ok=True)
    found = kept_stills(worst_dir, [w.file for w in recorded])
    if stills:
        lengths = {c.key: c.length_s or 0.0 for c in data.configurations}
        todo = [
            (w.file, w.start_s + lengths.get(w.configuration, 0.0))
            for w in recorded
            if w.file not in found and not still_path(worst_dir, w.file).is_dir()
        ]
        found |= make_stills(worst_dir, todo, stills_limit_s, say)
    target = out_dir / REPORT
    with atomic_output(target) as temporary:
        temporary.write_text(build_page(data, found), encoding="utf-8")
    return target
