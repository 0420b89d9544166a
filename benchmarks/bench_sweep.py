"""Benchmark: an outage sweep against a plain replay of the same log, in one run.

    python benchmarks/bench_sweep.py                    # 24 h at 125 Hz, 30 s every 10 s
    python benchmarks/bench_sweep.py --hours 1 6 --repeat 2

Per size it writes the log with ``gpsg-viz simulate LOG --duration H*3600 --accel-hz 125``,
then times, as whole processes, in turn (``--repeat`` rounds; the best of each is kept):

- plain: ``gpsg-viz replay LOG --method ... --metrics-json OUT`` (every method, no outage,
  no recording);
- sweep: the same with ``--outage-every 10 --outage-length 30`` (8,640 windows a day),
  its refits shared between the CPUs (``--jobs`` left at its default);
- sweep --jobs 1: the same in one process (the work itself, CPU against CPU);
- compare: ``gpsg-viz compare LOG --method ... --json`` with the same sweep (its ranking
  besides the documents);
- replay: ``gpsg-viz replay LOG --method ... --save OUT.rrd``, the main job, its
  recording included.

It prints the wall and CPU seconds of each and the ratio sweep / plain, the sweep's
target (at most 2): the same command and output, with and without the sweep; and the
same for the sweep in one process, whose CPU ratio is the work's own.
The ratios of compare to plain and of the sweep to the recorded replay are printed
beside it. The machine's load before and after is printed below the table: on a shared
machine the CPU seconds of one command move between runs too, so compare ratios measured
in one run, never figures of two.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
METHODS = ["vd:1", "vd:5", "vd:9", "ad", "kf", "hold"]
ACCEL_HZ = 125


def gpsg(*args: str) -> list[str]:
    return [sys.executable, "-m", "gpsg_viz", *args]


def timed(command: list[str]) -> tuple[float, float]:
    """(wall s, CPU s of the child) of one process run."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    started = time.perf_counter()
    subprocess.run(command, check=True, cwd=ROOT, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - started
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hours", type=float, nargs="+", default=[24.0])
    parser.add_argument("--every", type=float, default=10.0)
    parser.add_argument("--length", type=float, default=30.0)
    parser.add_argument("--repeat", type=int, default=1)
    args = parser.parse_args()
    methods = [part for name in METHODS for part in ("--method", name)]
    sweep_options = ["--outage-every", f"{args.every:g}", "--outage-length", f"{args.length:g}"]
    load_before = os.getloadavg()[0]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for hours in args.hours:
            log = Path(tmp) / f"drive_{hours:g}h.log"
            subprocess.run(
                gpsg(
                    "simulate",
                    str(log),
                    "--duration",
                    f"{hours * 3600:g}",
                    "--accel-hz",
                    str(ACCEL_HZ),
                    "--seed",
                    "15",
                ),
                check=True,
                cwd=ROOT,
                stdout=subprocess.DEVNULL,
            )
            # the plain run: the replay with its metrics document and no recording (read,
            # calibrate, every method once, the document); the sweep: the same command
            metrics = Path(tmp) / "metrics.json"
            plain_cmd = gpsg("replay", str(log), *methods, "--metrics-json", str(metrics))
            sweep_cmd = [*plain_cmd, *sweep_options]
            alone_cmd = [*sweep_cmd, "--jobs", "1"]
            compare_cmd = gpsg("compare", str(log), *methods, "--json", *sweep_options)
            recording = Path(tmp) / "replay.rrd"
            replay_cmd = gpsg("replay", str(log), *methods, "--save", str(recording))
            plain, swept, alone, compared, replayed = [], [], [], [], []
            for _ in range(args.repeat):
                plain.append(timed(plain_cmd))
                swept.append(timed(sweep_cmd))
                alone.append(timed(alone_cmd))
                compared.append(timed(compare_cmd))
                replayed.append(timed(replay_cmd))
            best = [_best(times) for times in (plain, swept, alone, compared, replayed)]
            windows = int((hours * 3600 - args.length) // args.every)
            rows.append((hours, windows, *best))
            log.unlink()
            recording.unlink(missing_ok=True)
    print(
        "| log | windows (about) | plain wall / CPU s | sweep wall / CPU s | sweep / plain "
        "| --jobs 1 wall / CPU s | --jobs 1 / plain | compare --json / plain "
        "| replay --save wall s | sweep / replay --save |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for hours, windows, p, s, a, c, r in rows:
        print(
            f"| {hours:g} h, {ACCEL_HZ} Hz | {windows} | {p[0]:.1f} / {p[1]:.1f} | "
            f"{s[0]:.1f} / {s[1]:.1f} | {s[0] / p[0]:.2f} (CPU {s[1] / p[1]:.2f}) | "
            f"{a[0]:.1f} / {a[1]:.1f} | {a[0] / p[0]:.2f} (CPU {a[1] / p[1]:.2f}) | "
            f"{c[0] / p[0]:.2f} (CPU {c[1] / p[1]:.2f}) | {r[0]:.1f} | {s[0] / r[0]:.2f} |"
        )
    print(f"\nload average before: {load_before:.2f}, at the end: {os.getloadavg()[0]:.2f}")


def _best(times: list[tuple[float, float]]) -> tuple[float, float]:
    """The least wall and the least CPU seconds of the rounds (each its own minimum: on a
    shared machine the two need not come from the same round)."""
    return min(wall for wall, _ in times), min(cpu for _, cpu in times)


if __name__ == "__main__":
    main()
