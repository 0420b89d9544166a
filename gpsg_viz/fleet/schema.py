"""The shape a cached per-log result must have before a later run builds rows from it.

A per-log JSON under DIR/logs may have been edited, truncated or written by hand; merge
and worst index into it without looking (a missing `methods` would be a KeyError, a
string where a score belongs an Arrow error), so every field they read is checked here
first. A problem is one line naming the field (`methods.kf.summary.mean_end_abs_kmh`).
"""

from __future__ import annotations

from typing import Any

SUMMARY_NUMBERS = ("mean_end_abs_kmh", "worst_end_abs_kmh", "mean_rmse_kmh")
SUMMARY_MARKS = (
    "mean_speed_error_at_kmh",
    "worst_speed_error_at_kmh",
    "mean_drift_at_m",
    "worst_drift_at_m",
)
META_TYPES: dict[str, tuple[type, ...]] = {
    "key": (str,),
    "source": (str,),
    "configuration": (str,),
    "version": (str,),
    "status": (str,),
    "message": (str,),
    "sha256": (str,),
    "log_format": (str,),
    "windows": (int,),
}


class Unusable(ValueError):
    """What is wrong with a cached result, as one line."""


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _number(value: Any, where: str) -> None:
    if value is not None and not _is_number(value):
        raise Unusable(f"{where}: a number expected, found {_shown(value)}")


def _mapping(value: Any, where: str) -> dict:
    if not isinstance(value, dict):
        raise Unusable(f"{where}: an object expected, found {_shown(value)}")
    return value


def _list(value: Any, where: str) -> list:
    if not isinstance(value, list):
        raise Unusable(f"{where}: a list expected, found {_shown(value)}")
    return value


def _text(value: Any, where: str) -> str:
    if not isinstance(value, str):
        raise Unusable(f"{where}: a string expected, found {_shown(value)}")
    return value


def _shown(value: Any) -> str:
    if value is None:
        return "nothing"
    text = repr(value)
    return text if len(text) <= 40 else f"a {type(value).__name__}"


def _field(parent: dict, name: str, where: str) -> Any:
    if name not in parent:
        raise Unusable(f"{where}{name}: missing")
    return parent[name]


def check_meta(meta: Any) -> dict:
    """The meta document, or Unusable: every field the table takes, of its type."""
    meta = _mapping(meta, "meta")
    for name, kinds in META_TYPES.items():
        value = _field(meta, name, "meta.")
        if not isinstance(value, kinds) or isinstance(value, bool):
            raise Unusable(f"meta.{name}: a {kinds[0].__name__} expected, found {_shown(value)}")
    _number(_field(meta, "duration_s", "meta."), "meta.duration_s")
    _identity(meta.get("identity"))
    return meta


def _identity(identity: Any) -> None:
    """None (hash the log to know it), or what sources.source_identity gives: names to whole
    numbers or strings. Written before identities were kept, a meta has none."""
    if identity is None:
        return
    for name, value in _mapping(identity, "meta.identity").items():
        if isinstance(value, bool) or not isinstance(value, (int, str)):
            raise Unusable(
                f"meta.identity.{name}: a whole number or a string expected, found {_shown(value)}"
            )


def check_document(document: Any) -> dict:
    """The per-log document, or Unusable: what merge, worst and the report read from it."""
    document = _mapping(document, "document")
    tool = _mapping(_field(document, "tool", ""), "tool")
    _text(_field(tool, "version", "tool."), "tool.version")
    given = _mapping(_field(document, "input", ""), "input")
    _text(_field(given, "path", "input."), "input.path")
    _text(_field(given, "sha256", "input."), "input.sha256")
    _methods(_field(document, "methods", ""), "methods")
    sweep = document.get("sweep")
    if sweep is not None:
        _methods(_field(_mapping(sweep, "sweep"), "methods", "sweep."), "sweep.methods")
    for index, entry in enumerate(_list(document.get("ranking", []), "ranking")):
        where = f"ranking[{index}]"
        entry = _mapping(entry, where)
        _text(_field(entry, "method", f"{where}."), f"{where}.method")
        rank = entry.get("rank")
        if rank is not None and not (isinstance(rank, int) and not isinstance(rank, bool)):
            raise Unusable(f"{where}.rank: a whole number expected, found {_shown(rank)}")
    return document


def _methods(methods: Any, where: str) -> None:
    methods = _mapping(methods, where)
    if not methods:
        raise Unusable(f"{where}: no method")
    for name, scored in methods.items():
        at = f"{where}.{name}"
        scored = _mapping(scored, at)
        summary = _field(scored, "summary", f"{at}.")
        if summary is not None:
            _summary(_mapping(summary, f"{at}.summary"), f"{at}.summary")
        for index, outage in enumerate(_list(scored.get("outages", []), f"{at}.outages")):
            _outage(_mapping(outage, f"{at}.outages[{index}]"), f"{at}.outages[{index}]")


def _summary(summary: dict, where: str) -> None:
    count = _field(summary, "outages", f"{where}.")
    if not (isinstance(count, int) and not isinstance(count, bool)) or count < 0:
        raise Unusable(f"{where}.outages: a count expected, found {_shown(count)}")
    for name in SUMMARY_NUMBERS:
        _number(_field(summary, name, f"{where}."), f"{where}.{name}")
    for name in SUMMARY_MARKS:
        _marks(_field(summary, name, f"{where}."), f"{where}.{name}")


def _outage(outage: dict, where: str) -> None:
    _number(_field(outage, "start_s", f"{where}."), f"{where}.start_s")
    _number(_field(outage, "end_abs_kmh", f"{where}."), f"{where}.end_abs_kmh")
    marks = outage.get("speed_error_at_kmh")
    if marks is not None:
        _marks(marks, f"{where}.speed_error_at_kmh")


def _marks(marks: Any, where: str) -> None:
    for mark, value in _mapping(marks, where).items():
        _number(value, f"{where}.{mark}")
