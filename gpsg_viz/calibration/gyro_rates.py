"""The gyroscope's running integral: its mean rate over any interval, from one pass.

The grade (grade/gyro.py) wants each epoch's mean pitch rate, and the rotation fit
(orientation.py, yaw_lateral_ms2) the yaw rate over the fix intervals shifted back by the
GPS lag, which each refit estimates anew. A mean over (t0, t1] is the integral's change
over the interval's length, so one cumulative sum serves every interval and lag; the
integral is kept at `max_hz` points a second at most (a day's 100 Hz gyroscope would
keep 200 MB otherwise), exact at those points and linear between, which over a one
second interval errs by the rate's change within 1 / max_hz s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gpsg_viz.logs.model import Gyroscope


@dataclass(frozen=True)
class RateIntegral:
    """The integral of the rates (rad) at `time_s`, trapezoidal between readings."""

    time_s: np.ndarray  # (m,) strictly increasing
    angle_rad: np.ndarray  # (m, 3) the integral from the first reading, per sensor axis

    @classmethod
    def of(cls, gyro: Gyroscope, max_hz: float | None = None) -> RateIntegral:
        """The whole gyroscope's integral, every reading's (max_hz None) or thinned."""
        t = np.asarray(gyro.time_s, dtype=np.float64)
        rates = np.asarray(gyro.rate_rad_s, dtype=np.float64)
        angle = np.zeros((t.size, 3))
        if t.size > 1:
            np.cumsum(np.diff(t)[:, None] * (rates[1:] + rates[:-1]) / 2.0, axis=0, out=angle[1:])
        if max_hz is not None and t.size > 2:
            span_s = float(t[-1] - t[0])
            step = int(t.size / max(span_s * max_hz, 1.0)) if span_s > 0 else 1
            if step > 1:
                keep = np.r_[np.arange(0, t.size - 1, step), t.size - 1]
                t, angle = t[keep], angle[keep]
        return cls(t, angle)

    def mean_rates(self, epoch_time_s: np.ndarray) -> np.ndarray:
        """The mean rate (n, 3) over each interval (t_(k-1), t_k] of `epoch_time_s` (the
        first: NaN), NaN where the gyroscope does not cover it."""
        epochs = np.asarray(epoch_time_s, dtype=np.float64)
        out = np.full((epochs.size, 3), np.nan)
        if self.time_s.size < 2 or epochs.size < 2:
            return out
        at = np.stack(
            [
                np.interp(epochs, self.time_s, self.angle_rad[:, i], left=np.nan, right=np.nan)
                for i in range(3)
            ],
            axis=-1,
        )
        dt = np.diff(epochs)[:, None]
        with np.errstate(invalid="ignore", divide="ignore"):
            out[1:] = np.where(dt > 0, np.diff(at, axis=0) / dt, np.nan)
        return out
