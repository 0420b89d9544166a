"""Benchmark: replay day-long 125 Hz logs into an .rrd, against what reading and writing alone cost.

    python benchmarks/bench_replay.py                  # 1 h, 6 h and 24 h of log
    python benchmarks/bench_replay.py --hours 0.25 1   # chosen sizes
    python benchmarks/bench_replay.py --keep --repeat 3 --out /tmp/bench

Only the project's own tools are used. Per size it:

1. writes the log with ``gpsg-viz simulate LOG --seed S --duration H*3600 --accel-hz 125``;
2. times ``gpsg-viz replay LOG --save OUT.rrd -q`` as a whole process: wall time
   and peak resident memory of that process (``os.wait4``'s rusage, the figure
   ``/usr/bin/time -v`` prints as "Maximum resident set size");
3. times the same replay again with timers around its stages (read, hash, method,
   record: the real CLI with its functions wrapped), unless ``--no-stages``. The
   hash runs on a thread during the read, and the raw samples are sent from a
   thread while the method runs: "record" is the main thread's time in the
   recorder (waiting for that thread included), "hash" the hashing thread's,
   and "other" the total less import, read, method and record;
4. baseline (a), reading the file's lines alone: a process that runs
   ``for line in open(LOG, "rb"): pass`` (binary line iteration, no parsing);
5. baseline (b), ``send_columns`` of the same arrays alone: a prep process (not
   timed) saves the parsed raw counts and sample times with ``np.save``; a second
   process loads them and sends them with the recorder's own ``record_samples``
   (``accel/raw``, columns of ``BLOCK_ROWS`` rows, ``time`` timeline) to an .rrd,
   then flushes. (b) is the time from the first ``send_columns`` to the end of
   the flush, inside that process (its start-up, imports and loading are left
   out: a strict baseline);
6. deletes the log, the .rrd and the arrays unless ``--keep``.

It prints a markdown table: sizes, times, peak memory, the ratio replay / (a + b),
and the cost per hour of log. Logs are read from a warm page cache (just written).
On a shared machine, other processes skew the figures: the load average at the
start of each replay is printed below the table.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
ACCEL_HZ = 125
MB = 1024 * 1024

BASELINE_READ = "import sys\nfor line in open(sys.argv[1], 'rb'):\n    pass\n"

PREP = """
import sys
import numpy as np
from gpsg_viz.logs import read_log
log = read_log(sys.argv[1])
np.save(sys.argv[2], log.accel.counts)
np.save(sys.argv[3], log.accel.time_s)
"""

BASELINE_SEND = """
import json, sys, time
import numpy as np
import rerun as rr
from gpsg_viz.logs.model import AccelSamples
from gpsg_viz.record.recording import record_samples
counts, time_s = np.load(sys.argv[1]), np.load(sys.argv[2])
rec = rr.RecordingStream("gpsg-viz-bench", recording_id="bench-send-columns", send_properties=False)
rec.set_log_time_enabled(False)
rec.set_log_tick_enabled(False)
rec.save(sys.argv[3])
accel = AccelSamples(counts=counts, time_s=time_s, epoch=np.zeros(time_s.size, dtype=np.int64))
t0 = time.perf_counter()
record_samples(rec, accel)
rec.flush()
rec.disconnect()
print(json.dumps({"send_s": time.perf_counter() - t0}))
"""

# The real CLI, with timers around the functions it calls for each stage.
STAGES = """
import json, os, sys, threading, time
from gpsg_viz import runtime
runtime.set_up()  # the process-wide settings of the gpsg-viz command
from collections import defaultdict
spent = defaultdict(float)

def timed(owner, name, stage, any_thread=False):
    # add each call's time to `stage`: calls on the main thread only, unless any_thread
    # (work on other threads overlaps the main thread's)
    original = getattr(owner, name, None)
    if original is None:
        return
    def wrapper(*args, **kwargs):
        if not any_thread and threading.current_thread() is not threading.main_thread():
            return original(*args, **kwargs)
        t0 = time.perf_counter()
        try:
            return original(*args, **kwargs)
        finally:
            spent[stage] += time.perf_counter() - t0
    setattr(owner, name, wrapper)

t_start = time.perf_counter()
import gpsg_viz.cli as cli
import gpsg_viz.cli.inputs as inputs
import gpsg_viz.pipeline.replay as method_replay
import gpsg_viz.record.recording as recording
import rerun as rr
timed(inputs, "read_log", "read")
timed(inputs, "file_sha256", "hash", any_thread=True)
timed(method_replay, "replay", "method")
timed(recording.Recording, "record_samples", "record")
timed(recording.Recording, "record_replay", "record")
timed(rr.RecordingStream, "flush", "record")
spent["import"] = time.perf_counter() - t_start
sys.argv = ["gpsg-viz", *sys.argv[1:]]
try:
    cli.main()
except SystemExit as exc:
    if exc.code not in (0, None):
        raise
spent["total"] = time.perf_counter() - t_start
print(json.dumps(spent), file=sys.stderr)
"""


@dataclass
class Run:
    wall_s: float
    peak_mb: float
    stdout: str = ""
    stderr: str = ""


@dataclass
class Row:
    hours: float
    lines: int = 0
    file_mb: float = 0.0
    simulate: Run | None = None
    replay: Run | None = None
    rrd_mb: float = 0.0
    read_a_s: float = 0.0
    send_b_s: float = 0.0
    send_b_process_s: float = 0.0
    stages: dict[str, float] = field(default_factory=dict)
    load: float = 0.0


def gpsg_viz_command() -> list[str]:
    """The installed `gpsg-viz` beside this Python, else `python -m gpsg_viz`."""
    exe = shutil.which("gpsg-viz", path=str(Path(sys.executable).parent))
    return [exe] if exe else [sys.executable, "-m", "gpsg_viz"]


def measured(command: list[str]) -> Run:
    """Run `command` to its end: wall time and its peak RSS (like `/usr/bin/time -v`).

    The command runs as the only child of a fresh Python, whose
    `getrusage(RUSAGE_CHILDREN).ru_maxrss` is then that one process's peak.
    """
    probe = (
        "import json, resource, subprocess, sys, time\n"
        "t0 = time.perf_counter()\n"
        "done = subprocess.run(sys.argv[1:], capture_output=True)\n"
        "wall = time.perf_counter() - t0\n"
        "peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss\n"
        "sys.stdout.buffer.write(done.stdout)\n"
        "sys.stderr.buffer.write(done.stderr)\n"
        "sys.stderr.write('\\n@@' + json.dumps([done.returncode, wall, peak]))\n"
    )
    result = subprocess.run([sys.executable, "-c", probe, *command], capture_output=True, cwd=ROOT)
    err = result.stderr.decode(errors="replace")
    err, _, tail = err.rpartition("\n@@")
    code, wall, peak = json.loads(tail)
    if code != 0:
        raise SystemExit(f"failed ({code}): {' '.join(map(str, command))}\n{err}")
    # ru_maxrss is in KiB on Linux, bytes on macOS
    peak_mb = peak / MB if sys.platform == "darwin" else peak / 1024
    return Run(wall, peak_mb, result.stdout.decode(errors="replace"), err)


def best(runs: list[Run]) -> Run:
    return min(runs, key=lambda r: r.wall_s)


def bench(hours: float, out: Path, seed: int, repeat: int, stages: bool, keep: bool) -> Row:
    row = Row(hours)
    tag = f"{hours:g}h"
    log, rrd = out / f"bench_{tag}.log", out / f"bench_{tag}.rrd"
    counts, times, sent = out / f"{tag}_counts.npy", out / f"{tag}_time.npy", out / f"{tag}_b.rrd"
    cli = gpsg_viz_command()
    duration = f"{hours * 3600:g}"
    say(f"[{tag}] simulate")
    simulate = [*cli, "simulate", str(log), "--seed", str(seed), "--duration", duration]
    row.simulate = measured([*simulate, "--accel-hz", str(ACCEL_HZ)])
    row.file_mb = log.stat().st_size / MB
    with log.open("rb") as handle:
        row.lines = sum(chunk.count(b"\n") for chunk in iter(lambda: handle.read(1 << 24), b""))
    try:
        say(f"[{tag}] (a) read lines")
        row.read_a_s = best(
            [measured([sys.executable, "-c", BASELINE_READ, str(log)]) for _ in range(repeat)]
        ).wall_s
        say(f"[{tag}] replay")
        row.load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
        replay = [*cli, "replay", str(log), "--save", str(rrd), "-q"]
        row.replay = best([measured(replay) for _ in range(repeat)])
        row.rrd_mb = rrd.stat().st_size / MB
        if stages:
            say(f"[{tag}] replay, by stage")
            done = measured([sys.executable, "-c", STAGES, *replay[len(cli) :]])
            row.stages = json.loads(done.stderr.strip().splitlines()[-1])
        say(f"[{tag}] (b) send_columns")
        measured([sys.executable, "-c", PREP, str(log), str(counts), str(times)])
        runs = [
            measured([sys.executable, "-c", BASELINE_SEND, str(counts), str(times), str(sent)])
            for _ in range(repeat)
        ]
        fastest = min(runs, key=lambda r: json.loads(r.stdout)["send_s"])
        row.send_b_s = json.loads(fastest.stdout)["send_s"]
        row.send_b_process_s = fastest.wall_s
    finally:
        if not keep:
            for path in (log, rrd, counts, times, sent):
                path.unlink(missing_ok=True)
    return row


def say(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def table(rows: list[Row]) -> str:
    header = [
        "log",
        "lines",
        "file MB",
        "simulate s",
        "replay s",
        "replay peak MB",
        ".rrd MB",
        "(a) read lines s",
        "(b) send_columns s",
        "replay / (a+b)",
        "replay s per h",
        "peak MB per h",
        ".rrd MB per h",
    ]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for r in rows:
        assert r.replay is not None and r.simulate is not None
        cells = [
            f"{r.hours:g} h",
            f"{r.lines:,}",
            f"{r.file_mb:.0f}",
            f"{r.simulate.wall_s:.1f}",
            f"{r.replay.wall_s:.1f}",
            f"{r.replay.peak_mb:.0f}",
            f"{r.rrd_mb:.0f}",
            f"{r.read_a_s:.2f}",
            f"{r.send_b_s:.2f}",
            f"{r.replay.wall_s / (r.read_a_s + r.send_b_s):.1f}x",
            f"{r.replay.wall_s / r.hours:.2f}",
            f"{r.replay.peak_mb / r.hours:.0f}",
            f"{r.rrd_mb / r.hours:.1f}",
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def stage_table(rows: list[Row]) -> str:
    names = ["import", "read", "hash", "method", "record"]
    header = ["log", *[f"{n} s" for n in names], "other s", "total s"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for r in rows:
        if not r.stages:
            continue
        total = r.stages.get("total", 0.0)
        # the hash runs on its own thread during the read: not on the replay's path
        other = total - sum(r.stages.get(n, 0.0) for n in names if n != "hash")
        cells = [f"{r.hours:g} h", *[f"{r.stages.get(n, 0.0):.2f}" for n in names]]
        lines.append("| " + " | ".join([*cells, f"{other:.2f}", f"{total:.2f}"]) + " |")
    return "\n".join(lines)


def linear_fit(rows: list[Row]) -> str:
    """Least-squares line through (hours, replay time) and (hours, peak): fixed + per hour."""
    import numpy as np

    hours = np.array([r.hours for r in rows])
    wall = np.array([r.replay.wall_s for r in rows if r.replay])
    peak = np.array([r.replay.peak_mb for r in rows if r.replay])
    (t_h, t_0), (m_h, m_0) = np.polyfit(hours, wall, 1), np.polyfit(hours, peak, 1)
    worst = max(abs(np.polyval([t_h, t_0], hours) - wall) / wall)
    return (
        f"Linear fit over the sizes: replay = {t_0:.1f} s + {t_h:.2f} s per hour of log "
        f"(largest deviation {worst:.0%}); peak memory = {m_0:.0f} MB + {m_h:.1f} MB per hour."
    )


def _figures(r: Run | None) -> dict[str, float] | None:
    return None if r is None else {"wall_s": r.wall_s, "peak_mb": r.peak_mb}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--hours", type=float, nargs="+", default=[1.0, 6.0, 24.0])
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "out")
    parser.add_argument("--seed", type=int, default=2009)
    parser.add_argument("--repeat", type=int, default=1, help="runs per timing; the best counts")
    parser.add_argument("--keep", action="store_true", help="keep the logs, .rrd and arrays")
    parser.add_argument("--no-stages", action="store_true", help="skip the per-stage replay")
    parser.add_argument("--json", type=Path, help="also write the figures here as JSON")
    args = parser.parse_args(argv)
    if any(h <= 0 for h in args.hours) or args.repeat < 1:
        parser.error("--hours must be > 0 and --repeat >= 1")
    args.out.mkdir(parents=True, exist_ok=True)
    rows = [
        bench(h, args.out, args.seed, args.repeat, not args.no_stages, args.keep)
        for h in args.hours
    ]
    print(table(rows))
    if any(r.stages for r in rows):
        print("\nWhere the replay's time goes (the same replay, with timers around its stages):\n")
        print(stage_table(rows))
    if len(rows) > 1:
        print("\n" + linear_fit(rows))
    print(
        "\n(a) = `for line in open(LOG, 'rb'): pass` in a fresh process; (b) = send_columns of "
        "the raw counts and times in columns of 100k rows by the recorder's record_samples, "
        "then a flush, inside its "
        "process "
        "(whole process: "
        + ", ".join(f"{r.hours:g} h {r.send_b_process_s:.1f} s" for r in rows)
        + "). 1-minute load average before each replay (this script's own work included): "
        + ", ".join(f"{r.hours:g} h {r.load:.2f}" for r in rows)
        + f"; {os.cpu_count()} CPUs."
    )
    if args.json:
        figures = [
            {**r.__dict__, "simulate": _figures(r.simulate), "replay": _figures(r.replay)}
            for r in rows
        ]
        args.json.write_text(json.dumps(figures, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
