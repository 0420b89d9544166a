"""The fault vocabulary shared by the contract fuzz suite and the reader soak.

Imported by tests/test_contract_fuzz.py and benchmarks/fuzz_readers.py, so the
long soak mutates inputs exactly as the suite does.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Sequence
from typing import Protocol

import numpy as np


class Chooser(Protocol):
    """The randomness a fault draws on: hypothesis's `draw` in the suite, a seeded
    random.Random in the soak (`chooser_of_rng`), so both mutate alike."""

    def integer(self, low: int, high: int) -> int: ...  # low..high, both included

    def pick(self, options: Sequence): ...


class _RandomChooser:
    def __init__(self, rng) -> None:
        self.rng = rng

    def integer(self, low: int, high: int) -> int:
        return self.rng.randint(low, high)

    def pick(self, options: Sequence):
        return options[self.rng.randrange(len(options))]


def chooser_of_rng(rng) -> Chooser:
    return _RandomChooser(rng)


KINDS = (
    "cut",
    "flip",
    "garbage",
    "nul",
    "non_utf8",
    "huge_line",
    "swap",
    "duplicate",
    "delete",
    "crlf",
    "number",
    "date",
    "huge_counts",
    "cut_lines",
    "clock",
    "empty",
)
NON_UTF8 = (
    b"\xff\xfe",
    b"\xc3\x28",  # a lead byte without its continuation
    b"\xed\xa0\x80",  # an encoded surrogate
    b"\x80\x81\xbf",  # lone continuation bytes
    b"caf\xe9",  # latin-1
    "Füße, 東京".encode("utf-16"),  # NUL bytes and a BOM too
    b"\xf8\x88\x80\x80\x80",  # a 5-byte form
    b"\xe2\x82",  # cut mid-character
)
SET_BYTES = b'\n\r,*$-.09eE:;\t" #'  # bytes that mean something to one of the formats
EXTREMES = (  # what a field's number becomes under the "number" fault
    b"0", b"-1", b"-0", b"1e308", b"-1e308", b"1e999", b"nan", b"inf", b"-inf", b"1e-320",
    b"99999999999999999999", b"-9223372036854775809", b"4294967296", b"32768", b"-32769",
    b"0.000001", b"", b"1_0", b"0x10", b" 7 ", b"\xd9\xa3",  # Arabic-Indic digit three
)  # fmt: skip
NUMBER = re.compile(rb"-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?")


def with_checksum(line: bytes) -> bytes:
    """An NMEA line `$...*hh` with its checksum made right again (so the line is read)."""
    star = line.rfind(b"*")
    if not line.startswith(b"$") or star < 0:
        return line
    checksum = 0
    for byte in line[1:star]:
        checksum ^= byte
    return line[:star] + b"*%02X" % checksum + line[star + 3 :]


def damage(original: bytes, rng, inserts: tuple[bytes, ...], max_cut: int = 200) -> bytes:
    """1-40 random byte flips, cuts of up to `max_cut` bytes, and insertions from `inserts`."""
    data = bytearray(original)
    for _ in range(rng.randint(1, 40)):
        at = rng.randrange(len(data))
        choice = rng.random()
        if choice < 0.4:
            data[at] = rng.randrange(256)
        elif choice < 0.7:
            del data[at : at + rng.randint(1, max_cut)]
        else:
            data[at:at] = rng.choice(inserts)
    return bytes(data)


# ---- faults of the fixes' dates, the counts, the logs' ends and their clocks -------------------
# Each takes the bytes of a log of any of the formats (native, CSV export, GnssLogger) and
# returns them changed, or unchanged where the log has nothing of the kind.

YEAR_S = 365.25 * 86400
HUGE_COUNTS = (  # beyond 100 g at 64 counts per g, up to far beyond int64
    b"6401", b"-6401", b"6500", b"100000", b"2147483648", b"9223372036854775807",
    b"-9223372036854775808", b"100000000000000000000000",
)  # fmt: skip
HUGE_ACCEL = (b"100.5", b"-150", b"981", b"1000", b"-5000.25", b"1e6", b"1e30")  # g or m/s^2
CLOCK_EXTREMES = (
    b"-1e308", b"1e308", b"0", b"-1", b"1", b"4.9e-324", b"1e19", b"-1e19",
    b"9223372036854775807", b"-9223372036854775808", b"99999999999999999999999",
)  # fmt: skip
_RMC = re.compile(rb"^\$..RMC,")
_IPHONE_DATE = re.compile(rb"^(\d{2})-([A-Z][a-z]{2})-(\d{4}) ")
_GNSS_TIME = {b"unixtimemillis": 1e-3, b"utctimemillis": 1e-3, b"elapsedrealtimenanos": 1e-9}


def _kind_of(data: bytes) -> str:
    head = data[:65536]
    if re.search(rb"^# ?Fix,", head, re.MULTILINE):
        return "gnsslogger"  # before the NMEA test: its NMEA rows hold RMC sentences
    return "native" if b"RMC," in head and b"$" in head else "csv"


def _rows(ch: Chooser, candidates: list[int]) -> list[int]:
    """One of the candidate lines, the first, the last, every k-th, or all from one on."""
    if not candidates:
        return []
    how = ch.pick(("one", "first", "last", "every", "rest"))
    if how == "first":
        return candidates[:1]
    if how == "last":
        return candidates[-1:]
    at = ch.integer(0, len(candidates) - 1)
    if how == "every":
        return candidates[at :: ch.integer(2, 20)]
    return candidates[at:] if how == "rest" else [candidates[at]]


def _gnss_columns(lines: list[bytes], names: Sequence[bytes]) -> dict[bytes, list[int]]:
    """Per GnssLogger row type: the field positions of these columns (row type at 0)."""
    return {row: [i for i, _ in found] for row, found in _gnss_named(lines, names).items()}


def _gnss_named(lines: list[bytes], names: Sequence[bytes]) -> dict[bytes, list[tuple[int, bytes]]]:
    """Per GnssLogger row type: (field position, lower-case name) of these columns."""
    found: dict[bytes, list[tuple[int, bytes]]] = {}
    for line in lines:
        if line.startswith(b"#") and b"," in line:
            head = [f.strip().lower() for f in line.lstrip(b"# ").rstrip(b"\r\n").split(b",")]
            found[head[0]] = [(i, name) for i, name in enumerate(head) if name in names]
    return found


def _set_field(line: bytes, index: int, value: bytes) -> bytes:
    """Field `index` of a comma-separated line set to `value`; an NMEA checksum made right."""
    text = line.rstrip(b"\r\n")
    fields = text.split(b",")
    if index >= len(fields):
        return line
    star = fields[index].find(b"*")
    fields[index] = value + (fields[index][star:] if star >= 0 else b"")
    return with_checksum(b",".join(fields) + line[len(text) :])


def _shifted(text: bytes, seconds: float, scale: float) -> bytes:
    try:
        return b"%d" % round(float(text) + seconds / scale)
    except (ValueError, OverflowError):
        return text


def date_fault(data: bytes, ch: Chooser) -> bytes:
    """A fix's date made empty, years or days off, or jumping from one fix on."""
    lines = data.splitlines(keepends=True)
    kind = _kind_of(data)
    if kind == "native":
        rmc = [i for i, line in enumerate(lines) if _RMC.match(line)]
        how = ch.pick(("empty", "years", "days", "months"))
        k = ch.integer(1, 30)
        for i in _rows(ch, rmc):
            fields = lines[i].split(b",")
            date = fields[9] if len(fields) > 9 else b""
            if how == "empty" or len(date) != 6 or not date.isdigit():
                new = b""
            else:
                dd, mm, yy = int(date[:2]), int(date[2:4]), int(date[4:])
                if how == "years":
                    yy = (yy + k) % 100
                elif how == "days":
                    dd = 1 + (dd - 1 + k) % 28
                else:
                    mm = 1 + (mm - 1 + k) % 12
                new = b"%02d%02d%02d" % (dd, mm, yy)
            lines[i] = _set_field(lines[i], 9, new)
        return b"".join(lines)
    if kind == "csv":
        dated = [i for i, line in enumerate(lines) if _IPHONE_DATE.match(line)]
        how = ch.pick(("empty", "years", "days"))
        k = ch.integer(1, 30)
        for i in _rows(ch, dated):
            match = _IPHONE_DATE.match(lines[i])
            day, month, year = int(match.group(1)), match.group(2), int(match.group(3))
            if how == "empty":
                lines[i] = lines[i][match.end() :].partition(b",")[1:]  # the time field empty
                lines[i] = b"".join(lines[i])
                continue
            if how == "years":
                year = max(1, year + ch.pick((k, -k)))
            else:
                day = 1 + (day - 1 + k) % 28
            lines[i] = b"%02d-%s-%04d " % (day, month, year) + lines[i][match.end() :]
        return b"".join(lines)
    fix = _gnss_named(lines, tuple(_GNSS_TIME)).get(b"fix", [])
    rows = [i for i, line in enumerate(lines) if line.startswith(b"Fix,")]
    if not fix or not rows:
        return data
    column, name = ch.pick(fix)
    scale = _GNSS_TIME[name]
    offset_s = ch.pick((1, -1)) * ch.pick((86400.0, 30 * 86400.0, YEAR_S, 12 * YEAR_S))
    for i in _rows(ch, rows):
        fields = lines[i].split(b",")
        if column < len(fields):
            lines[i] = _set_field(lines[i], column, _shifted(fields[column], offset_s, scale))
    return b"".join(lines)


def huge_counts_fault(data: bytes, ch: Chooser) -> bytes:
    """Accelerometer values beyond 100 g: native counts, CSV g, GnssLogger m/s^2."""
    lines = data.splitlines(keepends=True)
    kind = _kind_of(data)
    if kind == "native":
        rows = [i for i, line in enumerate(lines) if line.startswith(b"$PGACC,")]
        value, axis = ch.pick(HUGE_COUNTS), ch.integer(1, 3)
        for i in _rows(ch, rows):
            lines[i] = _set_field(lines[i], axis, value)
        return b"".join(lines)
    value = ch.pick(HUGE_ACCEL)
    if kind == "csv":
        if not lines:
            return data
        header = [f.strip().lower() for f in lines[0].split(b",")]
        axes = [i for i, name in enumerate(header) if re.fullmatch(rb"accel[xyz]\(g\)", name)]
        if not axes:
            return data
        axis = ch.pick(axes)
        for i in _rows(ch, list(range(1, len(lines)))):
            lines[i] = _set_field(lines[i], axis, value)
        return b"".join(lines)
    names = tuple(
        b"%s%smps2" % (part, a) for part in (b"uncalaccel", b"bias") for a in b"x y z".split()
    )
    columns = _gnss_columns(lines, names).get(b"uncalaccel", [])
    rows = [i for i, line in enumerate(lines) if line.startswith(b"UncalAccel,")]
    if not columns or not rows:
        return data
    axis = ch.pick(columns)
    for i in _rows(ch, rows):
        lines[i] = _set_field(lines[i], axis, value)
    return b"".join(lines)


def cut_lines_fault(data: bytes, ch: Chooser) -> bytes:
    """The log cut after some whole lines, or inside the next one (a partial last row)."""
    lines = data.splitlines(keepends=True)
    if not lines:
        return data
    n = ch.integer(0, len(lines) - 1)
    out = b"".join(lines[:n])
    if ch.pick((False, True)):
        out += lines[n][: ch.integer(0, len(lines[n]))]
    return out


def clock_fault(data: bytes, ch: Chooser) -> bytes:
    """A time field made extreme: GnssLogger elapsedRealtimeNanos or UTC milliseconds, a
    native `$PGACC` tick or RMC time of day, a CSV export's time."""
    lines = data.splitlines(keepends=True)
    kind = _kind_of(data)
    value = ch.pick(CLOCK_EXTREMES)
    if kind == "native":
        if ch.pick((False, True)):
            rows = [i for i, line in enumerate(lines) if line.startswith(b"$PGACC,")]
            index = 4
        else:
            rows = [i for i, line in enumerate(lines) if _RMC.match(line)]
            index = 1
            value = ch.pick((b"000000.00", b"235959.99", b"999999.00", b"", value))
        for i in _rows(ch, rows):
            lines[i] = _set_field(lines[i], index, value)
        return b"".join(lines)
    if kind == "csv":
        text = ch.pick((value, b"01-Jan-0001 00:00:00.000", b"31-Dec-9999 23:59:59.999"))
        for i in _rows(ch, list(range(1, len(lines)))):
            lines[i] = _set_field(lines[i], 0, text)
        return b"".join(lines)
    columns = _gnss_columns(lines, tuple(_GNSS_TIME))
    row_type = ch.pick((b"fix", b"uncalaccel", b"pressure"))
    prefix = {b"fix": b"Fix,", b"uncalaccel": b"UncalAccel,", b"pressure": b"Pressure,"}[row_type]
    if not columns.get(row_type):
        return data
    column = ch.pick(columns[row_type])
    rows = [i for i, line in enumerate(lines) if line.startswith(prefix)]
    for i in _rows(ch, rows):
        lines[i] = _set_field(lines[i], column, value)
    return b"".join(lines)


TIME_FAULTS: dict[str, Callable[[bytes, Chooser], bytes]] = {
    "date": date_fault,
    "huge_counts": huge_counts_fault,
    "cut_lines": cut_lines_fault,
    "clock": clock_fault,
}


def broken_invariant(log) -> str | None:
    """What is wrong with a Log a reader accepted, or None (the suite and the soak).

    Fix times finite, from 0, increasing and never more than timeline.MAX_FIX_GAP_S
    apart (one corrupt date makes no years-long log); valid fixes with a speed;
    samples finite, within 100 g, in epochs 0..len(fixes) in order; a barometer's
    times and heights of one length, finite, increasing.
    """
    from gpsg_viz.logs.barometer import MIN_BARO_INTERVAL_S
    from gpsg_viz.logs.text import MAX_ACCEL_G
    from gpsg_viz.logs.timeline import MAX_FIX_GAP_S

    t = np.asarray(log.fixes.time_s)
    n = len(log.fixes)
    if n == 0 or len(log.accel) == 0:
        return "accepted with no fix or no sample"
    if not np.all(np.isfinite(t)) or t[0] != 0 or np.any(np.diff(t) <= 0):
        return "fix times not finite, not from 0 or not strictly increasing"
    if np.any(np.diff(t) > MAX_FIX_GAP_S):
        return f"fixes more than {MAX_FIX_GAP_S:g} s apart: a time that cannot be was kept"
    valid = np.asarray(log.fixes.valid, dtype=bool)
    speed = np.asarray(log.fixes.speed_kmh)[valid]
    if not np.all(np.isfinite(speed)) or np.any(speed < 0):
        return "a valid fix has a non-finite or negative speed"
    counts = np.asarray(log.accel.counts)
    if not np.all(np.isfinite(counts)) or not np.all(np.isfinite(log.accel.time_s)):
        return "sample counts or times not finite"
    if not (math.isfinite(log.counts_per_g) and log.counts_per_g > 0):
        return "counts_per_g not a positive number"
    if np.abs(counts).max() > MAX_ACCEL_G * log.counts_per_g * (1 + 1e-12):
        return f"a sample beyond {MAX_ACCEL_G:g} g was kept"
    epoch = np.asarray(log.accel.epoch)
    if epoch.min() < 0 or epoch.max() > n or np.any(np.diff(epoch) < 0):
        return "sample epochs outside 0..len(fixes) or not in order"
    baro = log.barometer
    if baro is not None:
        if not len(baro) or baro.time_s.shape != baro.height_m.shape:
            return "barometer empty, or its times and heights of different lengths"
        if not (np.isfinite(baro.time_s).all() and np.isfinite(baro.height_m).all()):
            return "barometer times or heights not finite"
        if np.any(np.diff(baro.time_s) < MIN_BARO_INTERVAL_S - 1e-9):
            return f"barometer readings less than {MIN_BARO_INTERVAL_S:g} s apart"
        if baro.source not in ("relative altitude", "pressure"):
            return f"barometer of an unknown source {baro.source!r}"
    return None
