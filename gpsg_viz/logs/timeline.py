"""Fix times that cannot be: one corrupt date or clock must not make a log years long.

A receiver's date that is empty, a year off or jumps (a flipped digit, the GPS
week rollover), or a CSV or phone clock that jumps, puts a fix years away from
the others: the log would span those years, and every fix in between would be
an unfillable gap. Which fix is wrong is decided by the consensus of the fixes,
not by the first one alone, so one bad time is found whether it comes first,
last or in the middle:

- the fixes are split wherever two of them, in time order, are more than
  MAX_FIX_GAP_S apart; the group with the most fixes is the log (ties: the
  earliest), and every fix of another group is skipped with its reason. A gap up
  to MAX_FIX_GAP_S (a device switched off for twenty minutes, or for an hour) is
  an honest gap: gaps.py fills it;
- where the samples are placed by file order (the native reader), the fixes must
  also come in time order: the longest run of fixes, in file order, whose times
  increase is kept (`increasing`), so one fix whose time leaps ahead costs only
  itself, not every fix after it.
"""

from __future__ import annotations

import bisect

import numpy as np

MAX_FIX_GAP_S = 12 * 3600.0  # fixes further apart in time than this are of different clocks


def far_from_main(time: np.ndarray, time_scale: float = 1.0) -> np.ndarray:
    """Per fix: how far outside the main group of fixes its time is, s (0 inside it).

    `time` is in any order, in units of `time_scale` seconds. Negative: before the
    group's first fix; positive: after its last; NaN times are infinitely far.
    """
    t = np.asarray(time, dtype=np.float64)
    offset = np.zeros(t.size)
    finite = np.flatnonzero(np.isfinite(t))
    offset[~np.isfinite(t)] = np.inf
    if finite.size < 2:
        return offset
    order = finite[np.argsort(t[finite], kind="stable")]
    sorted_t = t[order]
    with np.errstate(over="ignore", invalid="ignore"):
        steps_s = np.diff(sorted_t) * time_scale
    breaks = np.flatnonzero(~(steps_s <= MAX_FIX_GAP_S))  # inf and overflow: a break too
    if not breaks.size:
        return offset
    starts = np.concatenate(([0], breaks + 1))
    ends = np.append(breaks + 1, sorted_t.size)
    best = int(np.argmax(ends - starts))  # the first of the largest: the earliest
    first, last = sorted_t[starts[best]], sorted_t[ends[best] - 1]
    with np.errstate(over="ignore", invalid="ignore"):
        before = (sorted_t - first) * time_scale
        after = (sorted_t - last) * time_scale
    outside = np.where(sorted_t < first, before, np.where(sorted_t > last, after, 0.0))
    offset[order] = outside
    return offset


def increasing(time: np.ndarray) -> np.ndarray:
    """Which fixes, in file order, make the longest run of strictly increasing times.

    Where keeping each fix that comes after every fix before it is as long (the
    rule of before, and the common case: a repeated or late line costs itself),
    that is the answer; otherwise (a fix that leaps ahead of the fixes after
    it) the longest increasing subsequence is.
    """
    t = np.asarray(time, dtype=np.float64)
    if t.size < 2 or bool(np.all(np.diff(t) > 0)):
        return np.ones(t.size, dtype=bool)
    running_max = np.maximum.accumulate(t)
    greedy = np.ones(t.size, dtype=bool)
    greedy[1:] = t[1:] > running_max[:-1]
    if np.count_nonzero(greedy) == t.size - 1:  # none longer: they do not all increase
        return greedy
    longest = _longest_increasing(t.tolist())
    if int(np.count_nonzero(greedy)) >= int(np.count_nonzero(longest)):
        return greedy
    return longest


def _longest_increasing(values: list[float]) -> np.ndarray:
    """A longest strictly increasing subsequence of `values`, as a mask (patience sorting)."""
    tails: list[float] = []  # the smallest last value of an increasing run of each length
    tail_index: list[int] = []
    previous = [-1] * len(values)
    for i, value in enumerate(values):
        k = bisect.bisect_left(tails, value)
        if k == len(tails):
            tails.append(value)
            tail_index.append(i)
        else:
            tails[k] = value
            tail_index[k] = i
        previous[i] = tail_index[k - 1] if k else -1
    keep = np.zeros(len(values), dtype=bool)
    i = tail_index[-1] if tail_index else -1
    while i >= 0:
        keep[i] = True
        i = previous[i]
    return keep


def describe_offset(offset_s: float) -> str:
    """`12 years after them`, `3.5 days before them`: a time's distance from the log's fixes."""
    side = "after" if offset_s > 0 else "before"
    size = abs(offset_s)
    if not np.isfinite(size):
        amount = "countless years"
    elif size >= 2 * 365.25 * 86400:
        amount = f"{size / (365.25 * 86400):.3g} years"
    elif size >= 2 * 86400:
        amount = f"{size / 86400:.3g} days"
    else:
        amount = f"{size / 3600:.3g} h"
    return f"{amount} {side} them"


def far_reason(offset_s: float, at: str | None = None) -> str:
    """The Diagnostic of a fix outside the main group (`far_from_main`)."""
    where = f"{at}, " if at else ""
    limit_h = MAX_FIX_GAP_S / 3600
    return (
        f"fix time is not within {limit_h:g} h of the log's other fixes "
        f"({where}{describe_offset(offset_s)}): not used"
    )
