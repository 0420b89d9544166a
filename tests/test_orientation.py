"""Forward-axis estimator (gpsg_viz.calibration.orientation): rotated drives, real logs."""

from __future__ import annotations

import csv
from datetime import datetime
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from gpsg_viz.calibration.orientation import (
    ForwardAxis,
    axis_label,
    estimate_forward_and_lag,
    estimate_forward_axis,
    estimate_forward_rotation,
    lateral_ms2,
    nearest_axis,
    parse_forward,
    project,
)

G_MS2 = 9.81
COUNTS_PER_G = 64.0
IPHONE = Path(__file__).resolve().parent.parent.parent / "shared" / "data" / "ikhyd_iphone_car"

# (duration s, forward accel m/s^2, heading change deg): braking into turns and
# speeding up out of them, as real drivers do, so lateral and forward acceleration correlate
MANOEUVRES = (
    (10, 0.0, 0),
    (8, 1.5, 0),
    (10, 0.0, 0),
    (4, -1.0, 0),
    (6, 0.0, 90),
    (5, 1.2, 0),
    (15, 0.0, -45),
    (3, -2.0, 0),
    (5, 0.0, -90),
    (6, 1.0, 0),
    (6, 0.0, 30),
    (4, -1.5, 0),
    (7, 0.9, 0),
    (10, 0.0, 0),
    (10, -1.4, 0),
    (10, 0.0, 0),
)


def _rotation(*rows: tuple[float, float, float]) -> np.ndarray:
    """Car frame (x forward, y left, z up) -> sensor frame: rows are the sensor axes in car axes."""
    r = np.array(rows, dtype=np.float64)
    assert np.allclose(r @ r.T, np.eye(3)) and np.isclose(np.linalg.det(r), 1.0)
    return r


def _about_x(deg: float) -> np.ndarray:
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _random_rotation(seed: int) -> np.ndarray:
    q, r = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


FLAT_Y_FORWARD = _rotation((0, -1, 0), (1, 0, 0), (0, 0, 1))  # screen up, top to the front
# portrait in a dashboard mount, screen to the driver (so forward is -z), leaning back 20 deg
DASHBOARD = _about_x(20.0) @ _rotation((0, -1, 0), (0, 0, 1), (-1, 0, 0))
ROTATIONS = {"flat": FLAT_Y_FORWARD, "dashboard": DASHBOARD, "random": _random_rotation(7)}


def _smooth(values: np.ndarray, width: int) -> np.ndarray:
    """Moving average: jerk-limited manoeuvres instead of steps."""
    return np.convolve(values, np.ones(width) / width, mode="same")


@cache
def _car_drive(hz: int, repeats: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(time s, car-frame specific force m/s^2 (n, 3), true speed m/s) of the manoeuvres."""
    accel, yaw_rate = [], []
    for _ in range(repeats):
        for duration_s, accel_ms2, heading_deg in MANOEUVRES:
            n = duration_s * hz
            accel.append(np.full(n, accel_ms2))
            yaw_rate.append(np.full(n, np.radians(heading_deg) / duration_s))
    a = _smooth(np.concatenate(accel), hz)
    omega = _smooth(np.concatenate(yaw_rate), hz)
    v = np.maximum(np.cumsum(a) / hz, 0.0)
    t = np.arange(a.size) / hz
    force = np.stack([a, v * omega, np.full(a.size, G_MS2)], axis=1)
    return t, force, v


def _sensor_drive(
    rotation: np.ndarray,
    seed: int = 0,
    gps_lag_s: float = 0.0,
    hz: int = 50,
    repeats: int = 2,
    sign: float = 1.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(fix times, GPS km/h at 1 Hz, sample times, counts (n, 3)) of the drive seen by the sensor.

    The sensor reads sign * specific force (iOS reads minus it), with vibration
    noise, a constant bias on every axis and 1 count resolution; GPS reports the
    speed gps_lag_s late, with noise.
    """
    rng = np.random.default_rng(seed)
    t, force, v = _car_drive(hz, repeats)
    noise_ms2 = rng.normal(0.0, [0.4, 0.3, 0.8], force.shape)  # engine and road vibration
    bias_counts = rng.uniform(-1.5, 1.5, 3)
    counts = np.rint(sign * (force + noise_ms2) @ rotation.T * COUNTS_PER_G / G_MS2 + bias_counts)
    fix_t = np.arange(0.0, t[-1] - 1.0, 1.0)
    true_kmh = np.interp(fix_t - gps_lag_s, t, v, left=0.0) * 3.6
    gps_kmh = np.maximum(true_kmh + rng.normal(0.0, 0.3, fix_t.size), 0.0)
    return fix_t, gps_kmh, t, counts


def _angle_deg(u: np.ndarray, v: np.ndarray) -> float:
    """Angle between two vectors, sign included (opposite vectors are 180 degrees apart)."""
    cos = u @ v / (np.linalg.norm(u) * np.linalg.norm(v))
    return float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))


@pytest.mark.parametrize("name", sorted(ROTATIONS))
@pytest.mark.parametrize("seed", range(3))
def test_recovers_forward_axis_of_rotated_phone(name: str, seed: int) -> None:
    rotation = ROTATIONS[name]
    est = estimate_forward_axis(*_sensor_drive(rotation, seed), COUNTS_PER_G)
    truth = rotation @ np.array([1.0, 0.0, 0.0])
    assert est.reliable, est.reason
    assert est.reason is None
    assert _angle_deg(est.vector, truth) < 5.0, (est.vector, truth)
    assert np.isclose(np.linalg.norm(est.vector), 1.0)
    assert _angle_deg(est.gravity, rotation @ np.array([0.0, 0.0, 1.0])) < 3.0
    assert abs(est.vector @ est.gravity) < 1e-9  # forward lies in the horizontal plane
    assert est.correlation > 0.9


def test_labels_flat_phone_and_tilted_mount() -> None:
    flat = estimate_forward_axis(*_sensor_drive(FLAT_Y_FORWARD), COUNTS_PER_G)
    assert flat.label == "+y"
    mount = estimate_forward_axis(*_sensor_drive(DASHBOARD), COUNTS_PER_G)
    # forward is -z leaning 20 deg toward +y: too far for an axis label
    assert mount.label.startswith("(") and mount.label.endswith(")")
    assert _angle_deg(parse_forward(mount.label), mount.vector) < 1.0  # 2 decimals round-trip
    name, angle_deg = nearest_axis(mount.vector)
    assert name == "-z"
    assert abs(angle_deg - 20.0) < 5.0


def test_sign_follows_speed_increases_in_both_sensor_conventions() -> None:
    """A sensor reading minus the specific force (iOS) gets the negated axis and gravity."""
    rotation = ROTATIONS["random"]
    forward, up = rotation @ np.array([1.0, 0.0, 0.0]), rotation @ np.array([0.0, 0.0, 1.0])
    plain = estimate_forward_axis(*_sensor_drive(rotation), COUNTS_PER_G)
    negated = estimate_forward_axis(*_sensor_drive(rotation, sign=-1.0), COUNTS_PER_G)
    assert plain.reliable and negated.reliable
    assert _angle_deg(plain.vector, forward) < 5.0 and _angle_deg(negated.vector, -forward) < 5.0
    assert _angle_deg(plain.gravity, up) < 3.0 and _angle_deg(negated.gravity, -up) < 3.0
    fix_t, gps, t, counts = _sensor_drive(rotation, sign=-1.0)
    forward_counts = project(counts, negated.vector)
    gps_at_samples = np.interp(t, fix_t, gps)
    assert np.corrcoef(forward_counts[1:], np.diff(gps_at_samples))[0, 1] > 0.1


def test_constant_bias_along_gravity_does_not_move_the_axis() -> None:
    fix_t, gps, t, counts = _sensor_drive(ROTATIONS["random"], seed=4)
    plain = estimate_forward_axis(fix_t, gps, t, counts, COUNTS_PER_G)
    along = estimate_forward_axis(fix_t, gps, t, counts + 5.0 * plain.gravity, COUNTS_PER_G)
    np.testing.assert_allclose(along.vector, plain.vector, atol=1e-9)
    assert along.correlation == pytest.approx(plain.correlation, abs=1e-9)
    # any other bias tilts gravity by about bias / 1 g: 1 count of 64 moves the axis < 1 deg
    skew = estimate_forward_axis(fix_t, gps, t, counts + np.array([1.0, -1.0, 1.0]), COUNTS_PER_G)
    assert _angle_deg(skew.vector, plain.vector) < 2.0


def test_one_hz_accelerometer() -> None:
    """The thesis board logs one sample per fix: the interval mean is that sample."""
    rotation = ROTATIONS["dashboard"]
    est = estimate_forward_axis(*_sensor_drive(rotation, hz=1, repeats=3), COUNTS_PER_G)
    assert est.reliable, est.reason
    assert _angle_deg(est.vector, rotation @ [1.0, 0.0, 0.0]) < 5.0


@pytest.mark.parametrize("gps_lag_s", [2.0, 8.0])
def test_gps_lag_must_be_given_and_can_be_found(gps_lag_s: float) -> None:
    rotation = ROTATIONS["random"]
    truth = rotation @ np.array([1.0, 0.0, 0.0])
    drive = _sensor_drive(rotation, seed=1, gps_lag_s=gps_lag_s)
    at_lag = estimate_forward_axis(*drive, COUNTS_PER_G, gps_lag_s=gps_lag_s)
    assert at_lag.reliable
    assert _angle_deg(at_lag.vector, truth) < 5.0
    wrong = estimate_forward_axis(*drive, COUNTS_PER_G, gps_lag_s=0.0)
    assert _angle_deg(wrong.vector, truth) > 5.0  # turns leak in: 8 s late even points backwards
    assert wrong.correlation < at_lag.correlation - 0.1
    axis, lag = estimate_forward_and_lag(*drive, COUNTS_PER_G)
    assert lag.reliable, lag.reason
    assert abs(lag.lag_s - gps_lag_s) < 0.3
    assert axis.reliable
    assert _angle_deg(axis.vector, truth) < 5.0


def test_joint_estimate_without_motion() -> None:
    t = np.arange(0.0, 60.0, 0.02)
    counts = np.tile([0.0, 0.0, COUNTS_PER_G], (t.size, 1))
    axis, lag = estimate_forward_and_lag(np.arange(59.0), np.zeros(59), t, counts, COUNTS_PER_G)
    assert not axis.reliable and not lag.reliable
    assert "motion" in axis.reason
    assert lag.lag_s == 0.0


def test_no_motion_is_unreliable() -> None:
    rng = np.random.default_rng(3)
    t = np.arange(0.0, 120.0, 0.02)
    counts = rng.normal(0.0, 1.0, (t.size, 3)) + FLAT_Y_FORWARD @ [0.0, 0.0, COUNTS_PER_G]
    fix_t = np.arange(0.0, 119.0)
    est = estimate_forward_axis(fix_t, np.zeros(fix_t.size), t, counts, COUNTS_PER_G)
    assert not est.reliable
    assert "motion" in est.reason
    assert np.all(np.isnan(est.vector))
    assert est.label == "none"
    assert _angle_deg(est.gravity, [0.0, 0.0, 1.0]) < 1.0  # gravity is still found


def test_accelerometer_unrelated_to_gps_is_unreliable() -> None:
    fix_t, gps, t, _ = _sensor_drive(FLAT_Y_FORWARD)
    counts = np.random.default_rng(5).normal(0.0, 3.0, (t.size, 3))
    counts[:, 2] += COUNTS_PER_G
    est = estimate_forward_axis(fix_t, gps, t, counts, COUNTS_PER_G)
    assert not est.reliable
    assert "poorly" in est.reason
    assert est.correlation < 0.5
    assert np.isclose(np.linalg.norm(est.vector), 1.0)  # the best guess is still returned


def test_readings_without_gravity_are_refused() -> None:
    fix_t, gps, t, counts = _sensor_drive(FLAT_Y_FORWARD)
    user = counts - FLAT_Y_FORWARD @ [0.0, 0.0, COUNTS_PER_G]  # "user acceleration" columns
    est = estimate_forward_axis(fix_t, gps, t, user, COUNTS_PER_G)
    assert not est.reliable
    assert "gravity" in est.reason
    wrong_scale = estimate_forward_axis(fix_t, gps, t, counts, 1.0)  # m/s^2 read as g
    assert not wrong_scale.reliable
    assert "counts_per_g" in wrong_scale.reason


def test_too_few_intervals_and_bad_input() -> None:
    fix_t, gps, t, counts = _sensor_drive(FLAT_Y_FORWARD)
    short = estimate_forward_axis(fix_t[:8], gps[:8] + np.arange(8), t, counts, COUNTS_PER_G)
    assert not short.reliable
    assert "too few" in short.reason
    empty = estimate_forward_axis(fix_t, gps, t[:1], counts[:1], COUNTS_PER_G)
    assert not empty.reliable and "samples" in empty.reason
    with pytest.raises(ValueError, match="pair up"):
        estimate_forward_axis(fix_t, gps, t, counts[:, :2], COUNTS_PER_G)
    with pytest.raises(ValueError, match="counts_per_g"):
        estimate_forward_axis(fix_t, gps, t, counts, 0.0)


def test_nan_samples_and_fixes_are_skipped() -> None:
    fix_t, gps, t, counts = _sensor_drive(ROTATIONS["dashboard"], seed=2)
    clean = estimate_forward_axis(fix_t, gps, t, counts, COUNTS_PER_G)
    counts, gps = counts.copy(), gps.copy()
    counts[::97, 1] = np.nan
    gps[::23] = np.nan
    holed = estimate_forward_axis(fix_t, gps, t, counts, COUNTS_PER_G)
    assert holed.reliable
    assert _angle_deg(clean.vector, holed.vector) < 2.0


@pytest.mark.parametrize(
    ("spec", "expected"),
    [
        ("+x", (1, 0, 0)),
        ("-y", (0, -1, 0)),
        ("z", (0, 0, 1)),
        (" -Z ", (0, 0, -1)),
        ("0,-2,0", (0, -1, 0)),
        ("3, 0, 4", (0.6, 0, 0.8)),
        (
            "(0.12, -0.99, 0.05)",
            np.array([0.12, -0.99, 0.05]) / np.linalg.norm([0.12, -0.99, 0.05]),
        ),
    ],
)
def test_parse_forward(spec: str, expected) -> None:
    np.testing.assert_allclose(parse_forward(spec), expected, atol=1e-12)


def test_parse_forward_auto() -> None:
    assert parse_forward("auto") is None
    assert parse_forward(" AUTO ") is None


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("", "expected auto"),
        ("w", "expected auto"),
        ("+-x", "expected auto"),
        ("++y", "expected auto"),
        ("1,2", "expected auto"),
        ("1,2,3,4", "expected auto"),
        ("1,a,0", "expected auto"),
        ("0,0,0", "not zero"),
        ("nan,1,0", "finite"),
        ("inf,1,0", "finite"),
    ],
)
def test_parse_forward_errors(spec: str, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        parse_forward(spec)


def test_project_by_hand() -> None:
    counts = np.array([[3.0, 4.0, 64.0], [-1.0, 2.0, 60.0]])
    np.testing.assert_allclose(project(counts, np.array([0.0, -1.0, 0.0])), [-4.0, -2.0])
    np.testing.assert_allclose(project(counts, np.array([3.0, 4.0, 0.0])), [5.0, 1.0])  # normalised
    assert project(np.empty((0, 3)), np.array([1.0, 0.0, 0.0])).shape == (0,)
    with pytest.raises(ValueError, match=r"\(n, 3\)"):
        project(counts[:, :2], np.array([1.0, 0.0, 0.0]))
    with pytest.raises(ValueError, match="not all zero"):
        project(counts, np.zeros(3))


def test_axis_label() -> None:
    assert axis_label(np.array([0.05, -0.99, 0.1])) == "-y"  # 6.4 deg off -y
    assert axis_label(np.array([0.0, 0.3, -1.0])) == "(0.00, 0.29, -0.96)"  # 16.7 deg off -z
    assert axis_label(np.full(3, np.nan)) == "none"
    assert isinstance(ForwardAxis(np.ones(3), np.ones(3), 0.0, False, "x", "none").label, str)


def _read_iphone(name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Minimal reader: raw accel (g, with gravity) per row; a new fix where GPS values change."""
    with (IPHONE / name).open(newline="", encoding="utf-8") as handle:
        rows = csv.reader(handle)
        header = [h.strip() for h in next(rows)]
        col = {h: i for i, h in enumerate(header)}
        accel_cols = [col["accelX(g)"], col["accelY(g)"], col["accelZ(g)"]]
        gps_cols = [col["Speed(m/s)"], col["Lat"], col["Long"]]
        t0, sample_t, accel, fix_t, fix_kmh, last = None, [], [], [], [], None
        for row in rows:
            stamp = datetime.strptime(row[col["Timestamp"]].strip(), "%d-%b-%Y %H:%M:%S.%f")
            t0 = t0 or stamp
            t_s = (stamp - t0).total_seconds()
            sample_t.append(t_s)
            accel.append([float(row[i]) for i in accel_cols])
            gps = tuple(row[i].strip() for i in gps_cols)
            if gps != last:
                fix_t.append(t_s)
                fix_kmh.append(max(float(gps[0]), 0.0) * 3.6)  # -1 = invalid speed
                last = gps
    return np.array(fix_t), np.array(fix_kmh), np.array(sample_t), np.array(accel)


@pytest.mark.parametrize("name", ["trip2_with_obd.csv", "sample_trip.csv"])
def test_iphone_drive(name: str) -> None:
    if not (IPHONE / name).exists():
        pytest.skip(f"{IPHONE / name} not present")
    drive = _read_iphone(name)
    est = estimate_forward_axis(*drive, counts_per_g=1.0)
    assert est.reliable, est.reason
    assert est.correlation > 0.5
    # phone lying screen up (iOS reads gravity as -z), top to the front (iOS: speeding up reads -y)
    assert nearest_axis(est.gravity)[0] == "-z"
    name_, angle_deg = nearest_axis(est.vector)
    assert name_ == "-y" and angle_deg < 10.0, est.vector
    axis, lag = estimate_forward_and_lag(*drive, counts_per_g=1.0)
    assert axis.reliable and lag.reliable, (axis.reason, lag.reason)
    assert 0.0 <= lag.lag_s < 1.0  # sample-and-hold rows trail the fix a little
    assert axis.correlation >= est.correlation - 1e-9
    assert _angle_deg(axis.vector, est.vector) < 10.0


# --- the rotation fit (the Kalman filter's axis) ----------------------------------------


def _course_deg(fix_t: np.ndarray, hz: int = 50, repeats: int = 2) -> np.ndarray:
    """GPS course over ground at the fixes of `_car_drive`: its yaw rate integrated (the
    car frame's y is left, so a positive yaw rate turns the compass course down)."""
    yaw_rate = []
    for _ in range(repeats):
        for duration_s, _accel, heading_deg in MANOEUVRES:
            yaw_rate.append(np.full(duration_s * hz, np.radians(heading_deg) / duration_s))
    heading = np.cumsum(_smooth(np.concatenate(yaw_rate), hz)) / hz
    t = np.arange(heading.size) / hz
    return (-np.degrees(np.interp(fix_t, t, heading))) % 360.0


def test_lateral_acceleration_by_hand() -> None:
    t = np.array([0.0, 1.0, 2.0, 3.0])
    speed = np.full(4, 36.0)  # 10 m/s
    # RMC's course at each fix: 0, 10, 20, 20 deg -> 10 m/s * radians(10) / 1 s = 1.745 m/s^2
    given = lateral_ms2(t, speed, np.array([0.0, 10.0, 20.0, 20.0]), centred=False)
    np.testing.assert_allclose(given, [10 * np.radians(10), 10 * np.radians(10), 0.0])
    # across north: 355 -> 5 deg is a 10 degree turn, not 350
    wrapped = lateral_ms2(t[:2], speed[:2], np.array([355.0, 5.0]), centred=False)
    np.testing.assert_allclose(wrapped, [10 * np.radians(10)])
    # a track's bearings (fix k-1 to k): NaN, 0, 20, 40 -> course at t1 = 10, at t2 = 30,
    # so only (t1, t2] is known: 10 m/s * radians(20) / 1 s
    track = lateral_ms2(t, speed, np.array([np.nan, 0.0, 20.0, 40.0]), centred=True)
    np.testing.assert_allclose(track, [np.nan, 10 * np.radians(20), np.nan])
    # a standing car turns nothing, whatever its course says
    still = lateral_ms2(t, np.array([0.0, 1.0, 0.0, 0.0]), np.array([0.0, 90.0, 0.0, 180.0]), False)
    np.testing.assert_allclose(still, [0.0, 0.0, 0.0])  # mean speeds 0.14, 0.14, 0 m/s


@pytest.mark.parametrize("name", sorted(ROTATIONS))
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_rotation_recovers_forward_axis_of_rotated_phone(name: str, sign: float) -> None:
    rotation = ROTATIONS[name]
    fix_t, gps, t, counts = _sensor_drive(rotation, seed=1, sign=sign)
    lateral = lateral_ms2(fix_t, gps, _course_deg(fix_t), centred=False)
    est = estimate_forward_rotation(fix_t, gps, lateral, t, counts, COUNTS_PER_G)
    assert est.reliable, est.reason
    assert _angle_deg(est.vector, sign * rotation @ np.array([1.0, 0.0, 0.0])) < 5.0
    assert abs(est.vector @ est.gravity) < 1e-9  # in the horizontal plane
    assert 0.0 < est.angle_sigma_deg < 3.0
    assert est.correlation > 0.8


def _straight_hilly_drive(seed: int, rotation: np.ndarray, hz: int = 25):
    """The manoeuvres without their turns, on a road whose grade rises and falls (its
    g sin(grade) along the forward axis has nothing to do with dv/dt): the drive of
    the iPhone's first minute, which turns nowhere."""
    rng = np.random.default_rng(seed)
    a = _smooth(np.concatenate([np.full(d * hz, acc) for d, acc, _ in MANOEUVRES]), hz)
    v = np.maximum(np.cumsum(a) / hz, 0.0)
    t = np.arange(a.size) / hz
    hill_ms2 = 0.3 * np.sin(2.0 * np.pi * t / 23.0 + seed)
    force = np.stack([a + hill_ms2, np.zeros(a.size), np.full(a.size, G_MS2)], axis=1)
    noise = rng.normal(0.0, [0.4, 0.3, 0.8], force.shape)
    counts = np.rint((force + noise) @ rotation.T * COUNTS_PER_G / G_MS2)
    fix_t = np.arange(0.0, t[-1] - 1.0, 1.0)
    gps = np.maximum(np.interp(fix_t, t, v) * 3.6 + rng.normal(0.0, 0.3, fix_t.size), 0.0)
    return fix_t, gps, t, counts


def test_rotation_holds_on_a_straight_drive_where_the_regression_turns() -> None:
    """Without turns the lateral direction barely varies: the regression weighs it by the
    inverse of its variance and the grade's noise turns its axis by up to 40 degrees,
    r still 0.95; a rotation has one angle to fit and stays within 2 degrees."""
    regression, rotated = [], []
    for seed in range(6):
        rotation = _random_rotation(seed)
        truth = rotation @ np.array([1.0, 0.0, 0.0])
        fix_t, gps, t, counts = _straight_hilly_drive(seed, rotation)
        ls = estimate_forward_axis(fix_t, gps, t, counts, COUNTS_PER_G)
        lateral = lateral_ms2(fix_t, gps, np.zeros(fix_t.size), centred=False)
        fit = estimate_forward_rotation(fix_t, gps, lateral, t, counts, COUNTS_PER_G)
        assert ls.correlation > 0.9 and fit.correlation > 0.9
        regression.append(_angle_deg(ls.vector, truth))
        rotated.append(_angle_deg(fit.vector, truth))
    assert max(rotated) < 2.0, rotated
    assert max(regression) > 20.0, regression


def test_rotation_without_enough_intervals_or_with_bad_input() -> None:
    fix_t, gps, t, counts = _sensor_drive(FLAT_Y_FORWARD)
    lateral = lateral_ms2(fix_t, gps, _course_deg(fix_t), centred=False)
    unknown = np.full(lateral.size, np.nan)  # no course: no interval to fit
    est = estimate_forward_rotation(fix_t, gps, unknown, t, counts, COUNTS_PER_G)
    assert not est.reliable and "too few" in est.reason
    assert np.isnan(est.angle_sigma_deg)
    with pytest.raises(ValueError, match="one value per fix interval"):
        estimate_forward_rotation(fix_t, gps, lateral[:-1], t, counts, COUNTS_PER_G)
    with pytest.raises(ValueError, match="time order"):
        estimate_forward_rotation(fix_t[::-1], gps, lateral, t, counts, COUNTS_PER_G)
