"""A Kalman filter fusing the accelerometer and GPS speed (METHOD.md section 8, `kf`).

The thesis's future work names weighting GPS against the sensor with a filter;
this is the standard peer of its VD/AD rules, on the same epochs and metrics.

State x = [v, b]: speed in m/s and the forward accelerometer bias in counts.
At each used epoch k > s, with dt = t_k - t_(k-1) and c = 9.81 / counts_per_g:

    predict   v <- v + (a[k] - b) * c * dt          b <- b
              F = [[1, -c*dt], [0, 1]],  u = a[k] enters through B = [c*dt, 0]
              Q = diag((c * dt * accel_noise)^2, bias_walk^2 * dt)
    update    z = gps[k] / 3.6,  H = [1, 0],  R = (gps_noise / 3.6)^2
              y = z - v,  S = P[0,0] + R,  K = P H^T / S
              x <- x + K y,  P <- (I - K H) P (I - K H)^T + K R K^T   (Joseph form)

A measurement is skipped where the GPS speed is NaN (no fix, or inside an
outage, where the filter only predicts and the speed variance grows), and
rejected by the innovation gate when |y| > gate_sigma * sqrt(S): a glitch then
does not yank the speed, and the rejection is an event (kind "gated"). At most
`gate_max_run` GPS speeds in a row are rejected; at the next one the speed
restarts from GPS (v := gps, var(v) := R, no speed/bias covariance; the bias
estimate and its variance are kept: a gross disagreement says nothing about the
bias), kind "gate_override". So a filter that has lost track (say, GPS lag left
uncompensated, where GPS trails the accelerometer by ~5 s, or a start from rest
that was wrong) cannot lock itself out of GPS, nor learn a false bias. An epoch
without accelerometer samples (a[k] NaN) has no input: the speed is held, as in
the other methods, and only the process noise is added. The filter does not
use the thesis's predicted points (section 7): `plan` is accepted and ignored.
Its state between epochs is x, P and the count of GPS speeds rejected in a row
(`KalmanState`), so a run resumes from any epoch.

On a phone the forward axis is the rotation fit's (calibrate.py, RotationCalibration),
and the barometer's grade is taken late: a phone reports its height seconds late,
so the state is settled that many epochs behind the run, each epoch filtered with
the grade of its own time, and the speed reported is that state carried on to the
present with the latest grade known (`advance`; with no delay the two are one).

Why not filterpy: a 2-state filter is a dozen lines of 2x2 algebra, written
out here on Python floats so every step can be checked by hand against the tests. filterpy
would add a dependency that also pulls in scipy and matplotlib. (It was long
unmaintained: 1.4.5, whose files are dated 2018-10-10, stayed the last release
for years; the index this project uses now also offers a 2.0.0 wheel with files
dated 2026-10-26, so "unmaintained since 2018" no longer holds as such.)
"""

from __future__ import annotations

import copy
import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any, ClassVar

from gpsg_viz.calibration.grade.barometer import BaroGrade, BaroGradeParams, window_for_noise
from gpsg_viz.calibration.hold_growth import HoldGrowth
from gpsg_viz.calibration.products import (
    AXIS,
    BAROMETER,
    GYRO,
    HOLD,
    RECKONING,
    STANDSTILL,
    Barometer,
)
from gpsg_viz.calibration.standstill import STANDING_MAX_KMH
from gpsg_viz.method.base import (
    RESET_MARKER,
    Event,
    EventKind,
    Marker,
    MethodSpec,
    Run,
    Series,
    SpeedMethod,
    declare_kinds,
    number_name,
    parse_params,
)
from gpsg_viz.method.inputs import EpochInputs
from gpsg_viz.method.kalman_fused import advance_fused, gate_event, held_event
from gpsg_viz.units import GRAVITY_MS2, KMH_PER_MS


@dataclass(frozen=True)
class KalmanParams:
    """Noise model of the speed/bias filter; defaults suit 1 g = 64 counts with 1 Hz GPS.

    - `accel_noise_counts`: sigma of an epoch's mean forward counts about the true
      acceleration plus bias; 1 count = 0.153 m/s^2 = 0.55 km/h per 1 s step. The
      MMA7455L's 8-bit step and engine vibration give about one count per sample;
      the rest is the rectangle rule's error while the acceleration changes (a
      1.4 m/s^2 ramp within one epoch is ~5 counts off for that step). 2 counts.
    - `bias_walk_counts_per_sqrt_s`: random walk of the bias (vibration, tilt, road
      grade: the thesis's dynamic bias). 0.02 counts/sqrt(s) lets it move ~0.2
      counts in 100 s and ~0.85 counts in 30 min, yet keeps the estimate steady
      enough to carry an outage (every 0.1 count of bias error is 0.055 km/h/s of
      drift, 2.8 km/h after 50 s of outage). Larger values make the estimate at the
      outage's start noisier; smaller ones stop it following a real change.
    - `gps_noise_kmh`: sigma of the GPS speed. SiRF Star III specifies 0.1 m/s
      (0.36 km/h); RMC's 0.1-knot resolution is 0.19 km/h. 0.5 km/h covers both.
    - `initial_speed_sigma_kmh`: sigma of v at the start epoch, which is set to the
      GPS speed there (one GPS measurement). `initial_speed_unknown_sigma_kmh` is
      used instead when there is no GPS speed at the start and v starts at 0
      (the car is assumed to stand, as in the other methods, but not trusted).
    - `initial_bias_sigma_counts`: the least sigma of the starting bias
      (inputs.bias_counts): the thesis finds the dynamic bias dominates, so one
      count, the size of the gear-change step in the data, 0.14 -> ~0.6. Where the
      bias estimate says it is known worse (inputs.bias_sigma_counts: a least-squares
      fit, or 5 counts when no estimate could be made), the filter starts that wide.
    - `zero_speed_updates`: at the epochs the accelerometer's vibration says the car
      stands (inputs.standstill; standstill.py), the filter measures v = 0 with
      sigma `standstill_speed_sigma_kmh`, and the forward reading as the bias with
      sigma `standstill_bias_sigma_counts` (a standing car's reading is its bias,
      grade compensated): the integration's drift ends at every stop, in outages
      too, and the bias is re-learnt there. Off: the thesis-like filter of before.
      The vibration never overrules what is known of the speed: no stop where a GPS
      speed above `standstill_max_gps_kmh` is seen, and inside an outage only where
      the filter's own speed is under `standstill_max_speed_kmh` or 3 sigma of it (a
      smooth car's vibration can read as a stop's: the thesis's device, 64 counts/g,
      spreads 0.9 counts at 30 km/h). The bound is wide where the history vouches for
      the detector (the motion seen lies clear above its threshold): a filter 30 s into
      an outage may have drifted 15-20 km/h off when a real stop comes (trip2), and
      that stop is what ends its drift. Where it does not (the threshold is the motion's
      own quietest, or not yet checked), it is `standstill_doubtful_max_speed_kmh`: on
      the thesis's device class the detector then called a car at 22 km/h standing.

    - `learn_bias_walk`: without a barometer, the bias the filter learns is the bias
      plus g sin(grade), and it wanders as the road does: the walk is then at least
      the calibration's measure of that wander (bias.py's bias_walk, from the
      history), so that the filter is as unsure through an outage as it should be.
    - `hold_when_unsure`: through an outage, where the filter's own 1-sigma exceeds
      the error holding the last GPS speed would make after as long (the log's own
      history: hold_growth.py), it reports that speed instead, as `hold` would (its
      state goes on: a stop, read from the vibration, gives it back the lead). The
      switch is an event (kind "held") with both numbers. Not where the history
      measured integrating the reading (from the bias of the half minute before, the
      inputs' RECKONING: hold_growth.py) to err less than holding after as long: the
      filter's sigma stands on a noise model set for the thesis board, that measure on
      this drive (the device matrix's highway phone: kf 5.45 -> 4.21 km/h mean, hold
      5.48; every other class and both shared drives as they were). Not given with the
      barometer, whose grade the filter takes as it goes.
    - `barometer_grade`: where the inputs carry a barometric height (a phone's
      barometer, `--grade baro` or `auto`), the filter takes the road grade from
      it against its own distance (grade/barometer.py, over a window as short as the
      barometer's noise allows, inputs.baro_noise_m) and removes g sin(grade) from
      the forward reading, in outages too.
    - `gyro_grade`: where the inputs carry the gyroscope's pitch (`--grade gyro`, or
      `auto` where it pays: grade/gyro.py), each epoch the bias moves by the change of
      gravity's share of the forward reading the pitch rate gives: a control input, with
      GPS and through outages, so that the bias walk is only what the gyroscope leaves
      (its angle random walk at least, the inputs' AxisFit.walk_counts_per_sqrt_s). The
      gyro's bias sigma enters the speed variance as the error it integrates to (g sigma
      t^2 / 2 after t s, in `KalmanState.leak_ms`). A gyroscope whose history's slope is
      near 1, known well (`GyroPitch.verified`), vouches for an axis whose correlation
      is under `min_forward_correlation`: on a hilly road the grade's swings, not the
      axis, hold r down. On trip2 without its barometer, kf went from 12.03 / 34.87
      km/h (no grade) to 5.16 / 12.49 (with the barometer 4.70 / 13.14); on sample_trip
      from 14.38 / 110.86 to 10.97 / 59.88 (barometer 3.07 / 14.65): its raw
      gyroscope's slope against the counts is 0.7, and what it leaves wanders.
    - `baro_delay_s`: how late the barometer reports the height; < 0: the
      calibration's estimate (inputs.baro_delay_s, 0 where none). With a delay of d
      epochs the filter's state is settled d epochs behind, each epoch filtered once
      the height of its own time has been read, and the speed reported is that state
      carried on with the latest grade (`advance`). 3 s on the iPhone drives.
    - `baro_cabin`: take the cabin's pressure out of the barometric height:
      kappa * v^2 / 2g with the calibration's kappa (inputs.baro_kappa) and the
      filter's own speed at the time the height stands for.
    - `min_forward_correlation`, `max_forward_sigma_deg`: where the forward axis was
      estimated (a phone: the rotation fit, calibrate.py) and explains the GPS speed
      changes with a correlation below the first, or its heading is known worse than
      the second (1 sigma), the filter does not integrate the accelerometer: it holds
      its speed through outages, as `hold` does, until the vibration says the car
      stood (from a stop there is nothing to hold: it integrates from there, stops
      included; where no axis could be fitted at all, the drive not yet moved with GPS,
      along the axis the car pulls away on, calibration/pull_away.py: the device
      matrix's dash class went 1.54 / 56.04 -> 0.61 / 2.22 km/h, its first windows no
      longer held at 0 while the car drove off). Within it, the heading's sigma enters
      the filter's speed variance: the
      lateral reading integrated since the last speed measured, times sin(sigma)
      (`KalmanState.leak_ms`; a systematic error, so summed with its sign, not as noise).
      A heading 5 degrees off leaks 9 % of a turn's lateral acceleration
      into the forward one (a 0.2 g turn of 5 s: 3 km/h); on the iPhone drives, below
      4-5 s of turning or 40 s of history, the fit's sigma is 5-25 degrees and the axis
      10-30 degrees off. r 0.5 is the estimator's own reliability: with the rotation
      fit, r is held down by the road's grade more than by the axis (a hilly 100 s of
      trip2 reads r 0.78 with the axis within 3 degrees).
    - `gate_sigma`: reject a GPS speed whose innovation exceeds this many sigma
      of S (math.inf: never gate). 5 sigma: a real GPS speed almost never trips it.
    - `gate_max_run`: at most this many GPS speeds in a row are rejected (epochs
      without GPS do not break the run); at the next the speed restarts from GPS
      (0: never gate). 3 s of glitch is rejected; a longer disagreement means the
      filter, not GPS, is wrong. The first GPS speed after an epoch without one (the
      end of an outage or a gap) is never gated: the filter has drifted there, and
      stops inside the outage shrink its variance, so it rejected the returning GPS
      for three epochs on trip2.
    """

    accel_noise_counts: float = 2.0
    bias_walk_counts_per_sqrt_s: float = 0.02
    gps_noise_kmh: float = 0.5
    initial_speed_sigma_kmh: float = 0.5
    initial_speed_unknown_sigma_kmh: float = 30.0
    initial_bias_sigma_counts: float = 1.0
    gate_sigma: float = 5.0
    gate_max_run: int = 3
    zero_speed_updates: bool = True
    standstill_speed_sigma_kmh: float = 0.2
    standstill_bias_sigma_counts: float = 0.5
    standstill_max_gps_kmh: float = 3.0
    standstill_max_speed_kmh: float = 25.0
    standstill_doubtful_max_speed_kmh: float = 5.0
    learn_bias_walk: bool = True
    hold_when_unsure: bool = True
    barometer_grade: bool = True
    gyro_grade: bool = True
    baro_delay_s: float = -1.0
    baro_cabin: bool = True
    min_forward_correlation: float = 0.5
    max_forward_sigma_deg: float = 5.0

    def __post_init__(self) -> None:
        if not (self.gps_noise_kmh > 0 and math.isfinite(self.gps_noise_kmh)):
            raise ValueError(f"gps_noise_kmh must be a finite number > 0, got {self.gps_noise_kmh}")
        for name in (
            "accel_noise_counts",
            "bias_walk_counts_per_sqrt_s",
            "initial_speed_sigma_kmh",
            "initial_speed_unknown_sigma_kmh",
            "initial_bias_sigma_counts",
            "standstill_speed_sigma_kmh",
            "standstill_bias_sigma_counts",
            "standstill_max_gps_kmh",
            "standstill_max_speed_kmh",
            "standstill_doubtful_max_speed_kmh",
            "min_forward_correlation",
        ):
            value = getattr(self, name)
            if not (value >= 0 and math.isfinite(value)):
                raise ValueError(f"{name} must be a finite number >= 0, got {value}")
        if not isinstance(self.gate_max_run, int) or self.gate_max_run < 0:
            raise ValueError(f"gate_max_run must be an integer >= 0, got {self.gate_max_run}")
        if not self.gate_sigma > 0:
            raise ValueError(f"gate_sigma must be > 0 (math.inf: no gate), got {self.gate_sigma}")


_WHERE = "epoch %d, t=%.1f s"
_GATED_TEXT = (
    "|gps-v| %.2f > %.2f km/h: GPS %.2f rejected, v stays %.2f km/h (KF gate; " + _WHERE + ")"
)
_OVERRIDE_TEXT = "v := gps %.2f km/h (KF gate override after repeated rejections; " + _WHERE + ")"


def _describe_gated(e: Event) -> str:
    before, gps = e.speed_before_kmh, e.gps_kmh
    return _GATED_TEXT % (
        abs(before - gps),
        e.threshold_kmh,
        gps,
        e.speed_after_kmh,
        e.epoch,
        e.time_s,
    )


def _describe_override(e: Event) -> str:
    return _OVERRIDE_TEXT % (e.gps_kmh, e.epoch, e.time_s)


# a rejected GPS speed is marked at its own value, apart from the filter's speed
GATED = EventKind(
    "gated",
    "INFO",
    Marker("gated", "GPS rejected by the gate", "cross", 6.0, "gps_kmh"),
    _describe_gated,
)
# the restart from GPS is a reset like VD's, drawn with the same marker
# the filter overruled its own gate: worth a look (WARN); the rest is routine
GATE_OVERRIDE = EventKind("gate_override", "WARN", RESET_MARKER, _describe_override)

_STOP_TEXT = (
    "v %.2f -> %.2f km/h (KF standstill: zero-speed update, bias re-learnt; " + _WHERE + ")"
)


def _describe_stop(e: Event) -> str:
    return _STOP_TEXT % (e.speed_before_kmh, e.speed_after_kmh, e.epoch, e.time_s)


_HELD_TEXT = (
    "v-sigma %.2f > holding's %.2f km/h after %.0f s without GPS: v %.2f -> %.2f km/h, "
    "the last GPS speed held (KF hold-over; " + _WHERE + ")"
)


def _describe_held(e: Event) -> str:
    return _HELD_TEXT % (
        e.sigma_kmh,
        e.threshold_kmh,
        e.held_s,
        e.speed_before_kmh,
        e.speed_after_kmh,
        e.epoch,
        e.time_s,
    )


# the filter less sure of itself than holding GPS would be: it holds (INFO: by design)
HELD = EventKind("held", "INFO", Marker("held", "holds GPS", "up", 6.0), _describe_held)

# the first epoch of each stop, where the zero-speed updates begin: bookkeeping (DEBUG)
STOP = EventKind("standstill", "DEBUG", Marker("stops", "stop", "square", 5.0), _describe_stop)


@dataclass
class KalmanState:
    """The filter between two epochs: state x = (v m/s, b counts), covariance P as
    (p00, p01, p11), and the number of GPS speeds rejected in a row. Python floats, not
    2x2 numpy products: a sweep steps the filter through every window, and numpy's
    per-call overhead dwarfs a 2x2 product."""

    x: tuple[float, float]
    cov: tuple[float, float, float]
    gated_run: int = 0
    standing: bool = False  # the last epoch stood (a stop's first epoch is an event)
    grade: BaroGrade | None = None  # the road grade from the barometer, where there is one
    epoch: int = -1  # the epoch x and P stand at (behind the run's by the barometer's delay)
    restarted: bool = False  # the car stood since the last GPS speed
    last_gps_kmh: float = math.nan  # the last GPS speed seen, and when (hold's speed)
    last_gps_s: float = math.nan
    holding: bool = False  # the speed reported is the last GPS speed, held
    # the speed error a heading off by its 1-sigma has added since the last speed measured
    # (m/s): sin(sigma) times the lateral reading integrated, its sign kept
    leak_ms: float = 0.0
    # the bias error the gyroscope's bias sigma has added since then (counts): it integrates
    # into leak_ms (g sigma t^2 / 2 after t s)
    drift_counts: float = 0.0

    @property
    def speed_var(self) -> float:
        """var(v), (m/s)^2: the filter's own, and the leak of the axis and of the
        gyroscope's bias."""
        return self.cov[0] + self.leak_ms * self.leak_ms

    def __deepcopy__(self, memo: dict) -> KalmanState:
        """A branch's copy (sweep.py, at each window): every field is immutable but the
        grade tracker; copy.deepcopy's generic walk cost more than the filter's step, and
        dataclasses.replace (which calls __init__ by keyword) several times a shallow copy."""
        new = self._shallow()
        if self.grade is not None:
            new.grade = copy.deepcopy(self.grade, memo)
        return new

    def carried(self) -> KalmanState:
        """A copy to carry on past `epoch` (the grade tracker is not carried: shared)."""
        new = self._shallow()
        new.grade = None
        return new

    def _shallow(self) -> KalmanState:
        """The same fields in a new state (the fields are immutable, the tracker shared)."""
        new = object.__new__(KalmanState)
        new.__dict__.update(self.__dict__)
        return new


_FLAT = (
    True  # kalman_fused.advance_fused where it applies (False: `step` at every epoch; the tests')
)
_KEPT_STEPS = 4  # steppers a filter keeps, by inputs (`KalmanSpeed._steps`)
# how fast the speed may change where nothing says (no input, no history): a car's braking
UNKNOWN_ACCEL_MS2 = 1.5


class _Steps:
    """One epoch of the filter on any KalmanState (the settled one, and the one carried on
    to the present): the input, `predict`, the GPS speed through the `gate` to `update_speed`
    or `restart`, then `zero_speed_update` where the car stands."""

    def __init__(self, p: KalmanParams, inputs: EpochInputs):
        self.p = p
        self.c = GRAVITY_MS2 / inputs.counts_per_g  # m/s^2 per count
        self.counts_per_g = inputs.counts_per_g
        lists = inputs.lists
        self.gps_kmh = lists.gps_seen_kmh  # NaN inside outages
        self.time_s = lists.time_s
        # an estimated axis known that poorly (NaN: the axis is given) is not integrated
        # until the car has stood since the last GPS speed (`accel_at`)
        axis = inputs.own.get(AXIS)
        correlation = math.nan if axis is None else axis.correlation
        sigma_deg = math.nan if axis is None else axis.sigma_deg
        gyro = inputs.own.get(GYRO) if p.gyro_grade else None
        vouched = gyro is not None and gyro.verified  # the gyroscope's check of the axis
        trusted = not correlation < p.min_forward_correlation or vouched
        self.trusted = trusted and not sigma_deg > p.max_forward_sigma_deg
        lateral = None if axis is None else axis.lateral_counts
        leak = math.sin(math.radians(sigma_deg)) if math.isfinite(sigma_deg) else 0.0
        self.lateral = lateral if lateral is not None and leak > 0.0 else None
        self.leak_per_count_s = leak * self.c  # m/s per count-second of lateral reading
        # the gyroscope's pitch: the bias moves with gravity's share of the forward reading
        self.gyro_counts_per_s = None if gyro is None else gyro.rate_counts_per_s
        # what its bias's sigma adds each second to the bias's error, counts/s
        self.gyro_drift = 0.0 if gyro is None else gyro.bias_sigma_rad_s * self.counts_per_g
        self.accel = lists.accel_counts
        stops = inputs.own.get(STANDSTILL)
        # (a list: read at every epoch; a filter keeps its stepper, `KalmanSpeed._steps`)
        standing = p.zero_speed_updates and stops is not None
        self.standstill = stops.mask.tolist() if standing else None
        self.stop_max_kmh = p.standstill_max_speed_kmh
        if stops is not None and not stops.sure:  # a detector the history does not vouch for
            self.stop_max_kmh = p.standstill_doubtful_max_speed_kmh
        self.r = (p.gps_noise_kmh / KMH_PER_MS) ** 2
        self.r_stop = (p.standstill_speed_sigma_kmh / KMH_PER_MS) ** 2
        self.r_bias = p.standstill_bias_sigma_counts**2
        self.accel_var = p.accel_noise_counts**2
        walk = p.bias_walk_counts_per_sqrt_s
        learnt = math.nan if axis is None else axis.walk_counts_per_sqrt_s
        no_vertical = not (p.barometer_grade and BAROMETER in inputs.own)
        if p.learn_bias_walk and no_vertical and axis is not None and not axis.graded:
            # (NaN: too little history to tell; a prior walk there made the filter follow
            # the noise of its first minute: the device matrix's thesis class, 1.15 ->
            # 1.31 km/h mean, 24 -> 43 worst)
            walk = max(walk, learnt) if math.isfinite(learnt) else walk
        self.walk_var = walk**2
        # without an input the speed moves as the drive's speeds do (holding's error over
        # an epoch, the history's), not by the accelerometer's noise: else a filter that
        # holds with GPS (an axis it cannot trust) gated a real braking as a glitch
        hold = inputs.own.get(HOLD)
        interval_s = inputs.typical_interval_s
        moved_ms = hold.at(interval_s) / KMH_PER_MS if hold is not None else math.nan
        if not moved_ms > 0:
            moved_ms = UNKNOWN_ACCEL_MS2 * interval_s
        self.unknown_var_per_s = moved_ms * moved_ms / interval_s
        self.innovation: dict[int, float] = {}
        self.reckoning = inputs.own.get(RECKONING)

    def accel_at(self, state: KalmanState, k: int) -> float:
        """The forward counts the filter integrates at epoch k: none (NaN) from an axis too
        poorly known, until the car has stood since the last GPS speed (from a stop there is
        nothing to hold)."""
        return self.accel[k] if self.trusted or state.restarted else math.nan

    def stop_believed(self, gps_ms: float, v_ms: float, var_v: float, a_counts: float) -> bool:
        """Whether a stop the vibration says fits what is known of the speed: the GPS
        speed seen (m/s), else the filter's own prediction and its variance, where it
        integrates (holding, `a_counts` NaN, it knows nothing of a stop: the vibration
        is all there is)."""
        if math.isfinite(gps_ms):
            return gps_ms * KMH_PER_MS <= self.p.standstill_max_gps_kmh
        if not math.isfinite(a_counts):
            return True
        sigma_kmh = math.sqrt(max(var_v, 0.0)) * KMH_PER_MS
        limit_kmh = max(self.stop_max_kmh, 3.0 * sigma_kmh)
        return v_ms * KMH_PER_MS <= limit_kmh

    def speed_at(self, state: KalmanState, k: int) -> float:
        """The speed at epoch k predicted from `state` (at k - 1) without the grade, m/s."""
        a_k = self.accel_at(state, k)
        v, b = state.x
        if math.isfinite(a_k):
            v += (a_k - b) * self.c * (self.time_s[k] - self.time_s[k - 1])
        return max(v, 0.0)

    def step(self, state: KalmanState, k: int, grade: float, events: list | None) -> None:
        """Epoch k on `state` (which stands at k - 1), with the road's `grade` (rise/run);
        events go to `events` unless None."""
        time_s = self.time_s
        a_k = self.accel[k] if self.trusted or state.restarted else math.nan  # (accel_at)
        if grade:  # gravity along the road
            a_k = a_k - grade / math.sqrt(1.0 + grade * grade) * self.counts_per_g
        dt = time_s[k] - time_s[k - 1]
        v, b = state.x
        drift_counts = state.drift_counts
        # the pitch turns gravity's share of the reading: the bias follows it
        if self.gyro_counts_per_s is not None:
            b += float(self.gyro_counts_per_s[k]) * dt
            drift_counts += self.gyro_drift * dt
        v, b, p00, p01, p11 = predict(
            v, b, *state.cov, a_k, self.c * dt, self.accel_var, self.walk_var * dt
        )
        if not math.isfinite(a_k):
            p00 += self.unknown_var_per_s * dt
        leak_ms = state.leak_ms
        if math.isfinite(a_k):
            leak_ms += self.c * drift_counts * dt
            if self.lateral is not None:
                leak_ms += self.leak_per_count_s * float(self.lateral[k]) * dt
        gated_run = state.gated_run
        gps_k = self.gps_kmh[k] / KMH_PER_MS
        if math.isfinite(gps_k):
            r = self.r
            y = gps_k - v
            # (max: a mutated log whose time runs back made the variance negative)
            threshold = self.p.gate_sigma * math.sqrt(max(p00 + r, 0.0))
            # GPS back after epochs without it (an outage, a gap) is taken as it is:
            # the filter drifted there, so disagreeing says nothing of a glitch
            returning = k - 1 > 0 and not math.isfinite(self.gps_kmh[k - 1])
            kind = gate(abs(y), threshold, gated_run, self.p.gate_max_run, returning)
            prior_kmh = v * KMH_PER_MS
            if kind == "gated":  # rejected: the speed stays the prediction
                gated_run += 1
            elif kind == "gate_override":  # too long a disagreement, like a VD reset
                gated_run, leak_ms, drift_counts = 0, 0.0, 0.0
                v, p00, p01 = restart(gps_k, r)
                self.innovation[k] = y * KMH_PER_MS
            else:
                gated_run, leak_ms, drift_counts = 0, 0.0, 0.0
                v, b, p00, p01, p11 = update_speed(v, b, p00, p01, p11, gps_k, r)
                self.innovation[k] = y * KMH_PER_MS
            if kind is not None and events is not None:
                events.append(gate_event(k, time_s[k], kind, prior_kmh, v, gps_k, threshold))
        if self.standstill is not None:
            var_v = p00 + leak_ms * leak_ms
            standing = bool(self.standstill[k]) and self.stop_believed(gps_k, v, var_v, a_k)
            if standing:
                leak_ms = drift_counts = 0.0
                before_kmh = v * KMH_PER_MS
                v, b, p00, p01, p11 = zero_speed_update(
                    v, b, p00, p01, p11, a_k, self.r_stop, self.r_bias
                )
                if not state.standing and events is not None:
                    events.append(Event(k, time_s[k], "standstill", ("KF",), before_kmh, 0.0))
            state.standing = standing
            state.restarted = state.restarted or standing
        if math.isfinite(gps_k):  # a standing car's GPS speed is a stop too: from there the
            # filter integrates whatever its axis (an accelerometer read once a second has
            # no vibration to say so)
            state.restarted = gps_k * KMH_PER_MS <= STANDING_MAX_KMH
            state.last_gps_kmh, state.last_gps_s = gps_k * KMH_PER_MS, time_s[k]
        if v < 0.0:  # a car does not reverse here: never report a negative speed
            v = 0.0
        state.x, state.cov, state.gated_run, state.epoch = (v, b), (p00, p01, p11), gated_run, k
        state.leak_ms, state.drift_counts = leak_ms, drift_counts


class KalmanSpeed(SpeedMethod):
    """Speed and accelerometer bias by a linear Kalman filter (accelerometer in, GPS speed out)."""

    kind = "kf"
    description = "Kalman filter"
    # its own forward axis (calibrate.py, RotationCalibration: why), the barometer, the stops
    calibrations = (AXIS, BAROMETER, STANDSTILL, HOLD, GYRO, RECKONING)
    params_type = KalmanParams
    event_kinds = declare_kinds(GATED, GATE_OVERRIDE, STOP, HELD)
    series: ClassVar[Mapping[str, Series]] = {
        "bias_counts": Series("bias", "bias estimate, counts"),
        "speed_var_kmh2": Series("speed_var", "speed variance, (km/h)^2"),
        "innovation_kmh": Series("innovation", "GPS innovation, km/h"),
        "grade_percent": Series("grade", "grade from the barometer, %"),
        "hold_sigma_kmh": Series("hold_sigma", "holding's expected error, km/h"),
    }

    @classmethod
    def name_of(cls, params: KalmanParams) -> str:
        """`kf`, or with the parameters that differ from the defaults: `kf_gate_sigma4`."""
        changed = [
            f"{f.name}{number_name(getattr(params, f.name))}"
            for f in fields(KalmanParams)
            if getattr(params, f.name) != f.default
        ]
        return "_".join(["kf", *changed])

    @classmethod
    def parse(cls, argument: str | None) -> MethodSpec:
        """`kf`, or `kf:NAME=VALUE,...` with KalmanParams' field names."""
        return cls.spec(parse_params(KalmanParams, argument))

    def own_inputs(self, shared: EpochInputs, products: Mapping[str, Any]) -> EpochInputs:
        """The shared inputs along its own axis, where it has one, with its products."""
        inputs = super().own_inputs(shared, products)
        axis = inputs.own.get(AXIS)
        if axis is None:
            return inputs
        return dataclasses.replace(
            inputs,
            accel_counts=axis.accel_counts,
            bias_counts=axis.bias_counts,
            bias_sigma_counts=axis.bias_sigma_counts,
        )

    def start(self, inputs: EpochInputs) -> Run:
        n, s = inputs.n, inputs.start
        nan = [math.nan] * n
        run = Run(s, None, list(nan), list(nan))
        series = [key for key in self.series if key != "grade_percent"]
        if self._barometer(inputs) is not None:
            series.append("grade_percent")
        run.extras = {key: list(nan) for key in series}
        if s >= n:
            return run
        p = self.params
        gps_s = float(inputs.gps_seen_kmh[s]) / KMH_PER_MS
        have_gps = math.isfinite(gps_s)
        sigma_v0 = p.initial_speed_sigma_kmh if have_gps else p.initial_speed_unknown_sigma_kmh
        x = (gps_s if have_gps else 0.0, float(inputs.bias_counts))
        bias_sigma = p.initial_bias_sigma_counts
        if math.isfinite(inputs.bias_sigma_counts):
            bias_sigma = max(bias_sigma, inputs.bias_sigma_counts)
        cov = ((sigma_v0 / KMH_PER_MS) ** 2, 0.0, bias_sigma**2)
        grade = None
        baro = self._barometer(inputs)
        if baro is not None:
            grade = BaroGrade(BaroGradeParams(window_m=window_for_noise(baro.noise_m)))
        run.state = KalmanState(x, cov, grade=grade, epoch=s)
        if grade is not None:
            grade.update(0.0, float(baro.height_m[s]))
        self._record(run, s)
        return run

    def _barometer(self, inputs: EpochInputs) -> Barometer | None:
        """The barometer, where the inputs have one and the filter takes its grade."""
        return inputs.own.get(BAROMETER) if self.params.barometer_grade else None

    def advance(self, run: Run, inputs: EpochInputs, plan: Mapping, stop: int) -> None:
        """Filter over epochs run.epoch + 1 .. stop - 1. `plan` is ignored.

        With a barometer that reports late (`baro_delay_s`, d epochs), the state is
        settled d epochs behind: the height read at epoch k is the road's at k - d, so
        epoch k - d is filtered then, with the grade it had. The speed reported at k
        is that state carried on to k with the latest grade known (and the GPS and
        stops of those epochs): only the last d epochs' change of grade is unknown.
        """
        del plan  # the filter does not use the thesis's predicted correction points
        if run.state is None:
            return
        steps = self._steps(inputs)
        hold = inputs.own.get(HOLD) if self.params.hold_when_unsure else None
        state = run.state
        tracker = state.grade
        baro = self._barometer(inputs)
        if baro is None and tracker is None and _FLAT:
            advance_fused(steps, run, hold, stop, self._held_memo(hold, steps.reckoning))
            run.epoch = max(run.epoch, stop - 1)
            return
        height = None if baro is None else baro.height_m
        grade_pct = run.extras.get("grade_percent")
        lag = self._delay_epochs(inputs)
        kappa = baro.kappa if baro is not None and self.params.baro_cabin else 0.0
        kappa = kappa if math.isfinite(kappa) else 0.0  # the cabin's, per v^2 / 2g
        for k in range(run.epoch + 1, stop):
            settle = k - lag
            if settle > state.epoch:
                grade = 0.0
                if tracker is not None:  # the road's height at `settle`, read at k
                    dt = steps.time_s[settle] - steps.time_s[settle - 1]
                    v = steps.speed_at(state, settle)  # the cabin's, at `settle`
                    road_m = float(height[k]) - kappa * v * v / (2.0 * GRAVITY_MS2)
                    grade = tracker.update(state.x[0] * dt, road_m)
                steps.step(state, settle, grade, None if lag else run.events)
            if tracker is not None:
                grade_pct[k] = tracker.grade * 100.0
            if state.epoch == k:
                out = state
            else:  # carried on to k with the latest grade; only epoch k's events count
                out = state.carried()
                latest = tracker.grade if tracker is not None else 0.0
                for i in range(state.epoch + 1, k + 1):
                    steps.step(out, i, latest, run.events if i == k else None)
            innovation = steps.innovation.pop(k, None)
            if innovation is not None:
                run.extras["innovation_kmh"][k] = innovation
            steps.innovation.clear()
            self._record(run, k, out)
            if hold is not None and not math.isfinite(steps.gps_kmh[k]):
                self._hold_over(run, state, out, k, steps, hold)
            else:
                state.holding = False
        run.epoch = max(run.epoch, stop - 1)

    def _held_memo(
        self, hold: HoldGrowth | None, reckoning: HoldGrowth | None
    ) -> dict[float, tuple[float, float]]:
        """What holding and the reckoning err after t s held, by t, while the refit's
        products last (kalman_fused): a sweep asks at every epoch of every window, the
        same few holds again and again (both are functions of t alone)."""
        kept = self.__dict__.get("_held")
        if kept is None or kept[0] is not hold or kept[1] is not reckoning:
            kept = self._held = (hold, reckoning, {})
        return kept[2]

    def _steps(self, inputs: EpochInputs) -> _Steps:
        """The epochs' stepper on `inputs`, kept for the last few inputs stepped over (each
        held, so that its id is its own): a sweep advances the filter on the same two, the
        pass's and the windows', at every window, and making one reads every product.
        A stepper only refers to the inputs' lists and arrays, which a window withholds GPS
        from in place."""
        kept = self.__dict__.setdefault("_kept_steps", {})
        found = kept.get(id(inputs))
        if found is not None and found[0] is inputs:
            return found[1]
        steps = _Steps(self.params, inputs)
        if len(kept) >= _KEPT_STEPS:
            kept.clear()
        kept[id(inputs)] = (inputs, steps)
        return steps

    def __getstate__(self) -> dict:
        """Without the memos (`_held_memo`, `_steps`): rebuilt where they are asked for."""
        return {k: v for k, v in self.__dict__.items() if k not in ("_held", "_kept_steps")}

    @staticmethod
    def _hold_over(
        run: Run, state: KalmanState, out: KalmanState, k: int, steps: _Steps, hold: HoldGrowth
    ) -> None:
        """Without GPS at k, the last GPS speed held where holding is expected to err less
        than the filter's own 1-sigma says it does (`hold_when_unsure`)."""
        if not math.isfinite(out.last_gps_s):
            state.holding = False
            return
        held_s = steps.time_s[k] - out.last_gps_s
        hold_kmh = hold.at(held_s)
        sigma_kmh = math.sqrt(max(out.speed_var, 0.0)) * KMH_PER_MS
        run.extras["hold_sigma_kmh"][k] = hold_kmh
        reckoning = steps.reckoning
        measured_kmh = reckoning.at(held_s) if reckoning is not None else math.nan
        if not sigma_kmh > hold_kmh or measured_kmh < hold_kmh:
            state.holding = False
            return
        speed = out.last_gps_kmh
        if not state.holding:
            at_s = steps.time_s[k]
            run.events.append(
                held_event(k, at_s, run.speed_kmh[k], speed, hold_kmh, sigma_kmh, held_s)
            )
        state.holding = True
        run.speed_kmh[k] = run.before_kmh[k] = speed

    def _delay_epochs(self, inputs: EpochInputs) -> int:
        """The barometer's delay in epochs (0 without a barometer used)."""
        baro = self._barometer(inputs)
        if baro is None:
            return 0
        delay_s = self.params.baro_delay_s
        if delay_s < 0:  # the calibration's estimate, where it made one
            delay_s = baro.delay_s if math.isfinite(baro.delay_s) else 0.0
        return max(0, round(delay_s / inputs.typical_interval_s))

    @staticmethod
    def _record(run: Run, k: int, state: KalmanState | None = None) -> None:
        state = run.state if state is None else state
        x = state.x
        run.speed_kmh[k] = run.before_kmh[k] = x[0] * KMH_PER_MS
        run.extras["bias_counts"][k] = x[1]
        run.extras["speed_var_kmh2"][k] = state.speed_var * KMH_PER_MS**2


def predict(
    v: float,
    b: float,
    p00: float,
    p01: float,
    p11: float,
    a_counts: float,
    c_dt: float,
    accel_var: float,
    walk_var_dt: float,
) -> tuple[float, float, float, float, float]:
    """x <- F x + B a, P <- F P F^T + Q: v += (a - b) * c * dt (c * dt = `c_dt`, m/s per
    count); without a sample (a NaN) there is no input, only the noise is added.
    Q = diag((c dt accel_noise)^2, bias_walk^2 dt)."""
    if math.isfinite(a_counts):
        f = -c_dt
        v = v + f * b + c_dt * a_counts
        p00, p01 = p00 + 2.0 * f * p01 + f * f * p11, p01 + f * p11
    p00 += c_dt**2 * accel_var  # (m/s)^2 from the accel noise
    p11 += walk_var_dt  # counts^2 from the random walk
    return v, b, p00, p01, p11


def gate(
    innovation: float, threshold: float, gated_run: int, max_run: int, returning: bool
) -> str | None:
    """What the innovation gate makes of a GPS speed |y| = `innovation` (m/s) off the
    prediction: None (taken), "gated" (rejected: at most `max_run` in a row; 0: never
    gate) or "gate_override" (one rejection too many: restart from GPS). GPS `returning`
    after epochs without it is always taken."""
    if not (innovation > threshold and max_run > 0 and not returning):
        return None
    return "gated" if gated_run < max_run else "gate_override"


def restart(gps_ms: float, r: float) -> tuple[float, float, float]:
    """v := gps, var(v) := R, no speed/bias covariance (v, p00, p01): a gross disagreement
    says nothing of the bias, which keeps its estimate and variance."""
    return gps_ms, r, 0.0


def zero_speed_update(
    v: float,
    b: float,
    p00: float,
    p01: float,
    p11: float,
    a_counts: float,
    r_stop: float,
    r_bias: float,
) -> tuple[float, float, float, float, float]:
    """A standing car: its speed measured as 0 (variance `r_stop`), and its forward
    reading, where it has one, as its bias (variance `r_bias`)."""
    v, b, p00, p01, p11 = update_speed(v, b, p00, p01, p11, 0.0, r_stop)
    if math.isfinite(a_counts):
        v, b, p00, p01, p11 = update_bias(v, b, p00, p01, p11, a_counts, r_bias)
    return v, b, p00, p01, p11


def update_speed(
    v: float, b: float, p00: float, p01: float, p11: float, z: float, r: float
) -> tuple[float, float, float, float, float]:
    """One measurement of the speed, z = v + noise(r), in Joseph form (stays symmetric and
    positive): P' = (I - K h) P (I - K h)^T + r K K^T with h = [1, 0]."""
    s_var = p00 + r
    k0, k1 = p00 / s_var, p01 / s_var
    y = z - v
    m = 1.0 - k0
    return (
        v + k0 * y,
        b + k1 * y,
        m * m * p00 + r * k0 * k0,
        m * (p01 - k1 * p00) + r * k0 * k1,
        p11 - 2.0 * k1 * p01 + k1 * k1 * p00 + r * k1 * k1,
    )


def update_bias(
    v: float, b: float, p00: float, p01: float, p11: float, z: float, r: float
) -> tuple[float, float, float, float, float]:
    """One measurement of the bias, z = b + noise(r) (a standing car reads its bias), in
    Joseph form with h = [0, 1]."""
    s_var = p11 + r
    k0, k1 = p01 / s_var, p11 / s_var
    y = z - b
    m = 1.0 - k1
    return (
        v + k0 * y,
        b + k1 * y,
        p00 - 2.0 * k0 * p01 + k0 * k0 * p11 + r * k0 * k0,
        (p01 - k0 * p11) * m + r * k0 * k1,
        m * m * p11 + r * k1 * k1,
    )
