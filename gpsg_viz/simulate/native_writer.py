"""Write a simulated drive as a native gpsg log (recordings/README.md) and its truth CSV.

Day-long 125 Hz logs have ~10 M accelerometer lines, so `$PGACC` lines are built
as a byte matrix in numpy (digits, NMEA checksum, then padding squeezed out) in
blocks, never one Python call per line. Each fix is an RMC sentence, followed
by a GGA sentence (same fix, same UTC time, altitude) when `params.writes_gga`:
by default only on a road with a grade, so flat logs keep their RMC-only bytes. Files
appear atomically (gpsg_viz.atomic: a temporary file in the same folder,
renamed over the target).
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import BinaryIO

import numpy as np

from gpsg_viz.atomic import atomic_output
from gpsg_viz.simulate.drive import DriveParams, SimulatedDrive
from gpsg_viz.units import KMH_PER_KNOT, KMH_PER_MS

_HEX = np.frombuffer(b"0123456789ABCDEF", dtype=np.uint8)
_LINES_PER_BLOCK = 1 << 19  # accelerometer lines per block: ~25 MB of byte matrix


def nmea_checksum(body: bytes) -> int:
    """XOR of the bytes between `$` and `*` (same as pynmea2.NMEASentence.checksum)."""
    return int(np.bitwise_xor.reduce(np.frombuffer(body, dtype=np.uint8))) if body else 0


@contextmanager
def _atomic_open(path: str | os.PathLike[str]) -> Iterator[BinaryIO]:
    """Binary file via the project's write-then-rename, synced so a rename never exposes a stub."""
    with atomic_output(Path(path)) as tmp, tmp.open("wb") as f:
        yield f
        f.flush()
        os.fsync(f.fileno())


def _put_int(mat: np.ndarray, col: int, values: np.ndarray, n_digits: int, signed: bool) -> int:
    """Write integers right-aligned into rows mat[col : col+width]; unused cells stay 0.

    `mat` is (width, n_lines), one row per character column, so each column op is
    contiguous. Zero cells are squeezed out later and do not change an XOR checksum.
    Returns the next free column.
    """
    q = np.abs(values.astype(np.int64))
    first = col + int(signed)  # column of the most significant digit slot
    n_used = np.ones(q.shape, dtype=np.int64)
    for i in range(1, n_digits):
        n_used += q >= 10**i
    for i in range(n_digits):  # i-th digit from the right
        q, d = np.divmod(q, 10)
        c = first + n_digits - 1 - i
        mat[c] = np.where(n_used > i, d + 48, 0)
    if signed:
        neg = np.flatnonzero(values < 0)
        mat[first + n_digits - 1 - n_used[neg], neg] = ord("-")
    return first + n_digits


def _pgacc_block(counts: np.ndarray, tick_ms: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """`$PGACC,x,y,z,tick*hh\\n` lines for a block: (bytes as uint8, byte length per line)."""
    n = len(tick_ms)
    tick_digits = max(1, len(str(int(tick_ms.max())))) if n else 1
    width = 7 + 3 * 5 + tick_digits + 4
    mat = np.zeros((width, n), dtype=np.uint8)
    for c, ch in enumerate(b"$PGACC,"):
        mat[c] = ch
    col = 7
    for axis in range(3):
        col = _put_int(mat, col, counts[:, axis], 3, signed=True)
        mat[col] = ord(",")
        col += 1
    col = _put_int(mat, col, tick_ms, tick_digits, signed=False)
    checksum = mat[1].copy()
    for c in range(2, col):
        checksum ^= mat[c]
    mat[col] = ord("*")
    mat[col + 1] = _HEX[checksum >> 4]
    mat[col + 2] = _HEX[checksum & 0x0F]
    mat[col + 3] = ord("\n")
    line_len = np.count_nonzero(mat, axis=0)
    flat = mat.T.ravel()
    return flat[flat != 0], line_len


def _fmt_ddmm(deg: np.ndarray, deg_digits: int) -> list[str]:
    """NMEA (d)ddmm.mmmm of |deg|, rounded once in 1e-4 minutes so 59.99995' carries."""
    units = np.rint(np.abs(deg) * 600_000).astype(np.int64)
    d, m = np.divmod(units, 600_000)
    mi, mf = np.divmod(m, 10_000)
    return [f"{a:0{deg_digits}d}{b:02d}.{c:04d}" for a, b, c in zip(d, mi, mf, strict=True)]


def _fix_fields(
    drive: SimulatedDrive, params: DriveParams, lo: int, hi: int
) -> tuple[np.ndarray, np.ndarray, list[str], list[str], list[str]]:
    """Per fix lo..hi-1: (ISO UTC second, time in centiseconds, `ddmm.mmmm,N`,
    `dddmm.mmmm,E`, `ddmmyy`), shared by RMC and GGA so both name the same fix.
    """
    t_cs = np.rint(drive.epoch_time_s[lo:hi] * 100).astype(np.int64)
    stamp = np.datetime64(params.start_utc, "s") + (t_cs // 100).astype("timedelta64[s]")
    iso = np.datetime_as_string(stamp, unit="s")  # YYYY-MM-DDTHH:MM:SS
    lat = drive.gps_lat_deg[lo:hi]
    lon = drive.gps_lon_deg[lo:hi]
    lat_s = [f"{v},{'N' if y >= 0 else 'S'}" for v, y in zip(_fmt_ddmm(lat, 2), lat, strict=True)]
    lon_s = [f"{v},{'E' if x >= 0 else 'W'}" for v, x in zip(_fmt_ddmm(lon, 3), lon, strict=True)]
    return iso, t_cs, lat_s, lon_s, [f"{s[8:10]}{s[5:7]}{s[2:4]}" for s in iso]


def _utc(iso: str, cs: int) -> str:
    return f"{iso[11:13]}{iso[14:16]}{iso[17:19]}.{cs % 100:02d}"


def _checksummed(bodies: list[bytes]) -> list[bytes]:
    """`$body*hh\n` for each sentence body, the checksums XOR-reduced in one numpy call."""
    if not bodies:
        return []
    buf = np.frombuffer(b"".join(bodies), dtype=np.uint8)
    starts = np.concatenate([[0], np.cumsum([len(b) for b in bodies[:-1]])])
    checksums = np.bitwise_xor.reduceat(buf, starts)
    return [b"$%s*%02X\n" % (b, int(c)) for b, c in zip(bodies, checksums, strict=True)]


def course_cell(course_deg: float) -> str:
    """A course to 0.1 degree, or nothing where the GPS gave none (NaN)."""
    return "" if math.isnan(course_deg) else f"{course_deg:.1f}"


def _rmc_lines(drive: SimulatedDrive, params: DriveParams, lo: int, hi: int) -> list[bytes]:
    """`$GPRMC` sentences for epochs lo..hi-1 (time and date roll over past midnight)."""
    iso, t_cs, lat_s, lon_s, dates = _fix_fields(drive, params, lo, hi)
    knots = drive.gps_speed_mps[lo:hi] * KMH_PER_MS / KMH_PER_KNOT
    bodies = [
        f"GPRMC,{_utc(s, cs)},A,{la},{lo_},{kn:.2f},{course_cell(co)},{date},,,A".encode()
        for s, cs, la, lo_, kn, co, date in zip(
            iso, t_cs, lat_s, lon_s, knots, drive.course_deg[lo:hi], dates, strict=True
        )
    ]
    return _checksummed(bodies)


def _gga_lines(drive: SimulatedDrive, params: DriveParams, lo: int, hi: int) -> list[bytes]:
    """`$GPGGA` sentences for epochs lo..hi-1: fix quality 1 (GPS), 8 satellites, HDOP 0.9,
    altitude above MSL in metres to 0.1 m, geoid separation 0.0 m, no DGPS fields.
    """
    iso, t_cs, lat_s, lon_s, _ = _fix_fields(drive, params, lo, hi)
    bodies = [
        f"GPGGA,{_utc(s, cs)},{la},{lo_},1,08,0.9,{alt:.1f},M,0.0,M,,".encode()
        for s, cs, la, lo_, alt in zip(
            iso, t_cs, lat_s, lon_s, drive.gps_alt_m[lo:hi].tolist(), strict=True
        )
    ]
    return _checksummed(bodies)


def _header(params: DriveParams, extra: Mapping[str, object] | None = None) -> bytes:
    meta: dict[str, object] = {
        "format": "gpsg-native/1",
        "counts_per_g": params.counts_per_g,
        "forward_axis": "+x",
        "accel_hz": params.accel_hz,
        "device": "gpsg-viz simulate",
        "seed": params.seed,
        "gps_lag_s": params.gps_lag_s,
    }
    if params.grade != "flat":  # flat headers stay as they were
        meta["grade"] = params.grade.replace("\n", " ").replace("\r", " ")
        meta["start_alt_m"] = params.start_alt_m
    for key, value in (extra or {}).items():  # after the simulator's own keys
        meta[key] = str(value).replace("\n", " ").replace("\r", " ")
    return "".join(f"# {k}: {v}\n" for k, v in meta.items()).encode()


def write_native_log(
    path: str | os.PathLike[str],
    drive: SimulatedDrive,
    params: DriveParams,
    *,
    metadata: Mapping[str, object] | None = None,
) -> None:
    """Write `drive` as a gpsg-native/1 log: header, then per epoch its samples, then its RMC
    (and its GGA when `params.writes_gga`). `metadata` adds `# key: value` lines to the
    header (a device class's name, say).

    The format's `$PGACC` carries whole counts on the sensor's x forward: a drive of
    float readings or a turned mount is a phone's, for phone_writer.
    """
    hz = drive.samples_per_epoch
    n_ep = len(drive.epoch_time_s)
    if len(drive.accel_tick_ms) != n_ep * hz:
        raise ValueError("drive must carry samples_per_epoch samples for every epoch")
    if not np.issubdtype(drive.accel_counts.dtype, np.integer) or params.mount is not None:
        raise ValueError("a native log holds whole counts with x forward: no mount, integer_counts")
    epochs_per_block = max(1, _LINES_PER_BLOCK // hz)
    with _atomic_open(path) as f:
        f.write(_header(params, metadata))
        for lo in range(0, n_ep, epochs_per_block):
            hi = min(lo + epochs_per_block, n_ep)
            s_lo, s_hi = lo * hz, hi * hz
            acc, line_len = _pgacc_block(
                drive.accel_counts[s_lo:s_hi], drive.accel_tick_ms[s_lo:s_hi]
            )
            ends = np.cumsum(line_len.reshape(hi - lo, hz).sum(axis=1)).tolist()
            view = memoryview(acc)
            pieces: list[bytes | memoryview] = []
            start = 0
            rmc = _rmc_lines(drive, params, lo, hi)
            fixes = (
                [r + g for r, g in zip(rmc, _gga_lines(drive, params, lo, hi), strict=True)]
                if params.writes_gga
                else rmc
            )
            for end, fix in zip(ends, fixes, strict=True):
                pieces.append(view[start:end])
                pieces.append(fix)
                start = end
            f.write(b"".join(pieces))


def write_truth_csv(
    path: str | os.PathLike[str], drive: SimulatedDrive, *, altitude: bool | None = None
) -> None:
    """Per-epoch truth beside the log, so methods can be scored against the real speed.

    With `altitude` (None = when the road has any grade) two columns follow:
    true_alt_m and grade_percent (100 * tan(pitch)) under the car at the fix.
    """
    if altitude is None:
        altitude = bool(np.any(drive.true_grade_rad != 0))
    rows = zip(
        drive.epoch_time_s.tolist(),
        drive.true_speed_kmh.tolist(),
        drive.gps_speed_kmh.tolist(),
        strict=True,
    )
    lines = [f"{k},{t:.2f},{v:.3f},{g:.3f}" for k, (t, v, g) in enumerate(rows)]
    header = "epoch,time_s,true_speed_kmh,gps_speed_kmh"
    if altitude:
        header += ",true_alt_m,grade_percent"
        extra = zip(
            drive.true_alt_m.tolist(), (100 * np.tan(drive.true_grade_rad)).tolist(), strict=True
        )
        lines = [f"{ln},{a:.3f},{g:.4f}" for ln, (a, g) in zip(lines, extra, strict=True)]
    lines = [header, *lines, ""]
    with _atomic_open(path) as f:
        f.write("\n".join(lines).encode())
