"""A sweep shared between processes: forked calls, the cut of the refits, the same scores.

`Forked` runs a call in a forked child and gives its value back; where the child fails
or dies the call runs in the parent instead, and a child still running when the caller
leaves is killed. `split_slices` cuts the refits (in pieces) where the largest share is least. A
sweep on 2 or 3 processes gives every window the scores it gets on one, and a Ctrl-C
during a shared sweep ends the command and its children.
"""

from __future__ import annotations

import itertools
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from gpsg_viz.config import ReplayConfig, parse_method
from gpsg_viz.logs import read_log
from gpsg_viz.pipeline import shares
from gpsg_viz.pipeline import sweep as sweep_module
from gpsg_viz.pipeline.forked import Forked, can_fork
from gpsg_viz.pipeline.orchestrate import plan_log
from gpsg_viz.pipeline.shares import additive_costs, split_slices
from gpsg_viz.pipeline.sweep import SweepSplit
from gpsg_viz.simulate import DriveParams, simulate_drive
from gpsg_viz.simulate.native_writer import write_native_log

forking = pytest.mark.skipif(not can_fork(), reason="no fork here: a sweep stays in-process")
PARENT = os.getpid()


def _pid() -> int:
    return os.getpid()


def _fails_in_child() -> str:
    if os.getpid() != PARENT:
        raise ValueError("only in the child")
    return "run here"


def _killed_in_child() -> str:
    if os.getpid() != PARENT:
        os.kill(os.getpid(), signal.SIGKILL)
    return "run here after all"


@forking
def test_a_forked_call_runs_in_another_process_and_gives_its_value_back():
    with Forked(_pid) as child:
        assert child.result() not in (PARENT, None)
    assert child.failure is None and child.elapsed_s >= 0


@forking
def test_a_call_that_fails_or_dies_in_the_child_runs_here_instead():
    failing = Forked(_fails_in_child)
    assert failing.result() == "run here"
    assert failing.failure == "ValueError: only in the child"
    killed = Forked(_killed_in_child)
    assert killed.result() == "run here after all"
    assert "ended without a result" in killed.failure


@forking
def test_closing_kills_a_child_still_running():
    child = Forked(lambda: time.sleep(60))
    started = time.monotonic()
    child.close()
    assert time.monotonic() - started < 10
    assert not child._process.is_alive()


def _largest(costs, cuts, ahead):
    shares = [sum(costs[lo:hi]) for lo, hi in cuts]
    shares[0] += ahead
    return max(shares)


def split_refits(costs, processes, ahead=0.0):
    return split_slices(additive_costs(costs), processes, ahead)


def test_the_refits_are_cut_where_the_largest_share_is_least():
    assert split_refits([1, 1, 1, 1], 2) == [(0, 2), (2, 4)]
    # this process replays first (ahead 2): it takes one refit, the child three
    assert split_refits([1, 1, 1, 1], 2, ahead=2) == [(0, 1), (1, 4)]
    assert split_refits([5], 2, ahead=10) == [(0, 0), (0, 1)]  # the replay alone is more
    assert split_refits([1, 1, 10], 3) == [(0, 2), (2, 3)]  # a third slice would not help
    assert split_refits([1, 2, 3], 1) == [(0, 3)]
    assert split_refits([], 2) == []
    rng = np.random.default_rng(5)
    for _ in range(40):  # against every contiguous cut, by brute force
        costs = rng.uniform(0, 10, rng.integers(1, 7)).tolist()
        processes, ahead = int(rng.integers(1, 4)), float(rng.uniform(0, 10))
        cuts = split_refits(costs, processes, ahead)
        assert cuts[0][0] == 0 and cuts[-1][1] == len(costs) and len(cuts) <= processes
        assert all(a[1] == b[0] for a, b in itertools.pairwise(cuts))
        best = min(
            _largest(costs, list(itertools.pairwise((0, *inner, len(costs)))), ahead)
            for k in range(processes)
            for inner in itertools.combinations_with_replacement(range(len(costs) + 1), k)
            if list(inner) == sorted(inner)
        )
        assert _largest(costs, cuts, ahead) == pytest.approx(best)


def test_a_share_that_ends_inside_a_refit_passes_it_to_its_last_window():
    # refit 5: windows ending at epochs 9, 19, 29 (3 pieces); refit 6: one window to 39
    pieces = [(5, [(0, 5, 9)]), (5, [(1, 15, 19)]), (5, [(2, 25, 29)]), (6, [(3, 35, 39)])]
    costs = shares.slice_costs(pieces)
    w = shares.WINDOW_COST_EPOCHS
    assert costs[0, 1] == 10 + w  # the first window: a pass to epoch 10
    assert costs[0, 3] == 30 + 3 * w  # the whole refit: one pass, to 30
    assert costs[1, 3] == 30 + 2 * w  # its later pieces: still a pass from the start
    assert costs[2, 4] == 30 + 40 + 2 * w  # past the refit's end: its pass, then the next's
    assert costs[0, 4] == 30 + 40 + 4 * w and costs[2, 2] == 0
    merged = shares.merged(pieces[1:])
    assert merged == [(5, [(1, 15, 19), (2, 25, 29)]), (6, [(3, 35, 39)])]


@pytest.fixture(scope="module")
def drive(tmp_path_factory) -> Path:
    params = DriveParams(seed=7, duration_s=400.0, accel_hz=5, grade="hills")
    path = tmp_path_factory.mktemp("forked") / "drive.log"
    write_native_log(path, simulate_drive(params), params)
    return path


def _split(drive: Path, processes: int) -> tuple[SweepSplit, dict]:
    log = read_log(drive)
    methods = tuple(parse_method(m) for m in ("vd:9", "ad", "kf", "hold"))
    config = ReplayConfig(methods=methods, gps_lag_s=None)
    windows = list(plan_log(log, config, (5.0, 30.0)).windows)
    with SweepSplit(log, config, windows, processes=processes) as split:
        result = split.result()
    return split, _columns_of(result)


def _columns_of(result) -> dict:
    columns = {}
    for name, method in result.methods.items():
        for part in ("scores", "scores_no_prediction"):
            for key, value in vars(getattr(method, part)).items():
                columns[(name, part, key)] = value
    return columns


@pytest.fixture(scope="module")
def one_process(drive) -> dict:
    return _split(drive, 1)[1]


@forking
@pytest.mark.parametrize("processes", [2, 3])
def test_a_sweep_on_several_processes_scores_every_window_as_on_one(
    drive, one_process, processes, monkeypatch
):
    # a short log: every share worth a fork here (a day's sweep has them by the thousand)
    monkeypatch.setattr(shares, "MIN_SHARE_EPOCHS", 1.0)
    split, shared = _split(drive, processes)
    assert len(split.children) == processes - 1  # the refits were shared...
    assert all(child.failure is None for child in split.children)  # ...and scored there
    assert one_process.keys() == shared.keys()
    for key, value in one_process.items():
        if isinstance(value, np.ndarray):
            assert np.array_equal(value, shared[key], equal_nan=True), key
        else:
            assert value == shared[key], key


def test_a_refit_swept_in_two_pieces_scores_its_windows_as_whole(drive, one_process):
    log = read_log(drive)
    methods = tuple(parse_method(m) for m in ("vd:9", "ad", "kf", "hold"))
    config = ReplayConfig(methods=methods, gps_lag_s=None)
    windows = list(plan_log(log, config, (5.0, 30.0)).windows)
    split = SweepSplit(log, config, windows)
    refits = split.own
    index, group = max(refits, key=lambda refit: len(refit[1]))  # a refit of many windows
    half = len(group) // 2
    at = refits.index((index, group))
    first = [*refits[:at], (index, group[:half])]
    second = [(index, group[half:]), *refits[at + 1 :]]
    found = split._scored(first) + split._scored(second)
    result = sweep_module.SweepResult(
        tuple(windows), sweep_module._joined(found, [m.name for m in config.all_methods])
    )
    pieces = _columns_of(result)
    for key, value in one_process.items():
        if isinstance(value, np.ndarray):
            assert np.array_equal(value, pieces[key], equal_nan=True), key


@forking
def test_a_share_that_cannot_be_forked_is_swept_here(drive, one_process, monkeypatch):
    monkeypatch.setattr(shares, "MIN_SHARE_EPOCHS", 1.0)

    def no_fork(_call):
        raise OSError(11, "Resource temporarily unavailable")

    monkeypatch.setattr(sweep_module, "Forked", no_fork)
    split, columns = _split(drive, 3)
    assert split.children == []
    for key, value in one_process.items():
        if isinstance(value, np.ndarray):
            assert np.array_equal(value, columns[key], equal_nan=True), key


def test_a_sweep_of_no_window_scores_none(drive):
    log = read_log(drive)
    config = ReplayConfig(methods=(parse_method("kf"),), gps_lag_s=None)
    with SweepSplit(log, config, [], processes=2) as split:
        result = split.result()
    assert result.windows == () and len(result.methods["kf"].scores) == 0
    assert split_slices(shares.slice_costs([]), 2) == []


@forking
def test_a_short_sweep_forks_nothing(drive):
    log = read_log(drive)
    config = ReplayConfig(methods=(parse_method("kf"),), gps_lag_s=None)
    windows = list(plan_log(log, config, (10.0, 30.0)).windows)
    with SweepSplit(log, config, windows, processes=4) as split:
        assert split.children == []  # its whole cost is under one share worth a fork


def test_jobs_of_0_is_refused_in_one_line(tmp_path):
    from conftest import SAMPLE

    done = subprocess.run(
        [sys.executable, "-m", "gpsg_viz", "compare", str(SAMPLE), "--jobs", "0"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 2
    assert "--jobs" in done.stderr and "Traceback" not in done.stderr


def _children(pid: int) -> list[int]:
    try:
        text = Path(f"/proc/{pid}/task/{pid}/children").read_text()
    except OSError:
        return []
    return [int(part) for part in text.split()]


@forking
@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="needs /proc")
def test_ctrl_c_in_a_shared_sweep_ends_the_command_and_its_children(tmp_path):
    params = DriveParams(seed=3, duration_s=3600.0, accel_hz=5)
    log = tmp_path / "long.log"
    write_native_log(log, simulate_drive(params), params)
    command = [sys.executable, "-m", "gpsg_viz", "replay", str(log), "--method", "kf"]
    command += ["--outage-every", "2", "--outage-length", "30", "--jobs", "2"]
    command += ["--metrics-json", str(tmp_path / "m.json"), "-q"]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 60
    forked: list[int] = []
    while not forked and process.poll() is None and time.monotonic() < deadline:
        forked = _children(process.pid)
        time.sleep(0.02)
    if not forked:
        process.kill()
        pytest.skip("the sweep ended before a child was seen (a fast machine)")
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=30)
    assert process.returncode == 130, stderr
    assert b"Traceback" not in stderr
    assert not (tmp_path / "m.json").exists()
    time.sleep(0.2)
    for pid in forked:
        assert not Path(f"/proc/{pid}").exists() or _zombie(pid), pid


def _zombie(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] == "Z"
    except OSError:
        return True


def test_the_api_takes_jobs_and_refuses_a_bad_one(drive, monkeypatch):
    import gpsg_viz
    from gpsg_viz.errors import UsageError

    monkeypatch.setattr(shares, "MIN_SHARE_EPOCHS", 1.0)  # forked even here

    with pytest.raises(UsageError, match="jobs: must be a whole number, 1 or more"):
        gpsg_viz.replay(drive, methods=["kf"], sweep=(10, 30), jobs=0)
    with pytest.raises(UsageError, match="jobs"):
        gpsg_viz.compare(drive, methods=["kf"], jobs=1.5)
    one = gpsg_viz.replay(drive, methods=["kf", "vd:9"], sweep=(20, 30)).metrics()
    two = gpsg_viz.replay(drive, methods=["kf", "vd:9"], sweep=(20, 30), jobs=2).metrics()
    assert one["sweep"] == two["sweep"] and one["methods"] == two["methods"]
