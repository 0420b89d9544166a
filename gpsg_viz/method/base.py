"""The one interface every speed method shares, in the manner of scikit-learn's estimators.

A method is built from its parameters (a frozen dataclass, `spec.params`) and
computes nothing at construction. `start(inputs)` gives a `Run` at the first used
epoch; `advance(run, inputs, plan, stop)` steps it up to epoch `stop - 1`. A `Run`
holds the method's whole state and what it has produced so far, so it copies and
pickles: a replay can be snapshotted at any epoch and resumed from the copy, and
the result equals an uninterrupted run (tests/test_method_contract.py holds every
registered method to this). `run(inputs, plan)` is the two calls in one.

Each method declares its event kinds (`EventKind`: name, level, how the event
is drawn, the text that describes it) and its internal series (`Series`), so the
recorder and the reports ask the method, never its class.
"""

from __future__ import annotations

import math
from bisect import bisect_left, bisect_right
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields, replace
from typing import Any, ClassVar, NamedTuple

import numpy as np

from gpsg_viz.method.inputs import EpochInputs
from gpsg_viz.method.predict import Reference


class Event(NamedTuple):
    """One decision of a method at one epoch, with its evidence.

    A NamedTuple rather than a frozen dataclass: a long log makes one per decision,
    and a frozen dataclass pays an `object.__setattr__` per field to build.
    """

    epoch: int
    time_s: float
    kind: str  # a name its method declares in `event_kinds` ("correction", "gated", ...)
    rules: tuple[str, ...]  # "VD", "AD", "LS", "KF"
    speed_before_kmh: float
    speed_after_kmh: float
    gps_kmh: float = math.nan
    threshold_kmh: float = math.nan
    accel_step_counts: float = math.nan  # |a[k] - a[k-1]|, for AD
    reference_epoch: int = -1
    reference_distance_counts: float = math.nan
    offset_kmh: float = math.nan  # v_mode[r] - v_gps[r]
    sigma_kmh: float = math.nan  # a filter's own 1-sigma of its speed, where that decided
    held_s: float = math.nan  # how long GPS had been missing, where that decided

    @property
    def difference_kmh(self) -> float:
        return self.speed_before_kmh - self.gps_kmh

    def describe(self) -> str:
        """A line for the event log, with the numbers that made the decision."""
        return EVENT_KINDS[self.kind].describe(self)


class Marker(NamedTuple):
    """How the events of one kind are drawn on the speed view.

    `entity` is the path under /speed/<method>/; the marker's height is the
    event's `value_field` (the speed set, or the GPS speed rejected).
    """

    entity: str
    label: str  # legend label after the method's name: "vd9 correction"
    shape: str  # a Rerun marker shape: circle, diamond, cross, ...
    size: float
    value_field: str = "speed_after_kmh"


class EventKind(NamedTuple):
    """A kind of decision a method makes: its name, log level, marker and text."""

    name: str
    level: str  # the event log's level: "INFO", "WARN", ...
    marker: Marker | None  # None: the event shows in the decisions' log only
    describe: Callable[[Event], str]  # one %-template per kind: ~100k events a day


# every kind any method declares, by name: Event.describe() and the recorder look here
EVENT_KINDS: dict[str, EventKind] = {}


def declare_kinds(*kinds: EventKind) -> dict[str, EventKind]:
    """Register a method's event kinds (names are unique across methods) and return them."""
    for kind in kinds:
        if EVENT_KINDS.get(kind.name, kind) is not kind:
            raise ValueError(f"event kind {kind.name!r} is declared twice")
        EVENT_KINDS[kind.name] = kind
    return {kind.name: kind for kind in kinds}


# the reset to GPS: every method's speed view has this entity, even one that never resets
RESET_MARKER = Marker("corrections", "correction", "circle", 4.0)


class Series(NamedTuple):
    """An internal series a method records per epoch (a filter's bias estimate, ...)."""

    entity: str  # under /<method>/
    label: str  # legend label after the method's name


@dataclass(frozen=True)
class MethodSpec:
    """A method by its registry kind and its parameters, named as the recording shows it.

    Built by the registry (`registry.parse_method("vd:9")`), which fills in `name`.
    """

    kind: str
    params: Any = None  # the method's own frozen dataclass of parameters (None: it has none)
    name: str = ""


@dataclass
class Run:
    """A method part-way through the epochs: its state and what it has produced so far.

    `epoch` is the last epoch computed; `state` is the method's own (small, copyable)
    state at that epoch; the lists hold one value per epoch of the log.
    """

    epoch: int
    state: Any
    speed_kmh: list[float]
    before_kmh: list[float]  # the integrated speed before any reset at each epoch
    events: list[Event] = field(default_factory=list)
    extras: dict[str, list[float]] = field(default_factory=dict)


@dataclass(frozen=True)
class Trace:
    """A method's speed per epoch (NaN before the start) and its decisions."""

    method: str
    speed_kmh: np.ndarray
    events: tuple[Event, ...] = field(default=())
    extras: dict[str, np.ndarray] = field(default_factory=dict)  # e.g. a filter's bias estimate

    @property
    def corrections(self) -> list[int]:
        return [e.epoch for e in self.events if e.kind == "correction"]

    @property
    def predicted(self) -> list[int]:
        return [e.epoch for e in self.events if e.kind == "prediction"]


_UNSET = object()  # a key the memo does not hold yet


@dataclass(frozen=True)
class PlanContext:
    """What a method may use to plan its outage predictions before it runs.

    A sweep plans each window on one context: `window` (first, last epoch) says where
    the outage is, and `memo` keeps what depends on the accelerations alone (they are
    the same in every window) from one window to the next."""

    inputs: EpochInputs
    ls_turns: tuple[int, ...]  # the least-squares turns on the uncorrected integration
    predictor: Any  # config.PredictorParams
    window: tuple[int, int] | None = None
    memo: dict = field(default_factory=dict, compare=False, repr=False)
    # the sweep's reference search for this window, given an AD rule's key and its fires
    # (None: the scan)
    references: Callable[[Any, Any], Any] | None = None

    def turns(self) -> tuple[int, ...]:
        """The LS turns, those inside `window` only when one is given."""
        turns = self.ls_turns
        if self.window is None:
            return turns
        return turns[bisect_left(turns, self.window[0]) : bisect_right(turns, self.window[1])]

    def remember(self, key: Any, compute: Callable[[], Any]) -> Any:
        value = self.memo.get(key, _UNSET)
        if value is _UNSET:
            value = self.memo[key] = compute()
        return value


class SpeedMethod:
    """Integrates the forward acceleration; subclasses decide when to reset the speed.

    The base class is the bare integrator: v[k] = v[k-1] + step[k], no reset.
    Subclasses set the class attributes and override `_decide` (or `advance`).
    """

    kind: ClassVar[str] = "integrator"
    description: ClassVar[str] = "integrator"  # what the legend says of it, after its name
    event_kinds: ClassVar[Mapping[str, EventKind]] = {}
    series: ClassVar[Mapping[str, Series]] = {}  # Trace.extras key -> how it is recorded
    params_type: ClassVar[type | None] = None
    example: ClassVar[str | None] = None  # the text after `kind:` of a typical use ("9")
    # the calibration products it steps over beyond the shared inputs (calibration/products.py)
    calibrations: ClassVar[tuple[str, ...]] = ()
    # whether `through_outage` reads the run's lists before the window alone, neither its
    # state nor a list it writes (`integrate_through`): a sweep then makes such a method's
    # pass through a whole refit at once and hands each window a run on the pass's own
    # lists, without a state (test_method_contract.py holds a method to it)
    integrates_through: ClassVar[bool] = False

    def __init__(self, spec: MethodSpec):
        self.spec = spec
        self.params = spec.params

    @property
    def name(self) -> str:
        return self.spec.name

    @classmethod
    def name_of(cls, params: Any) -> str:
        """The method's name in the recording and the reports for these parameters."""
        return cls.kind

    @classmethod
    def parse(cls, argument: str | None) -> MethodSpec:
        """A spec from the text after `kind:` on the command line (None: no text)."""
        if argument:
            raise ValueError(f"method {cls.kind!r} takes no parameters")
        return cls.spec()

    @classmethod
    def spec(cls, params: Any = None) -> MethodSpec:
        """The spec of this method with these parameters (None: its defaults)."""
        if params is None and cls.params_type is not None:
            params = cls.params_type()
        return MethodSpec(cls.kind, params, cls.name_of(params))

    def summary(self) -> str:
        """What the method is, for its legend: `vd9 (VD, T=9 km/h)`."""
        return self.description

    def margin_threshold_kmh(self) -> float | None:
        """The |v - gps| above which the method resets to GPS, when it has one (VD, AD): the
        recorder plots the margin against it, so a near-miss shows."""
        return None

    @property
    def legend_label(self) -> str:
        return f"{self.name} ({self.summary()})"

    def describe_params(self) -> dict[str, Any]:
        """The parameters as recorded in the configuration."""
        if self.params is None:
            return {}
        return {k: v for k, v in vars(self.params).items() if not k.startswith("_")}

    def markers(self) -> list[Marker]:
        """The speed view's markers: the reset marker, then one per drawn event kind."""
        drawn = [k.marker for k in self.event_kinds.values() if k.marker is not None]
        return [RESET_MARKER] + [m for m in drawn if m.entity != RESET_MARKER.entity]

    def plan(self, context: PlanContext) -> dict[int, Reference]:
        """Predicted points inside outages and their reference epochs (none by default)."""
        return {}

    def own_inputs(self, shared: EpochInputs, products: Mapping[str, Any]) -> EpochInputs:
        """The inputs this method steps over: the shared ones, with the products of the
        calibrations it declares (`calibrations`) in their `own`."""
        own = {name: products[name] for name in self.calibrations if name in products}
        return replace(shared, own=own) if own else shared

    # --- stepping ----------------------------------------------------------------------

    def start(self, inputs: EpochInputs) -> Run:
        """The run at the first used epoch s: v[s] = GPS there, or 0 without one."""
        n, s = inputs.n, inputs.start
        speed = [math.nan] * n
        before = [math.nan] * n
        if s < n:
            gps_s = float(inputs.gps_seen_kmh[s])
            speed[s] = before[s] = gps_s if math.isfinite(gps_s) else 0.0
        return Run(s, self._initial_state(inputs), speed, before)

    def _initial_state(self, inputs: EpochInputs) -> Any:
        return None

    def advance(
        self, run: Run, inputs: EpochInputs, plan: Mapping[int, Reference], stop: int
    ) -> None:
        """Step `run` over epochs run.epoch + 1 .. stop - 1: integrate, then maybe reset.

        The loop runs on Python floats (lists), not numpy scalars: it is the one
        per-epoch loop of every method, 86 400 epochs for a day at 1 Hz, and
        indexing numpy arrays one element at a time costs several times more.
        """
        lists = inputs.lists
        gps, step = lists.gps_seen_kmh, lists.speed_step_kmh
        speed, before, events = run.speed_kmh, run.before_kmh, run.events
        decide, state = self._decide, run.state
        for k in range(run.epoch + 1, stop):
            before[k] = speed[k - 1] + step[k]
            event = decide(k, before, gps, inputs, plan, state)
            if event is None:
                speed[k] = before[k]
            else:
                speed[k] = event.speed_after_kmh
                events.append(event)
        run.epoch = max(run.epoch, stop - 1)

    def _decide(
        self,
        k: int,
        before: list[float],
        gps: list[float],
        inputs: EpochInputs,
        plan: Mapping[int, Reference],
        state: Any,
    ) -> Event | None:
        """The method's decision at epoch k, from the speeds before any reset and the GPS seen."""
        return None

    def through_outage(
        self, run: Run, inputs: EpochInputs, plan: Mapping[int, Reference], first: int, last: int
    ) -> np.ndarray:
        """The speed at epochs first..last, where `inputs` withholds GPS, stepped from `run`.

        `run` stands at epoch first - 1 and is the caller's to discard: its state is a
        copy, its lists scratch. This is how a sweep takes the method through each
        window. The default is the plain path, `advance`; a method may override it with
        an equivalent of its own, which the contract test holds equal to this.
        """
        self.advance(run, inputs, plan, last + 1)
        return np.array(run.speed_kmh[first : last + 1], dtype=np.float64)

    def trace(self, run: Run) -> Trace:
        """The finished run as a Trace."""
        return Trace(
            self.name,
            np.array(run.speed_kmh, dtype=np.float64),
            tuple(run.events),
            {key: np.array(values, dtype=np.float64) for key, values in run.extras.items()},
        )

    def run(self, inputs: EpochInputs, plan: Mapping[int, Reference] | None = None) -> Trace:
        """Every used epoch in one go: `start`, then `advance` to the end."""
        run = self.start(inputs)
        self.advance(run, inputs, plan or {}, inputs.n)
        return self.trace(run)


def integrate_through(
    run: Run, inputs: EpochInputs, plan: Mapping[int, Reference], first: int, last: int
) -> np.ndarray:
    """`through_outage` for a method that, without GPS, only integrates and takes the
    virtual SOG at its plan's points: the stepping loop's sums without its decisions, in
    one sequential accumulate. Each epoch is its step, then its point's offset (0 where
    there is none): v - (v_r - gps_r) is v + -(v_r - gps_r), and v + 0 is v, exactly."""
    m = last - first + 1
    terms = np.zeros(1 + 2 * m)
    terms[0] = run.speed_kmh[first - 1]
    terms[1::2] = inputs.speed_step_kmh[first : last + 1]
    gps = inputs.lists.gps_seen_kmh  # before the window: as the run saw it
    for p, reference in plan.items():  # every point inside the window
        e = reference.reference
        terms[2 + 2 * (p - first)] = -(run.before_kmh[e] - gps[e])
    np.add.accumulate(terms, out=terms)
    return terms[2::2]


def number_name(value: float) -> str:
    """A number as it appears in a method's name: 9 -> "9", 2.5 -> "2_5"."""
    return f"{value:g}".replace(".", "_")


def parse_params(params_type: type, argument: str | None):
    """`NAME=VALUE,...` -> params_type(**values), each value converted to its field's type."""
    if not argument:
        return params_type()
    types = {f.name: type(f.default) for f in fields(params_type)}
    values: dict[str, object] = {}
    for item in argument.split(","):
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or name not in types:
            known = ", ".join(types)
            raise ValueError(f"expected NAME=VALUE with NAME one of {known}, got {item!r}")
        try:
            values[name] = _convert(types[name], text.strip())
        except ValueError:
            raise ValueError(f"{name}: expected a {types[name].__name__}, got {text!r}") from None
    return params_type(**values)


_BOOLEANS = {"true": True, "yes": True, "on": True, "1": True}
_BOOLEANS |= {"false": False, "no": False, "off": False, "0": False}


def _convert(kind: type, text: str) -> object:
    """A parameter's text as its type: bool("false") would be True, so booleans by name."""
    if kind is bool:
        if text.lower() not in _BOOLEANS:
            raise ValueError(text)
        return _BOOLEANS[text.lower()]
    return kind(text)
