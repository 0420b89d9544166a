"""Seeded synthetic replica of the thesis drive (METHOD.md sections 1-4).

A GPS + MMA7455L car log with a known truth, so every method can be scored
against the true speed. Pure numpy: the recorder and CLI live elsewhere.

The motion is described by a piecewise-linear acceleration (trapezoids: ramp up,
hold, ease off), so speed is piecewise ~linear like the thesis curves and every
quantity is evaluated in closed form at any time, vectorised, for logs of any
length. The 125 s cycle repeats back to back for longer drives.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

G_MPS2 = 9.81  # the thesis's g: counts * 9.81 / 64
EARTH_RADIUS_M = 6_371_000.0
KMH_PER_MPS = 3.6
COUNTS_MIN, COUNTS_MAX = -128, 127  # MMA7455L 8-bit mode, +-2 g

# One cycle of the thesis drive [4.2.1]: (start_s, ramp_up_s, hold_s, ease_off_s,
# speed change as a fraction of the cruise speed). Standing 0-18 s, accelerate,
# cruise, brake to a stop near 68 s, stand, accelerate from 80 s, cruise, brake to
# a stop at 119.5 s, stand to the end of the cycle.
CYCLE_S = 125.0
_PHASES: tuple[tuple[float, float, float, float, float], ...] = (
    (18.0, 1.0, 5.0, 6.5, +1.0),  # 18-30.5 s: ~1.44 m/s^2, easing off into cruise
    (56.5, 1.5, 6.5, 3.0, -1.0),  # 56.5-67.5 s: brake ~1.44 m/s^2 to a stop
    (80.0, 1.0, 5.5, 6.5, +1.0),  # 80-93 s: ~1.37 m/s^2
    (109.0, 1.5, 6.0, 3.0, -1.0),  # 109-119.5 s: brake ~1.53 m/s^2; GPS reads 0 by 125 s
)


@dataclass(frozen=True)
class DriveParams:
    """Everything that shapes a simulated drive; same params (seed included) give the same log."""

    seed: int = 2009
    duration_s: float = 125.0
    accel_hz: int = 1  # accelerometer samples per 1 Hz GPS epoch
    gps_lag_s: float = 5.0  # GPS reports the true speed this late [4.2.1]
    counts_per_g: int = 64
    static_bias_counts: float = -0.137  # forward-axis bias in neutral [4.1]
    gear_change_s: float = 7.0  # neutral -> drive; the bias changes here
    drive_bias_counts: float = 0.6  # forward-axis bias in gear (engine vibration)
    accel_noise_standing_counts: float = 0.5  # noise sigma per sample, car at rest
    accel_noise_driving_counts: float = 1.0  # noise sigma per sample, car moving
    gps_speed_noise_kmh: float = 0.4
    gps_position_noise_m: float = 1.0  # only while moving, like a SiRF static filter
    cruise_speed_kmh: float = 45.5
    start_lat_deg: float = 24.78
    start_lon_deg: float = 121.0
    course_deg: float = 90.0  # the road runs east
    start_utc: str = "2009-03-01T08:00:00"  # first GPS fix

    def __post_init__(self) -> None:
        if int(self.accel_hz) != self.accel_hz or self.accel_hz < 1:
            raise ValueError(f"accel_hz must be a positive integer, got {self.accel_hz}")
        if self.duration_s < 0:
            raise ValueError(f"duration_s must be >= 0, got {self.duration_s}")
        if self.counts_per_g <= 0:
            raise ValueError(f"counts_per_g must be > 0, got {self.counts_per_g}")
        if self.gps_lag_s < 0:
            raise ValueError(f"gps_lag_s must be >= 0, got {self.gps_lag_s}")

    @property
    def n_epochs(self) -> int:
        """GPS fixes at t = 0, 1, ..., floor(duration_s)."""
        return int(np.floor(self.duration_s)) + 1


@dataclass(frozen=True, eq=False)
class SimulatedDrive:
    """The drive's truth per epoch plus what the devices reported.

    Sample i belongs to epoch i // samples_per_epoch; its time is in
    (t_(k-1), t_k], the last one exactly at the fix (epoch 0's samples precede t=0).
    """

    epoch_time_s: np.ndarray  # (n_epochs,) float, 0, 1, 2, ...
    true_speed_mps: np.ndarray  # (n_epochs,)
    gps_speed_mps: np.ndarray  # (n_epochs,) delayed, noisy, >= 0, exactly 0 at rest
    true_east_m: np.ndarray  # (n_epochs,) distance east of the start
    gps_east_m: np.ndarray  # (n_epochs,) delayed (and noisy while moving)
    lat_deg: np.ndarray  # (n_epochs,) true, the road follows a parallel
    true_lon_deg: np.ndarray  # (n_epochs,)
    gps_lat_deg: np.ndarray  # (n_epochs,)
    gps_lon_deg: np.ndarray  # (n_epochs,)
    course_deg: np.ndarray  # (n_epochs,)
    accel_counts: np.ndarray  # (n_samples, 3) int16, x forward, y lateral, z up
    accel_tick_ms: np.ndarray  # (n_samples,) int64 device tick, 1000 at t = 0
    samples_per_epoch: int

    @property
    def true_speed_kmh(self) -> np.ndarray:
        return self.true_speed_mps * KMH_PER_MPS

    @property
    def gps_speed_kmh(self) -> np.ndarray:
        return self.gps_speed_mps * KMH_PER_MPS

    @property
    def accel_time_s(self) -> np.ndarray:
        """Sample times on the GPS clock, from the device tick."""
        return (self.accel_tick_ms - 1000) / 1000.0


def _cycle_knots(params: DriveParams) -> tuple[np.ndarray, np.ndarray]:
    """Knot times and accelerations (m/s^2) of one cycle's piecewise-linear acceleration."""
    cruise_mps = params.cruise_speed_kmh / KMH_PER_MPS
    times = [0.0]
    accels = [0.0]
    for start_s, up_s, hold_s, ease_s, dv_frac in _PHASES:
        # trapezoid area = peak * (up/2 + hold + ease/2) must equal the speed change
        peak_mps2 = dv_frac * cruise_mps / (up_s / 2 + hold_s + ease_s / 2)
        times += [
            start_s,
            start_s + up_s,
            start_s + up_s + hold_s,
            start_s + up_s + hold_s + ease_s,
        ]
        accels += [0.0, peak_mps2, peak_mps2, 0.0]
    times.append(CYCLE_S)
    accels.append(0.0)
    return np.asarray(times), np.asarray(accels)


def true_motion(t_s: np.ndarray, params: DriveParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """True (acceleration m/s^2, speed m/s, distance m) at times t_s, in closed form.

    Before t = 0 the car stands at the start. Exact integration of the
    piecewise-linear acceleration keeps 24 h drives drift-free and vectorised.
    """
    t_s = np.asarray(t_s, dtype=np.float64)
    knot_t, knot_a = _cycle_knots(params)
    dt_knot = np.diff(knot_t)
    slope = np.divide(np.diff(knot_a), dt_knot, out=np.zeros_like(dt_knot), where=dt_knot > 0)
    # speed and distance at each knot, exact for linear acceleration between knots
    knot_v = np.concatenate([[0.0], np.cumsum((knot_a[:-1] + knot_a[1:]) / 2 * dt_knot)])
    dx = knot_v[:-1] * dt_knot + knot_a[:-1] * dt_knot**2 / 2 + slope * dt_knot**3 / 6
    knot_x = np.concatenate([[0.0], np.cumsum(dx)])
    cycle_m = knot_x[-1]

    t_pos = np.maximum(t_s, 0.0)
    n_cycle = np.floor(t_pos / CYCLE_S)
    tau = t_pos - n_cycle * CYCLE_S
    seg = np.clip(np.searchsorted(knot_t, tau, side="right") - 1, 0, len(dt_knot) - 1)
    d = tau - knot_t[seg]
    a0, j = knot_a[seg], slope[seg]
    accel = a0 + j * d
    speed = knot_v[seg] + a0 * d + j * d**2 / 2
    dist = n_cycle * cycle_m + knot_x[seg] + knot_v[seg] * d + a0 * d**2 / 2 + j * d**3 / 6
    # float round-off must not leave a standing car creeping
    speed = np.where(speed < 1e-9, 0.0, speed)
    accel = np.where(speed == 0.0, np.maximum(accel, 0.0), accel)
    accel = np.where(np.abs(accel) < 1e-12, 0.0, accel)
    return accel, speed, dist


def road_grade_rad(east_m: np.ndarray, params: DriveParams) -> np.ndarray:
    """Road pitch (rad, uphill > 0) along the road: flat for now.

    The hook hills will use: the accelerometer model already feeds it into the
    forward (g sin) and vertical (g cos) axes.
    """
    del params
    return np.zeros_like(np.asarray(east_m, dtype=np.float64))


def accel_bias_counts(t_s: np.ndarray, params: DriveParams) -> np.ndarray:
    """Forward-axis bias at t_s: static in neutral, engine-driven after the gear change."""
    t_s = np.asarray(t_s, dtype=np.float64)
    return np.where(t_s < params.gear_change_s, params.static_bias_counts, params.drive_bias_counts)


def _east_to_lon_deg(east_m: np.ndarray, params: DriveParams) -> np.ndarray:
    return params.start_lon_deg + np.degrees(
        east_m / (EARTH_RADIUS_M * np.cos(np.radians(params.start_lat_deg)))
    )


_SAMPLE_BLOCK = 1 << 20  # samples per generation block: bounds float temporaries (~100 MB)


def simulate_drive(params: DriveParams) -> SimulatedDrive:
    """Simulate the drive: 1 Hz truth and GPS fixes, accel_hz accelerometer samples per epoch."""
    ss = np.random.SeedSequence(params.seed)
    gps_rng, accel_rng = (np.random.default_rng(s) for s in ss.spawn(2))

    n_ep = params.n_epochs
    epoch_t = np.arange(n_ep, dtype=np.float64)
    _, true_v, true_x = true_motion(epoch_t, params)
    _, lag_v, lag_x = true_motion(epoch_t - params.gps_lag_s, params)

    moving = lag_v > 0
    gps_v = lag_v + gps_rng.normal(0.0, params.gps_speed_noise_kmh / KMH_PER_MPS, n_ep)
    gps_v = np.where(moving, np.maximum(gps_v, 0.0), 0.0)
    gps_x = lag_x + np.where(moving, gps_rng.normal(0.0, params.gps_position_noise_m, n_ep), 0.0)

    hz = int(params.accel_hz)
    n_s = n_ep * hz
    counts = np.empty((n_s, 3), dtype=np.int16)
    # tick in ms: epoch k's j-th sample at t = k - 1 + (j+1)/hz, tick = 1000 * (t + 1)
    sub_ms = (np.arange(1, hz + 1, dtype=np.int64) * 1000 + hz // 2) // hz
    tick = (np.arange(n_ep, dtype=np.int64)[:, None] * 1000 + sub_ms[None, :]).ravel()
    cpg = params.counts_per_g
    for lo in range(0, n_s, _SAMPLE_BLOCK):
        hi = min(lo + _SAMPLE_BLOCK, n_s)
        i = np.arange(lo, hi, dtype=np.int64)
        t = (i // hz - 1).astype(np.float64) + ((i % hz) + 1) / hz
        a, v, x = true_motion(t, params)
        grade = road_grade_rad(x, params)
        sigma = np.where(
            v > 0, params.accel_noise_driving_counts, params.accel_noise_standing_counts
        )
        noise = accel_rng.standard_normal((hi - lo, 3)) * sigma[:, None]
        fx = (a + G_MPS2 * np.sin(grade)) / G_MPS2 * cpg + accel_bias_counts(t, params)
        fz = np.cos(grade) * cpg
        block = noise
        block[:, 0] += fx
        block[:, 2] += fz
        np.rint(block, out=block)
        np.clip(block, COUNTS_MIN, COUNTS_MAX, out=block)
        counts[lo:hi] = block

    lat = np.full(n_ep, params.start_lat_deg)
    return SimulatedDrive(
        epoch_time_s=epoch_t,
        true_speed_mps=true_v,
        gps_speed_mps=gps_v,
        true_east_m=true_x,
        gps_east_m=gps_x,
        lat_deg=lat,
        true_lon_deg=_east_to_lon_deg(true_x, params),
        gps_lat_deg=lat.copy(),
        gps_lon_deg=_east_to_lon_deg(gps_x, params),
        course_deg=np.full(n_ep, params.course_deg),
        accel_counts=counts,
        accel_tick_ms=tick,
        samples_per_epoch=hz,
    )
