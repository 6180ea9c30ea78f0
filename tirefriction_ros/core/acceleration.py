"""Differentiating filters for wheel speeds: the acceleration of Eq. (11) of [1]_.

The paper obtains the vehicle acceleration from numerically differentiated
wheel speeds. Raw differences amplify the tooth-timing noise of ABS sensors;
a Savitzky-Golay differentiator fits a local polynomial instead and is the
least-squares optimal FIR differentiator for a polynomial signal in white
noise.

References
----------
.. [1] S. Mueller, M. Uchanski, K. Hedrick, ASME JDSMC 125 (2003) 607.
"""

from __future__ import annotations

from collections import deque
from typing import TYPE_CHECKING

import numpy as np
from scipy.signal import savgol_coeffs, savgol_filter

if TYPE_CHECKING:
    from numpy.typing import ArrayLike, NDArray


def _check_window(window: int, polyorder: int) -> None:
    if window < 3 or window % 2 == 0:
        msg = f'window must be an odd integer >= 3, got {window!r}'
        raise ValueError(msg)
    if not 1 <= polyorder < window:
        msg = f'polyorder must lie in [1, window), got {polyorder!r}'
        raise ValueError(msg)


def differentiate(
    x: ArrayLike, dt_s: float, window: int = 11, polyorder: int = 2
) -> NDArray[np.float64]:
    r"""Time derivative of uniformly sampled signals by a Savitzky-Golay filter.

    Parameters
    ----------
    x : array_like, shape (n,) or (n, m)
        Samples along axis 0, for example wheel speeds in rad/s.
    dt_s : float
        Sample spacing, s.
    window : int, optional
        Filter length in samples; odd. Default is 11.
    polyorder : int, optional
        Order of the local polynomial. Default is 2.

    Returns
    -------
    dxdt : ndarray, same shape as `x`
        Derivative in units of `x` per second. The ends use a polynomial fit
        to the first and last windows.

    Raises
    ------
    ValueError
        If `dt_s` is not positive, the window is even or shorter than 3, or
        there are fewer samples than `window`.

    Notes
    -----
    The derivative at sample :math:`n` is
    :math:`\dot x_n = \frac{1}{\Delta t}\sum_{j=-h}^{h} c_j x_{n+j}`,
    with :math:`c_j` the first-derivative Savitzky-Golay coefficients.
    `StreamingDifferentiator` gives the same values sample by sample.

    Examples
    --------
    >>> import numpy as np
    >>> from tirefriction_ros.core.acceleration import differentiate
    >>> t = np.arange(50) * 0.01
    >>> np.allclose(differentiate(3.0 * t + 1.0, 0.01), 3.0)
    True
    """
    _check_window(window, polyorder)
    if not dt_s > 0:
        msg = f'dt_s must be positive, got {dt_s!r}'
        raise ValueError(msg)
    data = np.asarray(x, dtype=np.float64)
    if data.shape[0] < window:
        msg = f'x needs at least window={window} samples, got {data.shape[0]}'
        raise ValueError(msg)
    rates: NDArray[np.float64] = savgol_filter(
        data, window, polyorder, deriv=1, delta=dt_s, axis=0, mode='interp'
    )
    return rates


class StreamingDifferentiator:
    r"""Savitzky-Golay derivative of a sample stream, delayed by half a window.

    Each call to `push` adds one sample. Once `window` samples are held, it
    returns the derivative at the middle sample of the window, so the output
    lags the input by ``(window - 1) // 2`` samples. The sample spacing is
    taken from the stamps in the window, so slow clock drift is followed.

    Parameters
    ----------
    window : int, optional
        Filter length in samples; odd. Default is 11.
    polyorder : int, optional
        Order of the local polynomial. Default is 2.

    Notes
    -----
    In the interior of a uniformly sampled record the output equals
    `differentiate` to rounding.
    """

    def __init__(self, window: int = 11, polyorder: int = 2) -> None:
        _check_window(window, polyorder)
        self.window = window
        self.half = (window - 1) // 2
        # savgol_coeffs returns taps ready for convolution, i.e. reversed in time
        self._taps = savgol_coeffs(window, polyorder, deriv=1, use='dot')
        self._stamps: deque[float] = deque(maxlen=window)
        self._values: deque[NDArray[np.float64]] = deque(maxlen=window)

    def reset(self) -> None:
        """Forget every sample, for example after a gap."""
        self._stamps.clear()
        self._values.clear()

    def push(self, stamp_s: float, value: ArrayLike) -> NDArray[np.float64] | None:
        """Add one sample; return the derivative at the window's middle, or None."""
        self._stamps.append(float(stamp_s))
        self._values.append(np.asarray(value, dtype=np.float64))
        if len(self._stamps) < self.window:
            return None
        dt_s = (self._stamps[-1] - self._stamps[0]) / (self.window - 1)
        if not dt_s > 0:
            return None
        # xdot = sum_j c_j x_{n+j} / dt
        return np.asarray(self._taps @ np.stack(self._values) / dt_s, dtype=np.float64)
