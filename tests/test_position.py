"""METHOD.md section 8: dead reckoning through outages (thesis eq. 3) and the local frame."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gpsg_viz.scoring.position import EARTH_RADIUS_M, dead_reckon, local_east_north_m, to_lat_lon

NAN = math.nan
LAT0, LON0 = 52.5, 13.4


def _track(east_m, north_m, course_deg, time_s, outage, speed_kmh):
    """Truth positions -> the arrays dead_reckon takes (fix everywhere; the mask withholds it)."""
    lat, lon = to_lat_lon(np.asarray(east_m, float), np.asarray(north_m, float), LAT0, LON0)
    return dead_reckon(
        np.asarray(time_s, float),
        np.asarray(speed_kmh, float),
        np.asarray(course_deg, float),
        lat,
        lon,
        np.asarray(outage, bool),
    )


def _eastbound(dt_s: float = 1.0, speed_ms: float = 10.0):
    """100 s east at `speed_ms` along a parallel; outage 40..70 s."""
    n = round(100 / dt_s) + 1
    time_s = np.arange(n) * dt_s
    east_m = speed_ms * time_s
    outage = (time_s >= 40) & (time_s <= 70)
    return time_s, east_m, np.zeros(n), np.full(n, 90.0), outage


# --- local frame ------------------------------------------------------------------------------


def test_local_frame_round_trips():
    rng = np.random.default_rng(1)
    lat = LAT0 + rng.uniform(-0.5, 0.5, 200)
    lon = LON0 + rng.uniform(-0.8, 0.8, 200)
    east, north = local_east_north_m(lat, lon, LAT0, LON0)
    back_lat, back_lon = to_lat_lon(east, north, LAT0, LON0)
    np.testing.assert_allclose(back_lat, lat, atol=1e-12)
    np.testing.assert_allclose(back_lon, lon, atol=1e-12)


def test_local_frame_scale_and_antimeridian():
    # one degree of latitude is R * pi / 180; a degree of longitude shrinks by cos(lat0)
    east, north = local_east_north_m(
        np.array([LAT0 + 1, LAT0]), np.array([LON0, LON0 + 1]), LAT0, LON0
    )
    one_deg_m = EARTH_RADIUS_M * math.pi / 180
    assert north[0] == pytest.approx(one_deg_m) and east[0] == 0
    assert east[1] == pytest.approx(one_deg_m * math.cos(math.radians(LAT0))) and north[1] == 0
    # across 180 degrees east is a small step, and it comes back as -179.95
    east, _ = local_east_north_m(np.array([0.0]), np.array([-179.95]), 0.0, 179.95)
    assert east[0] == pytest.approx(0.1 * one_deg_m)
    _, lon = to_lat_lon(east, np.zeros(1), 0.0, 179.95)
    assert lon[0] == pytest.approx(-179.95)


def test_local_frame_keeps_nan():
    east, north = local_east_north_m(np.array([NAN, LAT0]), np.array([LON0, NAN]), LAT0, LON0)
    assert math.isnan(east[1]) and math.isnan(north[0]) and north[1] == 0


# --- dead reckoning ---------------------------------------------------------------------------


@pytest.mark.parametrize("dt_s", [1.0, 0.5])
def test_straight_eastbound_at_true_speed_follows_the_truth(dt_s):
    time_s, east_m, north_m, course, outage = _eastbound(dt_s)
    dr = _track(east_m, north_m, course, time_s, outage, np.full(time_s.size, 36.0))
    assert np.nanmax(dr.error_m) < 1e-3
    np.testing.assert_allclose(dr.east_m, east_m, atol=1e-3)
    np.testing.assert_allclose(dr.north_m, north_m, atol=1e-3)
    assert np.all(np.isnan(dr.error_m[~outage])) and np.all(np.isfinite(dr.error_m[outage]))


@pytest.mark.parametrize("dt_s", [1.0, 0.5])
def test_one_metre_per_second_speed_error_drifts_one_metre_per_second(dt_s):
    time_s, east_m, north_m, course, outage = _eastbound(dt_s)
    speed = np.full(time_s.size, 36.0 + 3.6)  # +1 m/s
    dr = _track(east_m, north_m, course, time_s, outage, speed)
    last_fix_s = time_s[np.flatnonzero(outage)[0] - 1]  # 1 s (0.5 s) before the outage
    np.testing.assert_allclose(dr.error_m[outage], time_s[outage] - last_fix_s, atol=1e-6)
    assert dr.error_m[outage][-1] == pytest.approx(70 - (40 - dt_s), abs=1e-6)  # 31 m (30.5 m)
    # outside the outage the GPS fix is shown as it is
    np.testing.assert_allclose(dr.east_m[~outage], east_m[~outage], atol=1e-6)


def test_turn_during_the_outage_is_missed_dead_reckoning_goes_straight():
    # East at 10 m/s to t = 10 (the last fix), then a quarter circle to the left of
    # radius r = 200/pi m (100 m of arc, 10 s) that the method cannot see.
    r = 200 / math.pi
    time_s = np.arange(21.0)
    arc_s = np.clip(time_s - 10, 0, None)
    angle = arc_s * 10 / r  # radians turned
    east_m = np.where(time_s <= 10, 10 * time_s, 100 + r * np.sin(angle))
    north_m = np.where(time_s <= 10, 0.0, r * (1 - np.cos(angle)))
    course = 90 - np.degrees(angle)  # the GPS course turns too, but is withheld
    outage = time_s > 10
    dr = _track(east_m, north_m, course, time_s, outage, np.full(21, 36.0))
    # along the last course (east) by 10 m per second, north unchanged
    np.testing.assert_allclose(dr.east_m[outage], 10 * time_s[outage], atol=1e-6)
    np.testing.assert_allclose(dr.north_m[outage], 0, atol=1e-6)
    # at the end: DR at (200, 0), truth at (100 + r, r): error sqrt((100 - r)^2 + r^2)
    assert dr.error_m[-1] == pytest.approx(math.hypot(100 - r, r), abs=1e-6)
    assert dr.error_m[-1] == pytest.approx(73.3028, abs=1e-4)  # r = 63.662 m


def test_negative_speed_steps_backwards():
    time_s, east_m, north_m, course, outage = _eastbound()
    speed = np.full(time_s.size, -3.6)  # a drifting integrator: -1 m/s
    dr = _track(east_m, north_m, course, time_s, outage, speed)
    first = np.flatnonzero(outage)[0]
    np.testing.assert_allclose(
        dr.east_m[outage], east_m[first - 1] - (time_s[outage] - 39), atol=1e-6
    )


def test_nan_speed_holds_position():
    time_s, east_m, north_m, course, outage = _eastbound()
    speed = np.full(time_s.size, 36.0)
    speed[45:50] = NAN
    dr = _track(east_m, north_m, course, time_s, outage, speed)
    np.testing.assert_allclose(dr.east_m[44:50], east_m[44], atol=1e-6)  # held 45..49
    assert dr.east_m[50] == pytest.approx(east_m[44] + 10, abs=1e-6)  # then steps on
    assert dr.error_m[49] == pytest.approx(50, abs=1e-6)


def test_outage_with_no_fix_before_it_is_unknown():
    time_s, east_m, north_m, course, _ = _eastbound()
    outage = time_s <= 20
    dr = _track(east_m, north_m, course, time_s, outage, np.full(time_s.size, 36.0))
    for series in (dr.lat_deg, dr.lon_deg, dr.east_m, dr.north_m, dr.error_m):
        assert np.all(np.isnan(series[outage]))
    # the local frame is that of the first fix seen, epoch 21
    assert dr.east_m[21] == 0 and dr.east_m[22] == pytest.approx(10)


def test_missing_fixes_before_and_inside_the_outage():
    time_s, east_m, north_m, course, outage = _eastbound()
    lat, lon = to_lat_lon(east_m, north_m, LAT0, LON0)
    lat[37:40] = NAN  # fixes 37..39 invalid: start from 36 and step through 37..39
    lon[37:40] = NAN
    course[36] = NAN  # no course at 36: the heading is the last one seen (35)
    lat[50] = NAN  # a withheld fix missing: no error there, position still reckoned
    speed = np.full(time_s.size, 36.0)
    dr = dead_reckon(time_s, speed, course, lat, lon, outage)
    assert np.all(np.isnan(dr.east_m[37:40]))  # outside outages: the fix, so NaN
    np.testing.assert_allclose(dr.east_m[outage], east_m[outage], atol=1e-3)
    assert math.isnan(dr.error_m[50]) and np.isfinite(dr.lat_deg[50])


def test_no_course_before_the_outage_is_unknown():
    time_s, east_m, north_m, course, outage = _eastbound()
    course[:40] = NAN
    dr = _track(east_m, north_m, course, time_s, outage, np.full(time_s.size, 36.0))
    assert np.all(np.isnan(dr.lat_deg[outage])) and np.all(np.isnan(dr.error_m))


def test_no_fix_at_all_and_bad_shapes():
    n = 5
    nan = np.full(n, NAN)
    dr = dead_reckon(np.arange(5.0), np.ones(n), nan, nan, nan, np.zeros(n, bool))
    assert np.all(np.isnan(dr.east_m)) and np.all(np.isnan(dr.lat_deg))
    with pytest.raises(ValueError, match="one length"):
        dead_reckon(np.arange(5.0), np.ones(4), nan, nan, nan, np.zeros(n, bool))


def test_course_from_the_track_when_the_log_has_none():
    from gpsg_viz.scoring.position import to_lat_lon, track_course_deg

    # north 10 m, then east 10 m, then a 1 m jitter (ignored), then south-west
    east = np.array([0.0, 0.0, 10.0, 10.5, 0.5])
    north = np.array([0.0, 10.0, 10.0, 10.0, 0.0])
    lat, lon = to_lat_lon(east, north, 24.0, 121.0)
    course = track_course_deg(lat, lon)
    assert np.isnan(course[0])
    np.testing.assert_allclose(course[1:4], [0.0, 90.0, 90.0], atol=1e-6)
    # from (10, 10) to (0.5, 0): atan2(-9.5, -10) -> 223.53 degrees
    assert course[4] == pytest.approx(np.degrees(np.arctan2(-9.5, -10.0)) % 360, abs=1e-3)
