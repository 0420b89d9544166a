"""The barometer's grade (gpsg_viz.method.baro_grade): the tracker, and its window from
the height's noise."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gpsg_viz.method.baro_grade import (
    BaroGrade,
    BaroGradeParams,
    height_noise_m,
    window_for_noise,
)


def test_tracker_grade_by_hand() -> None:
    # 10 m a step over a 20 m window: at 30 m the pair 20 m behind is (10 m, 0.1 m)
    tracker = BaroGrade(BaroGradeParams(window_m=20.0))
    assert tracker.update(0.0, 0.0) == 0.0
    assert tracker.update(10.0, 0.1) == 0.0  # 10 m: not a window yet
    assert tracker.update(10.0, 0.4) == pytest.approx(0.4 / 20.0)
    assert tracker.update(10.0, 0.9) == pytest.approx((0.9 - 0.1) / 20.0)
    assert tracker.update(0.0, 1.3) == pytest.approx((1.3 - 0.1) / 20.0)  # standing: same pair
    assert BaroGrade(BaroGradeParams(window_m=1.0)).update(1.0, 1.0) == 0.0  # one reading
    steep = BaroGrade(BaroGradeParams(window_m=10.0))
    steep.update(0.0, 0.0)
    assert steep.update(10.0, 5.0) == 0.15  # clipped: no road is steeper


def test_height_noise_and_the_window_it_allows() -> None:
    rng = np.random.default_rng(0)
    ramp = np.linspace(0.0, 12.0, 400)  # a steady climb: no second difference
    for sigma in (0.02, 0.1):
        estimate = height_noise_m(ramp + rng.normal(0.0, sigma, ramp.size))
        assert estimate == pytest.approx(sigma, rel=0.15)
    assert math.isnan(height_noise_m(np.arange(9.0)))
    # the window holds the height's noise to 0.25 % of grade, within 10-40 m
    assert window_for_noise(0.05) == pytest.approx(20.0)
    assert window_for_noise(0.01) == 10.0
    assert window_for_noise(0.3) == 40.0
    assert window_for_noise(math.nan) == 40.0
