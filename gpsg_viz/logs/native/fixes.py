"""RMC (and GGA) sentences of a native log -> `Fixes`, in file order.

The fixes are the epochs: a sample belongs to the fix that follows it in the file
(METHOD.md section 9), so the fixes must come in time order, and a fix whose time
cannot be (a date years off) must not stretch the log: `FixBuilder.build` keeps
the fixes whose times agree with the others (timeline.py) and refuses the rest,
with the reason; the samples of a refused fix join the next fix kept. Whether a
fix the receiver calls valid is plausible is decided later, by every format's
rules (assemble.py). The field access is pynmea2's own typing, with its table looked
up once (`typed`): at 86 400 fixes a day, `msg.name` costs more than the answer.

`FixBuilder.add` takes one pynmea2 sentence: the reference. `FixBuilder.add_parsed`
takes the plain RMC lines of a block that fast_rmc.py parsed at once, and leaves
the builder as `add` would have, line after line. Times are kept as integer
microseconds since 1970-01-01 (UTC, naive): what a `datetime` holds, without an
object per fix.
"""

from __future__ import annotations

import datetime as dt
import math
from dataclasses import dataclass

import numpy as np
import pynmea2

from gpsg_viz.logs.model import Diagnostic, Fixes
from gpsg_viz.logs.timeline import far_from_main, far_reason, increasing
from gpsg_viz.units import KMH_PER_KNOT

DAY_US = 86_400_000_000  # microseconds in a day
EPOCH_ORDINAL = dt.date(1970, 1, 1).toordinal()  # day 0 of the fixes' times
_HALF_DAY_US = DAY_US // 2
_UNDATED = dt.date(2000, 1, 1)  # the date of fixes before the log's first date, until it comes
_EPOCH = dt.datetime(1970, 1, 1)


@dataclass(frozen=True)
class ParsedFixes:
    """A block's plain RMC lines, parsed at once (fast_rmc.py): what `FixBuilder.add` takes.

    Each has a date and a time that can be; speed, course and position are NaN
    where the fix is not valid, as `add` leaves them.
    """

    rows: np.ndarray  # (k,) int64: row of each line in its block, increasing
    utc_us: np.ndarray  # (k,) int64: microseconds since 1970-01-01 UTC
    valid: np.ndarray  # (k,) bool: status A and mode not N
    speed_kmh: np.ndarray  # (k,) float64
    course_deg: np.ndarray  # (k,) float64, NaN outside 0-360
    lat_deg: np.ndarray  # (k,) float64
    lon_deg: np.ndarray  # (k,) float64

    @classmethod
    def empty(cls) -> ParsedFixes:
        none = np.zeros(0)
        return cls(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0, bool), *[none] * 4)


class FixBuilder:
    """Collects RMC fixes, turning UTC date + time into seconds since the first fix."""

    def __init__(self) -> None:
        self.utc_us: list[int] = []  # microseconds since 1970-01-01 UTC, naive
        self.valid: list[bool] = []
        self.speed_kmh: list[float] = []
        self.course_deg: list[float] = []
        self.lat_deg: list[float] = []
        self.lon_deg: list[float] = []
        self.line: list[int] = []
        self.alt_m: list[float] = []
        self._gga_alt: dict[int, float] = {}  # altitude by UTC time of day (us), GGA before RMC
        self._last_date: dt.date | None = None
        self._undated = 0  # the first fixes, read before any RMC with a date
        self._dates_seen = False
        self._dates: dict[str, object] = {}  # raw ddmmyy -> msg.datestamp (strptime is slow)

    def __len__(self) -> int:
        return len(self.utc_us)

    def add(self, msg: pynmea2.RMC, line_no: int) -> str | None:
        """Add one RMC sentence; return a reason when it cannot be placed in time."""
        time_of_day, status, mode, lat, lat_side, lon, lon_side, knots, course, raw_date = typed(
            msg.data, _RMC_PLAN
        )
        if not isinstance(time_of_day, dt.time):
            return "RMC without a valid UTC time"
        time_of_day = time_of_day.replace(tzinfo=None)  # UTC; naive, like self.utc_us
        datestamp = self._dates.get(raw_date, self._dates)
        if datestamp is self._dates:  # not seen yet
            if len(self._dates) > 1000:
                self._dates.clear()
            datestamp = self._dates[raw_date] = typed(msg.data, _DATE_PLAN)[0]
        date = datestamp if isinstance(datestamp, dt.date) else None
        if date is None:
            date = self._last_date or _UNDATED
            if self.utc_us and _seconds(time_of_day) < _seconds_of_day(self.utc_us[-1]) - 43_200:
                date += dt.timedelta(days=1)  # midnight rollover without a date field
            if not self._dates_seen:
                self._undated = len(self.utc_us) + 1  # dated once the log's first date comes
        else:
            self._dates_seen = True
        self._last_date = date
        time_us = _time_us(time_of_day)
        valid = status == "A" and mode != "N"  # as the receiver says: see assemble.py
        self.utc_us.append((date.toordinal() - EPOCH_ORDINAL) * DAY_US + time_us)
        self.valid.append(valid)
        self.line.append(line_no)
        if valid:
            course_deg = _as_float(course)
            self.speed_kmh.append(_as_float(knots) * KMH_PER_KNOT)
            self.course_deg.append(course_deg if 0 <= course_deg <= 360 else math.nan)
            self.lat_deg.append(_coordinate(lat, lat_side, "N", "S"))
            self.lon_deg.append(_coordinate(lon, lon_side, "E", "W"))
            self.alt_m.append(self._gga_alt.pop(time_us, math.nan))
        else:
            for column in (self.speed_kmh, self.course_deg, self.lat_deg, self.lon_deg, self.alt_m):
                column.append(math.nan)
        if len(self._gga_alt) > 16:  # GGA sentences without their RMC: do not let them pile up
            self._gga_alt.clear()
        return None

    def add_parsed(self, parsed: ParsedFixes, lo: int, hi: int, first_line: int) -> None:
        """Add fixes lo..hi-1 of `parsed`, as `add` adds their sentences one after another.

        `first_line`: the 1-based line number of the block's row 0.

        Each has a date, so none is undated and none rolls over midnight; only a GGA
        altitude read before its RMC (rare) is looked up fix by fix.
        """
        if hi <= lo:
            return
        utc_us = parsed.utc_us[lo:hi]
        valid = parsed.valid[lo:hi]
        alt_m = [math.nan] * (hi - lo)
        if self._gga_alt:
            for j, (time_us, fix_valid) in enumerate(
                zip((utc_us % DAY_US).tolist(), valid.tolist(), strict=True)
            ):
                if fix_valid:
                    alt_m[j] = self._gga_alt.pop(time_us, math.nan)
                if len(self._gga_alt) > 16:
                    self._gga_alt.clear()
                if not self._gga_alt:
                    break
        self._dates_seen = True
        self._last_date = dt.date.fromordinal(EPOCH_ORDINAL + int(utc_us[-1]) // DAY_US)
        self.utc_us.extend(utc_us.tolist())
        self.valid.extend(valid.tolist())
        self.line.extend((parsed.rows[lo:hi] + first_line).tolist())
        self.speed_kmh.extend(parsed.speed_kmh[lo:hi].tolist())
        self.course_deg.extend(parsed.course_deg[lo:hi].tolist())
        self.lat_deg.extend(parsed.lat_deg[lo:hi].tolist())
        self.lon_deg.extend(parsed.lon_deg[lo:hi].tolist())
        self.alt_m.extend(alt_m)

    def add_altitude(self, msg: pynmea2.GGA) -> None:
        """GGA altitude for the fix of the same UTC time (the GGA may come before its RMC)."""
        time_of_day, quality, altitude = typed(msg.data, _GGA_PLAN)
        altitude = _as_float(altitude)
        if not isinstance(time_of_day, dt.time) or not quality or not math.isfinite(altitude):
            return
        time_us = _time_us(time_of_day)
        if self.utc_us and self.utc_us[-1] % DAY_US == time_us:
            if self.valid[-1]:
                self.alt_m[-1] = altitude
        else:
            self._gga_alt[time_us] = altitude

    def build(self, diagnostics: list[Diagnostic]) -> tuple[Fixes, np.ndarray | None]:
        """The fixes whose times can be, in file order, and where the samples go.

        A fix is refused (a Diagnostic) when its time is more than MAX_FIX_GAP_S
        from the log's main group of fixes, or when it is not in the longest run
        of fixes whose times increase in file order (timeline.py). Returns the
        Fixes kept, times from the first, and per epoch as read (number of fixes
        read before a sample, 0..n) the epoch it becomes: the fixes kept before
        it (None when every fix is kept).
        """
        utc = self._dated()
        time_s = _seconds_since(utc)
        keep = np.ones(time_s.size, dtype=bool)
        reasons: dict[int, str] = {}
        while True:  # each pass refuses a fix or ends: refusing one may leave another apart
            index = np.flatnonzero(keep)
            offset = far_from_main(time_s[index])
            far = offset != 0
            for i, off in zip(index[far].tolist(), offset[far].tolist(), strict=True):
                reasons[i] = far_reason(off, _isoformat(int(utc[i])))
            index = index[offset == 0]
            order = increasing(time_s[index])
            if index.size == np.count_nonzero(keep) and order.all():
                break
            # the latest time kept before each fix says which way a refused one is wrong
            latest = np.maximum.accumulate(np.where(order, time_s[index], -math.inf))
            latest = np.concatenate(([-math.inf], latest[:-1]))
            for j in np.flatnonzero(~order).tolist():
                i = int(index[j])
                at = _isoformat(int(utc[i]))
                if time_s[i] <= latest[j]:
                    reasons[i] = f"fix does not come after the previous fix (at {at})"
                else:
                    reasons[i] = f"fix is later than the fixes after it (at {at})"
            keep[:] = False
            keep[index[order]] = True
        for i in sorted(reasons):
            diagnostics.append(Diagnostic(self.line[i], reasons[i]))
        epochs = None if keep.all() else np.concatenate(([0], np.cumsum(keep))).astype(np.int64)
        kept = np.flatnonzero(keep)
        # from the first kept, as exactly as from the first
        time_s = _seconds_since(utc[kept]) if kept.size and kept[0] != 0 else time_s[kept]
        alt_m = np.array(self.alt_m, dtype=np.float64)[kept]
        return (
            Fixes(
                time_s=time_s,
                valid=np.array(self.valid, dtype=bool)[kept],
                speed_kmh=np.array(self.speed_kmh, dtype=np.float64)[kept],
                course_deg=np.array(self.course_deg, dtype=np.float64)[kept],
                lat_deg=np.array(self.lat_deg, dtype=np.float64)[kept],
                lon_deg=np.array(self.lon_deg, dtype=np.float64)[kept],
                line=np.array(self.line, dtype=np.int64)[kept],
                alt_m=alt_m if np.isfinite(alt_m).any() else None,
            ),
            epochs,
        )

    def _dated(self) -> np.ndarray:
        """The fixes' UTC times (us), those read before the log's first date given that date.

        A receiver sends its first RMC sentences before it knows the date (an empty
        field): they take the date of the first that has one, so that they sit just
        before it rather than years before (the date assumed until then is _UNDATED).
        """
        utc = np.array(self.utc_us, dtype=np.int64)
        n = self._undated
        if n == 0 or n >= utc.size:
            return utc
        first_dated = int(utc[n])
        shift = (first_dated // DAY_US + EPOCH_ORDINAL - _UNDATED.toordinal()) * DAY_US
        last_undated = int(utc[n - 1]) + shift
        if last_undated - first_dated > _HALF_DAY_US:
            shift -= DAY_US  # the date changed at midnight between them
        elif first_dated - last_undated > _HALF_DAY_US:
            shift += DAY_US
        utc[:n] += shift
        return utc


def _seconds(time_of_day: dt.time) -> int:
    """Whole seconds since midnight."""
    return time_of_day.hour * 3600 + time_of_day.minute * 60 + time_of_day.second


def _time_us(time_of_day: dt.time) -> int:
    """Microseconds since midnight."""
    return _seconds(time_of_day) * 1_000_000 + time_of_day.microsecond


def _seconds_of_day(utc_us: int) -> int:
    """Whole seconds since midnight of a time in microseconds since 1970-01-01."""
    return (utc_us % DAY_US) // 1_000_000


def _isoformat(utc_us: int) -> str:
    """`datetime.isoformat()` of a time in microseconds since 1970-01-01."""
    return (_EPOCH + dt.timedelta(microseconds=utc_us)).isoformat()


def _seconds_since(utc_us: np.ndarray) -> np.ndarray:
    """Seconds of each time since the first (float64, exact to the microsecond over years).

    The difference in whole microseconds, then one division: the float that
    `timedelta.total_seconds()` gives, which divides the same integer.
    """
    if not utc_us.size:
        return np.zeros(0)
    return (utc_us - utc_us[0]).astype(np.float64) / 1e6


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
