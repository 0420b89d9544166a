"""`gpsg-viz simulate`: a seeded synthetic drive, written as a native log or as a device
class's log (gpsg_viz.simulate.devices)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from gpsg_viz.errors import GpsgError
from gpsg_viz.simulate.devices import DEVICE_CLASSES, NATIVE, SENSORLOGGER, device_class

from ..options import Quiet
from ..output import session

USAGE_EXIT = 2  # click's exit status for a usage error
_SET_BY_CLASS = {"accel_hz": "--accel-hz", "gps_lag": "--gps-lag", "grade": "--grade"}


def _usage_error(message: str) -> typer.Exit:
    """A usage error as one line on stderr (exit 2), where click's box would wrap it."""
    typer.echo(f"gpsg-viz: error: {message}", err=True)
    return typer.Exit(USAGE_EXIT)


def _given(ctx: typer.Context, name: str) -> bool:
    """Whether the option was given (command line or environment), not left at its default.

    By the source's name: typer's click and the click package have their own enums."""
    source = ctx.get_parameter_source(name)
    return source is not None and source.name not in ("DEFAULT", "DEFAULT_MAP")


def _check_folders(out: Path, truth: Path | None) -> None:
    for target in [out] + ([truth] if truth else []):
        if not (target.parent if str(target.parent) else Path(".")).is_dir():
            raise GpsgError("the folder does not exist", target)


def simulate(
    ctx: typer.Context,
    out: Annotated[
        Path,
        typer.Argument(
            metavar="OUT",
            help="Where to write the synthetic log (native format, or the device class's; "
            "with --format sensorlogger a folder, or a .zip).",
        ),
    ],
    seed: Annotated[int, typer.Option("--seed", help="Random seed; same seed, same log.")] = 2009,
    duration: Annotated[
        float,
        typer.Option(
            "--duration",
            min=1.0,
            help="Seconds of log; the drive repeats. With --device: the class's own unless given.",
        ),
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
            help="Road grade: flat, hills, steady (+2 %), descent (-2 %), rolling (highway, "
            "within +-4.5 %), or a CSV of distance_m,grade_percent. Graded roads add GGA "
            "sentences with altitude.",
        ),
    ] = "flat",
    device: Annotated[
        str | None,
        typer.Option(
            "--device",
            metavar="NAME",
            help="Emulate a device class (listed above) instead: its log format, sensor, "
            "mount and drive; --accel-hz, --gps-lag and --grade are the class's. "
            "Default: the thesis replica, native.",
        ),
    ] = None,
    log_format: Annotated[
        str | None,
        typer.Option(
            "--format",
            metavar="FORMAT",
            help="sensorlogger: write the drive as a Sensor Logger export with its gyroscope "
            "and orientation (a folder, or a .zip where OUT ends in .zip) instead.",
        ),
    ] = None,
    quiet: Quiet = False,
) -> None:
    """Write a seeded synthetic drive like the thesis's (stand, accelerate, cruise, brake, twice).

    Example:

      gpsg-viz simulate drive.log --seed 7 --accel-hz 125 --truth drive_truth.csv

      gpsg-viz simulate hilly.log --grade hills --duration 600

      gpsg-viz simulate dash.csv --device dash --seed 3 --truth dash_truth.csv

      gpsg-viz simulate highway.zip --device highway --format sensorlogger
    """
    from gpsg_viz.simulate import DriveParams, simulate_drive
    from gpsg_viz.simulate.native_writer import write_native_log, write_truth_csv

    if log_format not in (None, SENSORLOGGER):
        raise _usage_error(f"--format: unknown format {log_format!r}; known: {SENSORLOGGER}")
    cls = None
    if device is not None:
        if device not in DEVICE_CLASSES:
            known = ", ".join(DEVICE_CLASSES)
            raise _usage_error(f"--device: unknown device class {device!r}; known: {known}")
        clash = [flag for name, flag in _SET_BY_CLASS.items() if _given(ctx, name)]
        if clash:
            them = "them" if len(clash) > 1 else "it"
            raise _usage_error(f"{', '.join(clash)}: set by --device {device}; leave {them} out")
        cls = device_class(device, seed, duration if _given(ctx, "duration") else None)
    kind = "native format" if cls is None or cls.writes == NATIVE else cls.writes
    if log_format == SENSORLOGGER or (cls is not None and cls.writes == SENSORLOGGER):
        kind = "Sensor Logger export"
    if out.suffix.lower() in (".rrd", ".rbl"):  # a text log would be written under that name
        raise typer.BadParameter(
            f"{out} would hold a text log ({kind}), not a Rerun recording: name it "
            "e.g. drive.log, and replay it with --save drive.rrd",
            param_hint="OUT",
        )
    run = session(ctx)
    run.quiet = quiet
    with run.user_errors():
        if cls is not None:
            _check_folders(out, truth)
            params = cls.params()
            cls.write(out, truth, log_format)
            run.say(
                f"wrote {out} (device {cls.name}: {kind}, {params.duration_s:g} s, "
                f"accelerometer {params.accel_hz} Hz, seed {seed})"
            )
            return
        try:
            params = DriveParams(
                seed=seed, duration_s=duration, accel_hz=accel_hz, gps_lag_s=gps_lag, grade=grade
            )
        except GpsgError:
            raise
        except ValueError as exc:
            raise typer.BadParameter(str(exc), param_hint="--grade") from None
        drive = simulate_drive(params)
        _check_folders(out, truth)
        if log_format == SENSORLOGGER:
            from gpsg_viz.simulate.sensorlogger_writer import write_sensorlogger

            write_sensorlogger(out, drive, params)
        else:
            write_native_log(out, drive, params)
        if truth is not None:
            write_truth_csv(truth, drive)
        run.say(f"wrote {out} ({duration:g} s, accelerometer {accel_hz} Hz, seed {seed})")


simulate.__doc__ = (
    (simulate.__doc__ or "")
    + "\n    Device classes (--device NAME):\n\n"
    + "\n\n".join(f"      {name}: {cls.summary}" for name, cls in DEVICE_CLASSES.items())
)
