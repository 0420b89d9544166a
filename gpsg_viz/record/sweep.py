"""An outage sweep on the GPS-withheld plot: each window a bar at the height of its number.

A sweep replays every window alone, so the recording's own replay has GPS withheld
in one of them at most (`--sweep-window N`) and `/outage` is 0 elsewhere. Each
window is drawn under `/outage/sweep/<window>` (numbered from 1, as `--sweep-window`
takes them and `sweep.windows_s` lists them) as a bar over the epochs it withholds,
at the height of its number: the plot's y axis reads the window's number, and
windows that overlap (30 s every 10 s) stay apart. The recorded one is drawn in the
outage's colour, wider, over `/outage`'s 1 where it withheld GPS. Hovering a bar names
the window and its times; its number, times and whether it was recorded are also the
entity's static values.
"""

from __future__ import annotations

import numpy as np
import rerun as rr

from gpsg_viz.calibration.samples import outage_mask
from gpsg_viz.config import Outage
from gpsg_viz.record import paths, styles
from gpsg_viz.record.writer import Writer


def _seconds(value: float) -> str:
    return f"{round(value, 2):g}"


def window_label(number: int, start_s: float, end_s: float, recorded: bool = False) -> str:
    """`window 3: 47-57 s`, and `(recorded)` for the replay's own outage."""
    label = f"window {number}: {_seconds(start_s)}-{_seconds(end_s)} s"
    return label + " (recorded)" if recorded else label


def record_sweep(
    w: Writer, windows: tuple[tuple[float, float], ...], recorded: int | None = None
) -> None:
    """Every window of the sweep on its epochs; `recorded` is the window (from 1) the
    replay withheld GPS in, if any."""
    for number, (start_s, end_s) in enumerate(windows, start=1):
        path = paths.sweep_window(number)
        chosen = number == recorded
        w.line(
            path,
            window_label(number, start_s, end_s, chosen),
            styles.OUTAGE if chosen else styles.SWEEP_WINDOW,
            4.0 if chosen else 2.0,
        )
        w.rec.log(
            path,
            rr.AnyValues(window=number, start_s=start_s, end_s=end_s, recorded=chosen),
            static=True,
        )
        inside = outage_mask(w.time_s, (Outage(start_s, end_s),))
        w.epoch_series(path, np.where(inside, float(number), np.nan))
