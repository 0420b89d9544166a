"""`gpsg-viz simulate`: a seeded synthetic drive, written as a native log."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from gpsg_viz.errors import GpsgError

from ..output import session


def simulate(
    ctx: typer.Context,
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

    if out.suffix.lower() in (".rrd", ".rbl"):  # a text log would be written under that name
        raise typer.BadParameter(
            f"{out} would hold a text log (native format), not a Rerun recording: name it "
            "e.g. drive.log, and replay it with --save drive.rrd",
            param_hint="OUT",
        )
    run = session(ctx)
    with run.user_errors():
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
        run.say(f"wrote {out} ({duration:g} s, accelerometer {accel_hz} Hz, seed {seed})")
