"""Many outages' scores by column, and the summary over them (mean and worst).

A day's sweep scores some 120,000 (window, method) pairs. As `OutageScore` objects
they cost more to build, to summarise and to write out than to compute; by column
they are made from the scoring's arrays at once (window_scores.py), summarised by
numpy over the same values in the same order as a list of objects would be (so the
same floats), and become an `OutageScore` only where one is asked for
(`columns[i]`). A list of scores (a replay's few outages) is summarised the same way.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, fields

import numpy as np

from gpsg_viz.scoring.outages import OutageScore, ScoreSummary


@dataclass(frozen=True, eq=False)
class ScoreColumns(Sequence[OutageScore]):
    """Outage scores by column, row i the i-th outage (`OutageScore`'s fields).

    The mark dicts are matrices, a column per mark of `marks_s`, NaN where the outage
    has no value at that mark (the dicts hold finite values only); `has_drift` says
    where `drift_m` is a number (it may be NaN) rather than None. The error at every
    second is a matrix too, a column per second from 1 s, NaN past each outage's
    `seconds` (its length) and where it has no value."""

    start_epoch: np.ndarray  # int64
    end_epoch: np.ndarray  # int64
    start_s: np.ndarray
    duration_s: np.ndarray
    rmse_kmh: np.ndarray
    max_abs_kmh: np.ndarray
    end_abs_kmh: np.ndarray
    marks_s: tuple[int, ...]
    speed_error_at_kmh: np.ndarray  # (outages, marks)
    has_drift: np.ndarray  # bool
    drift_m: np.ndarray  # NaN where there is none
    drift_at_m: np.ndarray  # (outages, marks)
    seconds: np.ndarray  # int64: how many seconds each outage's error by second covers
    speed_error_by_s_kmh: np.ndarray  # (outages, seconds): column s - 1 is s s in

    @classmethod
    def from_scores(cls, scores: Sequence[OutageScore]) -> ScoreColumns:
        if isinstance(scores, ScoreColumns):
            return scores
        marks = tuple(sorted({t for s in scores for t in (*s.speed_error_at_kmh, *s.drift_at_m)}))

        def at(values: dict[int, float]) -> list[float]:
            return [values.get(t, math.nan) for t in marks]

        def column(name: str, dtype=np.float64) -> np.ndarray:
            return np.array([getattr(s, name) for s in scores], dtype=dtype)

        shape = (len(scores), len(marks))
        seconds = [len(s.speed_error_by_s_kmh) for s in scores]
        by_s = np.full((len(scores), max(seconds, default=0)), np.nan)
        for row, score in enumerate(scores):
            by_s[row, : seconds[row]] = [
                math.nan if v is None else v for v in score.speed_error_by_s_kmh
            ]
        return cls(
            column("start_epoch", np.int64),
            column("end_epoch", np.int64),
            column("start_s"),
            column("duration_s"),
            column("rmse_kmh"),
            column("max_abs_kmh"),
            column("end_abs_kmh"),
            marks,
            np.array([at(s.speed_error_at_kmh) for s in scores], dtype=np.float64).reshape(shape),
            np.array([s.drift_m is not None for s in scores], dtype=bool),
            np.array([math.nan if s.drift_m is None else s.drift_m for s in scores], np.float64),
            np.array([at(s.drift_at_m) for s in scores], dtype=np.float64).reshape(shape),
            np.array(seconds, dtype=np.int64),
            by_s,
        )

    @classmethod
    def joined(cls, parts: Sequence[ScoreColumns], order: np.ndarray | None = None) -> ScoreColumns:
        """The parts one after the other (their marks merged), rows then taken in `order`."""
        marks = tuple(sorted({t for part in parts for t in part.marks_s}))
        width = max((part.speed_error_by_s_kmh.shape[1] for part in parts), default=0)
        values = {}
        for f in fields(cls):
            if f.name == "marks_s":
                continue
            pieces = [getattr(part, f.name) for part in parts]
            if f.name in ("speed_error_at_kmh", "drift_at_m"):
                pieces = [
                    _widened(piece, part.marks_s, marks)
                    for piece, part in zip(pieces, parts, strict=True)
                ]
            if f.name == "speed_error_by_s_kmh":
                pieces = [_padded(piece, width) for piece in pieces]
            joined = np.concatenate(pieces) if pieces else _empty(f.name, len(marks))
            values[f.name] = joined if order is None else joined[order]
        return cls(marks_s=marks, **values)

    def rows(self, lo: int, hi: int) -> ScoreColumns:
        """Rows lo..hi - 1 (views of the same arrays), on the same marks."""
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        return ScoreColumns(**{k: v if k == "marks_s" else v[lo:hi] for k, v in values.items()})

    def __len__(self) -> int:
        return int(self.start_epoch.size)

    def __getitem__(self, i):  # type: ignore[override]
        if isinstance(i, slice):
            return self.joined([self], np.arange(len(self))[i])
        i = operator.index(i)
        n = len(self)
        if i < 0:
            i += n
        if not 0 <= i < n:
            raise IndexError("score index out of range")
        return OutageScore(
            start_epoch=int(self.start_epoch[i]),
            end_epoch=int(self.end_epoch[i]),
            start_s=float(self.start_s[i]),
            duration_s=float(self.duration_s[i]),
            rmse_kmh=float(self.rmse_kmh[i]),
            max_abs_kmh=float(self.max_abs_kmh[i]),
            end_abs_kmh=float(self.end_abs_kmh[i]),
            speed_error_at_kmh=_marks(self.marks_s, self.speed_error_at_kmh[i].tolist()),
            drift_m=float(self.drift_m[i]) if self.has_drift[i] else None,
            drift_at_m=_marks(self.marks_s, self.drift_at_m[i].tolist()),
            speed_error_by_s_kmh=tuple(
                v if math.isfinite(v) else None
                for v in self.speed_error_by_s_kmh[i, : self.seconds[i]].tolist()
            ),
        )

    def __iter__(self) -> Iterator[OutageScore]:
        return (self[i] for i in range(len(self)))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Sequence) or len(other) != len(self):
            return NotImplemented if not isinstance(other, Sequence) else False
        other = ScoreColumns.from_scores(other)
        if other.marks_s != self.marks_s:
            return False
        width = max(self.seconds.max(initial=0), other.seconds.max(initial=0))

        def value(columns: ScoreColumns, name: str) -> np.ndarray:
            found = getattr(columns, name)
            return _padded(found, width)[:, :width] if name == "speed_error_by_s_kmh" else found

        return all(
            np.array_equal(value(self, f.name), value(other, f.name), equal_nan=True)
            for f in fields(self)
            if f.name != "marks_s"
        )

    __hash__ = None  # type: ignore[assignment]


def summarise(scores: Sequence[OutageScore]) -> ScoreSummary | None:
    """Mean and worst of the outage scores, and over how many outages each is; each mark
    over the outages that reach it; None for no outages."""
    columns = ScoreColumns.from_scores(scores)
    if not len(columns):
        return None
    rmse_mean, rmse_worst = _mean_worst(columns.rmse_kmh)
    end_mean, end_worst = _mean_worst(columns.end_abs_kmh)
    speed_mean, speed_worst = _by_mark(columns.marks_s, columns.speed_error_at_kmh)
    drift_mean, drift_worst = _by_mark(columns.marks_s, columns.drift_at_m)
    return ScoreSummary(
        outages=len(columns),
        mean_speed_error_at_kmh=speed_mean,
        worst_speed_error_at_kmh=speed_worst,
        mean_rmse_kmh=rmse_mean,
        worst_rmse_kmh=rmse_worst,
        mean_drift_at_m=drift_mean,
        worst_drift_at_m=drift_worst,
        mean_end_abs_kmh=end_mean,
        worst_end_abs_kmh=end_worst,
        speed_error_at_outages=_counts(columns.marks_s, columns.speed_error_at_kmh),
        drift_at_outages=_counts(columns.marks_s, columns.drift_at_m),
        rmse_outages=int(np.isfinite(columns.rmse_kmh).sum()),
        end_abs_outages=int(np.isfinite(columns.end_abs_kmh).sum()),
    )


def _counts(marks: tuple[int, ...], values: np.ndarray) -> dict[int, int]:
    """Per mark with a value anywhere, how many outages have one: the n of `_by_mark`'s mean."""
    found = np.isfinite(values).sum(axis=0).tolist()
    return {mark: n for mark, n in zip(marks, found, strict=True) if n}


def _mean_worst(values: np.ndarray) -> tuple[float, float]:
    """Mean and max of the finite values, in their order (NaN, NaN: none)."""
    known = values[np.isfinite(values)]
    if not known.size:
        return math.nan, math.nan
    return float(np.mean(known)), float(np.max(known))


def _by_mark(marks: tuple[int, ...], values: np.ndarray) -> tuple[dict, dict]:
    """Per mark with a value anywhere, the mean and the worst over the outages that have one."""
    mean, worst = {}, {}
    for column, mark in enumerate(marks):
        known = values[:, column]
        known = known[np.isfinite(known)]
        if known.size:
            mean[mark], worst[mark] = float(np.mean(known)), float(np.max(known))
    return mean, worst


def _marks(marks: tuple[int, ...], row: list[float]) -> dict[int, float]:
    return {t: value for t, value in zip(marks, row, strict=True) if math.isfinite(value)}


def _widened(values: np.ndarray, have: tuple[int, ...], marks: tuple[int, ...]) -> np.ndarray:
    """A mark matrix on `have` put on the columns of `marks` (NaN where it had none)."""
    if have == marks:
        return values
    out = np.full((values.shape[0], len(marks)), np.nan)
    out[:, [marks.index(t) for t in have]] = values
    return out


def _padded(values: np.ndarray, width: int) -> np.ndarray:
    """An error-by-second matrix widened to `width` columns with NaN."""
    if values.shape[1] >= width:
        return values
    out = np.full((values.shape[0], width), np.nan)
    out[:, : values.shape[1]] = values
    return out


def _empty(name: str, marks: int) -> np.ndarray:
    if name in ("speed_error_at_kmh", "drift_at_m"):
        return np.zeros((0, marks))
    if name == "speed_error_by_s_kmh":
        return np.zeros((0, 0))
    if name in ("start_epoch", "end_epoch", "seconds"):
        return np.zeros(0, dtype=np.int64)
    return np.zeros(0, dtype=bool if name == "has_drift" else np.float64)
