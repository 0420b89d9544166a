"""From a log and a configuration to the per-epoch inputs, calibrated as a device would be.

The raw samples are read once (`LogPass`); the calibrations are refitted on the
schedule of online.py, each from the log before its time (`calibrate`), and a replay
runs on the refit in force when its first outage began (`build_inputs`): the
methods' state at that outage's start, and all they use inside it, come from before
it. A sweep builds the inputs of each refit once and branches every window that
refit serves from one pass (sweep.py).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from gpsg_viz.calibration import products as products_of
from gpsg_viz.calibration.bias import NO_BIAS_SIGMA_COUNTS, BiasEstimate, bias_walk
from gpsg_viz.calibration.calibrate import (
    BiasCalibration,
    ForwardCalibration,
    GradeCalibration,
    LagCalibration,
    RotationCalibration,
    baro_per_epoch,
    forward_pass,
)
from gpsg_viz.calibration.grade.altitude import GradeEstimate
from gpsg_viz.calibration.grade.barometer import estimate_baro_delay, height_noise_m
from gpsg_viz.calibration.grade.gyro import GyroPitch, epoch_rates, fit_gyro_pitch, pitch_axis
from gpsg_viz.calibration.gyro_rates import RateIntegral
from gpsg_viz.calibration.hold_growth import HoldGrowth, hold_growth, reckoning_growth
from gpsg_viz.calibration.lag import IntegralGrid, LagEstimate
from gpsg_viz.calibration.online import EPS_S, Calibration, refit_index, refresh_times_s
from gpsg_viz.calibration.orientation import ForwardAxis, parse_forward
from gpsg_viz.calibration.products import AXIS, BAROMETER, GYRO, HOLD, RECKONING, STANDSTILL
from gpsg_viz.calibration.pull_away import follow_moved_mount, pull_away_counts, pull_aways
from gpsg_viz.calibration.samples import outage_mask, shift_gps
from gpsg_viz.calibration.standstill import (
    STANDING_MAX_KMH,
    Standstill,
    StandstillDetector,
    Threshold,
)
from gpsg_viz.config import ReplayConfig
from gpsg_viz.errors import ConfigError
from gpsg_viz.logs.model import Log
from gpsg_viz.method.base import SpeedMethod
from gpsg_viz.method.inputs import EpochInputs
from gpsg_viz.method.registry import make_method


@dataclass(frozen=True)
class Prepared:
    """The per-epoch inputs and the calibration they were built with."""

    inputs: EpochInputs
    bias: BiasEstimate
    gps_lag_s: float
    lag: LagEstimate | None
    forward_vector: np.ndarray  # unit vector in the sensor frame
    forward: ForwardAxis | None  # the estimate, for `--forward auto`
    grade: GradeEstimate | None  # road grade, when the log has altitude and it is wanted
    standstill: Standstill | None = None
    grade_mode: str = "off"  # the grade source used: "baro", "gyro", "gps" or "off"
    calibrated_at_s: float | None = None  # when the calibration was refitted (None: prior)
    grade_counts: np.ndarray | None = None  # per epoch, taken off the forward axis
    rotation: ForwardAxis | None = None  # the rotation fit's axis, for the methods that ask
    # what the calibrations the methods declare give them, by name (calibration/products.py)
    products: Mapping[str, Any] = field(default_factory=dict)

    def inputs_for(self, method: SpeedMethod) -> EpochInputs:
        """The inputs `method` steps over: the shared ones with its own products."""
        return method.own_inputs(self.inputs, self.products)


def check_config(log: Log, config: ReplayConfig) -> None:
    """Raise the ConfigError a replay of `log` with `config` would, before any work."""
    if config.start_s > log.duration_s:
        raise ConfigError(
            f"--start {config.start_s:g} s is past the end of the log ({log.duration_s:g} s)",
            log.path,
        )
    for outage in config.outages:
        if outage.start_s > log.duration_s:
            raise ConfigError(
                f"--outage starts at {outage.start_s:g} s, after the log ends "
                f"({log.duration_s:g} s)",
                log.path,
            )


YAW_INTEGRAL_HZ = 25.0  # the gyroscope's integral kept this finely (gyro_rates.py)
# an accelerometer read about once a fix: its vibration from the readings of this many
SPARSE_SPREAD_EPOCHS = 5


@dataclass(frozen=True)
class LogPass:
    """What one pass over the raw samples gives every refit and every replay of a log."""

    mean_counts: np.ndarray  # (n, 3) mean reading per epoch: any forward axis projects it
    grid: IntegralGrid | None  # the forward integral, for the lag (axis given, lag auto)
    spread_counts: np.ndarray  # per epoch, the samples' spread: the car's vibration
    sample_count: np.ndarray  # per epoch, the samples the spread is of
    refits_s: np.ndarray  # the refit times (online.py)
    baro_height_m: np.ndarray | None  # barometric height per epoch (None: grade not from it)
    gyro_rates: np.ndarray | None = None  # (n, 3) mean gyro rate per epoch, rad/s (None: unused)
    # the gyroscope's integral, for the yaw over any interval (the rotation fit's lateral)
    yaw: RateIntegral | None = None
    # the fixes each epoch's spread is over: 1, its own samples; more for an accelerometer
    # read about once a fix (SPARSE_SPREAD_EPOCHS: samples.SpreadSums.trailing)
    spread_epochs: int = 1
    # the lag each refit found on the grid, by refit index (`lag_at`)
    lags: dict[int, LagEstimate] = field(default_factory=dict, repr=False, compare=False)

    @classmethod
    def of(cls, log: Log, config: ReplayConfig) -> LogPass:
        given = parse_forward(config.forward_axis or log.forward_axis)
        grid, spread = forward_pass(log, given if config.gps_lag_s is None else None)
        time_s = log.fixes.time_s
        refits_s = refresh_times_s(float(time_s[0]), float(time_s[-1]))
        source = GradeCalibration(config.grade).source(log)
        height = baro_per_epoch(log) if source == "baro" else None
        rates = epoch_rates(log.gyro, time_s) if source == "gyro" and log.gyro else None
        yaw = None  # for the rotation fit, made only for a method on its own axis
        if log.gyro is not None and wants_own_axis(config):
            yaw = RateIntegral.of(log.gyro, YAW_INTEGRAL_HZ)
        spread_counts, sample_count, spread_epochs = spread.spread_counts(), spread.count, 1
        if np.median(spread.count) < 2:  # one sample a fix: the vibration over a few fixes
            spread_epochs = SPARSE_SPREAD_EPOCHS
            spread_counts, sample_count = spread.trailing(spread_epochs)
        return cls(
            spread.mean_counts(),
            grid,
            spread_counts,
            sample_count,
            refits_s,
            height,
            rates,
            yaw,
            spread_epochs,
        )

    def lag_at(self, log: Log, index: int) -> LagEstimate:
        """The lag refit `index` (1-based) finds on the grid from the log before it; where
        that history shows no clear lag, the latest earlier refit's that did (`kept_from_s`
        its time): the lag does not change, and the thesis class's cruise after its first
        pull-away blurred a lag found clearly at 17 s (2.17 s, confidence 0.89) to no peak
        on most refits from 18 s to 37 s, where 0 was used and a braking in an outage from
        37 s ended 24.5 km/h off."""
        found = self.lags.get(index)
        if found is None:
            end_s = float(self.refits_s[index - 1]) - EPS_S
            found = LagCalibration().fit(log, self.grid, end_s)
            if not found.reliable and index > 1:
                earlier = self.lag_at(log, index - 1)
                if earlier.reliable:
                    kept_s = earlier.kept_from_s
                    if not math.isfinite(kept_s):
                        kept_s = float(self.refits_s[index - 2])
                    found = replace(earlier, kept_from_s=kept_s)
            self.lags[index] = found
        return found

    def standstill(self, log: Log, calibration: Calibration) -> Standstill:
        """The standing epochs on the refit's threshold."""
        detector = StandstillDetector()
        threshold = calibration.standstill_threshold
        return detector.fit(self.spread_counts, self.sample_count, log.counts_per_g, threshold)


def start_epoch(log: Log, config: ReplayConfig) -> int:
    return int(np.searchsorted(log.fixes.time_s, config.start_s - 1e-9))


def _prior(log: Log, config: ReplayConfig) -> Calibration:
    """What is known before any data: the given values, else the log's axis, lag 0, bias 0."""
    start = start_epoch(log, config)
    vector = parse_forward(config.forward_axis or log.forward_axis)
    forward = None
    if vector is None:
        fallback = log.forward_axis if log.forward_axis != "auto" else "+x"
        vector = parse_forward(fallback)
        nan3 = np.full(3, np.nan)
        forward = ForwardAxis(vector, nan3, 0.0, False, "no history yet", fallback)
    lag = None
    if config.gps_lag_s is None:
        lag = LagEstimate(0.0, 0.0, False, "no history yet", np.zeros(1), np.zeros(1))
    if config.bias_counts is not None:
        bias = BiasEstimate(float(config.bias_counts), start, start - 1, how="given")
    else:
        warning = "no history before the first outage: bias 0 used"
        bias = BiasEstimate(0.0, start, start - 1, warning, NO_BIAS_SIGMA_COUNTS, "none")
    lag_s = 0.0 if config.gps_lag_s is None else float(config.gps_lag_s)
    return Calibration(-math.inf, vector, forward, lag_s, lag, bias)


def _reported_gps(log: Log) -> np.ndarray:
    return np.where(log.fixes.valid, log.fixes.speed_kmh, np.nan)


def _grade(
    log: Log, config: ReplayConfig, gps: np.ndarray, outage: np.ndarray, lag_s: float
) -> tuple[str, GradeEstimate | None]:
    grading = GradeCalibration(config.grade)
    mode = grading.source(log)
    return mode, grading.fit(log, gps, outage, lag_s) if mode == "gps" else None


def wants_own_axis(config: ReplayConfig) -> bool:
    """Whether a method of `config` steps along its own axis (the rotation fit is made)."""
    return any(AXIS in make_method(m).calibrations for m in config.all_methods)


def calibrate(log: Log, config: ReplayConfig, passed: LogPass, index: int) -> Calibration:
    """The `index`-th refit (0: the prior), from the log before its time alone."""
    if index == 0:
        return _prior(log, config)
    refit_s = float(passed.refits_s[index - 1])
    end_s = refit_s - EPS_S
    time_s = log.fixes.time_s
    unseen = time_s >= end_s  # every fix from the refit on is unknown to it
    start = start_epoch(log, config)
    vector, forward, lag = ForwardCalibration(config.forward_axis, config.gps_lag_s).fit(log, end_s)
    if passed.grid is not None:
        lag = passed.lag_at(log, index)
    lag_s = lag.lag_s if lag is not None else float(config.gps_lag_s or 0.0)
    end_epoch = int(np.searchsorted(time_s, end_s))  # the first fix unseen
    gps = np.full(time_s.size, np.nan)  # nothing from the refit on is read: not shifted
    gps[:end_epoch] = shift_gps(time_s, _reported_gps(log), lag_s, end_epoch)
    gps_history = np.where(unseen, np.nan, gps)
    grading = GradeCalibration(config.grade)
    _, grade = _grade(log, config, gps, unseen, lag_s)
    history_grade = 0.0
    if grade is not None:
        history_grade = grading.counts(grade, log.counts_per_g, end_epoch)
    biasing = BiasCalibration(
        config.bias_counts, config.stationary_max_kmh, config.stationary_steady_counts
    )

    def bias_along(axis: np.ndarray) -> BiasEstimate:
        accel = passed.mean_counts @ axis - history_grade
        return biasing.fit(accel, gps_history, time_s, start, log.counts_per_g)

    bias = bias_along(vector)
    rotation = rotation_bias = None
    if forward is not None and wants_own_axis(config):
        rotation = RotationCalibration().fit(log, end_s, lag_s, passed.yaw)
        if np.all(np.isfinite(rotation.vector)):
            rotation_bias = bias_along(rotation.vector)
    baro_delay, baro_noise_m = None, math.nan
    if passed.baro_height_m is not None:  # the barometer's delay, cabin and noise: history
        axis = rotation.vector if rotation_bias is not None else vector
        seen_m = np.where(unseen, np.nan, passed.baro_height_m)
        baro_delay = estimate_baro_delay(
            time_s, gps_history, passed.mean_counts @ axis, seen_m, log.counts_per_g
        )
        baro = log.barometer
        baro_noise_m = height_noise_m(baro.height_m[baro.time_s < end_s])
    standstill = StandstillDetector().threshold(
        passed.spread_counts, passed.sample_count, gps_history, log.counts_per_g
    )
    if passed.spread_epochs > 1 and not standstill.sure:  # a weaker cue: only where vouched
        standstill = Threshold(
            math.nan,
            f"off: one sample a fix, and the history does not vouch for the readings' spread "
            f"over {passed.spread_epochs} fixes ({standstill.reason})",
        )
    own_axis = rotation.vector if rotation_bias is not None else vector
    walk = bias_walk(
        passed.mean_counts @ own_axis - history_grade,
        gps_history,
        time_s,
        start,
        log.counts_per_g,
    )
    interval_s = float(np.median(np.diff(time_s))) if time_s.size > 1 else 1.0
    gyro = None
    if passed.gyro_rates is not None:
        gyro = _gyro_pitch(log, passed, own_axis, rotation, gps_history, end_epoch, start)
    return Calibration(
        refit_s,
        vector,
        forward,
        lag_s,
        lag,
        bias,
        rotation,
        rotation_bias,
        baro_delay,
        baro_noise_m,
        standstill,
        walk,
        hold_growth(time_s, gps_history, interval_s),
        gyro,
    )


def _gyro_pitch(
    log: Log,
    passed: LogPass,
    axis: np.ndarray,
    rotation: ForwardAxis | None,
    gps_history: np.ndarray,
    end_epoch: int,
    start: int,
) -> GyroPitch | None:
    """The gyroscope's pitch about the lateral axis of `axis` and the reading's mean (the
    rotation fit's, else the history's mean reading); None where they give no axis."""
    reading = rotation.gravity if rotation is not None else np.full(3, np.nan)
    if not np.all(np.isfinite(reading)):
        reading = np.nanmean(passed.mean_counts[: max(end_epoch, 1)], axis=0)
    lateral = pitch_axis(axis, reading)
    if lateral is None:
        return None
    return fit_gyro_pitch(
        passed.gyro_rates @ lateral,
        passed.mean_counts @ axis,
        gps_history,
        log.fixes.time_s,
        log.counts_per_g,
        log.gyro.source if log.gyro is not None else "",
        start,
    )


def _reckoning(
    log: Log, calibration: Calibration, axis: products_of.AxisFit, gps: np.ndarray, gyro
) -> HoldGrowth:
    """What integrating the filter's reading errs on the history (hold_growth.py)."""
    time_s = log.fixes.time_s
    seen = np.where(time_s < calibration.time_s - EPS_S, gps, np.nan)
    accel = axis.accel_counts
    if gyro is not None:  # the grade the gyroscope carries, taken off as the filter does
        dt = np.r_[0.0, np.diff(time_s)]
        accel = accel - np.cumsum(gyro.rate_counts_per_s * dt)
    interval_s = float(np.median(np.diff(time_s))) if time_s.size > 1 else 1.0
    return reckoning_growth(time_s, seen, accel, log.counts_per_g, interval_s)


def grade_in_force(mode: str, config: ReplayConfig, calibration: Calibration) -> str:
    """The grade source a refit uses, of the log's (`mode`, GradeCalibration.source): the
    gyroscope only once a history checked it (`trusted`) and, under `auto`, where that
    history says it takes out more of the bias's wander than it adds."""
    if mode != "gyro":
        return mode
    gyro = calibration.gyro
    if gyro is None or not gyro.trusted:
        return "off"  # no history to check it on yet, or one that refutes it
    if config.grade == "auto" and not gyro.takes_out_wander(calibration.bias_walk):
        return "off"  # the road the history saw is too flat for it to pay
    return mode


def build_inputs(
    log: Log, config: ReplayConfig, passed: LogPass, calibration: Calibration
) -> Prepared:
    """Every epoch on one calibration, with the configuration's outages withheld."""
    time_s = log.fixes.time_s
    outage = outage_mask(time_s, config.outages)
    gps = shift_gps(time_s, _reported_gps(log), calibration.gps_lag_s)
    accel = passed.mean_counts @ calibration.forward_vector
    grade_mode, grade = _grade(log, config, gps, outage, calibration.gps_lag_s)
    grade_mode = grade_in_force(grade_mode, config, calibration)
    gyro, walk = calibration.gyro, calibration.bias_walk
    grade_counts = None
    if grade is not None:
        end_epoch = int(np.searchsorted(time_s, calibration.time_s - EPS_S))
        grade_counts = GradeCalibration(config.grade).counts(grade, log.counts_per_g, end_epoch)
        accel = accel - grade_counts
    bias = calibration.bias
    standstill = passed.standstill(log, calibration)
    inputs = EpochInputs(
        time_s,
        accel,
        gps,
        outage,
        start_epoch(log, config),
        bias.counts,
        log.counts_per_g,
        bias_sigma_counts=bias.sigma_counts,
    )
    ungraded = grade_mode in ("off", "gyro")
    if grade_mode == "gyro":
        walk = gyro.walk_counts_per_sqrt_s  # what the gyroscope leaves of the wander
    products: dict[str, Any] = {
        STANDSTILL: products_of.Standstill(standstill.mask, standstill.sure),
        AXIS: replace(
            _own_axis(
                passed,
                calibration,
                inputs,
                grade_counts,
                _stops_for_pull_aways(standstill.mask, gps, time_s < calibration.time_s - EPS_S),
                log.counts_per_g,
            ),
            # the grade's wander is what a grade source takes out: learnt where there is none
            # (the gyroscope carries the grade's change: what is left of the wander)
            walk_counts_per_sqrt_s=walk if ungraded else math.nan,
            graded=not ungraded,
        ),
    }
    if calibration.hold is not None:
        products[HOLD] = calibration.hold
        if grade_mode != "baro":  # (the barometer's grade is the filter's own, as it goes)
            carried = gyro if grade_mode == "gyro" else None  # the grade the filter carries
            products[RECKONING] = _reckoning(log, calibration, products[AXIS], gps, carried)
    if grade_mode == "gyro":
        products[GYRO] = gyro
    if grade_mode == "baro" and passed.baro_height_m is not None:
        delay = calibration.baro_delay
        products[BAROMETER] = products_of.Barometer(
            passed.baro_height_m,
            math.nan if delay is None else delay.delay_s,
            math.nan if delay is None else delay.kappa,
            calibration.baro_noise_m if delay is not None else math.nan,
        )
    at = calibration.time_s
    return Prepared(
        inputs,
        bias,
        calibration.gps_lag_s,
        calibration.lag,
        calibration.forward_vector,
        calibration.forward,
        grade,
        standstill,
        grade_mode,
        at if math.isfinite(at) else None,
        grade_counts,
        calibration.rotation,
        products,
    )


def _stops_for_pull_aways(
    vibration: np.ndarray, gps_kmh: np.ndarray, seen: np.ndarray
) -> np.ndarray:
    """The stops a pull-away starts from: the vibration's, and where the history's GPS
    speed says the car stood (both ends of the interval; an accelerometer read once a
    second has no vibration to tell)."""
    with np.errstate(invalid="ignore"):
        still = seen & (gps_kmh <= STANDING_MAX_KMH)
    return np.asarray(vibration, dtype=bool) | (still & np.r_[False, still[:-1]])


def _own_axis(
    passed: LogPass,
    calibration: Calibration,
    inputs: EpochInputs,
    grade_counts: np.ndarray | None,
    standing: np.ndarray,
    counts_per_g: float,
) -> products_of.AxisFit:
    """The axis a method that asks for its own steps along: the rotation fit's, where it
    was made and found (after a pull-away turned more than 10 degrees from it, that
    pull-away's: the phone moved, or the fit is that far off), else, untrusted, sigma inf,
    the axis each pull-away from a stop shows (pull_away.py); or the shared one where none
    was asked for or the axis is given."""
    rotation = calibration.rotation
    if rotation is None:
        return products_of.AxisFit(
            inputs.accel_counts,
            inputs.bias_counts,
            inputs.bias_sigma_counts,
            calibration.forward_correlation,
        )
    pulls = pull_aways(passed.mean_counts, standing, inputs.time_s, counts_per_g)
    fitted = calibration.rotation_bias
    if fitted is None:  # no rotation to be had: from a stop, the axis it pulls away along
        pulled = pull_away_counts(pulls, standing, counts_per_g)
        return products_of.AxisFit(
            pulled,
            0.0,  # the readings less the stop's: its bias is in the stop's mean
            inputs.bias_sigma_counts,
            float(rotation.correlation),
            math.inf,
        )
    rotated = passed.mean_counts @ rotation.vector
    if grade_counts is not None:
        rotated = rotated - grade_counts
    time_s = inputs.time_s
    rotated, moves = follow_moved_mount(rotated, rotation.vector, pulls, time_s, counts_per_g)
    return products_of.AxisFit(
        rotated,
        fitted.counts,
        fitted.sigma_counts,
        float(rotation.correlation),
        float(rotation.angle_sigma_deg),
        lateral_counts=_lateral_counts(passed.mean_counts, rotation.vector, rotation.gravity),
        moves=moves,
    )


def _lateral_counts(
    mean_counts: np.ndarray, forward: np.ndarray, gravity: np.ndarray
) -> np.ndarray | None:
    """Each epoch's mean reading along the horizontal axis square to `forward` (the sign
    does not matter: only its square and its sum through an outage do); None where the
    axes give none."""
    lateral = np.cross(np.asarray(gravity, dtype=np.float64), np.asarray(forward, dtype=np.float64))
    norm = float(np.linalg.norm(lateral))
    if not (math.isfinite(norm) and norm > 1e-6):
        return None
    return mean_counts @ (lateral / norm)


def prepare_inputs(log: Log, config: ReplayConfig, passed: LogPass | None = None) -> Prepared:
    """The inputs of a replay (METHOD.md section 9): on the refit in force when the first
    outage began (without one: the last), over the whole log."""
    check_config(log, config)
    passed = passed or LogPass.of(log, config)
    first_s = min((outage.start_s for outage in config.outages), default=math.inf)
    index = refit_index(passed.refits_s, first_s)
    return build_inputs(log, config, passed, calibrate(log, config, passed, index))
