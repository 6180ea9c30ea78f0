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

from tirefriction_ros.core.acceleration import StreamingDifferentiator
from tirefriction_ros.core.forces import (
    SuspensionModel,
    brake_shares,
    brake_torque_force,
    braked_wheel_force,
    distributed_brake_force,
    driven_wheel_force,
    free_wheel_force,
    friction_coefficient,
    total_traction_force,
)
from tirefriction_ros.core.params import GRAVITY_MPS2
from tirefriction_ros.core.slip import reference_speed, slip
from tirefriction_ros.core.state import GroundSpeedFilter, SpeedEstimate
from tirefriction_ros.interfaces import NS_PER_S

if TYPE_CHECKING:
    from numpy.typing import NDArray

    from tirefriction_ros.core.params import EstimatorConfig

#: An aid sample (IMU, reference speed) older than this is not used, s: a sensor
#: that stops mid-drive must not leave its last value in force.
AID_MAX_AGE_S = 0.5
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

    Otherwise the observer falls back to the wheel-speed acceleration.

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
    """

    def __init__(self, config: EstimatorConfig) -> None:
        self.config = config
        self.glitches = 0
        self.stuck_samples = 0
        self._new_filters(config)
        self.suspension = SuspensionModel(config.vehicle)
        self._wheel_columns(config)

    def _new_filters(self, config: EstimatorConfig) -> None:
        obs = config.observer
        self._held_omega: NDArray[np.float64] | None = None
        self._held_since_ns = np.zeros(0, dtype=np.int64)
        self._last_omega: NDArray[np.float64] | None = None
        self._jumps = 0
        self.differentiator = StreamingDifferentiator(
            obs.derivative_window, obs.derivative_polyorder
        )
        self._pending: deque[WheelSample] = deque(maxlen=obs.derivative_window)
        self._speeds: deque[SpeedEstimate | None] = deque(maxlen=obs.derivative_window)
        self._last_stamp_ns: int | None = None
        self._last_point_ns: int | None = None
        self.speed_filter = GroundSpeedFilter(
            obs.reference_noise_mps, obs.reference_latency_s, obs.imu_noise_mps2,
            obs.reference_timeout_s,
        )
        self._last_ref: tuple[int | None, float] | None = None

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
        filters = (config.observer.derivative_window, config.observer.derivative_polyorder)
        old_filters = (old.observer.derivative_window, old.observer.derivative_polyorder)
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

    def reset(self) -> None:
        """Forget the sample history (the load model keeps its state)."""
        self.differentiator.reset()
        self._pending.clear()
        self._speeds.clear()
        self.speed_filter.reset()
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
        if self._glitch(omega, dt_ns):
            self.glitches += 1
            return None
        if self._stuck(sample.stamp_ns, omega):
            # no point while a sensor is stuck; the filters restart once it moves again
            self.stuck_samples += 1
            self.reset()
            self._last_stamp_ns = sample.stamp_ns
            return None
        self._pending.append(sample)
        self._speeds.append(self._filter_speed(sample, omega))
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

    def _glitch(self, omega: NDArray[np.float64], dt_ns: float) -> bool:
        """Whether ``omega`` jumped from the last used speeds: a one-sample glitch.

        A wheel speed cannot change by more than
        ``observer.max_wheel_accel_radps2`` times the time since the last
        sample; such a sample (a spike, a dropout to 0) is skipped. The
        third jump in a row is taken as real: the speed stays at its new
        level. After a gap there is nothing to compare with.
        """
        last = self._last_omega
        limit = self.config.observer.max_wheel_accel_radps2 * dt_ns / NS_PER_S
        if (last is not None and last.shape == omega.shape and self._jumps < GLITCH_RUN - 1
                and bool(np.any(np.abs(omega - last) > limit))):
            self._jumps += 1
            return True
        self._jumps = 0
        self._last_omega = omega
        return False

    def _stuck(self, stamp_ns: int, omega: NDArray[np.float64]) -> bool:
        """Whether a wheel speed above 0 has repeated exactly for `STUCK_SENSOR_S`."""
        held = self._held_omega
        if held is None or held.shape != omega.shape:
            self._held_since_ns = np.full(omega.shape, stamp_ns, dtype=np.int64)
        else:
            moved = (omega != held) | (omega <= 0.0)
            self._held_since_ns[moved] = stamp_ns
        self._held_omega = omega.copy()
        held_ns = stamp_ns - self._held_since_ns
        return bool(np.any(held_ns >= STUCK_SENSOR_S * NS_PER_S))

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
        p = self.config.vehicle
        omega = np.asarray(sample.omega_radps, dtype=np.float64)
        omega_dot = rates[:4]
        speed_std = 0.0
        if speed is not None:
            v = speed.speed_mps
            accel = speed.accel_mps2
            speed_std = speed.speed_std_mps
        else:
            v = float(reference_speed(omega, p.wheel_radius_m, self._reference))
            accel = p.wheel_radius_m * float(np.mean(omega_dot[self._reference]))
        if self.config.observer.use_imu and plausible_imu(sample.accel_mps2):
            accel = imu_to_acceleration(sample.accel_mps2, float(self.suspension.state[2]))
        dt_s = 0.0
        if self._last_point_ns is not None:
            dt_s = (sample.stamp_ns - self._last_point_ns) / NS_PER_S
        self._last_point_ns = sample.stamp_ns
        fx = free_wheel_force(omega_dot, p)
        drive_total = self._drive_total(sample, accel, v, omega_dot)
        if drive_total is not None:
            # accelerating: the driven wheels carry Eq. 10 less the free wheels' forces
            fx[self._driven] = driven_wheel_force(drive_total, omega_dot[self._driven], p)
        elif sample.brake_nm is not None and np.all(np.isfinite(sample.brake_nm[self._braked])):
            # known brake torque: each wheel's own dynamics, J w' = -T_b - r F_x
            fx[self._braked] = brake_torque_force(
                omega_dot[self._braked], sample.brake_nm[self._braked], p
            )
        else:
            braked_total = float(braked_wheel_force(accel, v, omega_dot[self._free], p))
            if len(self._braked) == 1:
                fx[self._braked] = braked_total
            else:
                # the total of Eq. 10 split by the brake force distribution
                fx[self._braked] = distributed_brake_force(
                    braked_total, omega_dot[self._braked], self._shares, p
                )
        nz = self.suspension.step(float(total_traction_force(accel, v, p)), dt_s)
        if v < self.config.observer.min_speed_mps:
            return None
        s = slip(np.maximum(omega, 0.0) * p.wheel_radius_m, v)
        return SlipCurvePoint(
            stamp_ns=sample.stamp_ns,
            speed_mps=v,
            accel_mps2=accel,
            slip=s,
            fx_n=fx,
            nz_n=nz,
            mu=friction_coefficient(fx, nz),
            speed_std_mps=speed_std,
        )
