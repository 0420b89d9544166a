"""Every option of the commands, declared once, in groups the commands attach.

A group is a frozen dataclass whose fields are typer options. A command names
a group as one parameter (`methods: MethodOptions`); `with_option_groups`
spreads that parameter into the group's options for typer (so `--help` lists
each with its help), and hands the command the group built from them. The
option names are an interface: users' scripts use them.
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
import typing
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

import typer

from gpsg_viz.calibration.orientation import parse_forward
from gpsg_viz.config import (
    GRADE_MODES,
    PredictorParams,
    ReplayConfig,
    parse_method,
    parse_outage,
)
from gpsg_viz.errors import UsageError
from gpsg_viz.logs import FORMATS
from gpsg_viz.logs.options import ReaderOptions
from gpsg_viz.sinks import Sinks, connect_url

from .output import bad_parameter

Quiet = Annotated[bool, typer.Option("--quiet", "-q", help="Print nothing but errors.")]
# the outage options compare's group and the fleet's share, declared once for both
OutageOption = Annotated[
    list[str] | None,
    typer.Option(
        "--outage",
        help="Withhold GPS from START[:END] seconds (no END = to the end); repeatable.",
    ),
]
OutageEveryOption = Annotated[
    float | None,
    typer.Option(
        "--outage-every",
        min=0.0,
        help="Sweep: an outage every this many seconds, each replayed alone and scored "
        "(with --outage-length).",
    ),
]


@dataclass(frozen=True)
class MethodOptions:
    """Which methods run, from where, and how they are calibrated."""

    method: Annotated[
        list[str] | None,
        typer.Option(
            "--method",
            help="Correction method, repeatable: vd:T (velocity difference, T km/h), ad "
            "(acceleration difference on VD T=9), kf (Kalman filter; its parameters as "
            "kf:NAME=VALUE,... with NAME a KalmanParams field, e.g. kf:gate_sigma=4) or hold "
            "(last GPS speed held through outages: the baseline). The uncorrected "
            "'sensor' is always included.",
        ),
    ] = None
    start: Annotated[
        float, typer.Option("--start", help="Seconds from the log start where the method begins.")
    ] = 7.0
    bias: Annotated[
        str,
        typer.Option(
            "--bias",
            help="Static bias in counts, or 'auto': the mean over the stationary window at the "
            "start, else the least-squares bias against the GPS speed changes before the first "
            "outage.",
        ),
    ] = "auto"
    gps_lag: Annotated[
        str,
        typer.Option(
            "--gps-lag",
            help="Seconds GPS speed lags the accelerometer, or 'auto' to estimate it "
            "(0 = the thesis's own processing).",
        ),
    ] = "auto"
    forward: Annotated[
        str | None,
        typer.Option(
            "--forward",
            help="Forward axis: +x, -y, ..., a vector '0.1,-1,0', or 'auto' to estimate it from "
            "the GPS speed changes; default: the log's (native), auto for phone logs (CSV, "
            "GnssLogger).",
        ),
    ] = None
    no_predict: Annotated[
        bool, typer.Option("--no-predict", help="No LS prediction or virtual SOG in outages.")
    ] = False
    grade: Annotated[
        str,
        typer.Option(
            "--grade",
            help="Road grade taken off the forward axis: auto (the barometer where the log has "
            "one, else GPS altitude on native logs), baro, gps (altitude) or off.",
        ),
    ] = "auto"
    no_grade: Annotated[
        bool, typer.Option("--no-grade", help="Do not compensate road grade (= --grade off).")
    ] = False


@dataclass(frozen=True)
class OutageOptions:
    """Where GPS is withheld from the methods: given windows, or a sweep of them."""

    outage: OutageOption = None
    outage_every: OutageEveryOption = None
    outage_length: Annotated[
        float | None,
        typer.Option("--outage-length", min=0.0, help="Sweep: each outage's length, s."),
    ] = None

    def sweep(self) -> tuple[float, float] | None:
        """(every, length) of the sweep, or None without one; a usage error if half-given."""
        every, length = self.outage_every, self.outage_length
        if (every is None) != (length is None):
            raise typer.BadParameter(
                "give both --outage-every and --outage-length, or neither",
                param_hint="--outage-every",
            )
        if every is None or length is None:
            return None
        if every <= 0 or length <= 0:
            raise typer.BadParameter(
                "both must be more than 0 seconds", param_hint="--outage-every"
            )
        return every, length


@dataclass(frozen=True)
class FleetOutageOptions:
    """compare's outage options, with a list of sweep lengths: each length one configuration."""

    outage: OutageOption = None
    outage_every: OutageEveryOption = None
    outage_length: Annotated[
        str | None,
        typer.Option(
            "--outage-length",
            help="Sweep: each outage's length, s; a comma-separated list (10,30,60) makes one "
            "configuration per length.",
        ),
    ] = None

    def lengths_s(self) -> list[float]:
        """The sweep's lengths, each checked as compare checks its one."""
        if self.outage_length is None:
            OutageOptions(self.outage, self.outage_every, None).sweep()
            return []
        lengths = []
        for text in self.outage_length.split(","):
            try:
                length = float(text)
            except ValueError:
                raise typer.BadParameter(
                    f"expected seconds or a list of them (10,30,60), got {text.strip()!r}",
                    param_hint="--outage-length",
                ) from None
            OutageOptions(self.outage, self.outage_every, length).sweep()
            if length not in lengths:
                lengths.append(length)
        return lengths


@dataclass(frozen=True)
class ScoringOptions:
    """What the methods are scored against besides the withheld GPS."""

    reference: Annotated[
        Path | None,
        typer.Option(
            "--reference",
            help="A reference speed to score every method and GPS against, over the drive and "
            "in outages: the simulate --truth CSV, an OBD-II log of PID 010D "
            "(epoch_ms;010D;km/h rows), or a time,speed CSV naming its unit; its clock offset "
            "to the log is estimated. compare ranks by it when given.",
        ),
    ] = None
    reference_columns: Annotated[
        str | None,
        typer.Option(
            "--reference-columns",
            metavar="ROLE=NAME,...",
            help="--reference CSV: its time and speed columns by header name (any case), "
            "and the speed unit where the header names none, e.g. time=Seconds or "
            "speed=vel,unit=km/h.",
        ),
    ] = None

    def __post_init__(self) -> None:
        """A --reference-columns that cannot be right is a usage error before any work."""
        if self.reference_columns is None:
            return
        if self.reference is None:
            raise typer.BadParameter("needs --reference", param_hint=["--reference-columns"])
        from gpsg_viz.logs.reference_file import parse_reference_columns

        try:
            parse_reference_columns(self.reference_columns)
        except UsageError as exc:
            raise bad_parameter(exc) from None


@dataclass(frozen=True)
class PredictorOptions:
    """The least-squares prediction's parameters (defaults: PredictorParams)."""

    ls_min_points: Annotated[
        int,
        typer.Option("--ls-min-points", min=3, help="LS turn detector: points before a turn."),
    ] = PredictorParams.min_points
    ls_min_departure: Annotated[
        float,
        typer.Option(
            "--ls-min-departure",
            min=0.0,
            help="LS turn detector: km/h a new point must leave the fitted line.",
        ),
    ] = PredictorParams.min_departure_kmh
    ref_half_window: Annotated[
        int,
        typer.Option("--ref-half-window", min=0, help="Reference choice: compare a\\[p-w..p+w]."),
    ] = PredictorParams.ref_half_window

    def params(self) -> PredictorParams:
        return PredictorParams(self.ls_min_points, self.ls_min_departure, self.ref_half_window)


@dataclass(frozen=True)
class RecordingOptions:
    """Where `replay`'s recording goes: a file, a viewer spawned or running, standard output."""

    save: Annotated[
        Path | None, typer.Option("--save", help="Write the Rerun recording here (.rrd).")
    ] = None
    spawn: Annotated[
        bool, typer.Option("--spawn", help="Open a Rerun viewer and stream the recording to it.")
    ] = False
    connect: Annotated[
        str | None,
        typer.Option(
            "--connect",
            metavar="ADDR",
            help="Stream the recording to a viewer running at HOST:PORT (or its rerun+http "
            "URL); with --save, both.",
        ),
    ] = None
    stdout: Annotated[
        bool,
        typer.Option("--stdout", help="Write the recording to standard output, for `rerun -`."),
    ] = False

    def sinks(self) -> Sinks:
        """The recording's sinks; a pair Rerun cannot serve is a usage error (exit 2)."""
        try:
            url = None if self.connect is None else connect_url(self.connect)
            sinks = Sinks(save=self.save, connect=url, spawn=self.spawn, stdout=self.stdout)
            sinks.check_usage()
        except UsageError as exc:
            raise bad_parameter(exc) from None
        return sinks


@dataclass(frozen=True)
class ReplayFileOptions:
    """The files `replay` writes beside its recording: the metrics, one row per epoch."""

    metrics_json: Annotated[
        Path | None,
        typer.Option("--metrics-json", help="Write the metrics as JSON here (or --json)."),
    ] = None
    export: Annotated[
        Path | None,
        typer.Option(
            "--export",
            metavar="OUT.csv|OUT.parquet",
            help="Write one row per epoch (GPS, every method's speed and flags, the filter's "
            "state, the calibrations) as CSV or Parquet, by the extension.",
        ),
    ] = None
    json_path: Annotated[  # compare's name for it; hidden, so --help's columns stay as they are
        Path | None, typer.Option("--json", hidden=True, help="Same as --metrics-json.")
    ] = None

    def metrics_path(self) -> Path | None:
        """Where the metrics go, by either name; two different places is a usage error."""
        if self.json_path is None:
            return self.metrics_json
        if self.metrics_json is not None and self.metrics_json != self.json_path:
            raise typer.BadParameter("give --metrics-json or --json, not both", param_hint="--json")
        return self.json_path


@dataclass(frozen=True)
class InputOptions:
    """How the log is read: its format, and the options of the format's reader."""

    log_format: Annotated[
        str | None,
        typer.Option("--format", help=f"Force the input format ({', '.join(FORMATS)})."),
    ] = None
    columns: Annotated[
        str | None,
        typer.Option(
            "--columns",
            help="CSV: map roles to header names, e.g. 'speed=GPS Speed,ax=AccX'. Roles: time, "
            "ax, ay, az, speed, course, lat, lon, alt, rel_alt, pressure.",
        ),
    ] = None
    speed_unit: Annotated[
        str | None,
        typer.Option("--speed-unit", help="CSV: GPS speed unit (m/s, km/h, knots, mph)."),
    ] = None
    accel_unit: Annotated[
        str | None, typer.Option("--accel-unit", help="CSV: accelerometer unit (g, m/s^2).")
    ] = None
    provider: Annotated[
        str | None, typer.Option("--provider", help="GnssLogger: fix provider (GPS, FLP, NLP).")
    ] = None

    def reader_options(self) -> ReaderOptions:
        """The reader's options, checked; a bad value is a usage error (exit 2)."""
        try:
            return ReaderOptions.from_cli(
                columns=self.columns,
                speed_unit=self.speed_unit,
                accel_unit=self.accel_unit,
                provider=self.provider,
            )
        except UsageError as exc:
            raise bad_parameter(exc) from None


def _number_or_auto(value: str, option: str) -> float | None:
    if value.strip().lower() == "auto":
        return None
    try:
        return float(value)
    except ValueError:
        raise typer.BadParameter(
            f"expected 'auto' or a number, got {value!r}", param_hint=option
        ) from None


def build_config(
    methods: MethodOptions,
    outages: OutageOptions,
    predictor: PredictorOptions | None = None,
    *,
    default_methods: tuple[str, ...],
) -> ReplayConfig:
    """The option groups -> one ReplayConfig; an option that cannot be used is a usage error."""
    try:
        names = tuple(parse_method(m) for m in (methods.method or default_methods))
    except ValueError as exc:
        raise typer.BadParameter(str(exc), param_hint="--method") from None
    try:
        windows = tuple(parse_outage(o) for o in (outages.outage or ()))
    except ValueError as exc:
        raise typer.BadParameter(str(exc), param_hint="--outage") from None
    if methods.forward is not None:
        try:
            parse_forward(methods.forward)
        except ValueError as exc:
            raise typer.BadParameter(str(exc), param_hint="--forward") from None
    if methods.start < 0:
        raise typer.BadParameter("must be 0 or more seconds", param_hint="--start")
    grade = "off" if methods.no_grade else methods.grade.strip().lower()
    if grade not in GRADE_MODES:
        raise typer.BadParameter(
            f"expected one of {', '.join(GRADE_MODES)}, got {methods.grade!r}", param_hint="--grade"
        )
    lag = _number_or_auto(methods.gps_lag, "--gps-lag")
    if lag is not None and not 0 <= lag <= 60:
        raise typer.BadParameter("must be 'auto' or 0 to 60 seconds", param_hint="--gps-lag")
    return ReplayConfig(
        methods=names,
        start_s=methods.start,
        bias_counts=_number_or_auto(methods.bias, "--bias"),
        gps_lag_s=lag,
        outages=windows,
        predict=not methods.no_predict,
        grade=grade,
        forward_axis=methods.forward,
        predictor=(predictor or PredictorOptions()).params(),
    )


def with_option_groups(command: Callable[..., Any]) -> Callable[..., Any]:
    """`command` as typer should see it: each parameter typed as an option group becomes that
    group's options, at its place; the command is called with the group built from them."""
    hints = typing.get_type_hints(command, include_extras=True)
    parameters: list[inspect.Parameter] = []
    groups: dict[str, type] = {}
    for parameter in inspect.signature(command).parameters.values():
        kind = hints.get(parameter.name, parameter.annotation)
        if not (isinstance(kind, type) and dataclasses.is_dataclass(kind)):
            parameters.append(parameter.replace(kind=parameter.KEYWORD_ONLY, annotation=kind))
            continue
        groups[parameter.name] = kind
        options = typing.get_type_hints(kind, include_extras=True)
        for item in dataclasses.fields(kind):
            parameters.append(
                inspect.Parameter(
                    item.name,
                    parameter.KEYWORD_ONLY,
                    default=item.default,
                    annotation=options[item.name],
                )
            )
    names = [p.name for p in parameters]
    if len(set(names)) != len(names):
        raise TypeError(f"{command.__name__}: an option is declared twice: {sorted(names)}")

    @functools.wraps(command)
    def attached(**values: Any) -> Any:
        for name, group in groups.items():
            values[name] = group(**{f.name: values.pop(f.name) for f in dataclasses.fields(group)})
        return command(**values)

    attached.__signature__ = inspect.Signature(parameters)  # type: ignore[attr-defined]
    attached.__annotations__ = {p.name: p.annotation for p in parameters}
    return attached
