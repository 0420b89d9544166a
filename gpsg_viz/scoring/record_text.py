"""Outage score records' JSON text, written from their columns by numpy.

A day's sweep writes some 60,000 records (a window and a method each) into its metrics
document: as dicts (`replay_report.score_records`) written by `json_text`, they took it
some 2.5 s, a third of the sweep's own work. Here each record's line is made from the columns
at once: every piece of a line (a name, a separator, a number) is a cell of bytes with a
mask of the bytes it keeps, and the lines are the kept bytes, cell after cell. The text
is that of `json_text` for the dicts: each number is `round(v, 4)` as the json module
writes it (Python's repr), None (`null`) where it is not finite; a mark is left out of
its object where it has no value.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass

import numpy as np

from gpsg_viz.json_text import Lines
from gpsg_viz.scoring.columns import ScoreColumns

SCORE_KEYS = (  # an outage's record, in this order
    "start_s",
    "duration_s",
    "start_epoch",
    "end_epoch",
    "rmse_kmh",
    "max_abs_kmh",
    "end_abs_kmh",
    "speed_error_at_kmh",
    "drift_m",
    "drift_at_m",
    "speed_error_by_s_kmh",
)
FRACTION_DIGITS = 4  # round(v, 4)
_FAST_LIMIT = 1e15  # |v| * 10^4 below this: its repr is its 4-decimal text (15 digits or fewer)
_LIMB = FRACTION_DIGITS  # digits written at once (the fraction is one such group)
_LIMB_BASE = 10**_LIMB
_NULL = b"null"


@dataclass(frozen=True)
class Cells:
    """Text pieces of `rows` rows, `width` bytes each (...: any leading shape): `chars`
    the bytes, `keep` those written (uint8 and bool arrays of one shape)."""

    chars: np.ndarray
    keep: np.ndarray


def score_lines(columns: ScoreColumns) -> Lines:
    """Each outage's record as one line of JSON, the text `json_text` makes of the dict
    `score_records` gives it."""
    c = columns
    n = len(c)
    if not n:
        return Lines([])
    drift = np.where(c.has_drift, c.drift_m, np.nan)
    cells = [
        _literal('{"start_s": ', n),
        number_cells(c.start_s),
        _literal(', "duration_s": ', n),
        number_cells(c.duration_s),
        _literal(', "start_epoch": ', n),
        integer_cells(c.start_epoch),
        _literal(', "end_epoch": ', n),
        integer_cells(c.end_epoch),
        _literal(', "rmse_kmh": ', n),
        number_cells(c.rmse_kmh),
        _literal(', "max_abs_kmh": ', n),
        number_cells(c.max_abs_kmh),
        _literal(', "end_abs_kmh": ', n),
        number_cells(c.end_abs_kmh),
        _literal(', "speed_error_at_kmh": {', n),
        _mark_cells(c.marks_s, c.speed_error_at_kmh),
        _literal('}, "drift_m": ', n),
        number_cells(drift),
        _literal(', "drift_at_m": {', n),
        _mark_cells(c.marks_s, c.drift_at_m),
        _literal('}, "speed_error_by_s_kmh": [', n),
        _second_cells(c.seconds, c.speed_error_by_s_kmh),
        _literal("]}", n),
    ]
    return Lines(_lines(cells))


def number_cells(values: np.ndarray, prefix: bytes = b"") -> Cells:
    """The JSON text of round(v, 4) for each value (any shape), `null` where not finite;
    `prefix` is written before each, not kept (its caller keeps it where it belongs).

    round(v, 4) is the double nearest to k / 10^4 (k = rint(v * 10^4), where that is
    certain: `replay_report._numbers`; here v * 10^4 must lie |v| * 10^4 * 2^-50 from a
    half, more than its 4 ulp), and below 10^15 / 10^4 its repr is k's digits with the
    point four from the right, the fraction's trailing zeros dropped down to one digit;
    the few others (near a half, huge) are written by Python."""
    values = np.asarray(values, dtype=np.float64)
    flat = values.ravel()
    with np.errstate(over="ignore", invalid="ignore"):
        scaled = flat * 10.0**FRACTION_DIGITS
        whole = np.rint(scaled)
        size = np.abs(scaled)
        sure = (0.5 - np.abs(scaled - whole) > size * 2.0**-50) & (size < _FAST_LIMIT)
    magnitude = np.where(sure, np.abs(whole), 0.0).astype(np.int64)
    text = _digit_text(magnitude, FRACTION_DIGITS, len(prefix) + 1)
    text.sign[:] = np.signbit(whole) & sure
    unknown = np.flatnonzero(~np.isfinite(flat))
    if unknown.size:
        text = text.written(unknown, _NULL)
    unsure = np.flatnonzero(~sure & np.isfinite(flat))
    for row in unsure.tolist():
        text = text.written(np.array([row]), repr(round(float(flat[row]), 4)).encode())
    return text.cells(values.shape, prefix)


def integer_cells(values: np.ndarray) -> Cells:
    """The JSON text of each integer (int64, any shape)."""
    values = np.asarray(values, dtype=np.int64)
    flat = values.ravel()
    text = _digit_text(np.abs(flat), 0, 1)
    text.sign[:] = flat < 0
    return text.cells(values.shape, b"")


@dataclass(frozen=True)
class _Text:
    """Numbers written one a row: each keeps `chars[start:end]`, after a minus sign in
    column `lead - 1` where `sign` holds (the columns before it: the caller's prefix)."""

    chars: np.ndarray  # (rows, width) uint8
    start: np.ndarray
    end: np.ndarray
    sign: np.ndarray  # bool
    lead: int

    def written(self, rows: np.ndarray, text: bytes) -> _Text:
        """These rows' numbers replaced by `text`, right-aligned (the rows widened after
        the sign where it is longer than they are)."""
        chars, start, end, lead = self.chars, self.start, self.end, self.lead
        extra = len(text) - (chars.shape[1] - lead)
        if extra > 0:
            gap = np.zeros((chars.shape[0], extra), dtype=np.uint8)
            chars = np.concatenate([chars[:, :lead], gap, chars[:, lead:]], axis=1)
            start, end = start + extra, end + extra
        width = chars.shape[1]
        chars[rows, width - len(text) :] = np.frombuffer(text, dtype=np.uint8)
        start[rows], end[rows] = width - len(text), width
        self.sign[rows] = False
        return _Text(chars, start, end, self.sign, lead)

    def cells(self, shape: tuple[int, ...], prefix: bytes) -> Cells:
        """The numbers as cells of that leading shape, the prefix in their first columns."""
        chars = self.chars
        chars[:, : len(prefix)] = np.frombuffer(prefix, dtype=np.uint8)
        chars[:, self.lead - 1] = ord("-")
        width = chars.shape[1]
        keep = _spans(width).take(self.start * (width + 1) + self.end, axis=0)
        keep[:, self.lead - 1] = self.sign
        return Cells(chars.reshape(*shape, width), keep.reshape(*shape, width))


def _digit_text(magnitude: np.ndarray, fraction: int, lead: int) -> _Text:
    """magnitude / 10^fraction written out (magnitude >= 0, int64, one dimension): its
    integer digits (no leading zero but the units), then with `fraction` (0 or 4) a point
    and the fraction's digits, trailing zeros dropped down to one; `lead` columns before
    them (the last for a sign). The digits come four at a time from a table: a division
    per four digits, not per digit."""
    rows = magnitude.size
    most = int(magnitude.max(initial=0))
    limbs = max(1, -(-max(len(str(most)), fraction + 1) // _LIMB))
    whole_limbs = limbs - fraction // _LIMB
    width = lead + _LIMB * limbs + (1 if fraction else 0)
    chars = np.empty((rows, width), dtype=np.uint8)
    rest, fraction_limb = np.divmod(magnitude, _LIMB_BASE) if fraction else (magnitude, None)
    whole = rest
    groups = np.empty((rows, whole_limbs), dtype=np.uint32)
    for column in range(whole_limbs - 1, -1, -1):  # the least significant group last
        rest, limb = np.divmod(rest, _LIMB_BASE)
        groups[:, column] = _LIMB_DIGITS[limb]
    point = lead + _LIMB * whole_limbs
    chars[:, lead:point] = groups.view(np.uint8)
    end = np.full(rows, point, dtype=np.int64)
    if fraction_limb is not None:
        chars[:, point] = ord(".")
        chars[:, point + 1 :] = _LIMB_DIGITS[fraction_limb][:, None].view(np.uint8)
        end += 1 + _FRACTION_LENGTH[fraction_limb]
    start = point - (np.searchsorted(_POWERS_OF_TEN, whole, side="right") + 1)
    return _Text(chars, start, end, np.zeros(rows, dtype=bool), lead)


@functools.cache
def _spans(width: int) -> np.ndarray:
    """Row start * (width + 1) + end: the mask of columns start..end - 1 of `width` (a
    table: taking its rows is faster than comparing each row's columns)."""
    place = np.arange(width)
    bound = np.arange(width + 1)
    inside = (place >= bound[:, None, None]) & (place < bound[None, :, None])
    return inside.reshape(-1, width)


def _limb_tables() -> tuple[np.ndarray, np.ndarray]:
    """Per number below 10^4: its four digits (leading zeros kept) as the bytes of one
    uint32, and how many of them a fraction keeps (trailing zeros dropped, one at least)."""
    texts = [f"{k:0{_LIMB}d}" for k in range(_LIMB_BASE)]
    digits = np.frombuffer("".join(texts).encode(), dtype=np.uint32)
    length = np.array([max(1, len(text.rstrip("0"))) for text in texts], dtype=np.int64)
    return digits, length


_LIMB_DIGITS, _FRACTION_LENGTH = _limb_tables()
_POWERS_OF_TEN = 10 ** np.arange(1, 19, dtype=np.int64)  # 10 .. 10^18: digits by search


def _literal(text: str, rows: int, present: np.ndarray | None = None) -> Cells:
    """The same text on every row (where `present`, of shape (rows, ...), holds)."""
    raw = np.frombuffer(text.encode("ascii"), dtype=np.uint8)
    if present is None:
        present = np.ones(rows, dtype=bool)
    chars = np.broadcast_to(raw, (*present.shape, raw.size))
    return Cells(chars, np.broadcast_to(present[..., None], chars.shape))


def _masked(cells: Cells, present: np.ndarray) -> Cells:
    """The cells written only where `present` (their leading shape) holds."""
    return Cells(cells.chars, cells.keep & present[..., None])


def _mark_cells(marks_s: tuple[int, ...], values: np.ndarray) -> Cells:
    """The members of a mark object: `"10s": v` for each mark with a finite value, apart
    by ", " (nothing where none has one)."""
    rows = values.shape[0]
    if not marks_s:
        return _literal("", rows)
    finite = np.isfinite(values)
    before = np.cumsum(finite, axis=1) - finite  # the members written before each
    numbers = number_cells(values)
    pieces = []
    for column, mark in enumerate(marks_s):
        present = finite[:, column]
        pieces += [
            _literal(", ", rows, present & (before[:, column] > 0)),
            _literal(f"{json.dumps(f'{mark}s')}: ", rows, present),
            _masked(Cells(numbers.chars[:, column], numbers.keep[:, column]), present),
        ]
    return _row_joined(pieces)


def _second_cells(seconds: np.ndarray, values: np.ndarray) -> Cells:
    """The members of each error-by-second list: its first `seconds` values (`null` where
    there is none), apart by ", " (`seconds` at most the matrix's width, as the columns
    make it)."""
    rows, width = values.shape
    if not width:
        return _literal("", rows)
    inside = np.arange(width) < seconds[:, None]
    numbers = number_cells(values, b", ")
    keep = numbers.keep & inside[..., None]
    keep[..., :2] = (inside & (np.arange(width) > 0))[..., None]
    return Cells(numbers.chars.reshape(rows, -1), keep.reshape(rows, -1))


def _row_joined(pieces: list[Cells]) -> Cells:
    """Cells of (rows, width) side by side: one cell a row."""
    chars = np.concatenate([np.broadcast_to(p.chars, p.keep.shape) for p in pieces], axis=1)
    return Cells(chars, np.concatenate([p.keep for p in pieces], axis=1))


def _lines(cells: list[Cells]) -> list[str]:
    """The kept bytes of each row, cell after cell."""
    joined = _row_joined(cells)
    text = joined.chars[joined.keep].tobytes().decode("ascii")
    ends = np.cumsum(joined.keep.sum(axis=1)).tolist()
    return [text[start:end] for start, end in zip([0, *ends[:-1]], ends, strict=True)]
