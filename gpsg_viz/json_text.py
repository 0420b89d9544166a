"""The JSON documents' text: indented by structure, one line per record.

`json.dumps(..., indent=2)` puts every number of a list on its own line and runs in
Python: a long sweep's document was a sizeable share of `compare --json`
(benchmarks/bench_sweep.py), and its window pairs took four lines each. Here objects are indented,
a list of numbers or strings is one line, and a list of records (objects or lists whose
members hold scalars, or lists or objects of scalars) is one record per line, each
written by the json module's C encoder. The text parses to the same value. A list of
records may come already written (`Lines`), one line each, and is laid out the same.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

INDENT = "  "


@dataclass(frozen=True)
class Lines:
    """A list of records already written, each its one-line text: `dumps` lays them out as
    it would the records themselves (a long sweep's are written from columns at once)."""

    lines: list[str]


def dumps(value: Any, default: Callable[[Any], Any] | None = None) -> str:
    """`value` as JSON text (NaN as `NaN`, as the json module writes it)."""
    out: list[str] = []
    _write(value, "", _one_line(default), out)
    return "".join(out)


def _one_line(default: Callable[[Any], Any] | None) -> Callable[[Any], str]:
    """The json module's one-line text of a value, its C encoder made once: `encode` makes
    one per call, and a long sweep's document has one call per window and method."""
    encoder = json.JSONEncoder(separators=(", ", ": "), default=default)
    make = getattr(json.encoder, "c_make_encoder", None)
    if make is None:  # (no C accelerator: the module's own way)
        return encoder.encode
    # encode's own arguments for these settings: circular check, ASCII, no indent, NaN allowed
    chunks = make(
        {},
        encoder.default,
        json.encoder.encode_basestring_ascii,
        None,
        encoder.key_separator,
        encoder.item_separator,
        False,
        False,
        True,
    )

    def one_line(value: Any) -> str:
        return "".join(chunks(value, 0))

    return one_line


def _write(value: Any, pad: str, one_line: Callable[[Any], str], out: list[str]) -> None:
    """Append the text of `value` (its first line at `pad`'s depth) to `out`: the pieces are
    joined once, at the end, where a text per block copied a long sweep's tens of MB once
    for every block around its outages."""
    inner = pad + INDENT
    if isinstance(value, Lines):
        out.append(_block("[", value.lines, inner, pad, "]") if value.lines else "[]")
    elif isinstance(value, dict) and value:
        out.append("{")
        for i, (k, v) in enumerate(value.items()):
            out.append(("\n" if i == 0 else ",\n") + inner + _key(k, one_line) + ": ")
            _write(v, inner, one_line, out)
        out.append("\n" + pad + "}")
    elif isinstance(value, (list, tuple)) and value:
        if _scalars(value):
            out.append(one_line(value))
        elif all(_is_scalar(item) or _is_record(item) for item in value):
            out.append(_block("[", [one_line(item) for item in value], inner, pad, "]"))
        else:
            out.append("[")
            for i, item in enumerate(value):
                out.append(("\n" if i == 0 else ",\n") + inner)
                _write(item, inner, one_line, out)
            out.append("\n" + pad + "]")
    else:
        out.append(one_line(value))


def _block(opening: str, members: list[str], inner: str, pad: str, closing: str) -> str:
    """Members one a line, indented by `inner`, the closing bracket back at `pad`."""
    return "".join((opening, "\n", inner, (",\n" + inner).join(members), "\n", pad, closing))


def _key(key: Any, one_line: Callable[[Any], str]) -> str:
    """A member's name as the json module writes it (a number or true as a string)."""
    return one_line({key: None})[1 : -len(": null}")]


_CONTAINERS = (dict, list, tuple)
_PLAIN = frozenset((float, int, str, bool, type(None)))  # no container, by their type alone


def _is_scalar(value: Any) -> bool:
    return not isinstance(value, _CONTAINERS)


def _scalars(values: Any) -> bool:
    """Whether no member is a container (their types compared at once where they are plain)."""
    return _PLAIN.issuperset(map(type, values)) or all(map(_is_scalar, values))


def _is_record(value: Any) -> bool:
    """A container of scalars and of containers of scalars: one line reads well."""
    for member in value.values() if isinstance(value, dict) else value:
        inner = member.values() if isinstance(member, dict) else member
        if isinstance(member, _CONTAINERS) and not _scalars(inner):
            return False
    return True
