"""Barometer readings of the text readers -> a `Barometer` on the fixes' timeline.

A reader gathers the readings as the log gives them (`BaroReadings`: time in
the reader's units, value, line) and `build_log` places them once the first
fix is known (`place_barometer`):

- a pressure becomes a height by the standard atmosphere,
  h = BARO_HEIGHT_SCALE_M * (1 - (p / p0) ** BARO_EXPONENT), with p0 the first
  valid pressure: the height's origin is arbitrary anyway, only changes
  matter. Its unit is the header's, else guessed by magnitude (`pressure_unit`).
- readings are put in time order; a pressure outside PRESSURE_RANGE_KPA, a
  relative altitude beyond MAX_RELATIVE_HEIGHT_M or a height more than
  MAX_HEIGHT_STEP_M from the last one kept is skipped with a Diagnostic (no
  car climbs that fast between two readings);
- phone exports hold the barometer's last value on every row (the sensor
  updates at about 1 Hz, the rows come at 25 Hz): a reading is kept only where
  the value changes, and at most one per MIN_BARO_INTERVAL_S (a sensor that
  really reports faster is thinned, its change kept at the first row after).
"""

from __future__ import annotations

from array import array
from dataclasses import dataclass, field

import numpy as np

from gpsg_viz.logs.model import Barometer, Diagnostic
from gpsg_viz.units import BARO_EXPONENT, BARO_HEIGHT_SCALE_M, KPA_PER_PRESSURE_UNIT

RELATIVE_ALTITUDE = "relative altitude"
PRESSURE = "pressure"
PRESSURE_RANGE_KPA = (30.0, 110.0)  # from high mountain passes to the lowest depressions
MAX_RELATIVE_HEIGHT_M = 10_000.0  # from where the altimeter started: more is corrupt
MAX_HEIGHT_STEP_M = 50.0  # between consecutive readings: more is a corrupt value
MIN_BARO_INTERVAL_S = 0.5  # at most one reading kept per this time
# a bare pressure's magnitude -> its unit: ~100 kPa, ~1000 hPa, ~100000 Pa
_HPA_ABOVE, _PA_ABOVE = 200.0, 10_000.0


def pressure_height_m(pressure_kpa: np.ndarray, p0_kpa: float) -> np.ndarray:
    """Height above the level of pressure `p0_kpa`, m, by the standard atmosphere."""
    ratio = np.asarray(pressure_kpa, dtype=np.float64) / p0_kpa
    return BARO_HEIGHT_SCALE_M * (1.0 - ratio**BARO_EXPONENT)


def pressure_unit(values: np.ndarray) -> str:
    """The unit of pressures given without one, by their median's magnitude."""
    median = float(np.median(values)) if values.size else 100.0
    if median > _PA_ABOVE:
        return "Pa"
    return "hPa" if median > _HPA_ABOVE else "kPa"


@dataclass
class BaroReadings:
    """The barometer readings of one log as read: heights or pressures, in `unit`.

    `source` is RELATIVE_ALTITUDE or PRESSURE; `unit` the unit as read: for a
    pressure a KPA_PER_PRESSURE_UNIT name or None to guess it, for a height
    "m" or "ft" with `factor` its metres per unit; `how` says where the unit
    came from (header, column name, ...), for the metadata.
    """

    source: str
    column: str  # the column it was read from, for the metadata
    unit: str | None = None
    factor: float = 1.0
    how: str = ""
    time: array = field(default_factory=lambda: array("d"))
    value: array = field(default_factory=lambda: array("d"))
    line: array = field(default_factory=lambda: array("q"))

    def add(self, time: float, value: float, line: int) -> None:
        self.time.append(time)
        self.value.append(value)
        self.line.append(line)

    def __len__(self) -> int:
        return len(self.line)


def place_barometer(
    readings: BaroReadings | None,
    fix_span: tuple[float, float],
    time_scale: float,
    max_outside_s: float,
    diagnostics: list[Diagnostic],
    metadata: dict[str, str],
) -> Barometer | None:
    """The readings as a `Barometer` in seconds since the first fix.

    `fix_span` is the (first, last) fix time in the reader's units, `time_scale`
    seconds each; readings more than `max_outside_s` outside it have a corrupt
    time (as the samples, assemble.py) and are skipped. Adds the Diagnostics of
    the readings skipped and a `barometer` metadata entry; None when no reading
    is left.
    """
    if readings is None or not len(readings):
        return None
    time = np.frombuffer(readings.time, dtype=np.float64)
    value = np.frombuffer(readings.value, dtype=np.float64) * readings.factor
    line = np.frombuffer(readings.line, dtype=np.int64)
    first, last = fix_span
    margin = max_outside_s / time_scale
    far = ~((time >= first - margin) & (time <= last + margin))
    for i in np.flatnonzero(far).tolist():
        diagnostics.append(
            Diagnostic(int(line[i]), f"{readings.source} reading far outside the fixes: not used")
        )
    time, value, line = time[~far], value[~far], line[~far]
    order = np.argsort(time, kind="stable")
    time, value, line = time[order], value[order], line[order]
    how = readings.how
    if readings.source == PRESSURE:
        unit = readings.unit or pressure_unit(value)
        if readings.unit is None:
            how = "guessed by magnitude"
        kpa = value * KPA_PER_PRESSURE_UNIT[unit]
        low, high = PRESSURE_RANGE_KPA
        bad = ~((kpa >= low) & (kpa <= high))
        for i in np.flatnonzero(bad).tolist():
            diagnostics.append(
                Diagnostic(
                    int(line[i]),
                    f"pressure is out of range ({readings.column!r}: {value[i]:g} {unit}; "
                    f"{low:g}-{high:g} kPa): not used",
                )
            )
        time, kpa, line = time[~bad], kpa[~bad], line[~bad]
        if not kpa.size:
            return None
        height = pressure_height_m(kpa, float(kpa[0]))
        described = f"pressure {readings.column!r} (in {unit}, {how}), p0 {kpa[0]:g} kPa"
    else:
        bad = ~(np.abs(value) <= MAX_RELATIVE_HEIGHT_M)
        for i in np.flatnonzero(bad).tolist():
            diagnostics.append(
                Diagnostic(
                    int(line[i]),
                    f"relative altitude is out of range ({readings.column!r}: {value[i]:g} m; "
                    f"within {MAX_RELATIVE_HEIGHT_M:g} m): not used",
                )
            )
        time, height, line = time[~bad], value[~bad], line[~bad]
        described = f"relative altitude {readings.column!r} (in {readings.unit}, {how})"
    # from the first fix: at an absolute time of 9e18 (a clock gone wrong), adding
    # MIN_BARO_INTERVAL_S changes nothing and every reading was kept
    time_s = (time - first) * time_scale
    keep = _kept(time_s, height, line, readings.source, diagnostics)
    if not keep.size:
        return None
    time_s = time_s[keep]
    metadata["barometer"] = f"{described}: {keep.size} of {len(readings)} readings kept"
    return Barometer(time_s=time_s, height_m=height[keep], source=readings.source)


def _kept(
    time_s: np.ndarray,
    height_m: np.ndarray,
    line: np.ndarray,
    source: str,
    diagnostics: list[Diagnostic],
) -> np.ndarray:
    """Indices of the readings kept: value changes, MIN_BARO_INTERVAL_S apart, no jumps.

    Walks the runs of equal values (about one a second in a phone export), not the rows.
    """
    if not height_m.size:
        return np.empty(0, dtype=np.int64)
    starts = np.flatnonzero(np.concatenate(([True], height_m[1:] != height_m[:-1])))
    ends = np.append(starts[1:], height_m.size)
    kept: list[int] = []
    last_t, last_h = -np.inf, np.nan
    for start, end in zip(starts.tolist(), ends.tolist(), strict=True):
        h = float(height_m[start])
        if kept and h == last_h:
            continue  # back to the value kept after a reading within the interval
        if kept and abs(h - last_h) > MAX_HEIGHT_STEP_M:
            for i in range(start, end):
                diagnostics.append(
                    Diagnostic(
                        int(line[i]),
                        f"{source} jumps {h - last_h:+.4g} m from the reading before "
                        f"(more than {MAX_HEIGHT_STEP_M:g} m): not used",
                    )
                )
            continue
        i = start + int(np.searchsorted(time_s[start:end], last_t + MIN_BARO_INTERVAL_S))
        if i < end:
            kept.append(i)
            last_t, last_h = float(time_s[i]), h
    return np.asarray(kept, dtype=np.int64)
