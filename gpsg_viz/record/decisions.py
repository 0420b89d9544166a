"""One line per least-squares turn, under /events/ls: the turn is found once on the
uncorrected integration, so its line is written once, with each method's virtual SOG
in it, instead of once per method."""

from __future__ import annotations

from gpsg_viz.method.base import Event
from gpsg_viz.pipeline.replay import Replay
from gpsg_viz.record import paths
from gpsg_viz.record.writer import Writer

_WHERE = "epoch %d, t=%.1f s"


def turn_line(
    departure_kmh: float,
    limit_kmh: float,
    points: int,
    epoch: int,
    time_s: float,
    predictions: dict[str, Event],
) -> str:
    """The numbers first (departure, reference, each method's virtual SOG), then the rule."""
    head = f"r_k {departure_kmh:+.2f} km/h (|r_k| >= {limit_kmh:g}) after {points} points"
    where = _WHERE % (epoch, time_s)
    if not predictions:
        return f"{head}: LS turn, GPS seen, no prediction ({where})"
    events = list(predictions.values())
    picks = {(e.reference_epoch, round(e.reference_distance_counts, 6)) for e in events}
    if len(picks) == 1:
        e = events[0]
        reference = (
            f"window distance {e.reference_distance_counts:.2f} counts "
            f"(reference epoch {e.reference_epoch})"
        )
    else:
        reference = ", ".join(
            f"{name} window distance {e.reference_distance_counts:.2f} counts "
            f"(reference epoch {e.reference_epoch})"
            for name, e in predictions.items()
        )
    sogs = ", ".join(
        f"{name} {e.speed_after_kmh:.2f} (offset {e.offset_kmh:+.2f})"
        for name, e in predictions.items()
    )
    return f"{head}, {reference}, virtual SOG km/h: {sogs} (LS predicted point; {where})"


def record_ls_turns(w: Writer, replay: Replay) -> None:
    """Every LS turn once: DEBUG where GPS was seen (no prediction), INFO inside an outage."""
    ls = replay.ls
    if not ls.turns:
        return
    by_epoch: dict[int, dict[str, Event]] = {}
    for name, result in replay.methods.items():
        for event in result.trace.events:
            if event.kind == "prediction" and "LS" in event.rules:
                by_epoch.setdefault(event.epoch, {})[name] = event
    limit = replay.config.predictor.min_departure_kmh
    time_s = replay.inputs.time_s
    rows, texts, levels = [], [], []
    for k in ls.turns:
        points = int(k - ls.set_start[k - 1]) if k > 0 else 0
        predictions = by_epoch.get(k, {})
        departure = float(ls.departure_kmh[k])
        rows.append(k)
        texts.append(
            "[ls] " + turn_line(departure, limit, points, k, float(time_s[k]), predictions)
        )
        levels.append("INFO" if predictions else "DEBUG")
    w.epoch_text(paths.LS_EVENTS, rows, texts, levels)
