"""The block pass of the native reader: a block's plain `$PGACC` and RMC lines parsed at once.

Day-long 125 Hz logs have ~11 M `$PGACC` lines. Per block of whole lines, numpy
finds the line ends and verifies the checksums, and pyarrow's CSV reader takes
the integer fields of every plain `$PGACC` line (`$PGACC,` + 3 or 4 integers +
a correct `*hh`) at once; fast_rmc.py takes the plain RMC lines. It returns
exactly what the per-line parser (spec.py) would for those lines, and leaves
every other line to it: the tests read each log both ways and compare. Runs on
any thread: numpy and pyarrow release the GIL.
"""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import pyarrow.csv as pa_csv

from gpsg_viz.logs.native import fast_rmc
from gpsg_viz.logs.native.fixes import ParsedFixes

FAST_MAX_LINE = 80  # longest `$PGACC` line text (without line end) the block path takes
_PREFIX = b"$PGACC,"
_FAST_MIN_LINE = len(_PREFIX) + len("0,0,0*00")
_NL, _CR, _COMMA, _STAR, _DOLLAR = b"\n\r,*$"
_HEX_VALUE = np.full(256, 255, dtype=np.uint8)
_HEX_VALUE[np.frombuffer(b"0123456789ABCDEF", dtype=np.uint8)] = np.arange(16)
_HEX_VALUE[np.frombuffer(b"abcdef", dtype=np.uint8)] = np.arange(10, 16)
# a line's first 8 bytes as one little-endian uint64 (first byte lowest): "$PGACC," + any
_LOW7 = np.uint64((1 << 56) - 1)
_PREFIX_WORD = np.uint64(int.from_bytes(_PREFIX, "little"))


# (line starts, line ends, rows of the parsed `$PGACC` lines, their counts (m, 3), ticks (m,),
#  whether each had a tick (m,), whether each line of the block is "sealed", its RMC fixes)
Prepared = tuple[
    np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, ParsedFixes
]


def prepare(data: bytes, n_bytes: int) -> Prepared:
    """A block's line starts and ends, and its plain `$PGACC` and RMC lines parsed (any thread)."""
    buf = np.frombuffer(data, dtype=np.uint8, count=n_bytes)
    newline = np.flatnonzero(buf == _NL)
    starts = np.empty_like(newline)
    starts[:1] = 0
    starts[1:] = newline[:-1] + 1
    if buf.size < _FAST_MIN_LINE + 1:
        none = np.zeros(0, dtype=np.int64)
        no_samples = none, np.zeros((0, 3)), none, np.zeros(0, dtype=bool)
        return (starts, newline, *no_samples, np.zeros(starts.size, bool), ParsedFixes.empty())
    words = _words(buf)
    end = newline - ((newline > starts) & (buf[np.maximum(newline - 1, 0)] == _CR))
    heads = words[np.minimum(starts, words.size - 1)] & _LOW7  # each line's first 7 bytes
    sealed = _sealed(buf, words, starts, newline, end)
    samples = _fast_pgacc(data, buf, starts, newline, end, heads, sealed)
    return (starts, newline, *samples, sealed, fast_rmc.parse(buf, starts, end, heads, sealed))


def _sealed(
    buf: np.ndarray, words: np.ndarray, starts: np.ndarray, newline: np.ndarray, end: np.ndarray
) -> np.ndarray:
    """For every line of a block, whether it is a sentence `$...*hh` whose checksum is right.

    pynmea2 then need not check it again (see spec._parse_sentence). numpy reads
    the `*hh` through 8-byte words and the checksum in one `reduceat` over the block.
    """
    length = end - starts  # text without "\\r\\n"
    tail = words[np.clip(end - 8, 0, words.size - 1)] >> np.uint64(40)  # "*", 2 hex digits
    hex_hi = _HEX_VALUE[((tail >> np.uint64(8)) & np.uint64(0xFF)).astype(np.uint8)]
    hex_lo = _HEX_VALUE[(tail >> np.uint64(16)).astype(np.uint8)]
    # checksum: XOR of the bytes between "$" and "*". One reduceat over whole lines, line
    # ends included, then the bytes around those taken out again: "$", "*hh", "\r\n"
    xor = np.bitwise_xor.reduceat(buf, starts)
    xor ^= (tail ^ (tail >> np.uint64(8)) ^ (tail >> np.uint64(16))).astype(np.uint8)
    xor ^= (end < newline).view(np.uint8) * np.uint8(_CR)
    xor ^= np.uint8(_DOLLAR ^ _NL)
    sealed = (tail & np.uint64(0xFF)) == _STAR
    sealed &= ((hex_hi | hex_lo) < 16) & (xor == ((hex_hi << np.uint8(4)) | hex_lo))
    sealed &= (length >= 5) & (buf[starts] == _DOLLAR)
    return sealed


def _fast_pgacc(
    data: bytes,
    buf: np.ndarray,
    starts: np.ndarray,
    newline: np.ndarray,
    end: np.ndarray,
    heads: np.ndarray,
    sealed: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The `$PGACC` lines of a block that need no per-line parse, parsed at once.

    A line qualifies when it is `$PGACC,` + three or four fields + `*hh` with the
    right checksum ("sealed"), then `\\n` or `\\r\\n`, and pyarrow's CSV reader
    takes each field as an int64 the way Python's int() would (a second `*` would
    sit in a field, whose number pyarrow then refuses). Returns the rows of those
    lines in the block, their counts (m, 3) float64, ticks (m,) int64 and whether
    each had a tick (m,) bool.

    All the lines go to pyarrow as one batch with as many fields as the first
    has; only when it refuses them are the commas of every line counted, and the
    lines read in a batch per count (`_csv_fields`). Counting them first cost
    ~10% of the pass.
    """
    none = np.zeros(0, dtype=np.int64)
    length = end - starts
    ok = (length >= _FAST_MIN_LINE) & (length <= FAST_MAX_LINE) & (heads == _PREFIX_WORD)
    ok &= sealed
    ok &= ~_lines_with(data, buf, newline, _HEX_X)  # pyarrow reads "0x1f" as 31; int() refuses it
    rows = np.flatnonzero(ok)
    if not rows.size:
        return none, np.zeros((0, 3)), none, np.zeros(0, dtype=bool)

    # the lines as CSV rows "$PGACC,x,y,z[,tick],hh": their checksum's "*" made a comma
    text = buf.copy()
    text[end[rows] - 3] = _COMMA
    view = memoryview(text)
    # as many fields as the first line has, tried on all at once: in a log they rarely differ
    n_fields = data.count(b",", int(starts[rows[0]]), int(end[rows[0]]))
    if n_fields in _CSV_OPTIONS:
        whole = _csv_table(view, starts, newline, rows, n_fields)
        if whole is not None:
            return rows, *_csv_columns(whole, n_fields), np.full(rows.size, n_fields == 4)
    # commas per line (uint8 wraps, but only on lines far longer than any taken)
    commas = np.add.reduceat((buf == _COMMA).view(np.uint8), starts, dtype=np.uint8)
    parts = []
    for n_fields in (4, 3):  # with a tick, without
        these = rows[commas[rows] == n_fields]
        if these.size:
            these, counts, tick = _csv_fields(view, starts, newline, these, n_fields)
            parts.append((these, counts, tick, np.full(these.size, n_fields == 4)))
    if not parts:
        return none, np.zeros((0, 3)), none, np.zeros(0, dtype=bool)
    return in_row_order(parts)  # both kinds in one block: in file order again


def in_row_order(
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
    if rows.size <= CSV_ALONE:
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
CSV_ALONE = 64  # lines a refused batch is split down to before they go to the per-line path
_HEX_X = b"xX"


def _words(buf: np.ndarray) -> np.ndarray:
    """words[i] = the 8 bytes buf[i : i+8] as one little-endian uint64 (a view, no copy)."""
    return np.ndarray(shape=(buf.size - 7,), dtype="<u8", buffer=buf, strides=(1,))
