"""One configuration object for a replay: what the CLI parses and what a batch runner would pass."""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field

from gpsg_viz.method.base import MethodSpec
from gpsg_viz.method.predict import PredictorParams
from gpsg_viz.method.registry import SENSOR, make_method, parse_method

DEFAULT_METHODS = ("vd:1", "vd:5", "vd:9", "ad")
ALL_METHODS = (*DEFAULT_METHODS, "kf", "hold")
# road grade: auto = the barometer where the log has one, else the gyroscope where the
# history says it pays (prepare.grade_in_force), else GPS altitude on device logs with
# GGA (it helps on the simulated hills) but not on phone logs (it hurts on the iPhone
# drives: benchmarks/real_scores.py); baro; gyro; gps (altitude); off
GRADE_MODES = ("auto", "baro", "gyro", "gps", "off")

__all__ = [  # the method layer's names a configuration is made of, re-exported here
    "ALL_METHODS",
    "DEFAULT_METHODS",
    "GRADE_MODES",
    "SENSOR",
    "MethodSpec",
    "Outage",
    "PredictorParams",
    "ReplayConfig",
    "format_outage",
    "parse_method",
    "parse_outage",
]


@dataclass(frozen=True)
class Outage:
    """GPS withheld from `start_s` to `end_s` (seconds since the log's start; None = to the end)."""

    start_s: float
    end_s: float | None = None

    def covers(self, time_s: float) -> bool:
        return time_s >= self.start_s and (self.end_s is None or time_s <= self.end_s)


def parse_outage(text: str) -> Outage:
    """`74` -> from 74 s to the end; `74:104` -> 74 s to 104 s."""
    start_text, _, end_text = text.partition(":")
    try:
        start = float(start_text)
        end = float(end_text) if end_text.strip() else None
    except ValueError:
        raise ValueError(
            f"outage {text!r}: expected START[:END] in seconds, e.g. 74 or 74:104"
        ) from None
    if not math.isfinite(start) or (end is not None and not math.isfinite(end)):
        raise ValueError(f"outage {text!r}: START and END must be finite seconds")
    if start < 0 or (end is not None and end <= start):
        raise ValueError(f"outage {text!r}: need 0 <= START < END")
    return Outage(start, end)


def _seconds(value: float) -> str:
    """Seconds to the microsecond, no trailing zeros: `74`, `57.000001`."""
    return f"{value:.6f}".rstrip("0").rstrip(".")


def format_outage(outage: Outage) -> str:
    """The `--outage` argument that gives this window back (`parse_outage`'s inverse, to the
    microsecond): `74`, `47:57.000001`."""
    if outage.end_s is None:
        return _seconds(outage.start_s)
    return f"{_seconds(outage.start_s)}:{_seconds(outage.end_s)}"


@dataclass(frozen=True)
class ReplayConfig:
    """Everything that decides a replay's result besides the log itself."""

    methods: tuple[MethodSpec, ...] = field(
        default_factory=lambda: tuple(parse_method(m) for m in DEFAULT_METHODS)
    )
    start_s: float = 7.0
    bias_counts: float | None = None  # None: estimate from the leading stationary window
    gps_lag_s: float | None = 0.0  # None: estimate it from the log (`--gps-lag auto`)
    outages: tuple[Outage, ...] = ()
    predict: bool = True
    grade: str = "auto"  # road grade: auto, baro, gyro, gps or off (GRADE_MODES; True/False too)
    forward_axis: str | None = None  # None: the log's own metadata
    predictor: PredictorParams = field(default_factory=PredictorParams)
    stationary_max_kmh: float = 0.5  # GPS speed at or below this counts as standing
    stationary_steady_counts: float = 3.0  # bias window ends when a sample leaves mean +- this

    def __post_init__(self) -> None:
        grade = {True: "auto", False: "off"}.get(self.grade, self.grade)  # type: ignore[arg-type]
        if grade not in GRADE_MODES:
            raise ValueError(f"grade {self.grade!r}: expected one of {', '.join(GRADE_MODES)}")
        object.__setattr__(self, "grade", grade)

    @property
    def all_methods(self) -> tuple[MethodSpec, ...]:
        """The bare sensor first, then the requested methods without repeats."""
        seen: dict[str, MethodSpec] = {SENSOR.name: SENSOR}
        for spec in self.methods:
            seen.setdefault(spec.name, spec)
        return tuple(seen.values())

    def to_dict(self) -> dict:
        data = asdict(self)
        data["methods"] = [m.name for m in self.all_methods]
        data["method_params"] = {m.name: make_method(m).describe_params() for m in self.all_methods}
        return data

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True, default=str)
