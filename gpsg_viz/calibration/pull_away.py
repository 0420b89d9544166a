"""The forward axis a car shows as it pulls away from a stop, from the accelerometer alone.

Where no forward axis could be fitted (the drive has not moved with GPS yet: an outage
that starts before the first metre, a garage's exit), the filter had nothing to integrate
and reported the last GPS speed, 0, while the car drove off (the device matrix's phone
classes: their first windows ended 34-58 km/h off, most of each class's error). But a
car pulling away accelerates forward, and the stop before it gives the sensor's gravity
and bias: the readings' mean while standing. From there, the reading less that mean, in
the plane square to it, integrated, is the car's velocity in the sensor's axes, and its
direction the forward axis, once it is long enough to stand clear of the noise
(`AXIS_SPEED_MS`: the epoch means' 0.05 m/s^2 of a phone, over a few seconds, turn it by
1-2 degrees). Before that the speed is the vector's length; after, the readings along it
(a turn then reads laterally and does not add speed).

A phone whose pull-away is turned more than MAX_MOUNT_TURN_DEG from the axis fitted with GPS
moved in its holder (or the fit, from a short history, is that far off): from that pull-away
to the next stop the filter follows it (`follow_moved_mount`).

Sensor only, so the same whether GPS is seen or not; causal, each epoch from the readings
up to it; every pull-away of a log at once, in arrays (a day's 1,400 stops in a few
hundredths of a second: each refit asks again). A reverse out of a parking space reads
as forward too: its speed, not its sign, is what GPS would say. The grade's change since
the stop is not taken out (it is not known here): the filter's variance says so.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gpsg_viz.units import GRAVITY_MS2

AXIS_SPEED_MS = 3.0  # the integrated vector's length, m/s, at which its direction is the axis
MIN_STOP_EPOCHS = 1  # standing epochs whose mean gives gravity and the bias
# a pull-away this far from the fitted axis says the phone moved in its holder (the
# device matrix's classes and the shared drives: 0-4.5 degrees; the slip class 12-22)
MAX_MOUNT_TURN_DEG = 10.0


@dataclass(frozen=True)
class PullAways:
    """Every pull-away of a log: pull-away p runs over epochs [first[p], stop[p]), from the
    stop before it, epochs [rest_first[p], first[p]), whose mean reading is rest[p]; its
    axis is known from epoch fixed[p] on (-1, axis NaN: the car never went fast enough).
    Per epoch: the pull-away it is in (`of_epoch`, -1: standing, or before the first stop),
    the reading less the stop's, square to it (counts; 0 outside), and the integrated
    vector's length (m/s)."""

    first: np.ndarray
    stop: np.ndarray
    rest_first: np.ndarray
    rest_counts: np.ndarray  # (p, 3)
    fixed: np.ndarray
    axis: np.ndarray  # (p, 3)
    of_epoch: np.ndarray
    horizontal_counts: np.ndarray  # (n, 3)
    length_ms: np.ndarray
    step_s: np.ndarray  # t_k - t_(k-1)


def pull_aways(
    mean_counts: np.ndarray,
    standing: np.ndarray,
    time_s: np.ndarray,
    counts_per_g: float,
    axis_speed_ms: float = AXIS_SPEED_MS,
) -> PullAways:
    """Every pull-away after a stop of the log."""
    counts = np.asarray(mean_counts, dtype=np.float64)
    stands = np.asarray(standing, dtype=bool)
    time_s = np.asarray(time_s, dtype=np.float64)
    n = stands.size
    edges = np.flatnonzero(np.diff(np.r_[0, stands.astype(np.int8), 0]))
    starts, ends = edges[::2], edges[1::2]  # standing runs [start, end)
    follow = np.r_[starts[1:], n].astype(np.int64)
    finite = np.all(np.isfinite(counts), axis=1)
    summed = np.vstack([np.zeros((1, 3)), np.cumsum(np.where(finite[:, None], counts, 0.0), 0)])
    numbered = np.r_[0, np.cumsum(finite)]
    number = numbered[ends] - numbered[starts]
    with np.errstate(invalid="ignore", divide="ignore"):
        rest = (summed[ends] - summed[starts]) / number[:, None]
        norm = np.linalg.norm(rest, axis=1)
    keep = (ends < follow) & (number >= MIN_STOP_EPOCHS) & (norm > 0) & np.isfinite(norm)
    first, stop, rest, norm = ends[keep], follow[keep], rest[keep], norm[keep]
    rest_first = starts[keep]
    up = rest / norm[:, None] if first.size else np.empty((0, 3))
    epochs = np.arange(n)
    of_epoch = np.searchsorted(first, epochs, side="right") - 1
    inside = of_epoch >= 0
    inside[inside] = epochs[inside] < stop[of_epoch[inside]]
    of_epoch = np.where(inside, of_epoch, -1)
    step_s = np.diff(time_s, prepend=time_s[:1])
    horizontal = np.zeros((n, 3))
    if inside.any():
        pull = of_epoch[inside]
        moving = counts[inside] - rest[pull]
        square = moving - np.sum(moving * up[pull], axis=1)[:, None] * up[pull]
        horizontal[inside] = np.nan_to_num(square)
    travelled = np.cumsum(horizontal * step_s[:, None], axis=0) * (GRAVITY_MS2 / counts_per_g)
    before = np.vstack([np.zeros((1, 3)), travelled])[first]  # up to each pull-away's start
    velocity = np.zeros((n, 3))
    velocity[inside] = travelled[inside] - before[of_epoch[inside]]
    length = np.linalg.norm(velocity, axis=1)
    clear = np.flatnonzero(inside & (length >= axis_speed_ms))
    fixed = np.full(first.size, -1, dtype=np.int64)
    axis = np.full((first.size, 3), np.nan)
    if clear.size:
        pulls, at = np.unique(of_epoch[clear], return_index=True)
        fixed[pulls] = clear[at]
        axis[pulls] = velocity[clear[at]] / length[clear[at], None]
    return PullAways(
        first, stop, rest_first, rest, fixed, axis, of_epoch, horizontal, length, step_s
    )


def pull_away_counts(pulls: PullAways, standing: np.ndarray, counts_per_g: float) -> np.ndarray:
    """Per epoch, the forward counts since the latest stop, less its reading (n,): 0 while
    standing, NaN before the first stop; the first epochs of each pull-away give the growth
    of the integrated vector's length, the rest the reading along its direction then."""
    out = np.full(pulls.of_epoch.size, np.nan)
    out[np.asarray(standing, dtype=bool)] = 0.0
    inside = np.flatnonzero(pulls.of_epoch >= 0)
    if not inside.size:
        return out
    pull = pulls.of_epoch[inside]
    starting = inside == pulls.first[pull]
    previous = np.where(starting, 0.0, pulls.length_ms[np.maximum(inside - 1, 0)])
    step_s = pulls.step_s[inside]
    with np.errstate(invalid="ignore", divide="ignore"):
        grow = (pulls.length_ms[inside] - previous) / np.where(step_s > 0, step_s, np.nan)
    series = grow * (counts_per_g / GRAVITY_MS2)
    fixed = pulls.fixed[pull]
    after = (fixed >= 0) & (inside > fixed)
    along = np.sum(pulls.horizontal_counts[inside] * np.nan_to_num(pulls.axis[pull]), axis=1)
    out[inside] = np.where(after, along, series)
    return out


@dataclass(frozen=True)
class MountMove:
    """A pull-away whose axis was turned from the fitted one: the phone moved."""

    time_s: float
    angle_deg: float


def follow_moved_mount(
    axis_counts: np.ndarray,
    axis: np.ndarray,
    pulls: PullAways,
    time_s: np.ndarray,
    counts_per_g: float,
    max_angle_deg: float = MAX_MOUNT_TURN_DEG,
) -> tuple[np.ndarray, tuple[MountMove, ...]]:
    """`axis_counts` (the readings along a fitted `axis`), except after a pull-away whose
    axis is turned more than `max_angle_deg` from it in the stop's horizontal plane: the
    phone moved in its holder, and the fit, learnt before, reads the car's acceleration
    at cos(angle) and its turns as forward (or a fit from a short history is that far off:
    the device matrix's winding class, 6.43 -> 2.30 km/h worst). From the epoch the
    pull-away's axis is known, the readings along it, at the level the fitted axis read at
    the stop (the bias the filter learnt there), the epoch itself making up what the fitted
    axis integrated short since the stop; until the next stop. Each is a MountMove."""
    series = np.array(axis_counts, dtype=np.float64, copy=True)
    known = np.flatnonzero(pulls.fixed >= 0)
    if not known.size:
        return series, ()
    axis = np.asarray(axis, dtype=np.float64)
    up = pulls.rest_counts[known] / np.linalg.norm(pulls.rest_counts[known], axis=1)[:, None]
    fitted = axis[None, :] - (up @ axis)[:, None] * up  # the fit in each stop's plane
    norm = np.linalg.norm(fitted, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        cos = np.sum(pulls.axis[known] * fitted, axis=1) / norm
    angle_deg = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    counts_per_ms2 = counts_per_g / GRAVITY_MS2
    moves = []
    for i in np.flatnonzero(np.nan_to_num(angle_deg, nan=0.0) > max_angle_deg):
        p = known[i]
        first, fixed, stop = int(pulls.first[p]), int(pulls.fixed[p]), int(pulls.stop[p])
        at_rest = series[int(pulls.rest_first[p]) : first]
        steps = pulls.step_s[first : fixed + 1]
        if not (np.isfinite(at_rest).any() and steps[-1] > 0):
            continue  # nothing read at the stop, or no time to make the speed up in
        level = float(np.nanmean(at_rest))
        integrated = float(np.nansum((series[first : fixed + 1] - level) * steps))
        owed = pulls.length_ms[fixed] * counts_per_ms2 - integrated
        series[fixed] += owed / steps[-1]
        series[fixed + 1 : stop] = level + pulls.horizontal_counts[fixed + 1 : stop] @ pulls.axis[p]
        moves.append(MountMove(float(time_s[fixed]), float(angle_deg[i])))
    return series, tuple(moves)
