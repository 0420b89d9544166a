"""The native reader's pipeline: the file in blocks, worker threads, and the spill writer.

The file is read in binary blocks of whole lines (BLOCK_BYTES). With two or more
CPUs, the block pass (fast.py) of the next blocks runs on worker threads while
this thread takes, in file order, the lines it left to the per-line parser
(spec.py), and the samples go to the spill (spill.py) on a writer thread of
their own. Memory stays bounded: a few blocks of text at a time, and the samples
on disk, so what the reader keeps grows with the fixes, not with the samples.

Each numpy call of the workers still takes the GIL to start, and this thread
holds it while it runs pynmea2: the workers gain from a short switch interval,
which is the entry point's to set for the whole command (a library call changes
nothing process-wide).
"""

from __future__ import annotations

import collections
import os
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from typing import BinaryIO

import numpy as np

from gpsg_viz.logs.model import Diagnostic
from gpsg_viz.logs.native.fast import Prepared, in_row_order, prepare
from gpsg_viz.logs.native.fixes import FixBuilder
from gpsg_viz.logs.native.spec import (
    MAX_LINE_BYTES,
    Sample,
    accel_limit,
    beyond_range,
    parse_line,
)
from gpsg_viz.logs.spill import SampleSpill

BLOCK_BYTES = 4 << 20  # bytes read per block: ~160k lines of 125 Hz log (see _read_blocks)
WORKERS = min(2, os.cpu_count() or 1)  # threads for the blocks' vectorised part
_AHEAD = 8  # pieces queued for the workers: ~4 blocks (16 MB of text) and their progress marks
_PENDING_FLUSH = 1 << 16  # per-line samples gathered before they join the arrays
_SPILL_QUEUE = 2  # blocks of samples waiting for the spill's writer thread, at most


def read(
    handle: BinaryIO,
    *,
    fast: bool = True,
    block_bytes: int = BLOCK_BYTES,
    progress: Callable[[int, int], None] | None = None,
) -> ReadState:
    """Every line of `handle` through the reader, in file order; `fast=False`: per line only.

    `progress(bytes_done, bytes_total)` is called after every block. On an error
    the spill is dropped and the threads are stopped before it is raised.
    """
    total = os.fstat(handle.fileno()).st_size
    state = ReadState(spill_thread=fast and WORKERS > 1)
    try:
        if fast:
            _read_blocks(handle, state, max(1, int(block_bytes)), progress, total)
        else:
            for raw in handle:
                state.line(raw)
            if progress is not None:
                progress(total, total)
        state.close()
    except BaseException:
        state.abandon()
        raise
    return state


class ReadState:
    """What the reader has gathered so far, in file order: fixes, samples, metadata, diagnostics.

    A sample's epoch is the number of fixes accepted before it (METHOD.md section 9).
    """

    def __init__(self, spill_thread: bool = False) -> None:
        self.fixes = FixBuilder()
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
        self._pending: list[Sample] = []
        self._pending_epoch: list[int] = []

    def line(self, raw: bytes) -> None:
        """One line through the per-line path (pynmea2), in file order."""
        self.line_no += 1
        sample = parse_line(raw, self.line_no, self.fixes, self.metadata, self.diagnostics)
        if sample is not None:
            self._pending.append(sample)
            self._pending_epoch.append(len(self.fixes))
            if len(self._pending) >= _PENDING_FLUSH:
                self._flush_pending()

    def overlong(self, length: int) -> None:
        """A line too long to keep, of which only the length was counted."""
        self.line_no += 1
        self.diagnostics.append(Diagnostic(self.line_no, f"line of {length} bytes is too long"))

    def _flush_pending(self) -> None:
        if not self._pending:
            return
        counts, tick, has_tick = sample_arrays(self._pending)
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

    def block(self, data: bytes, prepared: Prepared) -> None:
        """Every line of a block of whole lines, in order, its plain `$PGACC` and RMC lines
        already parsed."""
        self._flush_pending()
        starts, newline, fast, counts, tick, has_tick, sealed, rmc = prepared

        first_line = self.line_no + 1
        fixes_before = len(self.fixes)
        fix_rows: list[int] = []
        slow_rows: list[int] = []
        slow_samples: list[Sample] = []
        slow = np.ones(newline.size, dtype=bool)
        slow[fast] = False
        slow[rmc.rows] = False
        slow &= newline > starts  # a bare "\\n" is an empty line: counted, nothing to read
        slow_at = np.flatnonzero(slow)
        # the block pass's fixes go in before each line of the per-line path that follows
        # them: that line may be an RMC, or a GGA that gives the last fix its altitude
        rmc_before = np.searchsorted(rmc.rows, slow_at)
        rmc_added = 0
        # the counts_per_g in force at each row: it changes only at a metadata line
        per_g_text = self.metadata.get("counts_per_g")
        per_g_rows: list[int] = []
        per_g_texts = [per_g_text]
        for row, begin, stop, checked, rmc_upto in zip(
            slow_at.tolist(),
            starts[slow_at].tolist(),
            newline[slow_at].tolist(),
            sealed[slow_at].tolist(),
            rmc_before.tolist(),
            strict=True,
        ):
            if rmc_upto > rmc_added:
                self.fixes.add_parsed(rmc, rmc_added, rmc_upto, first_line)
                rmc_added = rmc_upto
            n_fixes = len(self.fixes)
            sample = parse_line(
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
            elif len(self.fixes) > n_fixes:
                fix_rows.append(row)
            elif self.metadata.get("counts_per_g") is not per_g_text:
                per_g_text = self.metadata.get("counts_per_g")
                per_g_rows.append(row)
                per_g_texts.append(per_g_text)
        self.fixes.add_parsed(rmc, rmc_added, rmc.rows.size, first_line)
        self.line_no += newline.size
        fast, counts, tick, has_tick = self._in_range(
            first_line, fast, counts, tick, has_tick, per_g_rows, per_g_texts
        )

        rows = fast
        if slow_samples:
            fast_part = (fast, counts, tick, has_tick)
            slow_part = (np.array(slow_rows, dtype=fast.dtype), *sample_arrays(slow_samples))
            rows, counts, tick, has_tick = in_row_order([fast_part, slow_part])
        fix_at = np.array(fix_rows, dtype=np.int64)
        if rmc.rows.size:  # the rows of every fix of the block, in order
            fix_at = np.sort(np.concatenate((fix_at, rmc.rows)))
        self._to_spill(_spill_block, self.spill, counts, tick, has_tick, rows, fix_at, fixes_before)

    def _in_range(
        self,
        first_line: int,
        rows: np.ndarray,
        counts: np.ndarray,
        tick: np.ndarray,
        has_tick: np.ndarray,
        per_g_rows: list[int],
        per_g_texts: list[str | None],
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The block pass's samples without those beyond 100 g, which become Diagnostics.

        As the per-line parser judges them (spec.accel_limit): at the counts_per_g
        declared before each row, `per_g_texts[j]` from row `per_g_rows[j - 1]` on.
        """
        if not rows.size:
            return rows, counts, tick, has_tick
        limits = np.array([accel_limit(text) for text in per_g_texts])
        biggest = np.abs(counts).max(axis=1)
        which = np.searchsorted(np.asarray(per_g_rows, dtype=np.int64), rows, side="right")
        beyond = biggest > limits[which, 0]
        if not beyond.any():
            return rows, counts, tick, has_tick
        for i in np.flatnonzero(beyond).tolist():
            reason = beyond_range(float(biggest[i]), float(limits[which[i], 1]))
            self.diagnostics.append(Diagnostic(first_line + int(rows[i]), reason))
        kept = ~beyond
        return rows[kept], counts[kept], tick[kept], has_tick[kept]

    def close(self) -> None:
        """Every sample in the spill (raising the writer thread's first error)."""
        self._flush_pending()
        self._spilled()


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
    state: ReadState,
    block_bytes: int,
    progress: Callable[[int, int], None] | None,
    total: int,
) -> None:
    """Feed the file to `state` in file order: blocks of whole lines, and the odd line.

    With two or more CPUs, the vectorised part of the blocks (`fast.prepare`) runs on
    worker threads, _AHEAD pieces ahead: numpy and pyarrow release the GIL, so the
    next blocks are parsed while this thread takes the per-line lines (pynmea2) of
    the current one, in order. Each block taken lets the next one be queued (a
    window of blocks taken whole left the workers idle at its end: the read of a
    day was 0.1 s slower).

    Each numpy call still takes the GIL to start, and this thread holds it while it
    runs pynmea2, so the workers may wait up to the switch interval per call
    (5 ms by default; the entry point shortens it): blocks are large (4 MB: fewer
    calls per byte). Measured on a day at 125 Hz, 2 CPUs: 5.1 s with 256 KB
    blocks and 5 ms, 4.0 s with 4 MB and 0.1 ms.
    """
    pieces = _pieces(handle, block_bytes)
    if WORKERS < 2:
        for kind, item in pieces:
            _apply(state, kind, item, None, progress, total)
        return
    pool = ThreadPoolExecutor(WORKERS, thread_name_prefix="gpsg-native")
    try:
        ahead: collections.deque[tuple[str, object, Future[Prepared] | None]]
        ahead = collections.deque()
        for kind, item in pieces:
            job = pool.submit(prepare, *item) if kind == "block" else None
            ahead.append((kind, item, job))
            if len(ahead) > _AHEAD:
                _apply(state, *ahead.popleft(), progress, total)
        while ahead:
            _apply(state, *ahead.popleft(), progress, total)
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _apply(
    state: ReadState,
    kind: str,
    item: object,
    job: Future[Prepared] | None,
    progress: Callable[[int, int], None] | None,
    total: int,
) -> None:
    if kind == "block":
        data, n_bytes = item
        state.block(data, prepare(data, n_bytes) if job is None else job.result())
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


def sample_arrays(samples: list[Sample]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-line samples (x, y, z, tick or None) as counts (m, 3) float64, tick (m,) int64
    (0 for none) and whether each had a tick (m,) bool."""
    counts = np.array([s[:3] for s in samples], dtype=np.float64).reshape(-1, 3)
    tick = np.array([0 if s[3] is None else s[3] for s in samples], dtype=np.int64)
    has_tick = np.array([s[3] is not None for s in samples], dtype=bool)
    return counts, tick, has_tick
