"""Outage sweeps: withhold GPS in one window at a time and score every method on each.

Each window is scored as if replayed alone, so windows may overlap (30 s outages
every 10 s) and a method enters each outage with the state GPS gave it, as it would
on the road. A replay with one outage runs on the refit in force when it began
(prepare.py), and up to that start it is the same as a replay with none: so the
windows one refit serves are branched from one pass (`Branches`), each from a copy
of every method's state at its start, and stepped through its own epochs only. The
cost is one pass per refit up to its last window, plus the windows' epochs, where a
replay per window cost the whole log each time. Pure and picklable, like `replay`.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import gc
import math
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from gpsg_viz.calibration.online import refit_index
from gpsg_viz.config import Outage, ReplayConfig
from gpsg_viz.logs.model import Log
from gpsg_viz.method.base import PlanContext, Run
from gpsg_viz.method.inputs import EpochInputs
from gpsg_viz.method.predict import GrowingTurns
from gpsg_viz.method.reference_epochs import SweepReferences, WindowAnswers
from gpsg_viz.method.registry import SENSOR, make_method
from gpsg_viz.pipeline import shares
from gpsg_viz.pipeline.forked import Forked, can_fork
from gpsg_viz.pipeline.prepare import LogPass, Prepared, build_inputs, calibrate, check_config
from gpsg_viz.pipeline.replay import FixTrack, replay
from gpsg_viz.scoring.against_reference import AlignedReference
from gpsg_viz.scoring.columns import ScoreColumns, summarise
from gpsg_viz.scoring.outages import (
    OutageScore,
    ScoreSummary,
    log_half_epoch_s,
    sweep_outages,
    windows_marks,
)
from gpsg_viz.scoring.windows import Track as WindowTrack
from gpsg_viz.scoring.windows import Window, WindowScorer

SENSOR_METHOD = make_method(SENSOR)


@dataclass(frozen=True)
class MethodSweep:
    """One method's scores over every swept window, with and without prediction.

    The summaries are kept once made: the report, the tables and the ranking each read
    them, and each summarises every window of the method."""

    scores: ScoreColumns
    scores_no_prediction: ScoreColumns
    reference_scores: Sequence[OutageScore] = ()  # each window against the reference speed

    @cached_property
    def summary(self) -> ScoreSummary | None:
        return summarise(self.scores)

    @cached_property
    def summary_no_prediction(self) -> ScoreSummary | None:
        return summarise(self.scores_no_prediction)

    @cached_property
    def reference_summary(self) -> ScoreSummary | None:
        return summarise(self.reference_scores)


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
    passed: LogPass | None = None,
    processes: int = 1,
) -> SweepResult:
    """Every method scored in every window (the config's own outages are replaced), in one
    pass per refit: each window's scores equal those of `replay` with that one outage.
    `passed`: the log's pass over its samples, where the caller's replay made it;
    `processes`: how many to share the refits between (forked.py; 1: this one alone)."""
    with SweepSplit(log, config, windows, reference, passed, processes) as split:
        return split.result()


class SweepSplit:
    """A sweep whose refits are shared between this process and `processes - 1` forked
    children, started at construction: so the caller may run something first (`ahead`,
    in epochs of a refit's pass: `shares.replay_cost`) while they work, and this process
    takes that much less. The refits go to each in time order, cut where the estimated
    costs balance (shares.py), inside a refit too; the windows' scores are the same however
    they are cut."""

    def __init__(
        self,
        log: Log,
        config: ReplayConfig,
        windows: list[tuple[float, float]],
        reference: AlignedReference | None = None,
        passed: LogPass | None = None,
        processes: int = 1,
        ahead: float = 0.0,
    ):
        check_config(log, config)
        self.log, self.config, self.windows, self.reference = log, config, windows, reference
        self.passed = passed = LogPass.of(log, config) if passed is None else passed
        groups: dict[int, list[tuple[int, int, int]]] = {}  # refit -> (window, first, last)
        for i, first, last in _window_epochs(log.fixes.time_s, windows):
            at = refit_index(passed.refits_s, windows[i][0])
            groups.setdefault(at, []).append((i, first, last))
        # each refit's windows in pieces, so that a share may end inside a refit (a day's
        # last refit is a fifth of its sweep); the pieces of one refit a share takes
        # together are one pass again
        pieces = shares.in_pieces(sorted(groups.items()), shares.PIECES)
        costs = shares.slice_costs(pieces)
        # no more processes than shares worth a fork (a short log's sweep stays here)
        total = float(costs[0, -1]) + ahead
        processes = min(processes, max(1, int(total // shares.MIN_SHARE_EPOCHS)))
        if processes > 1 and not can_fork():
            processes = 1
        cuts = shares.split_slices(costs, processes, ahead)
        parts = [shares.merged(pieces[lo:hi]) for lo, hi in cuts]
        self.own = parts[0] if parts else []
        self.children: list[Forked[list[_Scored]]] = []
        try:
            for part in parts[1:]:
                try:
                    self.children.append(Forked(functools.partial(self._scored, part)))
                except OSError:  # no fork now (out of processes or memory): done here
                    self.own = self.own + part  # (later in time: the order holds)
        except BaseException:
            self.close()
            raise

    def result(self) -> SweepResult:
        """Every window's scores: this process's refits, then each child's."""
        found = self._scored(self.own)
        for child in self.children:
            found += child.result()
        names = [spec.name for spec in self.config.all_methods]
        return SweepResult(tuple(self.windows), _joined(found, names))

    def _scored(self, groups: list[tuple[int, list[tuple[int, int, int]]]]) -> list[_Scored]:
        """The scores of the windows of these refits (in time order), refit by refit."""
        log, config, passed = self.log, self.config, self.passed
        base = dataclasses.replace(config, outages=())
        half_epoch_s = log_half_epoch_s(log.fixes.time_s)
        found: list[_Scored] = []
        memo: dict = {}  # what depends on the accelerations alone, while they stay the same
        accel = None
        with _collector_paused():
            for index, group in groups:
                calibration = calibrate(log, config, passed, index)
                prepared = build_inputs(log, base, passed, calibration)
                if accel is None or not np.array_equal(
                    accel, prepared.inputs.accel_counts, equal_nan=True
                ):
                    memo, accel = {}, prepared.inputs.accel_counts
                one = (prepared, self.reference, passed, memo, half_epoch_s)
                found += _refit_windows(log, config, one, group, self.windows)
        return found

    def close(self) -> None:
        """Children still running are ended (the caller left before `result`)."""
        for child in self.children:
            child.close()

    def __enter__(self) -> SweepSplit:
        return self

    def __exit__(self, *_exc) -> None:
        self.close()


def _refit_windows(
    log: Log,
    config: ReplayConfig,
    refit: tuple[Prepared, AlignedReference | None, LogPass, dict, float],
    group: list[tuple[int, int, int]],
    windows: list[tuple[float, float]],
) -> list[_Scored]:
    """The scores of the windows one refit serves ((window, first, last epoch) each), from
    one pass of every method on its inputs, branched at each window. `refit`: the
    inputs, the reference, the samples' pass, the memo of the accelerations (`sweep`) and
    the log's half epoch."""
    prepared, reference, passed, memo, half_epoch_s = refit
    until = max(last for _, _, last in group) + 1
    group = sorted(group, key=lambda w: w[1])
    spans = [(first, last) for _, first, last in group]
    marks = windows_marks(
        log.fixes.time_s,
        [w[1] for w in group],
        [w[2] for w in group],
        half_epoch_s,
        windows_s=[windows[w[0]] for w in group],
    )
    branches = Branches(log, config, prepared, reference, until, memo, spans)
    found = []
    for (i, first, last), at in zip(group, marks, strict=True):
        alone = branches.window(i, first, last, windows[i], passed, at)
        if alone is not None:
            found.append(alone)
    found.append(branches.scores())
    return found


@contextmanager
def _collector_paused() -> Iterator[None]:
    """Python's cyclic garbage collector off while the sweep runs (on again after, where it
    was on). Its refits and windows make many small objects (events, plans, tuples), so
    the collector ran every few windows, and each of its runs walks the per-epoch lists
    young enough (the pass's, the inputs': a day's 86,400 entries each): 5-10 % of the
    sweep's time. What a sweep makes holds no cycles to wait for it."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


@dataclass(frozen=True)
class _Scored:
    """Windows scored together: their keys, and per method the columns (with prediction,
    without, against the reference or None) of those windows in that order."""

    keys: list[int]
    methods: dict[str, tuple[ScoreColumns, ScoreColumns, ScoreColumns | None]]


def _joined(found: list[_Scored], names: list[str]) -> dict[str, MethodSweep]:
    """Every method's columns over all windows, in window order."""
    found = [part for part in found if part.keys]
    keys = np.concatenate([part.keys for part in found]) if found else np.zeros(0, np.int64)
    order = np.argsort(keys, kind="stable")
    methods = {}
    for name in names:
        pieces = [part.methods[name] for part in found]
        against = [piece[2] for piece in pieces if piece[2] is not None]
        methods[name] = MethodSweep(
            ScoreColumns.joined([piece[0] for piece in pieces], order),
            ScoreColumns.joined([piece[1] for piece in pieces], order),
            ScoreColumns.joined(against, order) if against else (),
        )
    return methods


def _window_epochs(
    time_s: np.ndarray, windows: list[tuple[float, float]]
) -> list[tuple[int, int, int]]:
    """(window, first, last epoch) of each window with an epoch: those `outage_mask` takes
    (start <= t <= end), found by search in the fix times (strictly ascending)."""
    if not windows:
        return []
    bounds = np.asarray(windows, dtype=np.float64)
    first = np.searchsorted(time_s, bounds[:, 0], side="left")
    stop = np.searchsorted(time_s, bounds[:, 1], side="right")
    some = stop > first
    keys, firsts, lasts = np.flatnonzero(some), first[some], stop[some] - 1
    return list(zip(keys.tolist(), firsts.tolist(), lasts.tolist(), strict=True))


class Branches:
    """One pass of every method over inputs without an outage, branched at each window.

    At a window's start each method's `Run` is copied (its state; the per-epoch lists
    are shared scratch copies, brought level with the pass up to the window's start)
    and stepped through the window with GPS withheld there, as a replay with that one
    outage would. Windows come in time order. A method that integrates through an outage
    (`integrates_through`) makes its pass at once, and its windows read the pass's lists.
    """

    def __init__(
        self,
        log: Log,
        config: ReplayConfig,
        prepared: Prepared,
        reference: AlignedReference | None,
        until: int,
        memo: dict,
        spans: list[tuple[int, int]],
    ):
        self.log, self.config = log, config
        self.spans = spans  # (first, last epoch) of every window, in time order
        self.grade_counts = prepared.grade_counts
        self.inputs = inputs = prepared.inputs
        self.reference = reference
        self.track = FixTrack.shifted(log, prepared.gps_lag_s, until)  # no window reads on
        self.specs = config.all_methods
        self.methods = [make_method(spec) for spec in self.specs]
        # each method's inputs up to the last window's end (until), which is as far as a
        # refit steps, and a copy of them that each window withholds GPS from; methods on
        # the same inputs (the thesis's: the shared ones) share both
        self.own: list[_Withheld] = []
        for method in self.methods:
            one = prepared.inputs_for(method)
            view = next((v for v in self.own if v.source is one), None)
            self.own.append(view or _Withheld(one, one.head(until)))
        self.runs = [
            method.start(view.inputs) for method, view in zip(self.methods, self.own, strict=True)
        ]
        # a method that integrates through an outage has its pass made at once (its lists
        # before a window are the pass's, however far it went, and it writes none); the rest
        # step with the windows, each branched from the state at its start
        self.stepped = [not method.integrates_through for method in self.methods]
        for method, run, view, stepped in zip(
            self.methods, self.runs, self.own, self.stepped, strict=True
        ):
            if not stepped:
                method.advance(run, view.inputs, {}, until)
        # the plans read the whole log's arrays (what they remember outlives this refit)
        plans = _Withheld(inputs, inputs, lists=False)
        unique: list[_Withheld] = []
        for view in self.own:
            if not any(view is seen for seen in unique):
                unique.append(view)
        self.views = [*unique, plans]
        self.window_inputs = plans.withheld
        # the uncorrected integration never reads GPS: its LS turns serve every window
        shared = next((v.inputs for v in self.own if v.source is inputs), inputs.head(until))
        sensor_run = SENSOR_METHOD.start(shared)
        SENSOR_METHOD.advance(sensor_run, shared, {}, until)  # until: the last window's end + 1
        speed = np.array(sensor_run.speed_kmh, dtype=np.float64)
        sensor_for_ls = np.where(np.arange(speed.size) >= inputs.start, speed, np.nan)
        # found on from the refit before's where the integration is the same up to there
        growing = memo.setdefault(GrowingTurns, GrowingTurns())
        self.ls_turns = growing.turns(
            shared.time_s, sensor_for_ls, inputs.start, config.predictor, until
        )
        self.memo = memo  # the plans' (by window) and the AD fires (on these accelerations)
        self.pending: list[tuple[int, Window, dict]] = []  # stepped windows, to score
        self.searches: SweepReferences | None = None
        # lists a window writes over (an integrator's windows read the pass's own)
        self.scratch = [
            _scratch(run) if stepped else run
            for run, stepped in zip(self.runs, self.stepped, strict=True)
        ]
        self.level = 0  # the scratch lists equal the pass's below this epoch
        finite = np.isfinite(self.track.lat_deg) & np.isfinite(self.track.lon_deg)
        self.last_fix = _last_true(finite)
        self.last_course = _last_true(np.isfinite(self.track.course_deg))

    def window(
        self,
        key: int,
        first: int,
        last: int,
        times_s: tuple[float, float],
        passed: LogPass,
        marks: dict[int, int],
    ) -> _Scored | None:
        """Every method stepped through the window first..last (epochs) from the pass's
        state; its scores come with the others' from `scores` (None here). `marks`: the
        marks' offsets in the window (`windows_marks`).

        Where the grade from GPS altitude changes inside the window, a replay with the
        window as its outage holds it from the window's start (the altitude is withheld
        too), and so differs from the pass in the accelerations, the LS turns and the AD
        rule: that window is replayed alone, and its scores are returned now."""
        counts = self.grade_counts
        if counts is not None and np.any(counts[first : last + 1] != counts[first - 1]):
            return self._alone(key, times_s, passed)
        for method, run, view, stepped in zip(
            self.methods, self.runs, self.own, self.stepped, strict=True
        ):
            if stepped:
                method.advance(run, view.inputs, {}, first)
        for run, scratch, stepped in zip(self.runs, self.scratch, self.stepped, strict=True):
            if stepped:
                _level(scratch, run, self.level, first)
        self.level = first
        span = slice(first, last + 1)
        for view in self.views:
            view.withhold(span)
        context = PlanContext(
            self.window_inputs,
            self.ls_turns,
            self.config.predictor,
            (first, last),
            self.memo,
            lambda rule, fires: self._references(rule, fires, first),
        )
        lo = min(first, max(0, int(self.last_fix[first - 1])))  # where the reckoning starts
        try:
            speeds: dict[str, list] = {}
            for spec, method, run, scratch, view in zip(
                self.specs, self.methods, self.runs, self.scratch, self.own, strict=True
            ):
                plan = method.plan(context) if self.config.predict else {}
                before = np.array(run.speed_kmh[lo:first], dtype=np.float64)  # the pass's
                branch = (method, run, scratch, view.withheld, before, first, last)
                bare = (lo, self._through(*branch, {}))
                predicted = (lo, self._through(*branch, plan)) if plan else bare
                speeds[spec.name] = [predicted, bare]
        finally:
            for view in self.views:
                view.restore(span)
        fix = int(self.last_fix[first - 1])
        course = int(self.last_course[first - 1])
        self.pending.append((key, Window(first, last, fix, course, marks), speeds))
        return None

    def scores(self) -> _Scored:
        """The scores of every window stepped so far, all at once (window_scores.py)."""
        if not self.pending:
            return _Scored([], {})
        keys = [key for key, _, _ in self.pending]
        windows = [window for _, window, _ in self.pending]
        track = self.track
        table = WindowTrack(self.inputs.time_s, track.lat_deg, track.lon_deg, track.course_deg)
        # what the windows alone decide, once for every method
        against_gps = WindowScorer(table, self.inputs.gps_kmh, windows)
        against_reference = None
        if self.reference is not None:
            against_reference = WindowScorer(table, self.reference.speed_kmh, windows, reckon=False)
        names = list(self.pending[0][2])
        predicted = {name: [speeds[name][0] for _, _, speeds in self.pending] for name in names}
        bare = {name: [speeds[name][1] for _, _, speeds in self.pending] for name in names}
        # without prediction, only the methods whose plan changed a window's speed
        differ = [
            name
            for name in names
            if not all(p is b for p, b in zip(predicted[name], bare[name], strict=True))
        ]
        scored = against_gps.score_many(
            [predicted[name] for name in names] + [bare[name] for name in differ]
        )
        with_prediction = dict(zip(names, scored[: len(names)], strict=True))
        without = with_prediction | dict(zip(differ, scored[len(names) :], strict=True))
        against = dict.fromkeys(names)
        if against_reference is not None:
            scores = against_reference.score_many([predicted[name] for name in names])
            against = dict(zip(names, scores, strict=True))
        out = {name: (with_prediction[name], without[name], against[name]) for name in names}
        self.pending = []
        return _Scored(keys, out)

    def _references(self, key, fires: np.ndarray | None, first: int) -> WindowAnswers:
        """The reference search of the window from `first`: the epochs with GPS before it.

        The search's index depends on the accelerations and the epochs with GPS alone, so
        the refits that leave both alike share it (in the memo); each refit has the points
        of all its windows answered at once."""
        if self.searches is None:
            known = np.isfinite(self.inputs.gps_seen_kmh)
            known[: self.inputs.start + 1] = False
            shared = self.memo.get(SweepReferences)
            if shared is None or not np.array_equal(shared.known, known):
                shared = self.memo[SweepReferences] = SweepReferences(
                    self.inputs.accel_counts, known, self.config.predictor.ref_half_window
                )
            shared.refit(self.spans, self.ls_turns, self.inputs.start)
            self.searches = shared
        return self.searches.window(key, fires, first)

    def _alone(self, key: int, times_s: tuple[float, float], passed: LogPass) -> _Scored:
        one = dataclasses.replace(self.config, outages=(Outage(*times_s),))
        result = replay(self.log, one, self.reference, passed)
        return _Scored(
            [key],
            {
                name: (
                    ScoreColumns.from_scores(method.scores[:1]),
                    ScoreColumns.from_scores(method.scores_no_prediction[:1]),
                    ScoreColumns.from_scores(method.reference_scores[:1])
                    if self.reference is not None
                    else None,
                )
                for name, method in result.methods.items()
            },
        )

    @staticmethod
    def _through(
        method,
        run: Run,
        scratch: Run,
        inputs: EpochInputs,
        before: np.ndarray,
        first: int,
        last: int,
        plan,
    ) -> np.ndarray:
        """The method's speed from the last fix before the window (`before`: the pass's
        speeds from there, where the dead reckoning starts) to its last epoch, taken
        through the window its own way (`through_outage`) from a copy of the pass's state
        at first - 1, on the scratch lists (an integrator's: none, on the pass's lists,
        `integrates_through`)."""
        branch = Run(
            first - 1,
            None if method.integrates_through else copy.deepcopy(run.state),
            scratch.speed_kmh,
            scratch.before_kmh,
            [],
            scratch.extras,
        )
        return np.concatenate((before, method.through_outage(branch, inputs, plan, first, last)))


class _Withheld:
    """One method's inputs (`source`, cut to `inputs`) and a copy of those that a window
    withholds GPS from, in place: the copy's outage mask is its own array, and so are the
    GPS speeds it derives from it (`gps_seen_kmh`, its lists); the rest is shared."""

    def __init__(self, source: EpochInputs, inputs: EpochInputs, lists: bool = True):
        self.source, self.inputs, self.lists = source, inputs, lists
        mask = inputs.outage.copy()
        # (the plans read arrays alone: their copy's lists would be made for nothing)
        self.withheld = (
            inputs.with_outage(mask) if lists else dataclasses.replace(inputs, outage=mask)
        )
        self.gps_seen_kmh = self.withheld.gps_seen_kmh
        self.gps_list = self.withheld.lists.gps_seen_kmh if lists else None

    def withhold(self, span: slice) -> None:
        self.withheld.outage[span] = True
        self.gps_seen_kmh[span] = np.nan
        if self.gps_list is not None:
            self.gps_list[span] = [math.nan] * (span.stop - span.start)

    def restore(self, span: slice) -> None:
        inputs = self.inputs
        self.withheld.outage[span] = False
        self.gps_seen_kmh[span] = inputs.gps_seen_kmh[span]
        if self.gps_list is not None:
            self.gps_list[span] = inputs.lists.gps_seen_kmh[span]


def _scratch(run: Run) -> Run:
    """Lists a window may write over, copies of the run's."""
    return Run(
        run.epoch,
        None,
        list(run.speed_kmh),
        list(run.before_kmh),
        [],
        {key: list(values) for key, values in run.extras.items()},
    )


def _level(scratch: Run, run: Run, lo: int, hi: int) -> None:
    """Make the scratch lists equal the pass's over lo..hi - 1 (windows wrote there)."""
    scratch.speed_kmh[lo:hi] = run.speed_kmh[lo:hi]
    scratch.before_kmh[lo:hi] = run.before_kmh[lo:hi]
    for key, values in run.extras.items():
        scratch.extras[key][lo:hi] = values[lo:hi]


def _last_true(mask: np.ndarray) -> np.ndarray:
    """Per index, the last index at or before it where `mask` holds (-1: none)."""
    index = np.where(mask, np.arange(mask.size), -1)
    return np.maximum.accumulate(index) if index.size else index
