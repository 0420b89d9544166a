"""Reader for the native log format (recordings/README.md): NMEA RMC fixes and `$PGACC` samples.

Day-long 125 Hz logs have ~11 M `$PGACC` lines, so the file is read in binary
blocks (BLOCK_BYTES), and per block numpy finds the line ends and verifies the
checksums, and pyarrow's CSV reader takes the integer fields of every plain
`$PGACC` line at once. Every other line (RMC fixes, comments, garbage, and any
`$PGACC` line that is not exactly `$PGACC,` + 3 or 4 integers + a correct `*hh`)
goes through the per-line path: pynmea2 with the declarative GACC class
(sentences.py), which stays the format's specification; the block path returns
what it would for its lines, and `read_native(path, fast=False)` (per line
only) is kept as the reference it is tested against. Bad lines become counted
diagnostics with their 1-based line numbers, never exceptions, so one corrupt
byte does not lose a drive. Memory stays bounded: one block of text at a time,
and the samples go to a temporary file as they are parsed (spill.py), so what
the reader keeps grows with the fixes, not with the samples.
"""

from __future__ import annotations

import collections
import datetime as dt
import math
import os
import re
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import BinaryIO

import numpy as np
import pyarrow as pa
import pyarrow.csv as pa_csv
import pynmea2

from gpsg_viz.errors import LogFormatError
from gpsg_viz.handover import short_switch_interval
from gpsg_viz.logs import sentences
from gpsg_viz.logs.model import Diagnostic, Fixes, Log, parse_axis
from gpsg_viz.logs.spill import SampleSpill
from gpsg_viz.units import KMH_PER_KNOT

FORMAT_NAME = "native"
MAX_SPEED_KMH = 500.0  # a "valid" fix faster than this is a receiver glitch
MAX_JUMP_SLACK_M = 1000.0  # position jump allowed on top of MAX_SPEED_KMH * dt
MAX_LINE_BYTES = 4096
BLOCK_BYTES = 4 << 20  # bytes read per block: ~160k lines of 125 Hz log (see _read_blocks)
FAST_MAX_LINE = 80  # longest `$PGACC` line text (without line end) the block path takes
_PREFIX = b"$PGACC,"
_FAST_MIN_LINE = len(_PREFIX) + len("0,0,0*00")
_WORKERS = min(2, os.cpu_count() or 1)  # threads for the blocks' vectorised part
_AHEAD = 8  # pieces queued for the workers: ~4 blocks (16 MB of text) and their progress marks
_PENDING_FLUSH = 1 << 16  # per-line samples gathered before they join the arrays
_SPILL_QUEUE = 2  # blocks of samples waiting for the spill's writer thread, at most
_NL, _CR, _COMMA, _STAR, _DOLLAR = b"\n\r,*$"
_HEX_VALUE = np.full(256, 255, dtype=np.uint8)
_HEX_VALUE[np.frombuffer(b"0123456789ABCDEF", dtype=np.uint8)] = np.arange(16)
_HEX_VALUE[np.frombuffer(b"abcdef", dtype=np.uint8)] = np.arange(10, 16)
# a line's first 8 bytes as one little-endian uint64 (first byte lowest): "$PGACC," + any
_LOW7 = np.uint64((1 << 56) - 1)
_PREFIX_WORD = np.uint64(int.from_bytes(_PREFIX, "little"))
_INT64_MIN, _INT64_MAX = -(2**63), 2**63 - 1
_METADATA_RE = re.compile(r"^#\s*([A-Za-z_][\w.-]*)\s*:\s*(.*?)\s*$")


def sniff(head: bytes) -> bool:
    """True when the first kilobytes look like the native format (NMEA with `$PGACC` or RMC)."""
    return b"$PGACC" in head or (b"RMC," in head and b"$" in head) or b"gpsg-native" in head


class _FixBuilder:
    """Collects RMC fixes, turning UTC date + time into seconds since the first fix."""

    def __init__(self) -> None:
        self.utc: list[dt.datetime] = []
        self.valid: list[bool] = []
        self.speed_kmh: list[float] = []
        self.course_deg: list[float] = []
        self.lat_deg: list[float] = []
        self.lon_deg: list[float] = []
        self.line: list[int] = []
        self.alt_m: list[float] = []
        self._gga_alt: dict[dt.time, float] = {}  # altitude by UTC time, GGA seen before its RMC
        self._last_date: dt.date | None = None
        self._dates: dict[str, object] = {}  # raw ddmmyy -> msg.datestamp (strptime is slow)
        self._last_valid: int | None = None  # index of the last valid fix

    def add(self, msg: pynmea2.RMC, line_no: int) -> str | None:
        """Add one RMC sentence; return a reason when it cannot be placed in time."""
        time_of_day, status, mode, lat, lat_side, lon, lon_side, knots, course, raw_date = _typed(
            msg.data, _RMC_PLAN
        )
        if not isinstance(time_of_day, dt.time):
            return "RMC without a valid UTC time"
        time_of_day = time_of_day.replace(tzinfo=None)  # UTC; naive, like self.utc
        datestamp = self._dates.get(raw_date, self._dates)
        if datestamp is self._dates:  # not seen yet
            if len(self._dates) > 1000:
                self._dates.clear()
            datestamp = self._dates[raw_date] = _typed(msg.data, _DATE_PLAN)[0]
        date = datestamp if isinstance(datestamp, dt.date) else None
        if date is None:
            date = self._last_date or dt.date(2000, 1, 1)
            if self.utc and time_of_day < self.utc[-1].time():
                date += dt.timedelta(days=1)  # midnight rollover without a date field
        self._last_date = date
        utc = dt.datetime.combine(date, time_of_day)
        if self.utc and utc <= self.utc[-1]:
            return f"fix at {utc.isoformat()} does not come after the previous fix"
        valid = status == "A" and mode != "N"
        speed_kmh = _as_float(knots) * KMH_PER_KNOT
        reason = None
        if valid:
            lat_deg = _coordinate(lat, lat_side, "N", "S")
            lon_deg = _coordinate(lon, lon_side, "E", "W")
            reason = self._implausible(utc, speed_kmh, lat_deg, lon_deg)
            valid = reason is None
        self.utc.append(utc)
        self.valid.append(valid)
        self.line.append(line_no)
        if valid:
            self._last_valid = len(self.valid) - 1
            course_deg = _as_float(course)
            self.speed_kmh.append(speed_kmh)
            self.course_deg.append(course_deg if 0 <= course_deg <= 360 else math.nan)
            self.lat_deg.append(lat_deg)
            self.lon_deg.append(lon_deg)
            self.alt_m.append(self._gga_alt.pop(time_of_day, math.nan))
        else:
            for column in (self.speed_kmh, self.course_deg, self.lat_deg, self.lon_deg, self.alt_m):
                column.append(math.nan)
        if len(self._gga_alt) > 16:  # GGA sentences without their RMC: do not let them pile up
            self._gga_alt.clear()
        return reason

    def _implausible(
        self, utc: dt.datetime, speed_kmh: float, lat_deg: float, lon_deg: float
    ) -> str | None:
        """Why a fix the receiver calls valid cannot be (it is kept as an epoch without GPS)."""
        if not (math.isfinite(speed_kmh) and 0 <= speed_kmh <= MAX_SPEED_KMH):
            return (
                f"RMC speed {speed_kmh:g} km/h is not within 0-{MAX_SPEED_KMH:g}: taken as no fix"
            )
        if not (math.isfinite(lat_deg) and math.isfinite(lon_deg)):
            return None  # a speed without a position is still a speed
        previous = self._last_valid
        if previous is None or not math.isfinite(self.lat_deg[previous]):
            return None
        dt_s = (utc - self.utc[previous]).total_seconds()
        north_m = (lat_deg - self.lat_deg[previous]) * 111_195.0
        east_m = (lon_deg - self.lon_deg[previous]) * 111_195.0 * math.cos(math.radians(lat_deg))
        jump_m = math.hypot(north_m, east_m)
        if jump_m > MAX_SPEED_KMH / 3.6 * dt_s + MAX_JUMP_SLACK_M:
            return f"position jumps {jump_m / 1000:.1f} km in {dt_s:g} s: taken as no fix"
        return None

    def add_altitude(self, msg: pynmea2.GGA) -> None:
        """GGA altitude for the fix of the same UTC time (the GGA may come before its RMC)."""
        time_of_day, quality, altitude = _typed(msg.data, _GGA_PLAN)
        altitude = _as_float(altitude)
        if not isinstance(time_of_day, dt.time) or not quality or not math.isfinite(altitude):
            return
        time_of_day = time_of_day.replace(tzinfo=None)
        if self.utc and self.utc[-1].time() == time_of_day:
            if self.valid[-1]:
                self.alt_m[-1] = altitude
        else:
            self._gga_alt[time_of_day] = altitude

    def build(self) -> Fixes:
        t0 = self.utc[0] if self.utc else None
        time_s = np.array([(u - t0).total_seconds() for u in self.utc], dtype=np.float64)
        return Fixes(
            time_s=time_s,
            valid=np.array(self.valid, dtype=bool),
            speed_kmh=np.array(self.speed_kmh, dtype=np.float64),
            course_deg=np.array(self.course_deg, dtype=np.float64),
            lat_deg=np.array(self.lat_deg, dtype=np.float64),
            lon_deg=np.array(self.lon_deg, dtype=np.float64),
            line=np.array(self.line, dtype=np.int64),
            alt_m=np.array(self.alt_m, dtype=np.float64)
            if any(math.isfinite(a) for a in self.alt_m)
            else None,
        )


def _as_float(value: object) -> float:
    if isinstance(value, float | int):
        return float(value)
    return math.nan


def _field_plan(cls: type[pynmea2.NMEASentence], names: tuple[str, ...]) -> tuple:
    """(index in `msg.data`, pynmea2's converter or None) for each declared field name."""
    plan = []
    for name in names:
        index = cls.name_to_idx[name]
        field = cls.fields[index]
        plan.append((index, field[2] if len(field) >= 3 else None))
    return tuple(plan)


def _typed(data: list[str], plan: tuple) -> list[object]:
    """`msg.<name>` for each field of `plan`, typed exactly as pynmea2 types it.

    The body of pynmea2's `NMEASentence.__getattr__` (1.19, pinned), with the
    field table looked up once at import (`_field_plan`): a plain `msg.name`
    first fails the normal attribute lookup (raising and catching an
    AttributeError) before pynmea2 answers, which at 86 400 fixes a day costs
    more than the answer.
    """
    size = len(data)
    values: list[object] = []
    for index, convert in plan:
        value: object = data[index] if index < size else ""
        if convert is not None:
            if value == "":
                value = None
            else:
                try:  # noqa: SIM105 (suppress() is slower, and this runs per fix)
                    value = convert(value)
                except Exception:
                    pass  # pynmea2 then returns the text as it is
        values.append(value)
    return values


# RMC fields the fixes use, in the order `_FixBuilder.add` unpacks them; the date
# last and untyped (its raw text keys a cache: strptime is slow), then typed alone
_RMC_NAMES = (
    "timestamp",
    "status",
    "mode_indicator",
    "lat",
    "lat_dir",
    "lon",
    "lon_dir",
    "spd_over_grnd",
    "true_course",
)
_RMC_PLAN = (*_field_plan(pynmea2.RMC, _RMC_NAMES), (pynmea2.RMC.name_to_idx["datestamp"], None))
_DATE_PLAN = _field_plan(pynmea2.RMC, ("datestamp",))
_GGA_PLAN = _field_plan(pynmea2.GGA, ("timestamp", "gps_qual", "altitude"))


def _coordinate(value: object, side: object, plus: str, minus: str) -> float:
    """pynmea2's `LatLonFix.latitude` / `.longitude` as a float, NaN where it is not a number."""
    try:
        degrees = pynmea2.nmea_utils.dm_to_sd(value)
    except (ValueError, TypeError):
        return math.nan
    return float(+degrees if side == plus else -degrees if side == minus else 0.0)


def read_native(
    path: Path,
    progress: Callable[[int, int], None] | None = None,
    *,
    block_bytes: int = BLOCK_BYTES,
    fast: bool = True,
) -> Log:
    """Read a native log into a `Log`, skipping (and counting) lines it cannot use.

    `progress(bytes_done, bytes_total)` is called after every block. `fast=False`
    reads line by line through pynmea2 alone: the reference the block reader
    must match exactly (same `Log`, same diagnostics), kept for tests.
    """
    with path.open("rb") as handle:
        total = os.fstat(handle.fileno()).st_size
        state = _State(spill_thread=fast and _WORKERS > 1)
        try:
            if fast:
                _read_blocks(handle, state, max(1, int(block_bytes)), progress, total)
            else:
                for raw in handle:
                    state.line(raw)
                if progress is not None:
                    progress(total, total)
            return state.finish(path)
        except BaseException:
            state.abandon()
            raise


class _State:
    """What the reader has gathered so far, in file order: fixes, samples, metadata, diagnostics.

    A sample's epoch is the number of fixes accepted before it (METHOD.md section 9).
    """

    def __init__(self, spill_thread: bool = False) -> None:
        self.fixes = _FixBuilder()
        self.metadata: dict[str, str] = {}
        self.diagnostics: list[Diagnostic] = []
        self.line_no = 0  # lines seen so far (1-based number of the last one)
        self.spill = SampleSpill()  # the samples, on disk (spill.py)
        # with `spill_thread`, the samples go to the spill on a thread of their own, in order
        self._writer = (
            ThreadPoolExecutor(1, thread_name_prefix="gpsg-spill") if spill_thread else None
        )
        self._writing: collections.deque[Future[None]] = collections.deque()
        # samples of the per-line path not yet spilled, with their epochs
        self._pending: list[tuple[int, int, int, int | None]] = []
        self._pending_epoch: list[int] = []

    def line(self, raw: bytes) -> None:
        """One line through the per-line path (pynmea2), in file order."""
        self.line_no += 1
        sample = _parse_line(raw, self.line_no, self.fixes, self.metadata, self.diagnostics)
        if sample is not None:
            self._pending.append(sample)
            self._pending_epoch.append(len(self.fixes.utc))
            if len(self._pending) >= _PENDING_FLUSH:
                self._flush_pending()

    def overlong(self, length: int) -> None:
        """A line too long to keep, of which only the length was counted."""
        self.line_no += 1
        self.diagnostics.append(Diagnostic(self.line_no, f"line of {length} bytes is too long"))

    def _flush_pending(self) -> None:
        if not self._pending:
            return
        counts, tick, has_tick = _sample_arrays(self._pending)
        epoch = np.array(self._pending_epoch, dtype=np.int64)
        self._pending.clear()
        self._pending_epoch.clear()
        self._to_spill(_spill_append, self.spill, counts, tick, has_tick, epoch)

    def _to_spill(self, job: Callable[..., None], *args: object) -> None:
        """Run `job(*args)`, an append to the spill, after every one before it.

        On the writer thread when there is one: the appends (the epochs of a
        block's samples, a file write) then leave this thread, whose pynmea2
        work the read waits on. At most _SPILL_QUEUE appends wait for it; an
        error it met is raised here, at a later block, or at the end.
        """
        if self._writer is None:
            job(*args)
            return
        while self._writing and (self._writing[0].done() or len(self._writing) >= _SPILL_QUEUE):
            self._writing.popleft().result()
        self._writing.append(self._writer.submit(job, *args))

    def _spilled(self) -> None:
        """Wait for every append to the spill (raising the writer thread's first error)."""
        while self._writing:
            self._writing.popleft().result()
        if self._writer is not None:
            self._writer.shutdown()

    def abandon(self) -> None:
        """The read failed: stop the writer thread, drop the spill."""
        if self._writer is not None:
            self._writer.shutdown(wait=True, cancel_futures=True)
        self.spill.close()

    def block(self, data: bytes, prepared: _Prepared) -> None:
        """Every line of a block of whole lines, in order, its `$PGACC` lines already parsed."""
        self._flush_pending()
        starts, newline, fast, counts, tick, has_tick, sealed = prepared

        first_line = self.line_no + 1
        fixes_before = len(self.fixes.utc)
        fix_rows: list[int] = []
        slow_rows: list[int] = []
        slow_samples: list[tuple[int, int, int, int | None]] = []
        slow = np.ones(newline.size, dtype=bool)
        slow[fast] = False
        slow &= newline > starts  # a bare "\\n" is an empty line: counted, nothing to read
        slow_at = np.flatnonzero(slow)
        for row, begin, stop, checked in zip(
            slow_at.tolist(),
            starts[slow_at].tolist(),
            newline[slow_at].tolist(),
            sealed[slow_at].tolist(),
            strict=True,
        ):
            n_fixes = len(self.fixes.utc)
            sample = _parse_line(
                data[begin : stop + 1],
                first_line + row,
                self.fixes,
                self.metadata,
                self.diagnostics,
                checked,
            )
            if sample is not None:
                slow_rows.append(row)
                slow_samples.append(sample)
            elif len(self.fixes.utc) > n_fixes:
                fix_rows.append(row)
        self.line_no += newline.size

        rows = fast
        if slow_samples:
            fast_part = (fast, counts, tick, has_tick)
            slow_part = (np.array(slow_rows, dtype=fast.dtype), *_sample_arrays(slow_samples))
            rows, counts, tick, has_tick = _in_row_order([fast_part, slow_part])
        fix_at = np.array(fix_rows, dtype=np.int64)
        self._to_spill(_spill_block, self.spill, counts, tick, has_tick, rows, fix_at, fixes_before)

    def finish(self, path: Path) -> Log:
        self._flush_pending()
        self._spilled()
        if self.line_no == 0:
            raise LogFormatError("the file is empty", path)
        fix_arrays = self.fixes.build()
        if len(fix_arrays) == 0:
            raise LogFormatError("no RMC fix in the log: GPS is required", path)
        if self.spill.n == 0:
            raise LogFormatError("no $PGACC accelerometer sample in the log", path)
        counts_per_g, forward_axis = _device_metadata(self.metadata, path)
        accel = self.spill.samples(fix_arrays.time_s)
        return Log(
            path=str(path),
            format=FORMAT_NAME,
            fixes=fix_arrays,
            accel=accel,
            counts_per_g=counts_per_g,
            forward_axis=forward_axis,
            metadata=self.metadata,
            diagnostics=tuple(self.diagnostics),
            lines_read=self.line_no,
        )


def _spill_append(
    spill: SampleSpill,
    counts: np.ndarray,
    tick: np.ndarray,
    has_tick: np.ndarray,
    epoch: np.ndarray,
) -> None:
    spill.append(counts, tick, epoch, int(has_tick.size - np.count_nonzero(has_tick)))


def _spill_block(
    spill: SampleSpill,
    counts: np.ndarray,
    tick: np.ndarray,
    has_tick: np.ndarray,
    rows: np.ndarray,
    fix_rows: np.ndarray,
    fixes_before: int,
) -> None:
    """A block's samples to the spill, each with its epoch: the fixes before its row."""
    _spill_append(spill, counts, tick, has_tick, fixes_before + np.searchsorted(fix_rows, rows))


def _read_blocks(
    handle: BinaryIO,
    state: _State,
    block_bytes: int,
    progress: Callable[[int, int], None] | None,
    total: int,
) -> None:
    """Feed the file to `state` in file order: blocks of whole lines, and the odd line.

    With two or more CPUs, the vectorised part of the blocks (`_prepare`) runs on
    worker threads, _AHEAD pieces ahead: numpy and pyarrow release the GIL, so the
    next blocks are parsed while this thread takes the per-line lines (pynmea2) of
    the current one, in order. Each block taken lets the next one be queued (a
    window of blocks taken whole left the workers idle at its end: the read of a
    day was 0.1 s slower).

    Each numpy call still takes the GIL to start, and this thread holds it while it
    runs pynmea2, so the workers would wait up to the 5 ms switch interval per
    call: while reading, the interval is 0.1 ms, and blocks are large (4 MB:
    fewer calls per byte). Measured on a day at 125 Hz, 2 CPUs: 5.1 s with
    256 KB blocks and 5 ms, 4.0 s with 4 MB and 0.1 ms.
    """
    pieces = _pieces(handle, block_bytes)
    if _WORKERS < 2:
        for kind, item in pieces:
            _apply(state, kind, item, None, progress, total)
        return
    pool = ThreadPoolExecutor(_WORKERS, thread_name_prefix="gpsg-native")
    try:
        with short_switch_interval():
            ahead: collections.deque[tuple[str, object, Future[_Prepared] | None]]
            ahead = collections.deque()
            for kind, item in pieces:
                job = pool.submit(_prepare, *item) if kind == "block" else None
                ahead.append((kind, item, job))
                if len(ahead) > _AHEAD:
                    _apply(state, *ahead.popleft(), progress, total)
            while ahead:
                _apply(state, *ahead.popleft(), progress, total)
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _apply(
    state: _State,
    kind: str,
    item: object,
    job: Future[_Prepared] | None,
    progress: Callable[[int, int], None] | None,
    total: int,
) -> None:
    if kind == "block":
        data, n_bytes = item
        state.block(data, _prepare(data, n_bytes) if job is None else job.result())
    elif kind == "overlong":
        state.overlong(item)
    elif kind == "line":
        state.line(item)
    elif progress is not None:  # "done"
        progress(item, total)


def _pieces(handle: BinaryIO, block_bytes: int) -> Iterator[tuple[str, object]]:
    """The file as ("block", (data, n_bytes)) of whole lines, ("overlong", length),
    ("line", raw) for a last line without its end, and ("done", bytes read so far).

    A line never splits across blocks. A line longer than MAX_LINE_BYTES is only
    measured, never held, so a file without line ends cannot fill the memory.
    """
    carry = b""  # the start of a line that continues in the next chunk
    skipping = -1  # bytes so far of an over-long line being skipped; -1: none
    done = 0
    while chunk := handle.read(block_bytes):
        done += len(chunk)
        if skipping >= 0:
            cut = chunk.find(b"\n")
            if cut < 0:
                skipping += len(chunk)
                chunk = b""
            else:
                yield "overlong", skipping + cut + 1
                skipping = -1
                chunk = chunk[cut + 1 :]
        if chunk:
            data = carry + chunk if carry else chunk
            last = data.rfind(b"\n")
            if last >= 0:
                yield "block", (data, last + 1)
            carry = data[last + 1 :]
            if len(carry) > MAX_LINE_BYTES:
                skipping, carry = len(carry), b""
        yield "done", done
    if skipping >= 0:
        yield "overlong", skipping
    elif carry:
        yield "line", carry  # the last line, cut short of its line end


_Prepared = tuple[
    np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray
]


def _prepare(data: bytes, n_bytes: int) -> _Prepared:
    """A block's line starts and ends, and its plain `$PGACC` lines parsed (any thread)."""
    buf = np.frombuffer(data, dtype=np.uint8, count=n_bytes)
    newline = np.flatnonzero(buf == _NL)
    starts = np.empty_like(newline)
    starts[:1] = 0
    starts[1:] = newline[:-1] + 1
    return (starts, newline, *_fast_pgacc(data, buf, starts, newline))


def _fast_pgacc(
    data: bytes, buf: np.ndarray, starts: np.ndarray, newline: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The `$PGACC` lines of a block that need no per-line parse, parsed at once.

    A line qualifies when it is `$PGACC,` + three or four fields + `*hh` with the
    right checksum, then `\\n` or `\\r\\n`, and pyarrow's CSV reader takes each
    field as an int64 the way Python's int() would (a second `*` would sit in a
    field, whose number pyarrow then refuses). Returns the rows of those lines in
    the block, their counts (m, 3) float64, ticks (m,) int64 and whether each had
    a tick (m,) bool; and for every line of the block whether it is a sentence
    `$...*hh` whose checksum is verified here ("sealed").

    numpy checks the line's fixed parts through 8-byte words and its checksum in
    one `reduceat` over the block; the fields are pyarrow's. All the lines go to
    pyarrow as one batch with as many fields as the first has; only when it
    refuses them are the commas of every line counted, and the lines read in a
    batch per count (`_csv_fields`). Counting them first cost ~10% of the pass.
    """
    none = np.zeros(0, dtype=np.int64)
    if buf.size < _FAST_MIN_LINE + 1:
        return none, np.zeros((0, 3)), none, np.zeros(0, dtype=bool), np.zeros(starts.size, bool)
    words = _words(buf)
    last_word = words.size - 1
    end = newline - ((newline > starts) & (buf[np.maximum(newline - 1, 0)] == _CR))
    length = end - starts  # text without "\\r\\n"
    ok = (length >= _FAST_MIN_LINE) & (length <= FAST_MAX_LINE)
    ok &= (words[np.minimum(starts, last_word)] & _LOW7) == _PREFIX_WORD
    tail = words[np.clip(end - 8, 0, last_word)] >> np.uint64(40)  # "*", then 2 hex digits
    hex_hi = _HEX_VALUE[((tail >> np.uint64(8)) & np.uint64(0xFF)).astype(np.uint8)]
    hex_lo = _HEX_VALUE[(tail >> np.uint64(16)).astype(np.uint8)]
    # checksum: XOR of the bytes between "$" and "*". One reduceat over whole lines, line
    # ends included, then the bytes around those taken out again: "$", "*hh", "\r\n"
    xor = np.bitwise_xor.reduceat(buf, starts)
    xor ^= (tail ^ (tail >> np.uint64(8)) ^ (tail >> np.uint64(16))).astype(np.uint8)
    xor ^= (end < newline).view(np.uint8) * np.uint8(_CR)
    xor ^= np.uint8(_DOLLAR ^ _NL)
    # any sentence "$...*hh" whose checksum is right: pynmea2 need not check it again
    # (see _parse_sentence)
    sealed = (tail & np.uint64(0xFF)) == _STAR
    sealed &= ((hex_hi | hex_lo) < 16) & (xor == ((hex_hi << np.uint8(4)) | hex_lo))
    sealed &= (length >= 5) & (buf[starts] == _DOLLAR)
    ok &= sealed
    ok &= ~_lines_with(data, buf, newline, _HEX_X)  # pyarrow reads "0x1f" as 31; int() refuses it
    rows = np.flatnonzero(ok)
    if not rows.size:
        return none, np.zeros((0, 3)), none, np.zeros(0, dtype=bool), sealed

    # the lines as CSV rows "$PGACC,x,y,z[,tick],hh": their checksum's "*" made a comma
    text = buf.copy()
    text[end[rows] - 3] = _COMMA
    view = memoryview(text)
    # as many fields as the first line has, tried on all at once: in a log they rarely differ
    n_fields = data.count(b",", int(starts[rows[0]]), int(end[rows[0]]))
    if n_fields in _CSV_OPTIONS:
        whole = _csv_table(view, starts, newline, rows, n_fields)
        if whole is not None:
            return (rows, *_csv_columns(whole, n_fields), np.full(rows.size, n_fields == 4), sealed)
    # commas per line (uint8 wraps, but only on lines far longer than any taken)
    commas = np.add.reduceat((buf == _COMMA).view(np.uint8), starts, dtype=np.uint8)
    parts = []
    for n_fields in (4, 3):  # with a tick, without
        these = rows[commas[rows] == n_fields]
        if these.size:
            these, counts, tick = _csv_fields(view, starts, newline, these, n_fields)
            parts.append((these, counts, tick, np.full(these.size, n_fields == 4)))
    if not parts:
        return none, np.zeros((0, 3)), none, np.zeros(0, dtype=bool), sealed
    return (*_in_row_order(parts), sealed)  # both kinds in one block: in file order again


def _sample_arrays(
    samples: list[tuple[int, int, int, int | None]],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-line samples (x, y, z, tick or None) as counts (m, 3) float64, tick (m,) int64
    (0 for none) and whether each had a tick (m,) bool."""
    counts = np.array([s[:3] for s in samples], dtype=np.float64).reshape(-1, 3)
    tick = np.array([0 if s[3] is None else s[3] for s in samples], dtype=np.int64)
    has_tick = np.array([s[3] is not None for s in samples], dtype=bool)
    return counts, tick, has_tick


def _in_row_order(
    parts: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(rows, counts, tick, has_tick) of several sets of a block's samples, joined by row."""
    rows, counts, tick, has_tick = (np.concatenate(column) for column in zip(*parts, strict=True))
    if len(parts) > 1:
        order = np.argsort(rows, kind="stable")
        rows, counts, tick, has_tick = rows[order], counts[order], tick[order], has_tick[order]
    return rows, counts, tick, has_tick


def _lines_with(
    data: bytes, buf: np.ndarray, newline: np.ndarray, byte_values: bytes
) -> np.ndarray:
    """For each line of `buf` (the start of `data`), whether it holds any of these bytes.

    Cheap when the block holds none: a byte search, no pass of numpy.
    """
    found = np.zeros(newline.size, dtype=bool)
    if all(data.find(b, 0, buf.size) < 0 for b in byte_values):
        return found
    hit = np.zeros(buf.size, dtype=bool)
    for b in byte_values:
        hit |= buf == b
    found[np.searchsorted(newline, np.flatnonzero(hit))] = True
    return found


def _csv_fields(
    text: memoryview, starts: np.ndarray, newline: np.ndarray, rows: np.ndarray, n_fields: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The integer fields of the CSV lines `rows` of `text` (`n_fields` a line), by pyarrow.

    Returns (the rows it read, their counts (m, 3) float64, their ticks (m,) int64,
    0 without). pyarrow refuses a whole batch for one field that is no int64 (or a
    stray "\\r"); the batch is then halved until the refused lines are alone, and
    those are left out: the per-line path gives them their diagnostics.
    """
    table = _csv_table(text, starts, newline, rows, n_fields)
    if table is not None:
        return rows, *_csv_columns(table, n_fields)
    if rows.size <= _CSV_ALONE:
        return rows[:0], np.zeros((0, 3)), np.zeros(0, dtype=np.int64)
    halves = np.split(rows, [rows.size // 2])
    low, high = (_csv_fields(text, starts, newline, half, n_fields) for half in halves)
    return tuple(np.concatenate(pair) for pair in zip(low, high, strict=True))


def _csv_table(
    text: memoryview, starts: np.ndarray, newline: np.ndarray, rows: np.ndarray, n_fields: int
) -> pa.Table | None:
    """pyarrow's table of the CSV lines `rows` of `text`, or None where it refuses any."""
    breaks = np.flatnonzero(np.diff(rows) != 1)  # runs of consecutive lines: one slice each
    firsts = starts[rows[np.concatenate(([0], breaks + 1))]].tolist()
    stops = (newline[rows[np.concatenate((breaks, [rows.size - 1]))]] + 1).tolist()
    lines = b"".join(map(text.__getitem__, map(slice, firsts, stops)))
    read_options, convert_options = _CSV_OPTIONS[n_fields]
    try:
        table = pa_csv.read_csv(
            pa.py_buffer(lines),
            read_options=read_options,
            parse_options=_CSV_PARSE,
            convert_options=convert_options,
        )
    except pa.ArrowInvalid:
        return None
    return table if table.num_rows == rows.size else None  # else a line read as two rows


def _csv_columns(table: pa.Table, n_fields: int) -> tuple[np.ndarray, np.ndarray]:
    """Counts (m, 3) float64 and ticks (m,) int64 (0 without) of a table of `_csv_table`."""
    counts = np.empty((table.num_rows, 3))
    for axis in range(3):
        counts[:, axis] = table.column(axis).to_numpy()  # int64 -> float64, as float(int)
    tick = table.column(3).to_numpy() if n_fields == 4 else np.zeros(table.num_rows, np.int64)
    return counts, tick


def _csv_options(n_fields: int) -> tuple[pa_csv.ReadOptions, pa_csv.ConvertOptions]:
    """Rows "$PGACC,f0,...,hh": only the fields are converted, as int64 or an error.

    One thread (the reader's workers are the threads) and one chunk per batch.
    """
    names = ["name", *(f"field{i}" for i in range(n_fields)), "checksum"]
    fields = names[1:-1]
    return (
        pa_csv.ReadOptions(column_names=names, use_threads=False, block_size=1 << 30),
        pa_csv.ConvertOptions(
            column_types=dict.fromkeys(fields, pa.int64()),
            include_columns=fields,
            null_values=[],  # an empty field is no number
            strings_can_be_null=False,
        ),
    )


_CSV_OPTIONS = {n: _csv_options(n) for n in (3, 4)}
_CSV_PARSE = pa_csv.ParseOptions(
    delimiter=",", quote_char=False, double_quote=False, escape_char=False, ignore_empty_lines=False
)
_CSV_ALONE = 64  # lines a refused batch is split down to before they go to the per-line path
_HEX_X = b"xX"


def _words(buf: np.ndarray) -> np.ndarray:
    """words[i] = the 8 bytes buf[i : i+8] as one little-endian uint64 (a view, no copy)."""
    return np.ndarray(shape=(buf.size - 7,), dtype="<u8", buffer=buf, strides=(1,))


def _parse_line(
    raw: bytes,
    line_no: int,
    fixes: _FixBuilder,
    metadata: dict[str, str],
    diagnostics: list[Diagnostic],
    sealed: bool = False,
) -> tuple[int, int, int, int | None] | None:
    """One line by pynmea2: a fix, metadata or a diagnostic is recorded; a sample is returned.

    `sealed`: the block pass found the line to be `$...*hh` with its checksum right,
    so pynmea2 may get it without the `*hh` (see `_parse_sentence`).
    """
    if len(raw) > MAX_LINE_BYTES:
        diagnostics.append(Diagnostic(line_no, f"line of {len(raw)} bytes is too long"))
        return None
    if b"\x00" in raw:
        diagnostics.append(Diagnostic(line_no, "NUL bytes in line"))
        return None
    try:
        text = raw.decode("ascii").strip()
    except UnicodeDecodeError:
        diagnostics.append(Diagnostic(line_no, "non-ASCII bytes in line"))
        return None
    if not text:
        return None
    if text.startswith("#"):
        match = _METADATA_RE.match(text)
        if match:
            metadata[match.group(1).lower()] = match.group(2)
        return None
    if not text.startswith("$"):
        diagnostics.append(Diagnostic(line_no, "not an NMEA sentence or comment"))
        return None
    try:
        msg = _parse_sentence(text, sealed)
    except pynmea2.ChecksumError as exc:
        diagnostics.append(Diagnostic(line_no, _checksum_reason(exc, text)))
        return None
    except pynmea2.SentenceTypeError:
        return None  # a well-formed sentence we do not use (GSV, GSA, ...)
    except (pynmea2.ParseError, ValueError) as exc:
        diagnostics.append(Diagnostic(line_no, f"unparsable sentence ({exc.args[0]})"))
        return None
    if isinstance(msg, sentences.GACC):
        sample, reason = _sample(msg)
        if reason:
            diagnostics.append(Diagnostic(line_no, reason))
        return sample
    if isinstance(msg, pynmea2.RMC):
        reason = fixes.add(msg, line_no)
        if reason:
            diagnostics.append(Diagnostic(line_no, reason))
    elif isinstance(msg, pynmea2.GGA):
        fixes.add_altitude(msg)
    return None


def _parse_sentence(text: str, sealed: bool) -> pynmea2.NMEASentence:
    """pynmea2.parse(text, check=True); a sealed sentence goes without its `*hh`.

    pynmea2 then does not check the checksum again (~2.5 us of its ~6 us a
    sentence), and the result is the same, provided that the `*` of the checksum
    is the only one: "$A,b*12*34" fails whole, but "$A,b*12" would parse. A
    sentence pynmea2 cannot parse is asked again whole: its error quotes the line.
    """
    if sealed and text.count("*") == 1:
        try:
            return pynmea2.parse(text[:-3], check=False)
        except pynmea2.SentenceTypeError:
            raise
        except (pynmea2.ParseError, ValueError):
            pass
    return pynmea2.parse(text, check=True)


def _checksum_reason(exc: pynmea2.ChecksumError, text: str) -> str:
    if "missing" in str(exc.args[0]):
        return "sentence has no checksum"
    return f"bad checksum ({exc.args[0]})"


def _sample(msg: sentences.GACC) -> tuple[tuple[int, int, int, int | None] | None, str | None]:
    """(x, y, z, tick or None) of a GACC sentence, or the reason it cannot be used."""
    values = (msg.x_counts, msg.y_counts, msg.z_counts)
    if len(msg.data) < 4 or not all(isinstance(v, int) for v in values):
        return None, "$PGACC needs three integer counts"
    tick = msg.tick_ms if len(msg.data) > 4 else None
    if tick is not None and not isinstance(tick, int):
        return None, "$PGACC tick is not an integer"
    if tick is not None and not _INT64_MIN <= tick <= _INT64_MAX:
        tick = None  # no int64 tick: the log's samples are then spread over their epochs
    try:
        [float(v) for v in values]
    except OverflowError:
        return None, "$PGACC counts are out of range"
    return (*values, tick), None


def _device_metadata(metadata: dict[str, str], path: Path) -> tuple[float, str]:
    try:
        counts_per_g = float(metadata.get("counts_per_g", "64"))
        if not (counts_per_g > 0 and math.isfinite(counts_per_g)):
            raise ValueError
    except ValueError:
        raise LogFormatError(
            f"metadata counts_per_g={metadata['counts_per_g']!r} is not a positive number", path
        ) from None
    forward_axis = metadata.get("forward_axis", "+x")
    try:
        parse_axis(forward_axis)
    except ValueError as exc:
        raise LogFormatError(f"metadata {exc}", path) from None
    return counts_per_g, forward_axis
