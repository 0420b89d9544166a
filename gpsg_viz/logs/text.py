"""Lines and fields of the text logs (csv_export, gnsslogger): read safely, one at a time."""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import BinaryIO

from gpsg_viz.errors import ConfigError
from gpsg_viz.units import GRAVITY_MS2

# no accelerometer in a car reads 100 g: a larger value is corrupt. MAX_ACCEL is in
# m/s^2, so it holds for a value in either unit as read; a value in g is held to
# MAX_ACCEL_G once the unit is known
MAX_ACCEL_G = 100.0
MAX_ACCEL = MAX_ACCEL_G * GRAVITY_MS2
MAX_LINE_BYTES = 64 * 1024  # a longer line is measured and skipped, never held


def iter_lines(
    handle: BinaryIO, max_bytes: int = MAX_LINE_BYTES
) -> Iterator[tuple[int, bytes | None]]:
    """(1-based line number, line without its line end) for every line of a binary file.

    Reads one line at a time. A line longer than `max_bytes` is skipped without
    being held and yielded as (line number, None).
    """
    line_no = 0
    while raw := handle.readline(max_bytes + 1):
        line_no += 1
        if len(raw) > max_bytes and not raw.endswith(b"\n"):
            while raw and not raw.endswith(b"\n"):  # the rest of the over-long line
                raw = handle.readline(max_bytes + 1)
            yield line_no, None
            continue
        yield line_no, raw.rstrip(b"\r\n")


def parse_number(text: str) -> float | None:
    """A finite float from a field (surrounding spaces allowed), else None (empty, text, NaN)."""
    try:
        value = float(text)
    except (ValueError, OverflowError):
        return None
    return value if math.isfinite(value) else None


def parse_optional(text: str) -> tuple[float | None, bool]:
    """(value, bad) of an optional field: empty, NaN -> (None, False); no number -> (None, True)."""
    if not text:
        return None, False
    try:
        value = float(text)
    except (ValueError, OverflowError):
        return None, True
    return (value if math.isfinite(value) else None), False


def check_counts_per_g(counts_per_g: float) -> float:
    """The `counts_per_g` option as a positive finite float (ConfigError otherwise)."""
    try:
        value = float(counts_per_g)
    except (TypeError, ValueError):
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise ConfigError(f"counts_per_g must be a positive number, not {counts_per_g!r}")
    return value
