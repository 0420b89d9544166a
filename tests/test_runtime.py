"""Process-wide settings belong to the command's entry point (gpsg_viz.runtime) alone:
the command runs with them, a library call changes none of them."""

from __future__ import annotations

import gc
import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import ROOT, SAMPLE

from gpsg_viz import runtime
from gpsg_viz.config import ReplayConfig, parse_outage


def _probe(body: str, **kwargs) -> subprocess.CompletedProcess:
    """The real entry point with the CLI's main() replaced by `body` (a function's source)."""
    source = (
        "import gpsg_viz.cli\n"
        f"{body}\n"
        "gpsg_viz.cli.main = probe\n"
        "from gpsg_viz.__main__ import run\n"
        "run()\n"
    )
    return subprocess.Popen(
        [sys.executable, "-c", source],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **kwargs,
    )


def test_the_command_runs_with_the_short_switch_interval():
    body = "def probe():\n    import sys\n    print(sys.getswitchinterval())"
    out, err = _probe(body).communicate(timeout=60)
    assert float(out.strip().splitlines()[-1]) == pytest.approx(runtime.SWITCH_INTERVAL_S), err


def test_a_library_replay_and_recording_change_nothing_process_wide(tmp_path):
    from gpsg_viz.logs import read_log
    from gpsg_viz.pipeline.replay import replay
    from gpsg_viz.record import open_recording

    def process_wide() -> tuple:
        handlers = tuple(signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM))
        blas = os.environ.get("OPENBLAS_NUM_THREADS")
        return sys.getswitchinterval(), gc.get_freeze_count(), handlers, blas, sys.unraisablehook

    before = process_wide()
    seen = []
    log = read_log(SAMPLE)
    config = ReplayConfig(outages=(parse_outage("74"),))
    with open_recording(tmp_path / "out.rrd", log, config.to_json(), "0" * 64, "x") as recording:
        recording.record_samples()
        result = replay(log, config)
        seen.append(process_wide())  # while Rerun's sample thread runs
        recording.record_replay(result, None)
    assert seen == [before] and process_wide() == before
    assert (tmp_path / "out.rrd").stat().st_size > 0


def test_sigterm_while_the_command_works_exits_130_with_one_line():
    body = "def probe():\n    import time\n    print('ready', flush=True)\n    time.sleep(30)"
    process = _probe(body)
    assert process.stdout.readline().strip() == "ready"
    process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=30)
    assert process.returncode == runtime.INTERRUPTED_EXIT
    assert err.strip().splitlines() == [runtime.INTERRUPTED_LINE]


def test_an_interrupt_a_library_swallowed_still_ends_the_command():
    # pynmea2 converts fields under a bare `except:`: the one flag keeps the signal
    body = (
        "def probe():\n"
        "    import os, signal, time\n"
        "    from gpsg_viz import runtime\n"
        "    try:\n"
        "        os.kill(os.getpid(), signal.SIGINT)\n"
        "        time.sleep(5)\n"
        "    except BaseException:\n"
        "        pass\n"
        "    runtime.check_interrupted()\n"
        "    print('not reached')"
    )
    process = _probe(body)
    out, err = process.communicate(timeout=30)
    assert process.returncode == runtime.INTERRUPTED_EXIT and "not reached" not in out
    assert err.strip().splitlines() == [runtime.INTERRUPTED_LINE]


def test_the_exit_code_is_the_commands():
    body = "def probe():\n    raise SystemExit(3)"
    process = _probe(body)
    process.communicate(timeout=30)
    assert process.returncode == 3


def test_process_wide_calls_live_in_the_runtime_module_only():
    pattern = re.compile(r"setswitchinterval|gc\.freeze|os\._exit|signal\.signal\(")
    found = sorted(
        str(path.relative_to(ROOT))
        for path in (ROOT / "gpsg_viz").rglob("*.py")
        if pattern.search(path.read_text())
    )
    assert found == [str(Path("gpsg_viz") / "runtime.py")]


def test_the_profile_variable_writes_the_commands_profile_before_it_exits(tmp_path):
    import pstats

    profile = tmp_path / "info.prof"
    env = {**os.environ, runtime.PROFILE_ENV: str(profile)}
    ok = subprocess.run(
        [sys.executable, "-m", "gpsg_viz", "info", str(SAMPLE)], env=env, capture_output=True
    )
    assert ok.returncode == 0, ok.stderr
    functions = {name for _, _, name in pstats.Stats(str(profile)).stats}
    assert {"_load_main", "read_log"} <= functions  # the CLI imported and run
    # a failed command keeps its exit code and still writes its profile
    failed = tmp_path / "failed.prof"
    env[runtime.PROFILE_ENV] = str(failed)
    missing = subprocess.run(
        [sys.executable, "-m", "gpsg_viz", "info", str(tmp_path / "none.log")],
        env=env,
        capture_output=True,
    )
    assert missing.returncode == 1, missing.stderr
    assert missing.stderr.decode().strip().count("\n") == 0  # still its one line
    assert "read_log" in {name for _, _, name in pstats.Stats(str(failed)).stats}


def test_a_local_workers_heartbeat_at_the_clusters_close_is_dropped_and_nothing_else():
    """The traceback a worker logs when its last heartbeat meets the scheduler just closed
    (a race of every LocalCluster's close) once stood under the fleet's last line."""
    import logging

    def record(message: str) -> logging.LogRecord:
        return logging.LogRecord("distributed.worker", logging.ERROR, "", 0, message, (), None)

    assert not runtime._drop_heartbeat_at_close(record(runtime.HEARTBEAT_LOST + "."))
    assert runtime._drop_heartbeat_at_close(record("Compute Failed"))
