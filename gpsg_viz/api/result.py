"""A replay's outputs as Python objects: the per-epoch table, the scores and the ranking
as pandas DataFrames, the recording saved or shown."""

from __future__ import annotations

import dataclasses
import os
import tempfile
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from gpsg_viz.errors import GpsgError
from gpsg_viz.logs.model import Log

if TYPE_CHECKING:
    import pandas as pd

    from gpsg_viz.pipeline.replay import Replay
    from gpsg_viz.pipeline.sweep import SweepResult


@dataclass(frozen=True)
class Result:
    """One log replayed (and swept): the command line's outputs as Python objects.

    Attributes:
        log: The log replayed.
        replay: Everything the recording and the reports show (pipeline/replay.py).
        sweep: The sweep's outages and scores, or None without a sweep.
        sha256: The SHA-256 of the log's bytes, as the recording and the metrics name it.
        reader_options: The reader options the log was read with, as the recording keeps
            them.
        sweep_spec: The sweep asked for, `(every_s, length_s)`, or None.
        sweep_window: The sweep's window replayed with GPS withheld, or None.
    """

    log: Log
    replay: Replay
    sweep: SweepResult | None
    sha256: str
    reader_options: dict = dataclasses.field(default_factory=dict)
    sweep_spec: tuple[float, float] | None = None
    sweep_window: int | None = None

    @property
    def warnings(self) -> tuple[str, ...]:
        """What the replay warned of (also given as Python warnings)."""
        return tuple(self.replay.warnings)

    def table(self) -> pd.DataFrame:
        """One row per epoch, the columns of `gpsg-viz replay --export` (the same values as
        its CSV): GPS, every method's speed, flags and internal series, the calibrations.

        Empty values are NaN; flags are 1 or 0.
        """
        from gpsg_viz.export import epoch_table

        return epoch_table(self.replay, self.log).to_pandas()

    def metrics(self) -> dict:
        """The `--metrics-json` document of this replay."""
        from gpsg_viz.replay_report import metrics_document

        return metrics_document(
            self.replay,
            str(self.log.path),
            self.sha256,
            self.log.format,
            self.sweep,
            self.sweep_window,
        )

    def scores(self) -> pd.DataFrame:
        """One row per method and outage: where the outage was and how far the method went
        wrong, with the numbers of the metrics JSON (`outages` and `sweep.methods.*.outages`).

        Columns: `method`, `source` ("outages": those given, "sweep": the sweep's),
        `against` ("gps", the withheld GPS; "reference", where one was given), `outage`
        (numbered from 1 within its source, as `--sweep-window` counts the sweep's),
        `start_s`, `duration_s`, `start_epoch`, `end_epoch`, `rmse_kmh`, `max_abs_kmh`,
        `end_abs_kmh`, `drift_m`, and the speed error and drift at each mark
        (`speed_error_10s_kmh`, `drift_30s_m`, ...; NaN where the outage is shorter).
        """
        from gpsg_viz.replay_report import score_records

        sources: list[tuple[str, str, str, Sequence]] = []
        for name, result in self.replay.methods.items():
            sources.append(("outages", "gps", name, result.scores))
            if self.replay.reference is not None:
                sources.append(("outages", "reference", name, result.reference_scores))
        if self.sweep is not None:
            for name, method in self.sweep.methods.items():
                sources.append(("sweep", "gps", name, method.scores))
                if self.replay.reference is not None:
                    sources.append(("sweep", "reference", name, method.reference_scores))
        rows = []
        for source, against, name, scores in sources:
            for number, record in enumerate(score_records(list(scores)), start=1):
                rows.append(_score_row(name, source, against, number, record))
        return frame(rows, _score_columns(rows))

    def ranking(self) -> pd.DataFrame:
        """The methods from best to worst, one row each, as `compare --json` ranks them
        (`ranking`: the sweep's outages where there is one, else the replay's)."""
        from gpsg_viz.replay_report import ranking

        rows = ranking_rows(ranking(self.replay, self.sweep), list(self.replay.methods))
        return frame(rows, RANKING_COLUMNS)

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the recording (.rrd) as `gpsg-viz replay --save` writes it: to a temporary
        file renamed over `path` once whole, so a failure leaves any old file as it was.

        Returns:
            The path written.
        """
        target = Path(path)
        if target.exists() and Path(self.log.path).exists() and _same_file(target, self.log.path):
            raise GpsgError("is the log replayed: it would be overwritten", target)
        if target.suffix.lower() != ".rrd":
            warnings.warn(
                f"{target}: a Rerun recording is written, whose name usually ends .rrd",
                stacklevel=2,
            )
        self._record(target)
        return target

    def _record(self, target: Path) -> None:
        from gpsg_viz.record import open_recording
        from gpsg_viz.record.header import RunInfo

        name = Path(self.log.path).name
        run = RunInfo(
            (), name, self.sha256, self.reader_options, self.sweep_spec, self.sweep_window
        )
        config_json = self.replay.config.to_json()
        with open_recording(target, self.log, config_json, self.sha256, name, run) as recording:
            recording.record_samples()
            recording.record_replay(self.replay, self.sweep)

    def show(self, width: int | str | None = None, height: int | str | None = None) -> None:
        """Show the recording in the notebook, in Rerun's notebook viewer (the `notebook`
        extra: `pip install 'gpsg-viz[notebook]'`).

        Args:
            width: The viewer's width in pixels, or "auto" (the cell's width).
            height: Its height in pixels, or "auto".
        """
        from gpsg_viz.record.notebook import show_rrd

        show_rrd(self._rrd_bytes, width, height)

    def _rrd_bytes(self) -> bytes:
        with tempfile.TemporaryDirectory(prefix="gpsg-viz-show-") as folder:
            target = Path(folder) / "recording.rrd"
            self._record(target)
            return target.read_bytes()


def _marks(values: Mapping[str, float | None], prefix: str, unit: str) -> dict[str, float]:
    """{"10s": 1.2} -> {"speed_error_10s_kmh": 1.2}."""
    return {f"{prefix}_{mark}_{unit}": value for mark, value in values.items()}


def _score_row(name: str, source: str, against: str, number: int, record: dict) -> dict:
    row = {"method": name, "source": source, "against": against, "outage": number}
    for key in ("start_s", "duration_s", "start_epoch", "end_epoch", "rmse_kmh"):
        row[key] = record[key]
    row |= {"max_abs_kmh": record["max_abs_kmh"], "end_abs_kmh": record["end_abs_kmh"]}
    row["drift_m"] = record["drift_m"]
    row |= _marks(record["speed_error_at_kmh"], "speed_error", "kmh")
    row |= _marks(record["drift_at_m"], "drift", "m")
    return row


def _score_columns(rows: list[dict]) -> list[str]:
    """The rows' columns: the fixed ones, then the marks in the order of their seconds."""
    fixed = ["method", "source", "against", "outage", "start_s", "duration_s", "start_epoch"]
    fixed += ["end_epoch", "rmse_kmh", "max_abs_kmh", "end_abs_kmh", "drift_m"]
    marks = {key for row in rows for key in row if key not in fixed}

    def order(key: str) -> tuple[int, int]:
        kind, seconds = key.split("_")[-1], key.split("_")[-2]
        return (0 if kind == "kmh" else 1, int(seconds.rstrip("s")))

    return fixed + sorted(marks, key=order)


# a ranking entry (replay_report.ranking) as a row: vs_best's block spread into columns
RANKING_COLUMNS = (
    "method",
    "rank",
    "verdict",
    "tied_with",
    "against",
    "outages",
    "end_abs_kmh_mean",
    "end_abs_outages",
    "end_abs_kmh_worst",
    "rmse_kmh_mean",
    "speed_error_kmh",
    "speed_error_outages",
    "drift_m",
    "drift_outages",
    "vs_best",
    "vs_best_outages",
    "mean_diff_kmh",
    "mean_diff_low_kmh",
    "mean_diff_high_kmh",
    "worst_diff_kmh",
    "worst_diff_low_kmh",
    "worst_diff_high_kmh",
    "tied_on",
)


def ranking_rows(entries: list[dict], methods: list[str]) -> list[dict]:
    """Each ranking entry as a row; a method the ranking has no entry for (never scored in
    an outage) last, with nothing but its name."""
    rows = []
    for entry in entries:
        versus = entry.get("vs_best") or {}
        mean_low, mean_high = versus.get("mean_diff_interval_kmh") or (None, None)
        worst_low, worst_high = versus.get("worst_diff_interval_kmh") or (None, None)
        row = {key: entry.get(key) for key in RANKING_COLUMNS[:14]}
        row["tied_with"] = ", ".join(entry["tied_with"])
        row |= {
            "vs_best": versus.get("method"),
            "vs_best_outages": versus.get("outages"),
            "mean_diff_kmh": versus.get("mean_diff_kmh"),
            "mean_diff_low_kmh": mean_low,
            "mean_diff_high_kmh": mean_high,
            "worst_diff_kmh": versus.get("worst_diff_kmh"),
            "worst_diff_low_kmh": worst_low,
            "worst_diff_high_kmh": worst_high,
            "tied_on": ", ".join(versus.get("tied_on", ())) if versus else None,
        }
        rows.append(row)
    ranked = {entry["method"] for entry in entries}
    rows += [{"method": name} for name in methods if name not in ranked]
    return rows


TEXT_COLUMNS = frozenset(
    {"log", "method", "source", "against", "verdict", "tied_with", "vs_best", "tied_on"}
)
COUNT_COLUMNS = frozenset(  # whole numbers: outages, epochs, ranks
    {"outage", "start_epoch", "end_epoch", "rank", "outages", "vs_best_outages"}
    | {"end_abs_outages", "speed_error_outages", "drift_outages"}
)


def frame(rows: list[dict], columns: Sequence[str]) -> pd.DataFrame:
    """The rows as a DataFrame, every column but TEXT_COLUMNS numbers: counts as integers
    (pandas' Int64, <NA> where there is none), the rest floats (NaN)."""
    import pandas as pd

    table = pd.DataFrame(rows, columns=list(columns))
    for column in table.columns:
        if column in TEXT_COLUMNS:
            continue
        given = [row.get(column) for row in rows]
        table[column] = pd.array(given, dtype="Int64" if column in COUNT_COLUMNS else "float64")
    return table


def _same_file(a: Path | str, b: Path | str) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False
