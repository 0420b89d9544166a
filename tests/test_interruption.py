"""Ctrl-C (SIGINT) and a kill (SIGTERM) during a long replay: exit 130, OUT intact, no temp files.

`gpsg-viz replay BIG.log --save OUT.rrd` runs as a real process on a 40-minute
125 Hz simulated log, with an earlier OUT in place. The signal comes either
midway (about a second in, or at 60 % of what an uninterrupted replay takes here
if that is less: while the log is read or replayed) or once the temporary
`.out.rrd.*.tmp` has data in it (the recording is being written). The four runs
go in parallel; a run the signal reached only after it had finished (exit 0, OUT
the complete new recording: a loaded machine can get there between the check
and the kill) is run again alone, at most twice. With the calibrating replay
the test takes 3-15 s, so it is in
the default suite (GPSG_SKIP_SLOW=1 leaves it out). Where one replay takes over
MAX_REPLAY_S (the test would pass 15 s) it skips itself unless GPSG_SLOW_TESTS=1.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

EARLIER_OUT = b"an earlier recording, not to be touched\n"
INTERRUPTED_EXIT = 130  # what `gpsg-viz` exits with on SIGINT or SIGTERM (gpsg_viz/runtime.py)
MAX_REPLAY_S = 5.0

pytestmark = pytest.mark.skipif(
    bool(os.environ.get("GPSG_SKIP_SLOW")), reason="GPSG_SKIP_SLOW is set"
)


@pytest.fixture(scope="module")
def big_log(tmp_path_factory) -> tuple[Path, float]:
    """A 40-minute drive at 125 Hz (~300k lines, ~7.7 MB), simulated once, and how many
    seconds an uninterrupted replay of it takes here (the moment "midway" is half of it)."""
    from gpsg_viz.simulate import DriveParams, simulate_drive
    from gpsg_viz.simulate.native_writer import write_native_log

    params = DriveParams(seed=3, duration_s=2400.0, accel_hz=125)
    folder = tmp_path_factory.mktemp("big")
    path = folder / "big.log"
    write_native_log(path, simulate_drive(params), params)
    started = time.monotonic()
    done = subprocess.run(
        [sys.executable, "-m", "gpsg_viz", "replay", str(path), "--save", str(folder / "a.rrd")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    return path, time.monotonic() - started


def _temporaries(folder: Path) -> list[Path]:
    return [p for p in folder.iterdir() if p.name.startswith(".out.rrd.") and p.suffix == ".tmp"]


def _start(big_log: Path, folder: Path) -> tuple[subprocess.Popen, Path, float]:
    folder.mkdir()
    out = folder / "out.rrd"
    out.write_bytes(EARLIER_OUT)
    command = [sys.executable, "-m", "gpsg_viz", "replay", str(big_log), "--save", str(out)]
    process = subprocess.Popen(
        command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=folder
    )
    return process, out, time.monotonic()


def _signal_when(
    process: subprocess.Popen, folder: Path, started: float, when: str, signum: int, midway: float
) -> str:
    """Send `signum` `midway` s in, or once the temporary OUT has data; return what was hit."""
    while process.poll() is None and time.monotonic() - started < 60:
        if when == "midway" and time.monotonic() - started >= midway:
            break
        if when == "while writing OUT" and any(p.stat().st_size for p in _live(folder)):
            break
        time.sleep(0.002)
    if process.poll() is not None:
        return "finished first"
    process.send_signal(signum)
    return when


def _live(folder: Path) -> list[Path]:
    found = []
    for path in _temporaries(folder):
        try:
            path.stat()
        except FileNotFoundError:
            continue
        found.append(path)
    return found


def _run_case(big_log: Path, folder: Path, signum: int, when: str, midway: float):
    process, out, started = _start(big_log, folder)
    hit = _signal_when(process, folder, started, when, signum, midway)
    stdout, stderr = process.communicate(timeout=120)
    return process.returncode, hit, stdout, stderr, out


def _check_case(name: str, result, folder: Path, when: str) -> None:
    code, hit, stdout, stderr, out = result
    assert hit == when, (
        f"{name}: the replay ended (exit {code}) before the signal; use a longer log\n{stderr}"
    )
    assert code == INTERRUPTED_EXIT, f"{name}: exit {code}\n{stderr}"
    assert "Traceback" not in stderr + stdout, f"{name}:\n{stderr}"
    assert stderr.strip().splitlines()[-1:] == ["gpsg-viz: interrupted; no output was changed"], (
        f"{name}:\n{stderr}"
    )
    assert out.read_bytes() == EARLIER_OUT, f"{name}: the earlier OUT was changed"
    assert sorted(p.name for p in folder.iterdir()) == ["out.rrd"], f"{name}: stray files"


def _too_late(result, folder: Path) -> bool:
    """The signal was sent, but the run had already finished its work (exit 0): on a
    loaded machine the process can reach its end between the check and the kill. Then
    OUT must be the complete new recording, and nothing else left behind."""
    code, hit, _, stderr, out = result
    if code != 0 or hit == "finished first":
        return False
    assert out.read_bytes()[:4] == b"RRF2" and out.read_bytes() != EARLIER_OUT, stderr
    assert sorted(p.name for p in folder.iterdir()) == ["out.rrd"], "stray files"
    return True


def test_sigint_and_sigterm_leave_out_intact(big_log, tmp_path):
    big_log, replay_s = big_log
    if replay_s > MAX_REPLAY_S and not os.environ.get("GPSG_SLOW_TESTS"):
        pytest.skip(f"one replay takes {replay_s:.1f} s here: over 15 s in all (GPSG_SLOW_TESTS=1)")
    midway = min(1.0, 0.6 * replay_s)  # ~1 s in, or earlier when the whole run is shorter
    cases = [
        (signum, when)
        for signum in (signal.SIGINT, signal.SIGTERM)
        for when in ("midway", "while writing OUT")
    ]
    folders = [tmp_path / f"run{n}_{signal.Signals(s).name}" for n, (s, _) in enumerate(cases)]
    with ThreadPoolExecutor(len(cases)) as pool:  # the four runs at once, each signalled alone
        results = list(
            pool.map(
                lambda case: _run_case(big_log, case[1], case[0][0], case[0][1], midway),
                zip(cases, folders, strict=True),
            )
        )
    for (signum, when), folder, result in zip(cases, folders, results, strict=True):
        name = f"{signal.Signals(signum).name} {when}"
        for attempt in range(2):  # a signal that came too late: once more, alone
            if not _too_late(result, folder):
                break
            folder = folder.with_name(f"{folder.name}_again{attempt}")
            result = _run_case(big_log, folder, signum, when, midway)
        _check_case(name, result, folder, when)
    assert big_log.stat().st_size > 7_000_000  # the input is untouched (and was long enough)
