"""The thesis's speed-correction methods, each an estimator with the same interface.

Parameters are fixed at construction; `run(inputs, plan)` is pure and returns a
`Trace`: the speed at every epoch and one `Event` per decision, carrying the
numbers that made it fire, so a recording can show why.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from gpsg_viz.config import MethodSpec
from gpsg_viz.method.epochs import EpochInputs
from gpsg_viz.method.predict import Reference, ad_counter, virtual_sog


class Event(NamedTuple):
    """One decision of a method at one epoch, with its evidence.

    A NamedTuple rather than a frozen dataclass: a day at 1 Hz makes ~100k of
    them, and a frozen dataclass takes ~2 us to build (one `object.__setattr__`
    per field), this ~0.6 us.
    """

    epoch: int
    time_s: float
    kind: str  # "correction" (GPS replaced the speed) or "prediction" (virtual SOG did)
    rules: tuple[str, ...]  # "VD", "AD", "LS"
    speed_before_kmh: float
    speed_after_kmh: float
    gps_kmh: float = math.nan
    threshold_kmh: float = math.nan
    accel_step_counts: float = math.nan  # |a[k] - a[k-1]|, for AD
    reference_epoch: int = -1
    reference_distance_counts: float = math.nan
    offset_kmh: float = math.nan  # v_mode[r] - v_gps[r]

    @property
    def difference_kmh(self) -> float:
        return self.speed_before_kmh - self.gps_kmh

    def describe(self) -> str:
        """A line for the event log, with the numbers that made the decision.

        One %-template per kind of decision: the recording describes every event
        (~100k a day), and one `%` of a tuple is ~1.5x faster than an f-string.
        """
        epoch, t, kind, rules, before, after, gps, threshold, step, ref, distance, offset = self
        if kind == "correction":
            if rules == ("VD",):
                return _VD_TEXT % (epoch, t, before, gps, abs(before - gps), threshold, gps)
            if rules == ("AD",):
                return _AD_TEXT % (epoch, t, step, gps)
            return _VD_AD_TEXT % (epoch, t, before, gps, abs(before - gps), threshold, step, gps)
        if kind == "gated":
            return _GATED_TEXT % (epoch, t, gps, before, abs(before - gps), threshold, after)
        if kind == "gate_override":
            return _OVERRIDE_TEXT % (epoch, t, gps)
        rule = "+".join(rules)  # a prediction
        return _PREDICTION_TEXT % (epoch, t, rule, ref, distance, offset, before, offset, after)


_HEAD = "epoch %d (t=%.1f s) "
_VD = "VD |v-gps| = |%.2f-%.2f| = %.2f > %g km/h"
_AD = "AD steady run complete (|da| = %.2f counts)"
_TO_GPS = " -> v := gps %.2f km/h"
_VD_TEXT = _HEAD + _VD + _TO_GPS
_AD_TEXT = _HEAD + _AD + _TO_GPS
_VD_AD_TEXT = _HEAD + _VD + "; " + _AD + _TO_GPS
_GATED_TEXT = (
    _HEAD + "KF gated: |gps-v| = |%.2f-%.2f| = %.2f > %.2f km/h -> GPS rejected, v stays %.2f km/h"
)
_OVERRIDE_TEXT = _HEAD + "KF gate override after repeated rejections" + _TO_GPS
_PREDICTION_TEXT = _HEAD + (
    "%s predicted point: reference epoch %d (window distance %.2f counts), "
    "offset v(r)-gps(r) = %+.2f km/h, virtual SOG = %.2f - (%+.2f) = %.2f km/h"
)


@dataclass(frozen=True)
class Trace:
    """A method's speed per epoch (NaN before the start) and its decisions."""

    method: str
    speed_kmh: np.ndarray
    events: tuple[Event, ...] = field(default=())
    extras: dict[str, np.ndarray] = field(default_factory=dict)  # e.g. a filter's bias estimate

    @property
    def corrections(self) -> list[int]:
        return [e.epoch for e in self.events if e.kind == "correction"]

    @property
    def predicted(self) -> list[int]:
        return [e.epoch for e in self.events if e.kind == "prediction"]


class SpeedMethod:
    """Integrates the forward acceleration; subclasses decide when to reset the speed."""

    def __init__(self, spec: MethodSpec):
        self.spec = spec

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def uses_prediction(self) -> bool:
        return False

    def run(self, inputs: EpochInputs, plan: dict[int, Reference] | None = None) -> Trace:
        """Step over the used epochs: v[k] = v[k-1] + step[k], then maybe reset.

        The loop runs on Python floats (lists), not numpy scalars: it is the one
        per-epoch loop of every method, 86 400 epochs for a day at 1 Hz, and
        indexing numpy arrays one element at a time costs several times more.
        """
        n, s = inputs.n, inputs.start
        gps = inputs.gps_seen_kmh.tolist()
        step = inputs.speed_step_kmh.tolist()
        speed = [math.nan] * n
        before = [math.nan] * n  # the integrated value before any reset at k
        speed[s] = before[s] = gps[s] if math.isfinite(gps[s]) else 0.0
        self._begin(inputs)
        plan = plan or {}
        events: list[Event] = []
        for k in range(s + 1, n):
            before[k] = speed[k - 1] + step[k]
            event = self._decide(k, before, gps, inputs, plan)
            if event is None:
                speed[k] = before[k]
            else:
                speed[k] = event.speed_after_kmh
                events.append(event)
        return Trace(self.name, np.array(speed, dtype=np.float64), tuple(events))

    def _begin(self, inputs: EpochInputs) -> None:
        """Per-run precomputation (e.g. the AD counter)."""

    def _decide(
        self,
        k: int,
        before: list[float],
        gps: list[float],
        inputs: EpochInputs,
        plan: dict[int, Reference],
    ) -> Event | None:
        """The method's decision at epoch k, from the speeds before any reset and the GPS seen."""
        return None


class SensorOnly(SpeedMethod):
    """The bias-corrected integration with no GPS correction at all (`sensor`)."""

    def run(self, inputs: EpochInputs, plan: dict[int, Reference] | None = None) -> Trace:
        """The same sums as the stepping loop, in one accumulate (sequential, so bit-identical)."""
        s = inputs.start
        gps_s = inputs.gps_seen_kmh[s]
        speed = np.full(inputs.n, np.nan)
        speed[s:] = inputs.speed_step_kmh[s:]
        speed[s] = gps_s if np.isfinite(gps_s) else 0.0
        np.add.accumulate(speed[s:], out=speed[s:])
        return Trace(self.name, speed)


class VelocityDifference(SpeedMethod):
    """VD(T): reset to GPS when |v - gps| > T km/h; AD adds the steady-acceleration rule."""

    @property
    def uses_prediction(self) -> bool:
        return True

    def _begin(self, inputs: EpochInputs) -> None:
        # Python floats for the events' numbers: indexing numpy arrays per event costs more
        self._time_s: list[float] = inputs.time_s.tolist()
        self._accel_counts: list[float] = inputs.accel_counts.tolist()
        self._ad = None
        self._ad_fires: list[bool] = []
        if self.spec.kind == "ad":
            self._ad = ad_counter(
                inputs.accel_counts,
                inputs.start,
                self.spec.ad_steady_counts,
                self.spec.ad_run_length,
            )
            self._ad_fires = self._ad.fires.tolist()

    def ad_fires(self, inputs: EpochInputs) -> np.ndarray | None:
        """Epochs where the AD rule fires, from accelerations alone (None for plain VD)."""
        self._begin(inputs)
        return None if self._ad is None else self._ad.fires

    def _decide(
        self,
        k: int,
        before: list[float],
        gps: list[float],
        inputs: EpochInputs,
        plan: dict[int, Reference],
    ) -> Event | None:
        gps_k = gps[k]
        if math.isfinite(gps_k):
            vd = abs(before[k] - gps_k) > self.spec.threshold_kmh
            ad = bool(self._ad_fires) and self._ad_fires[k]
            if not (vd or ad):
                return None
            accel = self._accel_counts
            return Event(
                k,
                self._time_s[k],
                "correction",
                ("VD", "AD") if vd and ad else ("VD",) if vd else ("AD",),
                before[k],
                gps_k,
                gps_kmh=gps_k,
                threshold_kmh=self.spec.threshold_kmh,
                accel_step_counts=abs(accel[k] - accel[k - 1]),
            )
        reference = plan.get(k)
        if reference is None:
            return None
        r = reference.reference
        offset = before[r] - gps[r]
        value = virtual_sog(before[k], before[r], gps[r])
        return Event(
            k,
            self._time_s[k],
            "prediction",
            tuple(o.upper() for o in reference.origins),
            before[k],
            value,
            reference_epoch=r,
            reference_distance_counts=reference.distance_counts,
            offset_kmh=offset,
        )


class HoldLastGps(SpeedMethod):
    """`hold`: the last GPS speed held through each outage, no accelerometer at all.

    The baseline every accelerometer method must beat to be worth its cost: on
    real roads grade leaks gravity into the forward axis, and holding can win.
    """

    def run(self, inputs: EpochInputs, plan: dict[int, Reference] | None = None) -> Trace:
        gps = inputs.gps_seen_kmh
        speed = np.full(inputs.n, np.nan)
        last = gps[inputs.start] if np.isfinite(gps[inputs.start]) else 0.0
        for k in range(inputs.start, inputs.n):
            if np.isfinite(gps[k]):
                last = gps[k]
            speed[k] = last
        return Trace(self.name, speed)


def make_method(spec: MethodSpec) -> SpeedMethod:
    """The estimator for a method spec."""
    if spec.kind == "sensor":
        return SensorOnly(spec)
    if spec.kind == "hold":
        return HoldLastGps(spec)
    if spec.kind in ("vd", "ad"):
        return VelocityDifference(spec)
    if spec.kind == "kf":
        from gpsg_viz.method.kalman import KalmanSpeed

        return KalmanSpeed(spec)
    raise ValueError(f"unknown method kind {spec.kind!r}")
