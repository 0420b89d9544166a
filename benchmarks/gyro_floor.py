"""The floor of the device matrix's phone highway class: the filter given the simulator's truths.

    python benchmarks/gyro_floor.py                  # seeds 1-3
    python benchmarks/gyro_floor.py --seeds 5 --json floor.json

The highway class (no barometer, grades of +-4.5 %, never stopping) is the one where the
gyroscope is the grade's only source. How well could any calibration do? Each seed's drive
is simulated as the class writes it, and the Kalman filter (defaults, holding off: its own
error) is run on what a perfect calibration would give it:

- the forward reading along the car's true forward axis (the mount's), per epoch;
- GPS shifted by the true lag;
- the gyroscope's pitch about the car's true lateral axis, its drawn bias taken off
  exactly, its bias walk the rate noise's angle random walk;

over the matrix's windows (30 s outages every 10 s, the first 10 s after the 7 s start),
each alone, scored at its end against the GPS speed withheld, as the matrix scores.
Three rows: with the simulated gyroscope (0.003 rad/s white noise a sample, as the shared
iPhones read at rest), with a noiseless one (the grade exactly: what is left is the
accelerometer's noise and the filter's own), and without the gyroscope (the grade learnt
as bias), beside holding the last GPS speed. The matrix's kf row is the same filter on
what the calibrations learn from the log, with its hold decision.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from gpsg_viz.calibration.grade.gyro import GyroPitch  # noqa: E402
from gpsg_viz.calibration.products import AXIS, GYRO, AxisFit  # noqa: E402
from gpsg_viz.method.inputs import EpochInputs  # noqa: E402
from gpsg_viz.method.kalman import KalmanParams, KalmanSpeed  # noqa: E402
from gpsg_viz.simulate.devices import device_class  # noqa: E402
from gpsg_viz.simulate.drive import (  # noqa: E402
    GYRO_NOISE_SIGMA_RAD_S,
    car_rotation_rate,
    sample_times_s,
    simulate_drive,
    simulate_gyro,
)

CLASS = "highway"
EVERY_S, LENGTH_S, START_S = 10.0, 30.0, 7.0
CAR_FORWARD, CAR_UP = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])
FILTER = KalmanSpeed(KalmanSpeed.spec(KalmanParams(hold_when_unsure=False)))


def epoch_means(samples: np.ndarray, n: int, per_epoch: int) -> np.ndarray:
    return samples.reshape(n, per_epoch, -1).mean(axis=1)


def truths(seed: int, gyro_noise_rad_s: float) -> dict:
    """What a perfect calibration gives the filter on the class's drive of `seed`."""
    params = device_class(CLASS, seed).params()
    drive = simulate_drive(params)
    n, per_epoch = drive.epoch_time_s.size, int(params.accel_hz)
    rotation = np.asarray(params.mount.rotation, dtype=np.float64)  # car -> sensor
    forward, up = rotation @ CAR_FORWARD, rotation @ CAR_UP
    lateral = np.cross(forward, up)  # nose up is positive about it
    accel = epoch_means(np.asarray(drive.accel_counts, np.float64), n, per_epoch) @ forward
    rates = simulate_gyro(params, noise_sigma_rad_s=gyro_noise_rad_s)
    times = sample_times_s(params)
    drawn = simulate_gyro(params, noise_sigma_rad_s=0.0) - params.mount.apply(
        times, car_rotation_rate(times, params)
    )
    pitch = epoch_means(rates, n, per_epoch) @ lateral
    bias_rad_s = float(np.mean(drawn @ lateral))
    lag = round(params.gps_lag_s)
    gps = np.r_[drive.gps_speed_kmh[lag:], np.full(lag, np.nan)]  # the true lag taken off
    walk = gyro_noise_rad_s / math.sqrt(per_epoch) * params.counts_per_g  # 1 s epochs
    return {
        "time_s": drive.epoch_time_s,
        "accel": accel,
        "gps": gps,
        "pitch_counts_per_s": (pitch - bias_rad_s) * params.counts_per_g,
        "bias_counts": float(params.drive_bias_counts),
        "counts_per_g": float(params.counts_per_g),
        "walk": walk,
    }


def window_errors(truth: dict, gyro: bool) -> list[float]:
    """|filter - GPS| at each window's end, each window replayed alone."""
    time_s, gps = truth["time_s"], truth["gps"]
    start = int(np.searchsorted(time_s, START_S - 1e-9))
    errors = []
    first_s = START_S + EVERY_S
    while first_s + LENGTH_S <= time_s[-1] - 1.0:
        outage = (time_s >= first_s) & (time_s < first_s + LENGTH_S)
        end = int(np.flatnonzero(outage)[-1])
        seen = np.where(outage, np.nan, gps)
        walk = truth["walk"] if gyro else math.nan
        axis = AxisFit(truth["accel"], truth["bias_counts"], 0.1, walk_counts_per_sqrt_s=walk)
        own: dict[str, object] = {AXIS: axis}
        if gyro:
            own[GYRO] = GyroPitch(truth["pitch_counts_per_s"], 0.0, 1e-9, "given")
        inputs = EpochInputs(
            time_s, truth["accel"], seen, outage, start, truth["bias_counts"],
            truth["counts_per_g"], own=own,
        )
        trace = FILTER.run(inputs)
        if math.isfinite(gps[end]):
            errors.append(abs(float(trace.speed_kmh[end]) - float(gps[end])))
        first_s += EVERY_S
    return errors


def hold_errors(truth: dict) -> list[float]:
    time_s, gps = truth["time_s"], truth["gps"]
    errors = []
    first_s = START_S + EVERY_S
    while first_s + LENGTH_S <= time_s[-1] - 1.0:
        outage = np.flatnonzero((time_s >= first_s) & (time_s < first_s + LENGTH_S))
        before, end = outage[0] - 1, outage[-1]
        if math.isfinite(gps[end]) and math.isfinite(gps[before]):
            errors.append(abs(float(gps[end]) - float(gps[before])))
        first_s += EVERY_S
    return errors


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3, help="seeds 1..N (3)")
    parser.add_argument("--json", type=Path, help="also write the figures here")
    args = parser.parse_args()
    rows: dict[str, list[float]] = {"gyroscope": [], "noiseless": [], "none": [], "hold": []}
    for seed in range(1, args.seeds + 1):
        simulated = truths(seed, GYRO_NOISE_SIGMA_RAD_S)
        rows["gyroscope"] += window_errors(simulated, gyro=True)
        rows["noiseless"] += window_errors(truths(seed, 0.0), gyro=True)
        rows["none"] += window_errors(simulated, gyro=False)
        rows["hold"] += hold_errors(simulated)
    hold_mean = float(np.mean(rows["hold"]))
    print(f"{CLASS}, seeds 1-{args.seeds}: the filter given the truths, holding off")
    print("| kf given | outages | mean km/h | worst km/h | mean / hold |")
    print("|---|---|---|---|---|")
    report = {}
    for name, errors in rows.items():
        mean, worst = float(np.mean(errors)), float(np.max(errors))
        report[name] = {"outages": len(errors), "mean_end_kmh": mean, "worst_end_kmh": worst}
        label = "(holding the last GPS speed)" if name == "hold" else name
        print(f"| {label} | {len(errors)} | {mean:.2f} | {worst:.2f} | {mean / hold_mean:.2f} |")
    if args.json:
        args.json.write_text(json.dumps(report, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
