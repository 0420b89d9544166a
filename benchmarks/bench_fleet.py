"""Benchmark: `gpsg-viz fleet` over N simulated 1 h 125 Hz logs, on 1 and on 2 local workers.

    python benchmarks/bench_fleet.py                 # 100 logs (the issue's size)
    python benchmarks/bench_fleet.py --logs 10       # a quick run
    python benchmarks/bench_fleet.py --logs 4 --malloc-trim-ab   # and Dask's MALLOC setting

Per run it times the real command as a process,
``gpsg-viz fleet LOGS --out OUT --workers W --outage-every 60 --outage-length 30
--method vd:1 --method vd:5 --method vd:9 --method ad --method kf --method hold --worst 0 -q``:
wall time, and CPU time of the command with its worker processes (``os.wait4``'s
rusage, which counts the children it reaped). Each run starts from an empty OUT, so
nothing is reused. It checks that every run wrote the same fleet.csv bytes, and
prints a markdown table with the speed-up against one worker.

``--malloc-trim-ab`` also runs the same fleet through the library (``FleetRun`` with
``DaskEngine(W, malloc_trim=...)``) with Dask's own worker environment
(MALLOC_TRIM_THRESHOLD_=65536) and with the fleet's (unset), in turns, and prints the
CPU time of each. The logs are simulated once (``gpsg-viz simulate --seed i``) into
``--out`` and deleted afterwards unless ``--keep``.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
METHODS = ("vd:1", "vd:5", "vd:9", "ad", "kf", "hold")
SWEEP = ("--outage-every", "60", "--outage-length", "30")

AB_RUNNER = """
import sys
from pathlib import Path
from gpsg_viz.config import ReplayConfig, parse_method
from gpsg_viz.fleet.engine import DaskEngine
from gpsg_viz.fleet.plan import configurations
from gpsg_viz.fleet.run import FleetRun, FleetSpec

if __name__ == "__main__":
    logs, out, workers = sys.argv[1], Path(sys.argv[2]), int(sys.argv[3])
    trim, methods = sys.argv[4] == "1", sys.argv[5:]
    config = ReplayConfig(methods=tuple(parse_method(m) for m in methods), gps_lag_s=None)
    spec = FleetSpec((logs,), out, tuple(configurations(config, 60.0, [30.0])), 0)
    with DaskEngine(workers, malloc_trim=trim) as engine:
        FleetRun(spec, engine, show_progress=False).run()
"""


def _timed(command: list[str]) -> tuple[float, float]:
    """(wall s, CPU s of the process and the children it reaped)."""
    started = time.monotonic()
    process = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.DEVNULL)
    _, status, usage = os.wait4(process.pid, 0)
    wall = time.monotonic() - started
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"failed ({os.waitstatus_to_exitcode(status)}): {' '.join(command)}")
    return wall, usage.ru_utime + usage.ru_stime


def _simulate(folder: Path, count: int, hours: float) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    exe = [sys.executable, "-m", "gpsg_viz", "simulate"]

    def one(seed: int) -> None:
        target = folder / f"drive{seed:03d}.log"
        args = [str(target), "--seed", str(seed), "--duration", str(hours * 3600)]
        subprocess.run([*exe, *args, "--accel-hz", "125"], check=True, capture_output=True)

    with ThreadPoolExecutor(2) as pool:
        list(pool.map(one, range(count)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--logs", type=int, default=100, help="how many logs (100)")
    parser.add_argument("--hours", type=float, default=1.0, help="hours per log (1)")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2], help="(1 2)")
    parser.add_argument("--out", type=Path, help="working folder (a temporary one)")
    parser.add_argument("--keep", action="store_true", help="keep the logs and outputs")
    parser.add_argument("--malloc-trim-ab", action="store_true", help="also the MALLOC A/B")
    args = parser.parse_args()

    work = args.out or Path(tempfile.mkdtemp(prefix="bench_fleet_"))
    logs = work / "logs"
    started = time.monotonic()
    _simulate(logs, args.logs, args.hours)
    print(f"simulated {args.logs} logs of {args.hours:g} h in {time.monotonic() - started:.0f} s")
    load = os.getloadavg()[0]
    results = []
    for workers in args.workers:
        out = work / f"out_w{workers}"
        shutil.rmtree(out, ignore_errors=True)
        command = [sys.executable, "-m", "gpsg_viz", "fleet", str(logs), "--out", str(out)]
        command += [*SWEEP, *(a for m in METHODS for a in ("--method", m))]
        command += ["--workers", str(workers), "--worst", "0", "-q"]
        wall, cpu = _timed(command)
        results.append((workers, wall, cpu, (out / "fleet.csv").read_bytes()))
        print(f"  {workers} workers: {wall:.1f} s wall, {cpu:.1f} CPU-s", flush=True)
    same = len({csv for *_, csv in results}) == 1
    base = results[0][1]
    print(f"\n{args.logs} logs x {args.hours:g} h at 125 Hz, 30 s outages every 60 s, ")
    print(f"methods {' '.join(METHODS)} (+ sensor); load average at the start {load:.2f}\n")
    print("| workers | wall s | CPU s | logs/min | speed-up |")
    print("|---|---|---|---|---|")
    for workers, wall, cpu, _ in results:
        rate = args.logs / wall * 60
        print(f"| {workers} | {wall:.1f} | {cpu:.1f} | {rate:.1f} | {base / wall:.2f}x |")
    print(f"\nfleet.csv identical across runs: {same}")

    if args.malloc_trim_ab:
        workers = max(args.workers)
        print(f"\nMALLOC_TRIM_THRESHOLD_ A/B on {workers} workers (library runs, in turns):")
        for trim in (True, False, True, False):
            out = work / f"ab_{int(trim)}"
            shutil.rmtree(out, ignore_errors=True)
            command = [sys.executable, "-c", AB_RUNNER, str(logs), str(out), str(workers)]
            wall, cpu = _timed([*command, "1" if trim else "0", *METHODS])
            label = "Dask's 65536" if trim else "unset       "
            print(f"  {label}: {wall:.1f} s wall, {cpu:.1f} CPU-s", flush=True)
    if not args.keep and args.out is None:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
