"""Which column of a CSV export holds what: header names -> roles, found by name or mapped.

Header names are compared case-insensitively with spaces, `_`, `-`, `.` and a
trailing unit in brackets removed (` AccelX (m/s^2)` -> `accelx`, unit
`m/s^2`); the tables below list the names each role goes by, most wanted first.
"""

from __future__ import annotations

import difflib
import re
from pathlib import Path

from gpsg_viz.errors import LogFormatError
from gpsg_viz.logs.options import ROLES, RefutedOptionError

AXES = ("x", "y", "z")


def _words(text: str) -> tuple[str, ...]:
    return tuple(text.split())


# header names (normalized) per role, in order of preference; {a} is the axis x, y or z
_GRAVITY_INCLUDED = _words(
    "accel{a} acc{a} a{a} accelerometer{a} acceleration{a} accelerometeracceleration{a} "
    "accelerometeraccel{a} rawaccel{a} {a}accel {a}acc gf{a}"  # gf: g-force, in g
)
_GRAVITY_REMOVED = _words(
    "acceluser{a} useraccel{a} useracc{a} useracceleration{a} motionuseracceleration{a} "
    "linearacceleration{a} linearaccel{a} linacc{a}"
)


def _names(text: str) -> dict[str, str | None]:
    """'name name:unit ...' -> {name: unit the name itself implies, or None}."""
    out: dict[str, str | None] = {}
    for item in text.split():
        name, _, unit = item.partition(":")
        out[name] = unit or None
    return out


_TIME_NAMES = _names(
    "timestamp time loggingtime datetime date utc utctime localtime gpstime unixtime epoch "
    "epochtime t seconds:s elapsedtime timems:ms timestampms:ms timemillis:ms unixtimems:ms "
    "unixtimemillis:ms utctimemillis:ms epochms:ms millis:ms timeus:us timestampus:us "
    "timens:ns timestampns:ns"
)
_SPEED_NAMES = _names(
    "speed gpsspeed locationspeed groundspeed speedoverground sog speedmps:m/s speedms:m/s "
    "gpsspeedmps:m/s speedkmh:km/h speedkph:km/h gpsspeedkmh:km/h speedmph:mph "
    "speedknots:knots speedkn:knots speedkts:knots"
)
_OTHER_NAMES = {
    "course": _words(
        "course bearing cog courseoverground locationcourse gpscourse gpsbearing track "
        "bearingdeg coursedeg"
    ),
    "lat": _words(
        "lat latitude locationlatitude gpslat gpslatitude latdeg latitudedeg latitudedegrees"
    ),
    "lon": _words(
        "lon long lng longitude locationlongitude gpslon gpslong gpslng gpslongitude londeg "
        "longitudedeg longitudedegrees"
    ),
    "alt": _words("alt altitude locationaltitude gpsalt gpsaltitude altitudem altm elevation"),
}
# barometer: a height (m unless the name says ft) or a pressure (unit from the name, the
# header's suffix, else guessed by magnitude: barometer.py)
_BARO_NAMES = {
    "rel_alt": _names(
        "relativealtitude relalt relativealt relaltm:m relativealtitudem:m baroalt baroaltm:m "
        "baroaltitude barometricaltitude baroheight barometricheight pressurealtitude "
        "altituderelative relaltft:ft baroaltft:ft"
    ),
    "pressure": _names(
        "pressure baro barometer airpressure barometricpressure baropressure "
        "pressurekpa:kPa pressurehpa:hPa pressurembar:hPa pressurepa:Pa barokpa:kPa "
        "barohpa:hPa barombar:hPa baropa:Pa"
    ),
}
# gyroscope: a rate about each sensor axis, the phone's own bias estimate taken off
# (SensorLog's motionRotationRate, from Core Motion's device motion) before a raw one
_GYRO_RATES = _words(
    "motionrotationrate{a} rotationrate{a} gyro{a} gyrorotation{a} gyroscope{a} gyr{a} "
    "gyrorate{a} angularvelocity{a}"
)
# the phone's attitude as (yaw, pitch, roll) in Core Motion's order (model.py)
_ATTITUDE_NAMES = (
    ("motionyaw", "motionpitch", "motionroll"),
    ("yaw", "pitch", "roll"),
    ("attitudeyaw", "attitudepitch", "attituderoll"),
)
_TIME_SUFFIX_UNITS = {
    **dict.fromkeys(("s", "sec", "secs", "seconds"), "s"),
    **dict.fromkeys(("ms", "millis", "milliseconds"), "ms"),
    **dict.fromkeys(("us", "µs", "micros", "microseconds"), "us"),
    **dict.fromkeys(("ns", "nanos", "nanoseconds"), "ns"),
}
_SUFFIX_RE = re.compile(r"^(.*?)\s*[\(\[]([^\)\]]*)[\)\]]\s*$")
_SEPARATORS_RE = re.compile(r"[\s_\-.]+")


def normalize(header: str) -> tuple[str, str | None]:
    """(key, unit) of a header name: ` AccelX (m/s^2)` -> ('accelx', 'm/s^2')."""
    text = header.strip().strip("\ufeff").strip().lower()
    unit = None
    match = _SUFFIX_RE.match(text)
    if match and match.group(1):
        text, unit = match.group(1), match.group(2).strip()
    return _SEPARATORS_RE.sub("", text), unit


def time_unit_hint(key: str, suffix: str | None) -> str | None:
    """The unit a time column's name or suffix implies (`time_ms`, `Time (s)`), or None."""
    hint = _TIME_NAMES.get(key)
    if suffix is not None:
        hint = _TIME_SUFFIX_UNITS.get(suffix.lower().replace(" ", ""), hint)
    return hint


def speed_unit_of_name(key: str) -> str | None:
    """The unit a speed column's name implies (`speed_kmh`), or None."""
    return _SPEED_NAMES.get(key)


def baro_unit_of_name(role: str, key: str) -> str | None:
    """The unit a barometer column's name implies (`pressure_hpa`, `baro_alt_m`), or None."""
    return _BARO_NAMES[role].get(key)


def _find(keys: list[str], names) -> int | None:
    for name in names:
        if name in keys:
            return keys.index(name)
    return None


def auto_columns(keys: list[str]) -> dict[str, int]:
    """Role -> column index, found by name. Gravity-included accelerometer columns first."""
    found: dict[str, int] = {}
    t = _find(keys, _TIME_NAMES)
    if t is not None:
        found["time"] = t
    for templates in (_GRAVITY_INCLUDED, _GRAVITY_REMOVED):
        axes = [_find(keys, [tpl.format(a=a) for tpl in templates]) for a in AXES]
        if all(i is not None for i in axes):
            for a, i in zip(AXES, axes, strict=True):
                found[f"a{a}"] = i  # type: ignore[assignment]
            break
    s = _find(keys, _SPEED_NAMES)
    if s is not None:
        found["speed"] = s
    for role, names in {**_OTHER_NAMES, **_BARO_NAMES}.items():
        i = _find(keys, names)
        if i is not None:
            found[role] = i
    return found


def gyro_columns(keys: list[str]) -> list[int] | None:
    """The x, y, z gyroscope columns (the first set of _GYRO_RATES the header has whole)."""
    for template in _GYRO_RATES:
        axes = [_find(keys, [template.format(a=a)]) for a in AXES]
        if all(i is not None for i in axes):
            return axes  # type: ignore[return-value]
    return None


def attitude_columns(keys: list[str]) -> list[int] | None:
    """The yaw, pitch, roll columns (the first set of _ATTITUDE_NAMES the header has whole)."""
    for names in _ATTITUDE_NAMES:
        found = [_find(keys, [name]) for name in names]
        if all(i is not None for i in found):
            return found  # type: ignore[return-value]
    return None


def resolve_columns(
    header: list[str], mapping: dict[str, str], path: Path
) -> tuple[dict[str, int], str]:
    """Role -> column index (mapped names first, others found by name) and the accel kind."""
    keys = [normalize(name)[0] for name in header]
    stripped = [name.strip().strip("\ufeff").strip() for name in header]
    found = auto_columns(keys)
    kind = "gravity included"
    removed = [t.format(a="x") for t in _GRAVITY_REMOVED]
    if "ax" in found and keys[found["ax"]] in removed:
        kind = "gravity removed"
    mapped_axes = [a for a in AXES if f"a{a}" in mapping]
    if mapped_axes and len(mapped_axes) < 3:  # the other axes by name, one by one
        for a in AXES:
            if a not in mapped_axes:
                found.pop(f"a{a}", None)
                i = _find(keys, [t.format(a=a) for t in _GRAVITY_INCLUDED + _GRAVITY_REMOVED])
                if i is not None:
                    found[f"a{a}"] = i
    for role, name in mapping.items():
        want = name.strip()
        if want in stripped:
            found[role] = stripped.index(want)
        elif normalize(want)[0] in keys:
            found[role] = keys.index(normalize(want)[0])
        else:
            raise RefutedOptionError(
                f"column {name!r} for {role!r} is not in the header "
                f"({_closest_headers(want, stripped, keys)})",
                option="--columns",
                path=path,
            )
    if any(f"a{a}" in mapping for a in AXES):
        kind = "as mapped"
    missing = [r for r in ("time", "ax", "ay", "az", "speed") if r not in found]
    if missing:
        raise LogFormatError(
            f"no {', '.join(missing)} column found in the header ({', '.join(stripped)}); "
            "name them with the columns option (role -> header name)",
            path,
        )
    return found, kind


def _closest_headers(want: str, stripped: list[str], keys: list[str], n: int = 3) -> str:
    """`30 columns; closest: 'gyroZ(rad/s)'`: the header's size and the few names nearest
    `want`, compared as the lookup compares them (normalized: no case, separators or unit).
    A phone export has some 30 columns: all of them made the error line hard to read."""
    by_key: dict[str, str] = {}
    for key, name in zip(keys, stripped, strict=True):
        if key:
            by_key.setdefault(key, name)
    close = difflib.get_close_matches(normalize(want)[0], list(by_key), n=n)
    size = f"{len(stripped)} column{'s' if len(stripped) != 1 else ''}"
    if not close:
        return f"{size}; none close to it"
    return f"{size}; closest: {', '.join(repr(by_key[key]) for key in close)}"


def role_order(item: tuple[str, int]) -> int:
    return ROLES.index(item[0])
