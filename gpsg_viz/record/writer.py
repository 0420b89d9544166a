"""Thin helpers over one RecordingStream: per-epoch columns, text, styles, line breaks."""

from __future__ import annotations

import numpy as np
import rerun as rr


def rows_of(values: np.ndarray) -> rr.ComponentColumnList:
    """Scalars columns with one row of `values.shape[1]` series per time.

    The row lengths go to `partition` as a numpy array: Rerun converts a Python list
    of ints element by element (benchmarks/bench_replay.py times the recording).
    """
    rows, width = values.shape
    return rr.Scalars.columns(scalars=values).partition(np.full(rows, width, dtype=np.int32))


def gap_starts(finite: np.ndarray) -> np.ndarray:
    """The first row of every run of missing values between two present ones: where a
    line must break rather than be drawn straight across (an outage, a GPS gap)."""
    present = np.flatnonzero(finite)
    if present.size < 2:
        return np.zeros(0, dtype=np.int64)
    inner = finite[present[0] : present[-1] + 1]
    starts = np.flatnonzero(~inner[1:] & inner[:-1]) + 1
    return starts + present[0]


class Writer:
    """One recording's per-epoch writes, on both timelines (`epoch`, `time`)."""

    def __init__(self, rec: rr.RecordingStream, time_s: np.ndarray):
        self.rec = rec
        self.time_s = time_s
        self.epoch = np.arange(time_s.size)

    def _indexes(self, rows: np.ndarray) -> list[rr.TimeColumn]:
        return [
            rr.TimeColumn("epoch", sequence=self.epoch[rows]),
            rr.TimeColumn("time", duration=self.time_s[rows]),
        ]

    def breaks(self, path: str, rows: np.ndarray) -> None:
        """A `Clear` at these epochs: a plot breaks its line there, a map or a 2-D view stops
        showing the entity's last position."""
        if rows.size:
            self.rec.send_columns(
                path,
                indexes=self._indexes(rows),
                columns=rr.Clear.columns(is_recursive=np.zeros(rows.size, dtype=bool)),
            )

    def epoch_series(self, path: str, values: np.ndarray, broken: bool = True) -> None:
        """One scalar per epoch where the value exists (NaN epochs are left out, not drawn as 0);
        `broken`: the line breaks across missing epochs (markers pass False)."""
        finite = np.isfinite(values)
        rows = np.flatnonzero(finite)
        if rows.size:
            self.rec.send_columns(
                path, indexes=self._indexes(rows), columns=rr.Scalars.columns(scalars=values[rows])
            )
            if broken:
                self.breaks(path, gap_starts(finite))

    def epoch_rows(self, path: str, values: np.ndarray) -> None:
        """Several series per epoch (columns of `values`), where the first one exists."""
        finite = np.isfinite(values[:, 0])
        rows = np.flatnonzero(finite)
        if rows.size:
            self.rec.send_columns(path, indexes=self._indexes(rows), columns=rows_of(values[rows]))
            self.breaks(path, gap_starts(finite))

    def epoch_text(self, path: str, rows: list[int], texts: list[str], levels: list[str]) -> None:
        if rows:
            index = np.asarray(rows)
            self.rec.send_columns(
                path,
                indexes=self._indexes(index),
                columns=rr.TextLog.columns(text=texts, level=levels),
            )

    def line(self, path: str, name: str | list[str], color, width: float = 1.5) -> None:
        names = name if isinstance(name, list) else [name]
        colors = color if isinstance(color, list) else [color]
        self.rec.log(
            path,
            rr.SeriesLines(names=names, colors=colors, widths=[width] * len(names)),
            static=True,
        )

    def points(self, path: str, name: str, color, marker: str, size: float = 6.0) -> None:
        self.rec.log(
            path,
            rr.SeriesPoints(names=[name], colors=[color], markers=[marker], marker_sizes=[size]),
            static=True,
        )
