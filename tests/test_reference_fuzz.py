"""The bad-input contract of the reference speed reader, property-tested on mutated files.

`read_reference` on any bytes must either
- return a ReferenceSpeed that holds its promises: a known kind and clock, time
  strictly increasing and finite, speeds finite in [0, MAX_SPEED_KMH], as many
  speeds as times, diagnostics sorted, each naming a line of the file; or
- raise a LogFormatError (a GpsgError) of one line naming the file, with a line
  number inside the file or none;
and never anything else, never a Python warning, never modify the input.

The inputs are the shipped recordings/thesis_drive_truth.csv, an OBD-II log in the
layout of the ikhyd logger (speed rows among gps rows) and a plain `time,speed` CSV
in Unix ms, each mutated by one to three of the faults of tests/test_contract_fuzz.py
(the same strategy, so both suites mutate inputs alike). GPSG_FUZZ_EXAMPLES=N sets
the examples per source, as there.
"""

from __future__ import annotations

import os
import warnings

import numpy as np
import pytest
from conftest import ROOT
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from test_contract_fuzz import mutated

from gpsg_viz.errors import GpsgError, LogFormatError
from gpsg_viz.logs.reference_file import MAX_SPEED_KMH, ReferenceSpeed, read_reference

FUZZ_EXAMPLES = int(os.environ.get("GPSG_FUZZ_EXAMPLES") or 150)
SOURCES = ("truth", "obd", "plain")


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


SOURCE_BYTES = {
    "truth": (ROOT / "recordings" / "thesis_drive_truth.csv").read_bytes(),
    "obd": _obd_source(),
    "plain": _plain_source(),
}


def check_reference_contract(path, content: bytes) -> str:
    """Read `path` (holding `content`) and assert the contract; returns the outcome's name."""
    n_lines = content.count(b"\n") + 1
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            ref = read_reference(path)
        except GpsgError as error:
            assert isinstance(error, LogFormatError), type(error)
            assert error.path == str(path)
            assert error.line is None or 1 <= error.line <= n_lines, error.line
            assert "\n" not in str(error) and str(error).startswith(f"{path}"), str(error)
            outcome = "refused"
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


@pytest.mark.parametrize("source", SOURCES)
@settings(
    max_examples=FUZZ_EXAMPLES,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(data=st.data())
def test_mutated_reference_files_hold_the_contract(source, tmp_path_factory, data):
    kinds, content = data.draw(mutated(SOURCE_BYTES[source]), label="faults, bytes")
    for kind in dict.fromkeys(kinds):
        event(f"fault: {kind}")
    path = tmp_path_factory.mktemp("reference_fuzz") / f"{source}.csv"
    path.write_bytes(content)
    event(check_reference_contract(path, content))


@pytest.mark.parametrize("source", SOURCES)
def test_unmutated_sources_read_whole(source, tmp_path):
    """The sources themselves read without a diagnostic: the fuzzing starts from valid files."""
    path = tmp_path / f"{source}.csv"
    path.write_bytes(SOURCE_BYTES[source])
    ref = read_reference(path)
    assert ref.kind == source and ref.diagnostics == ()
    assert len(ref.time_s) == {"truth": 126, "obd": 480, "plain": 300}[source]


def test_a_huge_line_and_nul_bytes_are_rows_skipped(tmp_path):
    lines = SOURCE_BYTES["obd"].splitlines(keepends=True)
    content = b"".join([*lines[:5], b"7;" * 600_000 + b"\n", b"\x00" * 9 + b"\n", *lines[5:]])
    path = tmp_path / "obd.txt"
    path.write_bytes(content)
    assert check_reference_contract(path, content) == "read obd"
    reasons = {d.line: d.reason for d in read_reference(path).diagnostics}
    assert reasons == {6: "line is too long", 7: "not an OBD-II row (epoch_ms;PID;value)"}
