"""Outage sweeps: withhold GPS in one window at a time and score every method on each.

Each window is replayed alone, so windows may overlap (30 s outages every 10 s)
and a method enters each outage with the state GPS gave it, as it would on the
road. Pure and picklable, like `replay`, for batch runners.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from gpsg_viz.config import Outage, ReplayConfig
from gpsg_viz.logs.model import Log
from gpsg_viz.method.reference import AlignedReference
from gpsg_viz.method.replay import replay
from gpsg_viz.method.scoring import OutageScore, ScoreSummary, summarise, sweep_outages


@dataclass(frozen=True)
class MethodSweep:
    """One method's scores over every swept window, with and without prediction."""

    scores: tuple[OutageScore, ...]
    scores_no_prediction: tuple[OutageScore, ...]
    reference_scores: tuple[OutageScore, ...] = ()  # each window against the reference speed

    @property
    def summary(self) -> ScoreSummary | None:
        return summarise(list(self.scores))

    @property
    def summary_no_prediction(self) -> ScoreSummary | None:
        return summarise(list(self.scores_no_prediction))

    @property
    def reference_summary(self) -> ScoreSummary | None:
        return summarise(list(self.reference_scores))


@dataclass(frozen=True)
class SweepResult:
    windows: tuple[tuple[float, float], ...]
    methods: dict[str, MethodSweep]


def sweep_windows(
    log: Log, config: ReplayConfig, every_s: float, length_s: float
) -> list[tuple[float, float]]:
    """Windows of `length_s` every `every_s`, the first one period after the method's start.

    Each window starts on a fix, so that "30 s into the outage" exists in a 30 s
    outage even when the fixes do not fall on whole seconds (phones log them at
    x.95 s); windows that no longer fit after that shift are dropped.
    """
    time_s = log.fixes.time_s
    windows = []
    for start_s, _ in sweep_outages(
        log.duration_s, every_s, length_s, first_s=config.start_s + every_s, allow_overlap=True
    ):
        first = int(np.searchsorted(time_s, start_s - 1e-9))
        if first < time_s.size and time_s[first] + length_s <= time_s[-1] + 1e-9:
            fix_s = float(time_s[first])
            windows.append((fix_s, fix_s + length_s + 1e-6))
    return windows


def sweep(
    log: Log,
    config: ReplayConfig,
    windows: list[tuple[float, float]],
    reference: AlignedReference | None = None,
) -> SweepResult:
    """Replay once per window (the config's own outages are replaced) and collect the scores."""
    scores: dict[str, list[OutageScore]] = {}
    bare: dict[str, list[OutageScore]] = {}
    against: dict[str, list[OutageScore]] = {}
    for start_s, end_s in windows:
        one = dataclasses.replace(config, outages=(Outage(start_s, end_s),))
        result = replay(log, one, reference)
        for name, method in result.methods.items():
            scores.setdefault(name, []).extend(method.scores)
            bare.setdefault(name, []).extend(method.scores_no_prediction)
            against.setdefault(name, []).extend(method.reference_scores)
    return SweepResult(
        windows=tuple(windows),
        methods={
            name: MethodSweep(
                tuple(scores[name]), tuple(bare.get(name, ())), tuple(against.get(name, ()))
            )
            for name in scores
        },
    )
