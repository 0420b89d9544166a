"""The Kalman filter's epochs fused into one loop, for the sweep's many passes.

`KalmanSpeed.advance` steps `_Steps.step`, `_record` and `_hold_over` once an epoch: the
readable filter, and the reference. Without a barometer (no grade, no delay: the state
reported is the one settled) this loop does the same operations in the same order on
local floats, `predict`, `update_speed`, `restart` and `zero_speed_update` written out. A
sweep steps the filter through every refit's pass and every window, and the attribute
reads and calls of one `step` per epoch cost it more than the filter's algebra (6 h:
0.84-0.91 CPU-s of filtering down to 0.38-0.47). tests/test_kalman_flat.py holds the two
paths equal, event for event and bit for bit.
"""

from __future__ import annotations

import math
from typing import Any

from gpsg_viz.calibration.hold_growth import HoldGrowth
from gpsg_viz.calibration.standstill import STANDING_MAX_KMH
from gpsg_viz.method.base import Event, Run
from gpsg_viz.units import KMH_PER_MS


def advance_fused(
    steps: Any,  # kalman._Steps (not imported: kalman imports this module)
    run: Run,
    hold: HoldGrowth | None,
    stop: int,
    held: dict[float, tuple[float, float]] | None = None,
) -> None:
    """`KalmanSpeed.advance` over epochs run.epoch + 1 .. stop - 1 without a barometer,
    on `steps`' inputs and products (the module docstring); `held`: holding's and the
    reckoning's errors by the time held, kept between calls."""
    state, events = run.state, run.events
    time_s, accel, gps, isfinite = steps.time_s, steps.accel, steps.gps_kmh, math.isfinite
    trusted, c, accel_var, walk_var, r = (
        steps.trusted,
        steps.c,
        steps.accel_var,
        steps.walk_var,
        steps.r,
    )
    gyro, gyro_drift = steps.gyro_counts_per_s, steps.gyro_drift
    unknown_var = steps.unknown_var_per_s
    lateral, leak_per_count_s = steps.lateral, steps.leak_per_count_s
    standstill, stop_believed = steps.standstill, steps.stop_believed
    r_stop, r_bias = steps.r_stop, steps.r_bias
    gate_sigma, max_run = steps.p.gate_sigma, steps.p.gate_max_run
    speed, before, extras = run.speed_kmh, run.before_kmh, run.extras
    bias_out, var_out = extras["bias_counts"], extras["speed_var_kmh2"]
    innovation_out, hold_out = extras["innovation_kmh"], extras["hold_sigma_kmh"]
    reckoning, nan = steps.reckoning, math.nan
    held = {} if held is None else held
    var_kmh2 = KMH_PER_MS**2
    v, b = state.x
    p00, p01, p11 = state.cov
    gated_run, leak_ms, drift_counts = state.gated_run, state.leak_ms, state.drift_counts
    standing, restarted, holding = state.standing, state.restarted, state.holding
    last_gps_kmh, last_gps_s, epoch = state.last_gps_kmh, state.last_gps_s, state.epoch
    for k in range(run.epoch + 1, stop):
        # step: the input, predict
        a_k = accel[k] if trusted or restarted else math.nan
        dt = time_s[k] - time_s[k - 1]
        if gyro is not None:
            b += float(gyro[k]) * dt
            drift_counts += gyro_drift * dt
        c_dt = c * dt
        moving = isfinite(a_k)
        if moving:
            f = -c_dt
            v = v + f * b + c_dt * a_k
            p00, p01 = p00 + 2.0 * f * p01 + f * f * p11, p01 + f * p11
        p00 += c_dt**2 * accel_var
        p11 += walk_var * dt
        if not moving:
            p00 += unknown_var * dt
        if moving:
            leak_ms += c * drift_counts * dt
            if lateral is not None:
                leak_ms += leak_per_count_s * float(lateral[k]) * dt
        # the GPS speed through the gate
        gps_k = gps[k] / KMH_PER_MS
        seen = isfinite(gps_k)
        if seen:
            y = gps_k - v
            s_var = p00 + r
            threshold = gate_sigma * math.sqrt(0.0 if s_var < 0.0 else s_var)  # (max)
            kind = None
            if abs(y) > threshold and max_run > 0 and not (k - 1 > 0 and not isfinite(gps[k - 1])):
                kind = "gated" if gated_run < max_run else "gate_override"
            if kind is None:  # update_speed, written out
                gated_run, leak_ms, drift_counts = 0, 0.0, 0.0
                k0, k1 = p00 / s_var, p01 / s_var
                m = 1.0 - k0
                v, b, p00, p01, p11 = (
                    v + k0 * y,
                    b + k1 * y,
                    m * m * p00 + r * k0 * k0,
                    m * (p01 - k1 * p00) + r * k0 * k1,
                    p11 - 2.0 * k1 * p01 + k1 * k1 * p00 + r * k1 * k1,
                )
                innovation_out[k] = y * KMH_PER_MS
            else:
                prior_kmh = v * KMH_PER_MS
                if kind == "gated":
                    gated_run += 1
                else:
                    gated_run, leak_ms, drift_counts = 0, 0.0, 0.0
                    v, p00, p01 = gps_k, r, 0.0  # restart
                    innovation_out[k] = y * KMH_PER_MS
                events.append(gate_event(k, time_s[k], kind, prior_kmh, v, gps_k, threshold))
        if standstill is not None:
            stood = standstill[k] and stop_believed(gps_k, v, p00 + leak_ms * leak_ms, a_k)
            if stood:  # zero_speed_update: update_speed, then update_bias, written out
                leak_ms = drift_counts = 0.0
                before_kmh = v * KMH_PER_MS
                s_var = p00 + r_stop
                k0, k1 = p00 / s_var, p01 / s_var
                y = 0.0 - v
                m = 1.0 - k0
                v, b, p00, p01, p11 = (
                    v + k0 * y,
                    b + k1 * y,
                    m * m * p00 + r_stop * k0 * k0,
                    m * (p01 - k1 * p00) + r_stop * k0 * k1,
                    p11 - 2.0 * k1 * p01 + k1 * k1 * p00 + r_stop * k1 * k1,
                )
                if moving:
                    s_var = p11 + r_bias
                    k0, k1 = p01 / s_var, p11 / s_var
                    y = a_k - b
                    m = 1.0 - k1
                    v, b, p00, p01, p11 = (
                        v + k0 * y,
                        b + k1 * y,
                        p00 - 2.0 * k0 * p01 + k0 * k0 * p11 + r_bias * k0 * k0,
                        (p01 - k0 * p11) * m + r_bias * k0 * k1,
                        m * m * p11 + r_bias * k1 * k1,
                    )
                if not standing:
                    events.append(Event(k, time_s[k], "standstill", ("KF",), before_kmh, 0.0))
            standing = stood
            restarted = restarted or stood
        if seen:
            restarted = gps_k * KMH_PER_MS <= STANDING_MAX_KMH  # (a standing car's: a stop)
            last_gps_kmh, last_gps_s = gps_k * KMH_PER_MS, time_s[k]
        if v < 0.0:
            v = 0.0
        epoch = k
        # _record, then _hold_over
        speed[k] = before[k] = v * KMH_PER_MS
        bias_out[k] = b
        speed_var = p00 + leak_ms * leak_ms
        var_out[k] = speed_var * var_kmh2
        if hold is None or seen or not isfinite(last_gps_s):
            holding = False
            continue
        held_s = time_s[k] - last_gps_s
        errs = held.get(held_s)
        if errs is None:  # holding's error and the reckoning's after held_s
            errs = hold.at(held_s), reckoning.at(held_s) if reckoning is not None else nan
            held[held_s] = errs
        hold_kmh, measured_kmh = errs
        sigma_kmh = math.sqrt(0.0 if speed_var < 0.0 else speed_var) * KMH_PER_MS  # (max)
        hold_out[k] = hold_kmh
        if not sigma_kmh > hold_kmh or measured_kmh < hold_kmh:
            holding = False
            continue
        if not holding:
            events.append(
                held_event(k, time_s[k], speed[k], last_gps_kmh, hold_kmh, sigma_kmh, held_s)
            )
        holding = True
        speed[k] = before[k] = last_gps_kmh
    state.x, state.cov, state.gated_run, state.epoch = (v, b), (p00, p01, p11), gated_run, epoch
    state.leak_ms, state.drift_counts = leak_ms, drift_counts
    state.standing, state.restarted, state.holding = standing, restarted, holding
    state.last_gps_kmh, state.last_gps_s = last_gps_kmh, last_gps_s


def gate_event(
    k: int, time_s: float, kind: str, prior_kmh: float, v_ms: float, gps_ms: float, threshold: float
) -> Event:
    """The gate's event at epoch k (both paths'): the speed before and after, m/s in."""
    return Event(
        k,
        time_s,
        kind,
        ("KF",),
        prior_kmh,
        v_ms * KMH_PER_MS,
        gps_kmh=gps_ms * KMH_PER_MS,
        threshold_kmh=threshold * KMH_PER_MS,
    )


def held_event(
    k: int,
    time_s: float,
    speed_kmh: float,
    held_kmh: float,
    hold_kmh: float,
    sigma_kmh: float,
    held_s: float,
) -> Event:
    """The hold-over's event at epoch k (both paths')."""
    return Event(
        k,
        time_s,
        "held",
        ("KF",),
        speed_kmh,
        held_kmh,
        gps_kmh=held_kmh,
        threshold_kmh=hold_kmh,
        sigma_kmh=sigma_kmh,
        held_s=held_s,
    )
