"""replay(log, config) -> Replay: the whole method, pure, with a result that pickles.

Keeping the recording out of here lets a batch runner map `replay` over many
logs on a process pool and record (or only score) the results afterwards.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gpsg_viz.config import ReplayConfig
from gpsg_viz.errors import ConfigError
from gpsg_viz.logs.model import Log
from gpsg_viz.method.bias import BiasEstimate, stationary_bias
from gpsg_viz.method.corrections import Trace, VelocityDifference, make_method
from gpsg_viz.method.epochs import (
    EpochInputs,
    epoch_means,
    forward_counts,
    outage_mask,
    shift_gps,
)
from gpsg_viz.method.metrics import OutageError, outage_error
from gpsg_viz.method.predict import LsTrace, Reference, ad_counter, ls_turns, plan_predictions


@dataclass(frozen=True)
class MethodResult:
    """One method's run as recorded, plus its run without prediction for comparison."""

    trace: Trace
    plan: dict[int, Reference]
    outage: OutageError | None
    outage_no_prediction: OutageError | None
    trace_no_prediction: Trace | None = None


@dataclass(frozen=True)
class Replay:
    """Everything the recording and the reports show, computed from (log, config) alone."""

    config: ReplayConfig
    inputs: EpochInputs
    forward_counts: np.ndarray  # every raw sample projected on the forward axis
    bias: BiasEstimate
    ls: LsTrace
    ad_count: np.ndarray
    methods: dict[str, MethodResult]
    warnings: tuple[str, ...] = field(default=())


def prepare_inputs(log: Log, config: ReplayConfig) -> tuple[EpochInputs, np.ndarray, BiasEstimate]:
    """Epoch means, lag-shifted GPS, outage mask, start epoch and bias (METHOD.md section 9)."""
    time_s = log.fixes.time_s
    if config.start_s > log.duration_s:
        raise ConfigError(
            f"--start {config.start_s:g} s is past the end of the log ({log.duration_s:g} s)",
            log.path,
        )
    for outage in config.outages:
        if outage.start_s > log.duration_s:
            raise ConfigError(
                f"--outage starts at {outage.start_s:g} s, after the log ends "
                f"({log.duration_s:g} s)",
                log.path,
            )
    samples = forward_counts(log, config.forward_axis)
    accel = epoch_means(samples, log.accel.epoch, len(log.fixes))
    gps = shift_gps(
        time_s, np.where(log.fixes.valid, log.fixes.speed_kmh, np.nan), config.gps_lag_s
    )
    outage = outage_mask(time_s, config.outages)
    start = int(np.searchsorted(time_s, config.start_s - 1e-9))
    if config.bias_counts is None:
        bias = stationary_bias(
            accel,
            np.where(outage, np.nan, gps),
            start,
            config.stationary_max_kmh,
            config.stationary_steady_counts,
        )
    else:
        bias = BiasEstimate(float(config.bias_counts), start, start - 1)
    inputs = EpochInputs(time_s, accel, gps, outage, start, bias.counts, log.counts_per_g)
    return inputs, samples, bias


def replay(log: Log, config: ReplayConfig) -> Replay:
    """Run every configured method over the log, with and without outage prediction."""
    inputs, samples, bias = prepare_inputs(log, config)
    warnings = [bias.warning] if bias.warning else []
    empty = int(np.sum(~np.isfinite(inputs.accel_counts[inputs.start + 1 :])))
    if empty:
        warnings.append(f"{empty} used epochs have no accelerometer sample: speed held there")

    sensor = make_method(config.all_methods[0]).run(inputs)
    sensor_for_ls = np.where(np.arange(inputs.n) >= inputs.start, sensor.speed_kmh, np.nan)
    ls = ls_turns(inputs.time_s, sensor_for_ls, inputs.start, config.predictor)
    counter = ad_counter(inputs.accel_counts, inputs.start)
    has_outage = bool(inputs.outage.any())

    results: dict[str, MethodResult] = {}
    for spec in config.all_methods:
        method = make_method(spec)
        plan: dict[int, Reference] = {}
        if has_outage and isinstance(method, VelocityDifference):
            plan = plan_predictions(
                inputs.accel_counts,
                inputs.gps_seen_kmh,
                inputs.outage,
                inputs.start,
                ls.turns,
                method.ad_fires(inputs),
                config.predictor,
            )
        bare = method.run(inputs)
        predicted = method.run(inputs, plan) if plan and config.predict else bare
        results[spec.name] = MethodResult(
            trace=predicted,
            plan=plan,
            outage=outage_error(predicted.speed_kmh, inputs.gps_kmh, inputs.outage),
            outage_no_prediction=outage_error(bare.speed_kmh, inputs.gps_kmh, inputs.outage),
            trace_no_prediction=bare if predicted is not bare else None,
        )
    return Replay(
        config=config,
        inputs=inputs,
        forward_counts=samples,
        bias=bias,
        ls=ls,
        ad_count=counter.count,
        methods=results,
        warnings=tuple(warnings),
    )
