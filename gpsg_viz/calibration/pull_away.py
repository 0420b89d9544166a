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

Sensor only, so the same whether GPS is seen or not; causal, each epoch from the readings
up to it. A reverse out of a parking space reads as forward too: its speed, not its sign,
is what GPS would say. The grade's change since the stop is not taken out (it is not known
here): the filter's variance says so.
"""

from __future__ import annotations

import numpy as np

from gpsg_viz.units import GRAVITY_MS2

AXIS_SPEED_MS = 3.0  # the integrated vector's length, m/s, at which its direction is the axis
MIN_STOP_EPOCHS = 1  # standing epochs whose mean gives gravity and the bias


def pull_away_counts(
    mean_counts: np.ndarray,
    standing: np.ndarray,
    time_s: np.ndarray,
    counts_per_g: float,
    axis_speed_ms: float = AXIS_SPEED_MS,
) -> np.ndarray:
    """Per epoch, the forward counts since the latest stop, less its reading (n,): 0 while
    standing, NaN before the first stop; the first epochs of each pull-away give the growth
    of the integrated vector's length, the rest the reading along its direction then."""
    counts = np.asarray(mean_counts, dtype=np.float64)
    stands = np.asarray(standing, dtype=bool)
    time_s = np.asarray(time_s, dtype=np.float64)
    out = np.full(stands.size, np.nan)
    out[stands] = 0.0
    ms2_per_count = GRAVITY_MS2 / counts_per_g
    edges = np.flatnonzero(np.diff(np.r_[0, stands.astype(np.int8), 0]))
    starts, ends = edges[::2], edges[1::2]  # standing runs [start, end)
    for run, (first, end) in enumerate(zip(starts, ends, strict=True)):
        following = starts[run + 1] if run + 1 < starts.size else stands.size
        if end - first < MIN_STOP_EPOCHS or end >= following:
            continue
        at_rest = counts[first:end]
        at_rest = at_rest[np.all(np.isfinite(at_rest), axis=1)]
        if not at_rest.size:
            continue
        rest = at_rest.mean(axis=0)
        norm = float(np.linalg.norm(rest))
        if not norm > 0:
            continue
        up = rest / norm
        moving = counts[end:following] - rest
        horizontal = np.nan_to_num(moving - np.outer(moving @ up, up))
        step_s = np.diff(time_s[end - 1 : following])
        velocity = np.cumsum(horizontal * step_s[:, None], axis=0) * ms2_per_count
        length = np.linalg.norm(velocity, axis=1)
        clear = np.flatnonzero(length >= axis_speed_ms)
        grow = np.diff(np.r_[0.0, length]) / np.where(step_s > 0, step_s, np.nan)
        segment = grow / ms2_per_count
        if clear.size:
            fixed = int(clear[0])
            forward = velocity[fixed] / length[fixed]
            segment[fixed + 1 :] = horizontal[fixed + 1 :] @ forward
        out[end:following] = segment
    return out
