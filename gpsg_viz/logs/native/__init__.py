"""Reader for the native log format (recordings/README.md): NMEA RMC fixes and `$PGACC` samples.

The reader in five parts, one job each:

- spec.py: what each line is (pynmea2 and the GACC sentence of sentences.py): the
  format's specification, and the whole reader with `read_native(path, fast=False)`;
- fast.py: the block pass, which parses the plain `$PGACC` lines of a block at once
  and is tested to give what spec.py gives;
- fast_rmc.py: the block pass's plain RMC lines, parsed at once as pynmea2 parses them;
- pipeline.py: the file in blocks, the worker threads, the samples to the spill;
- fixes.py: RMC and GGA sentences to `Fixes`.

Bad lines become counted diagnostics with their 1-based line numbers, never
exceptions.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from gpsg_viz.errors import LogFormatError
from gpsg_viz.logs.assemble import assemble_fixes
from gpsg_viz.logs.model import Log
from gpsg_viz.logs.native.pipeline import BLOCK_BYTES, ReadState, read
from gpsg_viz.logs.native.spec import device_metadata

FORMAT_NAME = "native"
OPTIONS: tuple[str, ...] = ()  # the reader options it takes (options.py): the file says it all

__all__ = ["BLOCK_BYTES", "FORMAT_NAME", "OPTIONS", "read_native", "sniff"]


def sniff(head: bytes) -> bool:
    """True when the first kilobytes look like the native format: NMEA with `$PGACC` or RMC,
    or its `format` comment, on lines that are the format's (sentences and `#` comments)
    for at least half of those with text. A document that quotes sentences (the
    recordings' README, their example lines indented in prose) is none: the fleet took it
    for a log ("--start 7 s is past the end")."""
    if not (b"$PGACC" in head or (b"RMC," in head and b"$" in head) or b"gpsg-native" in head):
        return False
    lines = [line.strip() for line in head.splitlines()[:-1] or head.splitlines()]
    lines = [line for line in lines if line]
    ours = sum(1 for line in lines if line[:1] in (b"$", b"#"))
    return 2 * ours >= len(lines)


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
        state = read(handle, fast=fast, block_bytes=block_bytes, progress=progress)
    try:
        return _log(path, state)
    except BaseException:
        state.spill.close()
        raise


def _log(path: Path, state: ReadState) -> Log:
    """The `Log` of a whole read, or the LogFormatError of a log that has no drive in it."""
    if state.line_no == 0:
        raise LogFormatError("the file is empty", path)
    diagnostics = state.diagnostics
    read_fixes, renumber = state.fixes.build(diagnostics)
    if len(read_fixes) == 0:
        raise LogFormatError("no RMC fix in the log: GPS is required", path)
    if state.spill.n == 0:
        raise LogFormatError("no $PGACC accelerometer sample in the log", path)
    counts_per_g, forward_axis = device_metadata(state.metadata, path)
    assembled = assemble_fixes(read_fixes, diagnostics, speed_label="RMC speed")
    diagnostics.sort(key=lambda d: d.line)  # stable: those of a line stay in their order
    metadata = state.metadata
    if assembled.gaps.n_gaps:
        metadata["gps_gaps"] = assembled.gaps.describe()
    # the samples are placed on the log's own fixes, then moved into the gaps' epochs
    accel = state.spill.samples(
        assembled.checked.time_s, epochs=assembled.epochs, renumber=renumber
    )
    return Log(
        path=str(path),
        format=FORMAT_NAME,
        fixes=assembled.fixes,
        accel=accel,
        counts_per_g=counts_per_g,
        forward_axis=forward_axis,
        metadata=metadata,
        diagnostics=tuple(diagnostics),
        lines_read=state.line_no,
    )
