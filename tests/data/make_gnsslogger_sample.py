# ruff: noqa: E501  (the header lines are the app's own, one line each)
"""Writes gnsslogger_sample.txt: a SYNTHETIC Android GnssLogger log (see README.md here).

Run from the repository root: `python tests/data/make_gnsslogger_sample.py`.
The motion profile (PROFILE) and every constant the tests check are here.

16 s drive: stopped 0-2 s, +3 m/s^2 2-5 s (to 9 m/s), cruise 5-11 s, -3 m/s^2
11-14 s, stopped 14-16 s. GPS fixes at 1 Hz on the whole seconds 0..16 except
7 and 8 (an outage: 6 -> 9 s), plus FLP fixes every second and NLP fixes
every 4 s. UncalAccel at 50 Hz on a 20 ms grid from -0.5 s to 16.5 s (so a
sample falls exactly on every fix), x = forward acceleration + bias, with the
bias columns; Accel at 10 Hz (calibrated). Pressure at 1 Hz (8 ms after
each whole second), of a road climbing GRADE (the height GRADE * distance
under the standard atmosphere from P0_HPA). NMEA, Raw, Status and
OrientationDeg rows as the app writes them, and a few malformed rows, each
marked in MALFORMED.
"""

from __future__ import annotations

from functools import reduce
from pathlib import Path

import numpy as np

OUT = Path(__file__).with_name("gnsslogger_sample.txt")
T0_MS = 1_700_000_000_000  # UTC ms of the first fix (2023-11-14T22:13:20Z)
E0_NS = 5_000_000_000_000  # elapsedRealtimeNanos of the first fix
SENSOR_CLOCK_LAG_MS = 2  # sensor utcTimeMillis runs 2 ms behind GNSS time
BIAS = (0.12, -0.04, 0.08)  # m/s^2, in the bias columns and added to UncalAccel
GPS_SECONDS = [s for s in range(17) if s not in (7, 8)]
LAT0, LON0 = 37.422, -122.084
GRADE = 0.02  # the road climbs 2 m per 100 m
P0_HPA = 1000.0  # pressure at the height of the start
PRESSURE_OFFSET_S = 0.008  # Pressure rows come this long after each whole second
# (start s, end s, acceleration m/s^2)
PROFILE = ((0, 2, 0.0), (2, 5, 3.0), (5, 11, 0.0), (11, 14, -3.0), (14, 17, 0.0))


def accel_at(t: float) -> float:
    for start, end, a in PROFILE:
        if start <= t < end:
            return a
    return 0.0


def speed_at(t: float) -> float:
    """Speed (m/s) at time t: the integral of accel_at."""
    v = 0.0
    for start, end, a in PROFILE:
        lo, hi = max(start, 0.0), min(end, t)
        if hi > lo:
            v += a * (hi - lo)
    return v


def distance_at(t: float) -> float:
    """Distance (m) driven by time t: the speed is piecewise linear, so trapezoids are exact."""
    knots = [k for k in sorted({p[0] for p in PROFILE} | {p[1] for p in PROFILE}) if k < t]
    knots = [*knots, t] if t > 0 else [0.0]
    speeds = [speed_at(k) for k in knots]
    return float(
        sum(
            (a + b) / 2 * (t1 - t0)
            for a, b, t0, t1 in zip(speeds[:-1], speeds[1:], knots[:-1], knots[1:], strict=True)
        )
    )


def pressure_at(t: float) -> float:
    """Pressure (hPa) at time t: the standard atmosphere at the height GRADE * distance."""
    height_m = GRADE * distance_at(t)
    return P0_HPA * (1.0 - height_m / 44_330.8) ** (1.0 / 0.190263)


def nmea(body: str) -> str:
    checksum = reduce(lambda acc, ch: acc ^ ord(ch), body, 0)
    return f"${body}*{checksum:02X}"


HEADER = """#
# Header Description:
#
# Version: v3.0.6.0 Platform: 13 Manufacturer: Google Model: Pixel 7
#
# Raw,utcTimeMillis,TimeNanos,LeapSecond,TimeUncertaintyNanos,FullBiasNanos,BiasNanos,BiasUncertaintyNanos,DriftNanosPerSecond,DriftUncertaintyNanosPerSecond,HardwareClockDiscontinuityCount,Svid,TimeOffsetNanos,State,ReceivedSvTimeNanos,ReceivedSvTimeUncertaintyNanos,Cn0DbHz,PseudorangeRateMetersPerSecond,PseudorangeRateUncertaintyMetersPerSecond,AccumulatedDeltaRangeState,AccumulatedDeltaRangeMeters,AccumulatedDeltaRangeUncertaintyMeters,CarrierFrequencyHz,CarrierCycles,CarrierPhase,CarrierPhaseUncertainty,MultipathIndicator,SnrInDb,ConstellationType,AgcDb,BasebandCn0DbHz,FullInterSignalBiasNanos,FullInterSignalBiasUncertaintyNanos,SatelliteInterSignalBiasNanos,SatelliteInterSignalBiasUncertaintyNanos,CodeType,ChipsetElapsedRealtimeNanos
#
# UncalAccel,utcTimeMillis,elapsedRealtimeNanos,UncalAccelXMps2,UncalAccelYMps2,UncalAccelZMps2,BiasXMps2,BiasYMps2,BiasZMps2
#
# Accel,utcTimeMillis,elapsedRealtimeNanos,AccelXMps2,AccelYMps2,AccelZMps2
#
# OrientationDeg,utcTimeMillis,elapsedRealtimeNanos,yawDeg,rollDeg,pitchDeg
#
# Fix,Provider,LatitudeDegrees,LongitudeDegrees,AltitudeMeters,SpeedMps,AccuracyMeters,BearingDegrees,UnixTimeMillis,SpeedAccuracyMps,BearingAccuracyDegrees,elapsedRealtimeNanos,VerticalAccuracyMeters,MockLocation
#
# Pressure,utcTimeMillis,elapsedRealtimeNanos,pressure_hPa
#
# Status,UnixTimeMillis,SignalCount,SignalIndex,ConstellationType,Svid,CarrierFrequencyHz,Cn0DbHz,AzimuthDegrees,ElevationDegrees,UsedInFix,HasAlmanacData,HasEphemerisData,BasebandCn0DbHz
#
"""

# marker -> the malformed row (tests find their line numbers by these markers)
MALFORMED = {
    "bad_speed": "Fix,GPS,37.42200,-122.08400,12.0,abc,3.0,,1700000003500,0.5,,5003500000000,4.0,0",
    "short_uncal": "UncalAccel,1700000004010,5004010000000,0.1",
    "nan_uncal": "UncalAccel,1700000004011,5004011000000,NaN,0.0,9.81,0.12,-0.04,0.08",
    "garbage": "@@@ this is not a GnssLogger row",
    "bad_pressure": "Pressure,1700000009500,5009500000000,n/a",
    "pressure_jump": "Pressure,1700000012500,5012500000000,990.0000",  # 84 m up in 0.5 s
}
NON_UTF8 = b"UncalAccel,1700000004012,5004012000000,\xff\xfe,0.0,9.81,0.12,-0.04,0.08"
DUPLICATE_FIX_SECOND = 10  # the GPS fix of this second is written twice


def fix_row(provider: str, t: float, accuracy: float) -> str:
    v = speed_at(t)
    east = distance_at(t)
    lat = LAT0
    lon = LON0 + np.degrees(east / (6_371_000.0 * np.cos(np.radians(LAT0))))
    bearing = "90.0" if v > 0.1 else ""
    utc = T0_MS + round(t * 1000)
    elapsed = E0_NS + round(t * 1e9)
    return (
        f"Fix,{provider},{lat:.7f},{lon:.7f},12.0,{v:.2f},{accuracy},{bearing},{utc},0.5,"
        f"{'10.0' if bearing else ''},{elapsed},4.0,0"
    )


def main() -> None:
    rng = np.random.default_rng(7)
    rows: list[tuple[float, int, bytes]] = []  # (time s, order, line) sorted at the end

    def add(t: float, line: str | bytes, order: int = 5) -> None:
        rows.append((t, order, line if isinstance(line, bytes) else line.encode()))

    for second in range(17):
        t = float(second)
        if second in GPS_SECONDS:
            add(t, fix_row("GPS", t, 3.0), 1)
            if second == DUPLICATE_FIX_SECOND:
                add(t, fix_row("GPS", t, 3.0), 1)
            hhmmss = f"2213{20 + second:02d}.00"
            add(
                t + 0.001,
                f"NMEA,{nmea(f'GPGGA,{hhmmss},3725.3200,N,12205.0400,W,1,08,1.0,12.0,M,-30.0,M,,')},{T0_MS + second * 1000 + 1}",
            )
            add(
                t + 0.002,
                f"NMEA,{nmea(f'GPRMC,{hhmmss},A,3725.3200,N,12205.0400,W,{speed_at(t) / 0.514444:.2f},90.0,141123,,,A')},{T0_MS + second * 1000 + 2}",
            )
        add(t + 0.003, fix_row("FLP", t, 5.0), 1)
        if second % 4 == 0:
            add(t + 0.004, fix_row("NLP", t, 20.0), 1)
        for svid in (3, 17):
            add(
                t + 0.005,
                f"Raw,{T0_MS + second * 1000},{second * 10**9},18,0.0,-1380000000000000000,0.5,10.0,1.2,0.1,0,{svid},0.0,16431,{second * 10**9 + 70_000_000},20,35.2,-120.5,0.1,0,0.0,0.0,1575420030.0,,,,0,,1,2.5,32.1,,,,,C,{E0_NS + second * 10**9}",
            )
        add(
            t + 0.006,
            f"Status,{T0_MS + second * 1000},2,0,1,3,1575420030.0,35.2,120.0,45.0,1,1,1,32.1",
        )
        pt = t + PRESSURE_OFFSET_S
        add(
            pt,
            f"Pressure,{T0_MS + round(pt * 1000)},{E0_NS + round(pt * 1e9)},{pressure_at(pt):.4f}",
        )
        add(
            t + 0.007,
            f"OrientationDeg,{T0_MS + second * 1000 + 7},{E0_NS + second * 10**9 + 7_000_000},90.0,0.5,1.2",
        )
    for k in range(-25, 826):  # 50 Hz, 20 ms grid, -0.5 s .. 16.5 s
        t = k * 0.02
        a = accel_at(t)
        x = a + BIAS[0] + rng.normal(0.0, 0.02)
        y = 0.05 * np.sin(t) + BIAS[1]
        z = 9.81 + BIAS[2] + rng.normal(0.0, 0.02)
        utc = T0_MS + k * 20 - SENSOR_CLOCK_LAG_MS
        elapsed = E0_NS + k * 20_000_000
        add(
            t,
            f"UncalAccel,{utc},{elapsed},{x:.4f},{y:.4f},{z:.4f},{BIAS[0]},{BIAS[1]},{BIAS[2]}",
            3,
        )
        if k % 5 == 0:
            add(t, f"Accel,{utc},{elapsed},{a:.4f},{0.05 * np.sin(t):.4f},9.8100", 4)
    add(3.5, MALFORMED["bad_speed"], 1)
    add(4.01, MALFORMED["short_uncal"], 3)
    add(4.011, MALFORMED["nan_uncal"], 3)
    add(4.012, NON_UTF8, 3)
    add(6.5, MALFORMED["garbage"], 9)
    add(9.5, MALFORMED["bad_pressure"], 6)
    add(12.5, MALFORMED["pressure_jump"], 6)
    rows.sort(key=lambda row: (row[0], row[1]))
    with OUT.open("wb") as out:
        out.write(HEADER.encode())
        for _, _, line in rows:
            out.write(line + b"\n")


if __name__ == "__main__":
    main()
