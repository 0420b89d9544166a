"""The native format, line by line: what each line of a log is and what it gives.

This is the format's specification (recordings/README.md) in code, and the
reference the block pass (fast.py) is tested against. A line is one of:

- `# key: value`: metadata (`counts_per_g`, `forward_axis`, anything else kept);
- `$PGACC,<x>,<y>,<z>[,<tick_ms>]*hh`: one accelerometer sample (sentences.py);
  one with a count beyond MAX_ACCEL_G at the `counts_per_g` declared before it
  (64 until then) is corrupt: no accelerometer in a car reads 100 g;
- `$GPRMC,...`: a fix, the end of an epoch (fixes.py); `$GPGGA,...`: its altitude;
- any other well-formed NMEA sentence: ignored; blank: ignored;
- anything else (bad checksum, NUL or non-ASCII bytes, over MAX_LINE_BYTES, not
  NMEA): a Diagnostic with its 1-based line number, never an exception, so one
  corrupt byte does not lose a drive.
"""

from __future__ import annotations

import functools
import math
import re
from pathlib import Path

import pynmea2

from gpsg_viz.errors import LogFormatError
from gpsg_viz.logs.model import Diagnostic, parse_axis
from gpsg_viz.logs.native import sentences
from gpsg_viz.logs.native.fixes import FixBuilder
from gpsg_viz.logs.text import MAX_ACCEL_G

MAX_LINE_BYTES = 4096
_INT64_MIN, _INT64_MAX = -(2**63), 2**63 - 1
_METADATA_RE = re.compile(r"^#\s*([A-Za-z_][\w.-]*)\s*:\s*(.*?)\s*$")

Sample = tuple[int, int, int, int | None]  # x, y, z counts, device tick (ms) or None


def parse_line(
    raw: bytes,
    line_no: int,
    fixes: FixBuilder,
    metadata: dict[str, str],
    diagnostics: list[Diagnostic],
    sealed: bool = False,
) -> Sample | None:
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
        diagnostics.append(Diagnostic(line_no, _unparsable_reason(exc, text)))
        return None
    if isinstance(msg, sentences.GACC):
        sample, reason = _sample(msg, metadata.get("counts_per_g"))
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
    """The reason in words: pynmea2's first argument is a (message, fields) tuple."""
    first = exc.args[0] if exc.args else ""
    message = str(first[0] if isinstance(first, tuple) and first else first)
    if "missing" in message:
        return "sentence has no checksum"
    given, sep, computed = message.rpartition(":")[2].partition("!=")
    if sep:
        return f"bad checksum (the line says {given.strip()}, its content gives {computed.strip()})"
    return f"bad checksum ({message})"


def _unparsable_reason(exc: ValueError, text: str) -> str:
    """The reason in words: pynmea2's ParseError carries a (message, line) tuple.

    A `*` inside the data (a corrupt byte, or two sentences run together) is the
    usual cause: the reason names the field it is in and that field's text.
    """
    first = exc.args[0] if exc.args else ""
    message = str(first[0] if isinstance(first, tuple) and first else first)
    body, star, _ = text.rpartition("*")
    head, *data = body.split(",")
    if star and "*" not in head:
        for index, value in enumerate(data):
            if "*" in value:
                shown = value if len(value) <= 24 else value[:21] + "..."  # a line is 4 KB
                return f"unparsable sentence (a '*' in {_field_name(head, index)}: {shown!r})"
    return f"unparsable sentence ({message})"


def _field_name(head: str, index: int) -> str:
    """`GPRMC field status`: data field `index` (0-based, after the head) of a sentence."""
    tag = head.lstrip("$")
    if tag == "PGACC":
        fields = sentences.GACC.fields[1:]  # pynmea2's first field is the subtype "C"
    else:
        cls = pynmea2.TalkerSentence.sentence_types.get(tag[2:]) if len(tag) == 5 else None
        fields = getattr(cls, "fields", ())
    name = fields[index][1] if index < len(fields) else str(index + 1)
    return f"{tag} field {name}"


@functools.lru_cache(maxsize=64)  # one value a log, asked for every sample
def accel_limit(counts_per_g: str | None) -> tuple[float, float]:
    """(largest |count| of a sample, counts per g) under a `counts_per_g` metadata value.

    The value declared so far, or 64 (the default) where none or no positive number
    is: a log with a bad one is refused at its end anyway.
    """
    try:
        per_g = float(counts_per_g if counts_per_g is not None else "64")
    except ValueError:
        per_g = 64.0
    if not (per_g > 0 and math.isfinite(per_g)):
        per_g = 64.0
    return MAX_ACCEL_G * per_g, per_g


def beyond_range(biggest: float, counts_per_g: float) -> str:
    """The Diagnostic of a sample whose largest count is beyond MAX_ACCEL_G."""
    return (
        f"$PGACC counts are beyond {MAX_ACCEL_G:g} g ({biggest:g} counts at "
        f"{counts_per_g:g} counts per g): not used"
    )


def _sample(msg: sentences.GACC, counts_per_g: str | None) -> tuple[Sample | None, str | None]:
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
        biggest = max(abs(float(v)) for v in values)
    except OverflowError:
        return None, "$PGACC counts are out of range"
    limit, per_g = accel_limit(counts_per_g)
    if biggest > limit:
        return None, beyond_range(biggest, per_g)
    return (*values, tick), None


def device_metadata(metadata: dict[str, str], path: Path) -> tuple[float, str]:
    """(counts_per_g, forward_axis) from the metadata lines, defaults 64 and +x."""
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
