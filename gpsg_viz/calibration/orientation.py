"""The car's forward axis in the sensor frame, for a phone not aligned with the car (issue 3).

`--forward auto` finds it from the drive itself, in the same spirit as the GPS
lag estimator (lag.py): between two consecutive fixes the GPS speed change over
dt is the car's mean forward acceleration, and the accelerometer's mean over the
same (lag-shifted) interval is that acceleration seen in sensor axes.

1. Gravity is the direction of the mean reading. The mount is fixed during a
   drive, so the mean is the best low-pass there is. The drive's own mean
   forward acceleration (net speed change / duration), its mean lateral one and
   a constant sensor bias tilt it by their size over 1 g: 0.1 m/s^2 or 1 count
   of 64 is under a degree.
2. The forward axis lies in the plane orthogonal to gravity (a car drives
   level on average), so only a 2-D direction is unknown. Constraining it
   keeps vertical vibration and pitch out of the estimate.
3. Per fix interval, the mean horizontal acceleration (2-D) is regressed on the
   GPS dv/dt by least squares with an intercept: dv/dt ~ a_h @ w + c. Ordinary
   least squares gives the linear combination with the highest Pearson
   correlation, the intercept absorbs any constant bias, and lateral
   (centripetal) acceleration drops out because it does not predict dv/dt even
   where it correlates with the forward one (braking into turns). The forward
   axis is w / |w| lifted back to 3-D; its sign makes the projection rise with
   the GPS speed, whatever sign convention the sensor uses (iOS reports minus
   the specific force: its forward vector and gravity both come out negated).

The axis depends on the GPS lag: with the lag wrong by a second or two, the
lateral acceleration of turns (cars brake into them and speed up out of them)
leaks into the fit and turns the axis by 5-40 degrees on the iPhone logs. When
the lag is not known, `estimate_forward_and_lag` finds both.

The result is reliable when the GPS speed spans MIN_MOTION_KMH, at least
MIN_PAIRS intervals overlap the samples, the mean reading is about 1 g (so
gravity is in the data and counts_per_g is right) and the correlation reaches
min_correlation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gpsg_viz.calibration.lag import (
    MAX_PAIR_GAP_S,
    MIN_MOTION_KMH,
    MIN_PAIRS,
    LagEstimate,
    candidate_lags,
    estimate_gps_lag,
)
from gpsg_viz.logs.model import AXES, parse_axis
from gpsg_viz.units import GRAVITY_MS2, KMH_PER_MS

DEFAULT_MIN_CORRELATION = 0.5
STANDING_MS = 0.5  # mean speed of an interval under which the car is taken not to turn
# where the rotation fit's lateral acceleration comes from (ForwardAxis.lateral)
LATERAL_YAW, LATERAL_COURSE, LATERAL_TRACK = "gyro_yaw", "course", "track"
LATERAL_WORDS = {
    LATERAL_YAW: "the gyroscope's yaw",
    LATERAL_COURSE: "the GPS course",
    LATERAL_TRACK: "the track's bearings",
}
MIN_TURN_SPEED_MS = 5.0  # a gyroscope's yaw meets the course's turns above this speed
AXIS_LABEL_MAX_DEG = 10.0  # a vector within this of a sensor axis is labelled by that axis
GRAVITY_RANGE_G = (0.75, 1.25)  # the mean reading must be about 1 g to hold gravity
_TIME_TOL_S = 1e-9

_FORWARD_HELP = "expected auto, an axis (+x, -x, +y, -y, +z, -z) or a vector such as 0.1,-1,0"


@dataclass(frozen=True)
class ForwardAxis:
    """The estimated forward axis and the evidence for it.

    `vector` is the sensor-frame direction whose reading rises when the car
    speeds up: the best guess even when not reliable, NaN when nothing could be
    estimated (no motion, too few intervals, no gravity in the data).
    `gravity` is the direction of the mean reading, i.e. how the sensor reports
    gravity (+1 g "up" for specific-force sensors such as the thesis board and
    Android, "down" for iOS), NaN without samples.
    """

    vector: np.ndarray  # (3,) unit vector in the sensor frame (x, y, z)
    gravity: np.ndarray  # (3,) unit vector, direction of the mean reading
    correlation: float  # Pearson r of the forward projection with GPS dv/dt over fix intervals
    reliable: bool
    reason: str | None  # why not reliable, None when reliable
    label: str  # "+x" when within AXIS_LABEL_MAX_DEG of a sensor axis, else "(0.12, -0.99, 0.05)"
    angle_sigma_deg: float = float("nan")  # 1-sigma of its heading in the plane (rotation fit)
    # the rotation fit's lateral acceleration: LATERAL_YAW, LATERAL_COURSE or LATERAL_TRACK
    lateral: str = ""
    residual_ms2: float = float("nan")  # the rotation fit's misfit, rms per component


def nearest_axis(vector: np.ndarray) -> tuple[str, float]:
    """The signed sensor axis closest to `vector` and the angle to it, degrees."""
    v = np.asarray(vector, dtype=np.float64)
    norm = float(np.linalg.norm(v))
    if v.shape != (3,) or not (np.isfinite(norm) and norm > 0):
        return "none", float("nan")
    i = int(np.argmax(np.abs(v)))
    cos = float(np.clip(abs(v[i]) / norm, -1.0, 1.0))
    return ("+" if v[i] > 0 else "-") + AXES[i], float(np.degrees(np.arccos(cos)))


def axis_label(vector: np.ndarray) -> str:
    """`+y` when within AXIS_LABEL_MAX_DEG of a sensor axis, else the components to 2 decimals.

    Either form parses back with `parse_forward`.
    """
    name, angle_deg = nearest_axis(vector)
    if name == "none":
        return name
    if angle_deg <= AXIS_LABEL_MAX_DEG:
        return name
    v = np.asarray(vector, dtype=np.float64)
    v = v / np.linalg.norm(v) + 0.0  # + 0.0 turns -0.0 into 0.0
    return "(" + ", ".join(f"{c:.2f}" for c in v) + ")"


def parse_forward(spec: str) -> np.ndarray | None:
    """`--forward` value -> unit vector in the sensor frame; None for `auto`.

    Accepts an axis with optional sign (`+x`, `-y`, `z`) or three numbers
    separated by commas, optionally in parentheses (so an `axis_label` parses
    back). Raises ValueError with the accepted forms otherwise.
    """
    text = spec.strip().lower()
    if text == "auto":
        return None
    if text.lstrip("+-") in AXES:
        try:
            index, sign = parse_axis(text)  # the axis grammar the log metadata uses too
        except ValueError:
            raise ValueError(f"forward {spec!r}: {_FORWARD_HELP}") from None
        vector = np.zeros(3)
        vector[index] = sign
        return vector
    body = text.removeprefix("(").removesuffix(")")
    parts = [p.strip() for p in body.split(",")]
    if len(parts) != 3:
        raise ValueError(f"forward {spec!r}: {_FORWARD_HELP}")
    try:
        vector = np.array([float(p) for p in parts])
    except ValueError:
        raise ValueError(f"forward {spec!r}: {_FORWARD_HELP}") from None
    norm = float(np.linalg.norm(vector))
    if not np.all(np.isfinite(vector)) or not norm > 0:
        raise ValueError(f"forward {spec!r}: the vector must be finite and not zero")
    return vector / norm


def project(accel_counts: np.ndarray, vector: np.ndarray) -> np.ndarray:
    """Forward counts per sample: each (x, y, z) reading dotted with the unit forward vector.

    The vector is normalised here, so a hand-written one cannot rescale the counts.
    """
    a = np.asarray(accel_counts, dtype=np.float64)
    v = np.asarray(vector, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"accel_counts must be (n, 3), got {a.shape}")
    norm = float(np.linalg.norm(v)) if v.shape == (3,) else float("nan")
    if not (np.isfinite(norm) and norm > 0):
        raise ValueError(f"forward vector must be 3 finite numbers, not all zero, got {vector!r}")
    return a @ (v / norm)


def _plane_basis(gravity: np.ndarray) -> np.ndarray:
    """(2, 3) orthonormal basis of the plane orthogonal to the unit vector `gravity`."""
    seed = np.zeros(3)
    seed[int(np.argmin(np.abs(gravity)))] = 1.0  # the axis least aligned with gravity
    e1 = seed - (seed @ gravity) * gravity
    e1 /= np.linalg.norm(e1)
    return np.stack([e1, np.cross(gravity, e1)])


def _pearson(x: np.ndarray, y: np.ndarray) -> float:
    """Pearson r, 0 where undefined."""
    x, y = x - x.mean(), y - y.mean()
    den = float(np.sqrt((x @ x) * (y @ y)))
    return float(np.clip((x @ y) / den, -1.0, 1.0)) if den > 0 else 0.0


@dataclass(frozen=True)
class _Drive:
    """Lag-independent inputs of the fit: fixes, and running sums of the horizontal samples."""

    fix_t: np.ndarray  # valid fixes, sorted, s
    gps_ms: np.ndarray  # m/s
    sample_t: np.ndarray  # sorted, s
    running_ms2: np.ndarray  # (n + 1, 2): sum of the first i horizontal samples, mean removed
    basis: np.ndarray  # (2, 3) orthonormal basis of the horizontal plane
    gravity: np.ndarray


def _prepare(
    fix_time_s: np.ndarray,
    gps_kmh: np.ndarray,
    sample_time_s: np.ndarray,
    accel_counts: np.ndarray,
    counts_per_g: float,
) -> _Drive | ForwardAxis:
    """Validate, find gravity and the horizontal plane; a ForwardAxis when nothing can be fitted.

    Samples are projected on the plane before summing: the fit only needs the
    interval means of the two horizontal components, and a projection commutes
    with a mean, so every candidate lag reuses one running sum.
    """
    fix_t = np.asarray(fix_time_s, dtype=np.float64)
    gps = np.asarray(gps_kmh, dtype=np.float64)
    t = np.asarray(sample_time_s, dtype=np.float64)
    a = np.asarray(accel_counts, dtype=np.float64)
    if fix_t.ndim != 1 or fix_t.shape != gps.shape:
        raise ValueError("fix_time_s and gps_kmh must be 1-D and the same length")
    if t.ndim != 1 or a.shape != (t.size, 3):
        raise ValueError(f"sample_time_s (n,) and accel_counts (n, 3) must pair up, got {a.shape}")
    if not (np.isfinite(counts_per_g) and counts_per_g > 0):
        raise ValueError(f"counts_per_g must be > 0, got {counts_per_g}")

    nan3 = np.full(3, np.nan)
    ok = np.isfinite(t) & np.all(np.isfinite(a), axis=1)
    if not ok.all():
        t, a = t[ok], a[ok]
    if t.size < 2:
        return ForwardAxis(nan3, nan3, 0.0, False, "too few accelerometer samples", "none")
    if np.any(np.diff(t) < 0):
        order = np.argsort(t, kind="stable")
        t, a = t[order], a[order]

    mean_counts = a.mean(axis=0)
    mean_g = float(np.linalg.norm(mean_counts)) / counts_per_g
    gravity = mean_counts / np.linalg.norm(mean_counts) if mean_g > 0 else nan3
    if not GRAVITY_RANGE_G[0] <= mean_g <= GRAVITY_RANGE_G[1]:
        reason = (
            f"mean acceleration is {mean_g:.2f} g, not about 1 g: the readings must include "
            f"gravity and counts_per_g ({counts_per_g:g}) must match them"
        )
        return ForwardAxis(nan3, gravity, 0.0, False, reason, "none")

    good = np.isfinite(fix_t) & np.isfinite(gps)
    fix_t, gps_ms = fix_t[good], gps[good] / KMH_PER_MS
    if fix_t.size < 2 or np.ptp(gps_ms) * KMH_PER_MS < MIN_MOTION_KMH:
        reason = f"no motion in the log (GPS speed varies by less than {MIN_MOTION_KMH:g} km/h)"
        return ForwardAxis(nan3, gravity, 0.0, False, reason, "none")
    if np.any(np.diff(fix_t) < 0):
        order = np.argsort(fix_t, kind="stable")
        fix_t, gps_ms = fix_t[order], gps_ms[order]

    basis = _plane_basis(gravity)
    running = np.zeros((t.size + 1, 2))
    for j in range(2):  # one column at a time: temporaries stay (n,)
        direction_ms2 = basis[j] * (GRAVITY_MS2 / counts_per_g)
        np.cumsum(a @ direction_ms2 - mean_counts @ direction_ms2, out=running[1:, j])
    return _Drive(fix_t, gps_ms, t, running, basis, gravity)


def _fix_intervals(
    drive: _Drive, gps_lag_s: float, usable: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | str:
    """The fix intervals both fits compare, shifted back by the lag: the samples' index
    range of each (lo, hi), which intervals are kept, and GPS's dv/dt over them, m/s^2;
    or why there are too few. `usable` (per interval) narrows the kept ones."""
    t = drive.sample_t
    start, end = drive.fix_t[:-1] - gps_lag_s, drive.fix_t[1:] - gps_lag_s
    gap_s = end - start
    lo = np.searchsorted(t, start, side="right")
    hi = np.searchsorted(t, end, side="right")
    keep = (gap_s > 0) & (gap_s <= MAX_PAIR_GAP_S) & (hi > lo)
    if usable is not None:
        keep &= usable
    keep &= (start >= t[0] - _TIME_TOL_S) & (end <= t[-1] + _TIME_TOL_S)
    if np.count_nonzero(keep) < MIN_PAIRS:
        return f"too few GPS fix intervals overlap the accelerometer (need {MIN_PAIRS})"
    observed_ms2 = np.diff(drive.gps_ms)[keep] / gap_s[keep]
    if not np.ptp(observed_ms2) > 0:
        return "no motion in the log (GPS speed never changes between fixes)"
    return lo[keep], hi[keep], keep, observed_ms2


def _fit(drive: _Drive, gps_lag_s: float, min_correlation: float) -> ForwardAxis:
    """The least-squares horizontal direction for one GPS lag (see the module docstring)."""
    nan3 = np.full(3, np.nan)

    def unestimated(reason: str) -> ForwardAxis:
        return ForwardAxis(nan3, drive.gravity, 0.0, False, reason, "none")

    found = _fix_intervals(drive, gps_lag_s)
    if isinstance(found, str):
        return unestimated(found)
    lo, hi, _, observed_ms2 = found

    horizontal_ms2 = (drive.running_ms2[hi] - drive.running_ms2[lo]) / (hi - lo)[:, None]
    x = horizontal_ms2 - horizontal_ms2.mean(axis=0)
    y = observed_ms2 - observed_ms2.mean()
    w = np.linalg.lstsq(x, y, rcond=None)[0]
    w_norm = float(np.linalg.norm(w))
    if not (np.isfinite(w_norm) and w_norm > 0):
        return unestimated("the accelerometer shows no horizontal acceleration")
    direction = w / w_norm
    vector = direction @ drive.basis
    vector /= np.linalg.norm(vector)
    correlation = _pearson(x @ direction, y)
    label = axis_label(vector)
    if correlation < min_correlation:
        reason = (
            f"forward acceleration explains the GPS speed changes poorly "
            f"(r = {correlation:.2f} < {min_correlation:g})"
        )
        return ForwardAxis(vector, drive.gravity, correlation, False, reason, label)
    return ForwardAxis(vector, drive.gravity, correlation, True, None, label)


def estimate_forward_axis(
    fix_time_s: np.ndarray,
    gps_kmh: np.ndarray,
    sample_time_s: np.ndarray,
    accel_counts: np.ndarray,
    counts_per_g: float,
    gps_lag_s: float = 0.0,
    min_correlation: float = DEFAULT_MIN_CORRELATION,
) -> ForwardAxis:
    """Estimate the car's forward axis in the sensor frame (see the module docstring).

    fix_time_s/gps_kmh: one entry per fix, NaN speed where there is no GPS.
    sample_time_s/accel_counts (n, 3): every raw reading on the same timeline,
    gravity and bias included. With gps_lag_s = L the speed change between
    fixes at t_(k-1) and t_k is compared with the samples in
    (t_(k-1) - L, t_k - L], as METHOD.md section 9 shifts the GPS.
    """
    if not np.isfinite(gps_lag_s):
        raise ValueError(f"gps_lag_s must be finite, got {gps_lag_s}")
    drive = _prepare(fix_time_s, gps_kmh, sample_time_s, accel_counts, counts_per_g)
    if isinstance(drive, ForwardAxis):
        return drive
    return _fit(drive, gps_lag_s, min_correlation)


def estimate_forward_and_lag(
    fix_time_s: np.ndarray,
    gps_kmh: np.ndarray,
    sample_time_s: np.ndarray,
    accel_counts: np.ndarray,
    counts_per_g: float,
    max_lag_s: float = 10.0,
    min_correlation: float = DEFAULT_MIN_CORRELATION,
    coarse_step_s: float = 0.5,
) -> tuple[ForwardAxis, LagEstimate]:
    """Forward axis and GPS lag together, for `--forward auto` with `--gps-lag auto`.

    Each needs the other: lag.py needs the forward acceleration, and the axis
    fit needs the lag (at a lag 8 s wrong the fit even points backwards). So
    the axis is first fitted at every lag of a coarse grid (cheap: one running
    sum serves them all) and the best-correlated one is handed to lag.py, which
    refines the lag and judges it; the axis is then refitted at that lag. When
    lag.py finds no reliable lag (it reports 0), the axis of the coarse best
    lag is returned with it.
    """
    lag_unknown = LagEstimate(
        0.0, 0.0, False, "no forward axis to estimate the lag with", np.zeros(1), np.zeros(1)
    )
    drive = _prepare(fix_time_s, gps_kmh, sample_time_s, accel_counts, counts_per_g)
    if isinstance(drive, ForwardAxis):
        return drive, lag_unknown
    fits = [
        _fit(drive, lag_s, min_correlation) for lag_s in candidate_lags(max_lag_s, coarse_step_s)
    ]
    best = max(fits, key=lambda fit: fit.correlation)
    if not np.all(np.isfinite(best.vector)):
        return best, lag_unknown
    forward_ms2 = project(accel_counts, best.vector) * (GRAVITY_MS2 / counts_per_g)
    lag = estimate_gps_lag(fix_time_s, gps_kmh, sample_time_s, forward_ms2, max_lag_s)
    if not lag.reliable:
        return best, lag
    return _fit(drive, lag.lag_s, min_correlation), lag


def lateral_ms2(
    fix_time_s: np.ndarray, speed_kmh: np.ndarray, course_deg: np.ndarray, centred: bool
) -> np.ndarray:
    """The car's lateral (rightward) acceleration over each fix interval (t_(k-1), t_k]:
    speed times turn rate, v * dpsi/dt, NaN where the course is unknown at either end.

    `course_deg` is the course at each fix (`centred` False: RMC's course over ground,
    at t_k) or the bearing from fix k-1 to fix k (`centred` True: a track's, which
    stands for the middle of that interval). The course at t_k is then the circular
    mean of the bearings into and out of fix k, which needs fix k + 1. A car standing
    (mean speed under 0.5 m/s) turns nothing: 0 there, whatever the course says.
    """
    t = np.asarray(fix_time_s, dtype=np.float64)
    v_ms = np.asarray(speed_kmh, dtype=np.float64) / KMH_PER_MS
    psi = np.radians(np.asarray(course_deg, dtype=np.float64))
    if centred:  # the heading at t_k between the bearings of the intervals on either side
        east = np.sin(psi[:-1]) + np.sin(psi[1:])
        north = np.cos(psi[:-1]) + np.cos(psi[1:])
        psi = np.r_[np.arctan2(east, north), np.nan]
    turn = (np.diff(psi) + np.pi) % (2 * np.pi) - np.pi
    mean_ms = 0.5 * (v_ms[1:] + v_ms[:-1])
    with np.errstate(invalid="ignore", divide="ignore"):
        lateral = mean_ms * turn / np.diff(t)
    return np.where(mean_ms < STANDING_MS, 0.0, lateral)


def yaw_lateral_ms2(
    speed_kmh: np.ndarray, yaw_rad_s: np.ndarray, course_lateral_ms2: np.ndarray
) -> np.ndarray:
    """The car's lateral acceleration over each fix interval from a gyroscope: speed times
    yaw rate, v * (omega - bias), where GPS's course gives it only from its turn between two
    fixes (`lateral_ms2`), noisy at low speed and where the track's bearings stand in.

    `yaw_rad_s`: per fix interval, the gyroscope's mean rate about the accelerometer's mean
    reading over it (the lag-shifted interval the accelerometer's mean is taken over), NaN
    where unknown; `course_lateral_ms2` is lateral_ms2 of the same intervals. The rate's
    sign about the reading depends on how the sensor reports gravity (iOS: down), and its
    bias is the phone's: both come from GPS's turns, the rate against the course's turn
    rate where the car moves (sign by their covariance, bias as the median difference),
    else the bias is the median rate standing. The rotation fit needs neither sign (a
    lateral flipped flips its rotation's second column only), but where the gyroscope
    does not cover an interval the course's value stands in, in the same sign.
    """
    v_ms = np.asarray(speed_kmh, dtype=np.float64) / KMH_PER_MS
    yaw = np.asarray(yaw_rad_s, dtype=np.float64)
    course = np.asarray(course_lateral_ms2, dtype=np.float64)
    mean_ms = 0.5 * (v_ms[1:] + v_ms[:-1])
    if yaw.shape != mean_ms.shape or course.shape != mean_ms.shape:
        raise ValueError("yaw_rad_s and course_lateral_ms2 must have one value per fix interval")
    with np.errstate(invalid="ignore", divide="ignore"):
        turn = course / mean_ms
    moving = np.isfinite(yaw) & np.isfinite(turn) & (mean_ms >= MIN_TURN_SPEED_MS)
    sign, bias = 1.0, 0.0
    if moving.any():
        y, u = yaw[moving], turn[moving]
        sign = 1.0 if float((y - y.mean()) @ (u - u.mean())) >= 0.0 else -1.0
        bias = float(np.median(y - sign * u))
    else:
        standing = np.isfinite(yaw) & (mean_ms < STANDING_MS)
        if standing.any():
            bias = float(np.median(yaw[standing]))
    lateral = sign * (yaw - bias) * mean_ms
    lateral = np.where(np.isfinite(lateral), lateral, course)
    return np.where(mean_ms < STANDING_MS, 0.0, lateral)


def estimate_forward_rotation(
    fix_time_s: np.ndarray,
    gps_kmh: np.ndarray,
    lateral: np.ndarray,
    sample_time_s: np.ndarray,
    accel_counts: np.ndarray,
    counts_per_g: float,
    gps_lag_s: float = 0.0,
    min_correlation: float = DEFAULT_MIN_CORRELATION,
) -> ForwardAxis:
    """The forward axis as the rotation of the horizontal plane that maps the car's
    acceleration seen by GPS, (forward dv/dt, lateral v * dpsi/dt) per fix interval, onto
    the accelerometer's mean horizontal reading there (orthogonal Procrustes, 2-D).

    The least-squares regression of `estimate_forward_axis` weighs each horizontal
    direction by the inverse of its variance: on a drive without turns the lateral
    direction barely varies, so its weight is free and noise turns the axis by tens of
    degrees (45 degrees on the first minute of the iPhone's sample_trip, which has no
    turn) while the correlation stays high. A rotation has one parameter whatever the
    drive: the accelerometer reads the car's horizontal acceleration turned by a fixed
    angle (and mirrored, for a sensor that reports minus the specific force, as iOS
    does), plus noise. With M = sum of x u^T over the intervals (x: the reading,
    u: GPS's forward and lateral acceleration, both centred), the rotation is U V^T from
    the SVD U S V^T of M; the forward axis is its first column lifted back to 3-D.
    Its heading's 1-sigma, `angle_sigma_deg`, is the residual's rms per component over
    the root of sum |u|^2: what a thin history knows of the axis.

    `lateral` (lateral_ms2) has one value per fix interval, NaN where unknown; those
    intervals are left out. The fixes must be in time order. Gravity, the plane, the lag
    and the reliability rules are estimate_forward_axis's.
    """
    if not np.isfinite(gps_lag_s):
        raise ValueError(f"gps_lag_s must be finite, got {gps_lag_s}")
    if np.shape(lateral) != (max(np.size(fix_time_s) - 1, 0),):
        raise ValueError("lateral must have one value per fix interval")
    samples = prepare_rotation(fix_time_s, gps_kmh, sample_time_s, accel_counts, counts_per_g)
    if isinstance(samples, ForwardAxis):
        return samples
    return fit_rotation(samples, lateral, gps_lag_s, min_correlation)


@dataclass(frozen=True)
class RotationSamples:
    """The fixes and samples a rotation fit reads, checked and prepared once
    (`prepare_rotation`): any number of laterals fit on them (`fit_rotation`; the
    gyroscope's beside the course's, calibrate.RotationCalibration)."""

    drive: _Drive
    fix_t: np.ndarray
    gps: np.ndarray

    @property
    def gravity(self) -> np.ndarray:
        """The unit direction of the mean reading (how the sensor reports gravity)."""
        return self.drive.gravity


def prepare_rotation(
    fix_time_s: np.ndarray,
    gps_kmh: np.ndarray,
    sample_time_s: np.ndarray,
    accel_counts: np.ndarray,
    counts_per_g: float,
) -> RotationSamples | ForwardAxis:
    """The rotation fit's samples, or the ForwardAxis that says why none can be fitted."""
    fix_t = np.asarray(fix_time_s, dtype=np.float64)
    gps = np.asarray(gps_kmh, dtype=np.float64)
    if np.any(np.diff(fix_t[np.isfinite(fix_t)]) < 0):
        raise ValueError("the fixes must be in time order")
    drive = _prepare(fix_t, gps, sample_time_s, accel_counts, counts_per_g)
    return drive if isinstance(drive, ForwardAxis) else RotationSamples(drive, fix_t, gps)


def fit_rotation(
    samples: RotationSamples,
    lateral: np.ndarray,
    gps_lag_s: float = 0.0,
    min_correlation: float = DEFAULT_MIN_CORRELATION,
) -> ForwardAxis:
    """`estimate_forward_rotation` on prepared samples."""
    if not np.isfinite(gps_lag_s):
        raise ValueError(f"gps_lag_s must be finite, got {gps_lag_s}")
    side = np.asarray(lateral, dtype=np.float64)
    if side.shape != (max(samples.fix_t.size - 1, 0),):
        raise ValueError("lateral must have one value per fix interval")
    return _rotation(samples.drive, samples.fix_t, samples.gps, side, gps_lag_s, min_correlation)


def _rotation(
    drive: _Drive,
    fix_t: np.ndarray,
    gps: np.ndarray,
    side: np.ndarray,
    gps_lag_s: float,
    min_correlation: float,
) -> ForwardAxis:
    """The rotation fit on one lateral (`estimate_forward_rotation`)."""
    nan3 = np.full(3, np.nan)

    def unestimated(reason: str) -> ForwardAxis:
        return ForwardAxis(nan3, drive.gravity, 0.0, False, reason, "none")

    # the intervals between consecutive fixes that have a speed (as _prepare keeps them);
    # the lateral is known for the intervals of adjacent fixes
    idx = np.flatnonzero(np.isfinite(fix_t) & np.isfinite(gps))
    consecutive = np.diff(idx) == 1
    interval_side = np.where(consecutive, side[np.minimum(idx[:-1], side.size - 1)], np.nan)
    found = _fix_intervals(drive, gps_lag_s, np.isfinite(interval_side))
    if isinstance(found, str):
        return unestimated(found)
    lo, hi, keep, forward_ms2 = found
    u = np.stack([forward_ms2, interval_side[keep]], axis=1)
    x = (drive.running_ms2[hi] - drive.running_ms2[lo]) / (hi - lo)[:, None]
    u = u - u.mean(axis=0)
    x = x - x.mean(axis=0)
    left, _, right = np.linalg.svd(x.T @ u)
    rotation = left @ right
    direction = rotation[:, 0]
    vector = direction @ drive.basis
    vector /= np.linalg.norm(vector)
    residual = x - u @ rotation.T
    dof = max(2 * len(u) - 3, 1)
    sigma_ms2 = float(np.sqrt((residual * residual).sum() / dof))
    spread = float(np.sqrt((u * u).sum()))
    angle_sigma_deg = float(np.degrees(sigma_ms2 / spread)) if spread > 0 else float("inf")
    correlation = _pearson(x @ direction, u[:, 0])
    label = axis_label(vector)
    reliable = correlation >= min_correlation
    reason = None
    if not reliable:
        reason = (
            f"forward acceleration explains the GPS speed changes poorly "
            f"(r = {correlation:.2f} < {min_correlation:g})"
        )
    return ForwardAxis(
        vector,
        drive.gravity,
        correlation,
        reliable,
        reason,
        label,
        angle_sigma_deg,
        residual_ms2=sigma_ms2,
    )
