"""The thesis's GPS corrections: velocity difference VD(T) and acceleration difference AD.

VD(T) resets the integrated speed to GPS when |v - gps| > T km/h; AD adds the
steady-acceleration rule on top of VD (METHOD.md sections 5, 6 and 9). Inside an
outage both take the thesis's predicted points (section 7): at each, the speed
is set to the "virtual SOG" taken from a reference epoch before the outage.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from gpsg_viz.method.base import (
    RESET_MARKER,
    Event,
    EventKind,
    Marker,
    MethodSpec,
    PlanContext,
    Run,
    SpeedMethod,
    declare_kinds,
    integrate_through,
    number_name,
)
from gpsg_viz.method.inputs import EpochInputs
from gpsg_viz.method.predict import Reference, ad_counter, plan_predictions, virtual_sog

# the numbers that decided first, then the rule, then where (the log has an epoch column)
_WHERE = "epoch %d, t=%.1f s"
_VD = "|v-gps| %.2f > %g km/h"
_AD = "|da| %.2f counts, steady run complete"
_RESET = ": v %.2f -> gps %.2f km/h (%s reset; " + _WHERE + ")"
_VD_TEXT = _VD + _RESET
_AD_TEXT = _AD + _RESET
_VD_AD_TEXT = _VD + ", " + _AD + _RESET
_PREDICTION_TEXT = (
    "window distance %.2f counts, offset %+.2f km/h, virtual SOG %.2f km/h"
    " = %.2f - (%+.2f) (%s predicted point, reference epoch %d; " + _WHERE + ")"
)


def _describe_correction(e: Event) -> str:
    """One %-template per rule set: a sweep describes every event it keeps, and one `%`
    of a tuple is cheaper than an f-string (benchmarks/bench_replay.py)."""
    before, gps = e.speed_before_kmh, e.gps_kmh
    if e.rules == ("VD",):
        return _VD_TEXT % (abs(before - gps), e.threshold_kmh, before, gps, "VD", e.epoch, e.time_s)
    if e.rules == ("AD",):
        return _AD_TEXT % (e.accel_step_counts, before, gps, "AD", e.epoch, e.time_s)
    return _VD_AD_TEXT % (
        abs(before - gps),
        e.threshold_kmh,
        e.accel_step_counts,
        before,
        gps,
        "VD+AD",
        e.epoch,
        e.time_s,
    )


def _describe_prediction(e: Event) -> str:
    return _PREDICTION_TEXT % (
        e.reference_distance_counts,
        e.offset_kmh,
        e.speed_after_kmh,
        e.speed_before_kmh,
        e.offset_kmh,
        "+".join(e.rules),
        e.reference_epoch,
        e.epoch,
        e.time_s,
    )


# routine decisions are INFO; WARN is kept for what asks to be looked at
CORRECTION = EventKind("correction", "INFO", RESET_MARKER, _describe_correction)
PREDICTION = EventKind(
    "prediction", "INFO", Marker("predicted", "virtual SOG", "diamond", 8.0), _describe_prediction
)


@dataclass(frozen=True)
class VdParams:
    threshold_kmh: float = 9.0  # reset when |v - gps| exceeds this (strictly)

    def __post_init__(self) -> None:
        if not (self.threshold_kmh > 0 and math.isfinite(self.threshold_kmh)):
            raise ValueError("the threshold must be a number greater than 0 km/h")


@dataclass(frozen=True)
class AdParams(VdParams):
    steady_counts: float = 1.0  # |a[k] - a[k-1]| at most this counts as steady
    run_length: int = 3  # steady epochs in a row that fire the rule


@dataclass
class _AdState:
    count: int = 0  # the steady-acceleration counter after the last epoch

    def __deepcopy__(self, memo: dict) -> _AdState:
        """A sweep's branch copy at each window: the generic walk cost more than the window."""
        return _AdState(self.count)


class VelocityDifference(SpeedMethod):
    """VD(T): reset to GPS when |v - gps| > T km/h; a virtual SOG at predicted points."""

    kind = "vd"
    params_type = VdParams
    example = "9"
    event_kinds = declare_kinds(CORRECTION, PREDICTION)
    integrates_through = True  # (`through_outage`)

    @classmethod
    def name_of(cls, params: VdParams) -> str:
        return f"vd{number_name(params.threshold_kmh)}"

    @classmethod
    def parse(cls, argument: str | None) -> MethodSpec:
        """`vd:T`, T in km/h."""
        if argument is None:
            raise ValueError("vd needs a threshold in km/h, e.g. vd:9")
        return cls.spec(VdParams(_threshold(argument)))

    def summary(self) -> str:
        return f"VD, T={self.params.threshold_kmh:g} km/h"

    def margin_threshold_kmh(self) -> float | None:
        return self.params.threshold_kmh

    def ad_fires(self, inputs: EpochInputs) -> Any:
        """Epochs where the AD rule fires (None: this method has no AD rule)."""
        return None

    def plan(self, context: PlanContext) -> dict[int, Reference]:
        inputs = context.inputs
        if context.window is None and not inputs.outage.any():
            return {}
        # (keys by the method's name, unique in a run: a spec's hash walks its parameters)
        rule = ("ad_fires", self.name)
        fires = context.remember(rule, lambda: self.ad_fires(inputs))
        if fires is None:  # every VD threshold plans the same points: once per window
            key = ("vd plan", context.window)
        else:
            key = ("ad plan", self.name, context.window)
        return context.remember(
            key,
            lambda: plan_predictions(
                inputs.accel_counts,
                inputs.gps_seen_kmh,
                inputs.outage,
                inputs.start,
                context.turns(),
                fires,
                context.predictor,
                context.references(rule, fires) if context.references is not None else None,
                context.window,
            ),
        )

    def through_outage(
        self, run: Run, inputs: EpochInputs, plan: Mapping[int, Reference], first: int, last: int
    ) -> np.ndarray:
        """Without GPS neither rule can fire (both reset to it), so through an outage the
        speed is the bare integration, set to the virtual SOG at the plan's points (the
        AD counter runs on, but what it counts is seen only once GPS is back)."""
        return integrate_through(run, inputs, plan, first, last)

    def _ad_step(self, k: int, accel: list[float], state: Any) -> bool:
        return False

    def advance(
        self, run: Run, inputs: EpochInputs, plan: Mapping[int, Reference], stop: int
    ) -> None:
        """The base loop with `_decide` (and AD's counter) written out on local floats: a
        sweep runs every VD threshold through every refit's pass, and a call per epoch cost
        it more than the rule's arithmetic. A subclass with rules of its own steps the base
        way."""
        if type(self)._decide is not VelocityDifference._decide or type(self)._ad_step not in (
            VelocityDifference._ad_step,
            AccelDifference._ad_step,
        ):
            super().advance(run, inputs, plan, stop)
            return
        counting = type(self)._ad_step is AccelDifference._ad_step
        lists = inputs.lists
        gps, step, accel, time_s = (
            lists.gps_seen_kmh,
            lists.speed_step_kmh,
            lists.accel_counts,
            lists.time_s,
        )
        speed, before, events = run.speed_kmh, run.before_kmh, run.events
        threshold, isfinite = self.params.threshold_kmh, math.isfinite
        count = run.state.count if counting else 0
        steady, run_length = (
            (self.params.steady_counts, self.params.run_length) if counting else (0, 0)
        )
        v = speed[run.epoch]
        for k in range(run.epoch + 1, stop):
            b = before[k] = v + step[k]
            fired = False
            if counting:  # `_ad_step`
                change = accel[k] - accel[k - 1]
                count = count + 1 if isfinite(change) and abs(change) <= steady else 0
                if count == run_length:
                    count, fired = 0, True
            g = gps[k]
            if isfinite(g):
                vd = abs(b - g) > threshold
                if vd or fired:
                    v = g
                    events.append(_correction(k, time_s[k], vd, fired, b, g, threshold, accel))
                else:
                    v = b
            elif plan and k in plan:
                event = _prediction(k, time_s[k], plan[k], before, gps)
                v = event.speed_after_kmh
                events.append(event)
            else:
                v = b
            speed[k] = v
        if counting:
            run.state.count = count
        run.epoch = max(run.epoch, stop - 1)

    def _decide(
        self,
        k: int,
        before: list[float],
        gps: list[float],
        inputs: EpochInputs,
        plan: Mapping[int, Reference],
        state: Any,
    ) -> Event | None:
        lists = inputs.lists
        ad = self._ad_step(k, lists.accel_counts, state)
        gps_k = gps[k]
        if math.isfinite(gps_k):
            threshold = self.params.threshold_kmh
            vd = abs(before[k] - gps_k) > threshold
            if not (vd or ad):
                return None
            return _correction(
                k, lists.time_s[k], vd, ad, before[k], gps_k, threshold, lists.accel_counts
            )
        reference = plan.get(k)
        if reference is None:
            return None
        return _prediction(k, lists.time_s[k], reference, before, gps)


def _correction(
    k: int,
    time_s: float,
    vd: bool,
    ad: bool,
    before_kmh: float,
    gps_kmh: float,
    threshold_kmh: float,
    accel: list[float],
) -> Event:
    """The reset to GPS at epoch k, by the rules that fired (Event's fields in their order,
    by position: keywords cost a pass's thousands of resets more)."""
    return Event(
        k,
        time_s,
        "correction",
        ("VD", "AD") if vd and ad else ("VD",) if vd else ("AD",),
        before_kmh,
        gps_kmh,
        gps_kmh,  # gps_kmh
        threshold_kmh,  # threshold_kmh
        abs(accel[k] - accel[k - 1]),  # accel_step_counts
    )


def _prediction(
    k: int, time_s: float, reference: Reference, before: list[float], gps: list[float]
) -> Event:
    """The virtual SOG at the predicted point k, from its reference epoch."""
    r = reference.reference
    return Event(
        k,
        time_s,
        "prediction",
        tuple(o.upper() for o in reference.origins),
        before[k],
        virtual_sog(before[k], before[r], gps[r]),
        reference_epoch=r,
        reference_distance_counts=reference.distance_counts,
        offset_kmh=before[r] - gps[r],
    )


class AccelDifference(VelocityDifference):
    """AD: VD(T) plus a reset after `run_length` epochs of steady acceleration.

    The counter works on accelerations alone, so it runs through outages too:
    that is how the thesis finds its AD predicted points.
    """

    kind = "ad"
    params_type = AdParams
    event_kinds = VelocityDifference.event_kinds

    @classmethod
    def name_of(cls, params: AdParams) -> str:
        return "ad" if params.threshold_kmh == 9.0 else f"ad{number_name(params.threshold_kmh)}"

    @classmethod
    def parse(cls, argument: str | None) -> MethodSpec:
        """`ad` (on VD 9) or `ad:T`."""
        return cls.spec(AdParams() if argument is None else AdParams(_threshold(argument)))

    def summary(self) -> str:
        return f"AD on VD, T={self.params.threshold_kmh:g} km/h"

    def ad_fires(self, inputs: EpochInputs) -> Any:
        p = self.params
        return ad_counter(inputs.accel_counts, inputs.start, p.steady_counts, p.run_length).fires

    def _initial_state(self, inputs: EpochInputs) -> _AdState:
        return _AdState()

    def _ad_step(self, k: int, accel: list[float], state: _AdState) -> bool:
        """The counter of predict.ad_counter, one epoch at a time (so a run can resume)."""
        step = accel[k] - accel[k - 1]
        p = self.params
        state.count = state.count + 1 if math.isfinite(step) and abs(step) <= p.steady_counts else 0
        if state.count == p.run_length:
            state.count = 0
            return True
        return False


def _threshold(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ValueError("the threshold must be a number in km/h, e.g. vd:9") from None
    if not value > 0:
        raise ValueError("the threshold must be greater than 0 km/h")
    return value


def vd_margin_kmh(speed_kmh: np.ndarray, inputs: EpochInputs) -> np.ndarray:
    """|v - gps| at each epoch with GPS, v before any reset there: what the VD rule compares
    with its threshold (NaN where there is no GPS, and at and before the start)."""
    before = np.full(inputs.n, np.nan)
    before[1:] = speed_kmh[:-1] + inputs.speed_step_kmh[1:]
    margin = np.abs(before - inputs.gps_seen_kmh)
    margin[: inputs.start + 1] = np.nan
    return margin
