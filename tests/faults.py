"""The fault vocabulary shared by the contract fuzz suite and the reader soak.

Imported by tests/test_contract_fuzz.py and benchmarks/fuzz_readers.py, so the
long soak mutates inputs exactly as the suite does.
"""

from __future__ import annotations

import re

KINDS = (
    "cut",
    "flip",
    "garbage",
    "nul",
    "non_utf8",
    "huge_line",
    "swap",
    "duplicate",
    "delete",
    "crlf",
    "number",
    "empty",
)
NON_UTF8 = (
    b"\xff\xfe",
    b"\xc3\x28",  # a lead byte without its continuation
    b"\xed\xa0\x80",  # an encoded surrogate
    b"\x80\x81\xbf",  # lone continuation bytes
    b"caf\xe9",  # latin-1
    "Füße, 東京".encode("utf-16"),  # NUL bytes and a BOM too
    b"\xf8\x88\x80\x80\x80",  # a 5-byte form
    b"\xe2\x82",  # cut mid-character
)
SET_BYTES = b'\n\r,*$-.09eE:;\t" #'  # bytes that mean something to one of the formats
EXTREMES = (  # what a field's number becomes under the "number" fault
    b"0", b"-1", b"-0", b"1e308", b"-1e308", b"1e999", b"nan", b"inf", b"-inf", b"1e-320",
    b"99999999999999999999", b"-9223372036854775809", b"4294967296", b"32768", b"-32769",
    b"0.000001", b"", b"1_0", b"0x10", b" 7 ", b"\xd9\xa3",  # Arabic-Indic digit three
)  # fmt: skip
NUMBER = re.compile(rb"-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?")


def with_checksum(line: bytes) -> bytes:
    """An NMEA line `$...*hh` with its checksum made right again (so the line is read)."""
    star = line.rfind(b"*")
    if not line.startswith(b"$") or star < 0:
        return line
    checksum = 0
    for byte in line[1:star]:
        checksum ^= byte
    return line[:star] + b"*%02X" % checksum + line[star + 3 :]


def damage(original: bytes, rng, inserts: tuple[bytes, ...], max_cut: int = 200) -> bytes:
    """1-40 random byte flips, cuts of up to `max_cut` bytes, and insertions from `inserts`."""
    data = bytearray(original)
    for _ in range(rng.randint(1, 40)):
        at = rng.randrange(len(data))
        choice = rng.random()
        if choice < 0.4:
            data[at] = rng.randrange(256)
        elif choice < 0.7:
            del data[at : at + rng.randint(1, max_cut)]
        else:
            data[at:at] = rng.choice(inserts)
    return bytes(data)
