"""The speed/bias Kalman filter (METHOD.md section 8): hand-checkable steps, then the simulator."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from gpsg_viz.calibration.bias import stationary_bias
from gpsg_viz.calibration.products import AXIS, HOLD, STANDSTILL, AxisFit, Standstill
from gpsg_viz.calibration.samples import outage_mask, shift_gps
from gpsg_viz.config import SENSOR, Outage, parse_method
from gpsg_viz.method.inputs import EpochInputs
from gpsg_viz.method.kalman import KalmanParams, KalmanSpeed
from gpsg_viz.method.registry import make_method
from gpsg_viz.scoring.metrics import outage_error
from gpsg_viz.simulate import DriveParams, simulate_drive

NAN = math.nan
KF = parse_method("kf")
# with counts_per_g = 9.81 one count is exactly 1 m/s^2: easy hand arithmetic
UNIT_CPG = 9.81
# no process noise: the predict step adds nothing to the covariance
NOISELESS = KalmanParams(
    accel_noise_counts=0.0,
    bias_walk_counts_per_sqrt_s=0.0,
    gps_noise_kmh=3.6,  # R = 1 (m/s)^2
    initial_speed_sigma_kmh=3.6,  # P0[v, v] = 1 (m/s)^2
    initial_bias_sigma_counts=1.0,  # P0[b, b] = 1 count^2
)


def make_inputs(accel, gps, *, outage=None, start=0, bias=0.0, cpg=64.0, times=None):
    accel = np.asarray(accel, dtype=float)
    n = accel.size
    time_s = np.arange(n, dtype=float) if times is None else np.asarray(times, dtype=float)
    mask = np.zeros(n, dtype=bool) if outage is None else np.asarray(outage, dtype=bool)
    return EpochInputs(time_s, accel, np.asarray(gps, dtype=float), mask, start, bias, cpg)


DEFAULTS = KalmanParams()


def run(inputs, params=DEFAULTS):
    return KalmanSpeed(KalmanSpeed.spec(params)).run(inputs)


def test_one_step_equals_hand_computed_kalman_step():
    # x0 = [v 0 m/s, b 0 counts], P0 = I. a[1] = 2 counts = 2 m/s^2, dt = 1 s.
    # predict: v = 0 + (2 - 0) * 1 * 1 = 2 m/s, F = [[1, -1], [0, 1]],
    #          P = F P0 F^T = [[2, -1], [-1, 1]]
    # update:  z = 10.8 km/h = 3 m/s, y = 3 - 2 = 1 m/s, S = 2 + 1 = 3, K = [2/3, -1/3]
    #          x = [2 + 2/3, 0 - 1/3] = [8/3 m/s, -1/3 counts]
    #          P = (I - K H) P = [[1/3, 0], [1/3, 1]] @ [[2, -1], [-1, 1]]
    #            = [[2/3, -1/3], [-1/3, 2/3]]
    # so v = 8/3 * 3.6 = 9.6 km/h, var(v) = 2/3 * 3.6^2 = 8.64 (km/h)^2, innovation 3.6 km/h
    inputs = make_inputs([NAN, 2.0], [0.0, 10.8], cpg=UNIT_CPG)
    trace = run(inputs, NOISELESS)
    np.testing.assert_allclose(trace.speed_kmh, [0.0, 9.6])
    np.testing.assert_allclose(trace.extras["bias_counts"], [0.0, -1 / 3])
    np.testing.assert_allclose(trace.extras["speed_var_kmh2"], [12.96, 8.64])
    np.testing.assert_allclose(trace.extras["innovation_kmh"], [NAN, 3.6])
    assert trace.events == ()
    assert trace.method == KalmanSpeed.spec(NOISELESS).name


def test_predict_only_uses_dt_and_bias():
    # no GPS at k = 1, dt = 2 s: v = 1 + (3 - 0.5) * 1 * 2 = 6 m/s = 21.6 km/h;
    # P = F P0 F^T with F = [[1, -2], [0, 1]]: var(v) = 1 + 4 = 5 (m/s)^2 = 64.8 (km/h)^2
    inputs = make_inputs([NAN, 3.0], [3.6, NAN], bias=0.5, cpg=UNIT_CPG, times=[0.0, 2.0])
    trace = run(inputs, NOISELESS)
    np.testing.assert_allclose(trace.speed_kmh, [3.6, 21.6])
    np.testing.assert_allclose(trace.extras["bias_counts"], [0.5, 0.5])
    np.testing.assert_allclose(trace.extras["speed_var_kmh2"], [12.96, 64.8])
    assert np.isnan(trace.extras["innovation_kmh"]).all()


def test_bias_converges_to_the_true_bias_and_speed_to_gps():
    # constant 36 km/h, so the accelerometer reads only its bias: 1.5 counts, not the
    # 0.0 the inputs assume; the sensor alone would gain 0.83 km/h every second
    n = 300
    inputs = make_inputs(np.full(n, 1.5), np.full(n, 36.0), bias=0.0)
    trace = run(inputs)
    bias = trace.extras["bias_counts"]
    assert bias[0] == 0.0
    assert bias[-1] == pytest.approx(1.5, abs=0.02)
    assert abs(bias[-50:] - 1.5).max() < 0.05
    assert abs(trace.speed_kmh[-50:] - 36.0).max() < 0.05
    assert trace.events == ()


def outage_inputs():
    """150 s at 36 km/h (bias 1 count, inputs say 0), then a 40 s outage while accelerating."""
    n, first, last = 220, 150, 189
    k = np.arange(n)
    true_accel = np.where((k >= 160) & (k < 170), 5.0, 0.0)  # counts: +27.6 km/h over 10 s
    accel = 1.0 + true_accel
    true_speed = 36.0 + np.cumsum(true_accel) * 9.81 / 64 * 3.6
    outage = (k >= first) & (k <= last)
    return make_inputs(accel, true_speed, outage=outage, bias=0.0), first, last


def test_outage_predicts_only_variance_grows_speed_integrates():
    inputs, first, last = outage_inputs()
    trace = run(inputs)
    var = trace.extras["speed_var_kmh2"]
    bias = trace.extras["bias_counts"]
    inside = slice(first, last + 1)
    # the speed variance grows at every outage epoch, from the last pre-outage value
    assert np.all(np.diff(var[first - 1 : last + 1]) > 0)
    # no update: the bias estimate is frozen at its pre-outage value (learnt ~1 count)
    b = bias[first - 1]
    assert b == pytest.approx(1.0, abs=0.05)
    np.testing.assert_array_equal(bias[inside], b)
    # speed = integrated acceleration minus the estimated bias
    step = (inputs.accel_counts[inside] - b) * 9.81 / 64 * 3.6
    expected = trace.speed_kmh[first - 1] + np.cumsum(step)
    np.testing.assert_allclose(trace.speed_kmh[inside], expected)
    # the outage ends near the true speed (bias learnt), and GPS is taken again at once
    assert trace.speed_kmh[last] == pytest.approx(inputs.gps_kmh[last], abs=0.5)
    assert np.isfinite(trace.extras["innovation_kmh"][last + 1])


def test_no_gps_correction_inside_the_outage():
    inputs, first, last = outage_inputs()
    trace = run(inputs)
    assert np.isnan(trace.extras["innovation_kmh"][first : last + 1]).all()
    assert not [e for e in trace.events if first <= e.epoch <= last]
    # whatever the withheld GPS says, the filter's output is the same
    garbage = inputs.gps_kmh.copy()
    garbage[first : last + 1] = 500.0
    other = run(make_inputs(inputs.accel_counts, garbage, outage=inputs.outage))
    np.testing.assert_array_equal(trace.speed_kmh, other.speed_kmh)
    for key, values in trace.extras.items():
        np.testing.assert_array_equal(values, other.extras[key])


def test_single_gps_glitch_is_gated_and_does_not_move_the_speed():
    n, glitch = 80, 40
    gps = np.full(n, 36.0)
    gps[glitch] += 50.0
    inputs = make_inputs(np.full(n, 0.6), gps, bias=0.6)
    trace = run(inputs)
    assert [(e.epoch, e.kind, e.rules) for e in trace.events] == [(glitch, "gated", ("KF",))]
    event = trace.events[0]
    assert event.gps_kmh == pytest.approx(86.0)
    assert event.speed_before_kmh == event.speed_after_kmh == pytest.approx(36.0)
    assert 0 < event.threshold_kmh < 50.0
    assert event.difference_kmh == pytest.approx(-50.0)
    assert event.describe().endswith(f"epoch {glitch}, t={glitch:.1f} s)")
    assert trace.corrections == []  # a rejected measurement is not a correction
    assert np.isnan(trace.extras["innovation_kmh"][glitch])
    # exactly as if that epoch had no GPS at all
    gps[glitch] = NAN
    clean = run(make_inputs(np.full(n, 0.6), gps, bias=0.6))
    np.testing.assert_array_equal(trace.speed_kmh, clean.speed_kmh)
    assert abs(trace.speed_kmh - 36.0).max() < 1e-9


def test_persistent_disagreement_overrides_the_gate():
    # GPS jumps by 50 km/h for good: 3 epochs are gated, the 4th is applied
    n, jump = 80, 40
    gps = np.where(np.arange(n) < jump, 36.0, 86.0)
    trace = run(make_inputs(np.full(n, 0.6), gps, bias=0.6))
    kinds = [(e.epoch, e.kind) for e in trace.events]
    assert kinds == [(40, "gated"), (41, "gated"), (42, "gated"), (43, "gate_override")]
    override = trace.events[-1]
    assert override.speed_before_kmh == pytest.approx(36.0)
    assert override.speed_after_kmh == trace.speed_kmh[43] == pytest.approx(86.0)  # restart
    assert trace.extras["speed_var_kmh2"][43] == pytest.approx(0.25)  # var(v) := R
    assert trace.extras["innovation_kmh"][43] == pytest.approx(50.0)
    # the jump is not taken for bias: it stays at the true 0.6 counts throughout
    np.testing.assert_allclose(trace.extras["bias_counts"], 0.6)
    np.testing.assert_allclose(trace.speed_kmh[43:], 86.0)
    # gate_max_run = 0 never gates and records nothing
    ungated = run(make_inputs(np.full(n, 0.6), gps, bias=0.6), KalmanParams(gate_max_run=0))
    assert ungated.events == ()


def test_nan_before_start_and_start_from_gps():
    gps = np.array([0.0, 0.0, 5.0, 7.2, 7.2, 10.8, 10.8, 10.8])
    trace = run(make_inputs(np.zeros(8), gps, start=5, bias=0.0))
    for values in (trace.speed_kmh, *trace.extras.values()):
        assert np.isnan(values[:5]).all()
    assert trace.speed_kmh[5] == 10.8
    assert trace.extras["bias_counts"][5] == 0.0
    assert trace.extras["speed_var_kmh2"][5] == pytest.approx(0.25)  # 0.5 km/h squared
    assert np.isfinite(trace.speed_kmh[5:]).all()


def test_no_gps_at_start_starts_from_rest_but_uncertain():
    trace = run(make_inputs(np.zeros(3), [NAN, NAN, 40.0]))
    assert trace.speed_kmh[0] == 0.0
    assert trace.extras["speed_var_kmh2"][0] == pytest.approx(900.0)  # 30 km/h squared
    # the first GPS speed is taken, not gated, however far from 0 it is
    assert trace.events == ()
    assert trace.speed_kmh[2] == pytest.approx(40.0, abs=0.1)
    # had it been trusted (sigma 0.5 km/h), 3 epochs are gated and the 4th restarts v
    sure = KalmanParams(initial_speed_unknown_sigma_kmh=0.5)
    trace = run(make_inputs(np.zeros(6), [NAN, 40.0, 40.0, 40.0, 40.0, 40.0]), sure)
    assert [e.kind for e in trace.events] == ["gated"] * 3 + ["gate_override"]
    np.testing.assert_allclose(trace.speed_kmh, [0.0, 0.0, 0.0, 0.0, 40.0, 40.0])


def test_missing_accelerometer_epoch_holds_the_speed():
    inputs = make_inputs([NAN, 2.0, NAN, 2.0], [3.6, NAN, NAN, NAN], cpg=UNIT_CPG)
    trace = run(inputs, NOISELESS)
    np.testing.assert_allclose(trace.speed_kmh, [3.6, 10.8, 10.8, 18.0])


def test_params_are_validated():
    with pytest.raises(ValueError, match="gps_noise_kmh"):
        KalmanParams(gps_noise_kmh=0.0)
    with pytest.raises(ValueError, match="accel_noise_counts"):
        KalmanParams(accel_noise_counts=-1.0)
    with pytest.raises(ValueError, match="gate_sigma"):
        KalmanParams(gate_sigma=0.0)
    with pytest.raises(ValueError, match="gate_max_run"):
        KalmanParams(gate_max_run=1.5)


# --- end to end on the simulated thesis drive --------------------------------------------

OUTAGE = Outage(74.0, None)


def sim_inputs(lag_s: float) -> EpochInputs:
    """The drive's epochs as `prepare_inputs` would build them (METHOD.md section 9).

    Built from the simulator's arrays rather than through a log: at 1 Hz each epoch
    has one sample, at the fix, so a[k] is that sample; start 7 s, bias from the
    stationary window, GPS shifted by the lag, outage from 74 s to the end.
    """
    drive = simulate_drive(DriveParams(seed=2009, gps_lag_s=lag_s))
    time_s = drive.epoch_time_s
    accel = drive.accel_counts[:, 0].astype(float)
    gps = shift_gps(time_s, drive.gps_speed_kmh, lag_s)
    outage = outage_mask(time_s, (OUTAGE,))
    start = int(np.searchsorted(time_s, 7.0 - 1e-9))
    bias = stationary_bias(accel, np.where(outage, np.nan, gps), start)
    return EpochInputs(time_s, accel, gps, outage, start, bias.counts, 64.0)


def outage_rmse(trace, inputs) -> float:
    return outage_error(trace.speed_kmh, inputs.gps_kmh, inputs.outage).rmse_kmh


@pytest.mark.parametrize("lag_s", [0.0, 5.0])
def test_simulated_drive_outage_error(lag_s):
    """The KF beside the bare sensor and VD9 over the thesis outage (74 s to the end)."""
    inputs = sim_inputs(lag_s)
    kf = run(inputs)
    rmse = {
        "kf": outage_rmse(kf, inputs),
        "sensor": outage_rmse(make_method(SENSOR).run(inputs), inputs),
        "vd9": outage_rmse(make_method(parse_method("vd:9")).run(inputs), inputs),
    }
    print(f"lag {lag_s:g} s, outage RMSE km/h:", ", ".join(f"{k} {v:.2f}" for k, v in rmse.items()))
    # seed 2009: kf 2.84 / 3.01 km/h, sensor 4.71 / 4.56, vd9 the same as the sensor
    # (VD9 without prediction has nothing to correct from in the outage)
    assert rmse["kf"] < rmse["sensor"]
    assert rmse["kf"] < 4.0
    # before the outage it follows GPS closely and never gates a real GPS speed
    used = (np.arange(inputs.n) >= inputs.start) & ~inputs.outage
    assert np.sqrt(np.nanmean((kf.speed_kmh[used] - inputs.gps_kmh[used]) ** 2)) < 0.5
    assert kf.events == ()
    # the bias it carries into the outage is near the simulator's 0.6 counts in gear
    first = int(np.flatnonzero(inputs.outage)[0])
    assert kf.extras["bias_counts"][first] == pytest.approx(0.6, abs=0.15)


def test_deterministic():
    inputs = sim_inputs(5.0)
    a, b = run(inputs), run(inputs)
    np.testing.assert_array_equal(a.speed_kmh, b.speed_kmh)
    assert a.events == b.events
    assert a.extras.keys() == b.extras.keys()
    for key in a.extras:
        np.testing.assert_array_equal(a.extras[key], b.extras[key])


def test_an_axis_known_too_poorly_is_held_until_a_stop_then_integrated():
    """A phone's forward axis known to 20 degrees (over max_forward_sigma_deg): through an
    outage the filter holds its speed, as `hold` does, braking or not; once the
    vibration says the car stood it integrates from rest, for there is nothing to
    hold. 1 count = 1 m/s^2 here: 2 counts for 3 s from rest = 2, 4, 6 m/s."""
    accel = [NAN, 0, 0, 0, 0, 0, -5, -5, 0, 0, 0, 2, 2, 2]
    gps = [36.0] * 5 + [NAN] * 9
    inputs = make_inputs(accel, gps, outage=[False] * 5 + [True] * 9, cpg=UNIT_CPG)
    standing = np.zeros(14, dtype=bool)
    standing[9:11] = True
    exact = KalmanParams(
        accel_noise_counts=0.0,
        bias_walk_counts_per_sqrt_s=0.0,
        initial_bias_sigma_counts=0.0,
        standstill_speed_sigma_kmh=1e-6,
    )
    axis = AxisFit(inputs.accel_counts, inputs.bias_counts, 0.0, sigma_deg=20.0)
    own = {STANDSTILL: Standstill(standing), AXIS: axis}
    doubtful = dataclasses.replace(inputs, own=own)
    trace = run(doubtful, exact)
    np.testing.assert_allclose(trace.speed_kmh[:9], 36.0, atol=1e-6)  # held, braking too
    np.testing.assert_allclose(trace.speed_kmh[9:11], 0.0, atol=1e-6)  # stood
    np.testing.assert_allclose(trace.speed_kmh[11:], [7.2, 14.4, 21.6], atol=1e-6)
    # the axis known to 1 degree: integrated from the start, the braking included
    sure_axis = dataclasses.replace(axis, sigma_deg=1.0)
    sure = run(dataclasses.replace(doubtful, own={**own, AXIS: sure_axis}), exact)
    np.testing.assert_allclose(sure.speed_kmh[6:8], [18.0, 0.0], atol=1e-6)


def test_holding_with_gps_a_real_braking_is_not_gated_as_a_glitch():
    """An axis the filter cannot trust (r 0: it has nothing to integrate) while GPS is seen:
    the speed may move between fixes as the drive's speeds do (holding's error over an
    epoch, the HOLD product), not only by the accelerometer's noise. Braking at 2.5 m/s^2
    was gated as a glitch three epochs in a row and then overridden, the filter stepping
    behind GPS (a replay whose outage came before any axis could be fitted: the shared
    iPhone drives, 21-28 gate events after an outage at 20 s)."""
    n = 40
    speed_kmh = np.r_[np.full(15, 50.0), 50.0 - 9.0 * np.arange(1, 6), np.full(n - 20, 5.0)]
    inputs = make_inputs(np.zeros(n), speed_kmh)
    from gpsg_viz.calibration.hold_growth import HoldGrowth

    own = {
        AXIS: AxisFit(np.zeros(n), 0.0, 0.1, 0.0, sigma_deg=math.inf),
        HOLD: HoldGrowth((1.0, 2.0), (9.0, 17.0)),  # the drive's speeds move 9 km/h a second
    }
    inputs = dataclasses.replace(inputs, own=own)
    trace = make_method(KF).run(inputs)
    assert [e.kind for e in trace.events if e.kind.startswith("gate")] == []
    np.testing.assert_allclose(trace.speed_kmh[15:20], speed_kmh[15:20], atol=3.0)
    # with nothing measured of the drive, a car's braking (1.5 m/s^2 a second) is allowed
    bare = dataclasses.replace(inputs, own={AXIS: own[AXIS]})
    assert not [e for e in make_method(KF).run(bare).events if e.kind == "gate_override"]
