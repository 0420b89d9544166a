"""The `gpsg-viz` command: parse options into one configuration, then read, replay, record."""

from __future__ import annotations

import contextlib
import hashlib
import json
import signal
import sys
import traceback
from collections.abc import Iterator
from pathlib import Path
from typing import Annotated

import typer

from gpsg_viz import __version__
from gpsg_viz.atomic import atomic_output
from gpsg_viz.config import (
    DEFAULT_METHODS,
    PredictorParams,
    ReplayConfig,
    parse_method,
    parse_outage,
)
from gpsg_viz.errors import GpsgError
from gpsg_viz.logs import FORMATS, read_log
from gpsg_viz.logs.model import parse_axis

app = typer.Typer(
    name="gpsg-viz",
    help="Replay GPS + G-sensor car-navigation logs through the thesis speed-correction "
    "method and save every intermediate as a Rerun recording (.rrd).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
_state = {"debug": False, "quiet": False}


def _say(message: str) -> None:
    if not _state["quiet"]:
        typer.echo(message, err=True)


@contextlib.contextmanager
def _user_errors() -> Iterator[None]:
    """Turn the errors a user can act on into one line and exit 1; no traceback unless --debug."""
    try:
        yield
    except GpsgError as exc:
        if _state["debug"]:
            traceback.print_exc()
        typer.echo(f"gpsg-viz: error: {exc}", err=True)
        raise typer.Exit(1) from None
    except KeyboardInterrupt:
        typer.echo("gpsg-viz: interrupted; no output was changed", err=True)
        raise typer.Exit(130) from None
    except Exception as exc:  # a bug of ours: still one line, the traceback behind --debug
        if _state["debug"]:
            traceback.print_exc()
        typer.echo(
            f"gpsg-viz: internal error: {type(exc).__name__}: {exc} "
            "(run with --debug for the traceback, and please report it)",
            err=True,
        )
        raise typer.Exit(1) from None


def _file_sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _parse_number_or_auto(value: str, option: str) -> float | None:
    if value.strip().lower() == "auto":
        return None
    try:
        return float(value)
    except ValueError:
        raise typer.BadParameter(
            f"expected 'auto' or a number, got {value!r}", param_hint=option
        ) from None


@app.callback()
def _global(
    debug: Annotated[
        bool, typer.Option("--debug", help="Show Python tracebacks on errors.")
    ] = False,
    version: Annotated[bool, typer.Option("--version", help="Print the version and exit.")] = False,
) -> None:
    _state["debug"] = debug
    if version:
        typer.echo(f"gpsg-viz {__version__}")
        raise typer.Exit(0)


@app.command()
def replay(
    log: Annotated[
        Path, typer.Argument(metavar="LOG", help="Device log to replay (native format).")
    ],
    save: Annotated[
        Path | None, typer.Option("--save", help="Write the Rerun recording here (.rrd).")
    ] = None,
    method: Annotated[
        list[str] | None,
        typer.Option(
            "--method",
            help="Correction method, repeatable: vd:T (velocity difference, T km/h) or ad "
            "(acceleration difference on VD T=9). The uncorrected 'sensor' is always included. "
            f"Default: {' '.join(DEFAULT_METHODS)}.",
        ),
    ] = None,
    start: Annotated[
        float, typer.Option("--start", help="Seconds from the log start where the method begins.")
    ] = 7.0,
    bias: Annotated[
        str, typer.Option("--bias", help="Static bias in counts, or 'auto' (stationary mean).")
    ] = "auto",
    gps_lag: Annotated[
        str,
        typer.Option(
            "--gps-lag",
            help="Seconds GPS speed lags the accelerometer, or 'auto' to estimate it "
            "(0 = the thesis's own processing).",
        ),
    ] = "auto",
    outage: Annotated[
        list[str] | None,
        typer.Option(
            "--outage",
            help="Withhold GPS from START[:END] seconds (no END = to the end); repeatable.",
        ),
    ] = None,
    no_predict: Annotated[
        bool, typer.Option("--no-predict", help="No LS prediction or virtual SOG in outages.")
    ] = False,
    metrics_json: Annotated[
        Path | None, typer.Option("--metrics-json", help="Write the metrics as JSON here.")
    ] = None,
    log_format: Annotated[
        str | None,
        typer.Option("--format", help=f"Force the input format ({', '.join(FORMATS)})."),
    ] = None,
    forward: Annotated[
        str | None,
        typer.Option("--forward", help="Forward axis with sign (+x, -y, ...); default: the log's."),
    ] = None,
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
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="Print nothing but errors.")] = False,
) -> None:
    """Replay LOG through every method and save the recording.

    Examples:

      gpsg-viz replay recordings/thesis_drive.log --save drive.rrd

      gpsg-viz replay drive.log --outage 74 --method vd:9 --method ad --metrics-json m.json
    """
    _state["quiet"] = quiet
    try:
        methods = tuple(parse_method(m) for m in (method or DEFAULT_METHODS))
    except ValueError as exc:
        raise typer.BadParameter(str(exc), param_hint="--method") from None
    try:
        outages = tuple(parse_outage(o) for o in (outage or ()))
    except ValueError as exc:
        raise typer.BadParameter(str(exc), param_hint="--outage") from None
    if forward is not None:
        try:
            parse_axis(forward)
        except ValueError as exc:
            raise typer.BadParameter(str(exc), param_hint="--forward") from None
    if start < 0:
        raise typer.BadParameter("must be 0 or more seconds", param_hint="--start")
    lag = _parse_number_or_auto(gps_lag, "--gps-lag")
    if lag is not None and not 0 <= lag <= 60:
        raise typer.BadParameter("must be 'auto' or 0 to 60 seconds", param_hint="--gps-lag")
    config = ReplayConfig(
        methods=methods,
        start_s=start,
        bias_counts=_parse_number_or_auto(bias, "--bias"),
        gps_lag_s=lag,
        outages=outages,
        predict=not no_predict,
        forward_axis=forward,
        predictor=PredictorParams(ls_min_points, ls_min_departure, ref_half_window),
    )
    with _user_errors():
        _run_replay(log, config, save, metrics_json, log_format)


def _run_replay(
    path: Path,
    config: ReplayConfig,
    save: Path | None,
    metrics_json: Path | None,
    log_format: str | None,
) -> None:
    from gpsg_viz.method.replay import replay as run_replay
    from gpsg_viz.report import metrics_document, summary_rows

    log = read_log(path, log_format)
    sha256 = _file_sha256(path)
    if log.diagnostics:
        _say(f"{path}: {len(log.diagnostics)} of {log.lines_read} lines skipped:")
        for diagnostic in log.diagnostics[:5]:
            _say(f"  line {diagnostic.line}: {diagnostic.reason}")
        if len(log.diagnostics) > 5:
            _say(f"  ... and {len(log.diagnostics) - 5} more (listed under /diagnostics)")
    result = run_replay(log, config)
    for warning in result.warnings:
        _say(f"{path}: warning: {warning}")
    if save is not None:
        from gpsg_viz.record import save_recording

        save_recording(save, log, result, sha256, path.name)
    if metrics_json is not None:
        document = metrics_document(result, str(path), sha256, log.format)
        with atomic_output(metrics_json) as temporary:
            temporary.write_text(json.dumps(document, indent=2) + "\n")
    if not _state["quiet"]:
        header, rows = summary_rows(result)
        _print_table(header, rows)
        tail = f"saved {save}" if save is not None else "no recording saved (use --save OUT.rrd)"
        how = "estimated" if result.lag is not None else "given"
        _say(
            f"{len(log.fixes)} epochs, bias {result.bias.counts:+.3f} counts, "
            f"GPS lag {result.gps_lag_s:.2f} s ({how}); {tail}"
        )


def _print_table(header: list[str], rows: list[list[str]]) -> None:
    widths = [max(len(str(c)) for c in column) for column in zip(header, *rows, strict=True)]
    for row in [header, *rows]:
        typer.echo("  ".join(str(c).rjust(w) for c, w in zip(row, widths, strict=True)))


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
) -> None:
    """Write a seeded synthetic drive like the thesis's (stand, accelerate, cruise, brake, twice).

    Example:

      gpsg-viz simulate drive.log --seed 7 --accel-hz 125 --truth drive_truth.csv
    """
    from gpsg_viz.logs.native_write import write_native_log, write_truth_csv
    from gpsg_viz.simulate import DriveParams, simulate_drive

    with _user_errors():
        params = DriveParams(seed=seed, duration_s=duration, accel_hz=accel_hz, gps_lag_s=gps_lag)
        drive = simulate_drive(params)
        for target in [out] + ([truth] if truth else []):
            if not (target.parent if str(target.parent) else Path(".")).is_dir():
                raise GpsgError("the folder does not exist", target)
        write_native_log(out, drive, params)
        if truth is not None:
            write_truth_csv(truth, drive)
        _say(f"wrote {out} ({duration:g} s, accelerometer {accel_hz} Hz, seed {seed})")


def _terminate(signum: int, _frame: object) -> None:
    """SIGTERM behaves like Ctrl-C, so temporary outputs are removed on the way out."""
    raise KeyboardInterrupt


def main() -> None:
    signal.signal(signal.SIGTERM, _terminate)
    try:
        app()
    except KeyboardInterrupt:
        typer.echo("gpsg-viz: interrupted; no output was changed", err=True)
        sys.exit(130)
