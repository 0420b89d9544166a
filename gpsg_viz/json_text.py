"""The JSON documents' text: indented by structure, one line per record.

`json.dumps(..., indent=2)` puts every number of a list on its own line and runs in
Python: a long sweep's document was a sizeable share of `compare --json`
(benchmarks/bench_sweep.py), and its window pairs took four lines each. Here objects are indented,
a list of numbers or strings is one line, and a list of records (objects or lists whose
members hold scalars, or lists or objects of scalars) is one record per line, each
written by the json module's C encoder. The text parses to the same value.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

INDENT = "  "


def dumps(value: Any, default: Callable[[Any], Any] | None = None) -> str:
    """`value` as JSON text (NaN as `NaN`, as the json module writes it)."""
    one_line = json.JSONEncoder(separators=(", ", ": "), default=default).encode
    return _text(value, "", one_line)


def _text(value: Any, pad: str, one_line: Callable[[Any], str]) -> str:
    inner = pad + INDENT
    if isinstance(value, dict) and value:
        members = [f"{_key(k, one_line)}: {_text(v, inner, one_line)}" for k, v in value.items()]
        return _block("{", members, inner, pad, "}")
    if isinstance(value, (list, tuple)) and value:
        if all(_is_scalar(item) for item in value):
            return one_line(value)
        if all(_is_scalar(item) or _is_record(item) for item in value):
            return _block("[", [one_line(item) for item in value], inner, pad, "]")
        return _block("[", [_text(item, inner, one_line) for item in value], inner, pad, "]")
    return one_line(value)


def _block(opening: str, members: list[str], inner: str, pad: str, closing: str) -> str:
    """Members one a line, indented by `inner`, the closing bracket back at `pad`."""
    return opening + "\n" + inner + (",\n" + inner).join(members) + "\n" + pad + closing


def _key(key: Any, one_line: Callable[[Any], str]) -> str:
    """A member's name as the json module writes it (a number or true as a string)."""
    return one_line({key: None})[1 : -len(": null}")]


_CONTAINERS = (dict, list, tuple)


def _is_scalar(value: Any) -> bool:
    return not isinstance(value, _CONTAINERS)


def _is_record(value: Any) -> bool:
    """A container of scalars and of containers of scalars: one line reads well."""
    for member in value.values() if isinstance(value, dict) else value:
        if isinstance(member, _CONTAINERS):
            for inner in member.values() if isinstance(member, dict) else member:
                if isinstance(inner, _CONTAINERS):
                    return False
    return True
