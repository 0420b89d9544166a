"""Fixed names and colours per series, so every recording of every log looks the same."""

from __future__ import annotations

import zlib

Rgb = tuple[int, int, int]

GPS: Rgb = (235, 235, 235)
GPS_REPORTED: Rgb = (110, 110, 150)
GPS_WITHHELD: Rgb = (130, 130, 130)
OUTAGE: Rgb = (200, 60, 60)
SWEEP_WINDOW: Rgb = (150, 150, 200)  # an outage sweep's window; the recorded one is OUTAGE's
REFERENCE: Rgb = (120, 230, 255)
AXES: tuple[Rgb, Rgb, Rgb] = ((230, 80, 80), (90, 190, 90), (90, 140, 240))
FORWARD: Rgb = (250, 200, 60)
AD_COUNT: Rgb = (180, 120, 220)
SLOPE: Rgb = (90, 200, 220)
SLOPE_DIFF: Rgb = (250, 160, 60)
DEPARTURE: Rgb = (140, 230, 140)
THRESHOLD: Rgb = (120, 120, 120)
TURN: Rgb = (255, 90, 200)

METHOD_COLORS: dict[str, Rgb] = {
    "sensor": (255, 140, 0),
    "vd1": (80, 170, 255),
    "vd5": (60, 210, 160),
    "vd9": (170, 110, 255),
    "ad": (255, 80, 110),
    "kf": (240, 230, 90),
    "hold": (160, 160, 160),
}
_FALLBACK: tuple[Rgb, ...] = (
    (120, 200, 255),
    (150, 230, 120),
    (255, 170, 200),
    (200, 170, 120),
    (130, 130, 255),
)


def method_color(name: str) -> Rgb:
    """The method's colour; unlisted names (e.g. `vd3`) get a stable one from their name."""
    if name in METHOD_COLORS:
        return METHOD_COLORS[name]
    return _FALLBACK[zlib.crc32(name.encode()) % len(_FALLBACK)]
