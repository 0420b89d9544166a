"""What `gpsg-viz info` says about a log: format, extent, rates, gaps, barometer, gyroscope,
skipped lines."""

from __future__ import annotations

from collections import Counter

import numpy as np

from gpsg_viz.logs.gaps import GAP_FACTOR
from gpsg_viz.logs.info import drive
from gpsg_viz.logs.model import Log


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Runs of True as (first, last) indices, inclusive: here, the epochs without a fix."""
    edges = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1, strict=True))


def _gaps(time_s: np.ndarray, valid: np.ndarray) -> list[dict]:
    """The epochs without a fix (runs of invalid fixes: receiver outages and the gaps
    filled), and the gaps too long to fill (consecutive fixes more than GAP_FACTOR x
    the median interval apart, no epoch between them), in time order."""
    gaps = [
        {
            "start_s": round(float(time_s[a]), 3),
            "end_s": round(float(time_s[b]), 3),
            "epochs": int(b - a + 1),
        }
        for a, b in _runs(~valid)
    ]
    interval = np.diff(time_s)
    median = float(np.median(interval)) if time_s.size > 2 else 0.0  # as gaps.py has it
    if median > 0:
        for i in np.flatnonzero(interval > GAP_FACTOR * median).tolist():
            gaps.append(
                {
                    "start_s": round(float(time_s[i]), 3),
                    "end_s": round(float(time_s[i + 1]), 3),
                    "epochs": 0,
                    "unfilled": True,
                }
            )
        gaps.sort(key=lambda gap: (gap["start_s"], gap["epochs"] == 0))
    return gaps


def _gap_line(gap: dict) -> str:
    span = f"\n    {gap['start_s']:g}-{gap['end_s']:g} s"
    if gap.get("unfilled"):
        return f"{span} (too long to fill: no epoch in it)"
    return f"{span} ({gap['epochs']} epochs without a fix)"


def _rate_hz(time_s: np.ndarray) -> float | None:
    steps = np.diff(time_s)
    steps = steps[steps > 0]
    return None if steps.size == 0 else round(float(1.0 / np.median(steps)), 3)


def _barometer(log: Log) -> dict | None:
    """Samples, source, time span and height range of the log's barometer; None without one."""
    baro = log.barometer
    if baro is None or not len(baro):
        return None
    height = baro.height_m[np.isfinite(baro.height_m)]
    return {
        "samples": len(baro),
        "source": baro.source,
        "span_s": [round(float(baro.time_s[0]), 3), round(float(baro.time_s[-1]), 3)],
        "height_range_m": (
            [round(float(height.min()), 3), round(float(height.max()), 3)] if height.size else None
        ),
    }


def _gyroscope(log: Log) -> dict | None:
    """Samples, rate, source and time span of the log's gyroscope; None without one."""
    gyro = log.gyro
    if gyro is None or not len(gyro):
        return None
    return {
        "samples": len(gyro),
        "rate_hz": _rate_hz(gyro.time_s),
        "source": gyro.source,
        "span_s": [round(float(gyro.time_s[0]), 3), round(float(gyro.time_s[-1]), 3)],
        "accel_sign": gyro.accel_sign,
    }


def _attitude(log: Log) -> dict | None:
    """Samples, rate and source of the phone's own attitude; None without one."""
    attitude = log.attitude
    if attitude is None or not len(attitude):
        return None
    return {
        "samples": len(attitude),
        "rate_hz": _rate_hz(attitude.time_s),
        "source": attitude.source,
    }


def _sensor_line(sensor: dict | None) -> str:
    if sensor is None:
        return "none"
    return f"{sensor['samples']} samples, {sensor['rate_hz']} Hz, from {sensor['source']}"


def _barometer_line(baro: dict | None) -> str:
    if baro is None:
        return "none"
    text = f"{baro['samples']} samples ({baro['source']}), {baro['span_s'][0]:g} to "
    text += f"{baro['span_s'][1]:g} s"
    if baro["height_range_m"] is not None:
        low, high = baro["height_range_m"]
        text += f", height {low:g} to {high:g} m ({high - low:.3g} m range)"
    return text


def _extent_line(box: dict | None) -> str:
    if box is None:
        return "no positions"
    return (
        f"{box['east_west_m'] / 1000:.3g} km east-west, {box['north_south_m'] / 1000:.3g} km "
        f"north-south (lat {box['lat_deg'][0]:.5f} to {box['lat_deg'][1]:.5f}, "
        f"lon {box['lon_deg'][0]:.5f} to {box['lon_deg'][1]:.5f})"
    )


def _altitude_line(height: dict | None) -> str:
    if height is None:
        return "none"
    low, high = height["range_m"]
    return f"{height['fixes']} fixes, {low:g} to {high:g} m"


def _standstill_line(standstill: dict) -> str:
    if standstill["from_start"]:
        return (
            f"stands from --start {standstill['start_s']:g} s for "
            f"{standstill['epochs_from_start']} epochs: --bias auto uses it"
        )
    if standstill["standing_s"] > 0:
        return f"stands for the first {standstill['standing_s']:g} s only, moving by --start"
    return "moving from the first fix"


def log_summary(log: Log, first_diagnostics: int = 5) -> dict:
    """A JSON-ready description of the log; the same dict backs the table and `--json`."""
    fixes, accel = log.fixes, log.accel
    gaps = _gaps(fixes.time_s, fixes.valid)
    reasons = Counter(d.reason.split(" (")[0] for d in log.diagnostics)
    valid_speed = fixes.speed_kmh[fixes.valid & np.isfinite(fixes.speed_kmh)]
    standstill = drive.standstill_at_start(log)
    height = drive.altitude(log)
    distance, distance_from = drive.distance_m(log)
    return {
        "path": log.path,
        "format": log.format,
        "duration_s": round(log.duration_s, 3),
        "fixes": len(fixes),
        "valid_fixes": int(fixes.valid.sum()),
        "gps_rate_hz": _rate_hz(fixes.time_s),
        "samples": len(accel),
        "accel_rate_hz": _rate_hz(accel.time_s),
        "samples_per_epoch": round(len(accel) / max(len(fixes), 1), 2),
        "speed_kmh": {
            "min": round(float(valid_speed.min()), 2) if valid_speed.size else None,
            "max": round(float(valid_speed.max()), 2) if valid_speed.size else None,
        },
        "gps_gaps": gaps,
        "barometer": _barometer(log),
        "gyroscope": _gyroscope(log),
        "attitude": _attitude(log),
        "lines_read": log.lines_read,
        "lines_skipped": len(log.diagnostics),
        "skipped_by_reason": dict(reasons.most_common()),
        "first_skipped": [
            {"line": d.line, "reason": d.reason} for d in log.diagnostics[:first_diagnostics]
        ],
        "counts_per_g": log.counts_per_g,
        "forward_axis": log.forward_axis,
        "metadata": dict(log.metadata),
        "start_time": log.metadata.get("start_time"),
        "distance_m": round(distance, 1),
        "distance_from": distance_from,
        "extent": drive.extent(log),
        "altitude": height,
        "standstill_at_start": standstill,
    }


def summary_lines(summary: dict) -> list[str]:
    """The same summary as aligned `key  value` lines for a terminal."""
    speed = summary["speed_kmh"]
    rows = [
        ("file", summary["path"]),
        ("format", summary["format"]),
        ("duration", f"{summary['duration_s']:g} s"),
        (
            "GPS fixes",
            f"{summary['fixes']} ({summary['valid_fixes']} valid), {summary['gps_rate_hz']} Hz",
        ),
        (
            "accelerometer",
            f"{summary['samples']} samples, {summary['accel_rate_hz']} Hz, "
            f"{summary['samples_per_epoch']} per epoch",
        ),
        ("GPS speed", f"{speed['min']} to {speed['max']} km/h"),
        (
            "GPS gaps",
            f"{len(summary['gps_gaps'])}" + "".join(map(_gap_line, summary["gps_gaps"][:10])),
        ),
        ("start time", summary["start_time"] or "not in the log"),
        ("distance", f"{summary['distance_m'] / 1000:.3g} km (from {summary['distance_from']})"),
        ("extent", _extent_line(summary["extent"])),
        ("altitude", _altitude_line(summary["altitude"])),
        ("barometer", _barometer_line(summary["barometer"])),
        ("gyroscope", _sensor_line(summary["gyroscope"])),
        ("attitude", _sensor_line(summary["attitude"])),
        ("standstill", _standstill_line(summary["standstill_at_start"])),
        ("lines", f"{summary['lines_read']} read, {summary['lines_skipped']} skipped"),
    ]
    rows += [(f"  {reason}", str(count)) for reason, count in summary["skipped_by_reason"].items()]
    rows += [(f"  line {d['line']}", d["reason"]) for d in summary["first_skipped"]]
    rows += [
        ("counts per g", f"{summary['counts_per_g']:g}"),
        ("forward axis", summary["forward_axis"]),
    ]
    rows += [(f"meta {key}", value) for key, value in summary["metadata"].items()]
    tips = summary.get("suggested_options") or []  # info's, from the calibrations
    if tips:
        rows += [("suggested", "options for replay (it runs without them)")]
        rows += [(f"  {tip['option']}", tip["why"]) for tip in tips]
    width = max(len(key) for key, _ in rows)
    return [f"{key.ljust(width)}  {value}" for key, value in rows]
