"""Times of a CSV export's rows: numbers in their unit, ISO-8601, or a wall clock.

The first value that parses decides the kind for the whole column. Numbers keep
their own unit; text times become microseconds since 1970 (exact integers in
float64), so that the origin is subtracted exactly later.
"""

from __future__ import annotations

import datetime as dt
import math
import re
from collections.abc import Callable

# time-of-day strings, tried in order on the first time value (after numbers and ISO-8601)
WALL_CLOCK_FORMATS = (
    "%d-%b-%Y %H:%M:%S.%f",  # iPhone exports: 24-May-2019 18:11:23.018
    "%d-%b-%Y %H:%M:%S",
    "%Y-%m-%d %H:%M:%S.%f %z",  # SensorLog: 2019-05-24 18:11:23.018 -0500
    "%Y-%m-%d %H:%M:%S %z",
    "%Y/%m/%d %H:%M:%S.%f",
    "%Y/%m/%d %H:%M:%S",
    "%m/%d/%Y %H:%M:%S.%f",  # US order first: 05/24/2019
    "%m/%d/%Y %H:%M:%S",
    "%d/%m/%Y %H:%M:%S.%f",
    "%d/%m/%Y %H:%M:%S",
    "%d.%m.%Y %H:%M:%S.%f",
    "%d.%m.%Y %H:%M:%S",
    "%H:%M:%S.%f",  # time of day only: midnight rollover detected
    "%H:%M:%S",
)
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
_TIME_OF_DAY_RE = re.compile(r"(\d{1,2}):(\d{2}):(\d{2})(?:[.,](\d{1,9}))?")
EPOCH = dt.datetime(1970, 1, 1)
_ONE_US = dt.timedelta(microseconds=1)
_US = 1e-6  # text times are parsed to microseconds (exact integers in float64)
_DAY_US = 86_400_000_000.0


class TimeParser:
    """Time fields -> numbers of `scale` seconds; the first value that parses fixes the kind.

    Numbers keep their own unit (scale 1e-3 for ms, ...); text times become
    microseconds since 1970, so that the origin is subtracted exactly later.
    """

    def __init__(self, forced: str | None, unit_hint: str | None):
        self.kind: str | None = None  # "number", "iso" or a strptime format
        self.scale = _US
        self.unit_hint = unit_hint
        self.forced = forced
        self._parse: Callable[[str], float | None] | None = None
        self._day_offset = 0.0
        self._previous: float | None = None
        if forced is not None:
            if forced in TIME_UNITS:
                self.kind, self.scale = "number", TIME_UNITS[forced]
                self._parse = self._number
            elif forced == "iso":
                self.kind, self._parse = "iso", _iso_micros
            else:
                self.kind, self._parse = forced, _strptime_parser(forced)

    def describe(self) -> str:
        if self.kind == "number":
            unit = next(u for u, s in TIME_UNITS.items() if s == self.scale)
            how = "option" if self.forced else ("header" if self.unit_hint else "magnitude")
            return f"number in {unit} (unit from {how})"
        if self.kind == "iso":
            return "ISO-8601"
        return f"wall clock {self.kind}"

    def __call__(self, text: str) -> float | None:
        if self._parse is None and not self._decide(text):
            return None
        value = self._parse(text)  # type: ignore[misc]
        if value is None:
            return None
        if self.kind in ("%H:%M:%S.%f", "%H:%M:%S"):  # no date: count midnights
            value += self._day_offset
            if self._previous is not None and value < self._previous - _DAY_US / 2:
                self._day_offset += _DAY_US
                value += _DAY_US
            self._previous = value
        return value

    def _decide(self, text: str) -> bool:
        try:
            number = float(text)
        except ValueError:
            number = None
        if number is not None:
            if not math.isfinite(number):
                return False
            if self.unit_hint is not None:
                unit = self.unit_hint
            else:
                magnitude = abs(number)
                unit = (
                    "ns"
                    if magnitude >= 1e17
                    else "us"
                    if magnitude >= 1e14
                    else "ms"
                    if magnitude >= 1e11
                    else "s"
                )
            self.kind, self.scale, self._parse = "number", TIME_UNITS[unit], self._number
            return True
        if _iso_micros(text) is not None:
            self.kind, self._parse = "iso", _iso_micros
            return True
        for fmt in WALL_CLOCK_FORMATS:
            try:
                dt.datetime.strptime(text, fmt)
            except ValueError:
                continue
            self.kind, self._parse = fmt, _strptime_parser(fmt)
            return True
        return False

    def _number(self, text: str) -> float | None:
        try:
            value = float(text)
        except ValueError:
            return None
        return value if math.isfinite(value) else None


def _micros(moment: dt.datetime) -> float:
    """Microseconds since 1970 of a datetime; naive ones are taken as UTC (only differences
    matter)."""
    if moment.tzinfo is not None:
        moment = moment.astimezone(dt.UTC).replace(tzinfo=None)
    return float((moment - EPOCH) // _ONE_US)


def _iso_micros(text: str) -> float | None:
    if len(text) < 8 or not text[:4].isdigit():
        return None
    try:
        return _micros(dt.datetime.fromisoformat(text))
    except (ValueError, OverflowError):
        return None


def _strptime_parser(fmt: str) -> Callable[[str], float | None]:
    """A parser for `fmt`; for `<date> %H:%M:%S[.%f]` the date part is parsed once per day."""
    date_fmt, _, tod_fmt = fmt.rpartition(" ")
    if fmt in ("%H:%M:%S.%f", "%H:%M:%S"):
        date_fmt, tod_fmt = "", fmt
    if tod_fmt not in ("%H:%M:%S.%f", "%H:%M:%S") or "%z" in fmt:

        def generic(text: str) -> float | None:
            try:
                return _micros(dt.datetime.strptime(text, fmt))
            except (ValueError, OverflowError):
                return None

        return generic
    days: dict[str, float | None] = {}

    def fast(text: str) -> float | None:
        date_text, _, tod = text.rpartition(" ")
        if bool(date_text) != bool(date_fmt):
            return None
        match = _TIME_OF_DAY_RE.fullmatch(tod)  # a fraction is optional either way
        if match is None:
            return None
        hours, minutes, seconds = int(match.group(1)), int(match.group(2)), int(match.group(3))
        if hours > 23 or minutes > 59 or seconds > 61:
            return None
        if date_text not in days:
            if len(days) > 4096:
                days.clear()
            try:
                days[date_text] = _micros(dt.datetime.strptime(date_text, date_fmt))
            except (ValueError, OverflowError):
                days[date_text] = None
        day = days[date_text] if date_fmt else 0.0
        if day is None:
            return None
        value = day + ((hours * 60 + minutes) * 60 + seconds) * 1_000_000
        fraction = match.group(4)
        if fraction:
            digits = len(fraction)
            value += (
                int(fraction) * 10 ** (6 - digits)
                if digits <= 6
                else int(fraction) / 10 ** (digits - 6)
            )
        return value

    return fast
