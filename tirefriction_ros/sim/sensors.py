"""Sensor models: ABS tooth wheels, IMU and load ripple.

ABS sensors see tooth edges, not speed. A wheel speed sample is the angle
between the first and last edge seen in a sample period over the time
between them, with the nominal tooth pitch assumed. Tooth-spacing errors of
the tone ring and the timer's quantisation are what make it noisy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy.signal import lfilter

from tirefriction_ros.sim.errors import ScenarioError

if TYPE_CHECKING:
    from numpy.typing import NDArray


@dataclass(frozen=True)
class ToothWheel:
    """A tone ring with its manufacturing errors.

    Attributes
    ----------
    teeth : int
        Teeth per revolution.
    spacing_error_rad : ndarray, shape (teeth,)
        Angle error of each tooth edge, rad.
    """

    teeth: int
    spacing_error_rad: NDArray[np.float64]

    @classmethod
    def random(cls, teeth: int, spacing_error: float, rng: np.random.Generator) -> ToothWheel:
        """A ring whose edge errors have std ``spacing_error`` times the pitch."""
        if teeth < 4:
            msg = f'teeth must be at least 4, got {teeth!r}'
            raise ScenarioError(msg)
        pitch = 2 * math.pi / teeth
        return cls(teeth, rng.normal(0.0, spacing_error * pitch, teeth))

    @property
    def pitch_rad(self) -> float:
        """Nominal angle between edges, rad."""
        return 2 * math.pi / self.teeth


def edge_times(
    t_s: NDArray[np.float64], angle_rad: NDArray[np.float64], ring: ToothWheel,
    timer_resolution_s: float,
) -> NDArray[np.float64]:
    """Times at which the tooth edges pass the sensor, quantised by the timer.

    Parameters
    ----------
    t_s : ndarray, shape (n,)
        Simulation time, s.
    angle_rad : ndarray, shape (n,)
        Wheel angle at those times, non-decreasing, rad.
    ring : ToothWheel
        The tone ring.
    timer_resolution_s : float
        Resolution of the capture timer, s; 0 for none.

    Returns
    -------
    times : ndarray
        Edge times, s, rising.
    """
    first = math.ceil(angle_rad[0] / ring.pitch_rad)
    last = math.floor(angle_rad[-1] / ring.pitch_rad)
    index = np.arange(first, last + 1)
    edges = index * ring.pitch_rad + ring.spacing_error_rad[index % ring.teeth]
    inside = (edges >= angle_rad[0]) & (edges <= angle_rad[-1])
    times = np.interp(edges[inside], angle_rad, t_s)
    if timer_resolution_s > 0:
        times = np.floor(times / timer_resolution_s) * timer_resolution_s
    return np.sort(times)


def abs_wheel_speed(
    edges_s: NDArray[np.float64], sample_times_s: NDArray[np.float64], pitch_rad: float
) -> NDArray[np.float64]:
    """Wheel speed as an ABS controller computes it from edge times, rad/s.

    At each sample time the speed is the angle from the first to the last
    edge of the past period over the time between them. With fewer than two
    edges in the period, the last two edges seen are used; and once no edge
    has come for longer than that interval the speed is bounded by one pitch
    over the time since the last edge, so a locked wheel reads towards 0.

    Parameters
    ----------
    edges_s : ndarray
        Edge times, s, rising.
    sample_times_s : ndarray, shape (n,)
        Sample times, s, rising.
    pitch_rad : float
        Nominal tooth pitch, rad.

    Returns
    -------
    omega : ndarray, shape (n,)
        Speed, rad/s; 0 before two edges have been seen.
    """
    out = np.zeros(sample_times_s.shape)
    if edges_s.size < 2:
        return out
    upto = np.searchsorted(edges_s, sample_times_s, side='right')
    first_period = np.median(np.diff(sample_times_s))
    period = np.diff(sample_times_s, prepend=sample_times_s[0] - first_period)
    start = np.searchsorted(edges_s, sample_times_s - period, side='right')
    many = upto - start >= 2
    lo, hi = start[many], upto[many] - 1
    # N pitches from the first to the last edge of the period over the time between them
    out[many] = (hi - lo) * pitch_rad / (edges_s[hi] - edges_s[lo])
    few = ~many & (upto >= 2)
    last = upto[few] - 1
    span = edges_s[last] - edges_s[last - 1]
    since = sample_times_s[few] - edges_s[last]
    out[few] = pitch_rad / np.maximum(span, since)
    return out


def hermite_angle(
    t_s: NDArray[np.float64], angle_rad: NDArray[np.float64],
    omega_radps: NDArray[np.float64], factor: int,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    r"""A wheel's angle on a grid ``factor`` times finer, from its angle and speed.

    Parameters
    ----------
    t_s : ndarray, shape (n,)
        Times of the coarse grid, s, rising.
    angle_rad, omega_radps : ndarray, shape (n,)
        Angle, rad, and its rate, rad/s, at those times.
    factor : int
        Fine points per coarse interval, at least 1.

    Returns
    -------
    t_fine, angle_fine : ndarray, shape (factor (n - 1) + 1,)
        The fine grid, s, and the angle on it, rad; equal to the input at the
        coarse points.

    Notes
    -----
    The cubic Hermite interpolant on :math:`u = (t - t_k)/h \in [0, 1)`,

    .. math::
        \theta(u) = (2u^3 - 3u^2 + 1)\theta_k + (u^3 - 2u^2 + u)h\omega_k
                    + (-2u^3 + 3u^2)\theta_{k+1} + (u^3 - u^2)h\omega_{k+1},

    matches the angle and the speed at both ends. With the trapezoidal angle
    step of the integrator, the secant is the mean of the end slopes, so the
    interpolant is monotone for non-negative speeds (Fritsch-Carlson).
    """
    if factor < 1:
        msg = f'factor must be at least 1, got {factor!r}'
        raise ValueError(msg)
    if factor == 1 or t_s.size < 2:
        return t_s, angle_rad
    u = np.arange(factor) / factor
    h = np.diff(t_s)[:, None]
    u2, u3 = u * u, u * u * u
    fine = ((2 * u3 - 3 * u2 + 1) * angle_rad[:-1, None]
            + (u3 - 2 * u2 + u) * h * omega_radps[:-1, None]
            + (-2 * u3 + 3 * u2) * angle_rad[1:, None]
            + (u3 - u2) * h * omega_radps[1:, None])
    t_fine = t_s[:-1, None] + u * h
    return (np.append(t_fine.ravel(), t_s[-1]), np.append(fine.ravel(), angle_rad[-1]))


def band_limited_noise(
    n: int, dt_s: float, std: float, corner_hz: float, rng: np.random.Generator
) -> NDArray[np.float64]:
    """First-order low-pass filtered white noise with standard deviation ``std``."""
    if std == 0 or n == 0:
        return np.zeros(n)
    alpha = math.exp(-2 * math.pi * corner_hz * dt_s)
    white = rng.normal(0.0, 1.0, n + 1)
    # x_k = alpha x_{k-1} + sqrt(1 - alpha^2) w_k keeps unit variance; x_{-1} ~ N(0, 1)
    # is an independent draw, so the output starts in steady state
    out, _ = lfilter([math.sqrt(1 - alpha**2)], [1.0, -alpha], white[1:], zi=[alpha * white[0]])
    return np.asarray(std * out, dtype=np.float64)
