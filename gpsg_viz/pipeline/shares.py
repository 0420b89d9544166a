"""How a sweep's refits are shared between processes: their estimated costs and the cut.

A refit's cost is its pass (from the log's start to its last window) and its windows'
branches; a share is a run of refits in time order (each process keeps its index of
reference epochs growing), and the cut is the one whose largest share is least. A day's
last refit is a fifth of its sweep, so a share may end inside one: each refit's windows
come in pieces, and a share that takes some of them passes the refit to its last one.
Pure arithmetic on the windows' epochs; sweep.SweepSplit forks the shares (forked.py).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import numpy as np

from gpsg_viz.logs.model import Log

# A window (its branches, plans and scores, every method) costs about what this many
# epochs of a refit's pass do, and a replay's epoch this many: fitted to the refits of a
# day's sweeps (six methods; 30 s outages every 10 s: 7.7 us a pass epoch, 0.40 ms a
# window; every 60 s: 5.1 us, 0.91 ms; the replay 7.5 us an epoch), for cutting the refits
# where the processes' shares balance (a refit's pass, from the log's start, is most of it)
WINDOW_COST_EPOCHS = 100.0
REPLAY_COST_EPOCHS = 1.2
# the least share a forked child is given (about 0.3 s of work): a fork, the pages either
# process writes then copied, and the result sent back cost some hundredths of a second
# (an hour's 50 Hz sweep of 0.5 s on two processes was 0.1 s sooner at best)
MIN_SHARE_EPOCHS = 50_000.0


def replay_cost(log: Log) -> float:
    """A replay's estimated cost in the units of `slice_costs`: epochs of a refit's pass."""
    return REPLAY_COST_EPOCHS * log.fixes.time_s.size


def split_slices(costs: np.ndarray, processes: int, ahead: float = 0.0) -> list[tuple[int, int]]:
    """Contiguous (lo, hi) slices of n items in order, the first for this process (which also
    has `ahead` to do: it may take none), the others one a child each: the cut whose largest
    share, `ahead` included, is least (fewer slices where more would not lessen it).
    `costs[lo, hi]`: a slice's cost ((n + 1) x (n + 1)); items are few (a day's sweep: 36
    refits in a few pieces each), so every cut is tried."""
    n = costs.shape[0] - 1
    if n <= 0:
        return []
    parts = max(1, min(processes, n + 1))
    # largest[j][i]: the least largest share of items :i cut into j + 1 slices (the first
    # this process's); cut[j][i] where the last of them begins
    largest = np.full((parts, n + 1), math.inf)
    cut = np.zeros((parts, n + 1), dtype=np.int64)
    largest[0] = ahead + costs[0]
    for j in range(1, parts):
        for i in range(1, n + 1):
            shares = np.maximum(largest[j - 1][:i], costs[:i, i])  # the last slice never empty
            best = int(np.argmin(shares))
            largest[j][i], cut[j][i] = shares[best], best
    used = int(np.argmin(largest[:, n]))  # the fewest slices at the least largest share
    bounds = [n]
    for j in range(used, 0, -1):
        bounds.append(int(cut[j][bounds[-1]]))
    bounds.append(0)
    return list(itertools.pairwise(reversed(bounds)))


def additive_costs(costs: Sequence[float]) -> np.ndarray:
    """`split_slices`' costs of items whose slice costs their sum."""
    prefix = np.concatenate(([0.0], np.cumsum(costs, dtype=np.float64)))
    return np.maximum(prefix[None, :] - prefix[:, None], 0.0)


PIECES = 4  # a refit's windows are cut in at most this many pieces for the split
_Piece = tuple[int, list[tuple[int, int, int]]]  # a refit's index and some of its windows


def in_pieces(ordered: list[_Piece], count: int) -> list[_Piece]:
    """Each refit's windows (in time order) in `count` pieces at most, of like numbers."""
    out = []
    for index, group in ordered:
        step = -(-len(group) // min(count, len(group)))  # ceil
        out += [(index, group[at : at + step]) for at in range(0, len(group), step)]
    return out


def slice_costs(pieces: list[_Piece]) -> np.ndarray:
    """`split_slices`' costs of slices of pieces, in epochs of a refit's pass: the windows'
    (WINDOW_COST_EPOCHS each), and a pass per refit touched, from the log's start to the end
    of the last piece it takes (a refit a slice goes past is passed to its last window)."""
    n = len(pieces)
    if n == 0:
        return np.zeros((1, 1))
    index = np.array([i for i, _ in pieces], dtype=np.int64)
    windows = np.array([len(group) for _, group in pieces], dtype=np.float64)
    until = np.array([max(last for _, _, last in group) + 1 for _, group in pieces], np.float64)
    ordinal = np.concatenate(([0], np.cumsum(index[1:] != index[:-1])))  # each piece's refit
    full = np.zeros(int(ordinal[-1]) + 1)
    full[ordinal] = until  # (the last piece of a refit is written last: its whole pass)
    passes = np.concatenate(([0.0], np.cumsum(full)))  # refits before one: their passes
    window_prefix = np.concatenate(([0.0], np.cumsum(windows)))
    lo, hi = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
    last = np.clip(hi - 1, 0, n - 1)
    first = np.clip(lo, 0, n - 1)
    cost = WINDOW_COST_EPOCHS * (window_prefix[hi] - window_prefix[lo])
    cost = cost + passes[ordinal[last]] - passes[ordinal[first]] + until[last]
    return np.where(hi > lo, cost, 0.0)


def merged(pieces: list[_Piece]) -> list[_Piece]:
    """Consecutive pieces of one refit as one."""
    out: list[_Piece] = []
    for index, group in pieces:
        if out and out[-1][0] == index:
            out[-1] = (index, out[-1][1] + group)
        else:
            out.append((index, list(group)))
    return out
