"""The block pass's RMC lines (fast_rmc.py) give the fixes pynmea2 gives, float for float.

`read_native(path, fast=False)` reads every line through pynmea2 and `FixBuilder.add`;
the block reader takes the plain RMC lines of a block at once and leaves the rest
to that path. Both must give the same `Log`: the same fixes to the last bit of
every float, the same diagnostics with their line numbers. The lines the block
pass takes are checked too, so that a pass that took none could not pass.
"""

from __future__ import annotations

import datetime as dt

import numpy as np
import pynmea2
import pytest
from conftest import SAMPLE
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_native_fast import assert_same_log, nmea, read_both_ways

from gpsg_viz.logs import native
from gpsg_viz.logs.native import fast, fixes
from gpsg_viz.logs.native.sentences import gacc_sentence
from gpsg_viz.simulate import DriveParams, simulate_drive
from gpsg_viz.simulate.native_writer import write_native_log

_FLOATS = ("time_s", "speed_kmh", "course_deg", "lat_deg", "lon_deg", "alt_m")


def assert_same_fixes_and_bits(log, reference) -> None:
    """The same Log (or Fixes), and each float of the fixes the same 64 bits (-0.0 is not 0.0)."""
    assert_same_log(log, reference)
    got, want = getattr(log, "fixes", log), getattr(reference, "fixes", reference)
    for name in _FLOATS:
        a, b = getattr(got, name), getattr(want, name)
        if a is not None:
            assert a.view(np.uint64).tolist() == b.view(np.uint64).tolist(), name


def read_both(path, block_bytes: int = native.BLOCK_BYTES):
    """(the block reader's Log, the per-line reader's), after checking they are the same."""
    reference = native.read_native(path, fast=False)
    log = native.read_native(path, block_bytes=block_bytes)
    assert_same_fixes_and_bits(log, reference)
    return log, reference


def taken_rows(data: bytes) -> list[int]:
    """The 0-based lines of `data` whose fix the block pass parsed (one block: all of it)."""
    size = data.rfind(b"\n") + 1
    return fast.prepare(data, size)[-1].rows.tolist()


def rmc_rows(data: bytes) -> list[int]:
    return [i for i, line in enumerate(data.split(b"\n")) if line.startswith(b"$GPRMC,")]


def test_the_sample_reads_the_same_and_each_fix_is_the_block_pass(tmp_path):
    data = SAMPLE.read_bytes()
    log, _ = read_both(SAMPLE)
    assert taken_rows(data) == rmc_rows(data) and len(rmc_rows(data)) == len(log.fixes)
    crlf = tmp_path / "crlf.log"
    crlf.write_bytes(data.replace(b"\n", b"\r\n"))
    for block_bytes in (native.BLOCK_BYTES, 200):
        crlf_log, _ = read_both(crlf, block_bytes)
        assert_same_fixes_and_bits(crlf_log.fixes, log.fixes)


@pytest.mark.parametrize(
    "params",
    [
        DriveParams(seed=7, duration_s=300, accel_hz=25),
        DriveParams(seed=8, duration_s=200, accel_hz=5, grade="steady"),  # a GGA after each RMC
        DriveParams(seed=9, duration_s=240, start_utc="2009-03-01T23:58:00"),  # past midnight
    ],
    ids=["flat", "gga", "midnight"],
)
def test_simulated_logs_read_the_same(tmp_path, params):
    path = tmp_path / "drive.log"
    write_native_log(path, simulate_drive(params), params)
    data = path.read_bytes()
    for block_bytes in (native.BLOCK_BYTES, 5000):
        log, _ = read_both(path, block_bytes)
    assert taken_rows(data) == rmc_rows(data)
    assert len(log.fixes) == params.duration_s + 1 and log.fixes.valid.all()
    if params.grade != "flat":
        assert np.isfinite(log.fixes.alt_m).all()  # the GGA altitude joined each fix


_RMC = "GPRMC,080000.00,A,2447.0000,N,12100.0000,E,1.0,90.0,010309,,,A"


def _rmc(**fields: str) -> bytes:
    names = ["time", "status", "lat", "ns", "lon", "ew", "speed", "course", "date"]
    values = _RMC.split(",")[1:]
    for name, value in fields.items():
        values[names.index(name)] = value
    return nmea("GPRMC," + ",".join(values))


# lines the block pass takes: each as pynmea2 would read it
TAKEN = [
    _rmc(time="080001"),  # no decimals
    _rmc(time="080002.123456"),  # to the microsecond
    _rmc(time="080003.001001"),  # int(0.001001 * 1e6) is 1000: pynmea2 truncates
    nmea("GPRMC,080004.00,V,,,,,,,010309,,,N"),  # not valid: the empty fields are not read
    _rmc(time="080005.00", speed="", course=""),  # valid, no speed or course: NaN
    _rmc(time="080006.00", lat="0000.0000", ns="S", lon="00000.0001", ew="W"),  # -0.0
    _rmc(time="080007.00", speed="0123.4500", course="360.0"),
    _rmc(time="080008.00", course="360.1"),  # beyond 360: NaN
    nmea("GNRMC,080009.00,A,2447.0000,N,12100.0000,E,1.0,90.0,010309,,"),  # 11 fields, no mode
    nmea("GPRMC,080010.00,A,2447.0000,N,12100.0000,E,1.0,90.0,010309,,,D,V"),  # 13 fields
    nmea("GPRMC,080011.00,A,2447.0000,N,12100.0000,E,1.0,90.0,010309,,,N"),  # mode N: invalid
    _rmc(time="080012.00", course="90.3")[:-2] + _rmc(time="080012.00", course="90.3")[-2:].lower(),
    _rmc(time="235959.999999", date="311299", lat="8959.999999999", lon="17959.99999999"),
]
# lines it leaves to the per-line path, with the reason pynmea2 and FixBuilder give, if any
LEFT = [
    (_rmc(time="240000.00"), "RMC without a valid UTC time"),
    (_rmc(time="080060.00"), "RMC without a valid UTC time"),
    (_rmc(time="0800"), "RMC without a valid UTC time"),
    (_rmc(time="080013."), "RMC without a valid UTC time"),
    (_rmc(time="080014.00", speed="nan"), "not within 0-500"),  # float() takes it
    (_rmc(time="080015.00", speed="+1.0"), None),  # float() takes these: fixes
    (_rmc(time="080016.00", speed="1e1"), None),
    (_rmc(time="080017.00", course=" 9"), None),
    (_rmc(time="080018.00", lat="47.0000"), None),  # dm_to_sd refuses it: NaN
    (_rmc(time="080019.00", lat=""), None),  # dm_to_sd("") is 0
    (_rmc(time="080020.00", ns="n"), None),
    (_rmc(time="080021.00", date="290209"), None),  # no 29 February 2009: the last date
    (_rmc(time="080022.00", date=""), None),
    (_rmc(time="080023.00", date="1309"), None),  # strptime reads 1 March 2009
    (_rmc(time="080024.00").replace(b"*", b"0*"), "bad checksum"),
    (
        nmea("GPRMC,080025.00,A*1,2447.0000,N,12100.0000,E,1.0,90.0,010309,,,A"),
        "unparsable sentence (a '*' in GPRMC field status: 'A*1')",  # words, not pynmea2's tuple
    ),
    (nmea("GPRMC,080026.00,A,2447.0000,N,12100.0000,E,1.0,90.0,010309"), None),  # 9 fields
    (nmea("GPRMC,080027.00,A,2447.0000,N,12100.0000,E,1.0,90.0,010309,,,A,V,"), None),
    (nmea("GLRMC,080028.00,A,2447.0000,N,12100.0000,E,1.0,90.0,010309,,,A"), None),
    (_rmc(time="080029.00", lat="2447.0000000000001"), None),  # 17 digits: past 2**53
    (_rmc(time="080030.00")[:-1], "unparsable sentence (could not parse data)"),  # "*h"
]


@pytest.mark.parametrize("end", [b"\n", b"\r\n"])
def test_the_lines_the_block_pass_takes_and_leaves(tmp_path, end):
    lines = [gacc_sentence(0, 0, 64, 0).encode()]
    for n, line in enumerate([*TAKEN, *(line for line, _ in LEFT)]):
        lines += [line, gacc_sentence(n, 0, 64, 10 * n + 5).encode()]
    data = end.join(lines) + end
    rows = [1 + 2 * i for i in range(len(TAKEN))]
    assert taken_rows(data) == rows
    path = tmp_path / "rmc.log"
    path.write_bytes(data)
    log, _ = read_both(path)
    reasons = {d.line: d.reason for d in log.diagnostics}
    for i, (_, reason) in enumerate(LEFT):
        if reason is not None:
            assert reason in reasons[2 + 2 * (len(TAKEN) + i)]
    at = {int(line): i for i, line in enumerate(log.fixes.line)}
    assert log.fixes.time_s[at[4]] - log.fixes.time_s[at[2]] == 1.123456  # ".123456"
    assert np.isnan(log.fixes.speed_kmh[at[10]]) and not log.fixes.valid[at[8]]  # "V"


def reference_fix(line: bytes) -> list[object]:
    """What FixBuilder.add makes of pynmea2's sentence: the values a fix is built from."""
    builder = fixes.FixBuilder()
    assert builder.add(pynmea2.parse(line.decode(), check=True), 1) is None
    columns = (builder.speed_kmh, builder.course_deg, builder.lat_deg, builder.lon_deg)
    return [builder.utc_us[0], builder.valid[0], *(_bits(c[0]) for c in columns)]


def parsed_fixes(lines: list[bytes]) -> dict[int, list[object]]:
    """Per line taken by the block pass, the same values as `reference_fix`."""
    data = b"\n".join(lines) + b"\n"
    parsed = fast.prepare(data, len(data))[-1]
    columns = (parsed.speed_kmh, parsed.course_deg, parsed.lat_deg, parsed.lon_deg)
    return {
        int(row): [int(parsed.utc_us[i]), bool(parsed.valid[i]), *(_bits(c[i]) for c in columns)]
        for i, row in enumerate(parsed.rows)
    }


def _bits(value: float) -> int:
    return int(np.float64(value).view(np.uint64))


def test_each_value_the_block_pass_takes_is_pynmea2s_to_the_bit():
    # before the rules every format shares (assemble.py), which would blank a jump of position
    taken = parsed_fixes(TAKEN)
    assert sorted(taken) == list(range(len(TAKEN)))
    for row, line in enumerate(TAKEN):
        assert taken[row] == reference_fix(line), line
    assert np.signbit(np.uint64(taken[5][4]).view(np.float64))  # 0000.0000 S is -0.0


# the fields of an RMC line, drawn near what the block pass decides on
_DIGITS = st.text("0123456789", min_size=1, max_size=9)
_DECIMAL = st.one_of(
    st.builds(lambda i, f: f"{i}.{f}", _DIGITS, _DIGITS),
    _DIGITS,
    st.sampled_from(["", "nan", "-1.0", "+2", "1.", ".5", "1e2", "1_0", " 3", "1..2", "inf"]),
)
_DEGREES = st.one_of(
    st.builds(lambda d, m, f: f"{d}{m:02d}.{f}", _DIGITS, st.integers(0, 99), _DIGITS),
    st.sampled_from(["", "0", "47.0", "2447", "2447.", "-2447.0", "24 47.0", "12345678901234.5"]),
)
_TIME = st.one_of(
    st.builds(
        lambda h, m, s, f: f"{h:02d}{m:02d}{s:02d}{f}",
        st.integers(0, 25),
        st.integers(0, 61),
        st.integers(0, 61),
        st.one_of(st.just(""), st.text("0123456789", max_size=8).map(lambda f: "." + f)),
    ),
    st.sampled_from(["", "0800", "08000a", " 80000", "+80000.0", "080000.0.0"]),
)
_DATE = st.one_of(
    st.sampled_from(["010309", "020309", "010310", "311299", "290200", "290201", "000000", ""]),
    st.text("0123456789", min_size=5, max_size=7),
)
_RMC_LINE = st.builds(
    lambda talker, fields, cut, mutate: _rmc_line(talker, fields, cut, mutate),
    st.sampled_from(["GP", "GN", "GL", "gp"]),
    st.tuples(
        _TIME,
        st.sampled_from(["A", "V", "", "a"]),
        _DEGREES,
        st.sampled_from(["N", "S", "", "X"]),
        _DEGREES,
        st.sampled_from(["E", "W", "", "n"]),
        _DECIMAL,
        _DECIMAL,
        _DATE,
        st.just(""),
        st.just(""),
        st.sampled_from(["A", "D", "N", "", "NN"]),
        st.sampled_from(["V", "S"]),
    ),
    st.integers(8, 13),
    st.sampled_from([None, None, None, "checksum", "star", "byte"]),
)


def _rmc_line(talker: str, fields: tuple[str, ...], cut: int, mutate: str | None) -> bytes:
    """One RMC line of `cut` data fields, its checksum right unless `mutate` says otherwise."""
    line = nmea(f"{talker}RMC," + ",".join(fields[:cut]))
    if mutate == "checksum":
        return line[:-2] + b"%02X" % (int(line[-2:], 16) ^ 1)
    if mutate == "star":
        return line.replace(b",", b"*", 1)
    if mutate == "byte":
        return nmea(line[1:-3].decode().replace(",", ",\t", 1))
    return line


_GGA = st.builds(
    lambda t, alt: nmea(f"GPGGA,{t},2447.0000,N,12100.0000,E,1,08,0.9,{alt},M,0.0,M,,"),
    st.sampled_from(["080000.00", "080001.00", "080002.50", "120000"]),
    st.sampled_from(["12.5", "130.0", ""]),
)


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.lists(
        st.one_of(
            _RMC_LINE,
            _RMC_LINE,
            st.builds(lambda s: _rmc(time=f"08{s // 60:02d}{s % 60:02d}.00"), st.integers(0, 90)),
            _GGA,
            st.integers(-70, 70).map(lambda x: gacc_sentence(x, 0, 64).encode()),
        ),
        min_size=1,
        max_size=30,
    ),
    st.sampled_from([b"\n", b"\r\n"]),
    st.sampled_from([native.BLOCK_BYTES, 150]),
)
def test_random_rmc_lines_read_the_same_either_way(tmp_path_factory, lines, end, block_bytes):
    path = tmp_path_factory.mktemp("rmc") / "random.log"
    path.write_bytes(gacc_sentence(1, 2, 64).encode() + end + end.join(lines) + end)
    both = read_both_ways(path, block_bytes)
    if both is not None:
        assert_same_fixes_and_bits(*both)


@settings(max_examples=30, deadline=None)
@given(st.lists(_RMC_LINE, min_size=1, max_size=20))
def test_random_rmc_lines_the_block_pass_takes_are_pynmea2s_to_the_bit(lines):
    for row, values in parsed_fixes(lines).items():
        assert values == reference_fix(lines[row]), lines[row]


_FRACTION = st.text("0123456789", min_size=1, max_size=10)
_PLAIN_RMC = st.builds(
    lambda hms, time_dec, lat, ns, lon, ew, knots, course, date: nmea(
        f"GPRMC,{hms}{time_dec},A,{lat},{ns},{lon},{ew},{knots},{course},{date:%d%m%y},,,A"
    ),
    st.times().map(lambda t: f"{t:%H%M%S}"),
    st.one_of(st.just(""), st.text("0123456789", min_size=1, max_size=6).map(".".__add__)),
    st.builds(
        lambda d, m, f: f"{d:02d}{m:02d}.{f}", st.integers(0, 90), st.integers(0, 59), _FRACTION
    ),
    st.sampled_from("NS"),
    st.builds(
        lambda d, m, f: f"{d:03d}{m:02d}.{f}", st.integers(0, 180), st.integers(0, 59), _FRACTION
    ),
    st.sampled_from("EW"),
    st.builds(lambda i, f: f"{i}.{f}", st.integers(0, 9999), _FRACTION.map(lambda f: f[:5])),
    st.builds(lambda i, f: f"{i}.{f}", st.integers(0, 400), _FRACTION.map(lambda f: f[:3])),
    st.dates(dt.date(1969, 1, 1), dt.date(2068, 12, 31)),
)


@settings(max_examples=30, deadline=None)
@given(st.lists(_PLAIN_RMC, min_size=1, max_size=20))
def test_plain_rmc_lines_are_all_taken_and_are_pynmea2s_to_the_bit(lines):
    # valid fixes with any digits: each float goes through the block pass's arithmetic
    taken = parsed_fixes(lines)
    assert sorted(taken) == list(range(len(lines)))
    for row, values in taken.items():
        assert values == reference_fix(lines[row]), lines[row]


def _random_fix(rng: np.random.Generator) -> bytes:
    """A plain valid RMC line, every number with random digits (up to 10 decimals)."""

    def digits(low: int, high: int, width: int = 0) -> str:
        return f"{rng.integers(low, high):0{width}d}"

    def decimals(most: int) -> str:
        return digits(0, 10**most, most)[: rng.integers(1, most + 1)]

    fraction = digits(0, 10**6, 6)[: rng.integers(0, 7)]
    time = (
        digits(0, 24, 2) + digits(0, 60, 2) + digits(0, 60, 2) + ("." + fraction) * bool(fraction)
    )
    lat = f"{digits(0, 90, 2)}{digits(0, 60, 2)}.{decimals(10)},{'NS'[rng.integers(2)]}"
    lon = f"{digits(0, 180, 3)}{digits(0, 60, 2)}.{decimals(10)},{'EW'[rng.integers(2)]}"
    speed = f"{digits(0, 300)}.{decimals(5)},{digits(0, 361)}.{decimals(3)}"
    date = digits(1, 29, 2) + digits(1, 13, 2) + digits(0, 100, 2)
    return nmea(f"GPRMC,{time},A,{lat},{lon},{speed},{date},,,A")


def test_thousands_of_random_fixes_are_pynmea2s_to_the_bit():
    # a float operation in another order differs in one value of a few hundred: many values
    rng = np.random.default_rng(27)
    lines = [_random_fix(rng) for _ in range(2000)]
    taken = parsed_fixes(lines)
    assert sorted(taken) == list(range(len(lines)))
    assert [taken[row] for row in range(len(lines))] == [reference_fix(line) for line in lines]
