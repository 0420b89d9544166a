"""Our proprietary NMEA sentence, declared the way pynmea2 declares its own.

`$PGACC,<x>,<y>,<z>[,<tick_ms>]*hh` is manufacturer `GAC`, sentence `C`: raw
accelerometer counts per axis and the device's millisecond tick. Registering the
class with pynmea2 makes `pynmea2.parse` return a typed sentence for it.
"""

from __future__ import annotations

from typing import ClassVar

import pynmea2


class GAC(pynmea2.ProprietarySentence):
    """Manufacturer `GAC`: dispatch on the sentence letter, as pynmea2's Garmin `GRM` does."""

    sentence_types: ClassVar[dict[str, type]] = {}

    def __new__(cls, manufacturer: str, data: list[str]):
        name = manufacturer + (data[0] if data else "")
        return super().__new__(cls.sentence_types.get(name, cls))

    def __init__(self, manufacturer: str, data: list[str]):
        self.sentence_type = manufacturer + (data[0] if data else "")
        super().__init__(manufacturer, data)


class GACC(GAC):
    """Accelerometer sample: signed counts on the sensor's x, y, z axes, optional tick."""

    fields = (
        ("Subtype", "subtype"),
        ("X axis (counts)", "x_counts", int),
        ("Y axis (counts)", "y_counts", int),
        ("Z axis (counts)", "z_counts", int),
        ("Device tick (ms)", "tick_ms", int),
    )


def gacc_sentence(x_counts: int, y_counts: int, z_counts: int, tick_ms: int | None = None) -> str:
    """Render a `$PGACC` line with its checksum (for tests and small writers)."""
    data = ["C", str(x_counts), str(y_counts), str(z_counts)]
    if tick_ms is not None:
        data.append(str(tick_ms))
    return GACC("GAC", data).render()
