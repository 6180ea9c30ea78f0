r"""The estimator over a whole recording at once: the streaming pipeline, vectorised.

`estimate_batch` computes what `tirefriction_ros.core.pipeline.FrictionPipeline`
computes sample by sample, the same events and the same slip-curve points,
but across all samples with numpy:

* the `WheelSpeedValidator` checks become masks (with a scalar pass over
  the stamps only where they do not plainly rise);
* the observer's glitch and stuck-sensor rules become masks, and its resets
  (gaps, a stuck sensor) cut the accepted samples into filter segments;
* with ``observer.tone_ring_correction``, the per-tooth errors are learnt
  sample by sample, a recursion with no closed form: the streaming
  `tirefriction_ros.core.tonering.ToneRingCorrector` runs over each
  segment's wheel speeds first (`correct_speeds`), with the same pushes;
* the Savitzky-Golay differentiator takes the ring buffer's product of the
  taps with each window, for every window of every segment in one stacked
  matrix product;
* forces (Eq. 10-11), slip (Eq. 4) and mu (Eq. 2) are array expressions;
  the load model of Eq. (9) is a time-varying recursion, stepped in a
  tight loop of plain floats; when the ground speed comes from the state
  estimator, one loop steps the streaming `GroundSpeedFilter` itself beside
  it (the filter pitch-compensates the IMU with the load model's state);
* braking events are cut by the hysteresis rules of
  `tirefriction_ros.core.events` from per-sample masks, visiting only the
  samples where the detector's state changes (`segment_events`);
* the growing-window least squares of Eq. (7) is recorded at every new
  record of the friction demand (a mask), by the streaming recursion (see
  `event_fits` for why not the closed form);
* each event is decided by `tirefriction_ros.core.estimator.close_event`,
  which the streaming estimator calls too, through the classifier's and
  the road belief's own interfaces; then `tirefriction_ros.core.tracks.pool_events`
  pools each with its track partner's evidence, by the rule the streaming
  estimators follow as the events end.

The points equal the streaming observer's to the last bit, and a test
checks events and points against the streaming path to 1e-9 on the
committed bags, simulated scenarios of every kind and hostile inputs.

Where an input is not handled here, `estimate_batch` returns None and the
caller runs the streaming pipeline, so it never gives a different answer:

* accepted stamps that go back (a stream that restarted inside one
  recording, as a looping replay or a reset clock makes): the observer
  then follows rules for time running backwards that are not vectorised;
* a differentiator window whose end stamps do not differ in floating point;
* ``vehicle.driven_axle`` set: traction events, and the driven wheels' forces
  while they push the car, are left to the streaming path.

Like `tirefriction_ros.core.pipeline.wheel_samples`, it checks the rows of
a recording as wheel speeds, whatever ``ingestion.source``.

References
----------
.. [1] S. Mueller, M. Uchanski, K. Hedrick, ASME JDSMC 125 (2003) 607.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from tirefriction_ros.core.acceleration import derivative_taps, matched_taps
from tirefriction_ros.core.belief import RoadBelief
from tirefriction_ros.core.classifier import make_classifier
from tirefriction_ros.core.estimator import EventEstimate, close_event
from tirefriction_ros.core.events import EndReason, SlipSample
from tirefriction_ros.core.forces import (
    SuspensionModel,
    brake_shares,
    brake_torque_force,
    free_wheel_force,
    friction_coefficient,
    resistance_force,
)
from tirefriction_ros.core.observer import (
    AID_MAX_AGE_S,
    GLITCH_RUN,
    IMU_MAX_AGE_S,
    MAX_IMU_ACCEL_MPS2,
    STUCK_SENSOR_S,
    SlipCurvePoint,
    imu_to_acceleration,
)
from tirefriction_ros.core.params import GRAVITY_MPS2
from tirefriction_ros.core.regression import KCutCurve, RecursiveSlipSlope, SlopeFit
from tirefriction_ros.core.slip import reference_speed, slip
from tirefriction_ros.core.state import GroundSpeedFilter
from tirefriction_ros.core.tonering import RingMemory, correct_speeds
from tirefriction_ros.core.tracks import pool_events
from tirefriction_ros.interfaces import NS_PER_S

if TYPE_CHECKING:
    from numpy.typing import NDArray

    from tirefriction_ros.core.params import EstimatorConfig, EventParams, VehicleParams
    from tirefriction_ros.core.recording import VehicleRecording
    from tirefriction_ros.core.state import SpeedEstimate


#: Marks "no reference stamp" in an int64 array of stamps.
NO_STAMP = int(np.iinfo(np.int64).min)


def latest_before(
    stamps_ns: NDArray[np.int64], values: NDArray[np.float64], at_ns: NDArray[np.int64],
    max_age_s: float = AID_MAX_AGE_S,
) -> NDArray[np.float64]:
    """For each stamp in ``at_ns``, the last value stamped at or before it; NaN if none.

    A value older than ``max_age_s`` (default `AID_MAX_AGE_S`) counts as none,
    so an aid that stops mid-drive is not held.
    """
    if stamps_ns.size == 0:
        return np.full(at_ns.shape, math.nan)
    index = np.searchsorted(stamps_ns, at_ns, side='right') - 1
    clipped = np.clip(index, 0, None)
    out = values[clipped].astype(np.float64)
    out[index < 0] = math.nan
    out[at_ns - stamps_ns[clipped] > max_age_s * NS_PER_S] = math.nan
    return out


def plausible_imus(accel_mps2: NDArray[np.float64]) -> NDArray[np.bool_]:
    """`tirefriction_ros.core.observer.plausible_imu` of each IMU acceleration."""
    return np.isfinite(accel_mps2) & (np.abs(accel_mps2) <= MAX_IMU_ACCEL_MPS2)


def imu_before(
    stamps_ns: NDArray[np.int64], accel_mps2: NDArray[np.float64], at_ns: NDArray[np.int64],
) -> NDArray[np.float64]:
    """For each stamp in ``at_ns``, the last plausible IMU acceleration; NaN if none.

    An implausible sample (`plausible_imus`) counts as absent, and a sample
    older than `IMU_MAX_AGE_S` as none.
    """
    keep = plausible_imus(accel_mps2)
    return latest_before(stamps_ns[keep], accel_mps2[keep], at_ns, IMU_MAX_AGE_S)


# -- validation ------------------------------------------------------------------------------

def accepted_rows(recording: VehicleRecording, config: EstimatorConfig) -> NDArray[np.intp]:
    """Rows of a recording that the `WheelSpeedValidator` accepts, in velocity mode.

    A dropped row never changes the validator's state, so a row is accepted
    when its configured speeds are finite, in [0, ``ingestion.max_speed_radps``],
    and its stamp follows the last accepted stamp by at least half a nominal
    period (or goes back by more than ``ingestion.max_gap_s``: a restart).
    """
    names = list(recording.wheel_names)
    if any(names.count(n) > 1 for n in config.wheels.names):
        return np.zeros(0, dtype=np.intp)  # every row is malformed
    values = recording.omega_radps[:, [names.index(n) for n in config.wheels.names]]
    ing = config.ingestion
    with np.errstate(invalid='ignore'):
        ok = (np.isfinite(values).all(axis=1) & ~(values < 0.0).any(axis=1)
              & ~(values > ing.max_speed_radps).any(axis=1))
    candidates = np.flatnonzero(ok)
    stamps = recording.wheel_stamps_ns[candidates]
    min_spacing_ns = 0.5 * NS_PER_S / ing.nominal_rate_hz
    if stamps.size < 2 or bool(np.all(np.diff(stamps) >= min_spacing_ns)):
        return candidates
    # the stamps do not plainly rise: the validator's stamp rules, one row at a time
    max_gap_ns = ing.max_gap_s * NS_PER_S
    keep = []
    last: int | None = None
    for row, stamp in zip(candidates.tolist(), stamps.tolist(), strict=True):
        dt_ns = math.inf if last is None else stamp - last
        if dt_ns < -max_gap_ns:
            dt_ns = math.inf  # a restart: checked as the first message of a new stream
        if dt_ns <= 0 or dt_ns < min_spacing_ns:
            continue
        keep.append(row)
        last = stamp
    return np.asarray(keep, dtype=np.intp)


# -- observer --------------------------------------------------------------------------------

def glitch_mask(
    omega: NDArray[np.float64], stamps_ns: NDArray[np.int64], gap_before: NDArray[np.bool_],
    max_accel_radps2: float,
) -> NDArray[np.bool_]:
    """Samples the observer skips as glitches (see `SlipCurveObserver._glitch`).

    A sample is compared with the last sample that was not skipped; while
    that is its predecessor, a mask decides, and only after a glitch does a
    short scalar run follow the rule until a sample is taken again.
    """
    n = stamps_ns.size
    glitch = np.zeros(n, dtype=bool)
    if n < 2:
        return glitch
    dt_ns = np.diff(stamps_ns)
    # the limit exactly as the observer computes it: a * dt / NS_PER_S
    limit = np.empty(n)
    limit[0] = math.inf
    limit[1:] = max_accel_radps2 * dt_ns.astype(np.float64) / NS_PER_S
    jump = np.zeros(n, dtype=bool)
    jump[1:] = np.any(np.abs(omega[1:] - omega[:-1]) > limit[1:, None], axis=1)
    jump &= ~gap_before
    candidates = np.flatnonzero(jump)
    k = 0
    while k < candidates.size:
        i = int(candidates[k])
        last, jumps, j = i - 1, 0, i
        while j < n:
            if gap_before[j]:
                break  # nothing to compare with: taken
            if jumps < GLITCH_RUN - 1 and bool(
                    np.any(np.abs(omega[j] - omega[last]) > limit[j])):
                glitch[j] = True
                jumps += 1
                j += 1
                continue
            break  # taken: the next sample compares with this one again
        k = int(np.searchsorted(candidates, j + 1))
    return glitch


def stuck_mask(omega: NDArray[np.float64], stamps_ns: NDArray[np.int64]) -> NDArray[np.bool_]:
    """Samples at which a wheel speed above 0 has repeated for `STUCK_SENSOR_S`.

    ``omega`` holds the samples the observer did not skip, in order; the
    held speeds carry across gaps, as in `SlipCurveObserver._stuck`.
    """
    n = stamps_ns.size
    if n == 0:
        return np.zeros(0, dtype=bool)
    moved = np.ones(omega.shape, dtype=bool)
    moved[1:] = (omega[1:] != omega[:-1]) | (omega[1:] <= 0.0)
    index = np.where(moved, np.arange(n)[:, None], 0)
    since = np.maximum.accumulate(index, axis=0)
    held_ns = stamps_ns[:, None] - stamps_ns[since]
    return np.asarray(np.any(held_ns >= STUCK_SENSOR_S * NS_PER_S, axis=1))


@dataclass
class _Observed:
    """Observer outputs at the complete windows, one row per window."""

    rows: NDArray[np.intp]          # accepted-sample index of each window's middle
    stamps_ns: NDArray[np.int64]
    rates: NDArray[np.float64]      # (m, 4) wheel accelerations, rad/s^2
    omega: NDArray[np.float64]      # (m, 4) wheel speeds (tone-ring corrected), rad/s
    speed: NDArray[np.float64]
    accel: NDArray[np.float64]
    speed_std: NDArray[np.float64]
    state: NDArray[np.float64]      # (m, 4) load-model state after each window
    slip: NDArray[np.float64] | None = None  # (m, 4) matched slips (observer.matched_slip)


def observe(
    config: EstimatorConfig,
    stamps_ns: NDArray[np.int64],
    omega: NDArray[np.float64],
    accel_mps2: NDArray[np.float64],
    ref_speed_mps: NDArray[np.float64],
    ref_stamp_ns: NDArray[np.int64] | None,
    ring_memory: RingMemory | None = None,
) -> _Observed | None:
    """Run the `SlipCurveObserver` stages up to the loads over accepted samples.

    ``stamps_ns`` must rise strictly. None where a window's spacing is not
    positive in floating point (the caller then streams). ``ref_stamp_ns`` holds the stamp of
    each sample's reference speed (`NO_STAMP` for none), or is None when the
    recording has no reference stamps. ``ring_memory`` is the tone-ring corrector's
    (`tirefriction_ros.core.tonering.correct_speeds`), updated in place.
    """
    obs = config.observer
    p = config.vehicle
    n = stamps_ns.size
    w = obs.derivative_window
    half = (w - 1) // 2
    gap_before = np.ones(n, dtype=bool)
    gap_before[1:] = np.diff(stamps_ns) > obs.max_gap_s * NS_PER_S
    glitch = glitch_mask(omega, stamps_ns, gap_before, obs.max_wheel_accel_radps2)
    taken = np.flatnonzero(~glitch)
    stuck = np.zeros(n, dtype=bool)
    stuck[taken] = stuck_mask(omega[taken], stamps_ns[taken])
    # resets: a gap before a sample, or a stuck sample (which is not appended)
    resets = np.cumsum(gap_before | stuck, dtype=np.intp)
    appended = np.flatnonzero(~glitch & ~stuck)
    segment = resets[appended]
    m_all = appended.size
    # a window of w appended samples in one segment completes the point of its middle
    if m_all >= w:
        first = np.arange(m_all - w + 1)
        complete = segment[first] == segment[first + w - 1]
        middle = first[complete] + half
    else:
        first = np.zeros(0, dtype=np.intp)
        middle = np.zeros(0, dtype=np.intp)
    # the differentiator: xdot_n = sum_j c_j x_{n+j} / dt, dt from the window's end stamps
    taps = _taps(w, obs.derivative_polyorder)
    x = omega[appended]
    stamps_s = np.array([t / NS_PER_S for t in stamps_ns[appended].tolist()])
    if obs.tone_ring_correction:
        # the sequential pre-pass: the streaming corrector, reset where the observer resets
        x = correct_speeds(stamps_s, x, segment, obs.tone_ring_teeth,
                           obs.min_speed_mps / p.wheel_radius_m, ring_memory)
    lo = middle - half
    hi = middle + half
    dt_s = (stamps_s[hi] - stamps_s[lo]) / (w - 1)
    if not bool(np.all(dt_s > 0)):
        return None  # the ring buffer gives no rate there: left to the streaming path
    if middle.size:
        # each window as its own (w, 4) block: the ring buffer's very product, per block
        windows = np.ascontiguousarray(sliding_window_view(x, w, axis=0)[lo].transpose(0, 2, 1))
        rates = np.matmul(taps, windows) / dt_s[:, None]
    else:
        rates = np.zeros((0, omega.shape[1]))
    rows = appended[middle]
    point_stamps = stamps_ns[rows]
    r = p.wheel_radius_m
    reference = list(config.wheels.reference_index)
    m = middle.size
    speed = np.zeros(m)
    accel = np.zeros(m)
    speed_std = np.zeros(m)
    imu = accel_mps2[rows]
    use_imu = obs.use_imu
    plausible = plausible_imus(imu) if use_imu else np.zeros(m, dtype=bool)
    # load-model steps: dt from the last complete window of the same segment; 0 after a reset
    point_segment = segment[middle]
    step_dt = np.zeros(m)
    if m > 1:
        same = point_segment[1:] == point_segment[:-1]
        step_dt[1:] = np.where(same, np.diff(point_stamps) / NS_PER_S, 0.0)
    states = np.zeros((m, 4))
    if config.uses_state_estimator:
        speed, accel, speed_std, every_speed = _run_with_filter(
            config, stamps_ns[appended], x, accel_mps2[appended], ref_speed_mps[appended],
            None if ref_stamp_ns is None else ref_stamp_ns[appended], segment, middle,
            step_dt, plausible, imu, states,
        )
    else:
        # the matched slip needs every sample's speed, the rest only the middles'
        every_speed = (np.asarray(reference_speed(x, r, reference), dtype=np.float64)
                       if obs.matched_slip else None)
        speed = (every_speed[middle] if every_speed is not None
                 else np.asarray(reference_speed(x[middle], r, reference), dtype=np.float64))
        accel = r * np.mean(rates[:, reference], axis=1) if m else np.zeros(0)
        _run_loads(p, speed, accel, step_dt, plausible, imu, states)
    matched = None
    if every_speed is not None:
        # every sample's slip, weighted over each window as the derivative weighs the rate
        slips = slip(np.maximum(x, 0.0) * r, np.maximum(every_speed, 0.0)[:, None])
        matched = np.zeros((m, omega.shape[1]))
        if m:
            blocks = np.ascontiguousarray(
                sliding_window_view(slips, w, axis=0)[lo].transpose(0, 2, 1))
            matched = np.matmul(_matched_taps(w, obs.derivative_polyorder), blocks)
    return _Observed(rows, point_stamps, rates, x[middle], speed, accel, speed_std, states,
                     matched)


@functools.lru_cache(maxsize=8)
def _load_model(vehicle: VehicleParams) -> SuspensionModel:
    """One load model per vehicle, for its discretisations, static loads and outputs."""
    return SuspensionModel(vehicle)


@functools.lru_cache(maxsize=8)
def _taps(window: int, polyorder: int) -> NDArray[np.float64]:
    """The differentiator's taps, as `StreamingDifferentiator` makes them."""
    return derivative_taps(window, polyorder)


@functools.lru_cache(maxsize=8)
def _matched_taps(window: int, polyorder: int) -> NDArray[np.float64]:
    """The matched slip's weights, as the observer's `StreamingSmoother` holds them."""
    return matched_taps(window, polyorder)


def _scalar_product_is_exact(ad: NDArray[np.float64]) -> bool:
    """Whether summing ``Ad x`` row by row, left to right, gives numpy's ``ad @ x`` bit for bit.

    numpy evaluates the product of the load model's (strided) matrix in one
    order on one machine and may choose another elsewhere; a few seeded
    vectors tell which, and the loop falls back to numpy's own product.
    """
    rows = ad.tolist()
    for x in np.random.default_rng(0).normal(0.0, 1.0, (8, 4)):
        scalar = [r[0] * x[0] + r[1] * x[1] + r[2] * x[2] + r[3] * x[3] for r in rows]
        if scalar != (ad @ x).tolist():
            return False
    return True


@functools.lru_cache(maxsize=64)
def _scalar_step(
    vehicle: VehicleParams, dt_s: float
) -> tuple[list[list[float]], list[float]] | None:
    """``(Ad, Bd)`` of one step as lists, or None where plain floats would not be exact."""
    ad, bd = _load_model(vehicle)._discrete(dt_s)  # the model's own discretisation
    return (ad.tolist(), bd.tolist()) if _scalar_product_is_exact(ad) else None


class _Loads:
    """The load model of Eq. (9) stepped window by window, exactly as the observer steps it.

    The step is the `SuspensionModel`'s ``x' = Ad x + Bd F`` with its own
    cached discretisation, in plain floats where that reproduces numpy's
    product exactly (`_scalar_product_is_exact`), else with numpy.
    """

    def __init__(self, vehicle: VehicleParams) -> None:
        self.model = _load_model(vehicle)
        p = vehicle
        self.mass = p.mass_kg
        self.drag = p.drag_coefficient_kgpm
        self.roll = p.rolling_resistance * (p.mass_kg * GRAVITY_MPS2)
        self.vehicle = vehicle
        self.x = [0.0, 0.0, 0.0, 0.0]
        self.pitch = 0.0

    def step(self, accel_mps2: float, speed_mps: float, dt_s: float) -> None:
        """Advance by ``dt_s`` under the summed tyre force of Eq. (10)."""
        if not dt_s > 0:
            return
        # F = m a + c_d v^2 + f_r m g, as `total_traction_force`
        force = self.mass * accel_mps2 + (self.drag * speed_mps**2 + self.roll)
        found = _scalar_step(self.vehicle, dt_s)
        x = self.x
        if found is None:
            ad, bd = self.model._discrete(dt_s)
            self.x = (ad @ np.array(x) + bd * force).tolist()
        else:
            (r0, r1, r2, r3), (b0, b1, b2, b3) = found
            # x' = Ad x + Bd F
            x0, x1, x2, x3 = x
            self.x = [r0[0] * x0 + r0[1] * x1 + r0[2] * x2 + r0[3] * x3 + b0 * force,
                      r1[0] * x0 + r1[1] * x1 + r1[2] * x2 + r1[3] * x3 + b1 * force,
                      r2[0] * x0 + r2[1] * x1 + r2[2] * x2 + r2[3] * x3 + b2 * force,
                      r3[0] * x0 + r3[1] * x1 + r3[2] * x2 + r3[3] * x3 + b3 * force]
        self.pitch = self.x[2]


def _run_loads(
    vehicle: VehicleParams, speed: NDArray[np.float64], accel: NDArray[np.float64],
    step_dt: NDArray[np.float64], plausible: NDArray[np.bool_], imu: NDArray[np.float64],
    states: NDArray[np.float64],
) -> None:
    """The load model over the windows, with the IMU's acceleration where it is used.

    The IMU acceleration is pitch-compensated with the state of the step
    before, so ``accel`` is overwritten in the loop; ``states`` receives the
    model state after each window.
    """
    accels = accel.tolist()
    dts = step_dt.tolist()
    steps = {dt: _scalar_step(vehicle, dt) for dt in set(dts) if dt > 0}
    if plausible.any() or None in steps.values():
        # the IMU's acceleration needs the pitch of the step before, or numpy steps: in turn
        loads = _Loads(vehicle)
        use = plausible.tolist()
        imus = imu.tolist()
        out = []
        for k, (v, dt) in enumerate(zip(speed.tolist(), dts, strict=True)):
            if use[k]:
                accels[k] = imu_to_acceleration(imus[k], loads.pitch)
            loads.step(accels[k], v, dt)
            out.append(loads.x)
        if out:
            states[:] = out
        accel[:] = accels
        return
    # the common case, inlined: F = m a + c_d v^2 + f_r m g;  x' = Ad x + Bd F
    mass = vehicle.mass_kg
    drag = vehicle.drag_coefficient_kgpm
    roll = vehicle.rolling_resistance * (vehicle.mass_kg * GRAVITY_MPS2)
    x0 = x1 = x2 = x3 = 0.0
    rows = []
    for a, v, dt in zip(accels, speed.tolist(), dts, strict=True):
        if dt > 0:
            (r0, r1, r2, r3), (b0, b1, b2, b3) = steps[dt]  # type: ignore[misc]
            force = mass * a + (drag * v**2 + roll)
            x0, x1, x2, x3 = (r0[0] * x0 + r0[1] * x1 + r0[2] * x2 + r0[3] * x3 + b0 * force,
                              r1[0] * x0 + r1[1] * x1 + r1[2] * x2 + r1[3] * x3 + b1 * force,
                              r2[0] * x0 + r2[1] * x1 + r2[2] * x2 + r2[3] * x3 + b2 * force,
                              r3[0] * x0 + r3[1] * x1 + r3[2] * x2 + r3[3] * x3 + b3 * force)
        rows.append((x0, x1, x2, x3))
    if rows:
        states[:] = rows


def _run_with_filter(
    config: EstimatorConfig, stamps_ns: NDArray[np.int64], omega: NDArray[np.float64],
    accel_mps2: NDArray[np.float64], ref_speed_mps: NDArray[np.float64],
    ref_stamp_ns: NDArray[np.int64] | None, segment: NDArray[np.intp],
    middle: NDArray[np.intp], step_dt: NDArray[np.float64], plausible: NDArray[np.bool_],
    imu_at_points: NDArray[np.float64], states: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64],
           NDArray[np.float64] | None]:
    """The ground-speed filter over every appended sample, interleaved with the loads.

    Returns the speed, acceleration and speed deviation at each window's
    middle, and with ``observer.matched_slip`` the speed at every appended
    sample (else None).

    The filter pitch-compensates the IMU with the load model's state, which
    the windows completed so far have advanced, so one loop does both. It
    steps the streaming `GroundSpeedFilter` itself: its 3x3 products are
    BLAS calls with fused multiply-adds, whose rounding no plain-float
    rewrite reproduces, and the first k_cut records of an event amplify a
    rounding difference in mu some 1e7 times.
    """
    obs = config.observer
    r = config.vehicle.wheel_radius_m
    kf = GroundSpeedFilter(obs.reference_noise_mps, obs.reference_latency_s,
                           obs.imu_noise_mps2, obs.reference_timeout_s)
    loads = _Loads(config.vehicle)
    reference = list(config.wheels.reference_index)
    free = bool(reference)
    wheels = r * np.maximum(omega[:, reference] if free else omega, 0.0)
    stamps = stamps_ns.tolist()
    accels = accel_mps2.tolist()
    refs = ref_speed_mps.tolist()
    ref_stamps = None if ref_stamp_ns is None else ref_stamp_ns.tolist()
    segs = segment.tolist()
    n = len(stamps)
    half = (obs.derivative_window - 1) // 2
    # the window completed by appended sample i is the point of sample i - half
    point_of = np.full(n, -1, dtype=np.intp)
    point_of[middle + half] = np.arange(middle.size)
    completes = point_of.tolist()
    estimates: list[SpeedEstimate] = [kf.estimate()] * n
    m = middle.size
    speed, accel, speed_std = np.zeros(m), np.zeros(m), np.zeros(m)
    mids = middle.tolist()
    dts = step_dt.tolist()
    use = plausible.tolist()
    imus = imu_at_points.tolist()
    last_ref: tuple[int | None, float] | None = None
    last_seg = -1
    step = kf.step
    for i in range(n):
        if segs[i] != last_seg:
            kf.reset()
            last_ref = None
            last_seg = segs[i]
        t = stamps[i]
        ref: float | None = None
        age_s = 0.0
        ref_v = refs[i]
        if math.isfinite(ref_v):
            rs = None if ref_stamps is None or ref_stamps[i] == NO_STAMP else ref_stamps[i]
            key = (rs, ref_v)
            new = (last_ref is None or (
                key[0] != last_ref[0] if key[0] is not None else key != last_ref))
            if new:
                ref = ref_v
                if rs is not None:
                    age_s = max(t - rs, 0) / NS_PER_S
            last_ref = key
        a_imu = accels[i]
        imu = imu_to_acceleration(a_imu, loads.pitch) if math.isfinite(a_imu) else None
        estimates[i] = step(t, ref_mps=ref, ref_age_s=age_s, imu_mps2=imu,
                            wheel_speeds_mps=wheels[i], free_rolling=free)
        k = completes[i]
        if k < 0:
            continue
        e = estimates[mids[k]]
        a = e.accel_mps2
        if use[k]:
            a = imu_to_acceleration(imus[k], loads.pitch)
        speed[k], accel[k], speed_std[k] = e.speed_mps, a, e.speed_std_mps
        loads.step(a, e.speed_mps, dts[k])
        states[k] = loads.x
    every = (np.array([e.speed_mps for e in estimates]) if config.observer.matched_slip
             else None)
    return speed, accel, speed_std, every


# -- events ----------------------------------------------------------------------------------

@dataclass(frozen=True)
class Segment:
    """One event cut from a wheel's sample stream, as indices into it.

    Attributes
    ----------
    first : int
        First sample of the event (the oldest pre-roll sample).
    start : int
        The sample that started it.
    end : int
        One past its last sample: the sample that ended it, or the stream length.
    reason : EndReason
        Why it ended.
    """

    first: int
    start: int
    end: int
    reason: EndReason


class EventMasks(NamedTuple):
    """Per-sample conditions of an event detector, as sorted sample indices.

    Attributes
    ----------
    starts : ndarray of intp
        Samples that start an event when the detector is armed.
    ends : ndarray of intp
        Samples that end a running event.
    reasons : list of EndReason
        The reason of each sample of ``ends``.
    arms : ndarray of intp
        Samples that re-arm the detector after an end that disarmed it.
    gaps : ndarray of intp
        Samples after a gap; out of an event one clears the pre-roll.
    """

    starts: NDArray[np.intp]
    ends: NDArray[np.intp]
    reasons: list[EndReason]
    arms: NDArray[np.intp]
    gaps: NDArray[np.intp]


def braking_masks(
    stamps_ns: NDArray[np.int64], mu: NDArray[np.float64], s: NDArray[np.float64],
    params: EventParams, direction: int = -1,
) -> EventMasks:
    """The conditions of `BrakingEventDetector`, for every sample at once.

    A start is ``direction * mu`` above ``mu_start`` (abs(mu) for direction
    0) with abs(s) at most ``slip_lock``; an end is a gap, a lock (abs(s)
    above ``slip_lock``), the force turning round (``direction * mu`` below
    ``-mu_start``) or a release (abs(mu) below ``mu_end`` for
    ``release_hold_s``), in that precedence; a quiet sample (abs(mu) below
    ``mu_end``) re-arms after a lock or a gap. The default direction -1 is
    a braking's.
    """
    n = stamps_ns.size
    demand = np.abs(mu)
    pushed = direction * mu if direction else demand
    lock = np.abs(s) > params.slip_lock
    gap = np.zeros(n, dtype=bool)
    gap[1:] = np.diff(stamps_ns) > params.max_gap_s * NS_PER_S
    quiet = demand < params.mu_end
    # the start of each run of quiet samples: the detector's quiet_since
    run_start = np.maximum.accumulate(
        np.where(quiet & ~np.concatenate(([False], quiet[:-1])), np.arange(n), 0))
    release = quiet & (stamps_ns - stamps_ns[run_start] >= params.release_hold_s * NS_PER_S)
    if direction:
        release |= direction * mu < -params.mu_start
    ends = np.flatnonzero(gap | lock | release)
    reasons = [EndReason.GAP if g else EndReason.LOCK if k else EndReason.RELEASE
               for g, k in zip(gap[ends].tolist(), lock[ends].tolist(), strict=True)]
    return EventMasks(np.flatnonzero((pushed > params.mu_start) & ~lock), ends, reasons,
                      np.flatnonzero(quiet), np.flatnonzero(gap))


def cut_events(
    stamps_ns: NDArray[np.int64], masks: EventMasks, pre_roll_s: float
) -> list[Segment]:
    """Run the detector's hysteresis over precomputed conditions, event by event.

    The state machine of `tirefriction_ros.core.events`: armed at first; an
    armed sample of ``masks.starts`` (not the one that ended the last event)
    starts an event with the pre-roll, the samples since the last clear
    stamped within ``pre_roll_s`` before it; the next sample of
    ``masks.ends`` ends it; an end other than a release disarms until a
    sample of ``masks.arms``. Each step is one search, so the cost is per
    event, not per sample.

    Parameters
    ----------
    stamps_ns : ndarray of int64, shape (n,)
        Stamps of the samples, rising, ns.
    masks : EventMasks
        The detector's conditions (`braking_masks`).
    pre_roll_s : float
        Length of the pre-roll, s.

    Returns
    -------
    list of Segment
        The events in stream order; the last may end with the stream.
    """
    n = stamps_ns.size
    starts, ends, reasons, arms, gaps = masks
    pre_roll_ns = pre_roll_s * NS_PER_S
    out: list[Segment] = []
    earliest = 0   # the first sample that may start an event
    cleared = 0    # the pre-roll holds no sample before this one
    while True:
        k = int(np.searchsorted(starts, earliest))
        if k == starts.size:
            return out
        start = int(starts[k])
        # a gap out of an event clears the pre-roll (one at the start itself empties it)
        g = int(np.searchsorted(gaps, start, side='right')) - 1
        if g >= 0 and gaps[g] > cleared:
            cleared = int(gaps[g])
        # the pre-roll keeps the samples stamped at or after t_start - pre_roll_s: as
        # integers, at or after the ceiling of that float (the detector compares exactly)
        horizon = math.ceil(int(stamps_ns[start]) - pre_roll_ns)
        first = max(cleared, int(np.searchsorted(stamps_ns[:start], horizon, side='left')))
        k = int(np.searchsorted(ends, start, side='right'))
        if k == ends.size:
            out.append(Segment(first, start, n, EndReason.STREAM_END))
            return out
        end = int(ends[k])
        reason = reasons[k]
        out.append(Segment(first, start, end, reason))
        cleared = end
        if reason is EndReason.RELEASE:
            earliest = end + 1
        else:
            # after a lock or a gap, a quiet sample (the ending one included) re-arms
            k = int(np.searchsorted(arms, end))
            if k == arms.size:
                return out
            earliest = int(arms[k]) + 1


def segment_events(
    stamps_ns: NDArray[np.int64], mu: NDArray[np.float64], s: NDArray[np.float64],
    params: EventParams,
) -> list[Segment]:
    """Cut a wheel's (mu, s) stream into braking events, as `BrakingEventDetector` does.

    The conditions are masks (`braking_masks`); `cut_events` runs the
    hysteresis over them. Another kind of event (traction, say) would bring
    its own masks to the same `cut_events`.

    Parameters
    ----------
    stamps_ns : ndarray of int64, shape (n,)
        Stamps of the finite samples, rising, ns.
    mu, s : ndarray, shape (n,)
        Friction coefficients and slips.
    params : EventParams
        Thresholds and times.

    Returns
    -------
    list of Segment
        The events in stream order; the last may end with the stream.
    """
    if stamps_ns.size == 0:
        return []
    return cut_events(stamps_ns, braking_masks(stamps_ns, mu, s, params), params.pre_roll_s)


def event_fits(
    mu: NDArray[np.float64], s: NDArray[np.float64], config: EstimatorConfig
) -> tuple[KCutCurve, SlopeFit]:
    r"""The k_cut curve and the final fit of one event, as `EventEstimator` records them.

    The records fall where abs(mu) beats every earlier sample (a mask); the
    fit at each is the recursive least squares of Eq. (7) of [1]_, run by
    the streaming `RecursiveSlipSlope` itself over the event's samples.

    Notes
    -----
    With forgetting 1 the recursion equals, in exact arithmetic, the
    regularised batch fit, a closed form from cumulative sums of
    :math:`\mu^2, \mu, \mu s, s`. In floating point the two part by up to
    5e-9 (relative, in 1/k) on the first records of an event, where the
    pre-roll's mu hardly varies and the recursion from :math:`P_0 = 10^6 I`
    loses digits; they agree to 1e-13 only after some 150 samples. A
    decision must not depend on the path, so the recursion is kept: it
    costs under a microsecond per event sample.
    """
    demand = np.abs(mu)
    running = np.maximum.accumulate(demand)
    # a record before sample i (i >= 1) when its demand beats every earlier one
    records = set((np.flatnonzero(demand[1:] > running[:-1]) + 1).tolist())
    reg = config.regression
    rls = RecursiveSlipSlope(reg.forgetting, reg.initial_covariance)
    update = rls.update
    fits = []
    for i, (m_i, s_i) in enumerate(zip(mu.tolist(), s.tolist(), strict=True)):
        if i in records:
            fits.append(rls.estimate())
        update(m_i, s_i)
    final = rls.estimate()
    fits.append(final)
    return KCutCurve.from_fits(fits), final


def _wheel_events(
    config: EstimatorConfig, wheel: str, stamps_ns: NDArray[np.int64],
    mu: NDArray[np.float64], s: NDArray[np.float64], speed_std: NDArray[np.float64],
    keep_samples: bool,
) -> list[tuple[int, EventEstimate]]:
    """Events of one wheel, each with the point that ended it (-1: the end of the stream)."""
    finite = np.flatnonzero(np.isfinite(mu) & np.isfinite(s))
    t = stamps_ns[finite]
    mu_f, s_f, std_f = mu[finite], s[finite], speed_std[finite]
    classifier = make_classifier(config.classifier)
    belief = RoadBelief(config.classifier.surfaces, config.classifier.change_hazard)
    out = []
    stamps = t.tolist()
    for seg in segment_events(t, mu_f, s_f, config.events):
        part = slice(seg.first, seg.end)
        start_ns = stamps[seg.first]
        end_ns = stamps[seg.end - 1]
        if (end_ns - start_ns) / NS_PER_S < config.events.min_duration_s:
            continue  # close_event would drop it; no fit is needed
        samples = list(map(SlipSample._make, zip(
            stamps[part], mu_f[part].tolist(), s_f[part].tolist(), std_f[part].tolist(),
            strict=True)))
        curve, final = event_fits(mu_f[part], s_f[part], config)
        estimate = close_event(
            config, wheel, classifier, belief, samples, (), final, start_ns, end_ns,
            seg.reason, keep_samples=keep_samples, curve=curve,
        )
        if estimate is not None:
            ended = int(finite[seg.end]) if seg.end < finite.size else -1
            out.append((ended, estimate))
    return out


# -- the whole recording ---------------------------------------------------------------------

def estimate_batch(
    recording: VehicleRecording, config: EstimatorConfig, *, keep_points: bool = False,
    ring_memory: RingMemory | None = None,
) -> tuple[list[EventEstimate], list[SlipCurvePoint]] | None:
    """Events and (optionally) points of a recording, vectorised; None where unsupported.

    Equal to `tirefriction_ros.core.pipeline.estimate_streaming`, which runs
    the recording through the streaming `FrictionPipeline`: the same events
    in the same order, and the same points. See the module docstring for
    what returns None.

    Parameters
    ----------
    recording : VehicleRecording
        The input topics.
    config : EstimatorConfig
        The configuration.
    keep_points : bool, optional
        Also return every slip-curve point. Default False.
    ring_memory : RingMemory, optional
        As `tirefriction_ros.core.pipeline.estimate_recording`; left in a
        partial state where this returns None.

    Returns
    -------
    (events, points) or None
        As `tirefriction_ros.core.pipeline.estimate_recording`; None where
        the streaming path must run instead.

    Raises
    ------
    KeyError
        If a configured wheel is not in the recording.
    """
    missing = [n for n in config.wheels.names if n not in recording.wheel_names]
    if missing:
        msg = f'wheels {missing!r} are not in the recording {list(recording.wheel_names)!r}'
        raise KeyError(msg)
    if config.vehicle.driven_columns:
        return None  # traction events: the streaming path cuts them
    rows = accepted_rows(recording, config)
    stamps = recording.wheel_stamps_ns[rows]
    if stamps.size > 1 and not bool(np.all(np.diff(stamps) > 0)):
        return None  # a restart inside the recording: the streaming path handles it
    names = list(recording.wheel_names)
    omega = recording.omega_radps[rows][:, [names.index(n) for n in config.wheels.names]]
    omega = np.ascontiguousarray(omega, dtype=np.float64)
    accel = imu_before(recording.imu_stamps_ns, recording.imu_accel_mps2, stamps)
    speed = latest_before(recording.ref_stamps_ns, recording.ref_speed_mps, stamps)
    ref_stamp: NDArray[np.int64] | None = None
    if recording.ref_stamps_ns.size:
        ref_index = np.searchsorted(recording.ref_stamps_ns, stamps, side='right') - 1
        ref_stamp = np.where(ref_index >= 0, recording.ref_stamps_ns[np.clip(ref_index, 0, None)],
                             NO_STAMP)
    observed = observe(config, stamps, omega, accel, speed, ref_stamp, ring_memory)
    if observed is None:
        return None
    p = config.vehicle
    braked = np.asarray(config.wheels.braked_index, dtype=np.intp)
    free = np.asarray(config.wheels.free_index, dtype=np.intp)
    rates = observed.rates
    x = observed.omega
    v = observed.speed
    a = observed.accel
    m = observed.rows.size
    fx = free_wheel_force(rates, p)
    torque_rows = np.zeros(m, dtype=bool)
    brake = None
    if recording.brake_stamps_ns.size:
        brake_index = np.searchsorted(recording.brake_stamps_ns, stamps, side='right') - 1
        brake_index = brake_index[observed.rows]
        table = recording.brake_nm[:, [names.index(n) for n in config.wheels.names]]
        brake = table[np.clip(brake_index, 0, None)]
        torque_rows = (brake_index >= 0) & np.all(np.isfinite(brake[:, braked]), axis=1)
    if brake is not None and torque_rows.any():
        # known brake torque: each wheel's own dynamics, J w' = -T_b - r F_x
        sel = np.flatnonzero(torque_rows)
        fx[np.ix_(sel, braked)] = brake_torque_force(
            rates[np.ix_(sel, braked)], brake[np.ix_(sel, braked)], p)
    other = np.flatnonzero(~torque_rows)
    if other.size:
        # Eq. 10-11: the braked wheels' total, less the free wheels' inertia
        spin_free = free_wheel_force(rates[np.ix_(other, free)], p)
        total = p.mass_kg * a[other] + resistance_force(v[other], p)
        braked_total = total - spin_free.sum(axis=-1)
        if len(braked) == 1:
            fx[other, braked[0]] = braked_total
        else:
            shares = brake_shares(braked.tolist(), p.brake_front_share)
            spin = p.wheel_inertia_kgm2 * rates[np.ix_(other, braked)] / p.wheel_radius_m
            # T/r = -F - sum J w'/r ;  F_i = -J w_i'/r - w_i T/r
            torque_over_r = -braked_total - np.sum(spin, axis=1)
            fx[np.ix_(other, braked)] = -spin - shares * torque_over_r[:, None]
    suspension = _load_model(p)
    # N = N0 + C x: one product per state, the load model's very product (a stacked matmul)
    nz = suspension.static_n + np.matmul(suspension.output, observed.state[:, :, None])[:, :, 0]
    keep = np.flatnonzero(~(v < config.observer.min_speed_mps))
    fx, nz, x = fx[keep], nz[keep], x[keep]
    v_k = v[keep]
    if observed.slip is None:
        slips = slip(np.maximum(x, 0.0) * p.wheel_radius_m, v_k[:, None])
    else:
        slips = observed.slip[keep]
    mu = friction_coefficient(fx, nz)
    point_stamps = observed.stamps_ns[keep]
    std = observed.speed_std[keep]
    # events, wheel by wheel, in the order the streaming pipeline ends them
    ended: list[tuple[int, int, EventEstimate]] = []
    for order, name in enumerate(config.wheels.braked):
        column = config.wheels.index(name)
        for index, estimate in _wheel_events(config, name, point_stamps, mu[:, column],
                                             slips[:, column], std, keep_samples=True):
            ended.append((index if index >= 0 else m + 1, order, estimate))
    ended.sort(key=lambda item: (item[0], item[1]))
    events = pool_events([e for _, _, e in ended], config.wheels.names,
                         {'braking': make_classifier(config.classifier)})
    points: list[SlipCurvePoint] = []
    if keep_points:
        a_k = a[keep]
        points = [
            SlipCurvePoint(stamp, speed_i, accel_i, slips[i], fx[i], nz[i], mu[i], std_i)
            for i, (stamp, speed_i, accel_i, std_i) in enumerate(zip(
                point_stamps.tolist(), v_k.tolist(), a_k.tolist(), std.tolist(), strict=True))
        ]
    return events, points
