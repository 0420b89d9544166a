"""RMC (and GGA) sentences of a native log -> `Fixes`, in file order.

The fixes are the epochs: a sample belongs to the fix that follows it in the file
(METHOD.md section 9), so a fix that does not come after the one before it
cannot be placed and is refused here, with the reason. Whether a fix the
receiver calls valid is plausible is decided later, by every format's rules
(assemble.py). The field access is pynmea2's own typing, with its table looked
up once (`typed`): at 86 400 fixes a day, `msg.name` costs more than the answer.
"""

from __future__ import annotations

import datetime as dt
import math

import numpy as np
import pynmea2

from gpsg_viz.logs.model import Fixes
from gpsg_viz.units import KMH_PER_KNOT


class FixBuilder:
    """Collects RMC fixes, turning UTC date + time into seconds since the first fix."""

    def __init__(self) -> None:
        self.utc: list[dt.datetime] = []
        self.valid: list[bool] = []
        self.speed_kmh: list[float] = []
        self.course_deg: list[float] = []
        self.lat_deg: list[float] = []
        self.lon_deg: list[float] = []
        self.line: list[int] = []
        self.alt_m: list[float] = []
        self._gga_alt: dict[dt.time, float] = {}  # altitude by UTC time, GGA seen before its RMC
        self._last_date: dt.date | None = None
        self._dates: dict[str, object] = {}  # raw ddmmyy -> msg.datestamp (strptime is slow)

    def add(self, msg: pynmea2.RMC, line_no: int) -> str | None:
        """Add one RMC sentence; return a reason when it cannot be placed in time."""
        time_of_day, status, mode, lat, lat_side, lon, lon_side, knots, course, raw_date = typed(
            msg.data, _RMC_PLAN
        )
        if not isinstance(time_of_day, dt.time):
            return "RMC without a valid UTC time"
        time_of_day = time_of_day.replace(tzinfo=None)  # UTC; naive, like self.utc
        datestamp = self._dates.get(raw_date, self._dates)
        if datestamp is self._dates:  # not seen yet
            if len(self._dates) > 1000:
                self._dates.clear()
            datestamp = self._dates[raw_date] = typed(msg.data, _DATE_PLAN)[0]
        date = datestamp if isinstance(datestamp, dt.date) else None
        if date is None:
            date = self._last_date or dt.date(2000, 1, 1)
            if self.utc and time_of_day < self.utc[-1].time():
                date += dt.timedelta(days=1)  # midnight rollover without a date field
        self._last_date = date
        utc = dt.datetime.combine(date, time_of_day)
        if self.utc and utc <= self.utc[-1]:
            return f"fix at {utc.isoformat()} does not come after the previous fix"
        valid = status == "A" and mode != "N"  # as the receiver says: see assemble.py
        self.utc.append(utc)
        self.valid.append(valid)
        self.line.append(line_no)
        if valid:
            course_deg = _as_float(course)
            self.speed_kmh.append(_as_float(knots) * KMH_PER_KNOT)
            self.course_deg.append(course_deg if 0 <= course_deg <= 360 else math.nan)
            self.lat_deg.append(_coordinate(lat, lat_side, "N", "S"))
            self.lon_deg.append(_coordinate(lon, lon_side, "E", "W"))
            self.alt_m.append(self._gga_alt.pop(time_of_day, math.nan))
        else:
            for column in (self.speed_kmh, self.course_deg, self.lat_deg, self.lon_deg, self.alt_m):
                column.append(math.nan)
        if len(self._gga_alt) > 16:  # GGA sentences without their RMC: do not let them pile up
            self._gga_alt.clear()
        return None

    def add_altitude(self, msg: pynmea2.GGA) -> None:
        """GGA altitude for the fix of the same UTC time (the GGA may come before its RMC)."""
        time_of_day, quality, altitude = typed(msg.data, _GGA_PLAN)
        altitude = _as_float(altitude)
        if not isinstance(time_of_day, dt.time) or not quality or not math.isfinite(altitude):
            return
        time_of_day = time_of_day.replace(tzinfo=None)
        if self.utc and self.utc[-1].time() == time_of_day:
            if self.valid[-1]:
                self.alt_m[-1] = altitude
        else:
            self._gga_alt[time_of_day] = altitude

    def build(self) -> Fixes:
        t0 = self.utc[0] if self.utc else None
        time_s = np.array([(u - t0).total_seconds() for u in self.utc], dtype=np.float64)
        return Fixes(
            time_s=time_s,
            valid=np.array(self.valid, dtype=bool),
            speed_kmh=np.array(self.speed_kmh, dtype=np.float64),
            course_deg=np.array(self.course_deg, dtype=np.float64),
            lat_deg=np.array(self.lat_deg, dtype=np.float64),
            lon_deg=np.array(self.lon_deg, dtype=np.float64),
            line=np.array(self.line, dtype=np.int64),
            alt_m=np.array(self.alt_m, dtype=np.float64)
            if any(math.isfinite(a) for a in self.alt_m)
            else None,
        )


def _as_float(value: object) -> float:
    if isinstance(value, float | int):
        return float(value)
    return math.nan


def field_plan(cls: type[pynmea2.NMEASentence], names: tuple[str, ...]) -> tuple:
    """(index in `msg.data`, pynmea2's converter or None) for each declared field name."""
    plan = []
    for name in names:
        index = cls.name_to_idx[name]
        field = cls.fields[index]
        plan.append((index, field[2] if len(field) >= 3 else None))
    return tuple(plan)


def typed(data: list[str], plan: tuple) -> list[object]:
    """`msg.<name>` for each field of `plan`, typed exactly as pynmea2 types it.

    The body of pynmea2's `NMEASentence.__getattr__` (1.19, pinned), with the
    field table looked up once at import (`field_plan`): a plain `msg.name`
    first fails the normal attribute lookup (raising and catching an
    AttributeError) before pynmea2 answers, which at 86 400 fixes a day costs
    more than the answer.
    """
    size = len(data)
    values: list[object] = []
    for index, convert in plan:
        value: object = data[index] if index < size else ""
        if convert is not None:
            if value == "":
                value = None
            else:
                try:  # noqa: SIM105 (suppress() is slower, and this runs per fix)
                    value = convert(value)
                except Exception:
                    pass  # pynmea2 then returns the text as it is
        values.append(value)
    return values


# RMC fields the fixes use, in the order `FixBuilder.add` unpacks them; the date
# last and untyped (its raw text keys a cache: strptime is slow), then typed alone
_RMC_NAMES = (
    "timestamp",
    "status",
    "mode_indicator",
    "lat",
    "lat_dir",
    "lon",
    "lon_dir",
    "spd_over_grnd",
    "true_course",
)
_RMC_PLAN = (*field_plan(pynmea2.RMC, _RMC_NAMES), (pynmea2.RMC.name_to_idx["datestamp"], None))
_DATE_PLAN = field_plan(pynmea2.RMC, ("datestamp",))
_GGA_PLAN = field_plan(pynmea2.GGA, ("timestamp", "gps_qual", "altitude"))


def _coordinate(value: object, side: object, plus: str, minus: str) -> float:
    """pynmea2's `LatLonFix.latitude` / `.longitude` as a float, NaN where it is not a number."""
    try:
        degrees = pynmea2.nmea_utils.dm_to_sd(value)
    except (ValueError, TypeError):
        return math.nan
    return float(+degrees if side == plus else -degrees if side == minus else 0.0)
