"""Every option of the commands, declared once, in groups the commands attach.

A group is a frozen dataclass whose fields are typer options. A command names
a group as one parameter (`methods: MethodOptions`); `with_option_groups`
spreads that parameter into the group's options for typer (so `--help` lists
each with its help), and hands the command the group built from them. The
option names are an interface: users' scripts use them.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import inspect
import typing
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

import typer
from typer import _click  # typer's own copy of click: its types are not click's

from gpsg_viz.calibration.orientation import parse_forward
from gpsg_viz.config import (
    DEFAULT_METHODS,
    GRADE_MODES,
    PredictorParams,
    ReplayConfig,
    parse_method,
    parse_outage,
)
from gpsg_viz.errors import UsageError
from gpsg_viz.logs import FORMATS
from gpsg_viz.logs.csv.unit_names import ACCEL_UNITS, SPEED_UNITS
from gpsg_viz.logs.options import ReaderOptions
from gpsg_viz.pipeline.forked import usable_cpus
from gpsg_viz.sinks import Sinks, connect_url

from .output import bad_parameter


def completing(*choices: str) -> Callable[[str], list[str]]:
    """A shell completion of an option's value: the choices that start as typed."""

    def complete(incomplete: str) -> list[str]:
        return [choice for choice in choices if choice.startswith(incomplete)]

    return complete


def methods_shown(methods: tuple[str, ...]) -> str:
    """A command's default methods as its --help shows them."""
    return " ".join(methods)


Quiet = Annotated[bool, typer.Option("--quiet", "-q", help="Print nothing but errors.")]
# the outage options compare's group and the fleet's share, declared once for both
OutageOption = Annotated[
    list[str] | None,
    typer.Option(
        "--outage",
        metavar="START[:END]",
        show_default="none",
        help="Withhold GPS from START[:END] seconds (no END = to the end); repeatable.",
    ),
]
OutageEveryOption = Annotated[
    float | None,
    typer.Option(
        "--outage-every",
        metavar="SECONDS",
        click_type=_click.types.FloatRange(0.0, min_open=True),  # 0 is no sweep: refused
        show_default="none",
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
            metavar="NAME",
            show_default=methods_shown(DEFAULT_METHODS),  # compare's and fleet's: their own
            autocompletion=completing("vd:1", "vd:5", "vd:9", "ad", "kf", "hold"),
            help="Correction method, repeatable: vd:T (velocity difference, T km/h), ad "
            "(acceleration difference on VD T=9), kf (Kalman filter; its parameters as "
            "kf:NAME=VALUE,... with NAME a KalmanParams field, e.g. kf:gate_sigma=4) or hold "
            "(last GPS speed held through outages: the baseline). The uncorrected "
            "'sensor' is always included.",
        ),
    ] = None
    start: Annotated[
        float,
        typer.Option(
            "--start", metavar="SECONDS", help="Seconds from the log start where the method begins."
        ),
    ] = 7.0
    bias: Annotated[
        str,
        typer.Option(
            "--bias",
            metavar="COUNTS|auto",
            help="Static bias in counts, or 'auto': the mean over the stationary window at the "
            "start, else the least-squares bias against the GPS speed changes before the first "
            "outage.",
        ),
    ] = "auto"
    gps_lag: Annotated[
        str,
        typer.Option(
            "--gps-lag",
            metavar="SECONDS|auto",
            help="Seconds GPS speed lags the accelerometer, or 'auto' to estimate it "
            "(0 = the thesis's own processing).",
        ),
    ] = "auto"
    forward: Annotated[
        str | None,
        typer.Option(
            "--forward",
            metavar="AXIS",
            show_default="the log's (native), auto (CSV, GnssLogger)",
            help="Forward axis: +x, -y, ..., a vector '0.1,-1,0', or 'auto' to estimate it from "
            "the GPS speed changes.",
        ),
    ] = None
    no_predict: Annotated[
        bool, typer.Option("--no-predict", help="No LS prediction or virtual SOG in outages.")
    ] = False
    grade: Annotated[
        str,
        typer.Option(
            "--grade",
            metavar="MODE",
            autocompletion=completing(*GRADE_MODES),
            help="Road grade taken off the forward axis: auto (the barometer where the log has "
            "one, else the gyroscope where the history says it pays, else GPS altitude on "
            "native logs), baro, gyro (the gyroscope's pitch, kf), gps (altitude) or off.",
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
        typer.Option(
            "--outage-length",
            metavar="SECONDS",
            click_type=_click.types.FloatRange(0.0, min_open=True),
            show_default="none",
            help="Sweep: each outage's length, s.",
        ),
    ] = None
    jobs: Annotated[
        int | None,
        typer.Option(
            "--jobs",
            metavar="N",
            click_type=_click.types.IntRange(1),
            show_default="one a CPU",
            help="Sweep: how many processes share its refits (forked from this one, on "
            "Linux; 1: this process alone). The scores are the same whatever N.",
        ),
    ] = None

    def processes(self) -> int:
        """--jobs, or one process a CPU this one may use."""
        return self.jobs if self.jobs is not None else usable_cpus()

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
            metavar="SECONDS[,...]",
            show_default="none",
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
            metavar="FILE",
            show_default="none",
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
            show_default="found by name",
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
        typer.Option(
            "--ls-min-points", metavar="N", min=3, help="LS turn detector: points before a turn."
        ),
    ] = PredictorParams.min_points
    ls_min_departure: Annotated[
        float,
        typer.Option(
            "--ls-min-departure",
            metavar="KMH",
            min=0.0,
            help="LS turn detector: km/h a new point must leave the fitted line.",
        ),
    ] = PredictorParams.min_departure_kmh
    ref_half_window: Annotated[
        int,
        typer.Option(
            "--ref-half-window", metavar="N", min=0, help="Reference choice: compare a[p-w..p+w]."
        ),
    ] = PredictorParams.ref_half_window

    def params(self) -> PredictorParams:
        return PredictorParams(self.ls_min_points, self.ls_min_departure, self.ref_half_window)


@dataclass(frozen=True)
class RecordingOptions:
    """Where `replay`'s recording goes: a file, a viewer spawned or running, standard output."""

    save: Annotated[
        Path | None,
        typer.Option(
            "--save",
            metavar="OUT.rrd",
            show_default="none",
            help="Write the Rerun recording here (.rrd).",
        ),
    ] = None
    spawn: Annotated[
        bool, typer.Option("--spawn", help="Open a Rerun viewer and stream the recording to it.")
    ] = False
    connect: Annotated[
        str | None,
        typer.Option(
            "--connect",
            metavar="ADDR",
            show_default="none",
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
        typer.Option(
            "--metrics-json",
            metavar="PATH",
            show_default="none",
            help="Write the metrics document (JSON) to this file.",
        ),
    ] = None
    export: Annotated[
        Path | None,
        typer.Option(
            "--export",
            metavar="OUT.csv|OUT.parquet|OUT.mcap",
            show_default="none",
            help="Write one row per epoch (GPS, every method's speed and flags, the filter's "
            "state, the calibrations) as CSV, Parquet or MCAP (Foxglove, PlotJuggler), by "
            "the extension.",
        ),
    ] = None
    as_json: Annotated[  # as compare's and info's: the document on standard output
        bool,
        typer.Option(
            "--json",
            help="Print the metrics document to standard output instead of the tables (as "
            "compare and info do); `--json PATH` is the old spelling of --metrics-json PATH.",
        ),
    ] = False

    def metrics_path(self) -> Path | None:
        """The file the metrics are written to (--metrics-json), or None."""
        return self.metrics_json


@dataclass(frozen=True)
class InputOptions:
    """How the log is read: its format, and the options of the format's reader."""

    log_format: Annotated[
        str | None,
        typer.Option(
            "--format",
            metavar="FORMAT",
            show_default="by content",
            autocompletion=completing(*FORMATS),
            help=f"Force the input format ({', '.join(FORMATS)}).",
        ),
    ] = None
    columns: Annotated[
        str | None,
        typer.Option(
            "--columns",
            metavar="ROLE=NAME,...",
            show_default="found by name",
            help="CSV: map roles to header names, e.g. 'speed=GPS Speed,ax=AccX'. Roles: time, "
            "ax, ay, az, speed, course, lat, lon, alt, rel_alt, pressure, and gx, gy, gz (the "
            "gyroscope's rates about the axes of ax, ay, az: all three or none).",
        ),
    ] = None
    speed_unit: Annotated[
        str | None,
        typer.Option(
            "--speed-unit",
            metavar="UNIT",
            show_default="the header's, else m/s",
            autocompletion=completing(*SPEED_UNITS),
            help="CSV: GPS speed unit (m/s, km/h, knots, mph).",
        ),
    ] = None
    accel_unit: Annotated[
        str | None,
        typer.Option(
            "--accel-unit",
            metavar="UNIT",
            show_default="the header's, else by size",
            autocompletion=completing(*ACCEL_UNITS),
            help="CSV: accelerometer unit (g, m/s^2).",
        ),
    ] = None
    provider: Annotated[
        str | None,
        typer.Option(
            "--provider",
            metavar="NAME",
            show_default="GPS",
            autocompletion=completing("GPS", "FLP", "NLP"),
            help="GnssLogger: fix provider (GPS, FLP, NLP).",
        ),
    ] = None

    def reader_options(self) -> ReaderOptions:
        """The reader's options, checked; a bad value (or --format) is a usage error (exit 2)."""
        if self.log_format is not None and self.log_format not in FORMATS:
            known = ", ".join(sorted(FORMATS))
            raise typer.BadParameter(
                f"unknown format {self.log_format!r} (known: {known})", param_hint="'--format'"
            )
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


def _shown(annotation: Any, default: str) -> Any:
    """An option's annotation with `default` as the default its --help shows."""
    kind, *extras = typing.get_args(annotation)
    extras = [copy.copy(extra) for extra in extras]
    for extra in extras:
        if isinstance(extra, typer.models.OptionInfo):
            extra.show_default = default
    return Annotated[(kind, *extras)]  # type: ignore[valid-type]


def with_option_groups(
    command: Callable[..., Any] | None = None, *, defaults: Mapping[str, str] | None = None
) -> Any:
    """`command` as typer should see it: each parameter typed as an option group becomes that
    group's options, at its place; the command is called with the group built from them.

    `defaults` (field name -> words) are the defaults this command's --help shows for group
    options whose default depends on the command (compare runs more methods than replay)."""
    if command is None:
        return functools.partial(with_option_groups, defaults=defaults)
    shown = dict(defaults or {})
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
            annotation = options[item.name]
            if item.name in shown:
                annotation = _shown(annotation, shown.pop(item.name))
            parameters.append(
                inspect.Parameter(
                    item.name, parameter.KEYWORD_ONLY, default=item.default, annotation=annotation
                )
            )
    names = [p.name for p in parameters]
    if shown:
        raise TypeError(f"{command.__name__}: defaults for options it lacks: {sorted(shown)}")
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
