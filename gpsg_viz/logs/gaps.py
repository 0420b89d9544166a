"""GPS gaps: consecutive fixes far more than the log's fix interval apart, filled.

A real outage (a tunnel, a receiver reset) leaves no fix for seconds. Filling
it with invalid fixes at the log's own rate keeps the epochs regular, so the
method steps through the outage and predicts there as it does inside an
`--outage` window, and every format's outages look alike.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from gpsg_viz.logs.model import Fixes

GAP_FACTOR = 1.5  # a fix interval above this x the median is a GPS gap
MAX_GAP_FIXES = 1_000_000  # invalid fixes inserted at most (guards against absurd times)
# ... and at most this many per fix of the log, or MIN_GAP_BUDGET if more: one corrupt
# date must not turn a 15 s log into 250k epochs (minutes of replay, a 60 MB recording)
GAP_BUDGET_PER_FIX = 10
MIN_GAP_BUDGET = 3600  # an hour of 1 Hz fixes


@dataclass(frozen=True)
class GapReport:
    """The GPS gaps found and filled."""

    n_gaps: int
    gap_s: float  # total time between the fixes around the gaps
    inserted: int  # invalid fixes inserted
    unfilled: int  # gaps too long to fill (beyond the budget of fill_gaps)
    median_interval_s: float

    def describe(self) -> str:
        if not self.n_gaps:
            return "none"
        text = f"{self.n_gaps} gap{'s' if self.n_gaps != 1 else ''}, {self.gap_s:.4g} s"
        text += f", {self.inserted} invalid fixes inserted"
        if self.unfilled:
            text += f", {self.unfilled} too long to fill"
        return text


def fill_gaps(fixes: Fixes, factor: float = GAP_FACTOR) -> tuple[Fixes, GapReport]:
    """Insert invalid fixes into gaps longer than `factor` x the median fix interval.

    A gap of length d with median interval m gets round(d / m) - 1 fixes spaced
    evenly (d / round(d / m) apart, within 25 % of m), so the epochs around the
    outage stay at the log's own rate. Inserted fixes have valid False, NaN
    speed/course/position and line 0 (no line of the input). At most
    max(MIN_GAP_BUDGET, GAP_BUDGET_PER_FIX x fixes) are inserted in all (never more
    than MAX_GAP_FIXES); a gap beyond what is left, in time order, stays unfilled.
    """
    filled, report, _ = fill_gaps_placed(fixes, factor)
    return filled, report


def fill_gaps_placed(
    fixes: Fixes, factor: float = GAP_FACTOR
) -> tuple[Fixes, GapReport, np.ndarray | None]:
    """`fill_gaps`, and where each fix of `fixes` is among the filled ones (None: unmoved).

    The places let a reader whose samples know only the fix they precede (the
    native format) move them to the right epoch (`assemble.EpochMap`).
    """
    t = fixes.time_s
    if t.size < 3:
        report = GapReport(0, 0.0, 0, 0, float(np.diff(t)[0]) if t.size == 2 else math.nan)
        return fixes, report, None
    with np.errstate(over="ignore", invalid="ignore"):
        interval = np.diff(t)
    median = float(np.median(interval))
    if not (math.isfinite(median) and median > 0):  # no rate to fill at (times too coarse)
        return fixes, GapReport(0, 0.0, 0, 0, median), None
    gaps = np.flatnonzero(interval > factor * median)
    if not gaps.size:
        return fixes, GapReport(0, 0.0, 0, 0, median), None
    counts = np.zeros(t.size, dtype=np.int64)  # invalid fixes inserted after fix i
    budget = min(MAX_GAP_FIXES, max(MIN_GAP_BUDGET, GAP_BUDGET_PER_FIX * t.size))
    unfilled = 0
    for i in gaps.tolist():
        ratio = interval[i] / median
        if not ratio <= budget + 1:  # also an infinite gap: a time that overflowed
            unfilled += 1
            continue
        n = max(1, round(ratio)) - 1
        if n > budget:
            unfilled += 1
            continue
        counts[i] = n
        budget -= n
    inserted = int(counts.sum())
    position = np.arange(t.size) + np.concatenate(([0], np.cumsum(counts)[:-1]))
    total = t.size + inserted
    new_t = np.empty(total)
    new_t[position] = t
    for i in np.flatnonzero(counts).tolist():
        n = int(counts[i])
        step = interval[i] / (n + 1)
        new_t[position[i] + 1 : position[i] + 1 + n] = t[i] + step * np.arange(1, n + 1)

    columns: dict[str, np.ndarray | None] = {"time_s": new_t}
    for column in dataclasses.fields(Fixes):  # every per-fix array, whatever Fixes holds
        values = getattr(fixes, column.name)
        if column.name == "time_s" or values is None:
            columns.setdefault(column.name, values)
            continue
        kind = values.dtype.kind
        fill = False if kind == "b" else 0 if kind in "iu" else math.nan  # line 0: no input line
        out_values = np.full(total, fill, dtype=values.dtype)
        out_values[position] = values
        columns[column.name] = out_values
    out = Fixes(**columns)
    report = GapReport(
        n_gaps=int(gaps.size),
        gap_s=float(interval[gaps].sum()),
        inserted=inserted,
        unfilled=unfilled,
        median_interval_s=median,
    )
    return out, report, position
