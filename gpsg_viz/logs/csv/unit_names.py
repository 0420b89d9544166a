"""Unit names as people write them (`km/h`, `kmh`, `KPH`; `m/s^2`, `g`) -> one name each.

Both the header suffixes of a CSV export and the `--speed-unit` / `--accel-unit`
options are read through these tables, so what the option takes is what a
header may say.
"""

from __future__ import annotations

from gpsg_viz.units import KMH_PER_SPEED_UNIT

SPEED_UNITS = tuple(KMH_PER_SPEED_UNIT)  # m/s, km/h, knots, mph
ACCEL_UNITS = ("g", "m/s^2")


def speed_unit_name(unit: str) -> str | None:
    """'m/s', 'km/h', 'knots' or 'mph' for a unit as written (case, spaces ignored); else None."""
    text = unit.strip().lower().replace(" ", "")
    return _SPEED_ALIASES.get(text)


_SPEED_ALIASES = {
    "m/s": "m/s",
    "mps": "m/s",
    "ms": "m/s",
    "m/sec": "m/s",
    "meterspersecond": "m/s",
    "km/h": "km/h",
    "kmh": "km/h",
    "kph": "km/h",
    "km/hr": "km/h",
    "kmph": "km/h",
    "knots": "knots",
    "knot": "knots",
    "kn": "knots",
    "kt": "knots",
    "kts": "knots",
    "mph": "mph",
    "mi/h": "mph",
}


ACCEL_ALIASES = {u: "g" for u in ("g", "gs", "gforce")} | {
    u: "m/s^2" for u in ("m/s^2", "m/s2", "m/s²", "ms^-2", "ms-2", "m/s/s", "mps2", "ms2")
}


def accel_unit_name(unit: str) -> str | None:
    """'g' or 'm/s^2' for a unit as written (case, spaces ignored); else None."""
    return ACCEL_ALIASES.get(unit.strip().lower().replace(" ", ""))


PRESSURE_ALIASES = (
    {u: "kPa" for u in ("kpa", "kilopascal", "kilopascals")}
    | {u: "hPa" for u in ("hpa", "hectopascal", "hectopascals", "mbar", "millibar", "millibars")}
    | {u: "Pa" for u in ("pa", "pascal", "pascals")}
)
HEIGHT_ALIASES = {u: "m" for u in ("m", "meter", "meters", "metre", "metres")} | {
    u: "ft" for u in ("ft", "feet", "foot")
}


def pressure_unit_name(unit: str) -> str | None:
    """'kPa', 'hPa' or 'Pa' for a unit as written (`kilopascals`, `mbar`, ...); else None."""
    return PRESSURE_ALIASES.get(unit.strip().lower().replace(" ", ""))


def height_unit_name(unit: str) -> str | None:
    """'m' or 'ft' for a unit as written (`meters`, `feet`, ...); else None."""
    return HEIGHT_ALIASES.get(unit.strip().lower().replace(" ", ""))


# angular rates and angles -> their factor to rad/s and rad (the gyroscope and attitude
# columns; iOS and Android write radians)
RATE_ALIASES = {u: 1.0 for u in ("rad/s", "rads", "rad/sec", "radps", "radianspersecond")} | {
    u: 0.017453292519943295 for u in ("deg/s", "°/s", "dps", "degrees/s", "degps", "deg/sec")
}
ANGLE_ALIASES = {u: 1.0 for u in ("rad", "rads", "radian", "radians")} | {
    u: 0.017453292519943295 for u in ("deg", "°", "degree", "degrees")
}


def factor_to_radians(unit: str | None, table: dict[str, float]) -> tuple[float, str]:
    """(factor to rad/s or rad, how the unit was found) of a header's unit suffix: radians
    unless the suffix says degrees (phones log radians)."""
    if unit is None:
        return 1.0, "assumed radians"
    factor = table.get(unit.strip().lower().replace(" ", ""))
    if factor is None:
        return 1.0, f"unit {unit!r} not known: assumed radians"
    return factor, "header"
