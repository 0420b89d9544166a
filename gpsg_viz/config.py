"""One configuration object for a replay: what the CLI parses and what a batch runner would pass."""

from __future__ import annotations

import json
import math
import re
from dataclasses import asdict, dataclass, field

DEFAULT_METHODS = ("vd:1", "vd:5", "vd:9", "ad")
_METHOD_RE = re.compile(r"^(?P<kind>vd|ad)(?::(?P<threshold>[-+]?[0-9]*\.?[0-9]+))?$")
ALL_METHODS = (*DEFAULT_METHODS, "kf", "hold")


@dataclass(frozen=True)
class MethodSpec:
    """A correction method and its parameters, named as it appears in the recording (`vd9`)."""

    kind: str  # "sensor", "vd", "ad", "kf" or "hold"
    threshold_kmh: float = math.inf
    ad_steady_counts: float = 1.0
    ad_run_length: int = 3

    @property
    def name(self) -> str:
        if self.kind in ("sensor", "kf", "hold"):
            return self.kind
        if self.kind == "ad":
            return "ad" if self.threshold_kmh == 9.0 else f"ad{_number(self.threshold_kmh)}"
        return f"vd{_number(self.threshold_kmh)}"


def _number(value: float) -> str:
    return f"{value:g}".replace(".", "_")


SENSOR = MethodSpec(kind="sensor")


def parse_method(text: str) -> MethodSpec:
    """`vd:9` -> VD with T = 9 km/h; `ad` -> AD on VD(9); `ad:T` -> AD on VD(T); `kf`; `hold`."""
    if text.strip().lower() in ("kf", "hold"):
        return MethodSpec(kind=text.strip().lower())
    match = _METHOD_RE.match(text.strip().lower())
    if not match:
        raise ValueError(f"method {text!r}: expected vd:T (T in km/h, e.g. vd:9), ad, kf or hold")
    kind = match.group("kind")
    threshold = match.group("threshold")
    if kind == "vd" and threshold is None:
        raise ValueError(f"method {text!r}: vd needs a threshold in km/h, e.g. vd:9")
    value = 9.0 if threshold is None else float(threshold)
    if not value > 0:
        raise ValueError(f"method {text!r}: the threshold must be greater than 0 km/h")
    return MethodSpec(kind=kind, threshold_kmh=value)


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


@dataclass(frozen=True)
class PredictorParams:
    """Parameters of the least-squares turn detector and the reference-epoch choice (METHOD 7)."""

    min_points: int = 4  # points in the growing set before a turn may be declared
    min_departure_kmh: float = 3.0  # how far a new point must leave the set's line
    ref_half_window: int = 1  # accelerations p-w..p+w are compared for the reference epoch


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
    grade: bool = True  # compensate road grade from GPS altitude, where the log has altitude
    forward_axis: str | None = None  # None: the log's own metadata
    predictor: PredictorParams = field(default_factory=PredictorParams)
    stationary_max_kmh: float = 0.5  # GPS speed at or below this counts as standing
    stationary_steady_counts: float = 3.0  # bias window ends when a sample leaves mean +- this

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
        return data

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True, default=str)
