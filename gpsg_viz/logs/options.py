"""The readers' options, typed and checked once (a minimal stand-in, replaced on merge).

`ReaderOptions.from_cli` turns the command line's strings into checked values
and raises UsageError naming the option for a bad one; `keywords_for` gives a
reader the keywords it takes and refuses an option its format does not take,
so a misplaced option is the same usage error on every format.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass

from gpsg_viz.errors import UsageError

# the options each format takes, as reader keyword -> option as typed
_OPTION_NAMES = {
    "columns": "--columns",
    "speed_unit": "--speed-unit",
    "accel_unit": "--accel-unit",
    "provider": "--provider",
}
_TAKEN_BY = {
    "native": (),
    "csv": ("columns", "speed_unit", "accel_unit"),
    "gnsslogger": ("provider",),
}


@dataclass(frozen=True)
class ReaderOptions:
    """Options for whichever reader the log's format picks; None = the reader's default."""

    columns: tuple[tuple[str, str], ...] | None = None  # (role, header name), in order
    speed_unit: str | None = None  # m/s, km/h, knots or mph
    accel_unit: str | None = None  # g or m/s^2
    provider: str | None = None  # a GnssLogger fix provider (GPS, FLP, NLP)

    @classmethod
    def from_cli(
        cls,
        *,
        columns: str | None = None,
        speed_unit: str | None = None,
        accel_unit: str | None = None,
        provider: str | None = None,
    ) -> ReaderOptions:
        """The options as typed; UsageError(option=...) for a value no reader could use."""
        from gpsg_viz.logs.csv_export import _ACCEL_UNITS, ROLES
        from gpsg_viz.logs.timeline import SPEED_TO_KMH, speed_unit_name

        mapping = None
        if columns:
            mapping = []
            for item in columns.split(","):
                role, sep, name = item.partition("=")
                if not sep or not role.strip() or not name.strip():
                    raise UsageError(
                        f"expected ROLE=HEADER[,ROLE=HEADER...], got {item!r}", "--columns"
                    )
                if role.strip().lower() not in ROLES:
                    raise UsageError(
                        f"unknown role {role.strip()!r}; roles are {', '.join(ROLES)}", "--columns"
                    )
                mapping.append((role.strip().lower(), name.strip()))
        if speed_unit is not None:
            if speed_unit_name(speed_unit) is None:
                known = ", ".join(SPEED_TO_KMH)
                raise UsageError(f"{speed_unit!r} is not one of {known}", "--speed-unit")
            speed_unit = speed_unit_name(speed_unit)
        if accel_unit is not None:
            unit = _ACCEL_UNITS.get(accel_unit.strip().lower().replace(" ", ""))
            if unit is None:
                raise UsageError(f"{accel_unit!r} is not 'g' or 'm/s^2'", "--accel-unit")
            accel_unit = unit
        if provider is not None and not provider.strip():
            raise UsageError("expected a provider name like GPS, FLP or NLP", "--provider")
        return cls(
            columns=None if mapping is None else tuple(mapping),
            speed_unit=speed_unit,
            accel_unit=accel_unit,
            provider=provider,
        )

    def keywords_for(self, reader: Callable[..., object], path: object = None) -> dict:
        """The keywords `reader` takes; UsageError for a given option its format does not."""
        format_name = sys.modules[reader.__module__].FORMAT_NAME
        taken = _TAKEN_BY.get(format_name, ())
        keywords: dict[str, object] = {}
        for name, option in _OPTION_NAMES.items():
            value = getattr(self, name)
            if value is None:
                continue
            if name not in taken:
                formats = [f for f, names in _TAKEN_BY.items() if name in names]
                raise UsageError(
                    f"a {format_name} log does not take {option} (only {', '.join(formats)} logs)",
                    option,
                    path,
                )
            keywords[name] = dict(value) if name == "columns" else value
        return keywords
