"""The bad-input contract of the reference speed reader, property-tested on mutated files.

`read_reference` on any bytes must either
- return a ReferenceSpeed that holds its promises: a known kind and clock, time
  strictly increasing and finite, speeds finite in [0, MAX_SPEED_KMH], as many
  speeds as times, diagnostics sorted, each naming a line of the file; or
- raise a LogFormatError (a GpsgError) of one line naming the file, with a line
  number inside the file or none;
and never anything else, never a Python warning, never modify the input.

The inputs are the shipped recordings/thesis_drive_truth.csv, an OBD-II log in the
layout of the ikhyd logger (speed rows among gps rows), a plain `time,speed` CSV in
Unix ms, and the plain CSV's other shapes: a car's CAN export (`Time` naive date-times
with a space, `Seconds`, `Speed (MPH)`), ISO 8601 date-times with `T`, `Z` and offsets
beside a `time (s)` column and a `km/h` one, and a CSV whose columns are chosen by name
(`--reference-columns`). Each is mutated by one to three of the faults of
tests/test_contract_fuzz.py (the same strategy, so both suites mutate inputs alike), the
date-time ones also by date-times made impossible or extreme, any plain one by a header
changed. With columns chosen, a header that lost one may also be refused by a
RefutedOptionError (the usage error naming the option). GPSG_FUZZ_EXAMPLES=N sets the
examples per source, as there.
"""

from __future__ import annotations

import datetime as dt
import os
import warnings

import numpy as np
import pytest
from conftest import ROOT, contract_settings
from hypothesis import event, given
from hypothesis import strategies as st
from test_contract_fuzz import mutated

from gpsg_viz.errors import GpsgError, LogFormatError
from gpsg_viz.logs.options import RefutedOptionError
from gpsg_viz.logs.reference_file import (
    MAX_SPEED_KMH,
    ReferenceColumns,
    ReferenceSpeed,
    parse_reference_columns,
    read_reference,
)

FUZZ_EXAMPLES = int(os.environ.get("GPSG_FUZZ_EXAMPLES") or 150)
SOURCES = ("truth", "obd", "plain", "can", "iso", "chosen")
KIND = {"truth": "truth", "obd": "obd"}  # the others are plain CSVs
COLUMNS = {"chosen": parse_reference_columns("time=ZEIT (s),speed=tempo,unit=kmh")}
DATE_TIME_SOURCES = ("can", "iso")  # their first field is a date-time
# what a date-time becomes under the "date_time" fault: impossible, extreme, not ISO 8601
DATE_TIME_EXTREMES = (
    b"0001-01-01 00:00:00",
    b"0001-01-01T00:00:00+01:00",
    b"9999-12-31T23:59:59.999999-23:59",
    b"9999-12-31 23:59:59.999999",
    b"2018-02-30 10:31:37.005628",
    b"2018-04-08T24:00:00",
    b"2018-04-08T10:31:37+25:00",
    b"2018-04-08T10:31:37.5 +0200",
    b"2018-04-08",
    b"1970-01-01T00:00:00Z",
    b"20180408T103137",
    b"08-Apr-2018 10:31:37.005",
    b"nan",
    b"1e308",
    b"",
)


def _obd_source() -> bytes:
    """Two minutes of an OBD-II log: speed (010D) at ~4 Hz, a gps row each second."""
    rows = []
    start_ms = 1_558_739_321_455
    for i in range(480):
        t_ms = start_ms + 250 * i + (i * 37) % 23
        rows.append(f"{t_ms};010D;{max(0.0, 40 * np.sin(i / 60)):.1f}")
        if i % 4 == 1:
            rows.append(
                f"{t_ms + 80};gps;41.6625:-91.5380:{i / 40:.1f}:{t_ms + 1500}:211.5:1.0:0.0"
            )
    return ("\n".join(rows) + "\n").encode()


def _plain_source() -> bytes:
    rows = [f"{1_700_000_000_000 + 200 * i},{abs(15 * np.sin(i / 25)):.3f}" for i in range(300)]
    return ("time_ms,speed(m/s)\n" + "\n".join(rows) + "\n").encode()


def _speed_mph(i: int) -> float:
    return max(0.0, 35 * np.sin(i / 40) + 5 * np.sin(i / 7))


def _can_source() -> bytes:
    """A car's CAN export: the wall clock without a zone, seconds since it started, MPH."""
    start = dt.datetime(2018, 4, 8, 10, 31, 37, 5628)
    rows = [
        f"{start + dt.timedelta(seconds=0.25 * i):%Y-%m-%d %H:%M:%S.%f},{0.25 * i:.2f},"
        f"{_speed_mph(i):.2f}"
        for i in range(300)
    ]
    return ("Time,Seconds,Speed (MPH)\n" + "\n".join(rows) + "\n").encode()


def _iso_source() -> bytes:
    """ISO 8601 date-times with T, Z and offsets of either form, `;`-separated."""
    start = dt.datetime(2023, 11, 14, 22, 13, 20, tzinfo=dt.UTC)
    zones = [dt.timezone(dt.timedelta(hours=h)) for h in (0, 2, -5)]
    rows = []
    for i in range(300):
        moment = (start + dt.timedelta(seconds=0.2 * i)).astimezone(zones[i % 3])
        text = moment.isoformat(timespec=("milliseconds", "microseconds")[i % 2])
        text = text.replace("+00:00", "Z") if i % 3 == 0 else text
        text = text[:-3] + text[-2:] if i % 5 == 0 and i % 3 else text  # +0200
        rows.append(f"{text};{0.2 * i:.1f};{4 * _speed_mph(i):.1f}")
    return ("Time (UTC);time (s);km/h\n" + "\n".join(rows) + "\n").encode()


def _chosen_source() -> bytes:
    """Columns no header rule finds: read only by the names COLUMNS gives."""
    rows = [f"{0.1 * i:.1f},{_speed_mph(i) * 1.6:.2f},{800 + i}" for i in range(300)]
    return ("Zeit (s),Tempo,Drehzahl\n" + "\n".join(rows) + "\n").encode()


SOURCE_BYTES = {
    "truth": (ROOT / "recordings" / "thesis_drive_truth.csv").read_bytes(),
    "obd": _obd_source(),
    "plain": _plain_source(),
    "can": _can_source(),
    "iso": _iso_source(),
    "chosen": _chosen_source(),
}


def _set_first_field(line: bytes, value: bytes) -> bytes:
    delimiter = b";" if line.count(b";") > line.count(b",") else b","
    _, sep, rest = line.partition(delimiter)
    return value + sep + rest


@st.composite
def _date_time_fault(draw, data: bytes) -> bytes:
    """Some rows' date-times made impossible or extreme, or shifted by days or zones."""
    lines = data.split(b"\n")
    rows = draw(st.lists(st.integers(1, max(1, len(lines) - 1)), min_size=1, max_size=20))
    for i in rows:
        if i >= len(lines) or not lines[i]:
            continue
        if draw(st.booleans()):
            value = draw(st.sampled_from(DATE_TIME_EXTREMES))
        else:
            text = lines[i].split(b";" if b";" in lines[i] else b",")[0].decode(errors="replace")
            try:
                moment = dt.datetime.fromisoformat(text)
                shift = dt.timedelta(hours=draw(st.sampled_from([1, -13, 24 * 30, 24 * 3650])))
                value = (moment + shift).isoformat().encode()
            except (ValueError, OverflowError):
                continue
        lines[i] = _set_first_field(lines[i], value)
    return b"\n".join(lines)


@st.composite
def _header_fault(draw, data: bytes) -> bytes:
    """The header changed: its case, a column name lost or renamed."""
    head, sep, rest = data.partition(b"\n")
    how = draw(st.sampled_from(["upper", "lower", "drop", "rename"]))
    if how in ("upper", "lower"):
        return getattr(head, how)() + sep + rest
    delimiter = b";" if head.count(b";") > head.count(b",") else b","
    names = head.split(delimiter)
    i = draw(st.integers(0, len(names) - 1))
    if how == "drop":
        del names[i]
    else:
        names[i] = draw(st.sampled_from([b"Speed", b"Time", b"Seconds", b"x", b"", b"speed_kmh"]))
    return delimiter.join(names) + sep + rest


@st.composite
def reference_mutated(draw, source: str) -> tuple[tuple[str, ...], bytes]:
    """(the faults applied, the mutated bytes) of one source: the shared faults, and for
    the plain shapes the date-time and header faults, alone or before them."""
    data = SOURCE_BYTES[source]
    kinds: list[str] = []
    if source in DATE_TIME_SOURCES and draw(st.booleans()):
        data = draw(_date_time_fault(data))
        kinds.append("date_time")
    if source not in KIND and draw(st.booleans()):
        data = draw(_header_fault(data))
        kinds.append("header")
    if not kinds or draw(st.booleans()):
        shared, data = draw(mutated(data))
        kinds.extend(shared)
    return tuple(kinds), data


def check_reference_contract(path, content: bytes, columns: ReferenceColumns | None = None) -> str:
    """Read `path` (holding `content`, by `columns` if given) and assert the contract;
    returns the outcome's name."""
    n_lines = content.count(b"\n") + 1
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            ref = read_reference(path, columns)
        except GpsgError as error:
            refuted = columns is not None and isinstance(error, RefutedOptionError)
            assert isinstance(error, LogFormatError) or refuted, type(error)
            assert error.path == str(path)
            assert error.line is None or 1 <= error.line <= n_lines, error.line
            assert "\n" not in str(error) and str(error).startswith(f"{path}"), str(error)
            outcome = "refused the columns" if refuted else "refused"
        else:
            _check_result(ref, path, n_lines)
            outcome = f"read {ref.kind}"
    assert not caught, [f"{w.category.__name__}: {w.message}" for w in caught]
    assert path.read_bytes() == content, "the input was modified"
    return outcome


def _check_result(ref: ReferenceSpeed, path, n_lines: int) -> None:
    assert ref.path == str(path)
    assert ref.kind in ("truth", "obd", "plain")
    assert ref.clock in ("log", "epoch_ms", "seconds")
    assert ref.time_s.dtype == ref.speed_kmh.dtype == np.float64
    assert ref.time_s.shape == ref.speed_kmh.shape and ref.time_s.size > 0
    assert np.isfinite(ref.time_s).all() and np.isfinite(ref.speed_kmh).all()
    assert (np.diff(ref.time_s) > 0).all(), "times not strictly increasing"
    assert ((ref.speed_kmh >= 0) & (ref.speed_kmh <= MAX_SPEED_KMH)).all()
    lines = [d.line for d in ref.diagnostics]
    assert lines == sorted(lines) and all(1 <= line <= n_lines for line in lines)
    assert all(d.reason and "\n" not in d.reason for d in ref.diagnostics)
    assert "\n" not in ref.time_choice + ref.time_column + ref.speed_column
    assert (ref.time_column != "") == (ref.kind == "plain") == (ref.speed_column != "")


@pytest.mark.parametrize("source", SOURCES)
@contract_settings(FUZZ_EXAMPLES)
@given(data=st.data())
def test_mutated_reference_files_hold_the_contract(source, tmp_path_factory, data):
    kinds, content = data.draw(reference_mutated(source), label="faults, bytes")
    for kind in dict.fromkeys(kinds):
        event(f"fault: {kind}")
    path = tmp_path_factory.mktemp("reference_fuzz") / f"{source}.csv"
    path.write_bytes(content)
    event(check_reference_contract(path, content, COLUMNS.get(source)))


@pytest.mark.parametrize("source", SOURCES)
def test_unmutated_sources_read_whole(source, tmp_path):
    """The sources themselves read without a diagnostic: the fuzzing starts from valid files."""
    path = tmp_path / f"{source}.csv"
    path.write_bytes(SOURCE_BYTES[source])
    ref = read_reference(path, COLUMNS.get(source))
    assert ref.kind == KIND.get(source, "plain") and ref.diagnostics == ()
    assert len(ref.time_s) == {"truth": 126, "obd": 480}.get(source, 300)
    if source in DATE_TIME_SOURCES:
        assert ref.clock == "epoch_ms" and ref.time_column == "Time" + " (UTC)" * (source == "iso")
        np.testing.assert_allclose(np.diff(ref.time_s), 0.25 if source == "can" else 0.2, atol=1e-6)


def test_the_chosen_source_is_read_only_by_its_columns(tmp_path):
    path = tmp_path / "chosen.csv"
    path.write_bytes(SOURCE_BYTES["chosen"])
    assert check_reference_contract(path, SOURCE_BYTES["chosen"]) == "refused"


def test_a_huge_line_and_nul_bytes_are_rows_skipped(tmp_path):
    lines = SOURCE_BYTES["obd"].splitlines(keepends=True)
    content = b"".join([*lines[:5], b"7;" * 600_000 + b"\n", b"\x00" * 9 + b"\n", *lines[5:]])
    path = tmp_path / "obd.txt"
    path.write_bytes(content)
    assert check_reference_contract(path, content) == "read obd"
    reasons = {d.line: d.reason for d in read_reference(path).diagnostics}
    assert reasons == {6: "line is too long", 7: "not an OBD-II row (epoch_ms;PID;value)"}
