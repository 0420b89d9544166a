"""The `gpsg-viz` command: parse options into one configuration, then read, replay, record."""

from __future__ import annotations

import contextlib
import gc
import hashlib
import json
import os
import signal
import sys
import threading
import traceback
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from gpsg_viz import __version__
from gpsg_viz.atomic import atomic_output, check_output
from gpsg_viz.config import (
    ALL_METHODS,
    DEFAULT_METHODS,
    PredictorParams,
    ReplayConfig,
    parse_method,
    parse_outage,
)
from gpsg_viz.errors import ConfigError, GpsgError
from gpsg_viz.logs import FORMATS, read_log
from gpsg_viz.method.orientation import parse_forward

if TYPE_CHECKING:
    from gpsg_viz.record import Recording

app = typer.Typer(
    name="gpsg-viz",
    help="Replay GPS + G-sensor car-navigation logs through the thesis speed-correction "
    "method and save every intermediate as a Rerun recording (.rrd).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
HASH_READ_BYTES = 8 << 20  # read size of the input's hash (see _file_sha256)
_state = {"debug": False, "quiet": False, "interrupted": False, "told": False}
_notes: list[str] = []  # notices held back until the run succeeds (a refusal is one line)
_written: list[Path] = []  # outputs already renamed into place in this run


def _interrupted_line() -> str:
    if _written:  # the signal came after an output was complete: say so
        return f"gpsg-viz: interrupted; already written: {', '.join(map(str, _written))}"
    return "gpsg-viz: interrupted; no output was changed"


def _say(message: str) -> None:
    if not _state["quiet"]:
        typer.echo(message, err=True)


def _note(message: str) -> None:
    """A notice (skipped lines, warnings) shown once the run succeeded, never before an error."""
    _notes.append(message)


def _flush_notes() -> None:
    while _notes:
        _say(_notes.pop(0))


@contextlib.contextmanager
def _user_errors() -> Iterator[None]:
    """Turn the errors a user can act on into one line and exit 1; no traceback unless --debug."""
    _notes.clear()
    _written.clear()
    try:
        yield
    except GpsgError as exc:
        _notes.clear()
        if _state["debug"]:
            traceback.print_exc()
        typer.echo(f"gpsg-viz: error: {exc}", err=True)
        raise typer.Exit(1) from None
    except KeyboardInterrupt:
        _notes.clear()
        typer.echo(_interrupted_line(), err=True)
        _state["told"] = True
        raise typer.Exit(INTERRUPTED_EXIT) from None
    except (typer.TyperException, typer.Exit, typer.Abort):
        _notes.clear()
        raise  # usage errors (exit 2) and deliberate exits pass through
    except Exception as exc:  # a bug of ours: still one line, the traceback behind --debug
        _notes.clear()
        if _state["debug"]:
            traceback.print_exc()
        typer.echo(
            f"gpsg-viz: internal error: {type(exc).__name__}: {exc} "
            "(run with --debug for the traceback, and please report it)",
            err=True,
        )
        raise typer.Exit(1) from None
    _flush_notes()


def _file_sha256(path: Path) -> str:
    """The file's SHA-256, read in HASH_READ_BYTES pieces.

    The reads and hashlib run without the GIL, but the thread takes it back
    between pieces, and a main thread busy in Python (importing Rerun, running
    pynmea2) makes it wait up to the switch interval each time: with
    `hashlib.file_digest`'s 256 KB pieces, a day at 125 Hz took 0.75 s to hash
    instead of 0.3 s.
    """
    digest = hashlib.sha256()
    buffer = bytearray(HASH_READ_BYTES)
    view = memoryview(buffer)
    with path.open("rb", buffering=0) as handle:
        while size := handle.readinto(buffer):
            digest.update(view[:size])
    return digest.hexdigest()


def _sha256_in_background(path: Path) -> Callable[[], str]:
    """Start hashing `path` on a thread (hashlib runs without the GIL, so it overlaps the
    read); the returned function waits for the hex digest. A daemon thread: an error or
    an interrupt elsewhere does not wait for it. Only a regular file: the reader refuses
    anything else, and a pipe must not be opened twice."""
    if not path.is_file():
        return lambda: _file_sha256(path)
    found: dict[str, object] = {}

    def work() -> None:
        try:
            found["hex"] = _file_sha256(path)
        except OSError as exc:
            found["error"] = exc

    thread = threading.Thread(target=work, name="gpsg-sha256", daemon=True)
    thread.start()

    def result() -> str:
        thread.join()
        if "error" in found:
            raise GpsgError(f"cannot read the file: {found['error'].strerror}", path)
        return str(found["hex"])

    return result


def _parse_number_or_auto(value: str, option: str) -> float | None:
    if value.strip().lower() == "auto":
        return None
    try:
        return float(value)
    except ValueError:
        raise typer.BadParameter(
            f"expected 'auto' or a number, got {value!r}", param_hint=option
        ) from None


def _print_version(value: bool) -> None:
    if value:
        typer.echo(f"gpsg-viz {__version__}")
        raise typer.Exit(0)


@app.callback()
def _global(
    debug: Annotated[
        bool, typer.Option("--debug", help="Show Python tracebacks on errors.")
    ] = False,
    version: Annotated[
        bool,
        typer.Option(
            "--version", callback=_print_version, is_eager=True, help="Print the version and exit."
        ),
    ] = False,
) -> None:
    _state["debug"] = debug


# Options shared by `replay` and `compare` (their names are an interface: scripts use them).
MethodOption = Annotated[
    list[str] | None,
    typer.Option(
        "--method",
        help="Correction method, repeatable: vd:T (velocity difference, T km/h), ad "
        "(acceleration difference on VD T=9), kf (Kalman filter) or hold (last GPS speed held "
        "through outages: the baseline). The uncorrected "
        "'sensor' is always included.",
    ),
]
StartOption = Annotated[
    float, typer.Option("--start", help="Seconds from the log start where the method begins.")
]
BiasOption = Annotated[
    str, typer.Option("--bias", help="Static bias in counts, or 'auto' (stationary mean).")
]
LagOption = Annotated[
    str,
    typer.Option(
        "--gps-lag",
        help="Seconds GPS speed lags the accelerometer, or 'auto' to estimate it "
        "(0 = the thesis's own processing).",
    ),
]
OutageOption = Annotated[
    list[str] | None,
    typer.Option(
        "--outage", help="Withhold GPS from START[:END] seconds (no END = to the end); repeatable."
    ),
]
EveryOption = Annotated[
    float | None,
    typer.Option(
        "--outage-every",
        min=0.0,
        help="Sweep: an outage every this many seconds, each replayed alone and scored "
        "(with --outage-length).",
    ),
]
LengthOption = Annotated[
    float | None, typer.Option("--outage-length", min=0.0, help="Sweep: each outage's length, s.")
]
NoPredictOption = Annotated[
    bool, typer.Option("--no-predict", help="No LS prediction or virtual SOG in outages.")
]
FormatOption = Annotated[
    str | None, typer.Option("--format", help=f"Force the input format ({', '.join(FORMATS)}).")
]
ForwardOption = Annotated[
    str | None,
    typer.Option(
        "--forward",
        help="Forward axis: +x, -y, ..., a vector '0.1,-1,0', or 'auto' to estimate it from "
        "the GPS speed changes (phones); default: the log's.",
    ),
]
NoGradeOption = Annotated[
    bool,
    typer.Option("--no-grade", help="Do not compensate road grade (estimated from GPS altitude)."),
]
ColumnsOption = Annotated[
    str | None,
    typer.Option(
        "--columns",
        help="CSV: map roles to header names, e.g. 'speed=GPS Speed,ax=AccX'. Roles: time, "
        "ax, ay, az, speed, course, lat, lon, alt.",
    ),
]
SpeedUnitOption = Annotated[
    str | None, typer.Option("--speed-unit", help="CSV: GPS speed unit (m/s, km/h, knots, mph).")
]
AccelUnitOption = Annotated[
    str | None, typer.Option("--accel-unit", help="CSV: accelerometer unit (g, m/s^2).")
]
ProviderOption = Annotated[
    str | None, typer.Option("--provider", help="GnssLogger: fix provider (GPS, FLP, NLP).")
]
QuietOption = Annotated[bool, typer.Option("--quiet", "-q", help="Print nothing but errors.")]


def _build_config(
    method: list[str] | None,
    default_methods: tuple[str, ...],
    start: float,
    bias: str,
    gps_lag: str,
    outage: list[str] | None,
    no_predict: bool,
    forward: str | None,
    no_grade: bool = False,
    predictor: PredictorParams | None = None,
) -> ReplayConfig:
    """Options -> one ReplayConfig; any option that cannot be used is a usage error (exit 2)."""
    try:
        methods = tuple(parse_method(m) for m in (method or default_methods))
    except ValueError as exc:
        raise typer.BadParameter(str(exc), param_hint="--method") from None
    try:
        outages = tuple(parse_outage(o) for o in (outage or ()))
    except ValueError as exc:
        raise typer.BadParameter(str(exc), param_hint="--outage") from None
    if forward is not None:
        try:
            parse_forward(forward)
        except ValueError as exc:
            raise typer.BadParameter(str(exc), param_hint="--forward") from None
    if start < 0:
        raise typer.BadParameter("must be 0 or more seconds", param_hint="--start")
    lag = _parse_number_or_auto(gps_lag, "--gps-lag")
    if lag is not None and not 0 <= lag <= 60:
        raise typer.BadParameter("must be 'auto' or 0 to 60 seconds", param_hint="--gps-lag")
    return ReplayConfig(
        methods=methods,
        start_s=start,
        bias_counts=_parse_number_or_auto(bias, "--bias"),
        gps_lag_s=lag,
        outages=outages,
        predict=not no_predict,
        grade=not no_grade,
        forward_axis=forward,
        predictor=predictor or PredictorParams(),
    )


def _sweep_option(every: float | None, length: float | None) -> tuple[float, float] | None:
    if (every is None) != (length is None):
        raise typer.BadParameter(
            "give both --outage-every and --outage-length, or neither", param_hint="--outage-every"
        )
    if every is None or length is None:
        return None
    if every <= 0 or length <= 0:
        raise typer.BadParameter("both must be more than 0 seconds", param_hint="--outage-every")
    return every, length


@app.command()
def replay(
    log: Annotated[Path, typer.Argument(metavar="LOG", help="Device log to replay.")],
    save: Annotated[
        Path | None, typer.Option("--save", help="Write the Rerun recording here (.rrd).")
    ] = None,
    method: MethodOption = None,
    start: StartOption = 7.0,
    bias: BiasOption = "auto",
    gps_lag: LagOption = "auto",
    outage: OutageOption = None,
    outage_every: EveryOption = None,
    outage_length: LengthOption = None,
    no_predict: NoPredictOption = False,
    no_grade: NoGradeOption = False,
    metrics_json: Annotated[
        Path | None, typer.Option("--metrics-json", help="Write the metrics as JSON here.")
    ] = None,
    log_format: FormatOption = None,
    columns: ColumnsOption = None,
    speed_unit: SpeedUnitOption = None,
    accel_unit: AccelUnitOption = None,
    provider: ProviderOption = None,
    forward: ForwardOption = None,
    ls_min_points: Annotated[
        int, typer.Option("--ls-min-points", min=3, help="LS turn detector: points before a turn.")
    ] = PredictorParams.min_points,
    ls_min_departure: Annotated[
        float,
        typer.Option(
            "--ls-min-departure",
            min=0.0,
            help="LS turn detector: km/h a new point must leave the fitted line.",
        ),
    ] = PredictorParams.min_departure_kmh,
    ref_half_window: Annotated[
        int,
        typer.Option("--ref-half-window", min=0, help="Reference choice: compare a[p-w..p+w]."),
    ] = PredictorParams.ref_half_window,
    quiet: QuietOption = False,
) -> None:
    """Replay LOG through every method and save the recording.

    Default methods: vd:1 vd:5 vd:9 ad (plus the uncorrected sensor).

    Examples:

      gpsg-viz replay recordings/thesis_drive.log --save drive.rrd

      gpsg-viz replay drive.log --outage 74 --method vd:9 --method ad --metrics-json m.json

      gpsg-viz replay drive.log --outage-every 10 --outage-length 30 --method kf
    """
    _state["quiet"] = quiet
    options = _reader_options(columns, speed_unit, accel_unit, provider)
    predictor = PredictorParams(ls_min_points, ls_min_departure, ref_half_window)
    config = _build_config(
        method,
        DEFAULT_METHODS,
        start,
        bias,
        gps_lag,
        outage,
        no_predict,
        forward,
        no_grade,
        predictor,
    )
    swept = _sweep_option(outage_every, outage_length)
    with _user_errors():
        _run_replay(log, config, swept, save, metrics_json, log_format, options)


@contextlib.contextmanager
def _reading_progress(path: Path) -> Iterator[Callable[[int, int], None] | None]:
    """A progress bar on stderr while a log is read; none when quiet or not on a terminal."""
    if _state["quiet"] or not sys.stderr.isatty():
        yield None
        return
    from rich.console import Console
    from rich.progress import BarColumn, DownloadColumn, Progress, TimeRemainingColumn

    with Progress(
        f"reading {path.name}",
        BarColumn(),
        DownloadColumn(),
        TimeRemainingColumn(),
        console=Console(stderr=True),
        transient=True,
    ) as bar:
        task = bar.add_task("read", total=None)

        def advance(done: int, total: int) -> None:
            bar.update(task, completed=done, total=total)

        yield advance


def _reader_options(
    columns: str | None, speed_unit: str | None, accel_unit: str | None, provider: str | None
) -> dict[str, object]:
    """The readers' keywords from the CLI options (each reader takes the ones it knows)."""
    mapping = None
    if columns:
        mapping = {}
        for item in columns.split(","):
            role, sep, name = item.partition("=")
            if not sep or not role.strip() or not name.strip():
                raise typer.BadParameter(
                    f"expected ROLE=HEADER[,ROLE=HEADER...], got {item!r}", param_hint="--columns"
                )
            mapping[role.strip().lower()] = name.strip()
    return {
        "columns": mapping,
        "speed_unit": speed_unit,
        "accel_unit": accel_unit,
        "provider": provider,
    }


def _read(path: Path, log_format: str | None, options: dict[str, object]):
    """Read a log and say what was skipped (first five, with line numbers)."""
    with _reading_progress(path) as progress:
        log = read_log(path, log_format, progress=progress, options=options)
    _check_interrupted()  # a Ctrl-C swallowed while reading must not pass as a skipped line
    if log.diagnostics:
        _note(f"{path}: {len(log.diagnostics)} of {log.lines_read} lines skipped:")
        for diagnostic in log.diagnostics[:5]:
            _note(f"  line {diagnostic.line}: {diagnostic.reason}")
        if len(log.diagnostics) > 5:
            _note(f"  ... and {len(log.diagnostics) - 5} more (listed under /diagnostics)")
    return log


def _windows(log, config: ReplayConfig, swept: tuple[float, float] | None) -> list | None:
    """Check the configuration against the log before any work; the sweep's outage windows."""
    from gpsg_viz.method.replay import check_config
    from gpsg_viz.method.sweep import sweep_windows

    check_config(log, config)
    if swept is None:
        return None
    windows = sweep_windows(log, config, *swept)
    if not windows:
        raise ConfigError(
            f"no {swept[1]:g} s outage fits in the log after --start ({log.duration_s:g} s long)",
            log.path,
        )
    return windows


def _replay_and_sweep(log, config: ReplayConfig, windows: list | None):
    from gpsg_viz.method.replay import replay as run_replay
    from gpsg_viz.method.sweep import sweep

    result = run_replay(log, config)
    for warning in result.warnings:
        _note(f"{log.path}: warning: {warning}")
    sweep_result = sweep(log, config, windows) if windows is not None else None
    return result, sweep_result


@contextlib.contextmanager
def _recording(
    save: Path | None, log, config: ReplayConfig, sha256: str, input_name: str
) -> Iterator[Recording | None]:
    """The .rrd being written for `--save`, or None without it."""
    if save is None:
        yield None
        return
    from gpsg_viz.record import open_recording

    with open_recording(save, log, config.to_json(), sha256, input_name) as recording:
        yield recording


def _run_replay(
    path: Path,
    config: ReplayConfig,
    swept: tuple[float, float] | None,
    save: Path | None,
    metrics_json: Path | None,
    log_format: str | None,
    options: dict[str, object],
) -> None:
    from gpsg_viz.report import metrics_document, summary_rows, sweep_rows, text_table

    for target in (save, metrics_json):  # before the work: a second output failing late
        if target is not None:  # would leave the first one written
            check_output(target)
    pending_sha256 = _sha256_in_background(path)
    if save is not None:
        # Rerun's import (~0.3 s, one CPU) while the input is hashed, rather than
        # after the read, whose workers already keep both CPUs busy
        import gpsg_viz.record  # noqa: F401
    with _imports_frozen():
        log = _read(path, log_format, options)
        sha256 = pending_sha256()
        windows = _windows(log, config, swept)
        with _recording(save, log, config, sha256, path.name) as recording:
            if recording is not None:
                recording.record_samples()  # Rerun writes them while the method runs
            result, sweep_result = _replay_and_sweep(log, config, windows)
            _check_interrupted()
            if recording is not None:
                recording.record_replay(result, sweep_result)
    if save is not None:
        _written.append(save)
    if metrics_json is not None:
        document = metrics_document(result, str(path), sha256, log.format, sweep_result)
        with atomic_output(metrics_json) as temporary:
            temporary.write_text(json.dumps(document, indent=2) + "\n")
        _written.append(metrics_json)
    _flush_notes()
    if not _state["quiet"]:
        typer.echo(text_table(*summary_rows(result)))
        if sweep_result is not None:
            typer.echo(f"\noutage sweep: {len(sweep_result.windows)} windows of {swept[1]:g} s")
            typer.echo(text_table(*sweep_rows(sweep_result)))
        tail = f"saved {save}" if save is not None else "no recording saved (use --save OUT.rrd)"
        how = "estimated" if result.lag is not None else "given"
        _say(
            f"{len(log.fixes)} epochs, bias {result.bias.counts:+.3f} counts, "
            f"GPS lag {result.gps_lag_s:.2f} s ({how}); {tail}"
        )


@contextlib.contextmanager
def _imports_frozen() -> Iterator[None]:
    """The objects alive now (the modules, mostly) are left out of garbage collection
    until the block ends: the read and the method trigger the collector ~300 times
    on a day's log, and each full pass walked them all again (a day: 0.04 s)."""
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()


@app.command()
def compare(
    logs: Annotated[list[Path], typer.Argument(metavar="LOG...", help="Logs to replay.")],
    method: MethodOption = None,
    start: StartOption = 7.0,
    bias: BiasOption = "auto",
    gps_lag: LagOption = "auto",
    outage: OutageOption = None,
    outage_every: EveryOption = None,
    outage_length: LengthOption = None,
    no_predict: NoPredictOption = False,
    no_grade: NoGradeOption = False,
    log_format: FormatOption = None,
    columns: ColumnsOption = None,
    speed_unit: SpeedUnitOption = None,
    accel_unit: AccelUnitOption = None,
    provider: ProviderOption = None,
    forward: ForwardOption = None,
    as_json: Annotated[
        bool, typer.Option("--json", help="Print one metrics document per log as a JSON list.")
    ] = False,
) -> None:
    """Replay each LOG with every method and print the scores; no recording is written.

    Default methods: vd:1 vd:5 vd:9 ad kf hold (plus the uncorrected sensor). For regression
    checks in scripts.

    Examples:

      gpsg-viz compare recordings/thesis_drive.log --outage-every 10 --outage-length 30

      gpsg-viz compare a.log b.log --outage 60:90 --json > scores.json
    """
    from gpsg_viz.report import (
        metrics_document,
        ranking,
        ranking_line,
        summary_rows,
        sweep_rows,
        text_table,
    )

    _state["quiet"] = as_json or _state["quiet"]
    options = _reader_options(columns, speed_unit, accel_unit, provider)
    config = _build_config(
        method, ALL_METHODS, start, bias, gps_lag, outage, no_predict, forward, no_grade
    )
    swept = _sweep_option(outage_every, outage_length)
    documents = []
    with _user_errors():
        if not outage and swept is None:
            _note(
                "no --outage or --outage-every given: nothing will be scored against withheld GPS"
            )
        for path in logs:
            log = _read(path, log_format, options)
            result, sweep_result = _replay_and_sweep(log, config, _windows(log, config, swept))
            _flush_notes()
            ranked = ranking(result, sweep_result)
            if as_json:
                sha256 = _file_sha256(path)
                document = metrics_document(result, str(path), sha256, log.format, sweep_result)
                document["ranking"] = ranked
                documents.append(document)
                continue
            typer.echo(f"== {path} ({len(log.fixes)} epochs, GPS lag {result.gps_lag_s:.2f} s)")
            typer.echo(text_table(*summary_rows(result)))
            if sweep_result is not None:
                typer.echo(f"outage sweep: {len(sweep_result.windows)} windows")
                typer.echo(text_table(*sweep_rows(sweep_result)))
            typer.echo(ranking_line(ranked))
            typer.echo("")
    if as_json:
        typer.echo(json.dumps(documents, indent=2))


@app.command()
def info(
    log: Annotated[Path, typer.Argument(metavar="LOG", help="Device log to describe.")],
    log_format: FormatOption = None,
    columns: ColumnsOption = None,
    speed_unit: SpeedUnitOption = None,
    accel_unit: AccelUnitOption = None,
    provider: ProviderOption = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the summary as JSON.")] = False,
) -> None:
    """Describe LOG: format, duration, fixes and samples, rates, GPS gaps, skipped lines.

    Examples:

      gpsg-viz info recordings/thesis_drive.log

      gpsg-viz info drive.csv --json | jq .gps_gaps
    """
    from gpsg_viz.logs.summary import log_summary, summary_lines

    options = _reader_options(columns, speed_unit, accel_unit, provider)
    with _user_errors():
        summary = log_summary(read_log(log, log_format, options=options))
    if as_json:
        typer.echo(json.dumps(summary, indent=2))
    else:
        typer.echo("\n".join(summary_lines(summary)))


@app.command()
def simulate(
    out: Annotated[
        Path,
        typer.Argument(metavar="OUT", help="Where to write the synthetic log (native format)."),
    ],
    seed: Annotated[int, typer.Option("--seed", help="Random seed; same seed, same log.")] = 2009,
    duration: Annotated[
        float, typer.Option("--duration", min=1.0, help="Seconds of log; the drive repeats.")
    ] = 125.0,
    accel_hz: Annotated[
        int, typer.Option("--accel-hz", min=1, max=1000, help="Accelerometer samples per second.")
    ] = 1,
    gps_lag: Annotated[
        float, typer.Option("--gps-lag", min=0.0, help="Seconds GPS speed lags the true speed.")
    ] = 5.0,
    truth: Annotated[
        Path | None, typer.Option("--truth", help="Also write the true speed per epoch as CSV.")
    ] = None,
    grade: Annotated[
        str,
        typer.Option(
            "--grade",
            help="Road grade: flat, hills, steady (+2 %), descent (-2 %), or a CSV of "
            "distance_m,grade_percent. Graded roads add GGA sentences with altitude.",
        ),
    ] = "flat",
) -> None:
    """Write a seeded synthetic drive like the thesis's (stand, accelerate, cruise, brake, twice).

    Example:

      gpsg-viz simulate drive.log --seed 7 --accel-hz 125 --truth drive_truth.csv

      gpsg-viz simulate hilly.log --grade hills --duration 600
    """
    from gpsg_viz.simulate import DriveParams, simulate_drive
    from gpsg_viz.simulate.native_writer import write_native_log, write_truth_csv

    with _user_errors():
        try:
            params = DriveParams(
                seed=seed, duration_s=duration, accel_hz=accel_hz, gps_lag_s=gps_lag, grade=grade
            )
        except GpsgError:
            raise
        except ValueError as exc:
            raise typer.BadParameter(str(exc), param_hint="--grade") from None
        drive = simulate_drive(params)
        for target in [out] + ([truth] if truth else []):
            if not (target.parent if str(target.parent) else Path(".")).is_dir():
                raise GpsgError("the folder does not exist", target)
        write_native_log(out, drive, params)
        if truth is not None:
            write_truth_csv(truth, drive)
        _say(f"wrote {out} ({duration:g} s, accelerometer {accel_hz} Hz, seed {seed})")


def _terminate(signum: int, _frame: object) -> None:
    """SIGINT and SIGTERM: KeyboardInterrupt, so temporary outputs are removed on the way out.

    The flag stays set even when a library swallows the KeyboardInterrupt
    (pynmea2 converts fields under a bare `except:`), and `_check_interrupted`
    raises it again before any output is written.
    """
    _state["interrupted"] = True
    raise KeyboardInterrupt


def _check_interrupted() -> None:
    if _state["interrupted"]:
        raise KeyboardInterrupt


INTERRUPTED_EXIT = 130


def _ignore_signals() -> None:
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, signal.SIG_IGN)


def _exit_interrupted() -> None:
    """Say it once and exit 130 at once.

    os._exit, not sys.exit: a KeyboardInterrupt that once passed through C code
    evaluating Python (imports of numpy, pydantic) makes CPython end the
    process with SIGINT after a clean sys.exit, whatever signal it was.
    Temporary outputs are already removed on the way here.
    """
    _ignore_signals()  # exiting anyway: a second signal must not interrupt the exit
    if not _state["told"]:
        typer.echo(_interrupted_line(), err=True)
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    os._exit(INTERRUPTED_EXIT)


def main() -> None:
    try:  # the handlers too: a signal can come while they are installed
        signal.signal(signal.SIGINT, _terminate)
        signal.signal(signal.SIGTERM, _terminate)
        app()
    except KeyboardInterrupt:
        _exit_interrupted()
    except SystemExit as exc:
        if exc.code == INTERRUPTED_EXIT:  # ours, or typer's when the signal came while parsing
            _exit_interrupted()
        _ignore_signals()  # the run is over: a signal now would only hide its exit status
        raise
