"""The stages `replay` and `compare` share once the log is read: check, replay, sweep."""

from __future__ import annotations

from gpsg_viz.config import ReplayConfig
from gpsg_viz.errors import ConfigError
from gpsg_viz.logs import Log

from .output import Session


def windows(log: Log, config: ReplayConfig, swept: tuple[float, float] | None) -> list | None:
    """Check the configuration against the log before any work; the sweep's outage windows."""
    from gpsg_viz.method.replay import check_config
    from gpsg_viz.method.sweep import sweep_windows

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


def replay_and_sweep(session: Session, log: Log, config: ReplayConfig, sweep_windows: list | None):
    """The replay (its warnings noted) and, with windows, the sweep over them."""
    from gpsg_viz.method.replay import replay
    from gpsg_viz.method.sweep import sweep

    result = replay(log, config)
    for warning in result.warnings:
        session.note(f"{log.path}: warning: {warning}")
    sweep_result = sweep(log, config, sweep_windows) if sweep_windows is not None else None
    return result, sweep_result
