"""The fleet's worst outages, and a recording of each that replays just that window.

An outage is as bad as the method that did worst there relative to the baseline
(`hold`, the last GPS speed held): its error at the outage's end minus hold's in the
same window. A window where every method is bad but hold too is the road's fault,
not the method's; one where a method is far behind hold is worth opening.
"""

from __future__ import annotations

import dataclasses
import os
import tempfile
import time
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from gpsg_viz import __version__
from gpsg_viz.config import Outage
from gpsg_viz.errors import GpsgError
from gpsg_viz.redact import redact

from .merge import BASELINE
from .plan import Configuration
from .results import OK, TaskResult, outage_ends
from .sources import file_sha256, local_file

NOT_RANKED = ("sensor", BASELINE)  # the uncorrected integration and the baseline itself


@dataclass(frozen=True)
class Pick:
    """Why a window is recorded: it is one of `method`'s worst, at `rank` (1 = worst)."""

    method: str
    rank: int
    end_abs_kmh: float
    baseline_end_abs_kmh: float | None
    excess_kmh: float  # the method's error at the end minus the baseline's (or the error alone)


@dataclass(frozen=True)
class WorstOutage:
    """One window to record, once, however many methods did worst in it."""

    source: str
    log_key: str
    configuration: Configuration
    start_s: float
    picks: tuple[Pick, ...]
    version: str = __version__

    @property
    def result_key(self) -> str:
        """The key of the (log, configuration) result it comes from."""
        return f"{self.log_key}__{self.configuration.key}"

    @property
    def name(self) -> str:
        return f"{self.result_key}-at{self.start_s:g}s.rrd"

    def describe(self) -> dict:
        return {
            "file": self.name,
            "log": redact(self.source),
            "configuration": self.configuration.key,
            "start_s": self.start_s,
            "worst_for": [
                {
                    "method": p.method,
                    "rank": p.rank,
                    "end_abs_kmh": p.end_abs_kmh,
                    f"{BASELINE}_end_abs_kmh": p.baseline_end_abs_kmh,
                    "excess_kmh": p.excess_kmh,
                }
                for p in self.picks
            ],
        }


@dataclass(frozen=True)
class Recorded:
    name: str
    data: bytes | None
    message: str = ""
    elapsed_s: float = 0.0


def worst_outages(
    results: Iterable[TaskResult], configurations: dict[str, Configuration], count: int
) -> list[WorstOutage]:
    """Each method's `count` worst outages over every scored log relative to the baseline,
    a window recorded once for all the methods it was worst for; worst first. Ties go by
    log, configuration and start, so the choice does not depend on the order of results."""
    candidates: dict[str, list[tuple]] = {}
    windows: dict[tuple[str, float], TaskResult] = {}
    for result in results:
        if result.status != OK or count <= 0:
            continue
        ends = result.outage_ends
        if ends is None:
            if result.document is None:
                continue
            ends = outage_ends(result.document)
        baseline = dict(ends.get(BASELINE, ()))
        for method, outages in ends.items():
            if method in NOT_RANKED:
                continue
            for start, error in outages:
                if start is None or error is None:
                    continue
                held = baseline.get(start)
                excess = round(error - held, 4) if held is not None else error
                windows[(result.key, start)] = result
                candidates.setdefault(method, []).append(
                    (-excess, result.source, result.configuration, start, result.key, error, held)
                )
    picked: dict[tuple[str, float], list[Pick]] = {}
    for method in sorted(candidates):
        for rank, entry in enumerate(sorted(candidates[method])[:count], start=1):
            excess, _, _, start, key, error, held = entry
            picked.setdefault((key, start), []).append(Pick(method, rank, error, held, -excess))
    found = []
    for (key, start), picks in picked.items():
        result = windows[(key, start)]
        found.append(
            WorstOutage(
                result.source,
                key.split("__", 1)[0],
                configurations[result.configuration],
                start,
                tuple(picks),
            )
        )
    found.sort(
        key=lambda w: (
            -max(p.excess_kmh for p in w.picks),
            w.source,
            w.configuration.key,
            w.start_s,
        )
    )
    return found


def record_outage(worst: WorstOutage) -> Recorded:
    """The .rrd bytes of the log replayed with GPS withheld in that one window (on a worker;
    the client writes them, so the output folder need not be shared)."""
    from gpsg_viz.logs import read_log
    from gpsg_viz.pipeline.replay import replay
    from gpsg_viz.record import save_recording

    from .task import outage_windows

    started = time.monotonic()
    configuration = worst.configuration
    try:
        with local_file(worst.source) as path:
            sha256 = file_sha256(path)
            log = read_log(path, configuration.log_format, options=configuration.reader)
        windows = outage_windows(log, configuration)
        if windows is None:
            windows = [(o.start_s, o.end_s) for o in configuration.config.outages]
        start_s, end_s = min(windows, key=lambda w: abs(w[0] - worst.start_s))
        config = dataclasses.replace(configuration.config, outages=(Outage(start_s, end_s),))
        result = replay(log, config)
        folder = tempfile.mkdtemp(prefix="gpsg-fleet-rrd-")
        target = Path(folder) / "outage.rrd"
        try:
            name = redact(worst.source).rsplit("/", 1)[-1]
            save_recording(target, log, result, sha256, name)
            data = target.read_bytes()
        finally:
            target.unlink(missing_ok=True)
            os.rmdir(folder)
    except GpsgError as exc:
        message = redact(" ".join(str(exc).split()))
        return Recorded(worst.name, None, message, time.monotonic() - started)
    return Recorded(worst.name, data, "", time.monotonic() - started)
