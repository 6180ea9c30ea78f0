r"""Ground-speed state estimator: a small Kalman filter of speed, acceleration and IMU bias.

When every wheel brakes, no wheel rolls freely, and the ground speed of
the slip of Eq. (4) of [1]_ must come from elsewhere. The paper names the
ways out: a ground-speed radar, GNSS, or a vehicle speed observer. This
filter fuses what there is:

* the external ground speed (``/vehicle/reference_speed``, GNSS or radar):
  a low rate, noise and a latency; each message is one update, with the
  latency taken into account, rather than an interpolation;
* the IMU's forward acceleration, whose constant bias is a state;
* through a braking, with an IMU, the external speed is held back (above a
  friction demand of `REFERENCE_HOLD_DEMAND`, for at most
  `REFERENCE_HOLD_MAX_S`): the speed follows the IMU alone. Each reference
  fused there moves the speed by a share of its noise, and these steps
  bend the slip curve below mu_cut, whose curvature carries mu_max (the
  secant effect the `shape` classifier reads). The IMU's error instead
  grows smoothly, as a ramp, which goes into the fit's slope and offset
  rather than its curvature. Below that demand the wheels roll nearly
  freely, and the least-slipping one corrects the speed beside the
  reference;
* without a recent external speed, the least-slipping wheel, as ABS units
  do: the fastest wheel while braking, the slowest while driving. Its
  error is a slip, a bias rather than white noise, so above a friction
  demand of `WHEEL_TRUST_DEMAND` the wheels stop correcting the speed:
  during hard braking the filter integrates the IMU, and its variance grows
  (without an IMU, fast).

The filter carries its covariance; `GroundSpeedFilter.speed_std_mps` is how
well the ground speed is known, and a braking whose speed is too uncertain
is left undecided (see `tirefriction_ros.core.estimator`).

References
----------
.. [1] S. Mueller, M. Uchanski, K. Hedrick, ASME JDSMC 125 (2003) 607.
.. [2] Y. Bar-Shalom, X. R. Li, T. Kirubarajan, "Estimation with Applications
   to Tracking and Navigation", Wiley (2001), Sec. 6.3 (white-jerk model).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from tirefriction_ros.core.params import GRAVITY_MPS2
from tirefriction_ros.interfaces import NS_PER_S

if TYPE_CHECKING:
    from numpy.typing import NDArray

#: Spectral density of the white jerk driving the acceleration, m^2/s^5.
JERK_PSD = 4.0
#: Spectral density of the IMU bias random walk, m^2/s^5.
BIAS_PSD = 1e-6
#: Prior standard deviations of speed (m/s), acceleration (m/s^2) and IMU bias (m/s^2).
PRIOR_STD = (1.0, 2.0, 0.05)
#: Noise of a free-rolling wheel's speed as a ground-speed measurement, m/s.
WHEEL_NOISE_MPS = 0.05
#: Extra noise of the least-slipping wheel per unit of friction demand, as a share of v.
WHEEL_SLIP_PER_DEMAND = 0.05
#: Above this friction demand (|acceleration| / g) every wheel slips: the wheels stop
#: correcting the speed, and the filter integrates the IMU (or its model) alone.
WHEEL_TRUST_DEMAND = 0.15
#: Above this friction demand, with an IMU, the external speed is held back and the
#: wheels stop correcting the speed beside it. `tirefriction accuracy`, every wheel
#: braking with a 20 Hz reference, 15 seeds, shape at mu_cut 0.4 with the tone-ring
#: correction on: 0.03, 0.05 and 0.1 gave 6.8%, 6.0% and 6.3% wrong, against 10.5%
#: with the reference fused throughout.
REFERENCE_HOLD_DEMAND = 0.05
#: The longest hold, s: an ordinary braking's fit (below mu_cut) is over within it;
#: a longer braking (a long hill) takes the reference again, not an IMU drifting on.
REFERENCE_HOLD_MAX_S = 5.0


@dataclass(frozen=True)
class SpeedEstimate:
    """The filter's state at one instant.

    Attributes
    ----------
    speed_mps : float
        Ground speed, m/s.
    accel_mps2 : float
        Longitudinal acceleration, m/s^2.
    speed_std_mps : float
        Standard deviation of the speed, m/s.
    source : str
        What last corrected the speed: ``'reference'``, ``'wheels'`` or
        ``'none'``.
    """

    speed_mps: float
    accel_mps2: float
    speed_std_mps: float
    source: str


class GroundSpeedFilter:
    r"""Kalman filter of :math:`x = (v, \dot v, b)`: speed, acceleration and IMU bias.

    Parameters
    ----------
    reference_noise_mps : float
        Standard deviation of the external ground speed, m/s.
    reference_latency_s : float
        The external speed stamped t describes the ground speed at
        t - latency, s.
    imu_noise_mps2 : float
        Standard deviation of the IMU acceleration, m/s^2.
    reference_timeout_s : float
        Without an external speed for this long, the least-slipping wheel
        corrects the speed, s.

    Notes
    -----
    White-jerk process model with step :math:`\Delta t` [2]_:

    .. math::
        x_{k+1} = F x_k + w_k, \quad
        F = \begin{pmatrix} 1 & \Delta t & 0 \\ 0 & 1 & 0 \\ 0 & 0 & 1 \end{pmatrix}

    Measurements, each a scalar update :math:`z = Hx + e`:

    .. math::
        a_{imu} = \dot v + b, \qquad
        v_{ref} = v - \tau \dot v \;(\tau = \text{age of the measurement}), \qquad
        v_{wheel} = v

    Examples
    --------
    A constant speed measured by the reference converges to it:

    >>> f = GroundSpeedFilter(0.03, 0.0, 0.05, 0.5)
    >>> for i in range(201):
    ...     e = f.step(i * 10_000_000, ref_mps=20.0 if i % 5 == 0 else None, ref_age_s=0.0)
    >>> round(e.speed_mps, 2), e.speed_std_mps < 0.03
    (20.0, True)
    """

    def __init__(
        self,
        reference_noise_mps: float,
        reference_latency_s: float,
        imu_noise_mps2: float,
        reference_timeout_s: float,
    ) -> None:
        for name, value in (('reference_noise_mps', reference_noise_mps),
                            ('imu_noise_mps2', imu_noise_mps2),
                            ('reference_timeout_s', reference_timeout_s)):
            if not value > 0:
                msg = f'{name} must be positive, got {value!r}'
                raise ValueError(msg)
        self.reference_noise_mps = reference_noise_mps
        self.reference_latency_s = reference_latency_s
        self.imu_noise_mps2 = imu_noise_mps2
        self.reference_timeout_s = reference_timeout_s
        self.reset()

    def reset(self) -> None:
        """Forget the state: the next measurement initialises the speed."""
        self.x = np.zeros(3)
        self.p = np.diag(np.square(PRIOR_STD))
        self._stamp_ns: int | None = None
        self._last_ref_ns: int | None = None
        self._hold_since_ns: int | None = None
        self._initialised = False
        self.source = 'none'

    @property
    def speed_std_mps(self) -> float:
        """Standard deviation of the speed estimate, m/s."""
        return math.sqrt(max(float(self.p[0, 0]), 0.0))

    def estimate(self) -> SpeedEstimate:
        """The current state."""
        return SpeedEstimate(float(self.x[0]), float(self.x[1]), self.speed_std_mps, self.source)

    def _predict(self, dt_s: float) -> None:
        f = np.array([[1.0, dt_s, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
        # Q of white jerk q on (v, a): q [[dt^3/3, dt^2/2], [dt^2/2, dt]]; bias random walk
        q = np.zeros((3, 3))
        q[:2, :2] = JERK_PSD * np.array([[dt_s**3 / 3, dt_s**2 / 2], [dt_s**2 / 2, dt_s]])
        q[2, 2] = BIAS_PSD * dt_s
        # x = F x;  P = F P F' + Q
        self.x = f @ self.x
        self.p = f @ self.p @ f.T + q

    def _update(self, h: NDArray[np.float64], z: float, r: float) -> None:
        # K = P h' / (h P h' + r);  x += K (z - h x);  P = (I - K h) P (I - K h)' + K r K'
        s = float(h @ self.p @ h) + r
        k = (self.p @ h) / s
        self.x = self.x + k * (z - float(h @ self.x))
        i_kh = np.eye(3) - np.outer(k, h)
        # Joseph form, symmetrised: stays positive definite in floating point
        p = i_kh @ self.p @ i_kh.T + r * np.outer(k, k)
        self.p = 0.5 * (p + p.T)

    def step(
        self,
        stamp_ns: int,
        *,
        ref_mps: float | None = None,
        ref_age_s: float = 0.0,
        imu_mps2: float | None = None,
        wheel_speeds_mps: NDArray[np.float64] | None = None,
        free_rolling: bool = False,
    ) -> SpeedEstimate:
        """Advance to ``stamp_ns`` and fuse the measurements of this instant.

        Parameters
        ----------
        stamp_ns : int
            Time of this step, ns.
        ref_mps : float, optional
            A new external ground speed, m/s; None if none arrived.
        ref_age_s : float, optional
            Time from the reference's stamp to ``stamp_ns``, s; the
            configured latency is added to it.
        imu_mps2 : float, optional
            IMU forward acceleration, pitch-compensated, m/s^2.
        wheel_speeds_mps : ndarray, optional
            Circumferential wheel speeds r*omega, m/s.
        free_rolling : bool, optional
            The wheel speeds are of free-rolling wheels (their mean is the
            speed); otherwise the least-slipping one is used.

        Returns
        -------
        estimate : SpeedEstimate
            The state after this step.
        """
        if not self._initialised:
            start = self._initial_speed(ref_mps, wheel_speeds_mps)
            if start is None:
                return self.estimate()
            self.x[0] = start
            self._initialised = True
            self._stamp_ns = stamp_ns
        elif self._stamp_ns is not None and stamp_ns > self._stamp_ns:
            self._predict((stamp_ns - self._stamp_ns) / NS_PER_S)
            self._stamp_ns = stamp_ns
        imu = imu_mps2 if imu_mps2 is not None and math.isfinite(imu_mps2) else None
        if imu is not None:
            self._update(np.array([0.0, 1.0, 1.0]), imu, self.imu_noise_mps2**2)
        demand = abs(float(self.x[1])) / GRAVITY_MPS2
        held = self._holds(stamp_ns, imu is not None and demand > REFERENCE_HOLD_DEMAND)
        if ref_mps is not None and math.isfinite(ref_mps):
            if not held:
                age = ref_age_s + self.reference_latency_s
                self._update(np.array([1.0, -age, 0.0]), ref_mps, self.reference_noise_mps**2)
                self.source = 'reference'
            self._last_ref_ns = stamp_ns
        recent = (self._last_ref_ns is not None
                  and (stamp_ns - self._last_ref_ns) / NS_PER_S <= self.reference_timeout_s)
        if recent:
            usable = free_rolling or demand <= REFERENCE_HOLD_DEMAND
        else:
            usable = free_rolling or demand <= WHEEL_TRUST_DEMAND
        if wheel_speeds_mps is not None and wheel_speeds_mps.size and usable:
            z, std = self._wheel_measurement(wheel_speeds_mps, free_rolling)
            self._update(np.array([1.0, 0.0, 0.0]), z, std**2)
            if not recent:
                self.source = 'wheels'
        elif not recent and self.source == 'reference':
            self.source = 'none'
        return self.estimate()

    def _holds(self, stamp_ns: int, braking: bool) -> bool:
        """Whether the external speed is held back at this step (see the module docstring)."""
        if not braking:
            self._hold_since_ns = None
            return False
        if self._hold_since_ns is None:
            self._hold_since_ns = stamp_ns
        return (stamp_ns - self._hold_since_ns) / NS_PER_S <= REFERENCE_HOLD_MAX_S

    @staticmethod
    def _initial_speed(
        ref_mps: float | None, wheel_speeds_mps: NDArray[np.float64] | None
    ) -> float | None:
        if ref_mps is not None and math.isfinite(ref_mps):
            return ref_mps
        if wheel_speeds_mps is not None and wheel_speeds_mps.size:
            return float(np.max(wheel_speeds_mps))
        return None

    def _wheel_measurement(
        self, wheel_speeds_mps: NDArray[np.float64], free_rolling: bool
    ) -> tuple[float, float]:
        """The wheel speed that stands for the ground speed, and its noise, m/s."""
        if free_rolling:
            return float(np.mean(wheel_speeds_mps)), WHEEL_NOISE_MPS
        accel = float(self.x[1])
        # braking: every wheel turns slower than the ground, the fastest slips least
        z = float(np.max(wheel_speeds_mps) if accel <= 0 else np.min(wheel_speeds_mps))
        demand = abs(accel) / GRAVITY_MPS2
        return z, WHEEL_NOISE_MPS + WHEEL_SLIP_PER_DEMAND * demand * max(abs(z), 1.0)
