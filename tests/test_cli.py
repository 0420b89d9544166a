"""The command line as users and their scripts see it: exit codes, messages, outputs."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import typer
from conftest import SAMPLE, run_cli

from gpsg_viz.logs.native.sentences import gacc_sentence

DATA = Path(__file__).parent / "data"
RMC = "$GPRMC,080000.00,A,2447.0000,N,12100.0000,E,0.00,90.0,010309,,,A*53"


def gpsg(*args, cwd=None) -> subprocess.CompletedProcess:
    """The installed entry point in a real process: what a user's shell sees."""
    return subprocess.run(
        [sys.executable, "-m", "gpsg_viz", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=cwd,
    )


def test_replay_prints_a_table_per_method(sample_replay):
    out = sample_replay["output"].stdout
    for name in ("sensor", "vd1", "vd5", "vd9", "ad"):
        assert any(line.split()[0] == name for line in out.splitlines() if line.strip())
    assert "outage RMSE" in out


def test_metrics_json_has_the_documented_keys(sample_replay):
    doc = sample_replay["metrics"]
    assert set(doc) >= {"tool", "input", "epochs", "bias_counts", "gps_lag_s", "methods"}
    assert doc["tool"]["version"] and doc["input"]["format"] == "native"
    assert len(doc["input"]["sha256"]) == 64
    assert doc["epochs"] == 126
    # the default --gps-lag auto finds the simulator's 5 s lag from the GPS before the outage
    assert doc["gps_lag"]["mode"] == "auto" and doc["gps_lag"]["reliable"]
    assert abs(doc["gps_lag_s"] - 5.0) < 0.5
    assert set(doc["methods"]) == {"sensor", "vd1", "vd5", "vd9", "ad"}
    for name, block in doc["methods"].items():
        assert all(isinstance(e, int) for e in block["corrections"] + block["predicted"])
        outage = block["outage"]
        assert set(outage) >= {"rmse_kmh", "max_abs_kmh", "end_abs_kmh", "rmse_kmh_no_prediction"}
        assert outage["max_abs_kmh"] >= outage["rmse_kmh"] >= 0
        if name == "sensor":
            assert block["predicted"] == [] and block["corrections"] == []
    # corrections happen only where GPS is seen: before the outage at 74 s
    assert max(doc["methods"]["vd1"]["corrections"]) < 74


def test_simulate_reproduces_the_shipped_sample(tmp_path):
    out = tmp_path / "drive.log"
    assert run_cli("simulate", out, "--seed", "2009").exit_code == 0
    assert out.read_bytes() == SAMPLE.read_bytes()


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--method", "xx"], "vd:T"),
        (["--method", "vd:0"], "must be greater"),
        (["--outage", "80:70"], "START < END"),
        (["--bias", "lots"], "auto"),
        (["--forward", "+w"], "expected auto, an axis"),
        (["--start", "-1"], "0 or more"),
    ],
)
def test_bad_options_are_usage_errors(args, needle):
    done = gpsg("replay", SAMPLE, *args)
    assert done.returncode == 2
    assert needle in done.stderr and "Traceback" not in done.stderr


@pytest.mark.parametrize(
    "content, needle",
    [
        (b"", "empty"),
        (b"hello world\nthis is not a log\n", "not a log of any known format"),
        (RMC.encode() + b"\n", "no $PGACC"),
        (gacc_sentence(1, 2, 64).encode() + b"\n", "no RMC"),
    ],
)
def test_unusable_logs_fail_with_one_line(tmp_path, content, needle):
    log = tmp_path / "bad.log"
    log.write_bytes(content)
    done = gpsg("replay", log)
    assert done.returncode == 1
    assert needle in done.stderr and str(log) in done.stderr
    assert "Traceback" not in done.stderr and len(done.stderr.strip().splitlines()) == 1


def test_missing_file_and_directory(tmp_path):
    for path, needle in [(tmp_path / "nope.log", "no such file"), (tmp_path, "directory")]:
        done = gpsg("replay", path)
        assert done.returncode == 1 and needle in done.stderr and "Traceback" not in done.stderr


def test_a_pipe_is_refused_at_once(tmp_path):
    # a FIFO with no writer: opening it would block, and it could be read only once
    fifo = tmp_path / "drive.log"
    os.mkfifo(fifo)
    done = gpsg("replay", fifo, "--save", tmp_path / "out.rrd")
    assert done.returncode == 1 and "is not a regular file" in done.stderr
    assert str(fifo) in done.stderr and len(done.stderr.strip().splitlines()) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["drive.log"]


def test_options_outside_the_log_are_refused():
    for args, needle in [(["--outage", "500"], "after the log ends"), (["--start", "999"], "past")]:
        done = gpsg("replay", SAMPLE, *args)
        assert done.returncode == 1 and needle in done.stderr


def test_corrupt_lines_are_counted_with_line_numbers(tmp_path):
    lines = SAMPLE.read_bytes().splitlines(keepends=True)
    lines[20] = lines[20].replace(b"*", b"0*", 1)  # breaks the checksum
    lines.insert(40, b"\xff\xfe garbage\n")
    log = tmp_path / "corrupt.log"
    log.write_bytes(b"".join(lines))
    out = tmp_path / "out.json"
    done = gpsg("replay", log, "--metrics-json", out)
    assert done.returncode == 0, done.stderr
    assert "2 of" in done.stderr and "line 21: bad checksum" in done.stderr
    assert "line 41: non-ASCII" in done.stderr
    # the corrupted fix leaves a 2 s gap: filled with an epoch without GPS, as in every format
    assert json.loads(out.read_text())["epochs"] == 126


def test_failed_run_leaves_existing_output_untouched(tmp_path):
    out = tmp_path / "out.rrd"
    out.write_bytes(b"earlier recording")
    bad = tmp_path / "bad.log"
    bad.write_text("not a log\n")
    assert gpsg("replay", bad, "--save", out).returncode == 1
    assert out.read_bytes() == b"earlier recording"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.log", "out.rrd"]


def test_output_in_a_missing_folder_is_refused(tmp_path):
    done = gpsg("replay", SAMPLE, "--save", tmp_path / "no" / "such" / "out.rrd")
    assert done.returncode == 1 and "does not exist" in done.stderr


def test_help_has_examples():
    done = gpsg("replay", "--help")
    assert done.returncode == 0 and "gpsg-viz replay recordings/thesis_drive.log" in done.stdout


def test_version():
    from gpsg_viz import __version__

    done = gpsg("--version")
    assert done.returncode == 0 and done.stdout.strip() == f"gpsg-viz {__version__}"


@pytest.mark.parametrize(("preset", "expected"), [(None, "1"), ("3", "3")])
def test_the_command_runs_openblas_on_one_thread_unless_told(preset, expected):
    # its threads spin against the reader's and Rerun's; a user's own setting is kept
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    if preset is not None:
        env["OPENBLAS_NUM_THREADS"] = preset
    probe = (  # the command's main() replaced by one that prints what it would see
        "import os\n"
        "import gpsg_viz.cli\n"
        "gpsg_viz.cli.main = lambda: print(os.environ.get('OPENBLAS_NUM_THREADS'))\n"
        "from gpsg_viz.__main__ import run\n"
        "run()\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, env=env, timeout=60
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().splitlines()[-1] == expected


def test_the_input_hash_spans_every_read_piece(tmp_path, monkeypatch):
    import hashlib

    import gpsg_viz.cli.inputs as cli

    data = bytes(range(256)) * 40 + b"tail"  # not a whole number of pieces
    path = tmp_path / "input.log"
    path.write_bytes(data)
    monkeypatch.setattr(cli, "HASH_READ_BYTES", 1000)
    assert cli.file_sha256(path) == hashlib.sha256(data).hexdigest()
    assert cli.sha256_in_background(path)() == hashlib.sha256(data).hexdigest()


def test_a_replay_leaves_garbage_collection_as_it_found_it(tmp_path):
    # a command run in-process changes nothing process-wide (gpsg_viz.runtime does, in a
    # process of its own)
    import gc

    assert gc.get_freeze_count() == 0
    assert run_cli("replay", SAMPLE, "--save", tmp_path / "out.rrd", "-q").exit_code == 0
    assert gc.get_freeze_count() == 0
    assert run_cli("replay", tmp_path / "missing.log").exit_code == 1
    assert gc.get_freeze_count() == 0


def test_a_command_after_compare_json_in_the_same_process_still_prints(tmp_path):
    # `compare --json` keeps stderr quiet for itself only: nothing carries over to the next run
    compared = run_cli("compare", SAMPLE, "--json", "--outage", "74")
    assert compared.exit_code == 0 and compared.stderr == ""
    simulated = run_cli("simulate", tmp_path / "drive.log")
    assert simulated.exit_code == 0
    assert simulated.stderr.startswith(f"wrote {tmp_path / 'drive.log'} (125 s")
    replayed = run_cli("replay", SAMPLE)
    assert replayed.exit_code == 0 and "epochs; forward " in replayed.stderr


def test_notes_of_a_failed_run_do_not_reach_the_next(tmp_path):
    lines = SAMPLE.read_bytes().splitlines(keepends=True)
    lines[20] = lines[20].replace(b"*", b"0*", 1)  # a skipped line: a note
    log = tmp_path / "corrupt.log"
    log.write_bytes(b"".join(lines))
    refused = run_cli("replay", log, "--start", "999")
    assert refused.exit_code == 1 and "skipped" not in refused.stderr
    done = run_cli("simulate", tmp_path / "drive.log")
    assert done.stderr.strip().splitlines() == [
        f"wrote {tmp_path / 'drive.log'} (125 s, accelerometer 1 Hz, seed 2009)"
    ]


def _flat(text: str) -> str:
    return " ".join(re.sub("[│╭╮╰╯─]", " ", text).split())  # rich boxes wrap lines


@pytest.mark.parametrize(
    "args, option",
    [
        (["info", SAMPLE, "--columns", "speed=Nope", "--provider", "GPS"], "--columns"),
        (["info", SAMPLE, "--provider", "XYZ"], "--provider"),
        (["replay", SAMPLE, "--speed-unit", "furlongs"], "--speed-unit"),
        (["replay", SAMPLE, "--accel-unit", "stone"], "--accel-unit"),
        (["compare", SAMPLE, "--columns", "speed"], "--columns"),
        (["info", DATA / "gnsslogger_sample.txt", "--speed-unit", "km/h"], "--speed-unit"),
        (["info", DATA / "iphone_trip2_excerpt.csv", "--provider", "GPS"], "--provider"),
        (["info", DATA / "iphone_trip2_excerpt.csv", "--columns", "wheel=W"], "--columns"),
    ],
)
def test_reader_options_that_cannot_be_used_are_usage_errors(args, option):
    # the same on every format: exit 2, "Invalid value for '--option': ..."
    result = run_cli(*args)
    assert result.exit_code == 2, result.output
    assert f"Invalid value for '{option}'" in _flat(result.stderr), result.stderr
    assert "Traceback" not in result.output


def test_a_misplaced_reader_option_is_a_usage_error_in_a_real_process():
    done = gpsg("replay", SAMPLE, "--provider", "FLP")
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert "Invalid value for '--provider'" in _flat(done.stderr)
    assert "native" in done.stderr


@pytest.mark.parametrize("command", ["replay", "compare", "info"])
def test_help_lists_every_option_with_its_help(command):
    from gpsg_viz.cli import app

    click_command = typer.main.get_command(app).commands[command]
    text = _flat(run_cli(command, "--help").stdout)
    options = [p for p in click_command.params if p.param_type_name == "option" and not p.hidden]
    assert {"--method", "--format", "--columns"} & {o.opts[0] for o in options}
    for option in options:
        assert option.opts[0] in text, option.opts[0]
        shown = " ".join(option.help.replace("\\[", "[").split())  # rich's markup escape
        assert shown in text, option.help


def test_outputs_that_collide_are_refused_before_any_work(tmp_path):
    target = tmp_path / "same"
    done = run_cli("replay", SAMPLE, "--save", target, "--metrics-json", target)
    assert done.exit_code == 2 and "Invalid value for --metrics-json" in done.output
    assert not target.exists()
    done = run_cli("replay", SAMPLE, "--save", "-")
    assert done.exit_code == 2 and "--save: '-' is not a file" in done.output


def test_json_is_a_synonym_of_metrics_json(tmp_path):
    out = tmp_path / "m.json"
    done = run_cli("replay", SAMPLE, "--json", out, "-q")
    assert done.exit_code == 0, done.output
    assert json.loads(out.read_text())["epochs"] == 126


def test_simulate_refuses_a_recording_name(tmp_path):
    done = run_cli("simulate", tmp_path / "sim.rrd")
    assert done.exit_code == 2 and "Invalid value for OUT" in done.output
    assert not (tmp_path / "sim.rrd").exists()


# ---- compare without outage options: the default sweep ---------------------------------------


def test_compare_without_outage_options_sweeps_30_s_outages_every_10_s():
    result = run_cli("compare", SAMPLE)
    assert result.exit_code == 0, result.output
    assert (
        "no --outage or --outage-every given: sweeping 30 s outages every 10 s "
        "(--outage-every 10 --outage-length 30)"
    ) in result.stderr.splitlines()
    assert "outage sweep: 8 windows" in result.stdout
    ranked = result.stdout.strip().splitlines()[-1]
    assert "best by the mean error at the outages' end (8 outages)" in ranked
    explicit = run_cli("compare", SAMPLE, "--outage-every", "10", "--outage-length", "30")
    assert explicit.stdout == result.stdout and "sweeping" not in explicit.stderr
    document = json.loads(run_cli("compare", SAMPLE, "--json").stdout)[0]
    assert document["sweep"].pop("default") == {"every_s": 10.0, "length_s": 30.0}
    swept = json.loads(
        run_cli("compare", SAMPLE, "--outage-every", "10", "--outage-length", "30", "--json").stdout
    )[0]
    assert document == swept  # the same scores as asked for outright, the key aside


def test_a_default_sweep_that_fits_no_log_is_refused_before_any_work(tmp_path):
    short = tmp_path / "short.log"
    lines = SAMPLE.read_text().splitlines(keepends=True)
    fixes = [i for i, line in enumerate(lines) if line.startswith("$GPRMC")]
    short.write_text("".join(lines[: fixes[40]]))  # 40 s: no 30 s window after --start 7 + 10
    result = run_cli("compare", SAMPLE, short)
    assert result.exit_code == 1
    assert result.stdout == ""  # the first log was not replayed either
    assert result.stderr.strip().splitlines() == [
        f"gpsg-viz: error: {short}: no 30 s outage fits in the log after --start (39 s long)"
    ]
