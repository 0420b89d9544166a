"""Score every method on simulated thesis drives over many seeds, with 30 s outages swept.

    python benchmarks/method_scores.py [--seeds 10] [--every 10] [--length 30] [--gps-lag auto]

Prints, per method, the mean over seeds of the sweep's mean and worst speed error at
10 s and 30 s into the outages and of the position drift at 30 s, and how often each
method ranked first. These are the figures quoted in the closing notes; anyone can
rerun them with the project's own tools.
"""

from __future__ import annotations

import argparse
import tempfile
from collections import Counter
from pathlib import Path

import numpy as np

from gpsg_viz.config import ALL_METHODS, ReplayConfig, parse_method
from gpsg_viz.logs import read_log
from gpsg_viz.pipeline.replay import replay
from gpsg_viz.pipeline.sweep import sweep, sweep_windows
from gpsg_viz.replay_report import ranking, text_table
from gpsg_viz.simulate import DriveParams, simulate_drive
from gpsg_viz.simulate.native_writer import write_native_log

NO_PREDICTION = "mean@30s w/o pred."
FIELDS = (
    ("mean@10s", "mean_speed_error_at_kmh", 10),
    ("worst@10s", "worst_speed_error_at_kmh", 10),
    ("mean@30s", "mean_speed_error_at_kmh", 30),
    ("worst@30s", "worst_speed_error_at_kmh", 30),
    ("drift@30s m", "mean_drift_at_m", 30),
    ("worst drift@30s m", "worst_drift_at_m", 30),
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--every", type=float, default=10.0)
    parser.add_argument("--length", type=float, default=30.0)
    parser.add_argument("--gps-lag", default="auto", help="'auto' or seconds")
    parser.add_argument("--grade", default="flat", help="simulator grade profile")
    parser.add_argument("--no-grade", action="store_true", help="replay without compensation")
    parser.add_argument("--duration", type=float, default=125.0, help="simulated seconds")
    args = parser.parse_args()

    lag = None if args.gps_lag == "auto" else float(args.gps_lag)
    config = ReplayConfig(
        methods=tuple(parse_method(m) for m in ALL_METHODS), gps_lag_s=lag, grade=not args.no_grade
    )
    values: dict[str, dict[str, list[float]]] = {}
    wins: Counter[str] = Counter()
    with tempfile.TemporaryDirectory() as folder:
        for seed in range(1, args.seeds + 1):
            path = Path(folder) / f"seed{seed}.log"
            params = DriveParams(seed=seed, grade=args.grade, duration_s=args.duration)
            write_native_log(path, simulate_drive(params), params)
            log = read_log(path)
            result = sweep(log, config, sweep_windows(log, config, args.every, args.length))
            for name, method in result.methods.items():
                summary = method.summary
                for label, field, mark in FIELDS:
                    value = getattr(summary, field).get(mark, np.nan)
                    values.setdefault(name, {}).setdefault(label, []).append(value)
                bare = method.summary_no_prediction.mean_speed_error_at_kmh.get(30, np.nan)
                values[name].setdefault(NO_PREDICTION, []).append(bare)
            best = ranking(replay(log, config), result)
            wins[best[0]["method"]] += 1
    labels = [label for label, _, _ in FIELDS] + [NO_PREDICTION]
    header = ["method", *labels, "ranked first"]
    rows = [
        [name, *[f"{np.nanmean(v[label]):.2f}" for label in labels], str(wins[name])]
        for name, v in values.items()
    ]
    print(
        f"{args.seeds} seeds, {args.length:g} s outages every {args.every:g} s, "
        f"GPS lag {args.gps_lag}, road {args.grade}, "
        f"{'no ' if args.no_grade else ''}grade compensation, {args.duration:g} s; means over seeds"
    )
    print(text_table(header, rows))


if __name__ == "__main__":
    main()
