r"""The rolling radius from the IMU: the parameter on which the slope depends most.

The vehicle acceleration of Eq. (11) of [1]_ is the free-rolling reference
wheels' rate times the rolling radius, :math:`\dot u_x = r\,\dot\omega_{ref}`,
so an error in :math:`r` scales the force, mu and the slope k_cut alike
(`tirefriction calibrate --sensitivity`: 12% for 10%). An accelerometer
measures the same acceleration without the radius. Its specific force reads
:math:`f_x = \dot u_x\cos\theta_y - g\sin\theta_y` on the body pitched by the
braking (`tirefriction_ros.core.observer.imu_to_acceleration`); in the steady
state of the load model of Eq. (9) the pitch is
:math:`\theta_y = -h\,m\,\dot u_x / K_\theta`, with the pitch stiffness
:math:`K_\theta = 2(c_f l_f^2 + c_r l_r^2)`, so to first order

.. math::
    f_x = \left(1 + \frac{g\,h\,m}{K_\theta}\right) r\,\dot\omega_{ref} + b

with :math:`b` the accelerometer's bias. Each recording gives one least-squares
fit of :math:`r` and :math:`b` over its samples; the recordings' median is the
estimate, and their spread its doubt.

References
----------
.. [1] S. Mueller, M. Uchanski, K. Hedrick, ASME JDSMC 125 (2003) 607.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from tirefriction_ros.core.acceleration import derivative_taps
from tirefriction_ros.core.params import GRAVITY_MPS2
from tirefriction_ros.interfaces import NS_PER_S

if TYPE_CHECKING:
    from collections.abc import Sequence

    from numpy.typing import ArrayLike

    from tirefriction_ros.core.params import EstimatorConfig, VehicleParams
    from tirefriction_ros.core.recording import VehicleRecording

#: Samples of the Savitzky-Golay differentiator of the wheels' speed and the IMU's integral.
WINDOW = 41
#: Least spread of the reference wheels' rate over a recording for its fit to count, rad/s^2:
#: a constant speed says nothing of the radius.
MIN_RATE_SPREAD_RADPS2 = 1.0


def pitch_gain(vehicle: VehicleParams) -> float:
    r"""The factor :math:`1 + g h m / K_\theta` by which a braking's pitch scales the IMU.

    Examples
    --------
    >>> from tirefriction_ros.core.params import VehicleParams
    >>> round(pitch_gain(VehicleParams()), 4)
    1.0354
    """
    stiffness = 2.0 * (vehicle.front_spring_npm * vehicle.cg_to_front_m**2
                       + vehicle.rear_spring_npm * vehicle.cg_to_rear_m**2)
    return 1.0 + GRAVITY_MPS2 * vehicle.cg_height_m * vehicle.mass_kg / stiffness


def recording_radius(
    stamps_s: ArrayLike, reference_radps: ArrayLike, imu_stamps_s: ArrayLike,
    imu_accel_mps2: ArrayLike, vehicle: VehicleParams, window: int = WINDOW,
) -> float:
    r"""The rolling radius of one recording, m; NaN when it cannot tell.

    Parameters
    ----------
    stamps_s : array_like, shape (n,)
        Wheel-speed times, s, uniformly spaced.
    reference_radps : array_like, shape (n,)
        Mean speed of the free-rolling reference wheels, rad/s.
    imu_stamps_s, imu_accel_mps2 : array_like, shape (m,)
        The IMU's forward specific force and its times.
    vehicle : VehicleParams
        For the pitch of the load model (`pitch_gain`).
    window : int, optional
        Length of the smoothing and differentiating filters, samples; odd.

    Returns
    -------
    float
        :math:`r` of the fit :math:`f_x = G r \dot\omega_{ref} + b` (module
        docstring) over the samples a whole window from either end; NaN with
        fewer than three windows of samples, no IMU, or a rate that hardly
        changes (`MIN_RATE_SPREAD_RADPS2`).

    Examples
    --------
    A car of radius 0.3 m braking at a steady 3 m/s^2, seen by a biased IMU:

    >>> import numpy as np
    >>> from tirefriction_ros.core.params import VehicleParams
    >>> v = VehicleParams()
    >>> t = np.arange(400) * 0.01
    >>> accel = np.where(t < 1.0, 0.0, -3.0)
    >>> speed = 20.0 + np.cumsum(accel) * 0.01
    >>> imu = pitch_gain(v) * accel + 0.05
    >>> round(recording_radius(t, speed / 0.3, t, imu, v), 3)
    0.3
    """
    t = np.asarray(stamps_s, dtype=np.float64)
    omega = np.asarray(reference_radps, dtype=np.float64)
    imu_t = np.asarray(imu_stamps_s, dtype=np.float64)
    imu = np.asarray(imu_accel_mps2, dtype=np.float64)
    if t.size < 3 * window or imu.size < 2:
        return math.nan
    dt = float(np.median(np.diff(t)))
    # the IMU's integral through the same differentiator as the wheels: one filter for both,
    # so a force that is G r times the wheels' rate stays so, sample by sample; its numpy
    # taps (scipy.signal costs seconds of start-up in evaluate), whole windows only
    taps = derivative_taps(window, 2)[::-1] / dt
    integral = np.cumsum(np.interp(t, imu_t, imu)) * dt
    inner = slice(window - window // 2, t.size - window - window // 2)
    rate = np.convolve(omega, taps, mode='valid')[inner]
    force = np.convolve(integral, taps, mode='valid')[inner]
    if float(np.ptp(rate)) < MIN_RATE_SPREAD_RADPS2:
        return math.nan
    design = np.column_stack([rate, np.ones(rate.size)])
    (slope, _), *_ = np.linalg.lstsq(design, force, rcond=None)
    return float(slope) / pitch_gain(vehicle)


def reference_radius(recording: VehicleRecording, config: EstimatorConfig) -> float:
    """`recording_radius` of the free-rolling reference wheels of ``config``; NaN without any.

    ``recording``'s wheels are in the order of ``config.wheels.names``.
    """
    names = config.wheels.names
    reference = [names.index(w) for w in config.wheels.reference]
    if not reference:
        return math.nan
    return recording_radius(
        recording.wheel_stamps_ns / NS_PER_S, recording.omega_radps[:, reference].mean(axis=1),
        recording.imu_stamps_ns / NS_PER_S, recording.imu_accel_mps2, config.vehicle)


@dataclass(frozen=True)
class RadiusEstimate:
    """The rolling radius over several recordings.

    Attributes
    ----------
    radius_m : float
        The median of the recordings' radii; NaN if none could tell.
    std_m : float
        Its standard error, from the recordings' spread (their median
        absolute deviation); NaN with fewer than two.
    recordings : int
        Recordings that gave a radius.
    """

    radius_m: float
    std_m: float
    recordings: int


def combine_radii(radii: Sequence[float]) -> RadiusEstimate:
    """The median of the finite ``radii`` and its standard error.

    Examples
    --------
    >>> e = combine_radii([0.31, 0.312, 0.309, float('nan'), 0.311])
    >>> round(e.radius_m, 4), e.recordings
    (0.3105, 4)
    """
    r = np.asarray([x for x in radii if math.isfinite(x)], dtype=np.float64)
    if r.size == 0:
        return RadiusEstimate(math.nan, math.nan, 0)
    median = float(np.median(r))
    if r.size < 2:
        return RadiusEstimate(median, math.nan, 1)
    # the median's standard error: 1.253 sigma / sqrt(n), sigma from the MAD
    sigma = 1.4826 * float(np.median(np.abs(r - median)))
    return RadiusEstimate(median, 1.2533 * sigma / math.sqrt(r.size), int(r.size))

