"""Reader options, typed and checked once, the same way whatever the format.

A `ReaderOptions` holds only values that are valid without the file (known
roles, units and providers); `read_log` then refuses an option the format does
not take, and a reader refuses a value only the file can refute (a `--columns`
header it lacks). Every refusal is a UsageError naming the option as the user
typed it, so the CLI reports all of them alike (exit 2).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path

from gpsg_viz.errors import ConfigError, UsageError
from gpsg_viz.logs.csv.unit_names import ACCEL_UNITS, SPEED_UNITS, accel_unit_name, speed_unit_name

# the gyroscope's rates about the sensor's x, y, z (the axes of ax, ay, az): all three or none
GYRO_ROLES = ("gx", "gy", "gz")
# what each column of a CSV export may hold (`--columns ROLE=HEADER`); append only: the
# names and their order are an interface (the metadata lists the columns in this order)
ROLES = (
    *("time", "ax", "ay", "az", "speed", "course", "lat", "lon", "alt", "rel_alt", "pressure"),
    *GYRO_ROLES,
)
# GnssLogger fix providers as users name them -> the names a log may give them
PROVIDERS = {"gps": ("gps",), "flp": ("flp", "fused"), "nlp": ("nlp", "network")}
PROVIDERS["fused"], PROVIDERS["network"] = PROVIDERS["flp"], PROVIDERS["nlp"]

CLI_NAMES = {
    "columns": "--columns",
    "speed_unit": "--speed-unit",
    "accel_unit": "--accel-unit",
    "provider": "--provider",
}


class RefutedOptionError(UsageError, ConfigError):
    """An option value the file refutes (a `--columns` header the file does not have).

    A usage error naming the option; also a ConfigError, as the reader functions
    raised for it before the options were typed.
    """


@dataclass(frozen=True)
class ReaderOptions:
    """The options of the readers; None = not given (taken from the file or guessed).

    `columns`: (role, header name) pairs, roles of ROLES (gx, gy, gz all three or
    none: partial_gyro_roles); `speed_unit`: m/s, km/h,
    knots or mph; `accel_unit`: g or m/s^2 (both as SPEED_UNITS / ACCEL_UNITS
    name them once checked); `provider`: a GnssLogger fix provider (GPS, FLP, NLP).
    Raises UsageError on any value that cannot be right.
    """

    columns: tuple[tuple[str, str], ...] | None = None
    speed_unit: str | None = None
    accel_unit: str | None = None
    provider: str | None = None

    def __post_init__(self) -> None:
        if self.columns is not None:
            object.__setattr__(self, "columns", _checked_columns(self.columns))
        if self.speed_unit is not None:
            unit = speed_unit_name(_text(self.speed_unit, "speed_unit"))
            if unit is None:
                raise _bad("speed_unit", f"{self.speed_unit!r} is not one of", SPEED_UNITS)
            object.__setattr__(self, "speed_unit", unit)
        if self.accel_unit is not None:
            unit = accel_unit_name(_text(self.accel_unit, "accel_unit"))
            if unit is None:
                raise _bad("accel_unit", f"{self.accel_unit!r} is not one of", ACCEL_UNITS)
            object.__setattr__(self, "accel_unit", unit)
        if self.provider is not None:
            provider = _text(self.provider, "provider").strip()
            if provider.lower() not in PROVIDERS:
                raise _bad("provider", f"{self.provider!r} is not one of", ("GPS", "FLP", "NLP"))
            object.__setattr__(self, "provider", provider)

    @classmethod
    def from_cli(
        cls,
        columns: str | None = None,
        speed_unit: str | None = None,
        accel_unit: str | None = None,
        provider: str | None = None,
    ) -> ReaderOptions:
        """The options as typed on the command line (`--columns 'speed=GPS Speed,ax=AccX'`)."""
        pairs = None if columns is None else _parse_columns(columns)
        return cls(pairs, speed_unit, accel_unit, provider)

    @classmethod
    def from_dict(cls, options: Mapping[str, object]) -> ReaderOptions:
        """From `to_dict()`'s form (None values = not given; `columns` a role -> header dict).

        Also the form `read_log(options=...)` took before the options were typed.
        """
        unknown = sorted(set(options) - set(CLI_NAMES))
        if unknown:
            raise TypeError(f"unknown reader option(s) {unknown}; known: {', '.join(CLI_NAMES)}")
        columns = options.get("columns")
        if isinstance(columns, Mapping):
            columns = tuple(columns.items()) or None
        return cls(
            columns,  # type: ignore[arg-type]
            options.get("speed_unit"),  # type: ignore[arg-type]
            options.get("accel_unit"),  # type: ignore[arg-type]
            options.get("provider"),  # type: ignore[arg-type]
        )

    def names(self) -> tuple[str, ...]:
        """The field names of the options that are set, in field order."""
        return tuple(f.name for f in fields(self) if getattr(self, f.name) is not None)

    def given(self) -> tuple[str, ...]:
        """The CLI names of the options that are set (`--columns`, `--provider`, ...)."""
        return tuple(CLI_NAMES[name] for name in self.names())

    def to_dict(self) -> dict[str, object]:
        """The options that are set, JSON-ready: what a recording stores to be reproduced."""
        out: dict[str, object] = {}
        for name in self.names():
            value = getattr(self, name)
            out[name] = dict(value) if name == "columns" else value
        return out


def reader_keywords(
    options: ReaderOptions, format_name: str, takes: tuple[str, ...], path: Path
) -> dict[str, object]:
    """The reader keywords of the options set, for a format that takes the options `takes`.

    The same rule for every format: a set option it does not take is a UsageError.
    """
    for name in options.names():
        if name not in takes:
            them = ", ".join(CLI_NAMES[n] for n in takes) if takes else "none"
            raise UsageError(
                f"{CLI_NAMES[name]} is not an option of the {format_name} format (it takes {them})",
                option=CLI_NAMES[name],
                path=path,
            )
    return options.to_dict()


def _parse_columns(text: str) -> tuple[tuple[str, str], ...]:
    """`speed=GPS Speed,ax=AccX` -> (("speed", "GPS Speed"), ("ax", "AccX"))."""
    pairs = []
    for item in text.split(","):
        role, sep, name = item.partition("=")
        if not sep or not role.strip() or not name.strip():
            raise UsageError(
                f"--columns: expected ROLE=HEADER[,ROLE=HEADER...], got {item!r}",
                option="--columns",
            )
        pairs.append((role, name))
    return tuple(pairs)


def _checked_columns(columns: object) -> tuple[tuple[str, str], ...]:
    """(role, header) pairs with known roles, each once, and non-empty header names."""
    try:
        pairs = [(role, name) for role, name in columns]  # type: ignore[attr-defined]
    except (TypeError, ValueError):
        raise UsageError(
            f"--columns: expected (role, header) pairs, not {columns!r}", option="--columns"
        ) from None
    out: list[tuple[str, str]] = []
    for role, name in pairs:
        if not isinstance(role, str) or not isinstance(name, str) or not name.strip():
            raise UsageError(
                f"--columns: {role!r} needs a header name, not {name!r}", option="--columns"
            )
        role = role.strip().lower()
        if role not in ROLES:
            raise _bad("columns", f"unknown column role {role!r}; roles are", ROLES)
        if role in dict(out):
            raise UsageError(f"--columns: role {role!r} is given twice", option="--columns")
        out.append((role, name.strip()))
    if not out:
        raise UsageError("--columns: no ROLE=HEADER given", option="--columns")
    partial = partial_gyro_roles(dict(out))
    if partial:
        raise UsageError(f"--columns: {partial}", option="--columns")
    return tuple(out)


def partial_gyro_roles(columns: Mapping[str, object]) -> str | None:
    """Why the gyroscope roles of `columns` cannot be used (some of gx, gy, gz but not all
    three), or None."""
    given = [role for role in GYRO_ROLES if role in columns]
    if not given or len(given) == len(GYRO_ROLES):
        return None
    return f"the gyroscope needs all three of gx, gy, gz (given only {', '.join(given)})"


def _text(value: object, name: str) -> str:
    if not isinstance(value, str):
        raise UsageError(f"{CLI_NAMES[name]} must be text, not {value!r}", option=CLI_NAMES[name])
    return value


def _bad(name: str, what: str, known: tuple[str, ...]) -> UsageError:
    option = CLI_NAMES[name]
    return UsageError(f"{option}: {what} {', '.join(known)}", option=option)
