"""Scores on real drives and on a drive that starts moving: does any method beat holding GPS?

    python benchmarks/real_scores.py                 # the iPhone drives and the simulated one
    python benchmarks/real_scores.py --start 0       # from the logs' first second
    python benchmarks/real_scores.py --json out.json

For every drive: 30 s outages every 10 s (each replayed alone, calibrated only on
what came before it), every method, defaults only; the error at each outage's end
against the withheld GPS speed, mean and worst over the outages, in km/h.

- The iPhone drives are ../shared/data/ikhyd_iphone_car (skipped where absent).
- The simulated drive emulates the thesis device on a real road: it starts moving
  (the method starts 25 s into the drive, past the first standstill), the forward
  axis reads 1.3 counts of bias, GPS is 2 s late, 1 Hz GPS, 10 Hz accelerometer
  quantised to whole counts. Its floor is each method given the true bias and
  lag (`--bias 1.3 --gps-lag 2`); the defaults estimate both.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from gpsg_viz.config import ALL_METHODS, ReplayConfig, parse_method  # noqa: E402
from gpsg_viz.logs import read_log  # noqa: E402
from gpsg_viz.pipeline.replay import replay  # noqa: E402
from gpsg_viz.pipeline.sweep import sweep, sweep_windows  # noqa: E402
from gpsg_viz.simulate import DriveParams, simulate_drive  # noqa: E402
from gpsg_viz.simulate.native_writer import write_native_log  # noqa: E402

IPHONE = ROOT.parent / "shared" / "data" / "ikhyd_iphone_car"
EVERY_S, LENGTH_S = 10.0, 30.0
SIM = DriveParams(
    seed=14,
    duration_s=500.0,
    accel_hz=10,
    gps_lag_s=2.0,
    drive_bias_counts=1.3,
    static_bias_counts=1.3,
)
SIM_START_S = 25.0  # past the first standstill: the drive "starts moving"


def scores(log_path: Path, config: ReplayConfig) -> dict[str, tuple[float, float, int]]:
    """Per method: (mean, worst) end-of-outage error over the swept outages, and how many."""
    log = read_log(log_path)
    windows = sweep_windows(log, config, EVERY_S, LENGTH_S)
    replay(log, config)  # as the CLI does: the whole replay first (its warnings, its checks)
    result = sweep(log, config, windows)
    out = {}
    for name, method in result.methods.items():
        summary = method.summary
        if summary is not None:
            out[name] = (summary.mean_end_abs_kmh, summary.worst_end_abs_kmh, summary.outages)
    return out


def table(title: str, rows: dict[str, tuple[float, float, int]]) -> str:
    lines = [f"{title}", "| method | mean | worst | outages |", "|---|---|---|---|"]
    for name, (mean, worst, n) in sorted(rows.items(), key=lambda kv: kv[1][0]):
        lines.append(f"| {name} | {mean:.2f} | {worst:.2f} | {n} |")
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--start", type=float, default=None, help="--start for the iPhone drives")
    parser.add_argument("--json", type=Path, help="also write the figures here")
    args = parser.parse_args()
    methods = tuple(parse_method(m) for m in ALL_METHODS)
    base = ReplayConfig(methods=methods, gps_lag_s=None)  # the CLI's defaults
    report: dict[str, dict] = {}
    for name in ("trip2_with_obd.csv", "sample_trip.csv"):
        path = IPHONE / name
        if not path.exists():
            print(f"{path}: not here, skipped")
            continue
        config = base if args.start is None else replace(base, start_s=args.start)
        report[name] = scores(path, config)
        print(
            table(
                f"\n{name} (defaults{'' if args.start is None else f', --start {args.start:g}'})",
                report[name],
            )
        )
    with tempfile.TemporaryDirectory() as folder:
        log_path = Path(folder) / "moving.log"
        write_native_log(log_path, simulate_drive(SIM), SIM)
        start = replace(base, start_s=SIM_START_S)
        report["simulated, defaults"] = scores(log_path, start)
        report["simulated, floor"] = scores(
            log_path, replace(start, bias_counts=SIM.drive_bias_counts, gps_lag_s=SIM.gps_lag_s)
        )
    print(table("\nsimulated drive that starts moving (defaults)", report["simulated, defaults"]))
    print(table("\nits floor (true bias and lag given)", report["simulated, floor"]))
    defaults, floor = report["simulated, defaults"], report["simulated, floor"]
    best = min((n for n in defaults if n != "hold"), key=lambda n: defaults[n][0])
    print(
        f"\nbest method with defaults: {best} {defaults[best][0]:.2f} / {defaults[best][1]:.2f}; "
        f"its floor {floor[best][0]:.2f} / {floor[best][1]:.2f} "
        f"({defaults[best][0] / floor[best][0]:.2f}x, {defaults[best][1] / floor[best][1]:.2f}x)"
    )
    if args.json:
        args.json.write_text(json.dumps(report, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
