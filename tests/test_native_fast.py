"""The block reader of the native format is the per-line pynmea2 reader, only faster.

`read_native(path, fast=False)` reads line by line through pynmea2 and the GACC
class alone; the block reader (numpy over blocks of lines) must give the same
`Log`: samples, epochs, times, ticks, fixes, metadata, and every diagnostic with
its 1-based line number and reason. Tiny blocks put line ends and the lines
themselves across block boundaries.
"""

from __future__ import annotations

import dataclasses
import itertools
import re

import numpy as np
import pynmea2
import pytest
import rrd
from conftest import run_cli
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gpsg_viz.errors import LogFormatError
from gpsg_viz.logs import native, read_log
from gpsg_viz.logs.native import fast, fixes, pipeline
from gpsg_viz.logs.native.sentences import gacc_sentence
from gpsg_viz.simulate import DriveParams, simulate_drive
from gpsg_viz.simulate.native_writer import nmea_checksum, write_native_log


def nmea(body: str) -> bytes:
    return b"$%s*%02X" % (body.encode(), nmea_checksum(body.encode()))


def assert_same_log(a, b) -> None:
    """Field by field, arrays by dtype, shape and value."""
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if hasattr(x, "in_memory"):  # samples kept on disk: compare what they read back as
            x, y = x.in_memory(), y.in_memory()
        if dataclasses.is_dataclass(x):
            assert_same_log(x, y)
        elif isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            assert x is not None and y is not None, f.name
            assert (x.dtype, x.shape) == (y.dtype, y.shape), f.name
            np.testing.assert_array_equal(x, y, err_msg=f.name)
        else:
            assert x == y, f.name


@pytest.fixture(scope="module")
def clean_log(tmp_path_factory) -> bytes:
    """Two minutes of a simulated drive at 125 Hz (about 15k sample lines), as bytes."""
    path = tmp_path_factory.mktemp("fast") / "drive.log"
    params = DriveParams(seed=11, duration_s=120, accel_hz=125)
    write_native_log(path, simulate_drive(params), params)
    return path.read_bytes()


# (0-based line index, replacement) in the simulated log: faults at known lines
FAULTS = {
    300: lambda line: line.replace(b"*", b"0*", 1),  # PGACC with a bad checksum
    301: lambda line: nmea(line[1:-3].decode().replace(",", ",7a", 1)),  # a letter in a count
    302: lambda line: line.split(b"*")[0],  # no checksum
    303: lambda line: b"\xff" + line,  # non-ASCII
    304: lambda line: nmea("PGACC,1,2"),  # two fields
    305: lambda line: nmea("PGACC,1,2,3"),  # no tick: the log's ticks are then dropped
    306: lambda line: nmea("PGACC,+1,-02,3,4"),  # pynmea2 takes these; the block path does not
    307: lambda line: nmea("PGACC,1,2,3,4,5"),  # an extra field, ignored by GACC
    308: lambda line: b"garbage",
    309: lambda line: b"",
    310: lambda line: b"# note: a comment",
    311: lambda line: b"x" * 5000,  # over-long
    312: lambda line: nmea("PGACC,-128,127,-0,123456789012"),
    313: lambda line: nmea("PGACC,1*2,3,4"),  # a second "*"
    314: lambda line: line + b" ",  # trailing space: stripped by the per-line path
}


def faulty(clean: bytes, crlf: bool = False, cut_last: bool = True) -> bytes:
    lines = clean.split(b"\n")[:-1]
    for index, fault in FAULTS.items():
        lines[index] = fault(lines[index])
    rmc = [i for i, line in enumerate(lines) if b"RMC" in line]
    lines[rmc[40]] = lines[rmc[40]].replace(b"*", b"1*", 1)  # a fix with a bad checksum
    lines[rmc[41] + 1] = b"\x00" + lines[rmc[41] + 1]  # the sample right after a fix
    end = b"\r\n" if crlf else b"\n"
    text = end.join(lines) + end
    return text[:-9] if cut_last else text  # the last line cut short, without its line end


@pytest.mark.parametrize("crlf", [False, True], ids=["lf", "crlf"])
@pytest.mark.parametrize(
    ("block_bytes", "workers"),
    # a block a line (97 bytes) is slow (numpy's per-call cost, each line): on two threads
    [(native.BLOCK_BYTES, 1), (native.BLOCK_BYTES, 2), (4096, 1), (4096, 2), (97, 2)],
)
def test_block_reader_equals_the_per_line_reader(
    tmp_path, monkeypatch, clean_log, crlf, block_bytes, workers
):
    monkeypatch.setattr(pipeline, "WORKERS", workers)  # threads or not, the same Log
    path = tmp_path / "faulty.log"
    path.write_bytes(faulty(clean_log, crlf=crlf))
    reference = native.read_native(path, fast=False)
    log = native.read_native(path, block_bytes=block_bytes)
    assert_same_log(log, reference)
    # the faults are where they were put, with the per-line reader's reasons
    reasons = {d.line: d.reason for d in log.diagnostics}
    assert reasons[301].startswith("bad checksum")
    assert reasons[302] == "$PGACC needs three integer counts"
    assert reasons[303] == "sentence has no checksum"
    assert reasons[304] == "non-ASCII bytes in line"
    assert reasons[305] == "$PGACC needs three integer counts"
    assert reasons[309] == "not an NMEA sentence or comment"
    assert reasons[312].endswith("bytes is too long")
    assert reasons[314] == "unparsable sentence (a '*' in PGACC field x_counts: '1*2')"
    assert {306, 307, 308, 310, 311, 313, 315}.isdisjoint(reasons)
    assert sum("NUL" in r for r in reasons.values()) == 1
    assert log.accel.tick_ms is None  # line 306 has none
    assert log.lines_read == clean_log.count(b"\n")


def test_every_sample_and_epoch_survive_a_clean_log(tmp_path, clean_log):
    path = tmp_path / "clean.log"
    path.write_bytes(clean_log)
    log = native.read_native(path, block_bytes=1000)
    assert_same_log(log, native.read_native(path, fast=False))
    drive = simulate_drive(DriveParams(seed=11, duration_s=120, accel_hz=125))
    np.testing.assert_array_equal(log.accel.counts, drive.accel_counts)
    np.testing.assert_array_equal(log.accel.tick_ms, drive.accel_tick_ms)
    np.testing.assert_array_equal(log.accel.epoch, np.repeat(np.arange(121), 125))
    assert log.accel.counts.dtype == np.float64 and not log.diagnostics


def _sample_lines(data: bytes) -> tuple[list[int], list[list[int]]]:
    """Rows of the `$PGACC` lines of `data` and their fields as int(), by hand."""
    rows, values = [], []
    for row, line in enumerate(data.split(b"\n")[:-1]):
        if line.startswith(b"$PGACC,"):
            rows.append(row)
            values.append([int(v) for v in line[7 : line.index(b"*")].split(b",")])
    return rows, values


def test_the_block_pass_takes_every_plain_sample_line(clean_log):
    # not merely the same result as the per-line path: the lines are the block pass's
    size = clean_log.rfind(b"\n") + 1
    _, _, rows, counts, tick, with_tick, sealed, _ = fast.prepare(clean_log, size)
    expected_rows, values = _sample_lines(clean_log[:size])
    np.testing.assert_array_equal(rows, expected_rows)
    np.testing.assert_array_equal(counts, [v[:3] for v in values])
    np.testing.assert_array_equal(tick, [v[3] for v in values])
    assert counts.dtype == np.float64 and with_tick.all() and sealed[rows].all()


@pytest.mark.parametrize(
    "ticks",
    [
        [True] * 500,  # one batch, as many fields as the first line
        [False] * 500,
        [False] + [True] * 499,  # the first line's count fails the batch: lines split by count
        [i % 3 == 0 for i in range(500)],
    ],
    ids=["all-ticks", "no-ticks", "first-without", "mixed"],
)
def test_the_block_pass_reads_lines_with_and_without_ticks(ticks):
    lines = [
        gacc_sentence(i % 5 - 2, -i, 64, 8 * i if tick else None).encode()
        for i, tick in enumerate(ticks)
    ]
    data = b"\n".join(lines) + b"\n"
    _, _, rows, counts, tick, with_tick, _, _ = fast.prepare(data, len(data))
    np.testing.assert_array_equal(rows, np.arange(len(ticks)))
    np.testing.assert_array_equal(with_tick, ticks)
    np.testing.assert_array_equal(tick, [8 * i if t else 0 for i, t in enumerate(ticks)])
    np.testing.assert_array_equal(counts[:, 1], -np.arange(len(ticks)))


def test_lines_pyarrow_refuses_go_alone_to_the_per_line_path(tmp_path):
    lines = [gacc_sentence(i % 7 - 3, -i, 64, 1000 + 8 * i).encode() for i in range(3000)]
    lines[1234] = nmea("PGACC,+5,0,64,99")  # int() takes "+5", pyarrow refuses the batch
    lines[2000] = nmea("PGACC,0x1f,0,64,99")  # pyarrow takes hex, int() does not
    lines[2001] = nmea("PGACC,1,2,3")  # no tick: read by the 3-field batch
    lines[2500] = nmea("PGACC, 7,0,64,\t99")  # blanks around a number: both take them
    lines.append(nmea("GPRMC,080000.00,A,2447.0000,N,12100.0000,E,1.0,90.0,010309,,,A"))
    data = b"\n".join(lines) + b"\n"
    _, _, rows, counts, _, with_tick, _, _ = fast.prepare(data, len(data))
    left = set(range(3000)) - set(rows.tolist())
    # the halving leaves each refused line to the per-line path with at most a few neighbours
    assert {1234, 2000} <= left and len(left) <= 2 * fast.CSV_ALONE
    assert all(min(abs(row - 1234), abs(row - 2000)) < fast.CSV_ALONE for row in left)
    assert not with_tick[rows == 2001].any() and counts[rows == 2500].tolist() == [[7, 0, 64]]
    path = tmp_path / "refused.log"
    path.write_bytes(data)
    log = native.read_native(path)
    assert_same_log(log, native.read_native(path, fast=False))
    assert [(d.line, d.reason) for d in log.diagnostics] == [
        (2001, "$PGACC needs three integer counts")
    ]
    assert log.accel.counts[1234].tolist() == [5, 0, 64]


def test_lines_across_blocks_of_one_byte(tmp_path):
    body = [b"# counts_per_g: 64", gacc_sentence(1, -2, 64, 5).encode()]
    body += [nmea("GPRMC,080000.00,A,2447.0000,N,12100.0000,E,1.0,90.0,010309,,,A")]
    body += [gacc_sentence(-12, 0, 63, 13).encode(), b"\r", b"x" * 4100, b"junk"]
    body += [nmea("GPRMC,080001.00,A,2447.0000,N,12100.0000,E,1.0,90.0,010309,,,A")]
    body += [gacc_sentence(3, 4, 65, 21).encode() + b"\r"]
    path = tmp_path / "tiny.log"
    path.write_bytes(b"\n".join(body) + b"\n" + gacc_sentence(7, 8, 9, 29).encode())
    reference = native.read_native(path, fast=False)
    for block_bytes in (1, 2, 7, 64, 4097):
        assert_same_log(native.read_native(path, block_bytes=block_bytes), reference)
    assert reference.accel.epoch.tolist() == [0, 1, 2, 2]
    assert [d.line for d in reference.diagnostics] == [6, 7]


def test_an_endless_line_is_measured_not_kept(tmp_path):
    path = tmp_path / "endless.log"
    rmc = nmea("GPRMC,080000.00,A,2447.0000,N,12100.0000,E,1.0,90.0,010309,,,A")
    path.write_bytes(gacc_sentence(1, 2, 3).encode() + b"\n" + rmc + b"\n" + b"7" * 300_000)
    log = native.read_native(path, block_bytes=1000)
    assert_same_log(log, native.read_native(path, fast=False))
    assert log.diagnostics[0].reason == "line of 300000 bytes is too long"


def test_fields_parse_like_python_int(tmp_path):
    rng = np.random.default_rng(5)
    values = []
    for width in range(1, 17):
        magnitude = rng.integers(10 ** (width - 1) if width > 1 else 0, 10**width, 20)
        values += [int(m) * (-1 if i % 2 else 1) for i, m in enumerate(magnitude)]
    rows = [values[i : i + 4] for i in range(0, len(values) - 3, 4)]
    lines = [gacc_sentence(*row).encode() for row in rows]
    rmc = nmea("GPRMC,080000.00,A,2447.0000,N,12100.0000,E,1.0,90.0,010309,,,A")
    path = tmp_path / "wide.log"
    # counts this wide are beyond 100 g at 64 counts per g: a sensor this fine takes them
    path.write_bytes(b"\n".join([b"# counts_per_g: 1e15", *lines, rmc]) + b"\n")
    log = native.read_native(path)
    assert_same_log(log, native.read_native(path, fast=False))
    expected = np.array([row[:3] for row in rows], dtype=np.float64)
    np.testing.assert_array_equal(log.accel.counts, expected)
    np.testing.assert_array_equal(log.accel.tick_ms, [row[3] for row in rows])


def test_progress_reports_bytes_up_to_the_total(tmp_path, clean_log):
    path = tmp_path / "clean.log"
    path.write_bytes(clean_log)
    seen: list[tuple[int, int]] = []
    read_log(path, progress=lambda done, total: seen.append((done, total)))
    assert seen[-1] == (len(clean_log), len(clean_log))
    seen.clear()  # in smaller blocks than the default 4 MB: one report per block
    native.read_native(path, lambda done, total: seen.append((done, total)), block_bytes=1 << 16)
    assert len(seen) == -(-len(clean_log) // (1 << 16))
    assert seen[-1] == (len(clean_log), len(clean_log))
    assert all(a[0] < b[0] for a, b in itertools.pairwise(seen))


def test_smoke_replay_of_minutes_at_125_hz(tmp_path):
    """The whole pipeline on a few minutes of 125 Hz log (the benchmark does hours)."""
    log, rrd_path = tmp_path / "drive.log", tmp_path / "drive.rrd"
    assert run_cli("simulate", log, "--duration", 180, "--accel-hz", 125).exit_code == 0
    done = run_cli("replay", log, "--save", rrd_path, "--quiet")
    assert done.exit_code == 0, done.output
    _, raw = rrd.scalars(rrd_path, "/accel/raw", timeline="time")
    assert raw.shape == (181 * 125, 3)
    np.testing.assert_array_equal(raw, read_log(log).accel.counts)


_TOKENS = [b"$PGACC,", b"$GPRMC,", b"1", b"-", b"+", b"0", b"9", b",", b"*", b" ", b"\r", b"a"]
_TOKENS += [b"x", b"X", b"\t", b"_"]  # forms pyarrow and int() might read differently


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.lists(
        st.one_of(
            st.tuples(st.integers(-200, 200), st.integers(-200, 200), st.integers(-9, 99)).map(
                lambda v: gacc_sentence(*v).encode()
            ),
            st.tuples(st.integers(-5, 5), st.integers(0, 10**9)).map(
                lambda v: gacc_sentence(v[0], 0, 64, v[1]).encode()
            ),
            st.lists(st.sampled_from(_TOKENS), max_size=12).map(b"".join),
            st.lists(st.sampled_from(_TOKENS), max_size=8).map(
                lambda t: nmea("PGACC," + b"".join(t).decode())
            ),
            st.just(nmea("GPRMC,080000.00,A,2447.0000,N,12100.0000,E,1.0,90.0,010309,,,A")),
        ),
        min_size=1,
        max_size=40,
    ),
    st.sampled_from([b"\n", b"\r\n"]),
    st.integers(1, 300),
)
def test_random_lines_read_the_same_either_way(tmp_path_factory, lines, end, block_bytes):
    path = tmp_path_factory.mktemp("random") / "random.log"
    path.write_bytes(end.join(lines))
    both = read_both_ways(path, block_bytes)
    if both is not None:
        assert_same_log(*both)


def read_both_ways(path, block_bytes: int):
    """(the block reader's log, the per-line reference's), or None where the reference
    refuses the file: the block reader is then held to refuse it with the same line."""
    try:
        reference = native.read_native(path, fast=False)
    except LogFormatError as exc:
        with pytest.raises(LogFormatError, match=re.escape(exc.message)):
            native.read_native(path, block_bytes=block_bytes)
        return None
    return native.read_native(path, block_bytes=block_bytes), reference


_RMC = "GPRMC,080000.00,A,2447.0000,N,12100.0000,E,1.0,90.0,010309,,,A"


def _rmc_variants() -> list[bytes]:
    """Sentences around what the block pass vouches for (a right `*hh`, one `*`, a `$` first)."""
    good = nmea(_RMC)
    body, checksum = good[:-3], good[-2:]
    wrong = b"%02X" % (int(checksum, 16) ^ 1)
    return [
        good,
        body + b"*" + checksum.lower(),  # pynmea2 takes lowercase hex too
        b" " + good,  # leading space: pynmea2 strips it; the block pass leaves it to pynmea2
        good + b" ",
        body + b"*" + wrong,  # bad checksum: pynmea2's own message
        body.replace(b",A,", b",A*1,", 1) + b"*" + checksum,  # a second "*"
        nmea(_RMC.replace("080000.00", "080001.00")).replace(b"$", b"$$", 1),
        b"$*2A",  # XOR of nothing would be 00; a 4-byte line is never vouched for
        b"$X*58",
        body,  # no checksum at all
        b"$GPRMC*" + checksum,
    ]


@pytest.mark.parametrize("end", [b"\n", b"\r\n"])
@pytest.mark.parametrize("block_bytes", [native.BLOCK_BYTES, 64, 7])
def test_sentences_the_block_pass_checks_read_as_pynmea2_reads_them(tmp_path, end, block_bytes):
    lines = [gacc_sentence(0, 0, 64, 0).encode()]
    for n, variant in enumerate(_rmc_variants()):
        lines += [variant, gacc_sentence(n, 0, 64, 10 * n + 5).encode()]
    path = tmp_path / "rmc.log"
    path.write_bytes(end.join(lines) + end)
    reference = native.read_native(path, fast=False)
    assert len(reference.diagnostics) >= 6  # the damaged variants are reasons, not fixes
    assert_same_log(native.read_native(path, block_bytes=block_bytes), reference)


_RMC_VALUES = ["", "A", "V", "N", "1.5", "x", "080000.00", "2447.0", "0", "311299"]


@settings(max_examples=200, deadline=None)
@given(st.lists(st.sampled_from(_RMC_VALUES), max_size=13))
def test_rmc_fields_are_typed_as_pynmea2_types_them(fields):
    msg = pynmea2.parse(nmea("GPRMC," + ",".join(fields)).decode(), check=True)
    names = ("timestamp", "status", "lat", "spd_over_grnd", "true_course", "datestamp")
    plan = fixes.field_plan(pynmea2.RMC, names)
    assert fixes.typed(msg.data, plan) == [getattr(msg, name) for name in names]


def test_an_error_on_the_spill_thread_ends_the_read(tmp_path, monkeypatch, clean_log):
    # the samples go to the spill on a thread of their own; what it raises is the read's error
    import threading

    from gpsg_viz.errors import GpsgError
    from gpsg_viz.logs.spill import SampleSpill

    calls = []
    append = SampleSpill.append

    def failing(self, *args):
        calls.append(threading.current_thread().name)
        if len(calls) == 3:
            raise GpsgError("no room for the samples")
        append(self, *args)

    monkeypatch.setattr(SampleSpill, "append", failing)
    monkeypatch.setattr(pipeline, "WORKERS", 2)
    path = tmp_path / "clean.log"
    path.write_bytes(clean_log)
    with pytest.raises(GpsgError, match="no room for the samples"):
        native.read_native(path, block_bytes=20_000)
    assert len(calls) >= 3 and all(name.startswith("gpsg-spill") for name in calls)
    assert not [t for t in threading.enumerate() if t.name.startswith("gpsg-spill")]
