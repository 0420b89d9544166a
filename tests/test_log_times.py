"""Times that cannot be and values beyond 100 g: skipped lines with their reasons, every format.

The inputs are those the hostile-input probe found: a simulated native log with one
RMC date made empty, a year off or jumping (first, last, in the middle), a CSV export
whose clock jumps 12 years, a GnssLogger log with an elapsedRealtimeNanos of -1e308,
and accelerometer values beyond 100 g in each format. An honest long gap (a device
off for 20 minutes, or an hour) must stay a gap.
"""

from __future__ import annotations

import datetime as dt
import json
import re
from pathlib import Path

import numpy as np
import pytest
from conftest import run_cli
from faults import with_checksum
from test_native_fast import assert_same_log

from gpsg_viz.logs import read_log
from gpsg_viz.logs.native import read_native
from gpsg_viz.logs.timeline import MAX_FIX_GAP_S, far_from_main, increasing
from gpsg_viz.simulate import DriveParams, simulate_drive
from gpsg_viz.simulate.native_writer import write_native_log

DATA = Path(__file__).resolve().parent / "data"
CSV_EXCERPT = DATA / "iphone_trip2_excerpt.csv"
GNSS_SAMPLE = DATA / "gnsslogger_sample.txt"
FAR = "fix time is not within 12 h of the log's other fixes"


@pytest.fixture(scope="module")
def drive(tmp_path_factory) -> list[bytes]:
    """The lines of a 300 s simulated native log: 301 RMC fixes 1 s apart, 1 Hz samples."""
    path = tmp_path_factory.mktemp("times") / "drive.log"
    params = DriveParams(seed=3, duration_s=300.0)
    write_native_log(path, simulate_drive(params), params)
    return path.read_bytes().splitlines(keepends=True)


def rmc_rows(lines: list[bytes]) -> list[int]:
    return [i for i, line in enumerate(lines) if line.startswith(b"$GPRMC,")]


def set_field(line: bytes, index: int, value: bytes) -> bytes:
    """Field `index` of an NMEA line set, its checksum made right (the line is read)."""
    fields = line.rstrip(b"\r\n").split(b",")
    star = fields[index].find(b"*")
    fields[index] = value + (fields[index][star:] if star >= 0 else b"")
    return with_checksum(b",".join(fields) + b"\n")


def write(tmp_path: Path, lines: list[bytes], name: str = "drive.log") -> Path:
    path = tmp_path / name
    path.write_bytes(b"".join(lines))
    return path


def read_both(path: Path):
    """The native log by the block reader, checked against the per-line reference."""
    log = read_native(path)
    assert_same_log(log, read_native(path, fast=False))
    return log


def test_the_drive_is_what_the_tests_below_assume(drive, tmp_path):
    log = read_both(write(tmp_path, drive))
    assert len(log.fixes) == 301 and log.duration_s == 300 and log.diagnostics == ()
    assert len(rmc_rows(drive)) == 301 and b",010309," in drive[rmc_rows(drive)[0]]


def test_a_first_rmc_without_a_date_takes_the_logs_first_date(drive, tmp_path):
    """A receiver without a fix yet sends no date: its fix sits before the next, not in 2000."""
    lines = list(drive)
    first = rmc_rows(lines)[0]
    lines[first] = set_field(set_field(lines[first], 9, b""), 2, b"V")  # no fix, no date
    log = read_both(write(tmp_path, lines))
    assert log.duration_s == 300 and len(log.fixes) == 301 and log.diagnostics == ()
    assert not log.fixes.valid[0] and log.fixes.valid[1:].all()
    assert "gps_gaps" not in log.metadata


@pytest.mark.parametrize("where", ["first", "middle", "last"])
@pytest.mark.parametrize("date, years", [(b"010335", 26), (b"010315", 6), (b"010307", 2)])
def test_one_rmc_date_years_off_is_one_skipped_line(drive, tmp_path, where, date, years):
    lines = list(drive)
    rows = rmc_rows(lines)
    index = {"first": 0, "middle": 150, "last": 300}[where]
    lines[rows[index]] = set_field(lines[rows[index]], 9, date)
    log = read_both(write(tmp_path, lines))
    assert [d.line for d in log.diagnostics] == [rows[index] + 1]
    reason = log.diagnostics[0].reason
    side = "after" if date > b"010309" else "before"
    assert reason.startswith(f"{FAR} (20{date[4:].decode()}-03-01T08:")
    assert reason.endswith(f", {years} years {side} them): not used")
    assert log.duration_s == (299 if where in ("first", "last") else 300)
    # the fix of the middle is an epoch without GPS (gaps.py), every other one is kept
    assert int(log.fixes.valid.sum()) == 300 and np.diff(log.fixes.time_s).max() == 1.0
    assert (
        log.fixes.line.tolist()
        == [r + 1 if r != rows[index] else 0 for r in rows][
            (where == "first") : len(rows) - (where == "last")
        ]
    )


def test_a_date_that_jumps_for_the_rest_of_the_log_loses_the_smaller_part(drive, tmp_path):
    lines = list(drive)
    rows = rmc_rows(lines)
    for i in rows[200:]:  # 101 fixes 6 years on: the 200 before them are the log
        lines[i] = set_field(lines[i], 9, b"010315")
    log = read_both(write(tmp_path, lines))
    assert log.duration_s == 199 and len(log.fixes) == 200
    assert [d.line for d in log.diagnostics] == [i + 1 for i in rows[200:]]
    assert all(d.reason.startswith(FAR) for d in log.diagnostics)
    # the samples after the last fix kept belong to no epoch, and none is lost
    assert len(log.accel) == 301 and (log.accel.epoch == 200).sum() == 101


def test_a_fix_that_leaps_hours_ahead_costs_itself_not_the_fixes_after_it(drive, tmp_path):
    """Within MAX_FIX_GAP_S, but the fixes after it are earlier: it is the one out of order."""
    lines = list(drive)
    rows = rmc_rows(lines)
    lines[rows[150]] = set_field(lines[rows[150]], 1, b"110230.00")  # 08:02:30 -> 11:02:30
    log = read_both(write(tmp_path, lines))
    assert [(d.line, d.reason) for d in log.diagnostics] == [
        (rows[150] + 1, "fix is later than the fixes after it (at 2009-03-01T11:02:30)")
    ]
    assert log.duration_s == 300 and int(log.fixes.valid.sum()) == 300


def test_a_fix_repeated_or_late_is_refused_as_before(drive, tmp_path):
    lines = list(drive)
    rows = rmc_rows(lines)
    lines.insert(rows[100] + 1, lines[rows[100]])  # the same fix twice
    log = read_both(write(tmp_path, lines))
    assert [(d.line, d.reason) for d in log.diagnostics] == [
        (rows[100] + 2, "fix does not come after the previous fix (at 2009-03-01T08:01:40)")
    ]
    assert len(log.fixes) == 301


def shifted(drive: list[bytes], gap_s: int, from_fix: int = 150) -> list[bytes]:
    """The drive with the device off for `gap_s`: fixes and ticks from `from_fix` on later."""
    lines = list(drive)
    seen = 0
    for i, line in enumerate(lines):
        if line.startswith(b"$GPRMC,"):
            seen += 1
            if seen > from_fix:
                stamp = dt.datetime.strptime(line.split(b",")[1][:6].decode(), "%H%M%S")
                later = (stamp + dt.timedelta(seconds=gap_s)).strftime("%H%M%S.00")
                lines[i] = set_field(line, 1, later.encode())
        elif line.startswith(b"$PGACC,") and seen >= from_fix:
            tick = int(line.split(b",")[4].split(b"*")[0])
            lines[i] = set_field(line, 4, b"%d" % (tick + 1000 * gap_s))
    return lines


@pytest.mark.parametrize("gap_s", [1200, 3600])
def test_a_device_off_for_20_minutes_or_an_hour_is_a_gap_kept(drive, tmp_path, gap_s):
    log = read_both(write(tmp_path, shifted(drive, gap_s)))
    assert log.diagnostics == () and log.duration_s == 300 + gap_s
    assert log.metadata["gps_gaps"] == f"1 gap, {gap_s + 1} s, {gap_s} invalid fixes inserted"
    assert int(log.fixes.valid.sum()) == 301


def test_an_elapsed_time_of_minus_1e308_is_a_skipped_line(tmp_path):
    """GnssLogger: it made OverflowError in gaps.py (an infinite gap to fill)."""
    lines = GNSS_SAMPLE.read_bytes().splitlines(keepends=True)
    header = next(line for line in lines if line.startswith(b"# Fix,"))
    column = [f.strip() for f in header[2:].split(b",")].index(b"elapsedRealtimeNanos")
    fixes = [i for i, line in enumerate(lines) if line.startswith(b"Fix,GPS,")]
    clean = read_log(GNSS_SAMPLE)
    for at in (fixes[0], fixes[3], fixes[-1]):
        changed = list(lines)
        fields = changed[at].split(b",")
        fields[column] = b"-1e308"
        changed[at] = b",".join(fields)
        log = read_log(write(tmp_path, changed, "gnss.txt"))
        skipped = [d for d in log.diagnostics if d.line == at + 1]
        assert len(skipped) == 1 and skipped[0].reason.startswith(f"{FAR} (3.17e+291 years")
        assert 14 <= log.duration_s <= clean.duration_s == 16
        assert log.metadata["start_time"] == clean.metadata["start_time"]


def test_a_utc_time_of_minus_1e308_leaves_the_start_time_to_the_others(tmp_path):
    """The start time of a GnssLogger log on the elapsed clock: OverflowError once."""
    lines = GNSS_SAMPLE.read_bytes().splitlines(keepends=True)
    header = next(line for line in lines if line.startswith(b"# Fix,"))
    column = [f.strip() for f in header[2:].split(b",")].index(b"UnixTimeMillis")
    at = next(i for i, line in enumerate(lines) if line.startswith(b"Fix,GPS,"))
    fields = lines[at].split(b",")
    fields[column] = b"-1e308"
    lines[at] = b",".join(fields)
    log = read_log(write(tmp_path, lines, "gnss.txt"))
    assert log.metadata["start_time"] == "2023-11-14T22:13:21.000Z"  # the second fix's
    assert log.duration_s == 16


def csv_lines() -> list[str]:
    return CSV_EXCERPT.read_text().split("\n")


def test_a_csv_clock_that_jumps_12_years_keeps_the_larger_part(tmp_path):
    lines = csv_lines()
    for i in range(300, len(lines)):
        lines[i] = lines[i].replace("-2019 ", "-2031 ", 1)
    path = tmp_path / "jump.csv"
    path.write_text("\n".join(lines))
    log = read_log(path)
    clean = read_log(CSV_EXCERPT)
    assert log.duration_s < clean.duration_s and log.duration_s < MAX_FIX_GAP_S
    far = [d for d in log.diagnostics if d.reason.startswith(FAR)]
    assert far and all(d.line > 300 and "12 years after them" in d.reason for d in far)
    assert log.metadata["gps_gaps"] == "none"
    assert log.metadata["start_time"] == clean.metadata["start_time"]
    # one row 12 years back: the first, whose fix is skipped, not the whole log moved
    lines = csv_lines()
    lines[1] = lines[1].replace("-2019 ", "-2007 ", 1)
    path.write_text("\n".join(lines))
    log = read_log(path)
    assert [d.line for d in log.diagnostics if d.reason.startswith(FAR)] == [2]
    assert log.duration_s == clean.duration_s
    assert log.metadata["start_time"] == clean.metadata["start_time"]


# ---- beyond 100 g -------------------------------------------------------------------------------


@pytest.mark.parametrize("count", [b"6401", b"-6401", b"100000000000000000000000"])
def test_native_counts_beyond_100_g_are_skipped_lines(drive, tmp_path, count):
    """6401 counts is 100.02 g at 64 counts per g; 10^23 passed once, giving a bias of 1e22."""
    lines = list(drive)
    samples = [i for i, line in enumerate(lines) if line.startswith(b"$PGACC,")]
    bad = samples[::9]
    for i in bad:
        lines[i] = set_field(lines[i], 1, count)
    log = read_both(write(tmp_path, lines))
    assert [d.line for d in log.diagnostics] == [i + 1 for i in bad]
    value = f"{float(count.lstrip(b'-')):g}"
    assert log.diagnostics[0].reason == (
        f"$PGACC counts are beyond 100 g ({value} counts at 64 counts per g): not used"
    )
    assert len(log.accel) == len(samples) - len(bad)
    assert np.abs(log.accel.counts).max() <= 6400


def test_100_g_itself_passes_and_counts_per_g_sets_the_limit(drive, tmp_path):
    lines = list(drive)
    samples = [i for i, line in enumerate(lines) if line.startswith(b"$PGACC,")]
    lines[samples[10]] = set_field(lines[samples[10]], 2, b"-6400")
    log = read_both(write(tmp_path, lines))
    assert log.diagnostics == () and log.accel.counts[10, 1] == -6400
    # at 1024 counts per g (declared before them), 6401 counts are 6.25 g
    lines[samples[10]] = set_field(lines[samples[10]], 2, b"6401")
    per_g = [line.replace(b"counts_per_g: 64", b"counts_per_g: 1024") for line in lines]
    assert per_g != lines
    log = read_both(write(tmp_path, per_g))
    assert log.diagnostics == () and log.accel.counts[10, 1] == 6401


def test_a_replay_of_counts_beyond_100_g_keeps_its_bias(drive, tmp_path):
    lines = list(drive)
    for i in [i for i, line in enumerate(lines) if line.startswith(b"$PGACC,")][::9]:
        lines[i] = set_field(lines[i], 1, b"100000000000000000000000")
    path = write(tmp_path, lines)
    result = run_cli("replay", path, "--save", tmp_path / "out.rrd")
    assert result.exit_code == 0, result.stderr
    bias = re.search(r"bias ([-+0-9.e]+) counts", result.stdout + result.stderr)
    assert bias and abs(float(bias.group(1))) < 5, result.stdout  # was +1.2e22
    info = json.loads(run_cli("info", path, "--json").stdout)
    assert info["skipped_by_reason"] == {"$PGACC counts are beyond 100 g": 34}


def test_csv_values_in_g_beyond_100_g_are_skipped_samples(tmp_path):
    """Read before the unit is known they pass as m/s^2 up to 981: in g, 150 g passed."""
    lines = csv_lines()
    header = lines[0].split(",")
    axis = header.index("accelY(g)")
    for i in (5, 50, 250):
        fields = lines[i].split(",")
        fields[axis] = "150.0"
        lines[i] = ",".join(fields)
    path = tmp_path / "g.csv"
    path.write_text("\n".join(lines))
    log = read_log(path)
    assert [(d.line, d.reason) for d in log.diagnostics] == [
        (i + 1, "accelerometer value is out of range ('accelY(g)': 150 g, beyond 100 g): "
         "sample not used")
        for i in (5, 50, 250)
    ]  # fmt: skip
    assert len(log.accel) == len(read_log(CSV_EXCERPT).accel) - 3
    assert np.abs(log.accel.counts).max() <= 100 * 64


def test_gnsslogger_values_beyond_100_g_are_skipped_rows(tmp_path):
    lines = GNSS_SAMPLE.read_bytes().splitlines(keepends=True)
    rows = [i for i, line in enumerate(lines) if line.startswith(b"UncalAccel,")]
    for i in rows[100:103]:
        fields = lines[i].split(b",")
        fields[3] = b"990.0"  # m/s^2, less its bias 0.12: 100.9 g at 9.81
        lines[i] = b",".join(fields)
    log = read_log(write(tmp_path, lines, "gnss.txt"))
    skipped = [(d.line, d.reason) for d in log.diagnostics if "value is out of" in d.reason]
    assert skipped == [
        (i + 1, "UncalAccel value is out of range ('UncalAccelXMps2': '990.0')")
        for i in rows[100:103]
    ]
    assert np.abs(log.accel.counts).max() <= 100 * 64


# ---- the rules themselves ------------------------------------------------------------------------


def test_the_main_group_is_the_largest_and_ties_go_to_the_earliest():
    hour = 3600.0
    times = np.array([0.0, 1.0, 2.0, 1e9, 3.0, 2.0 + MAX_FIX_GAP_S, -1e308])
    offset = far_from_main(times)
    assert offset.tolist()[:6] == [0, 0, 0, 1e9 - (2.0 + MAX_FIX_GAP_S), 0, 0]
    assert offset[6] < 0 and np.isinf(far_from_main(np.array([0.0, 1.0, np.nan]))[2])
    tie = far_from_main(np.array([0.0, 1.0, 100 * hour, 100 * hour + 1]))
    assert tie.tolist() == [0, 0, 100 * hour - 1, 100 * hour]
    ms = far_from_main(np.array([0.0, 1000.0, 2000.0, 13 * hour * 1000]), 1e-3)
    assert ms.tolist() == [0, 0, 0, 13 * hour - 2]


def test_increasing_keeps_the_rule_of_before_unless_it_loses_fixes():
    # a late fix: the first of each pair is kept (the rule of before)
    assert increasing(np.array([0, 1, 3, 2, 4.0])).tolist() == [1, 1, 1, 0, 1]
    # a leap ahead: before, every fix after it was refused
    leap = np.array([0, 1, 2, 900, 3, 4, 5.0])
    assert increasing(leap).tolist() == [1, 1, 1, 0, 1, 1, 1]
    assert increasing(np.array([5.0, 0, 1, 2])).tolist() == [0, 1, 1, 1]


def test_the_fixes_kept_and_their_samples_agree(drive, tmp_path):
    """The samples of a refused fix join the next fix kept: the epochs stay in order."""
    lines = list(drive)
    rows = rmc_rows(lines)
    for index in (0, 1, 2, 150, 299, 300):
        lines[rows[index]] = set_field(lines[rows[index]], 9, b"010399")
    log = read_both(write(tmp_path, lines))
    assert [d.line for d in log.diagnostics] == [rows[i] + 1 for i in (0, 1, 2, 150, 299, 300)]
    fixes, accel = log.fixes, log.accel
    assert log.duration_s == 295 and len(fixes) == 296  # fixes 3..298, 150 an empty epoch
    assert np.all(np.diff(accel.epoch) >= 0) and accel.epoch.max() == len(fixes)
    inside = accel.epoch < len(fixes)
    assert np.all(accel.time_s[inside] <= fixes.time_s[accel.epoch[inside]])
    assert np.all(accel.time_s[accel.epoch > 0] > fixes.time_s[accel.epoch[accel.epoch > 0] - 1])


def test_counts_per_g_declared_midway_judges_the_samples_after_it(drive, tmp_path):
    """Both readers, any block size: a sample is judged at the counts_per_g before it."""
    lines = [line for line in drive if not line.startswith(b"# counts_per_g")]
    samples = [i for i, line in enumerate(lines) if line.startswith(b"$PGACC,")]
    for i in samples[10:20]:
        lines[i] = set_field(lines[i], 3, b"6500")  # 101.6 g at 64, 6.3 g at 1024
    lines.insert(samples[15], b"# counts_per_g: 1024\n")
    path = write(tmp_path, lines)
    reference = read_native(path, fast=False)
    for block_bytes in (64, 4096, 1 << 20):
        assert_same_log(read_native(path, block_bytes=block_bytes), reference)
    assert [d.line for d in reference.diagnostics] == [i + 1 for i in samples[10:15]]
    assert reference.counts_per_g == 1024 and (reference.accel.counts[:, 2] == 6500).sum() == 5


def test_the_shared_faults_leave_both_native_readers_alike_and_sound(drive, tmp_path):
    """The soak's date, count, cut and clock faults, seeded: block and per-line readers agree
    and what they accept keeps the Log's promises (faults.broken_invariant)."""
    import random

    from faults import TIME_FAULTS, broken_invariant, chooser_of_rng

    from gpsg_viz.errors import GpsgError

    rng = random.Random(2009)
    clean = b"".join(drive)
    for number in range(16):
        kind = sorted(TIME_FAULTS)[number % len(TIME_FAULTS)]
        path = tmp_path / f"{kind}{number}.log"
        path.write_bytes(TIME_FAULTS[kind](clean, chooser_of_rng(rng)))
        try:
            reference = read_native(path, fast=False)
        except GpsgError:
            with pytest.raises(GpsgError):
                read_native(path, block_bytes=4096)
            continue
        assert_same_log(read_native(path, block_bytes=4096), reference)
        assert broken_invariant(reference) is None, kind


def test_a_barometer_on_a_clock_stuck_at_int64s_end_keeps_its_interval(tmp_path):
    """Found by the soak (faults clock + clock): the first row's time -1, every row from the
    12th on -9223372036854775808 s. At 9e18, adding MIN_BARO_INTERVAL_S changed nothing:
    every reading was kept, all at one time."""
    from gpsg_viz.logs.barometer import MIN_BARO_INTERVAL_S

    lines = csv_lines()
    lines[1] = "-1" + lines[1][lines[1].index(",") :]
    for i in range(12, len(lines) - 1):
        lines[i] = "-9223372036854775808" + lines[i][lines[i].index(",") :]
    path = tmp_path / "stuck.csv"
    path.write_text("\n".join(lines))
    log = read_log(path)
    baro = log.barometer
    assert baro is not None and len(baro) >= 1 and baro.time_s.shape == baro.height_m.shape
    assert np.all(np.diff(baro.time_s) >= MIN_BARO_INTERVAL_S)
    assert np.isfinite(baro.time_s).all() and np.abs(baro.time_s).max() <= 3600
