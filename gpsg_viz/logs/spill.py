"""Raw samples kept on disk, not in memory: a day at 125 Hz is 10.8 M of them.

The native reader appends each block of parsed samples to a `SampleSpill`, an
unlinked temporary file in the temporary folder (`$TMPDIR`; gone with the
process, whatever way it ends), and keeps only what places the samples in
time: one entry per epoch. `SpilledSamples` reads them back in blocks, with
their times, for the method and the recording; its array attributes
(`counts`, `time_s`, ...) read what they need of the whole file into one array
each, remembered while a caller holds it.
Memory then grows with the epochs (1 Hz), not with the samples.
"""

from __future__ import annotations

import os
import tempfile
import weakref
from collections.abc import Callable, Iterator
from typing import NamedTuple

import numpy as np

from gpsg_viz.errors import GpsgError
from gpsg_viz.logs.assemble import EpochMap
from gpsg_viz.logs.model import SAMPLE_BLOCK_ROWS, AccelSamples, SampleBlock

MAX_TICK_OUTSIDE_S = 3600.0  # device ticks placing samples further outside the fixes are broken
_TICK_BYTES = 8  # int64 a sample; then the counts: 3 x int32 where they are such, else float64


class SampleClock:
    """Where each sample sits on the fixes' timeline (METHOD.md section 9).

    With device ticks, the tick clock is shifted so that the last sample of each
    epoch lands on its fix (median over epochs, robust to a late sample). Without
    ticks (or with ticks that run backwards, or that reach hours beyond the
    fixes: a broken clock), the samples of epoch k are spread evenly over
    (t_(k-1), t_k]. Built from one entry per run of samples of the same epoch.
    """

    def __init__(
        self,
        fix_time_s: np.ndarray,
        run_epoch: np.ndarray,
        run_first: np.ndarray,
        run_size: np.ndarray,
        run_last_tick: np.ndarray | None,
        tick_range: tuple[int, int] | None,
    ):
        n_fixes = fix_time_s.shape[0]
        self.offset_s: float | None = None
        if run_last_tick is not None and tick_range is not None and run_epoch.size:
            inside = run_epoch < n_fixes
            if np.any(inside):
                offset_s = np.median(fix_time_s[run_epoch[inside]] - run_last_tick[inside] / 1000.0)
                first_s = tick_range[0] / 1000.0 + offset_s
                last_s = tick_range[1] / 1000.0 + offset_s
                span_s = fix_time_s[-1] - fix_time_s[0]
                if first_s >= fix_time_s[0] - MAX_TICK_OUTSIDE_S and (
                    last_s <= fix_time_s[0] + span_s + MAX_TICK_OUTSIDE_S
                ):
                    self.offset_s = offset_s
        period_s = float(np.median(np.diff(fix_time_s))) if n_fixes > 1 else 1.0
        self._ends = np.append(fix_time_s, fix_time_s[-1] + period_s)
        self._starts = np.concatenate(([fix_time_s[0] - period_s], self._ends[:-1]))
        self._run_first = run_first
        self._run_size = run_size

    @property
    def uses_ticks(self) -> bool:
        return self.offset_s is not None

    def times(self, start: int, epoch: np.ndarray, tick: np.ndarray | None) -> np.ndarray:
        """Times of the samples start, start+1, ... with these epochs and ticks."""
        if self.offset_s is not None and tick is not None:
            time_s = np.divide(tick, 1000.0)
            time_s += self.offset_s
            return time_s
        index = np.arange(start, start + epoch.shape[0])
        run = np.searchsorted(self._run_first, index, side="right") - 1
        position = index - self._run_first[run]
        starts, ends = self._starts[epoch], self._ends[epoch]
        return starts + (position + 1) / self._run_size[run] * (ends - starts)


class SampleSpill:
    """Samples appended in file order to an unlinked temporary file, and their epoch runs.

    A chunk holds its ticks (int64), then its counts: as int32 when every count
    of the chunk is one (a native log's are), else as float64. Epochs are not
    written: the runs of equal epochs, kept in memory, give them back. A day at
    125 Hz is 216 MB on disk instead of 432 MB, written once and read twice
    (by the method, then by the recording).
    """

    def __init__(self) -> None:
        try:
            # closed when the samples are garbage-collected; unlinked from the start
            self._file = tempfile.TemporaryFile(prefix="gpsg-viz-samples-")  # noqa: SIM115
        except OSError as exc:
            raise _no_room(exc) from None
        self.n = 0
        self.missing_ticks = 0
        self._chunks: list[_Chunk] = []
        self._bytes = 0  # written so far
        self._run_epoch: list[np.ndarray] = []  # per block: epoch of each run starting there
        self._run_first: list[np.ndarray] = []  # ... and the index of its first sample
        self._closed_tick: list[np.ndarray] = []  # last tick of each run, once it has ended
        self._open_tick: int | None = None  # last tick so far of the run still going on
        self._last_epoch = -1
        self._tick_range: list[int] = []  # first and last tick
        self._ticks_rise = True

    def append(self, counts: np.ndarray, tick: np.ndarray, epoch: np.ndarray, missing: int) -> None:
        """The next samples in file order (`missing` of them had no tick: theirs are 0)."""
        m = counts.shape[0]
        if m == 0:
            return
        counts = np.ascontiguousarray(counts, dtype=np.float64)
        with np.errstate(invalid="ignore"):  # NaN, fractions, beyond int32: caught below
            whole = counts.astype(np.int32)
        # int32 only where it gives the same float64 back, bit for bit (-0.0 too)
        compact = bool(
            np.array_equal(whole.astype(np.float64).view(np.int64), counts.view(np.int64))
        )
        parts = (
            np.ascontiguousarray(tick, dtype=np.int64),
            whole if compact else counts,
        )
        try:
            for part in parts:
                self._file.write(part.data)
        except OSError as exc:
            raise _no_room(exc) from None
        self._chunks.append(_Chunk(self.n, m, self._bytes, compact))
        self._bytes += sum(part.nbytes for part in parts)
        self.missing_ticks += missing
        starts = np.flatnonzero(np.diff(epoch, prepend=self._last_epoch) != 0)  # runs begun here
        if starts.size:
            closed = tick[starts[1:] - 1]  # runs begun and ended in this block
            if self._open_tick is not None:  # the run going on ends before starts[0]
                going_on = tick[starts[0] - 1] if starts[0] > 0 else self._open_tick
                closed = np.concatenate(([going_on], closed))
            self._closed_tick.append(closed)
            self._run_epoch.append(epoch[starts])
            self._run_first.append(self.n + starts)
        self._open_tick = int(tick[-1])
        rises = bool(np.all(tick[1:] >= tick[:-1]))
        if not self._tick_range:
            self._tick_range = [int(tick[0]), int(tick[-1])]
        elif tick[0] < self._tick_range[1]:
            rises = False
        self._ticks_rise = self._ticks_rise and rises
        self._tick_range[1] = int(tick[-1])
        self._last_epoch = int(epoch[-1])
        self.n += m

    def close(self) -> None:
        """Drop the file (for a read that failed: no samples will be made of it)."""
        self._file.close()

    def samples(
        self,
        fix_time_s: np.ndarray,
        epochs: EpochMap | None = None,
        renumber: np.ndarray | None = None,
    ) -> SpilledSamples:
        """The samples written so far, placed on the timeline of these fixes (the log's own).

        `renumber[k]` is the epoch that the samples appended with epoch k take: the
        reader refused fixes after reading them (native/fixes.py), and the samples
        of a refused fix join the next fix kept. `epochs` then moves them into the
        epochs of the fixes that fill GPS gaps (assemble.py).
        """
        try:
            self._file.flush()
        except OSError as exc:
            raise _no_room(exc) from None
        run_epoch = _joined(self._run_epoch)
        run_first = _joined(self._run_first)
        has_ticks = self.missing_ticks == 0 and self.n > 0
        last_tick = None
        if has_ticks and self._ticks_rise:
            last_tick = _joined([*self._closed_tick, np.array([self._open_tick])])
        if renumber is not None and run_epoch.size:
            run_epoch = renumber[run_epoch]
            first_of_run = np.concatenate(([True], run_epoch[1:] != run_epoch[:-1]))
            run_epoch, run_first = run_epoch[first_of_run], run_first[first_of_run]
            if last_tick is not None:  # a run joined to the next ends where the next does
                last_tick = last_tick[np.append(first_of_run[1:], True)]
        run_size = np.diff(np.append(run_first, self.n))
        clock = SampleClock(
            fix_time_s,
            run_epoch,
            run_first,
            run_size,
            last_tick,
            tuple(self._tick_range) if last_tick is not None else None,
        )
        return SpilledSamples(
            self._file, self._chunks, clock, run_epoch, run_first, has_ticks, epochs
        )


class _Chunk(NamedTuple):
    """Where one append's samples are in the file."""

    first: int  # index of its first sample
    size: int  # samples
    offset: int  # bytes before it
    compact: bool  # counts as int32 (else float64)


def _no_room(exc: OSError) -> GpsgError:
    folder = tempfile.gettempdir()
    return GpsgError(
        f"cannot keep the samples in the temporary folder {folder!r} ({exc.strerror}); "
        "set TMPDIR to a folder with room (20 bytes a sample; 32 where counts are not integers)"
    )


def _counts(chunk: _Chunk, data: bytes) -> np.ndarray:
    """The (m, 3) float64 counts of one chunk from their bytes."""
    dtype = np.int32 if chunk.compact else np.float64
    return np.frombuffer(data, dtype=dtype).reshape(chunk.size, 3).astype(np.float64)


def _joined(parts: list[np.ndarray]) -> np.ndarray:
    return np.concatenate(parts) if parts else np.zeros(0, dtype=np.int64)


class SpilledSamples:
    """Raw samples on disk, read back in blocks (see the module docstring).

    Quacks like `AccelSamples`; pickles as one (the arrays then travel in full).
    """

    def __init__(
        self,
        file,
        chunks: list[_Chunk],
        clock: SampleClock,
        run_epoch: np.ndarray,
        run_first: np.ndarray,
        has_ticks: bool,
        epoch_map: EpochMap | None = None,
    ):
        self._file = file
        self._chunks = chunks
        self._n = sum(chunk.size for chunk in chunks)
        self.clock = clock
        self._run_epoch = run_epoch
        self._run_first = run_first
        self._has_ticks = has_ticks
        self._epoch_map = epoch_map
        self._arrays: dict[str, weakref.ref[np.ndarray]] = {}  # see the array attributes
        weakref.finalize(self, file.close)  # the file goes with the samples

    def __len__(self) -> int:
        return self._n

    def _read(self, chunk: _Chunk, ticks: bool, counts: bool) -> tuple[bytes, bytes]:
        """The tick bytes and the count bytes of one chunk, each only when asked for."""
        m = chunk.size
        counts_bytes = 3 * m * (4 if chunk.compact else 8)
        tick_bytes = m * _TICK_BYTES
        if ticks and counts:
            data = self._pread(tick_bytes + counts_bytes, chunk.offset)
            return data[:tick_bytes], data[tick_bytes:]
        if ticks:
            return self._pread(tick_bytes, chunk.offset), b""
        return b"", self._pread(counts_bytes, chunk.offset + tick_bytes) if counts else b""

    def _pread(self, size: int, offset: int) -> bytes:
        data = os.pread(self._file.fileno(), size, offset)
        if len(data) != size:
            raise GpsgError("the temporary file of the samples was cut short")
        return data

    def _chunk(self, chunk: _Chunk) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(counts float64, time_s, epoch, tick) of one chunk (the ticks a read-only view)."""
        tick_data, counts_data = self._read(chunk, ticks=True, counts=True)
        tick = np.frombuffer(tick_data, dtype=np.int64)
        epoch, time_s = self._placed(chunk, tick)
        return _counts(chunk, counts_data), time_s, epoch, tick

    def _placed(self, chunk: _Chunk, tick: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """(epoch, time_s) of one chunk's samples, from its ticks (read when None)."""
        if tick is None and self._has_ticks:
            tick = np.frombuffer(self._read(chunk, ticks=True, counts=False)[0], dtype=np.int64)
        epoch = self._epochs(chunk.first, chunk.size)
        time_s = self.clock.times(chunk.first, epoch, tick if self._has_ticks else None)
        if self._epoch_map is not None:
            epoch = self._epoch_map.apply(epoch, time_s)
        return epoch, time_s

    def _epochs(self, first: int, m: int) -> np.ndarray:
        """Epochs of the samples first .. first+m-1, from the runs of equal epochs."""
        lo = int(np.searchsorted(self._run_first, first, side="right")) - 1
        hi = int(np.searchsorted(self._run_first, first + m, side="left"))
        bounds = np.clip(np.append(self._run_first[lo:hi], self._n), first, first + m)
        return np.repeat(self._run_epoch[lo:hi], np.diff(bounds))

    def blocks(self, rows: int = SAMPLE_BLOCK_ROWS) -> Iterator[SampleBlock]:
        """The samples in file (= time) order, at most `rows` at a time, with their times."""
        for chunk in self._chunks:
            counts, time_s, epoch, _ = self._chunk(chunk)
            first, m = chunk.first, chunk.size
            for lo in range(0, m, rows):
                hi = min(m, lo + rows)
                yield SampleBlock(first + lo, counts[lo:hi], time_s[lo:hi], epoch[lo:hi])

    def in_memory(self) -> AccelSamples:
        """All samples as arrays (tests, small logs, pickling): see the array attributes."""
        return AccelSamples(self.counts, self.time_s, self.epoch, self.tick_ms)

    # The array attributes of AccelSamples. Each reads only what it needs from the file
    # into one array. The array is remembered as long as a caller holds it (a weak
    # reference), so asking again is free while it is in use, and the samples are never
    # in memory twice nor kept once nobody uses them. The method and the recording read
    # blocks(); `counts` and `time_s` serve `--forward auto` and `info`.
    @property
    def counts(self) -> np.ndarray:
        return self._cached("counts", self._all_counts)

    @property
    def time_s(self) -> np.ndarray:
        return self._cached("time_s", lambda: self._all_placed()[1])

    @property
    def epoch(self) -> np.ndarray:
        if self._epoch_map is not None:  # the filled epochs depend on the times
            return self._cached("epoch", lambda: self._all_placed()[0])
        return self._cached("epoch", lambda: self._epochs(0, self._n))

    @property
    def tick_ms(self) -> np.ndarray | None:
        if not self._has_ticks:
            return None
        return self._cached("tick_ms", self._all_ticks)

    def _cached(self, name: str, read: Callable[[], np.ndarray]) -> np.ndarray:
        ref = self._arrays.get(name)
        array = None if ref is None else ref()
        if array is None:
            array = read()
            self._arrays[name] = weakref.ref(array)
        return array

    def _all_counts(self) -> np.ndarray:
        out = np.empty((self._n, 3))
        for chunk in self._chunks:
            data = self._read(chunk, ticks=False, counts=True)[1]
            out[chunk.first : chunk.first + chunk.size] = _counts(chunk, data)
        return out

    def _all_ticks(self) -> np.ndarray:
        out = np.empty(self._n, dtype=np.int64)
        for chunk in self._chunks:
            data = self._read(chunk, ticks=True, counts=False)[0]
            out[chunk.first : chunk.first + chunk.size] = np.frombuffer(data, dtype=np.int64)
        return out

    def _all_placed(self) -> tuple[np.ndarray, np.ndarray]:
        epoch, time_s = np.empty(self._n, dtype=np.int64), np.empty(self._n)
        for chunk in self._chunks:
            part = slice(chunk.first, chunk.first + chunk.size)
            epoch[part], time_s[part] = self._placed(chunk, None)
        return epoch, time_s

    def __reduce__(self):
        samples = self.in_memory()
        return (AccelSamples, (samples.counts, samples.time_s, samples.epoch, samples.tick_ms))
