"""Method names -> method classes: the one place that knows every method.

Adding a method is one module with its class and one line here (plus its colour
in record/styles.py). Replay, recording, reports and the CLI ask the registry
and the method object, never a method's class.
"""

from __future__ import annotations

from gpsg_viz.method.base import MethodSpec, SpeedMethod
from gpsg_viz.method.baselines import HoldLastGps, SensorOnly
from gpsg_viz.method.kalman import KalmanSpeed
from gpsg_viz.method.vd import AccelDifference, VelocityDifference

METHODS: dict[str, type[SpeedMethod]] = {
    cls.kind: cls
    for cls in (SensorOnly, VelocityDifference, AccelDifference, KalmanSpeed, HoldLastGps)
}
SENSOR = SensorOnly.spec()


def method_class(kind: str) -> type[SpeedMethod]:
    try:
        return METHODS[kind]
    except KeyError:
        raise ValueError(f"unknown method kind {kind!r}") from None


def parse_method(text: str) -> MethodSpec:
    """`vd:9` -> VD with T = 9 km/h; `ad` -> AD on VD(9); `ad:T`; `kf[:NAME=VALUE,...]`; `hold`.

    The text before the first ':' names the method; what follows is its parameters.
    """
    kind, sep, argument = text.strip().lower().partition(":")
    usage = "expected vd:T (T in km/h, e.g. vd:9), ad, kf or hold"
    if kind not in METHODS or kind == SensorOnly.kind:
        raise ValueError(f"method {text!r}: {usage}")
    try:
        return METHODS[kind].parse(argument if sep else None)
    except ValueError as exc:
        raise ValueError(f"method {text!r}: {exc}") from None


def make_method(spec: MethodSpec) -> SpeedMethod:
    """The method object for a spec."""
    return method_class(spec.kind)(spec)
