"""replay(log, config) -> Replay: the whole method, pure, with a result that pickles.

Keeping the recording out of here lets a batch runner map `replay` over many
logs on a process pool and record (or only score) the results afterwards.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gpsg_viz.calibration.bias import BiasEstimate
from gpsg_viz.calibration.grade.altitude import GradeEstimate
from gpsg_viz.calibration.lag import LagEstimate
from gpsg_viz.calibration.orientation import ForwardAxis
from gpsg_viz.calibration.samples import shift_gps
from gpsg_viz.calibration.standstill import Standstill
from gpsg_viz.config import ReplayConfig
from gpsg_viz.logs.model import Log
from gpsg_viz.method.base import PlanContext, Trace
from gpsg_viz.method.inputs import EpochInputs
from gpsg_viz.method.predict import LsTrace, Reference, ad_counter, ls_turns
from gpsg_viz.method.registry import SENSOR, make_method
from gpsg_viz.pipeline.prepare import LogPass, prepare_inputs
from gpsg_viz.scoring.against_reference import (
    AlignedReference,
    ReferenceScore,
    score_against_reference,
)
from gpsg_viz.scoring.metrics import OutageError, outage_error
from gpsg_viz.scoring.outages import OutageScore, score_outages
from gpsg_viz.scoring.position import DeadReckoning, dead_reckon, track_course_deg


@dataclass(frozen=True)
class MethodResult:
    """One method's run as recorded, plus its run without prediction for comparison."""

    trace: Trace
    plan: dict[int, Reference]
    outage: OutageError | None
    outage_no_prediction: OutageError | None
    trace_no_prediction: Trace | None = None
    position: DeadReckoning | None = None  # dead-reckoned through outages (None: no outage)
    scores: tuple[OutageScore, ...] = ()  # one per outage, with prediction
    scores_no_prediction: tuple[OutageScore, ...] = ()
    reference: ReferenceScore | None = None  # against the reference speed, where one is given
    reference_scores: tuple[OutageScore, ...] = ()  # each outage against the reference


@dataclass(frozen=True)
class Replay:
    """Everything the recording and the reports show, computed from (log, config) alone."""

    config: ReplayConfig
    inputs: EpochInputs
    bias: BiasEstimate
    gps_lag_s: float  # the lag applied (estimated when the config says auto)
    lag: LagEstimate | None  # the estimate, when one was asked for
    forward_vector: np.ndarray  # the forward axis used, unit vector in the sensor frame
    forward: ForwardAxis | None  # the estimate, for `--forward auto`
    grade: GradeEstimate | None  # the road grade compensated (None: no altitude or --no-grade)
    ls: LsTrace
    ad_count: np.ndarray
    methods: dict[str, MethodResult]
    warnings: tuple[str, ...] = field(default=())
    standstill: Standstill | None = None  # which epochs stand, from the vibration
    grade_mode: str = "off"  # the grade source used: "baro", "gyro", "gps" or "off"
    reference: AlignedReference | None = None  # the reference speed on the log's epochs
    gps_reference: ReferenceScore | None = None  # GPS itself, as reported, against it
    calibrated_at_s: float | None = None  # when the calibration was refitted (None: prior)
    rotation: ForwardAxis | None = None  # the filter's forward axis (rotation fit), for `auto`
    # what the calibrations the methods declare gave them (calibration/products.py)
    products: Mapping[str, Any] = field(default_factory=dict)

    def inputs_of(self, name: str) -> EpochInputs:
        """The inputs the method of that name stepped over (its own products with them)."""
        spec = next(spec for spec in self.config.all_methods if spec.name == name)
        return make_method(spec).own_inputs(self.inputs, self.products)


@dataclass(frozen=True)
class FixTrack:
    """GPS position and course per epoch after the same lag shift as the speed.

    GPS reports position as late as speed; dead reckoning starts from, and is
    scored against, where the car was at t_k, not where the receiver said so later.
    """

    lat_deg: np.ndarray
    lon_deg: np.ndarray
    course_deg: np.ndarray

    @classmethod
    def shifted(cls, log: Log, lag_s: float, stop: int | None = None) -> FixTrack:
        """The track shifted by the lag (with `stop`, the epochs before it only)."""
        fixes, t = log.fixes, log.fixes.time_s
        course = fixes.course_deg
        if not np.isfinite(course).any():  # e.g. phone exports: derive it from the track
            course = np.where(fixes.valid, track_course_deg(fixes.lat_deg, fixes.lon_deg), np.nan)
        heading = np.radians(course)  # shift the unit vector: 359 and 1 average to 0
        track = np.stack((fixes.lat_deg, fixes.lon_deg, np.sin(heading), np.cos(heading)), 1)
        lat, lon, east, north = shift_gps(t, track, lag_s, stop).T
        course = np.degrees(np.arctan2(east, north)) % 360.0
        return cls(np.ascontiguousarray(lat), np.ascontiguousarray(lon), course)


def _score(
    track: FixTrack,
    inputs: EpochInputs,
    trace: Trace,
    bare: Trace,
    plan: dict[int, Reference],
    reference: AlignedReference | None = None,
    windows_s: tuple[tuple[float, float | None], ...] = (),
) -> MethodResult:
    """Speed errors against the withheld GPS, and position by dead reckoning through outages;
    against the reference speed too, where one is given (over the whole drive and per outage).
    `windows_s`: the outages' (start, end), which say how long each lasts."""
    against = {}
    if reference is not None:
        against = {
            "reference": score_against_reference(
                inputs.time_s, trace.speed_kmh, reference.speed_kmh, inputs.outage
            ),
            "reference_scores": tuple(
                score_outages(
                    inputs.time_s,
                    trace.speed_kmh,
                    reference.speed_kmh,
                    inputs.outage,
                    windows_s=windows_s,
                )
            ),
        }
    if not inputs.outage.any():
        return MethodResult(trace, plan, None, None, **against)

    def position(speed_kmh: np.ndarray) -> DeadReckoning:
        return dead_reckon(
            inputs.time_s, speed_kmh, track.course_deg, track.lat_deg, track.lon_deg, inputs.outage
        )

    def scores(speed_kmh: np.ndarray, drift: DeadReckoning) -> tuple[OutageScore, ...]:
        return tuple(
            score_outages(
                inputs.time_s,
                speed_kmh,
                inputs.gps_kmh,
                inputs.outage,
                drift.error_m,
                windows_s=windows_s,
            )
        )

    dead = position(trace.speed_kmh)
    dead_bare = dead if bare is trace else position(bare.speed_kmh)
    return MethodResult(
        trace=trace,
        plan=plan,
        outage=outage_error(trace.speed_kmh, inputs.gps_kmh, inputs.outage),
        outage_no_prediction=outage_error(bare.speed_kmh, inputs.gps_kmh, inputs.outage),
        trace_no_prediction=bare if trace is not bare else None,
        position=dead,
        scores=scores(trace.speed_kmh, dead),
        scores_no_prediction=scores(bare.speed_kmh, dead_bare),
        **against,
    )


def replay(
    log: Log,
    config: ReplayConfig,
    reference: AlignedReference | None = None,
    passed: LogPass | None = None,
) -> Replay:
    """Run every configured method over the log, with and without outage prediction.

    `reference` (align_reference's, done once per log: a sweep replays many times)
    scores every method, and GPS itself, against a speed the GPS did not measure;
    `passed`, the log's one pass over its samples, when the caller has it already."""
    prepared = prepare_inputs(log, config, passed)
    inputs, bias = prepared.inputs, prepared.bias
    warnings = [bias.warning] if bias.warning else []
    if prepared.forward is not None and not prepared.forward.reliable:
        warnings.append(
            f"forward axis cannot be estimated ({prepared.forward.reason}): "
            f"the log's {log.forward_axis} used"
        )
    if prepared.lag is not None and not prepared.lag.reliable:
        warnings.append(f"GPS lag cannot be estimated ({prepared.lag.reason}): 0 s used")
    empty = int(np.sum(~np.isfinite(inputs.accel_counts[inputs.start + 1 :])))
    if empty:
        warnings.append(f"{empty} used epochs have no accelerometer sample: speed held there")

    sensor = make_method(SENSOR).run(inputs)  # the uncorrected integration: LS and baseline
    sensor_for_ls = np.where(np.arange(inputs.n) >= inputs.start, sensor.speed_kmh, np.nan)
    ls = ls_turns(inputs.time_s, sensor_for_ls, inputs.start, config.predictor)
    counter = ad_counter(inputs.accel_counts, inputs.start)
    has_outage = bool(inputs.outage.any())

    track = FixTrack.shifted(log, prepared.gps_lag_s)
    context = PlanContext(inputs, ls.turns, config.predictor)
    windows_s = tuple((outage.start_s, outage.end_s) for outage in config.outages)
    results: dict[str, MethodResult] = {}
    for spec in config.all_methods:
        method = make_method(spec)
        plan = method.plan(context) if has_outage else {}
        own = prepared.inputs_for(method)
        bare = sensor if spec == SENSOR else method.run(own)
        predicted = method.run(own, plan) if plan and config.predict else bare
        results[spec.name] = _score(track, inputs, predicted, bare, plan, reference, windows_s)
    return Replay(
        config=config,
        inputs=inputs,
        bias=bias,
        gps_lag_s=prepared.gps_lag_s,
        lag=prepared.lag,
        forward_vector=prepared.forward_vector,
        forward=prepared.forward,
        grade=prepared.grade,
        ls=ls,
        ad_count=counter.count,
        methods=results,
        warnings=tuple(warnings),
        standstill=prepared.standstill,
        grade_mode=prepared.grade_mode,
        reference=reference,
        gps_reference=None if reference is None else gps_against(log, inputs, reference),
        calibrated_at_s=prepared.calibrated_at_s,
        rotation=prepared.rotation,
        products=prepared.products,
    )


def gps_against(log: Log, inputs: EpochInputs, reference: AlignedReference) -> ReferenceScore:
    """GPS itself, as the receiver reported it, against the reference speed."""
    reported = np.where(log.fixes.valid, log.fixes.speed_kmh, np.nan)
    return score_against_reference(inputs.time_s, reported, reference.speed_kmh, inputs.outage)
