"""One log's way through the pipeline, the same for `replay`, `compare` and the fleet.

`plan_log` checks the configuration against the log and finds the sweep's windows before
any work, so that a refusal comes before a recording is opened or a reference file is read;
`run_log` aligns the reference, makes the log's one pass over its samples and runs the
replay and the sweep on it. Between the two the callers do their own part: `replay`
opens its recording (on the window it was asked to record), the CLI reads `--reference`.

Pure: nothing printed, no file read; the warnings travel in the result, for the caller to
show where it shows them. The method layer is imported inside the functions: the fleet
imports its task, and the CLI its commands, without paying for it (cf. fleet/task.py).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from gpsg_viz.errors import ConfigError

if TYPE_CHECKING:  # the method layer loads when a log is run, not when this is imported
    from gpsg_viz.config import ReplayConfig
    from gpsg_viz.logs.model import Log
    from gpsg_viz.logs.reference_file import ReferenceSpeed
    from gpsg_viz.pipeline.replay import Replay
    from gpsg_viz.pipeline.sweep import SweepResult
    from gpsg_viz.scoring.against_reference import AlignedReference

Window = tuple[float, float]  # (start_s, end_s) with GPS withheld


@dataclass(frozen=True)
class LogPlan:
    """The work on one log, checked against it: what a recording's header needs to be opened."""

    log: Log
    config: ReplayConfig
    windows: tuple[Window, ...] | None  # the sweep's windows (None: no sweep)


@dataclass(frozen=True)
class LogResult:
    """One log replayed and, with a sweep, swept."""

    replay: Replay
    sweep: SweepResult | None
    windows: tuple[Window, ...] | None  # as planned (None: no sweep)
    warnings: tuple[str, ...]  # the replay's, for the caller to show


def plan_log(log: Log, config: ReplayConfig, sweep: tuple[float, float] | None) -> LogPlan:
    """The configuration checked against `log` before any work, and the windows of `sweep`
    ((every_s, length_s), None for no sweep); a sweep no outage of which fits is refused."""
    from gpsg_viz.pipeline.prepare import check_config
    from gpsg_viz.pipeline.sweep import sweep_windows

    check_config(log, config)
    if sweep is None:
        return LogPlan(log, config, None)
    every_s, length_s = sweep
    found = sweep_windows(log, config, every_s, length_s)
    if not found:
        raise ConfigError(
            f"no {length_s:g} s outage fits in the log after --start ({log.duration_s:g} s long)",
            log.path,
        )
    return LogPlan(log, config, tuple(found))


def window_plan(plan: LogPlan, number: int) -> LogPlan | None:
    """The plan with GPS withheld in the sweep's window `number` (from 1) alone, as the
    sweep replays it (`--sweep-window`, the API's `sweep_window`); None where the log has
    fewer windows."""
    import dataclasses

    from gpsg_viz.config import Outage

    windows = plan.windows or ()
    if number > len(windows):
        return None
    config = dataclasses.replace(plan.config, outages=(Outage(*windows[number - 1]),))
    return dataclasses.replace(plan, config=config)


def run_log(
    plan: LogPlan, reference: ReferenceSpeed | None = None, processes: int = 1
) -> LogResult:
    """The replay of the planned log and, with windows, the sweep over them, from one pass
    over its samples; both scored against `reference` too where one is given (aligned here
    once: a sweep replays the log once per window). `processes`: how many the sweep's
    refits are shared between (sweep.SweepSplit), the later ones working while this one
    replays."""
    from gpsg_viz.pipeline.prepare import LogPass
    from gpsg_viz.pipeline.replay import replay
    from gpsg_viz.pipeline.shares import replay_cost
    from gpsg_viz.pipeline.sweep import SweepSplit

    log, config = plan.log, plan.config
    aligned = None if reference is None else _aligned(log, reference)
    passed = LogPass.of(log, config)  # the samples read once for both
    if plan.windows is None:
        replayed = replay(log, config, aligned, passed)
        return LogResult(replayed, None, None, tuple(replayed.warnings))
    windows = list(plan.windows)
    ahead = replay_cost(log)
    with SweepSplit(log, config, windows, aligned, passed, processes, ahead) as split:
        replayed = replay(log, config, aligned, passed)
        swept = split.result()
    return LogResult(replayed, swept, plan.windows, tuple(replayed.warnings))


def _aligned(log: Log, reference: ReferenceSpeed) -> AlignedReference:
    """The reference speed on the log's epochs; one that never meets the log is refused."""
    import numpy as np

    from gpsg_viz.scoring.against_reference import align_reference, start_epoch_s

    gps = np.where(log.fixes.valid, log.fixes.speed_kmh, np.nan)
    aligned = align_reference(reference, log.fixes.time_s, gps, start_epoch_s(log.metadata))
    if not np.isfinite(aligned.speed_kmh).any():
        raise ConfigError("the reference speed does not overlap the log", reference.path)
    return aligned
