"""Which attitude carries the road's grade in a car: our gyroscope pitch, the phone's own, an AHRS.

    python benchmarks/attitude_sources.py            # the shared iPhone drives
    python benchmarks/attitude_sources.py LOG ...    # any phone logs with a gyroscope
    pip install -e '.[attitude]'                     # imufusion and ahrs, for their rows

Without a barometer, the grade's change through an outage has to come from an attitude:
gravity's share of the forward reading, counts_per_g * (f . up). Three sources are compared
on what each log's GPS says that share was: the forward counts less the GPS speed's change
(the unexplained counts), per epoch, while moving.

- `gyro pitch`: the gyroscope's rate about the lateral axis, its bias taken off, integrated
  (calibration/grade/gyro.py: what `--grade gyro` carries);
- `phone attitude`: the attitude the phone's own fusion logged (Core Motion's yaw, pitch
  and roll on an iPhone, Log.attitude), its up per epoch;
- `imufusion`: x-io's Fusion AHRS (gain 0.5, acceleration rejection 10 degrees, its own
  gyroscope bias at rest), run on the log's samples, where the package is installed;
- `ahrs Madgwick`, `ahrs Mahony`: the `ahrs` package's two complementary filters with
  their defaults (Mahony's integral term learns the gyroscope's bias), where installed.

Per source: the slope of the unexplained counts against the share (1 fits: the share in
the log's own sign, iOS reporting gravity down) and the residual RMS, both with a line in
time beside (a bias that drifts). The calibration (axis, lag, gyro bias) is the
whole log's: a diagnostic of the sources, not a causal replay. An attitude whose tilt
follows the accelerometer takes the car's acceleration for gravity: its slope falls far
short of 1, and through an outage it tilts with every change of speed.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from gpsg_viz.calibration.samples import shift_gps  # noqa: E402
from gpsg_viz.config import ReplayConfig, parse_method  # noqa: E402
from gpsg_viz.logs import read_log  # noqa: E402
from gpsg_viz.logs.model import Log, quaternion_matrix  # noqa: E402
from gpsg_viz.pipeline.prepare import LogPass, calibrate  # noqa: E402
from gpsg_viz.units import GRAVITY_MS2, KMH_PER_MS  # noqa: E402

IPHONE = ROOT.parent / "shared" / "data" / "ikhyd_iphone_car"
MOVING_KMH = 3.0
FUSION_GAIN, FUSION_REJECTION_DEG, FUSION_TIMEOUT_S = 0.5, 10.0, 10.0


def epoch_means(log: Log, sample_time_s: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Each epoch's mean of per-sample `values` (n, 3), over (t_(k-1), t_k]."""
    time_s = log.fixes.time_s
    epoch = np.searchsorted(time_s, sample_time_s, side="left")
    inside = epoch < time_s.size
    sums = np.zeros((time_s.size, values.shape[1]))
    counts = np.zeros(time_s.size)
    np.add.at(sums, epoch[inside], values[inside])
    np.add.at(counts, epoch[inside], 1.0)
    return sums / np.where(counts > 0, counts, np.nan)[:, None]


def fusion_up(log: Log) -> np.ndarray | None:
    """imufusion's gravity direction per sample (None: the package is not installed)."""
    try:
        import imufusion
    except ImportError:
        return None
    time_s = log.accel.time_s
    rate_hz = 1.0 / float(np.median(np.diff(time_s)))
    specific_g = log.accel.counts / log.counts_per_g * (log.gyro.accel_sign or 1.0)
    rates_deg_s = np.degrees(np.nan_to_num(log.gyro.at(time_s)))
    ahrs = imufusion.Ahrs()
    ahrs.set_settings(
        imufusion.AhrsSettings(
            sample_rate=rate_hz,
            convention=imufusion.CONVENTION_NWU,
            gain=FUSION_GAIN,
            gyroscope_range=2000.0,
            acceleration_rejection=FUSION_REJECTION_DEG,
            magnetic_rejection=0.0,
            rejection_timeout=FUSION_TIMEOUT_S,
        )
    )
    bias = imufusion.Bias()
    bias.set_settings(imufusion.BiasSettings(sample_rate=rate_hz))
    up = np.empty((time_s.size, 3))
    previous_s = time_s[0] - 1.0 / rate_hz
    for k, at_s in enumerate(time_s):
        ahrs.set_sample_period(float(at_s - previous_s))
        previous_s = at_s
        rate = bias.update(np.ascontiguousarray(rates_deg_s[k]))
        ahrs.update_no_magnetometer(rate, np.ascontiguousarray(specific_g[k]))
        up[k] = ahrs.get_gravity()
    return up


def ahrs_ups(log: Log) -> dict[str, np.ndarray]:
    """The `ahrs` package's Madgwick and Mahony up per sample (none: not installed)."""
    try:
        from ahrs.filters import Madgwick, Mahony
    except ImportError:
        return {}
    time_s = log.accel.time_s
    rate_hz = 1.0 / float(np.median(np.diff(time_s)))
    specific_ms2 = log.accel.counts / log.counts_per_g * (log.gyro.accel_sign or 1.0) * GRAVITY_MS2
    rates_rad_s = np.nan_to_num(log.gyro.at(time_s))
    found = {}
    for name, kind in (("ahrs Madgwick", Madgwick), ("ahrs Mahony", Mahony)):
        quaternions = kind(gyr=rates_rad_s, acc=specific_ms2, frequency=rate_hz).Q
        found[name] = quaternion_matrix(quaternions)[:, 2, :]  # (w, x, y, z): up's row
    return found


def fit(unexplained: np.ndarray, share: np.ndarray, time_s: np.ndarray) -> tuple[float, float]:
    """(slope, residual RMS counts) of the unexplained counts on the share, with a line."""
    x = np.column_stack([np.ones(share.size), time_s - time_s.mean(), share])
    coef, *_ = np.linalg.lstsq(x, unexplained, rcond=None)
    return float(coef[2]), float(np.std(unexplained - x @ coef))


def sources(path: Path) -> list[tuple[str, float, float]]:
    log = read_log(str(path))
    if log.gyro is None:
        raise SystemExit(f"{path}: no gyroscope in this log")
    config = ReplayConfig(methods=(parse_method("kf"),), gps_lag_s=None, grade="gyro")
    passed = LogPass.of(log, config)
    calibration = calibrate(log, config, passed, len(passed.refits_s))
    forward = calibration.rotation.vector
    time_s, cpg = log.fixes.time_s, log.counts_per_g
    reported = np.where(log.fixes.valid, log.fixes.speed_kmh, np.nan)
    gps_ms = shift_gps(time_s, reported, calibration.gps_lag_s) / KMH_PER_MS
    dt_s = np.r_[np.nan, np.diff(time_s)]
    dv_ms2 = np.r_[np.nan, np.diff(gps_ms)] / dt_s
    unexplained = passed.mean_counts @ forward - dv_ms2 * cpg / GRAVITY_MS2
    moving = np.isfinite(unexplained) & (gps_ms * KMH_PER_MS > MOVING_KMH)
    sign = log.gyro.accel_sign or 1.0  # the counts' sign against the specific force
    shares: dict[str, np.ndarray] = {}
    if calibration.gyro is not None:
        turned = np.where(np.isfinite(dt_s), calibration.gyro.rate_counts_per_s * dt_s, 0.0)
        shares["gyro pitch"] = np.cumsum(turned)
    if log.attitude is not None:
        up = epoch_means(log, log.attitude.time_s, log.attitude.up())
        shares["phone attitude"] = sign * cpg * (up @ forward)
    fused = {"imufusion": fusion_up(log), **ahrs_ups(log)}
    for name, per_sample in fused.items():
        if per_sample is not None:
            up = epoch_means(log, log.accel.time_s, per_sample)
            shares[name] = sign * cpg * (up @ forward)
    rows = []
    for name, share in shares.items():
        use = moving & np.isfinite(share)
        slope, rms = fit(unexplained[use], share[use], time_s[use])
        rows.append((name, slope, rms))
    rows.append(("(none: the counts' own spread)", math.nan, float(np.std(unexplained[moving]))))
    return rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("logs", nargs="*", type=Path)
    args = parser.parse_args()
    logs = args.logs or sorted(IPHONE.glob("*.csv"))
    if not logs:
        print(f"no logs given and none in {IPHONE}")
        return 0
    print("| log | source | slope (1 fits) | residual RMS counts |")
    print("|---|---|---|---|")
    for path in logs:
        for name, slope, rms in sources(path):
            slope_text = "" if math.isnan(slope) else f"{slope:+.2f}"
            print(f"| {path.name} | {name} | {slope_text} | {rms:.2f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
