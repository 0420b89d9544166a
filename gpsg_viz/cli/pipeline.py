"""The stages `replay` and `compare` share once the log is read: check, replay, sweep."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gpsg_viz.config import ReplayConfig
from gpsg_viz.errors import ConfigError
from gpsg_viz.logs import Log

from .output import Session


def windows(log: Log, config: ReplayConfig, swept: tuple[float, float] | None) -> list | None:
    """Check the configuration against the log before any work; the sweep's outage windows."""
    from gpsg_viz.pipeline.prepare import check_config
    from gpsg_viz.pipeline.sweep import sweep_windows

    check_config(log, config)
    if swept is None:
        return None
    found = sweep_windows(log, config, *swept)
    if not found:
        raise ConfigError(
            f"no {swept[1]:g} s outage fits in the log after --start ({log.duration_s:g} s long)",
            log.path,
        )
    return found


def aligned_reference(session: Session, log: Log, path: Path | None):
    """The `--reference` speed read and put on the log's epochs (None without one).

    Aligned once per log: a sweep replays the log once per window."""
    if path is None:
        return None
    from gpsg_viz.logs.reference_file import read_reference
    from gpsg_viz.scoring.against_reference import align_reference, start_epoch_s

    reference = read_reference(path)
    if reference.diagnostics:
        session.note(f"{path}: {len(reference.diagnostics)} reference rows skipped")
        for diagnostic in reference.diagnostics[:3]:
            session.note(f"  line {diagnostic.line}: {diagnostic.reason}")
    gps = np.where(log.fixes.valid, log.fixes.speed_kmh, np.nan)
    aligned = align_reference(reference, log.fixes.time_s, gps, start_epoch_s(log.metadata))
    if not np.isfinite(aligned.speed_kmh).any():
        raise ConfigError("the reference speed does not overlap the log", path)
    return aligned


def replay_and_sweep(
    session: Session,
    log: Log,
    config: ReplayConfig,
    sweep_windows: list | None,
    reference_path: Path | None = None,
):
    """The replay (its warnings noted) and, with windows, the sweep over them; both
    scored against the `--reference` speed too where one is given."""
    from gpsg_viz.pipeline.prepare import LogPass
    from gpsg_viz.pipeline.replay import replay
    from gpsg_viz.pipeline.sweep import sweep

    reference = aligned_reference(session, log, reference_path)
    passed = LogPass.of(log, config)  # the samples read once for both
    result = replay(log, config, reference, passed)
    for warning in result.warnings:
        session.note(f"{log.path}: warning: {warning}")
    swept = None
    if sweep_windows is not None:
        swept = sweep(log, config, sweep_windows, reference, passed)
    return result, swept
