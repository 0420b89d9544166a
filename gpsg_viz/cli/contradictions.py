"""Options that contradict the input or themselves, and would be obeyed: a warning each.

Each is one line on stderr, for a run that goes ahead as asked, since the option may be
right: a unit option against the unit the CSV header names (the option wins, so speeds
would be 3.6 times off if it is wrong), an output whose name says another format than is
written, a static bias no accelerometer at rest shows (half a g or more).
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

from gpsg_viz.logs import Log
from gpsg_viz.logs.csv.columns import normalize, speed_unit_of_name
from gpsg_viz.logs.csv.unit_names import accel_unit_name, speed_unit_name
from gpsg_viz.logs.options import ReaderOptions

MAX_BIAS_G = 0.5  # a static bias beyond this is a unit slip (m/s^2, or counts of 1 g)
# the reader's metadata names each column it read: role='header name', ...
_COLUMN_RE = re.compile(r"(\w+)=('(?:[^'\\]|\\.)*'|\"(?:[^\"\\]|\\.)*\")")


def header_columns(log: Log) -> dict[str, str]:
    """role -> header name of the columns a CSV log was read from (empty for other formats)."""
    text = log.metadata.get("columns", "")
    return {role: ast.literal_eval(name) for role, name in _COLUMN_RE.findall(text)}


def header_units(log: Log) -> dict[str, tuple[str, str]]:
    """What the header says of the speed and accelerometer units: option name -> (unit, the
    header name saying it), for those it names."""
    columns = header_columns(log)
    said: dict[str, tuple[str, str]] = {}
    if "speed" in columns:
        key, suffix = normalize(columns["speed"])
        unit = (speed_unit_name(suffix) if suffix else None) or speed_unit_of_name(key)
        if unit is not None:
            said["--speed-unit"] = (unit, columns["speed"])
    if "ax" in columns:
        key, suffix = normalize(columns["ax"])
        implied = "g" if key.startswith("gf") else None  # gFx: in g, as the reader takes it
        unit = (accel_unit_name(suffix) if suffix else None) or implied
        if unit is not None:
            said["--accel-unit"] = (unit, columns["ax"])
    return said


def unit_warnings(log: Log, options: ReaderOptions) -> list[str]:
    """A unit option that is not the unit the header names: one line each."""
    given = {"--speed-unit": options.speed_unit, "--accel-unit": options.accel_unit}
    lines = []
    for option, (unit, header) in header_units(log).items():
        mine = given[option]
        if mine is not None and mine != unit:
            what = "speeds" if option == "--speed-unit" else "accelerations"
            lines.append(
                f"{log.path}: warning: {option} {mine}, but the header {header!r} says {unit}: "
                f"{what} are read as {mine}"
            )
    return lines


def bias_warning(log: Log, bias_counts: float | None) -> str | None:
    """A --bias of half a g or more at this log's scale: one line, or None."""
    if bias_counts is None or not log.counts_per_g:
        return None
    bias_g = abs(bias_counts) / log.counts_per_g
    if bias_g < MAX_BIAS_G:
        return None
    return (
        f"{log.path}: warning: --bias {bias_counts:g} is {bias_g:.2g} g at this log's "
        f"{log.counts_per_g:g} counts per g; a static bias is a small part of a g"
    )


def suffix_warning(option: str, path: Path | None, suffixes: tuple[str, ...], what: str) -> str:
    """An output named with another extension than what is written there: one line, or ""."""
    if path is None or str(path) == "-" or path.suffix.lower() in suffixes:
        return ""
    return (
        f"gpsg-viz: warning: {option} {path} is written as {what} ({'/'.join(suffixes)}), "
        "whatever its name says"
    )
