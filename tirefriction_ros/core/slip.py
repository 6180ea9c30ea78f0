"""Longitudinal wheel slip and the velocity reference (Eq. 4 of [1]_).

References
----------
.. [1] S. Mueller, M. Uchanski, K. Hedrick, "Estimation of the Maximum
   Tire-Road Friction Coefficient", ASME J. Dyn. Sys. Meas. Control 125
   (2003) 607-617.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from collections.abc import Sequence

    from numpy.typing import ArrayLike, NDArray


def slip(omega_r_mps: ArrayLike, v_mps: ArrayLike) -> NDArray[np.float64]:
    r"""Longitudinal slip of a wheel, Eq. (4) of [1]_.

    Parameters
    ----------
    omega_r_mps : array_like
        Circumferential wheel speed :math:`r\omega`, m/s. ``r`` is the
        effective rolling radius of the free-rolling wheel.
    v_mps : array_like
        Longitudinal speed of the wheel centre, m/s. Broadcasts against
        `omega_r_mps`.

    Returns
    -------
    s : ndarray
        Slip, dimensionless: negative when braking, -1 for a locked wheel,
        positive when driving and +1 for a wheel spinning at standstill. It is
        0 where both speeds are 0.

    Raises
    ------
    ValueError
        If a speed is negative.

    Notes
    -----
    .. math:: s = \frac{r\omega - v}{\max(r\omega, v)}

    Normalising by the larger speed bounds the slip to [-1, 1] in both
    braking and traction.

    References
    ----------
    .. [1] S. Mueller, M. Uchanski, K. Hedrick, ASME JDSMC 125 (2003) 607.

    Examples
    --------
    >>> from tirefriction_ros.core.slip import slip
    >>> float(slip(20.0, 20.0)), float(slip(0.0, 20.0)), float(slip(19.0, 20.0))
    (0.0, -1.0, -0.05)
    """
    wheel = np.asarray(omega_r_mps, dtype=np.float64)
    ground = np.asarray(v_mps, dtype=np.float64)
    if (wheel < 0).any() or (ground < 0).any():
        msg = f'speeds must be non-negative, got omega_r_mps={omega_r_mps!r}, v_mps={v_mps!r}'
        raise ValueError(msg)
    denominator = np.maximum(wheel, ground)
    # guard 0/0 at standstill: a wheel that does not move and is not moved has no slip
    safe = np.where(denominator > 0.0, denominator, 1.0)
    return np.where(denominator > 0.0, (wheel - ground) / safe, 0.0)


def reference_speed(
    omega_radps: ArrayLike, radius_m: ArrayLike, reference: Sequence[int]
) -> NDArray[np.float64]:
    r"""Ground speed from the free-rolling wheels, the velocity reference of Sec. 4.1.1.

    Parameters
    ----------
    omega_radps : array_like, shape (..., n_wheels)
        Wheel angular speeds, rad/s.
    radius_m : array_like, shape (n_wheels,) or scalar
        Effective rolling radius of each wheel, m.
    reference : sequence of int
        Columns of the free-rolling wheels.

    Returns
    -------
    v : ndarray, shape (...)
        Mean circumferential speed :math:`\bar{r\omega}` of the reference
        wheels, m/s.

    Examples
    --------
    >>> import numpy as np
    >>> from tirefriction_ros.core.slip import reference_speed
    >>> float(reference_speed(np.array([50.0, 50.0, 60.0, 62.0]), 0.5, [2, 3]))
    30.5
    """
    if len(reference) == 0:
        msg = f'reference must name at least one wheel, got {reference!r}'
        raise ValueError(msg)
    columns = list(reference)
    omega = np.asarray(omega_radps, dtype=np.float64)[..., columns]
    radius = np.asarray(radius_m, dtype=np.float64)
    return np.asarray(np.mean(omega * (radius if radius.ndim == 0 else radius[columns]), axis=-1))
