"""Slip-curve observer: wheel speeds to per-wheel slip, force, load and mu.

Chains Eq. (4) slip, the differentiated-wheel-speed acceleration, the
traction force observer of Eq. (10)-(11), the normal-force model of Eq. (9)
and mu of Eq. (2) of [1]_, sample by sample. The live slip estimator node
and the offline evaluation both run this class, so they agree exactly.

References
----------
.. [1] S. Mueller, M. Uchanski, K. Hedrick, ASME JDSMC 125 (2003) 607.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from tirefriction_ros.core.acceleration import (
    StreamingDifferentiator,
    StreamingSmoother,
    matched_taps,
)
from tirefriction_ros.core.forces import (
    MIN_NORMAL_FORCE_N,
    SuspensionModel,
    brake_shares,
    brake_torque_force,
    braked_wheel_force,
    distributed_brake_force,
    driven_wheel_force,
)
from tirefriction_ros.core.params import GRAVITY_MPS2
from tirefriction_ros.core.state import GroundSpeedFilter, SpeedEstimate
from tirefriction_ros.core.tonering import RingMemory, ToneRingCorrector
from tirefriction_ros.interfaces import NS_PER_S

if TYPE_CHECKING:
    from numpy.typing import NDArray

    from tirefriction_ros.core.params import EstimatorConfig, VehicleParams

#: An aid sample (IMU, reference speed) older than this is not used, s: a sensor
#: that stops mid-drive must not leave its last value in force.
AID_MAX_AGE_S = 0.5
#: An IMU sample older than this is not used, s. Shorter than `AID_MAX_AGE_S`:
#: a deceleration held through a lost IMU goes stale within a braking (at a
#: jerk of 10 m/s^3, by 0.5 m/s^2 in 0.05 s), so the wheels take over sooner.
IMU_MAX_AGE_S = 0.05
#: A larger IMU acceleration is a saturated or broken sensor, not the vehicle,
#: m/s^2 (2 g; tyres give at most about 1.5 g).
MAX_IMU_ACCEL_MPS2 = 2.0 * GRAVITY_MPS2
#: A wheel speed above 0 that repeats exactly for this long is a stuck sensor, s: a
#: tone-ring speed jitters from sample to sample (at most 2 repeats in the simulator).
STUCK_SENSOR_S = 0.1
#: Jumps in a row after which a new wheel-speed level is taken as real.
GLITCH_RUN = 3
#: A brake torque above this on a braked wheel means the brakes are on, N m: no
#: traction phase then, whatever the sign of the total force.
BRAKES_ON_NM = 10.0


def imu_to_acceleration(specific_force_mps2: float, pitch_rad: float) -> float:
    r"""Longitudinal acceleration from a body-fixed accelerometer on a pitching body.

    Braking pitches the nose down, and the tilted sensor then also reads a
    share of gravity. The pitch comes from the load model of Eq. (9) of [1]_.

    Notes
    -----
    .. math:: \dot u_x = \frac{f_x + g\sin\theta_y}{\cos\theta_y}

    Examples
    --------
    >>> from tirefriction_ros.core.observer import imu_to_acceleration
    >>> imu_to_acceleration(-2.0, 0.0)
    -2.0
    """
    return (specific_force_mps2 + GRAVITY_MPS2 * math.sin(pitch_rad)) / math.cos(pitch_rad)


def plausible_imu(accel_mps2: float) -> bool:
    """Whether an IMU acceleration can be used: finite, at most `MAX_IMU_ACCEL_MPS2`.

    An implausible sample counts as absent: the last plausible one, if not
    older than `IMU_MAX_AGE_S`, stands in for it, else the observer falls back
    to the wheel-speed acceleration. So a flaky IMU does not switch the
    acceleration source at every bad sample.

    Examples
    --------
    >>> plausible_imu(-7.5), plausible_imu(156.9), plausible_imu(float('nan'))
    (True, False, False)
    """
    return math.isfinite(accel_mps2) and abs(accel_mps2) <= MAX_IMU_ACCEL_MPS2


class WheelSample(NamedTuple):
    """One wheel-speed measurement with the latest optional aids.

    Attributes
    ----------
    stamp_ns : int
        Measurement stamp, ns.
    omega_radps : ndarray, shape (4,)
        Wheel speeds in the order of ``wheels.names``, rad/s.
    accel_mps2 : float
        Latest IMU forward acceleration, m/s^2; NaN if none.
    ref_speed_mps : float
        Latest external ground speed, m/s; NaN if none.
    ref_stamp_ns : int or None
        Stamp of that ground speed, ns; a new stamp is a new measurement for
        the state estimator. None: a changed value is a new measurement.
    brake_nm : ndarray, shape (4,), or None
        Latest brake torque per wheel (``/vehicle/brake_torque``), N m;
        None if none.
    """

    stamp_ns: int
    omega_radps: NDArray[np.float64]
    accel_mps2: float = math.nan
    ref_speed_mps: float = math.nan
    ref_stamp_ns: int | None = None
    brake_nm: NDArray[np.float64] | None = None


@dataclass(frozen=True)
class SlipCurvePoint:
    """Observer output for one instant (the stamp of the source sample).

    Attributes
    ----------
    stamp_ns : int
        Stamp of the wheel-speed sample this point describes, ns.
    speed_mps : float
        Ground speed v, m/s.
    accel_mps2 : float
        Longitudinal acceleration used in Eq. (10), m/s^2.
    slip : ndarray, shape (4,)
        Slip of each wheel, Eq. (4).
    fx_n : ndarray, shape (4,)
        Longitudinal tire force of each wheel, N.
    nz_n : ndarray, shape (4,)
        Normal force of each wheel, N.
    mu : ndarray, shape (4,)
        Friction coefficient of each wheel, Eq. (2).
    speed_std_mps : float
        Standard deviation of the ground speed, m/s: the state estimator's
        (`tirefriction_ros.core.state`); 0 from free-rolling reference wheels.
    """

    stamp_ns: int
    speed_mps: float
    accel_mps2: float
    slip: NDArray[np.float64]
    fx_n: NDArray[np.float64]
    nz_n: NDArray[np.float64]
    mu: NDArray[np.float64]
    speed_std_mps: float = 0.0


class SlipCurveObserver:
    """Turn a stream of wheel-speed samples into slip-curve points.

    Output lags input by half the differentiator window: each pushed sample
    may complete the point of the sample ``(window - 1) / 2`` earlier.

    Two kinds of bad wheel speeds give no point: a glitch, a sample that
    jumps from the last one faster than ``observer.max_wheel_accel_radps2``
    allows (skipped; counted in ``glitches``), and a stuck sensor, a speed
    above 0 repeated exactly for `STUCK_SENSOR_S` (the filters restart once
    it moves again; counted in ``stuck_samples``). A live event then ends at
    the gap this leaves, and no event is made of such data.

    Parameters
    ----------
    config : EstimatorConfig
        Uses the ``vehicle``, ``wheels`` and ``observer`` groups.
    ring_memory : RingMemory, optional
        With ``observer.tone_ring_correction``: the tone rings as known from
        earlier recordings of the vehicle, updated in place as the corrector
        learns (at each restart and at `finish`).
    """

    def __init__(self, config: EstimatorConfig, *,
                 ring_memory: RingMemory | None = None) -> None:
        self.config = config
        self.glitches = 0
        self.stuck_samples = 0
        self.tone_ring: ToneRingCorrector | None = None
        self._ring_memory = ring_memory
        self._new_filters(config)
        self.suspension = SuspensionModel(config.vehicle)
        self._wheel_columns(config)

    def _new_filters(self, config: EstimatorConfig) -> None:
        obs = config.observer
        self._held_omega: list[float] | None = None
        self._held_since_ns: list[int] = []
        self._last_omega: list[float] | None = None
        self._jumps = 0
        self.differentiator = StreamingDifferentiator(
            obs.derivative_window, obs.derivative_polyorder
        )
        # the slips of the window, weighted as the derivative weighs the deceleration
        self.matched: StreamingSmoother | None = (
            StreamingSmoother(matched_taps(obs.derivative_window, obs.derivative_polyorder))
            if obs.matched_slip else None)
        self._matched_slip: NDArray[np.float64] | None = None
        self._pending: deque[WheelSample] = deque(maxlen=obs.derivative_window)
        self._speeds: deque[SpeedEstimate | None] = deque(maxlen=obs.derivative_window)
        self._last_stamp_ns: int | None = None
        self._last_point_ns: int | None = None
        self.speed_filter = GroundSpeedFilter(
            obs.reference_noise_mps, obs.reference_latency_s, obs.imu_noise_mps2,
            obs.reference_timeout_s,
        )
        self._last_ref: tuple[int | None, float] | None = None
        if self.tone_ring is not None:
            self.tone_ring.fold()
        memory = self._ring_memory
        if memory is not None and not memory.fits(obs.tone_ring_teeth, len(config.wheels.names)):
            memory = None  # other rings: what was learnt does not apply
        self.tone_ring = ToneRingCorrector(
            obs.tone_ring_teeth, len(config.wheels.names),
            obs.min_speed_mps / config.vehicle.wheel_radius_m, memory=memory,
        ) if obs.tone_ring_correction else None
        if self.tone_ring is not None:
            self._ring_memory = self.tone_ring.memory

    def _wheel_columns(self, config: EstimatorConfig) -> None:
        self._braked = list(config.wheels.braked_index)
        self._free = list(config.wheels.free_index)
        self._reference = list(config.wheels.reference_index)
        self._shares = brake_shares(self._braked, config.vehicle.brake_front_share)
        self._driven = list(config.vehicle.driven_columns)
        self._undriven = [i for i in range(4) if i not in self._driven]

    def reconfigure(self, config: EstimatorConfig) -> None:
        """Apply new parameters from the next sample on, keeping what stays valid.

        The differentiator's history is kept unless its window or order
        changed, or the wheel names did (the columns then mean other
        wheels); the load model keeps its state unless the vehicle changed.
        """
        old = self.config
        self.config = config
        filters = (config.observer.derivative_window, config.observer.derivative_polyorder,
                   config.observer.matched_slip, config.observer.tone_ring_correction,
                   config.observer.tone_ring_teeth)
        old_filters = (old.observer.derivative_window, old.observer.derivative_polyorder,
                       old.observer.matched_slip, old.observer.tone_ring_correction,
                       old.observer.tone_ring_teeth)
        if filters != old_filters or config.wheels.names != old.wheels.names:
            self._new_filters(config)
        else:
            obs = config.observer
            self.speed_filter.reference_noise_mps = obs.reference_noise_mps
            self.speed_filter.reference_latency_s = obs.reference_latency_s
            self.speed_filter.imu_noise_mps2 = obs.imu_noise_mps2
            self.speed_filter.reference_timeout_s = obs.reference_timeout_s
        if config.vehicle != old.vehicle:
            self.suspension = SuspensionModel(config.vehicle)
        self._wheel_columns(config)

    def finish(self) -> None:
        """End of the stream: what the tone-ring corrector learnt goes into its memory."""
        if self.tone_ring is not None:
            self.tone_ring.fold()

    def reset(self) -> None:
        """Forget the sample history (the load model keeps its state)."""
        self.differentiator.reset()
        if self.matched is not None:
            self.matched.reset()
        self._pending.clear()
        self._speeds.clear()
        self.speed_filter.reset()
        if self.tone_ring is not None:
            self.tone_ring.reset()
        self._last_ref = None
        self._last_stamp_ns = None
        self._last_point_ns = None

    def push(self, sample: WheelSample) -> SlipCurvePoint | None:
        """Add one sample; return the point of the window's middle sample, or None."""
        gap_ns = self.config.observer.max_gap_s * NS_PER_S
        last_ns = self._last_stamp_ns
        dt_ns = math.inf if last_ns is None else sample.stamp_ns - last_ns
        if dt_ns > gap_ns:
            self.reset()
            self._last_omega = None
        self._last_stamp_ns = sample.stamp_ns
        omega = np.asarray(sample.omega_radps, dtype=np.float64)
        # the checks compare a handful of floats: on a list, not through numpy
        values = omega.tolist()
        if self._glitch(values, dt_ns):
            self.glitches += 1
            return None
        if self._stuck(sample.stamp_ns, values):
            # no point while a sensor is stuck; the filters restart once it moves again
            self.stuck_samples += 1
            self.reset()
            self._last_stamp_ns = sample.stamp_ns
            return None
        if self.tone_ring is not None:
            omega = self.tone_ring.push(sample.stamp_ns / NS_PER_S, omega)
            sample = sample._replace(omega_radps=omega)
        self._pending.append(sample)
        speed = self._filter_speed(sample, omega)
        self._speeds.append(speed)
        if self.matched is not None:
            values = omega.tolist()
            v = max(self._ground_speed(values, speed), 0.0)
            self._matched_slip = self.matched.push(
                _slips(values, v, self.config.vehicle.wheel_radius_m))
        rates = self.differentiator.push(sample.stamp_ns / NS_PER_S, omega)
        if rates is None:
            return None
        middle = self._pending[self.differentiator.half]
        return self._point(middle, rates, self._speeds[self.differentiator.half])

    def _filter_speed(
        self, sample: WheelSample, omega: NDArray[np.float64]
    ) -> SpeedEstimate | None:
        """Run the ground-speed state estimator on this sample (causal, at its stamp)."""
        if not self.config.uses_state_estimator:
            return None
        r = self.config.vehicle.wheel_radius_m
        ref: float | None = None
        age_s = 0.0
        if math.isfinite(sample.ref_speed_mps):
            key = (sample.ref_stamp_ns, sample.ref_speed_mps)
            new = (self._last_ref is None or (
                key[0] != self._last_ref[0] if key[0] is not None else key != self._last_ref))
            if new:
                ref = sample.ref_speed_mps
                if sample.ref_stamp_ns is not None:
                    age_s = max(sample.stamp_ns - sample.ref_stamp_ns, 0) / NS_PER_S
            self._last_ref = key
        imu: float | None = None
        if math.isfinite(sample.accel_mps2):
            # the pitch of the load model, as for use_imu
            imu = imu_to_acceleration(sample.accel_mps2, float(self.suspension.state[2]))
        free = bool(self._reference)
        wheels = omega[self._reference] if free else omega
        return self.speed_filter.step(
            sample.stamp_ns, ref_mps=ref, ref_age_s=age_s, imu_mps2=imu,
            wheel_speeds_mps=r * np.maximum(wheels, 0.0), free_rolling=free,
        )

    def _ground_speed(self, omega: list[float], speed: SpeedEstimate | None) -> float:
        """The ground speed of a sample: the state estimator's, or the reference wheels' mean."""
        if speed is not None:
            return speed.speed_mps
        # reference_speed (Sec. 4.1.1)
        r = self.config.vehicle.wheel_radius_m
        ref = self._reference
        return _sum([omega[i] * r for i in ref]) / len(ref)

    def _glitch(self, omega: list[float], dt_ns: float) -> bool:
        """Whether ``omega`` jumped from the last used speeds: a one-sample glitch.

        A wheel speed cannot change by more than
        ``observer.max_wheel_accel_radps2`` times the time since the last
        sample; such a sample (a spike, a dropout to 0) is skipped. The
        third jump in a row is taken as real: the speed stays at its new
        level. After a gap there is nothing to compare with.
        """
        last = self._last_omega
        limit = self.config.observer.max_wheel_accel_radps2 * dt_ns / NS_PER_S
        if (last is not None and len(last) == len(omega) and self._jumps < GLITCH_RUN - 1
                and any(abs(x - y) > limit for x, y in zip(omega, last, strict=True))):
            self._jumps += 1
            return True
        self._jumps = 0
        self._last_omega = omega
        return False

    def _stuck(self, stamp_ns: int, omega: list[float]) -> bool:
        """Whether a wheel speed above 0 has repeated exactly for `STUCK_SENSOR_S`."""
        held = self._held_omega
        since = self._held_since_ns
        if held is None or len(held) != len(omega):
            since = self._held_since_ns = [stamp_ns] * len(omega)
        else:
            for i, (x, y) in enumerate(zip(omega, held, strict=True)):
                if x != y or x <= 0.0:
                    since[i] = stamp_ns
        self._held_omega = omega
        limit = STUCK_SENSOR_S * NS_PER_S
        return any(stamp_ns - t >= limit for t in since)

    def _drive_total(
        self, sample: WheelSample, accel: float, v: float, omega_dot: NDArray[np.float64]
    ) -> float | None:
        """The driven wheels' summed force when they push the car, N; None otherwise.

        Eq. (10-11) over the driven wheels (the others roll freely); the
        traction phase is when it is positive, only with
        ``vehicle.driven_axle`` set, and never while a published brake torque
        says the brakes are on. Traction force and slip are positive; in the
        braking phase they are negative.
        """
        if not self._driven:
            return None
        brake = sample.brake_nm
        if brake is not None and bool(np.any(brake[self._braked] > BRAKES_ON_NM)):
            return None
        total = float(braked_wheel_force(
            accel, v, omega_dot[self._undriven], self.config.vehicle))
        return total if total > 0.0 else None

    def _point(
        self, sample: WheelSample, rates: NDArray[np.float64], speed: SpeedEstimate | None
    ) -> SlipCurvePoint | None:
        """The point of one sample: Eq. (4), (9)-(11) and (2) on the four wheels.

        The arithmetic runs on Python floats, wheel by wheel: on four values
        numpy's per-call cost is many times the arithmetic. Each value is
        computed as the vectorised functions of `tirefriction_ros.core.forces`
        and `tirefriction_ros.core.slip` compute it, operation for operation
        and sums left to right as numpy sums short arrays, so the results are
        the same to the bit (``test/core/test_observer.py`` checks them
        against those functions).
        """
        p = self.config.vehicle
        r = p.wheel_radius_m
        omega = np.asarray(sample.omega_radps, dtype=np.float64).tolist()
        omega_dot = rates[:4].tolist()
        speed_std = 0.0
        v = self._ground_speed(omega, speed)
        if speed is not None:
            accel = speed.accel_mps2
            speed_std = speed.speed_std_mps
        else:
            # the reference wheels' mean rate
            ref = self._reference
            accel = r * (_sum([omega_dot[i] for i in ref]) / len(ref))
        if self.config.observer.use_imu and plausible_imu(sample.accel_mps2):
            accel = imu_to_acceleration(sample.accel_mps2, float(self.suspension.state[2]))
        dt_s = 0.0
        if self._last_point_ns is not None:
            dt_s = (sample.stamp_ns - self._last_point_ns) / NS_PER_S
        self._last_point_ns = sample.stamp_ns
        # free_wheel_force: F = -J w' / r
        inertia = -p.wheel_inertia_kgm2
        fx = [inertia * x / r for x in omega_dot]
        braked = self._braked
        # Eq. (10), once: the braked wheels' total and the load model both take it
        traction = _traction(accel, v, p)
        drive_total = self._drive_total(sample, accel, v, rates[:4]) if self._driven else None
        if drive_total is not None:
            # accelerating: the driven wheels carry Eq. 10 less the free wheels' forces
            driven = self._driven
            forces = driven_wheel_force(drive_total, rates[:4][driven], p)
            for i, f in zip(driven, forces.tolist(), strict=True):
                fx[i] = f
        elif sample.brake_nm is not None and np.isfinite(sample.brake_nm[braked]).all():
            # known brake torque: each wheel's own dynamics, J w' = -T_b - r F_x
            forces = brake_torque_force(rates[:4][braked], sample.brake_nm[braked], p)
            for i, f in zip(braked, forces.tolist(), strict=True):
                fx[i] = f
        else:
            # braked_wheel_force, Eq. (11): the total of Eq. (10) less the free wheels
            braked_total = traction - _sum([fx[i] for i in self._free])
            if len(braked) == 1:
                fx[braked[0]] = braked_total
            else:
                # the total of Eq. 10 split by the brake force distribution
                forces = distributed_brake_force(
                    braked_total, rates[:4][braked], self._shares, p
                )
                for i, f in zip(braked, forces.tolist(), strict=True):
                    fx[i] = f
        nz = self.suspension.step(traction, dt_s)
        if v < self.config.observer.min_speed_mps:
            return None
        matched = self._matched_slip
        s = _slips(omega, v, r) if matched is None else matched
        # friction_coefficient, Eq. (2): NaN below MIN_NORMAL_FORCE_N
        mu = [f / n if n >= MIN_NORMAL_FORCE_N else math.nan
              for f, n in zip(fx, nz.tolist(), strict=True)]
        return SlipCurvePoint(
            stamp_ns=sample.stamp_ns,
            speed_mps=v,
            accel_mps2=accel,
            slip=np.array(s),
            fx_n=np.array(fx),
            nz_n=nz,
            mu=np.array(mu),
            speed_std_mps=speed_std,
        )


def _slips(omega: list[float], v: float, r: float) -> list[float]:
    """Slip, Eq. (4), of the wheel speeds r max(omega, 0), as `slip` computes it (np.where)."""
    out = []
    for w in omega:
        wheel = (w if w >= 0.0 or w != w else 0.0) * r
        den = wheel if wheel >= v or wheel != wheel else v
        out.append((wheel - v) / den if den > 0.0 else 0.0)
    return out


def _sum(values: list[float]) -> float:
    """The sum of a short list, left to right, as numpy sums fewer than 8 values; 0 if empty."""
    if not values:
        return 0.0
    total = values[0]
    for x in values[1:]:
        total += x
    return total


def _traction(accel_mps2: float, speed_mps: float, vehicle: VehicleParams) -> float:
    """`total_traction_force`, Eq. (10), on floats: m a + c_d v^2 + f_r m g."""
    p = vehicle
    return p.mass_kg * accel_mps2 + (
        p.drag_coefficient_kgpm * (speed_mps * speed_mps)
        + p.rolling_resistance * (p.mass_kg * GRAVITY_MPS2))
