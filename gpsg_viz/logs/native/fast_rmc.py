"""The block pass for RMC lines: a block's plain fixes parsed at once, as pynmea2 parses them.

A day's log has 86 400 RMC lines: one pynmea2 parse and one `FixBuilder.add` each was
most of what the per-line path did on a clean log. Here numpy takes, per block, every
RMC line that is plain:

- `$GPRMC,` or `$GNRMC,`, printable ASCII without blanks, one `*`, a checksum
  verified by the block pass (fast.py's "sealed"), 11 to 13 data fields (NMEA 2.x
  to 4.1), at most RMC_MAX_LINE bytes;
- a time `hhmmss` or `hhmmss.f` (1 to 6 decimals) that can be, a date `ddmmyy`
  that pynmea2's own converter takes;
- when the receiver calls the fix valid: latitude and longitude `dddmm.mmmm`
  with N/S and E/W, speed and course `digits[.digits]` or empty.

Every other RMC line is left to the per-line path (spec.py), which gives it the
reference's fix or diagnostic. Each value is computed as pynmea2 and FixBuilder.add
compute it, operation by operation: a number's digits make an integer below 2**53
and its decimals a power of ten, both exact as float64, so the one IEEE division
rounds as `float()` of the text does; `dm_to_sd`, the time's microseconds and the
km/h follow with the same float operations. The tests read logs both ways and
compare. Runs on the block pass's worker threads.
"""

from __future__ import annotations

import datetime as dt
import functools

import numpy as np
import pynmea2

from gpsg_viz.logs.native.fixes import DAY_US, EPOCH_ORDINAL, ParsedFixes
from gpsg_viz.units import KMH_PER_KNOT

RMC_MAX_LINE = 120  # longest RMC line text (without "*hh" and line end) taken here
_PREFIX_WORDS = [np.uint64(int.from_bytes(p, "little")) for p in (b"$GPRMC,", b"$GNRMC,")]
_PREFIX_BYTES = len(b"$GPRMC,")
_MIN_FIELDS, _MAX_FIELDS = 11, 13  # data fields: NMEA 2.x without the mode to 4.1
_MAX_DIGITS = 15  # digits of a number: its integer is below 2**53, exact as a float64
_POW10 = 10 ** np.arange(_MAX_DIGITS + 1, dtype=np.int64)
_POW10_U = _POW10.astype(np.uint64)
_POW10_F = np.array([10.0**k for k in range(_MAX_DIGITS + 1)])  # exact up to 1e22
_COMMA, _DOT, _STAR, _CR = b",.*\r"
_A, _N, _S, _E, _W = b"ANSEW"
# RMC data fields by index (pynmea2.RMC.fields)
_TIME, _STATUS, _LAT, _LAT_DIR, _LON, _LON_DIR, _SPEED, _COURSE, _DATE, _MODE = (
    pynmea2.RMC.name_to_idx[name]
    for name in (
        "timestamp",
        "status",
        "lat",
        "lat_dir",
        "lon",
        "lon_dir",
        "spd_over_grnd",
        "true_course",
        "datestamp",
        "mode_indicator",
    )
)
_DATESTAMP = pynmea2.RMC.fields[_DATE][2]  # pynmea2's converter: strptime "%d%m%y"


def parse(
    buf: np.ndarray,
    starts: np.ndarray,
    end: np.ndarray,
    heads: np.ndarray,
    sealed: np.ndarray,
) -> ParsedFixes:
    """The plain RMC lines of a block, parsed (the rest is the per-line path's).

    `starts` and `end` bound each line's text (without its line end), `heads` is
    its first 7 bytes as a little-endian integer, `sealed` whether its `*hh` is
    verified (fast.py). The data fields of all the lines, `*` included, are taken
    as one byte string: every field ends at a `,` or the `*`, so the fields are
    the stretches between those, and a number's digits are summed per field.
    """
    rows = np.flatnonzero(((heads == _PREFIX_WORDS[0]) | (heads == _PREFIX_WORDS[1])) & sealed)
    first = starts[rows] + _PREFIX_BYTES  # the first data field
    size = end[rows] - 2 - first  # the data fields and the "*" (sealed: the "*" is there)
    short = size <= RMC_MAX_LINE
    if not short.any():
        return ParsedFixes.empty()
    rows, first, size = rows[short], first[short], size[short]
    line_at = np.cumsum(size) - size  # where each line's fields start in `text`
    view = memoryview(buf)
    text = np.frombuffer(
        b"".join(map(view.__getitem__, map(slice, first.tolist(), (first + size).tolist()))),
        dtype=np.uint8,
    )

    # field k is text[field_start[k] : sep_at[k]]; a line's field j is field first_field + j
    sep_at = np.flatnonzero((text == _COMMA) | (text == _STAR))
    n_fields = _per_line(sep_at, line_at, size)
    odd = np.flatnonzero((text <= 0x20) | (text >= 0x7F) | (text == _STAR))
    line_ok = (n_fields >= _MIN_FIELDS) & (n_fields <= _MAX_FIELDS)
    line_ok &= _per_line(odd, line_at, size) == 1  # its "*", and no blank, control or 8-bit byte
    field_start = np.concatenate(([0], sep_at[:-1] + 1))
    field_len = sep_at - field_start
    first_field = np.cumsum(n_fields) - n_fields
    field_of = np.repeat(np.arange(sep_at.size), field_len + 1)  # a "," or "*" in its field

    digit = text - np.uint8(ord("0"))  # uint8: a byte below "0" wraps above 9
    is_digit = digit < 10
    digits_so_far = np.cumsum(is_digit, dtype=np.int64)
    at_end = digits_so_far[sep_at]
    n_digits = np.diff(at_end, prepend=0)
    after = at_end[field_of] - digits_so_far  # digits after each byte in its field
    # each field's digits as one integer: digit times its place, summed. The running sum
    # wraps around 2**64, but each field's sum is below that: their differences are exact
    place = _POW10_U[np.minimum(after, _MAX_DIGITS)]
    running = np.cumsum(np.where(is_digit, digit, 0) * place, dtype=np.uint64)[sep_at]
    integer = np.diff(running, prepend=np.uint64(0)).astype(np.int64)
    dot_at = np.flatnonzero(text == _DOT)
    n_dots = np.bincount(field_of[dot_at], minlength=sep_at.size)
    decimals = np.zeros(sep_at.size, dtype=np.int64)
    decimals[field_of[dot_at]] = after[dot_at]  # digits after the point (one point: checked)
    number = (n_digits + n_dots == field_len) & (n_digits >= 1) & (n_digits <= _MAX_DIGITS)
    number &= (n_dots == 0) | ((n_dots == 1) & (decimals >= 1) & (n_digits > decimals))
    decimals = np.where(number, decimals, 0)

    def field(j: int) -> np.ndarray:
        """Index of each line's data field j (a line without one: any, and `has` False)."""
        return np.minimum(first_field + j, sep_at.size - 1)

    def has(j: int) -> np.ndarray:
        return n_fields > j

    def one_byte(j: int, value: int) -> np.ndarray:
        k = field(j)
        return has(j) & (field_len[k] == 1) & (text[field_start[k]] == value)

    # time hhmmss[.f]: pynmea2's timestamp() takes hh, mm, ss and int(float(".f") * 1e6)
    k = field(_TIME)
    time_dec = decimals[k]
    time_ok = number[k] & (n_digits[k] - time_dec == 6) & (time_dec <= 6)
    hhmmss, fraction_digits = np.divmod(integer[k], _POW10[time_dec])
    hours, minutes, seconds = hhmmss // 10_000, hhmmss // 100 % 100, hhmmss % 100
    time_ok &= (hours < 24) & (minutes < 60) & (seconds < 60)
    micro = (fraction_digits / _POW10_F[time_dec] * 1000000).astype(np.int64)  # int(): to 0
    time_us = ((hours * 60 + minutes) * 60 + seconds) * 1_000_000 + micro

    # date ddmmyy, as pynmea2 converts it (a handful of distinct values a log)
    k = field(_DATE)
    date_ok = number[k] & (field_len[k] == 6) & (n_dots[k] == 0)
    distinct, which = np.unique(np.where(date_ok, integer[k], 0), return_inverse=True)
    day = np.array([_day_number(raw) for raw in distinct.tolist()], dtype=np.int64)[which]
    date_ok &= day != _NO_DAY

    def decimal(j: int) -> tuple[np.ndarray, np.ndarray]:
        """(float() of each line's field j, NaN where empty: what FixBuilder makes of
        pynmea2's None; which lines' field j is either)."""
        k = field(j)
        value = np.where(field_len[k] == 0, np.nan, integer[k] / _POW10_F[decimals[k]])
        return value, number[k] | (field_len[k] == 0)

    def coordinate(j: int, plus: int, minus: int) -> tuple[np.ndarray, np.ndarray]:
        """pynmea2's dm_to_sd of field j `dddmm.mmmm` (`float(d) + float(m) / 60`), signed
        by field j + 1, as FixBuilder signs it; which lines' fields are that form."""
        k = field(j)
        is_plus, is_minus = one_byte(j + 1, plus), one_byte(j + 1, minus)
        ok = number[k] & (decimals[k] >= 1) & (n_digits[k] - decimals[k] >= 3)
        degrees, minutes = np.divmod(integer[k], _POW10[np.minimum(decimals[k] + 2, _MAX_DIGITS)])
        value = degrees.astype(np.float64) + minutes / _POW10_F[decimals[k]] / 60
        return np.where(is_minus, -value, value), ok & (is_plus | is_minus)

    valid = one_byte(_STATUS, _A) & ~one_byte(_MODE, _N)
    lat_deg, lat_ok = coordinate(_LAT, _N, _S)
    lon_deg, lon_ok = coordinate(_LON, _E, _W)
    knots, speed_ok = decimal(_SPEED)
    course_deg, course_ok = decimal(_COURSE)
    course_deg = np.where((course_deg >= 0) & (course_deg <= 360), course_deg, np.nan)

    ok = line_ok & time_ok & date_ok & (~valid | (lat_ok & lon_ok & speed_ok & course_ok))
    nan = np.full(ok.size, np.nan)
    return ParsedFixes(
        rows=rows[ok],
        utc_us=(day * DAY_US + time_us)[ok],
        valid=valid[ok],
        speed_kmh=np.where(valid, knots * KMH_PER_KNOT, nan)[ok],
        course_deg=np.where(valid, course_deg, nan)[ok],
        lat_deg=np.where(valid, lat_deg, nan)[ok],
        lon_deg=np.where(valid, lon_deg, nan)[ok],
    )


def _per_line(at: np.ndarray, line_at: np.ndarray, size: np.ndarray) -> np.ndarray:
    """How many of the positions `at` (increasing) fall in each line."""
    return np.diff(np.searchsorted(at, line_at + size), prepend=0)


_NO_DAY = np.iinfo(np.int64).min


@functools.lru_cache(maxsize=1024)
def _day_number(ddmmyy: int) -> int:
    """Days since 1970-01-01 of a date field's six digits, or _NO_DAY where pynmea2
    leaves the field as text (no such date)."""
    try:
        date = _DATESTAMP(f"{ddmmyy:06d}")
    except Exception:  # what pynmea2's field typing catches
        return int(_NO_DAY)
    return date.toordinal() - EPOCH_ORDINAL if isinstance(date, dt.date) else int(_NO_DAY)
