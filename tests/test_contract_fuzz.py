"""The bad-input contract, property-tested: mutated logs through `gpsg-viz replay --save OUT`.

Every run of a well-formed command on any bytes must:
- exit 0 (replayed) or 1 (refused), never 2 and never anything else;
- print no Python traceback and no "internal error" (the net for bugs of ours);
- on exit 1 print exactly one line on stderr, naming the log (or OUT);
- on exit 1 leave an earlier OUT byte for byte as it was, and no `.OUT.*.tmp` beside it;
- on exit 0 replace OUT with a readable .rrd, and leave no temporary file;
- never modify the input.

The inputs are the shipped recordings/thesis_drive.log, a short 125 Hz simulated
native log, the iPhone CSV excerpt (its barometer: the relative altitude; its gyroscope
and attitude columns), the same excerpt with the barometer as a pressure in hPa only
(`csv_pressure`), a short phone CSV in SensorLog's columns from the simulator's `stopgo`
device class (`phone`, with its gyroscope) and the GnssLogger sample (with its Pressure
rows, and Gyro and UncalGyro rows beside every 4th sample), each mutated by one
to three faults: a cut at a random byte, byte flips, inserted garbage (random
bytes, NUL bytes, non-UTF-8 bytes, a line of about 1 MB), swapped, duplicated or
deleted lines, CRLF or mixed line ends, a number of a line made extreme (1e308,
nan, -1, an int64 overflow, ...; NMEA checksums made right half the time), a fix's
date made empty, years or days off, or jumping from one fix on (`date`),
accelerometer values beyond 100 g (`huge_counts`), the log cut after whole lines
or inside one (`cut_lines`: a barometer log cut short), a time field made extreme
(`clock`: elapsedRealtimeNanos -1e308, a tick of int64's bounds, a year 9999; these
four are tests/faults.py's, shared with the soak), or the whole file emptied
(faults after it then build a file from nothing). Half the replays start from the
first fix (`--start 0`), so that a log cut short is replayed rather than refused.

The readers alone take the same mutated logs of every source: each Log they accept
must keep its promises (`faults.broken_invariant`, and `broken_sensors` for a gyroscope
and an attitude).

A Sensor Logger export (the `stopgo` drive with a barometer) goes through both too, fewer
times (SENSORLOGGER_EXAMPLES): one of its files mutated as above, or missing, or the .zip
of it mutated, replayed as the folder or the .zip.

The same mutated logs, a few at a time in one folder, go through `gpsg-viz fleet FOLDER
--out OUT` (in-process, `--workers 0`, the worst outage recorded): exit 0 with every
log found in the table, a mutated log that cannot be scored a row with status
`error` and one line naming it, or exit 1 with one line when no log could be
scored; never a traceback, never an "internal error" row, no temporary file left,
the inputs untouched (FLEET_EXAMPLES folders).

Sized for the default suite (about FUZZ_DEFAULT_EXAMPLES runs per source); set
GPSG_FUZZ_EXAMPLES=N for N examples per source. GPSG_FUZZ_STATS=PATH writes the
counts of generated faults and outcomes as JSON (hypothesis's own counts are in
`pytest --hypothesis-show-statistics`).
"""

from __future__ import annotations

import json
import os
import random
import re
import shutil
import subprocess
import sys
import tempfile
import warnings
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, SAMPLE, contract_settings, rerun_cli, run_cli
from faults import (
    EXTREMES,
    KINDS,
    NON_UTF8,
    NUMBER,
    SET_BYTES,
    TIME_FAULTS,
    Chooser,
    broken_invariant,
    chooser_of_rng,
    with_checksum,
)
from hypothesis import event, given
from hypothesis import strategies as st
from rerun.chunk import RrdReader
from test_gnsslogger import with_gyro_rows

DATA = ROOT / "tests" / "data"
EXPORT_ZIP = "export.zip"  # export_source's key of the export's .zip
EARLIER_OUT = b"an earlier recording, not to be touched\n"
FUZZ_DEFAULT_EXAMPLES = 30  # the suite's budget on a 2-core machine (GPSG_FUZZ_EXAMPLES for more)
FUZZ_EXAMPLES = int(os.environ.get("GPSG_FUZZ_EXAMPLES") or FUZZ_DEFAULT_EXAMPLES)
SOURCES = ("thesis", "sim125", "csv", "gnsslogger", "csv_pressure", "phone")
FLEET_EXAMPLES = max(4, FUZZ_EXAMPLES // 6)  # each a folder of up to three logs
SENSORLOGGER_EXAMPLES = max(4, FUZZ_EXAMPLES // 8)  # each an export of six files


GENERATED: Counter[str] = Counter()  # "source kind" -> examples that applied the fault
OUTCOMES: Counter[str] = Counter()  # "source exit N" -> runs


def csv_pressure_only() -> bytes:
    """The CSV excerpt with its relative altitude dropped and its pressure in hPa."""
    lines = (DATA / "iphone_trip2_excerpt.csv").read_text().splitlines()
    header = lines[0].split(",")
    rel, pressure = header.index("RelativeAltitude(meters)"), header.index("Pressure(kilopascals)")
    out = []
    for number, line in enumerate(lines):
        fields = line.split(",")
        fields[pressure] = "Pressure(hPa)" if number == 0 else f"{float(fields[pressure]) * 10:.3f}"
        del fields[rel]
        out.append(",".join(fields))
    return ("\n".join(out) + "\n").encode()


@pytest.fixture(scope="session")
def fuzz_sources(tmp_path_factory) -> dict[str, bytes]:
    """The valid logs the mutations start from; the 125 Hz native log is simulated once."""
    from gpsg_viz.simulate import DriveParams, simulate_drive
    from gpsg_viz.simulate.devices import device_class
    from gpsg_viz.simulate.native_writer import write_native_log

    params = DriveParams(seed=11, duration_s=40.0, accel_hz=125)
    sim = tmp_path_factory.mktemp("fuzz_sources") / "sim125.log"
    write_native_log(sim, simulate_drive(params), params)
    phone = sim.with_name("phone.csv")
    device_class("stopgo", seed=11, duration_s=20.0).write(phone)
    gnss = with_gyro_rows((DATA / "gnsslogger_sample.txt").read_bytes(), every=4)
    return {
        "thesis": SAMPLE.read_bytes(),
        "sim125": sim.read_bytes(),
        "csv": (DATA / "iphone_trip2_excerpt.csv").read_bytes(),
        "gnsslogger": gnss,
        "csv_pressure": csv_pressure_only(),
        "phone": phone.read_bytes(),
    }


@pytest.fixture(scope="session")
def export_source(tmp_path_factory) -> dict[str, bytes]:
    """A Sensor Logger export's files (the stopgo drive, with a barometer), and its .zip
    under EXPORT_ZIP."""
    from gpsg_viz.simulate import simulate_drive
    from gpsg_viz.simulate.devices import device_class
    from gpsg_viz.simulate.sensorlogger_writer import write_sensorlogger

    params = device_class("stopgo", seed=11, duration_s=20.0).params()
    drive = simulate_drive(params)
    folder = tmp_path_factory.mktemp("fuzz_export") / "export"
    write_sensorlogger(folder, drive, params, barometer=True)
    write_sensorlogger(folder.with_suffix(".zip"), drive, params, barometer=True)
    files = {p.name: p.read_bytes() for p in sorted(folder.iterdir())}
    return {**files, EXPORT_ZIP: folder.with_suffix(".zip").read_bytes()}


@pytest.fixture(scope="module", autouse=True)
def _fuzz_stats():
    yield
    target = os.environ.get("GPSG_FUZZ_STATS")
    if target and (GENERATED or OUTCOMES):
        document = {"faults": dict(sorted(GENERATED.items())), "outcomes": dict(OUTCOMES)}
        Path(target).write_text(json.dumps(document, indent=2) + "\n")


# ---- the mutations ---------------------------------------------------------------------------


def _line_start(data: bytes, at: int) -> int:
    """The start of the line at or after byte `at`."""
    if at == 0:
        return 0
    cut = data.find(b"\n", at - 1)
    return len(data) if cut < 0 else cut + 1


def _insert(draw, data: bytes, blob: bytes) -> bytes:
    at = draw(st.integers(0, len(data)))
    if draw(st.booleans()):  # as a line of its own, else mid-line
        at = _line_start(data, at)
        blob += b"\n"
    return data[:at] + blob + data[at:]


class _Drawn(Chooser):
    """The shared faults' choices (faults.TIME_FAULTS) drawn by hypothesis."""

    def __init__(self, draw) -> None:
        self.draw = draw

    def integer(self, low: int, high: int) -> int:
        return self.draw(st.integers(low, high))

    def pick(self, options):
        return self.draw(st.sampled_from(options))


def _apply(draw, kind: str, data: bytes) -> bytes:
    if kind == "empty":
        return b""
    if kind in TIME_FAULTS:
        return TIME_FAULTS[kind](data, _Drawn(draw))
    if kind == "cut":
        return data[: draw(st.integers(0, len(data)))]
    if kind == "flip":
        out = bytearray(data)
        for _ in range(draw(st.integers(1, 12))):
            if not out:
                break
            at = draw(st.integers(0, len(out) - 1))
            if draw(st.booleans()):
                out[at] ^= draw(st.integers(1, 255))
            else:
                out[at] = draw(st.sampled_from(SET_BYTES))
        return bytes(out)
    if kind == "garbage":
        return _insert(draw, data, draw(st.binary(min_size=1, max_size=80)))
    if kind == "nul":
        n = draw(st.integers(1, 64))
        blob = draw(st.sampled_from([b"\x00" * n, b"$PGACC,1,2\x00,3*00", b"Fix,gps\x00,1,2"]))
        return _insert(draw, data, blob)
    if kind == "non_utf8":
        return _insert(draw, data, draw(st.sampled_from(NON_UTF8)))
    if kind == "huge_line":
        size = draw(st.sampled_from([1 << 20, (1 << 20) + 1, 1_000_000, 999_983]))
        fill = draw(st.sampled_from([b"A", b",", b"0", b"\xff", b"\x00", b"7,"]))
        head = draw(st.sampled_from([b"", b"$PGACC,", b"$GPRMC,", b"Fix,gps,", b"# "]))
        blob = (head + fill * size)[:size]
        at = _line_start(data, draw(st.integers(0, len(data))))
        end = draw(st.sampled_from([b"\n", b"\r\n", b""]))  # b"": the next line joins it
        return data[:at] + blob + end + data[at:]
    if kind == "crlf":
        how = draw(st.sampled_from(["all", "some", "cr"]))
        if how == "all":
            return data.replace(b"\n", b"\r\n")
        if how == "cr":  # old Mac line ends: the whole file is one line
            return data.replace(b"\n", b"\r")
        lines = data.split(b"\n")
        picked = set(draw(st.lists(st.integers(0, max(0, len(lines) - 1)), max_size=20)))
        return b"\n".join(line + b"\r" if i in picked else line for i, line in enumerate(lines))
    lines = data.splitlines(keepends=True)
    if kind == "number":  # one number of one line becomes an extreme value
        if not lines:
            return data
        i = draw(st.integers(0, len(lines) - 1))
        numbers = list(NUMBER.finditer(lines[i]))
        if not numbers:
            return data
        m = numbers[draw(st.integers(0, len(numbers) - 1))]
        line = lines[i][: m.start()] + draw(st.sampled_from(EXTREMES)) + lines[i][m.end() :]
        lines[i] = with_checksum(line) if draw(st.booleans()) else line
        return b"".join(lines)
    if len(lines) < 2:
        return data
    i = draw(st.integers(0, len(lines) - 1))
    j = draw(st.integers(0, len(lines) - 1))
    if kind == "swap":
        lines[i], lines[j] = lines[j], lines[i]
    elif kind == "duplicate":
        lines.insert(j, lines[i] * draw(st.integers(1, 3)))
    elif kind == "delete":
        del lines[i : i + draw(st.integers(1, 40))]
    else:
        raise AssertionError(kind)
    return b"".join(lines)


@st.composite
def mutated(draw, data: bytes) -> tuple[tuple[str, ...], bytes]:
    """(the faults applied, in order; the mutated bytes) of one valid log."""
    kinds = draw(st.lists(st.sampled_from(KINDS), min_size=1, max_size=3))
    for kind in kinds:
        data = _apply(draw, kind, data)
    return tuple(kinds), data


# ---- the contract ----------------------------------------------------------------------------


def check_contract(
    code: int,
    stdout: str,
    stderr: str,
    log: Path,
    out: Path,
    log_bytes: bytes,
    warned: tuple[str, ...] = (),
) -> None:
    """Assert the contract of one `replay LOG --save OUT` run (OUT held EARLIER_OUT before).

    `warned`: Python warnings the run raised in-process; a real process prints them on
    stderr, so a refusal must have none.
    """
    assert code in (0, 1), f"exit {code} (only 0 or 1 for a well-formed command)\n{stderr}"
    for text in (stdout, stderr):
        assert "Traceback" not in text, text
    assert "internal error" not in stderr, f"a bug reached the internal-error net: {stderr}"
    assert contents(log) == log_bytes, "the input was modified"
    left = sorted(p.name for p in out.parent.iterdir())
    assert left == sorted([log.name, out.name]), f"stray files beside OUT: {left}"
    if code == 1:
        lines = stderr.strip().splitlines()
        assert len(lines) == 1, f"a refusal must be one line, got {len(lines)}:\n{stderr}"
        assert not warned, f"a refusal printed warnings too (in a real process): {warned}"
        assert lines[0].startswith("gpsg-viz: error: "), lines[0]
        assert str(log) in lines[0] or str(out) in lines[0], f"names no file: {lines[0]}"
        assert out.read_bytes() == EARLIER_OUT, "a failed run changed the earlier OUT"
    else:
        assert out.read_bytes() != EARLIER_OUT, "exit 0 but OUT was not replaced"
        assert RrdReader(str(out)).recordings(), "exit 0 but OUT holds no recording"


def contents(log: Path) -> bytes | dict[str, bytes]:
    """A log's bytes; an export folder's, file by file."""
    if log.is_dir():
        return {p.name: p.read_bytes() for p in sorted(log.iterdir())}
    return log.read_bytes()


def broken_sensors(log) -> str | None:
    """What is wrong with an accepted Log's gyroscope or attitude, or None: times finite
    and strictly increasing, within timeline.MAX_OUTSIDE_S of the fixes, rates finite
    within MAX_GYRO_RAD_S, quaternions of unit norm, an accel_sign of +-1 or None."""
    from gpsg_viz.logs.assemble import MAX_OUTSIDE_S
    from gpsg_viz.logs.model import MAX_GYRO_RAD_S

    span = (-MAX_OUTSIDE_S, log.duration_s + MAX_OUTSIDE_S)
    for name, sensor, values in (
        ("gyroscope", log.gyro, None if log.gyro is None else log.gyro.rate_rad_s),
        ("attitude", log.attitude, None if log.attitude is None else log.attitude.quaternion),
    ):
        if sensor is None:
            continue
        t = sensor.time_s
        if not len(sensor) or values.shape[0] != t.size:
            return f"{name} empty, or its times and values of different lengths"
        if not (np.isfinite(t).all() and np.isfinite(values).all()):
            return f"{name} times or values not finite"
        if np.any(np.diff(t) <= 0):
            return f"{name} times not strictly increasing"
        if t[0] < span[0] or t[-1] > span[1]:
            return f"{name} reading far outside the fixes ({t[0]:g} to {t[-1]:g} s)"
        if name == "gyroscope" and np.abs(values).max() > MAX_GYRO_RAD_S:
            return f"gyroscope rate beyond {MAX_GYRO_RAD_S:g} rad/s"
        if name == "attitude" and np.abs(np.linalg.norm(values, axis=1) - 1).max() > 1e-9:
            return "attitude quaternion not of unit norm"
    if log.gyro is not None and log.gyro.accel_sign not in (None, 1.0, -1.0):
        return f"accel_sign {log.gyro.accel_sign!r}"
    return None


def _prepare(folder: Path, name: str, content: bytes) -> tuple[Path, Path]:
    log, out = folder / name, folder / "out.rrd"
    log.write_bytes(content)
    out.write_bytes(EARLIER_OUT)
    return log, out


_SUFFIX = {
    "thesis": ".log",
    "sim125": ".log",
    "csv": ".csv",
    "gnsslogger": ".txt",
    "csv_pressure": ".csv",
    "phone": ".csv",
}


@pytest.mark.parametrize("source", SOURCES)
@contract_settings(FUZZ_EXAMPLES)
@given(data=st.data())
def test_mutated_logs_hold_the_contract(source, fuzz_sources, tmp_path_factory, data):
    kinds, content = data.draw(mutated(fuzz_sources[source]), label="faults, bytes")
    # from the first fix, half the time: a log cut short is then replayed, not refused for
    # its --start (a barometer's delay fit on 7 fixes once broke the replay)
    start = data.draw(st.sampled_from([(), ("--start", "0")]), label="start")
    for kind in dict.fromkeys(kinds):
        GENERATED[f"{source} {kind}"] += 1
        event(f"fault: {kind}")
    folder = Path(tempfile.mkdtemp(dir=tmp_path_factory.getbasetemp()))
    try:
        log, out = _prepare(folder, f"{source}{_SUFFIX[source]}", content)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            result = run_cli("replay", log, "--save", out, *start)
        warned = tuple(sorted({f"{w.category.__name__}: {w.message}" for w in caught}))
        OUTCOMES[f"{source} exit {result.exit_code}"] += 1
        event(f"exit {result.exit_code}")
        for warning in warned:
            OUTCOMES[f"{source} {warning}"] += 1
            event(warning)
        check_contract(result.exit_code, result.stdout, result.stderr, log, out, content, warned)
    finally:
        shutil.rmtree(folder, ignore_errors=True)


@pytest.mark.parametrize("source", SOURCES)
@contract_settings(FUZZ_EXAMPLES)
@given(data=st.data())
def test_mutated_logs_read_into_sound_logs_or_our_errors(
    source, fuzz_sources, tmp_path_factory, data
):
    """The readers on mutated logs: a Log that keeps its promises (faults.broken_invariant:
    no fixes years apart, no sample beyond 100 g, a barometer of finite heights at
    increasing times at least MIN_BARO_INTERVAL_S apart, ...), or a GpsgError."""
    from gpsg_viz.errors import GpsgError
    from gpsg_viz.logs import read_log

    kinds, content = data.draw(mutated(fuzz_sources[source]), label="faults, bytes")
    folder = Path(tempfile.mkdtemp(dir=tmp_path_factory.getbasetemp()))
    try:
        path = folder / f"{source}{_SUFFIX[source]}"
        path.write_bytes(content)
        try:
            log = read_log(path)
        except GpsgError:
            return
        broken = broken_invariant(log) or broken_sensors(log)
        assert broken is None, f"{broken} (faults {kinds})"
    finally:
        shutil.rmtree(folder, ignore_errors=True)


@st.composite
def mutated_export(draw, files: dict[str, bytes]) -> tuple[tuple[str, ...], dict[str, bytes]]:
    """(the faults applied; the export's files, or {EXPORT_ZIP: bytes}) of a valid export:
    one file mutated by `mutated`, one file missing, or the .zip mutated."""
    how = draw(st.sampled_from(["file", "file", "file", "missing", "zip"]))
    if how == "zip":
        kinds, data = draw(mutated(files[EXPORT_ZIP]))
        return tuple(f"zip {k}" for k in kinds), {EXPORT_ZIP: data}
    export = {name: data for name, data in files.items() if name != EXPORT_ZIP}
    name = draw(st.sampled_from(sorted(export)))
    if how == "missing":
        return (f"no {name}",), {n: data for n, data in export.items() if n != name}
    kinds, data = draw(mutated(export[name]))
    return tuple(f"{name} {k}" for k in kinds), {**export, name: data}


def _write_export(folder: Path, files: dict[str, bytes]) -> Path:
    """The export as its .zip, or as a folder of its files, under `folder`."""
    if EXPORT_ZIP in files:
        (folder / EXPORT_ZIP).write_bytes(files[EXPORT_ZIP])
        return folder / EXPORT_ZIP
    export = folder / "export"
    export.mkdir()
    for name, data in files.items():
        (export / name).write_bytes(data)
    return export


@contract_settings(SENSORLOGGER_EXAMPLES)
@given(data=st.data())
def test_mutated_sensorlogger_exports_hold_the_contract(export_source, tmp_path_factory, data):
    kinds, files = data.draw(mutated_export(export_source), label="faults, files")
    start = data.draw(st.sampled_from([(), ("--start", "0")]), label="start")
    for kind in kinds:
        GENERATED[f"sensorlogger {kind}"] += 1
        event(f"fault: {kind.split(' ', 1)[-1]}")
    folder = Path(tempfile.mkdtemp(dir=tmp_path_factory.getbasetemp()))
    try:
        log = _write_export(folder, files)
        out = folder / "out.rrd"
        out.write_bytes(EARLIER_OUT)
        before = contents(log)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            result = run_cli("replay", log, "--save", out, *start)
        warned = tuple(sorted({f"{w.category.__name__}: {w.message}" for w in caught}))
        OUTCOMES[f"sensorlogger exit {result.exit_code}"] += 1
        event(f"exit {result.exit_code}")
        check_contract(result.exit_code, result.stdout, result.stderr, log, out, before, warned)
    finally:
        shutil.rmtree(folder, ignore_errors=True)


@contract_settings(SENSORLOGGER_EXAMPLES)
@given(data=st.data())
def test_mutated_sensorlogger_exports_read_into_sound_logs_or_our_errors(
    export_source, tmp_path_factory, data
):
    from gpsg_viz.errors import GpsgError
    from gpsg_viz.logs import read_log

    kinds, files = data.draw(mutated_export(export_source), label="faults, files")
    folder = Path(tempfile.mkdtemp(dir=tmp_path_factory.getbasetemp()))
    try:
        log_path = _write_export(folder, files)
        try:
            log = read_log(log_path)
        except GpsgError:
            return
        broken = broken_invariant(log) or broken_sensors(log)
        assert broken is None, f"{broken} (faults {kinds})"
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def test_the_export_source_and_the_gnss_source_carry_their_gyroscopes(
    export_source, fuzz_sources, tmp_path
):
    """The unmutated sources have what the fuzz is meant to mutate."""
    from gpsg_viz.logs import read_log

    folder = tmp_path / "export"
    folder.mkdir()
    log = read_log(
        _write_export(folder, {k: v for k, v in export_source.items() if k != EXPORT_ZIP})
    )
    assert log.gyro is not None and log.attitude is not None and log.barometer is not None
    zipped = read_log(_write_export(tmp_path, {EXPORT_ZIP: export_source[EXPORT_ZIP]}))
    np.testing.assert_array_equal(zipped.gyro.rate_rad_s, log.gyro.rate_rad_s)
    for source, kind in (
        ("gnsslogger", "Gyro"),
        ("phone", "'gyroRotationX(rad/s)'"),
        ("csv", "'gyroX"),
    ):
        path = tmp_path / f"{source}{_SUFFIX[source]}"
        path.write_bytes(fuzz_sources[source])
        read = read_log(path)
        assert read.gyro is not None and read.gyro.source.startswith(kind), source
        assert broken_sensors(read) is None


def test_the_barometer_sources_have_the_barometer_they_stand_for(fuzz_sources, tmp_path):
    from gpsg_viz.logs import read_log

    for source, kind in (("csv", "relative altitude"), ("csv_pressure", "pressure")):
        path = tmp_path / f"{source}.csv"
        path.write_bytes(fuzz_sources[source])
        log = read_log(path)
        assert log.barometer.source == kind and len(log.barometer) == 13
        assert log.diagnostics == ()
    assert "(in hPa, header)" in log.metadata["barometer"]


REAL_PROCESSES = 8  # of the fault kinds, in real processes: each costs an interpreter's start


def _seeded_cases(fuzz_sources: dict[str, bytes]) -> list[tuple[str, str, bytes]]:
    """One mutated input per fault kind of a seeded sample of REAL_PROCESSES (the in-process
    tests take every kind), sources in turn: (source, kind, bytes)."""
    rng = random.Random(2009)
    cases = []
    kinds = sorted(rng.sample(KINDS, min(REAL_PROCESSES, len(KINDS))), key=KINDS.index)
    for number, kind in enumerate(kinds):
        source = SOURCES[number % len(SOURCES)]
        data = fuzz_sources[source]
        lines = data.splitlines(keepends=True)
        i, j = rng.randrange(len(lines)), rng.randrange(len(lines))
        at = rng.randrange(len(data))
        line_at = _line_start(data, at)
        if kind == "cut":
            data = data[:at]
        elif kind == "flip":
            data = bytes(b ^ 0x41 if rng.random() < 0.002 else b for b in data)
        elif kind == "garbage":
            data = data[:at] + rng.randbytes(40) + data[at:]
        elif kind == "nul":
            data = data[:line_at] + b"\x00" * 8 + b"\n" + data[line_at:]
        elif kind == "non_utf8":
            data = data[:at] + b"\xff\xfe\xc3\x28" + data[at:]
        elif kind == "huge_line":
            data = data[:line_at] + b"$PGACC," + b"7," * 500_000 + b"\n" + data[line_at:]
        elif kind == "swap":
            lines[i], lines[j] = lines[j], lines[i]
            data = b"".join(lines)
        elif kind == "duplicate":
            lines.insert(j, lines[i])
            data = b"".join(lines)
        elif kind == "delete":
            del lines[i : i + 5]
            data = b"".join(lines)
        elif kind == "crlf":
            data = data.replace(b"\n", b"\r\n")
        elif kind == "number":
            line = lines[i]
            numbers = list(NUMBER.finditer(line))
            if numbers:
                m = numbers[rng.randrange(len(numbers))]
                lines[i] = with_checksum(line[: m.start()] + b"1e308" + line[m.end() :])
            data = b"".join(lines)
        elif kind == "empty":
            data = b""
        elif kind in TIME_FAULTS:
            data = TIME_FAULTS[kind](data, chooser_of_rng(rng))
        cases.append((source, kind, data))
    return cases


def test_a_sample_in_real_processes_with_rrd_verify(fuzz_sources, tmp_path):
    """A seeded sample run as a shell runs it (python -m gpsg_viz); each .rrd passes rrd verify."""
    runs = []
    for number, (source, kind, content) in enumerate(_seeded_cases(fuzz_sources)):
        folder = tmp_path / f"{number:02d}_{kind}"
        folder.mkdir()
        log, out = _prepare(folder, f"{source}{_SUFFIX[source]}", content)
        command = [sys.executable, "-m", "gpsg_viz", "replay", str(log), "--save", str(out)]
        process = subprocess.Popen(
            command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=folder
        )
        runs.append((process, log, out, content))
    saved = []
    for process, log, out, content in runs:
        stdout, stderr = process.communicate(timeout=120)
        check_contract(process.returncode, stdout, stderr, log, out, content)
        if process.returncode == 0:
            saved.append(out)
    assert saved, "no mutated input of the sample replayed: the sample tests nothing"
    verify = subprocess.run(
        [*rerun_cli(), "rrd", "verify", *map(str, saved)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert verify.returncode == 0, verify.stderr


def check_fleet_contract(result, folder: Path, out: Path, inputs: dict[str, bytes]) -> None:
    """Assert the contract of one `fleet FOLDER --out OUT` run over mutated logs."""
    from gpsg_viz.fleet.sources import is_log

    assert result.exit_code in (0, 1), f"exit {result.exit_code}\n{result.stderr}"
    for text in (result.stdout, result.stderr):
        assert "Traceback" not in text, text
    assert "internal error" not in result.stderr, result.stderr
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == inputs, "an input was modified"
    if out.exists():
        left = [p for p in out.rglob("*") if p.name.endswith(".tmp")]
        assert not left, f"temporary files left: {left}"
    logs = {str(folder / name) for name, content in inputs.items() if is_log(content[:65536])}
    if result.exit_code == 1:
        line = result.stderr.strip().splitlines()[-1]
        assert line.startswith("gpsg-viz: error: "), line
        if logs:
            assert "no log could be scored" in line, line
        return
    import pyarrow.parquet as pq

    rows = pq.read_table(out / "fleet.parquet").to_pylist()
    assert {r["log"] for r in rows} == logs, "a log found in the folder is missing from the table"
    for row in rows:
        assert "internal error" not in row["message"], row["message"]
        if row["status"] == "error":
            assert row["message"].startswith(row["log"] + ": "), row["message"]
            assert "\n" not in row["message"]
        else:
            assert row["status"] == "ok" and row["method"], row


@contract_settings(FLEET_EXAMPLES)
@given(data=st.data())
def test_a_fleet_folder_of_mutated_logs_never_crashes_the_run(fuzz_sources, tmp_path_factory, data):
    picked = data.draw(st.lists(st.sampled_from(SOURCES), min_size=1, max_size=3), label="logs")
    folder = Path(tempfile.mkdtemp(dir=tmp_path_factory.getbasetemp()))
    try:
        logs, inputs = folder / "logs", {}
        logs.mkdir()
        for number, source in enumerate(picked):
            kinds, content = data.draw(mutated(fuzz_sources[source]), label=f"{source} faults")
            for kind in dict.fromkeys(kinds):
                event(f"fleet fault: {kind}")
            name = f"{number}_{source}{_SUFFIX[source]}"
            (logs / name).write_bytes(content)
            inputs[name] = content
        out = folder / "out"
        result = run_cli(
            "fleet", logs, "--out", out, "--workers", "0", "--outage", "9:12", "--worst", "1",
            "--method", "vd:9", "--method", "hold",
        )  # fmt: skip
        event(f"fleet exit {result.exit_code}")
        OUTCOMES[f"fleet exit {result.exit_code}"] += 1
        check_fleet_contract(result, logs, out, inputs)
    finally:
        shutil.rmtree(folder, ignore_errors=True)


# ---- refusals of the issue that tests/test_cli.py does not cover (or not with the contract) ----


def _refused(args: list, named: Path | None, out: Path, needle: str, code: int = 1) -> None:
    """`replay ARGS --save OUT` with an earlier OUT: the exit code; for exit 1 one line naming
    `named` (default OUT); the message; OUT and its folder untouched."""
    folder_before = sorted(p.name for p in out.parent.iterdir()) if out.parent.is_dir() else None
    earlier = out.read_bytes() if out.is_file() else None
    result = run_cli("replay", *args, "--save", out)
    assert result.exit_code == code, result.stderr
    assert "Traceback" not in result.stderr + result.stdout
    flat = " ".join(re.sub("[│╭╮╰╯─]", " ", result.stderr).split())  # rich boxes wrap lines
    assert needle in flat, result.stderr
    if code == 1:
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("gpsg-viz: error: "), result.stderr
        assert str(named if named is not None else out) in lines[0], lines[0]
    if earlier is not None:
        assert out.read_bytes() == earlier
    if folder_before is not None:
        assert sorted(p.name for p in out.parent.iterdir()) == folder_before


@pytest.fixture
def earlier_out(tmp_path) -> Path:
    out = tmp_path / "out.rrd"
    out.write_bytes(EARLIER_OUT)
    return out


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads a chmod 000 file anyway")
def test_unreadable_file_is_refused(tmp_path, earlier_out):
    log = tmp_path / "locked.log"
    log.write_bytes(SAMPLE.read_bytes())
    log.chmod(0)
    try:
        _refused([log], log, earlier_out, "cannot read: Permission denied")
    finally:
        log.chmod(0o644)


def test_socket_is_refused(tmp_path, earlier_out):
    """A Unix socket exists but is no file to read."""
    import socket

    log = tmp_path / "socket.log"
    with socket.socket(socket.AF_UNIX) as server:
        server.bind(str(log))
        _refused([log], log, earlier_out, "is not a regular file")


def test_device_is_refused(earlier_out):
    # /dev/zero never ends: read as a native log it would never finish
    _refused([Path("/dev/zero"), "--format", "native"], Path("/dev/zero"), earlier_out, "regular")


def test_directory_and_missing_path_are_one_line(tmp_path, earlier_out):
    folder = tmp_path / "a_folder.log"
    folder.mkdir()
    _refused([folder], folder, earlier_out, "is a directory")
    missing = tmp_path / "missing.log"
    _refused([missing], missing, earlier_out, "no such file")


CSV_NO_FIX = b"time,ax,ay,az,speed\n0,0,0,1,\n0.5,0,0,1,\n1,0,0,1,\n"
CSV_NO_SAMPLE = b"time,ax,ay,az,speed\n0,,,,1\n1,,,,2\n2,,,,3\n"


def _gnss_without(*row_types: bytes) -> bytes:
    lines = (DATA / "gnsslogger_sample.txt").read_bytes().splitlines(keepends=True)
    return b"".join(line for line in lines if not line.startswith(row_types))


@pytest.mark.parametrize(
    "name, content, needle",
    [
        ("nofix.csv", CSV_NO_FIX, "no GPS fix"),
        ("nosample.csv", CSV_NO_SAMPLE, "no accelerometer sample"),
        ("nofix.txt", (b"Fix,",), "no Fix rows"),
        ("nosample.txt", (b"UncalAccel,", b"Accel,"), "no UncalAccel or Accel rows"),
    ],
)
def test_csv_and_gnsslogger_without_fix_or_sample(tmp_path, earlier_out, name, content, needle):
    log = tmp_path / name
    log.write_bytes(content if isinstance(content, bytes) else _gnss_without(*content))
    _refused([log], log, earlier_out, needle)


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes in a chmod 555 folder anyway")
def test_output_in_a_read_only_folder(tmp_path):
    folder = tmp_path / "ro"
    folder.mkdir()
    out = folder / "out.rrd"
    out.write_bytes(EARLIER_OUT)
    folder.chmod(0o555)
    try:
        _refused([SAMPLE], None, out, "cannot write in")
    finally:
        folder.chmod(0o755)


def test_output_in_a_read_only_place_even_as_root():
    """/proc takes no new files, whoever asks; the refusal comes before the log is read."""
    out = Path("/proc") / "gpsg-viz-out.rrd"
    result = run_cli("replay", SAMPLE, "--save", out)
    assert result.exit_code == 1 and "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith(f"gpsg-viz: error: {out}: cannot write in '/proc'"), lines[0]
    assert not out.exists()


def test_output_beside_a_file_or_onto_a_directory(tmp_path, earlier_out):
    log = tmp_path / "drive.log"
    log.write_bytes(SAMPLE.read_bytes())
    _refused([log], None, log / "out.rrd", "is not a folder")
    assert log.read_bytes() == SAMPLE.read_bytes()
    _refused([log], None, tmp_path, "is a directory")


def test_a_second_output_that_cannot_be_written_leaves_the_first(tmp_path, earlier_out):
    """--metrics-json in a missing folder: refused before work, so OUT is not replaced."""
    missing = tmp_path / "no" / "m.json"
    _refused([SAMPLE, "--metrics-json", missing], missing, earlier_out, "does not exist")


@pytest.mark.parametrize(
    "source, args, needle",
    [
        ("csv", ["--outage", "100"], "after the log ends"),
        ("gnsslogger", ["--outage", "60:90"], "after the log ends"),
        ("csv", ["--start", "15"], "past the end"),
        ("gnsslogger", ["--start", "100"], "past the end"),
    ],
)
def test_options_outside_csv_and_gnsslogger_logs(tmp_path, earlier_out, source, args, needle):
    name = {"csv": "iphone_trip2_excerpt.csv", "gnsslogger": "gnsslogger_sample.txt"}[source]
    log = tmp_path / name
    log.write_bytes((DATA / name).read_bytes())
    _refused([log, *args], log, earlier_out, needle)


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--method", "vd:-1"], "greater than 0"),
        (["--method", "ad:-3"], "greater than 0"),
        (["--ls-min-departure", "-1"], "--ls-min-departure"),
        (["--ls-min-points", "0"], "--ls-min-points"),
        (["--ref-half-window", "-1"], "--ref-half-window"),
        (["--outage-every", "10", "--outage-length", "-5"], "--outage-length"),
        (["--outage-every", "-10", "--outage-length", "5"], "--outage-every"),
        (["--gps-lag", "-1"], "0 to 60"),
        (["--outage", "-5"], "0 <= START"),
        (["--outage", "nan"], "finite"),
    ],
)
def test_negative_thresholds_are_usage_errors(earlier_out, args, needle):
    _refused([SAMPLE, *args], None, earlier_out, needle, code=2)


# ---- inputs the fuzzing found, kept as regressions ----------------------------------------------


def _nmea(body: str) -> bytes:
    return with_checksum(f"${body}*00\n".encode())


def _rmc(second: int, date: str = "010309", speed: str = "0.00") -> bytes:
    return _nmea(f"GPRMC,0800{second:02d}.00,A,2446.8000,N,12100.0000,E,{speed},90.0,{date},,,A")


def _native(n: int = 10, moving: bool = False) -> bytes:
    """n fixes 1 s apart, one $PGACC sample before each; GPS speed 0, or 0..19 knots."""
    return b"".join(
        _nmea(f"PGACC,0,0,64,{1000 * i}") + _rmc(i, speed=f"{i % 20 if moving else 0}.00")
        for i in range(n)
    )


def _csv_with_last_fix_days_later() -> bytes:
    """The excerpt with one digit of the last GPS row's date changed: 24 -> 27 May."""
    lines = (DATA / "iphone_trip2_excerpt.csv").read_bytes().split(b"\n")
    lines[392] = lines[392].replace(b"24-May-2019", b"27-May-2019", 1)
    return b"\n".join(lines)


REGRESSIONS = {
    # native: an RMC without a date after one with a date (TypeError: naive vs aware time)
    "rmc_without_date": _native() + _rmc(10, date=""),
    # native: a $PGACC tick beyond int64 (OverflowError building the tick array)
    "tick_beyond_int64": _native() + _nmea("PGACC,0,0,64,99999999999999999999") + _rmc(10),
    # a refusal after skipped lines printed them first: 3 lines on stderr, not 1
    "skipped_lines_then_refused": SAMPLE.read_bytes()[:400] + b"$\n",
    # csv: accelerometer 1e308 g made infinite counts
    "csv_accel_1e308": (DATA / "iphone_trip2_excerpt.csv")
    .read_bytes()
    .replace(b" 0.0110, 0.0135,-1.0334", b" 1e308, 0.0135,-1.0334", 1),
    # csv: one date digit made 257k invalid fixes: a 3-minute replay, a 63 MB recording
    "csv_fix_three_days_later": _csv_with_last_fix_days_later(),
    # native: the last sample's tick 9e18 ms: the GPS-lag grid asks for 639 PiB (MemoryError)
    "native_last_tick_9e18": _native(30, moving=True)
    + _nmea("PGACC,0,0,64,9000000000000000000")
    + _rmc(30),
    # native: a first RMC (no fix yet) without a date made the log 9 years long
    "native_first_rmc_undated": _native(30, moving=True).replace(
        _rmc(0, speed="0.00"), _nmea("GPRMC,080000.00,V,,,,,,,,,,N"), 1
    ),
    # native: a last RMC of 2035, and one in the middle (which refused the 15 after it)
    "native_last_rmc_2035": _native(30, moving=True) + _rmc(30, date="010335"),
    "native_rmc_2015_midway": _native(15, moving=True)
    + _rmc(15, date="010315")
    + b"".join(_nmea(f"PGACC,0,0,64,{1000 * i}") + _rmc(i, speed="5.00") for i in range(16, 31)),
    # csv: the clock 12 years on from a row on
    "csv_twelve_years_on": b"\n".join(
        line.replace(b"-2019 ", b"-2031 ", 1) if number > 250 else line
        for number, line in enumerate((DATA / "iphone_trip2_excerpt.csv").read_bytes().split(b"\n"))
    ),
    # gnsslogger: a Fix row's elapsedRealtimeNanos of -1e308 (OverflowError in gaps.py)
    "gnss_elapsed_minus_1e308": (DATA / "gnsslogger_sample.txt")
    .read_bytes()
    .replace(b",1700000001000,0.5,,5001000000000,", b",1700000001000,0.5,,-1e308,", 1),
    # gnsslogger: cut after 500 lines, a barometer of 5 readings (ValueError in grade/barometer.py)
    "gnss_cut_after_500_lines": b"\n".join(
        (DATA / "gnsslogger_sample.txt").read_bytes().split(b"\n")[:500]
    )
    + b"\n",
    # native: counts of 10^23 every 9th sample (a bias of +1.2e22 counts, exit 0)
    "native_counts_1e23": b"".join(
        _nmea(f"PGACC,{10**23 if i % 9 == 0 else 0},0,64,{1000 * i}")
        + _rmc(i, speed=f"{i % 20}.00")
        for i in range(30)
    ),
}
KNOWN_BUGS: dict[str, str] = {}  # inputs found to break the contract and not yet fixed


@pytest.mark.parametrize(
    "name",
    [
        pytest.param(name, marks=pytest.mark.xfail(strict=True, reason=KNOWN_BUGS[name]))
        if name in KNOWN_BUGS
        else name
        for name in sorted(REGRESSIONS)
    ],
)
def test_found_inputs_hold_the_contract(name, tmp_path):
    content = REGRESSIONS[name]
    suffix = ".csv" if "csv" in name else ".txt" if "gnss" in name else ".log"
    log, out = _prepare(tmp_path, f"{name}{suffix}", content)
    start = "7" if name == "skipped_lines_then_refused" else "0"  # 7: past this one's end
    result = run_cli("replay", log, "--save", out, "--start", start)
    check_contract(result.exit_code, result.stdout, result.stderr, log, out, content)
    if name == "skipped_lines_then_refused":
        assert result.exit_code == 1 and "past the end" in result.stderr
    else:
        assert result.exit_code == 0, result.stderr
    if name.startswith(("native_", "csv_twelve", "gnss_elapsed")):
        from gpsg_viz.logs import read_log

        read = read_log(log)
        assert broken_invariant(read) is None
        assert read.duration_s < 60  # none of these drives is a minute long: never years


def test_absurd_csv_values_are_skipped_with_a_reason(tmp_path):
    from gpsg_viz.logs import read_log

    log = tmp_path / "accel.csv"
    log.write_bytes(REGRESSIONS["csv_accel_1e308"])
    read = read_log(log)
    assert np.isfinite(read.accel.counts).all()
    assert [d.reason for d in read.diagnostics if "out of range" in d.reason] == [
        "accelerometer value is out of range ('accelX(g)': '1e308')"
    ]
    log.write_bytes(REGRESSIONS["csv_fix_three_days_later"])
    read = read_log(log)
    assert len(read.fixes) < 100  # the 3-day gap is not filled with 257k invalid fixes
    # nor kept: a time 3 days from the log's other fixes cannot be, the line is skipped
    assert read.metadata["gps_gaps"] == "none" and read.duration_s < 20
    assert [d.line for d in read.diagnostics if d.reason.startswith("fix time is not")] == [393]


# ---- reader options: one rule for every format ------------------------------------------------

FORMAT_FILES = {
    "native": SAMPLE,
    "csv": DATA / "iphone_trip2_excerpt.csv",
    "gnsslogger": DATA / "gnsslogger_sample.txt",
}
# a valid value of every reader option, as typed on the command line
OPTION_VALUES = {
    "--columns": {"columns": "speed=Speed(m/s)"},
    "--speed-unit": {"speed_unit": "km/h"},
    "--accel-unit": {"accel_unit": "g"},
    "--provider": {"provider": "FLP"},
}


@pytest.mark.parametrize("option", sorted(OPTION_VALUES))
@pytest.mark.parametrize("format_name", sorted(FORMAT_FILES))
def test_an_option_a_format_does_not_take_is_a_usage_error(format_name, option):
    from gpsg_viz.errors import UsageError
    from gpsg_viz.logs import FORMATS, ReaderOptions, read_log
    from gpsg_viz.logs.options import CLI_NAMES

    options = ReaderOptions.from_cli(**OPTION_VALUES[option])
    path = FORMAT_FILES[format_name]
    takes = {CLI_NAMES[name] for name in FORMATS[format_name].options}
    for forced in (None, format_name):  # detected or named, the same rule
        if option in takes:
            assert len(read_log(path, forced, options=options).fixes) > 0
            continue
        with pytest.raises(UsageError, match=f"^{re.escape(str(path))}: {option} is not an") as err:
            read_log(path, forced, options=options)
        assert err.value.option == option and f"the {format_name} format" in str(err.value)


@pytest.mark.parametrize(
    "typed, option",
    [
        ({"columns": "speed=Nope"}, None),  # valid without the file: refuted by it
        ({"columns": "speed"}, "--columns"),
        ({"columns": "speedy=v"}, "--columns"),
        ({"columns": "speed=a,speed=b"}, "--columns"),
        ({"columns": ",ax=x"}, "--columns"),
        ({"columns": ""}, "--columns"),
        ({"columns": "gx=a,gy=b,gz=c"}, None),  # the gyroscope's three: valid without the file
        ({"columns": "gx=a"}, "--columns"),  # some of the gyroscope's three, not all
        ({"columns": "gy=b,gz=c,speed=v"}, "--columns"),
        ({"speed_unit": "furlongs"}, "--speed-unit"),
        ({"speed_unit": ""}, "--speed-unit"),
        ({"accel_unit": "N"}, "--accel-unit"),
        ({"provider": "XYZ"}, "--provider"),
        ({"provider": " "}, "--provider"),
    ],
)
def test_bad_option_values_are_usage_errors_before_the_file(typed, option):
    from gpsg_viz.errors import UsageError
    from gpsg_viz.logs import ReaderOptions

    if option is None:
        assert ReaderOptions.from_cli(**typed).given() == ("--columns",)
        return
    with pytest.raises(UsageError) as err:
        ReaderOptions.from_cli(**typed)
    assert err.value.option == option and str(err.value).startswith(f"{option}: ")


def test_a_column_the_header_lacks_is_a_usage_error_naming_the_option():
    from gpsg_viz.errors import UsageError
    from gpsg_viz.logs import ReaderOptions, read_log

    path = FORMAT_FILES["csv"]
    with pytest.raises(UsageError, match="'Nope' for 'speed' is not in the header") as err:
        read_log(path, options=ReaderOptions.from_cli(columns="speed=Nope"))
    assert err.value.option == "--columns" and err.value.path == str(path)


def test_reader_options_are_typed_and_reproducible():
    from gpsg_viz.logs import ReaderOptions, read_log

    options = ReaderOptions.from_cli(
        columns=" Speed = Speed(m/s) , lat=Lat", speed_unit="KPH", accel_unit="G"
    )
    assert options.columns == (("speed", "Speed(m/s)"), ("lat", "Lat"))
    assert (options.speed_unit, options.accel_unit, options.provider) == ("km/h", "g", None)
    assert options.given() == ("--columns", "--speed-unit", "--accel-unit")
    stored = json.loads(json.dumps(options.to_dict()))
    assert stored == {
        "columns": {"speed": "Speed(m/s)", "lat": "Lat"},
        "speed_unit": "km/h",
        "accel_unit": "g",
    }
    assert ReaderOptions.from_dict(stored) == options
    assert ReaderOptions().to_dict() == {} and ReaderOptions().given() == ()
    log = read_log(FORMAT_FILES["csv"], options=options)
    assert log.metadata["speed_unit"] == "km/h (option)"
    # the untyped form of before, for one release: the same Log
    legacy = read_log(FORMAT_FILES["csv"], options={**stored, "provider": None})
    np.testing.assert_array_equal(legacy.fixes.speed_kmh, log.fixes.speed_kmh)
