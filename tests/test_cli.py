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

from gpsg_viz.logs import FORMATS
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


@pytest.mark.parametrize("flag", ["-q", "--quiet"])
def test_simulate_quiet_prints_nothing_but_errors(tmp_path, flag):
    # as replay's and fleet's: no `wrote` line, the same log; an error is still its one line
    out = tmp_path / "drive.log"
    done = run_cli("simulate", out, flag)
    assert done.exit_code == 0 and done.stderr == "" and done.stdout == ""
    assert out.read_bytes() == SAMPLE.read_bytes()
    device = run_cli("simulate", tmp_path / "dash.csv", "--device", "dash", flag)
    assert device.exit_code == 0 and device.stderr == "" and (tmp_path / "dash.csv").exists()
    refused = run_cli("simulate", tmp_path / "missing" / "drive.log", flag)
    assert refused.exit_code == 1
    assert refused.stderr.startswith("gpsg-viz: error: ") and "does not exist" in refused.stderr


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


def test_json_alone_prints_the_metrics_and_json_path_still_writes_them(tmp_path):
    # --json is the document on standard output, as in compare and info; the file is
    # --metrics-json's. The old `--json PATH` still writes PATH, with one line saying so.
    out = tmp_path / "m.json"
    printed = run_cli("replay", SAMPLE, "--outage", "74", "--json", "--metrics-json", out)
    assert printed.exit_code == 0, printed.output
    assert json.loads(printed.stdout) == json.loads(out.read_text())  # the document alone
    assert json.loads(printed.stdout)["epochs"] == 126
    out.unlink()
    old = run_cli("replay", SAMPLE, "--json", out)
    assert old.exit_code == 0, old.output
    assert json.loads(out.read_text())["epochs"] == 126
    assert old.stderr.splitlines()[0] == (
        "gpsg-viz: warning: --json PATH is deprecated: write --metrics-json PATH "
        "(--json alone prints the metrics)"
    )
    assert old.stdout.split()[0] == "method"  # the tables, as without --json


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["LOG", "--json"], ["LOG", "--json"]),
        (["--json", "LOG"], ["--json", "LOG"]),  # a log after it: the flag
        (["LOG", "--json", "m.json"], ["LOG", "--metrics-json", "m.json"]),
        (["--json", "m.json", "LOG"], ["--metrics-json", "m.json", "LOG"]),
        (["LOG", "--json", "metrics.txt"], ["LOG", "--metrics-json", "metrics.txt"]),  # 2nd arg
        (["LOG", "--json=m"], ["LOG", "--metrics-json=m"]),
        (["--save", "a.json", "--json", "LOG"], ["--save", "a.json", "--json", "LOG"]),
        (["LOG", "--json", "--", "x.json"], ["LOG", "--json", "--", "x.json"]),
    ],
)
def test_the_old_json_path_is_told_from_the_flag(args, expected):
    from gpsg_viz.cli import app

    command = typer.main.get_command(app).commands["replay"]
    ctx = command.make_context("replay", [str(SAMPLE)])
    named = [str(SAMPLE) if a == "LOG" else a for a in args]
    rewritten, deprecated = command.old_json_path(ctx, named)
    assert rewritten == [str(SAMPLE) if a == "LOG" else a for a in expected]
    assert deprecated == (rewritten != named)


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


# ---- the conventions every command keeps ------------------------------------------------------

COMMANDS = ("replay", "compare", "info", "simulate", "fleet", "report")
CSV_LOG = DATA / "iphone_trip2_excerpt.csv"


@pytest.mark.parametrize(
    ("args", "option"),
    [
        (["replay", SAMPLE, "--no-such"], "--no-such"),
        (["replay", SAMPLE, "--format", "nmea"], "'--format'"),
        (["replay", SAMPLE, "--outage-every", "0", "--outage-length", "30"], "'--outage-every'"),
        (["replay"], "'LOG'"),
        (["compare", SAMPLE, "--outage-every", "0"], "'--outage-every'"),
        (["compare", SAMPLE, "--method", "xx"], "--method"),
        (["info", CSV_LOG, "--columns", "speed=nosuch"], "'--columns'"),
        (["info", SAMPLE, "--format", "nmea"], "'--format'"),
        (["simulate", "out.log", "--seed", "x"], "'--seed'"),
        (["fleet", SAMPLE], "'--out'"),
        (["fleet", SAMPLE, "--out", "o", "--outage-every", "0"], "'--outage-every'"),
        (["report", "o", "--stills-limit", "0"], "'--stills-limit'"),
        (["nosuch"], "'nosuch'"),
    ],
)
def test_a_usage_error_is_three_lines_naming_the_option_and_help_exit_2(args, option):
    result = run_cli(*args)
    assert result.exit_code == 2, result.output
    lines = result.stderr.strip().splitlines()
    command = " ".join(["gpsg-viz", *args[:1]]) if args[0] in COMMANDS else "gpsg-viz"
    assert len(lines) == 3, result.stderr
    assert lines[0].startswith(f"Usage: {command} [OPTIONS] ")
    assert lines[1] == f"Try '{command} --help' for help."
    assert lines[2].startswith("Error: ") and option in lines[2], lines[2]
    assert result.stdout == ""


@pytest.mark.parametrize("command", ["", *COMMANDS])
def test_h_is_help_on_every_command(command):
    args = [command] if command else []
    short, long = run_cli(*args, "-h"), run_cli(*args, "--help")
    assert short.exit_code == long.exit_code == 0
    assert short.stdout == long.stdout and "-h, --help" in short.stdout


def _help_80(command: str) -> str:
    from typer.testing import CliRunner

    from gpsg_viz.cli import app

    result = CliRunner().invoke(app, [command, "--help"], env={"COLUMNS": "80"})
    assert result.exit_code == 0, result.output
    return result.stdout


@pytest.mark.parametrize("command", COMMANDS)
def test_help_reads_at_80_columns_with_usage_arguments_without_braces(command):
    text = _help_80(command)
    lines = text.splitlines()
    usage = lines[0]
    assert usage.startswith(f"Usage: gpsg-viz {command} [OPTIONS] ") and "{" not in usage
    assert all(len(line) <= 80 for line in lines), [line for line in lines if len(line) > 80]
    assert "╭" not in text and "│" not in text  # no boxes
    for number, line in enumerate(lines):
        if line.endswith(" \\"):  # a broken example goes on, indented, on the next line
            indent = len(line) - len(line.lstrip())
            following = lines[number + 1]
            assert len(following) - len(following.lstrip()) > indent, (line, following)
    assert not re.search(r"--[a-z]+-\n", text)  # no option broken at its hyphen


def _option_entries(text: str) -> dict[str, str]:
    """The Options section of a help text: each option's name -> its entry, flattened."""
    section = text[text.index("\nOptions:\n") :]
    entries: dict[str, str] = {}
    current = ""
    for line in section.splitlines()[2:]:
        head = re.match(r"  (-[-\w]+(?:, --[-\w]+)?)", line)
        if head:
            current = head.group(1).split(", ")[-1]
            entries[current] = line
        elif current:
            entries[current] += " " + line.strip()
    return entries


@pytest.mark.parametrize("command", ["replay", "compare", "info", "fleet", "report"])
def test_every_option_shows_its_default_in_help(command):
    # a flag is off unless given; every option that takes a value says what it is without it
    # (simulate's --truth and --device do not yet: simulate.py is not of this change)
    from gpsg_viz.cli import app

    params = typer.main.get_command(app).commands[command].params
    entries = _option_entries(_help_80(command))
    valued = [
        p.opts[-1] for p in params
        if p.param_type_name == "option" and not p.hidden and not p.is_flag and not p.required
    ]  # fmt: skip
    assert {"--method", "--workers"} & set(valued) or command in ("info", "report")
    missing = [name for name in valued if "[default: " not in entries[name]]
    assert missing == [], missing
    if "--method" in entries:
        methods = "vd:1 vd:5 vd:9 ad" + (" kf hold" if command != "replay" else "")
        assert f"[default: {methods}]" in entries["--method"]
    if "--workers" in entries:
        assert "[default: one a core" in entries["--workers"]


@pytest.mark.parametrize("command", ["replay", "compare", "fleet"])
def test_outage_every_zero_is_refused_as_its_help_says(command):
    entry = _option_entries(_help_80(command))["--outage-every"]
    assert "x>0.0" in entry and "x>=0" not in entry
    args = [SAMPLE, "--outage-every", "0", "--outage-length", "30"]
    result = run_cli(command, *args, *(["--out", "o"] if command == "fleet" else []))
    assert result.exit_code == 2 and "0.0 is not in the range x>0.0" in result.stderr


def test_shell_completion_completes_commands_options_and_values(monkeypatch):
    from typer.testing import CliRunner

    from gpsg_viz.cli import app

    def complete(words: str) -> list[str]:
        env = {
            "_GPSG_VIZ_COMPLETE": "complete_bash",
            "COMP_WORDS": words,
            "COMP_CWORD": str(len(words.split(" ")) - 1),
        }
        result = CliRunner().invoke(app, [], env=env)
        assert result.exit_code == 0, result.output
        return result.stdout.split()

    assert complete("gpsg-viz rep") == ["replay", "report"]
    assert "--metrics-json" in complete("gpsg-viz replay x --me")
    assert complete("gpsg-viz replay x --format ") == list(FORMATS)
    assert complete("gpsg-viz compare x --method vd") == ["vd:1", "vd:5", "vd:9"]
    # the script for the shell named, not detected (read as the command is built)
    monkeypatch.setenv("_TYPER_COMPLETE_TEST_DISABLE_SHELL_DETECTION", "1")
    script = CliRunner().invoke(app, ["--show-completion", "bash"])
    assert script.exit_code == 0 and "_GPSG_VIZ_COMPLETE=complete_bash" in script.stdout


# ---- warnings for options that contradict the input --------------------------------------------


def test_a_unit_against_the_headers_is_a_warning_and_the_same_unit_none():
    said = run_cli("info", CSV_LOG, "--speed-unit", "kmh", "--accel-unit", "m/s^2")
    assert said.exit_code == 0, said.output
    warnings = [line for line in said.stderr.splitlines() if ": warning: " in line]
    assert warnings == [
        f"{CSV_LOG}: warning: --speed-unit km/h, but the header 'Speed(m/s)' says m/s: "
        "speeds are read as km/h",
        f"{CSV_LOG}: warning: --accel-unit m/s^2, but the header 'accelX(g)' says g: "
        "accelerations are read as m/s^2",
    ]
    agreeing = run_cli("info", CSV_LOG, "--speed-unit", "m/s", "--accel-unit", "g")
    assert agreeing.exit_code == 0 and "warning: --" not in agreeing.stderr


def test_an_outputs_extension_and_a_bias_of_a_g_are_warnings(tmp_path):
    save, metrics = tmp_path / "out.txt", tmp_path / "m.txt"
    args = ("--outage", "74", "--bias", "64", "--save", save, "--metrics-json", metrics)
    done = run_cli("replay", SAMPLE, *args)
    assert done.exit_code == 0, done.output
    warnings = [line for line in done.stderr.splitlines() if "warning: " in line]
    assert warnings == [
        f"gpsg-viz: warning: --save {save} is written as a Rerun recording (.rrd), whatever "
        "its name says",
        f"gpsg-viz: warning: --metrics-json {metrics} is written as JSON (.json), whatever its "
        "name says",
        f"{SAMPLE}: warning: --bias 64 is 1 g at this log's 64 counts per g; a static bias is a "
        "small part of a g",
    ]
    assert save.read_bytes()[:4] == b"RRF2" and json.loads(metrics.read_text())["epochs"] == 126


def test_a_run_without_contradictions_warns_of_none(sample_replay):
    assert "warning: --" not in sample_replay["output"].stderr
