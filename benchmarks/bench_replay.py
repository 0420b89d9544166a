"""Benchmark: replay day-long 125 Hz logs into an .rrd, against the limit of reading and writing.

    python benchmarks/bench_replay.py                  # 1 h, 6 h and 24 h of log
    python benchmarks/bench_replay.py --hours 0.25 1   # chosen sizes
    python benchmarks/bench_replay.py --keep --repeat 3 --out /tmp/bench

Only the project's own tools are used. Per size it:

1. writes the log with ``gpsg-viz simulate LOG --seed S --duration H*3600 --accel-hz 125``;
2. runs the replay once, untimed, keeping what it records (the ``Replay`` its recorder
   is given, pickled): the limit's epoch entities;
3. times, ``--repeat`` times in turn, as whole processes (wall, CPU and peak resident
   memory: ``os.wait4``'s rusage, the figures ``/usr/bin/time -v`` prints):

   - the replay, ``gpsg-viz replay LOG --save OUT.rrd -q``;
   - the limit: a process with the command's runtime settings that reads the log's
     lines into arrays in one pyarrow pass (``pyarrow.csv`` over the whole file, split
     in two at a line end for the two CPUs: the samples' counts and ticks, and the RMC
     lines' fields, with the numpy that makes fixes of them), then writes what the
     replay writes through the recorder's own ``open_recording``: the raw samples with
     ``send_columns`` (``record_samples``, from its thread) and the same epoch
     entities (``record_replay`` of the kept replay), then the flush. No validation,
     no diagnostics, no hashing, no method. Its figure is the process's wall less the
     time it spends loading the kept replay (printed);

   the best of each counts, and the ratio replay / limit (wall, and CPU) is the figure
   to read: both are measured in the same run, back to back;
4. times the same replay again with timers around its stages (read, hash, method,
   record: the real CLI with its functions wrapped), unless ``--no-stages``. The
   hash runs on a thread during the read, and the raw samples are sent from a
   thread while the method runs: "record" is the main thread's time in the
   recorder (waiting for that thread included), "hash" the hashing thread's,
   and "other" the total less import, read, method and record;
5. baseline (a), reading the file's lines alone: a process that runs
   ``for line in open(LOG, "rb"): pass`` (binary line iteration, no parsing);
6. baseline (b), ``send_columns`` of the same arrays alone: a prep process (not
   timed) saves the parsed raw counts and sample times with ``np.save``; a second
   process loads them and sends them with the recorder's own ``record_samples``
   (``accel/raw``, columns of ``BLOCK_ROWS`` rows, ``time`` timeline) to an .rrd,
   then flushes. (b) is the time from the first ``send_columns`` to the end of
   the flush, inside that process (its start-up, imports and loading are left
   out: a strict baseline);
7. deletes the log, the .rrd files and the arrays unless ``--keep``.

It prints a markdown table: sizes, times, peak memory, the ratios replay / limit and
replay / (a + b), and the cost per hour of log; then the limit's parts. Logs are read
from a warm page cache (just written). On a shared machine, other processes skew the
figures: the load average at the start of each replay and limit is printed below the
table, and the CPU seconds beside the wall.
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

# The end of a script run as `python -c`: the CLI on the rest of argv, a clean exit kept.
RUN_CLI = """
sys.argv = ["gpsg-viz", *sys.argv[1:]]
try:
    cli.main()
except SystemExit as exc:
    if exc.code not in (0, None):
        raise
"""

# The real CLI, its recorder given the replay: pickled for the limit (not timed).
PREP_LIMIT = """
import pickle, sys
from gpsg_viz import runtime
runtime.set_up()
import gpsg_viz.cli as cli
import gpsg_viz.record.recording as recording
kept = sys.argv.pop(1)
record_replay = recording.Recording.record_replay
def keep(self, replay, swept=None):
    with open(kept, "wb") as f:
        pickle.dump({"replay": replay, "swept": swept, "run": self.run}, f, protocol=5)
    return record_replay(self, replay, swept)
recording.Recording.record_replay = keep
""" + RUN_CLI

# The limit: the log's lines into arrays in one pyarrow pass, then what the replay records,
# through the recorder's own functions. The simulator's lines: `$PGACC,x,y,z,tick*hh`, RMC.
LIMIT = """
import json, os, pickle, sys, time
from gpsg_viz import runtime
runtime.set_up()
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
import numpy as np
import pyarrow as pa
import pyarrow.csv as pa_csv
from gpsg_viz.logs.model import AccelSamples, Fixes, Log
from gpsg_viz.record.recording import open_recording
from gpsg_viz.sinks import Sinks
from gpsg_viz.units import KMH_PER_KNOT

log_path, kept_path, out = sys.argv[1:4]
started = time.perf_counter()
with open(kept_path, "rb") as f:
    kept = pickle.load(f)
load_s = time.perf_counter() - started

NAMES = ["kind", "x", "y", "z", "tick", "checksum"]
RMC = ["kind", "time", "status", "lat", "ns", "lon", "ew", "knots", "course", "date"]
RMC_TYPES = {"time": pa.float64(), "lat": pa.float64(), "lon": pa.float64(),
             "knots": pa.float64(), "course": pa.float64(), "date": pa.int64()}

def part(view):
    # "*" made a comma: the checksum is a field. Any line that is not a sample (RMC,
    # comments) has another field count: pyarrow hands it over, and it is kept
    text = np.frombuffer(view, dtype=np.uint8)
    text[text == ord("*")] = ord(",")
    others = []
    def other(row):
        others.append(row.text)
        return "skip"
    table = pa_csv.read_csv(
        pa.py_buffer(view),
        read_options=pa_csv.ReadOptions(column_names=NAMES, use_threads=False, block_size=1 << 26),
        parse_options=pa_csv.ParseOptions(quote_char=False, invalid_row_handler=other),
        convert_options=pa_csv.ConvertOptions(
            column_types=dict.fromkeys(NAMES[1:5], pa.int64()), include_columns=NAMES[1:5]
        ),
    )
    return table, others

read_started = time.perf_counter()
with open(log_path, "rb") as f:
    data = bytearray(os.fstat(f.fileno()).st_size)
    f.readinto(data)
cut = data.rfind(b"\\n", 0, len(data) // 2) + 1
view = memoryview(data)
with ThreadPoolExecutor(2) as pool:
    parts = list(pool.map(part, [view[:cut], view[cut:]]))
n = sum(table.num_rows for table, _ in parts)
counts, tick, lo = np.empty((n, 3)), np.empty(n, dtype=np.int64), 0
for table, _ in parts:
    hi = lo + table.num_rows
    for axis in range(3):
        counts[lo:hi, axis] = table.column(axis).to_numpy()
    tick[lo:hi] = table.column(3).to_numpy()
    lo = hi
rmc_lines = [t for _, others in parts for t in others if t.startswith("$GPRMC,")]
rmc = pa_csv.read_csv(
    pa.py_buffer("\\n".join(rmc_lines).encode()),
    read_options=pa_csv.ReadOptions(column_names=RMC + ["variation", "side", "mode", "checksum"]),
    parse_options=pa_csv.ParseOptions(quote_char=False),
    convert_options=pa_csv.ConvertOptions(column_types=RMC_TYPES, include_columns=RMC[1:]),
)
def column(name):
    return rmc.column(name).to_numpy(zero_copy_only=False)
hhmmss, date = column("time"), column("date")
# ddmmyy of 20yy: years since 1970, then months, then days
day = (date // 100 % 100 - 1 + (date % 100 + 30).astype("datetime64[Y]").astype("datetime64[M]"))
day = day.astype("datetime64[D]") + (date // 10000 - 1)
utc_s = day.astype(np.int64) * 86400.0 + hhmmss // 10000 * 3600
utc_s += hhmmss // 100 % 100 * 60 + hhmmss % 100
valid = column("status") == "A"
def degrees(name, minus, side):
    dm = column(name)
    return np.where(column(side) == minus, -1.0, 1.0) * (dm // 100 + dm % 100 / 60)
fixes = Fixes(
    time_s=utc_s - utc_s[0],
    valid=valid,
    speed_kmh=np.where(valid, column("knots") * KMH_PER_KNOT, np.nan),
    course_deg=column("course"),
    lat_deg=degrees("lat", "S", "ns"),
    lon_deg=degrees("lon", "W", "ew"),
    line=np.zeros(rmc.num_rows, dtype=np.int64),
)
accel = AccelSamples(counts, (tick - tick[0]) / 1000.0, np.zeros(n, dtype=np.int64))
log = Log(path=log_path, format="native", fixes=fixes, accel=accel, lines_read=data.count(b"\\n"))
read_s = time.perf_counter() - read_started

replay, swept, run = kept["replay"], kept["swept"], kept["run"]
if len(fixes) != replay.inputs.n:
    raise SystemExit(f"the limit read {len(fixes)} fixes, the replay {replay.inputs.n} epochs")
write_started = time.perf_counter()
with open_recording(
    Path(out), log, replay.config.to_json(), run.sha256, run.input_name, run,
    sinks=Sinks(save=Path(out)),
) as recording:
    recording.record_samples()  # from its thread, as the replay sends them
    recording.record_replay(replay, swept)
done = time.perf_counter()
print(json.dumps({"load_s": load_s, "read_s": read_s, "write_s": done - write_started}))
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
""" + RUN_CLI + """
spent["total"] = time.perf_counter() - t_start
print(json.dumps(spent), file=sys.stderr)
"""


@dataclass
class Run:
    wall_s: float
    peak_mb: float
    stdout: str = ""
    stderr: str = ""
    cpu_s: float = 0.0  # user + system, of the process and its threads


@dataclass
class Limit:
    """One run of the limit: the process, and its parts (seconds, from inside it)."""

    run: Run
    load_s: float  # loading the kept replay: not part of the limit
    read_s: float  # the log into arrays
    write_s: float  # the recording: samples, epoch entities, flush
    load: float  # 1-minute load average before it

    @property
    def wall_s(self) -> float:
        return self.run.wall_s - self.load_s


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
    limit: Limit | None = None
    limit_rrd_mb: float = 0.0


def gpsg_viz_command() -> list[str]:
    """The installed `gpsg-viz` beside this Python, else `python -m gpsg_viz`."""
    exe = shutil.which("gpsg-viz", path=str(Path(sys.executable).parent))
    return [exe] if exe else [sys.executable, "-m", "gpsg_viz"]


def measured(command: list[str]) -> Run:
    """Run `command` to its end: wall time, CPU time and peak RSS (like `/usr/bin/time -v`).

    The command runs as the only child of a fresh Python, whose
    `getrusage(RUSAGE_CHILDREN)` is then that one process's (peak `ru_maxrss`, CPU).
    """
    probe = (
        "import json, resource, subprocess, sys, time\n"
        "t0 = time.perf_counter()\n"
        "done = subprocess.run(sys.argv[1:], capture_output=True)\n"
        "wall = time.perf_counter() - t0\n"
        "usage = resource.getrusage(resource.RUSAGE_CHILDREN)\n"
        "cpu = usage.ru_utime + usage.ru_stime\n"
        "sys.stdout.buffer.write(done.stdout)\n"
        "sys.stderr.buffer.write(done.stderr)\n"
        "sys.stderr.write('\\n@@' + json.dumps([done.returncode, wall, usage.ru_maxrss, cpu]))\n"
    )
    result = subprocess.run([sys.executable, "-c", probe, *command], capture_output=True, cwd=ROOT)
    err = result.stderr.decode(errors="replace")
    err, _, tail = err.rpartition("\n@@")
    code, wall, peak, cpu = json.loads(tail)
    if code != 0:
        raise SystemExit(f"failed ({code}): {' '.join(map(str, command))}\n{err}")
    # ru_maxrss is in KiB on Linux, bytes on macOS
    peak_mb = peak / MB if sys.platform == "darwin" else peak / 1024
    return Run(wall, peak_mb, result.stdout.decode(errors="replace"), err, cpu)


def best(runs: list[Run]) -> Run:
    return min(runs, key=lambda r: r.wall_s)


def bench(hours: float, out: Path, seed: int, repeat: int, stages: bool, keep: bool) -> Row:
    row = Row(hours)
    tag = f"{hours:g}h"
    log, rrd = out / f"bench_{tag}.log", out / f"bench_{tag}.rrd"
    counts, times, sent = out / f"{tag}_counts.npy", out / f"{tag}_time.npy", out / f"{tag}_b.rrd"
    kept, kept_rrd, limit_rrd = (
        out / f"{tag}_replay.pkl",
        out / f"{tag}_kept.rrd",
        out / f"{tag}_limit.rrd",
    )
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
        replay = [*cli, "replay", str(log), "--save", str(rrd), "-q"]
        say(f"[{tag}] the replay, keeping what it records (not timed)")
        measured(
            [
                sys.executable,
                "-c",
                PREP_LIMIT,
                str(kept),
                *replay[len(cli) : -3],
                "--save",
                str(kept_rrd),
                "-q",
            ]
        )
        replays: list[tuple[Run, float]] = []  # each with the load average before it
        limits: list[Limit] = []
        for turn in range(repeat):  # in turn: the ratio of two runs under the same load
            say(f"[{tag}] replay ({turn + 1}/{repeat})")
            load = load_average()
            replays.append((measured(replay), load))
            say(f"[{tag}] limit ({turn + 1}/{repeat})")
            limits.append(limit(log, kept, limit_rrd))
        row.replay, row.load = min(replays, key=lambda r: r[0].wall_s)
        row.limit = min(limits, key=lambda r: r.wall_s)
        row.rrd_mb = rrd.stat().st_size / MB
        row.limit_rrd_mb = limit_rrd.stat().st_size / MB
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
            for path in (log, rrd, counts, times, sent, kept, kept_rrd, limit_rrd):
                path.unlink(missing_ok=True)
    return row


def limit(log: Path, kept: Path, rrd: Path) -> Limit:
    """One run of the limit process (LIMIT) on `log`, with the replay kept in `kept`."""
    load = load_average()
    run = measured([sys.executable, "-c", LIMIT, str(log), str(kept), str(rrd)])
    parts = json.loads(run.stdout.strip().splitlines()[-1])
    return Limit(run, parts["load_s"], parts["read_s"], parts["write_s"], load)


def load_average() -> float:
    return os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")


def say(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def table(rows: list[Row]) -> str:
    header = [
        "log",
        "lines",
        "file MB",
        "simulate s",
        "replay s",
        "limit s",
        "replay / limit",
        "replay CPU s",
        "limit CPU s",
        "CPU replay / limit",
        "replay peak MB",
        "limit peak MB",
        ".rrd MB (limit's)",
        "(a) read lines s",
        "(b) send_columns s",
        "replay / (a+b)",
        "replay s per h",
        "peak MB per h",
    ]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for r in rows:
        assert r.replay is not None and r.simulate is not None and r.limit is not None
        cells = [
            f"{r.hours:g} h",
            f"{r.lines:,}",
            f"{r.file_mb:.0f}",
            f"{r.simulate.wall_s:.1f}",
            f"{r.replay.wall_s:.1f}",
            f"{r.limit.wall_s:.1f}",
            f"{r.replay.wall_s / r.limit.wall_s:.2f}x",
            f"{r.replay.cpu_s:.1f}",
            f"{r.limit.run.cpu_s:.1f}",
            f"{r.replay.cpu_s / r.limit.run.cpu_s:.2f}x",
            f"{r.replay.peak_mb:.0f}",
            f"{r.limit.run.peak_mb:.0f}",
            f"{r.rrd_mb:.0f} ({r.limit_rrd_mb:.0f})",
            f"{r.read_a_s:.2f}",
            f"{r.send_b_s:.2f}",
            f"{r.replay.wall_s / (r.read_a_s + r.send_b_s):.1f}x",
            f"{r.replay.wall_s / r.hours:.2f}",
            f"{r.replay.peak_mb / r.hours:.0f}",
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def limit_table(rows: list[Row]) -> str:
    header = ["log", "limit s", "start-up and imports s", "read s", "write s", "load replay s"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for r in rows:
        if r.limit is None:
            continue
        lim = r.limit
        rest = lim.wall_s - lim.read_s - lim.write_s
        cells = [f"{r.hours:g} h", f"{lim.wall_s:.2f}", f"{rest:.2f}", f"{lim.read_s:.2f}"]
        lines.append("| " + " | ".join([*cells, f"{lim.write_s:.2f}", f"{lim.load_s:.2f}"]) + " |")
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
    return None if r is None else {"wall_s": r.wall_s, "cpu_s": r.cpu_s, "peak_mb": r.peak_mb}


def _limit_figures(r: Limit | None) -> dict[str, float] | None:
    if r is None:
        return None
    parts = {"load_s": r.load_s, "read_s": r.read_s, "write_s": r.write_s, "load": r.load}
    return {**_figures(r.run), "wall_s": r.wall_s, **parts}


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
    print("\nThe limit's parts (inside its process; its figure leaves out loading the replay):\n")
    print(limit_table(rows))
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
        + "). The limit: the log's lines into arrays by pyarrow.csv, then the recorder's "
        "open_recording, record_samples and record_replay of the replay's own result: what "
        "the replay writes, without validation, hashing or the method. 1-minute load "
        "average before each (this script's own work included): "
        + ", ".join(
            f"{r.hours:g} h {r.load:.2f} / {r.limit.load if r.limit else float('nan'):.2f}"
            for r in rows
        )
        + f" (replay / limit); {os.cpu_count()} CPUs."
    )
    if args.json:
        figures = [
            {
                **r.__dict__,
                "simulate": _figures(r.simulate),
                "replay": _figures(r.replay),
                "limit": _limit_figures(r.limit),
            }
            for r in rows
        ]
        args.json.write_text(json.dumps(figures, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
