"""Benchmark: `gpsg-viz fleet` over N simulated 125 Hz logs in-process, on 1 and on 2 workers,
and what a resume costs.

    python benchmarks/bench_fleet.py                          # 20 logs of 10 min, 3 rounds
    python benchmarks/bench_fleet.py --logs 100 --minutes 60 --rounds 1   # the issue's size
    python benchmarks/bench_fleet.py --logs 4 --rounds 1 --halves --malloc-trim-ab

Each run is the real command as a process,
``gpsg-viz fleet LOGS --out OUT --workers W --outage-every 60 --outage-length 30
--method vd:1 --method vd:5 --method vd:9 --method ad --method kf --method hold --worst 0 -q``,
from an empty OUT, with W = 0 (in-process), 1 and 2 in turns, `--rounds` times; the tables
give each one's median. Wall time, and the CPU time of the whole process tree: this process
is the tree's subreaper (Linux's PR_SET_CHILD_SUBREAPER), so a descendant whose parent ends
first (Dask's fork server, orphaned when the command exits) is reaped here and counted too;
``RUSAGE_CHILDREN`` then sums every process the command started. CPU time is the figure to
compare on a machine shared with other work: wall time moves with their load.

It checks that every run wrote the same fleet.csv and per-log JSON bytes, then times resumes
of the last 2-worker output: the same command again (every log reused), after one log was
touched (its time changed, its bytes not: hashed, reused), after one log's bytes changed (it
alone is scored again), and with ``--rehash`` (every log hashed).

``--halves`` also runs two in-process commands at once on half the logs each: what splitting
the work in two costs on this machine with no Dask at all (a second interpreter, and two cores
sharing caches and memory), the floor for 2 workers. ``--malloc-trim-ab`` runs the fleet
through the library (``FleetRun`` with ``DaskEngine(W, malloc_trim=...)``) with Dask's own worker
environment (MALLOC_TRIM_THRESHOLD_=65536) and with the fleet's (unset), in turns. The logs are
simulated once (``gpsg-viz simulate --seed i``) into ``--out`` and deleted afterwards unless
``--keep``.
"""

from __future__ import annotations

import argparse
import ctypes
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
METHODS = ("vd:1", "vd:5", "vd:9", "ad", "kf", "hold")
SWEEP = ("--outage-every", "60", "--outage-length", "30")
PR_SET_CHILD_SUBREAPER = 36
ORPHAN_WAIT_S = 30.0  # a fork server ends once the command's pipe to it closes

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


def _become_subreaper() -> bool:
    """Orphaned descendants come to this process (so their CPU time is counted)."""
    try:
        return ctypes.CDLL(None, use_errno=True).prctl(PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def _children_cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _reap_orphans() -> None:
    deadline = time.monotonic() + ORPHAN_WAIT_S
    while time.monotonic() < deadline:
        try:
            pid, _ = os.waitpid(-1, os.WNOHANG)
        except ChildProcessError:
            return  # none left
        if pid == 0:
            time.sleep(0.02)


def _timed(*commands: list[str]) -> tuple[float, float]:
    """(wall s, CPU s of every process the commands started), the commands run at once."""
    _reap_orphans()
    before = _children_cpu_s()
    started = time.monotonic()
    processes = [subprocess.Popen(c, cwd=ROOT, stdout=subprocess.DEVNULL) for c in commands]
    codes = [p.wait() for p in processes]
    wall = time.monotonic() - started
    _reap_orphans()
    for command, code in zip(commands, codes, strict=True):
        if code != 0:
            raise SystemExit(f"failed ({code}): {' '.join(command)}")
    return wall, _children_cpu_s() - before


def _simulate(folder: Path, count: int, minutes: float) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    exe = [sys.executable, "-m", "gpsg_viz", "simulate"]

    def one(seed: int) -> None:
        target = folder / f"drive{seed:03d}.log"
        args = [str(target), "--seed", str(seed), "--duration", str(minutes * 60)]
        subprocess.run([*exe, *args, "--accel-hz", "125"], check=True, capture_output=True)

    with ThreadPoolExecutor(2) as pool:
        list(pool.map(one, range(count)))


def _fleet(logs: Path, out: Path, *extra: str) -> list[str]:
    command = [sys.executable, "-m", "gpsg_viz", "fleet", str(logs), "--out", str(out)]
    return [*command, *SWEEP, *(a for m in METHODS for a in ("--method", m)), *extra, "-q"]


def _outputs(out: Path) -> dict[str, bytes]:
    files = {p.name: p.read_bytes() for p in sorted((out / "logs").iterdir())}
    return files | {"fleet.csv": (out / "fleet.csv").read_bytes()}


def _tasks(out: Path) -> dict:
    return json.loads((out / "run.json").read_text())["tasks"]


def _medians(runs: list[tuple[float, float]]) -> tuple[float, float]:
    return statistics.median(w for w, _ in runs), statistics.median(c for _, c in runs)


def _scaling(args, logs: Path, work: Path) -> Path:
    """In-process, 1 and 2 workers in turns; the table; the last 2-worker output."""
    runs: dict[int, list[tuple[float, float]]] = {0: [], 1: [], 2: []}
    reference: dict[str, bytes] | None = None  # the first run's files
    loads = []
    for round_ in range(args.rounds):
        for workers in runs:
            out = work / f"out_w{workers}"
            shutil.rmtree(out, ignore_errors=True)
            loads.append(os.getloadavg()[0])
            wall, cpu = _timed(_fleet(logs, out, "--workers", str(workers), "--worst", "0"))
            runs[workers].append((wall, cpu))
            reference = reference or _outputs(out)
            if _outputs(out) != reference:
                raise SystemExit(f"{out}: not the bytes of the first run")
            print(
                f"  round {round_ + 1}, {workers} workers: {wall:.1f} s, {cpu:.1f} CPU-s",
                flush=True,
            )
    (wall0, cpu0), (wall1, cpu1), (wall2, cpu2) = (_medians(runs[w]) for w in (0, 1, 2))
    print(f"\n{args.logs} logs x {args.minutes:g} min at 125 Hz, 30 s outages every 60 s, methods")
    print(f"{' '.join(METHODS)} (+ sensor); medians of {args.rounds} rounds in turns; load average")
    print(f"{min(loads):.1f} to {max(loads):.1f} (others' work)\n")
    print("| run | wall s | CPU s (process tree) | CPU / in-process | wall / 1 worker |")
    print("|---|---|---|---|---|")
    for label, wall, cpu in (
        ("in-process (`--workers 0`)", wall0, cpu0),
        ("1 worker", wall1, cpu1),
        ("2 workers", wall2, cpu2),
    ):
        print(f"| {label} | {wall:.1f} | {cpu:.1f} | {cpu / cpu0:.2f}x | {wall / wall1:.2f}x |")
    efficiency = wall1 / (2 * wall2)
    ratios = [c2 / c0 for (_, c2), (_, c0) in zip(runs[2], runs[0], strict=True)]
    print(f"\n2 workers: scaling efficiency {efficiency:.2f} (1 worker's wall / twice theirs);")
    print(
        f"CPU against the in-process run of the same round: {', '.join(f'{r:.2f}' for r in ratios)}"
    )
    print("fleet.csv and every per-log JSON identical across runs: True")
    return work / "out_w2"


def _resumes(logs: Path, out: Path) -> None:
    """The same command again, after a touch, after a change, and with --rehash."""
    command = _fleet(logs, out, "--workers", "2", "--worst", "0")
    victim = sorted(logs.glob("*.log"))[0]
    rows = []

    def resume(label: str, *extra: str) -> None:
        wall, cpu = _timed([*command, *extra])
        tasks = _tasks(out)
        rows.append((label, wall, cpu, tasks["hashed"], tasks["reused"], tasks["scored"]))

    time.sleep(2.1)  # sources.SETTLED_S: an entry written just after a change is not trusted
    resume("every log reused")
    later = victim.stat().st_mtime_ns + 10**9
    os.utime(victim, ns=(later, later))
    time.sleep(2.1)
    resume("one log touched (time changed, bytes not)")
    resume("then again")
    with victim.open("ab") as handle:
        handle.write(b"\n")
    time.sleep(2.1)
    resume("one log's bytes changed")
    resume("`--rehash`", "--rehash")
    size = sum(p.stat().st_size for p in logs.glob("*.log")) / 1e6
    print(f"\nResumes of the 2-worker output ({size:.0f} MB of logs):\n")
    print("| resume | wall s | CPU s | logs hashed | reused | scored |")
    print("|---|---|---|---|---|---|")
    for label, wall, cpu, hashed, reused, scored in rows:
        print(f"| {label} | {wall:.1f} | {cpu:.1f} | {hashed} | {reused} | {scored} |")


def _halves(logs: Path, work: Path) -> None:
    """Two in-process commands at once on half the logs each, against one on all."""
    names = sorted(logs.glob("*.log"))
    halves = [work / "half1", work / "half2"]
    for half, part in zip(
        halves, (names[: len(names) // 2], names[len(names) // 2 :]), strict=True
    ):
        shutil.rmtree(half, ignore_errors=True)
        half.mkdir()
        for name in part:
            os.symlink(name, half / name.name)
    whole = []
    split = []
    for _ in range(2):
        for half in halves:
            shutil.rmtree(work / f"o_{half.name}", ignore_errors=True)
        shutil.rmtree(work / "o_whole", ignore_errors=True)
        whole.append(_timed(_fleet(logs, work / "o_whole", "--workers", "0", "--worst", "0")))
        commands = [
            _fleet(h, work / f"o_{h.name}", "--workers", "0", "--worst", "0") for h in halves
        ]
        split.append(_timed(*commands))
    (wall_w, cpu_w), (wall_s, cpu_s) = _medians(whole), _medians(split)
    print("\nNo Dask: one in-process run on every log, and two at once on half each:\n")
    print(f"  one: {wall_w:.1f} s, {cpu_w:.1f} CPU-s; two halves at once: {wall_s:.1f} s,")
    print(f"  {cpu_s:.1f} CPU-s ({cpu_s / cpu_w:.2f}x the CPU, {wall_s / wall_w:.2f}x the wall)")


def _malloc_ab(logs: Path, work: Path, workers: int) -> None:
    print(f"\nMALLOC_TRIM_THRESHOLD_ A/B on {workers} workers (library runs, in turns):")
    for trim in (True, False, True, False):
        out = work / f"ab_{int(trim)}"
        shutil.rmtree(out, ignore_errors=True)
        command = [sys.executable, "-c", AB_RUNNER, str(logs), str(out), str(workers)]
        wall, cpu = _timed([*command, "1" if trim else "0", *METHODS])
        label = "Dask's 65536" if trim else "unset       "
        print(f"  {label}: {wall:.1f} s wall, {cpu:.1f} CPU-s", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--logs", type=int, default=20, help="how many logs (20)")
    parser.add_argument("--minutes", type=float, default=10.0, help="minutes per log (10)")
    parser.add_argument("--rounds", type=int, default=3, help="rounds of the three runs (3)")
    parser.add_argument("--out", type=Path, help="working folder (a temporary one)")
    parser.add_argument("--keep", action="store_true", help="keep the logs and outputs")
    parser.add_argument("--no-resume", action="store_true", help="skip the resumes")
    parser.add_argument("--halves", action="store_true", help="also two in-process halves")
    parser.add_argument("--malloc-trim-ab", action="store_true", help="also the MALLOC A/B")
    args = parser.parse_args()
    if not _become_subreaper():
        print("(no PR_SET_CHILD_SUBREAPER here: processes orphaned are not counted)")

    work = args.out or Path(tempfile.mkdtemp(prefix="bench_fleet_"))
    logs = work / "logs"
    started = time.monotonic()
    _simulate(logs, args.logs, args.minutes)
    took = time.monotonic() - started
    print(f"simulated {args.logs} logs of {args.minutes:g} min in {took:.0f} s", flush=True)
    last = _scaling(args, logs, work)
    if not args.no_resume:
        _resumes(logs, last)
    if args.halves:
        _halves(logs, work)
    if args.malloc_trim_ab:
        _malloc_ab(logs, work, 2)
    if not args.keep and args.out is None:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
