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

from typing import TYPE_CHECKING

import numpy as np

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
    # imported here: scipy.signal takes seconds to import, and only the batch form needs it
    from scipy.signal import savgol_filter

    rates: NDArray[np.float64] = savgol_filter(
        data, window, polyorder, deriv=1, delta=dt_s, axis=0, mode='interp'
    )
    return rates


def derivative_taps(window: int, polyorder: int) -> NDArray[np.float64]:
    """Savitzky-Golay first-derivative taps for unit spacing, oldest sample first.

    Examples
    --------
    >>> derivative_taps(5, 1).round(3).tolist()
    [-0.2, -0.1, 0.0, 0.1, 0.2]
    """
    _check_window(window, polyorder)
    return savgol_taps(window, polyorder, 1)


def savgol_taps(window: int, polyorder: int, deriv: int) -> NDArray[np.float64]:
    """Savitzky-Golay taps of derivative ``deriv`` at the middle sample, unit spacing.

    The minimum-norm least-squares solution of ``sum_j c_j x_j**k = [k == deriv]``
    for ``k = 0..polyorder`` over the window positions ``x_j`` centred on the
    middle sample, as ``scipy.signal.savgol_coeffs(window, polyorder, deriv,
    use='dot')`` computes it, in numpy (scipy.signal costs seconds of start-up).
    ``deriv`` is 0 (the smoothed value) or 1 here.

    Examples
    --------
    >>> savgol_taps(5, 2, 0).round(3).tolist()
    [-0.086, 0.343, 0.486, 0.343, -0.086]
    """
    if deriv not in (0, 1) or not 0 <= deriv <= polyorder < window:
        msg = f'need deriv in (0, 1) and deriv <= polyorder < window, got {deriv}, ' \
              f'{polyorder}, {window}'
        raise ValueError(msg)
    x = np.arange(window, dtype=np.float64) - window // 2
    powers = x[np.newaxis, :] ** np.arange(polyorder + 1)[:, np.newaxis]
    target = np.zeros(polyorder + 1)
    target[deriv] = 1.0
    taps: NDArray[np.float64] = np.asarray(np.linalg.lstsq(powers, target, rcond=None)[0],
                                           dtype=np.float64)
    return taps


def matched_taps(window: int, polyorder: int) -> NDArray[np.float64]:
    r"""Weights of a window's samples that filter a signal as the differentiator filters a rate.

    With derivative taps :math:`c_j` (oldest first, unit spacing, `derivative_taps`),
    :math:`\sum_j c_j = 0` turns the derivative into a weighted mean of the
    rates between neighbouring samples,

    .. math::
        \dot x = \sum_{j=0}^{W-1} c_j \frac{x_j}{\Delta t}
                = \sum_{j=0}^{W-2} w_j \frac{x_{j+1} - x_j}{\Delta t},
        \qquad w_j = -\sum_{i \le j} c_i, \qquad \sum_j w_j = 1,

    the rate between samples :math:`j` and :math:`j+1` weighted by
    :math:`w_j`. So the deceleration of Eq. (10-11) of [1]_, and with it mu,
    is the true one averaged over the window with these weights. The weights
    of whole samples, :math:`(w_{j-1} + w_j)/2` (:math:`w_{-1} = w_{W-1} = 0`),
    average another signal (the slip of Eq. 4) the same way, about the same
    middle sample, so that the pair (mu, s) of a point sees one filter.

    Parameters
    ----------
    window : int
        Filter length in samples; odd, at least 3.
    polyorder : int
        Order of the local polynomial, in [1, window).

    Returns
    -------
    taps : ndarray, shape (window,)
        Non-negative for polyorder 1 and 2, summing to 1, symmetric about the middle.

    Raises
    ------
    ValueError
        If ``window`` or ``polyorder`` is out of range.

    Examples
    --------
    >>> matched_taps(5, 2).round(4).tolist()
    [0.1, 0.25, 0.3, 0.25, 0.1]
    >>> round(float(matched_taps(41, 2).sum()), 12)
    1.0
    """
    _check_window(window, polyorder)
    increments = -np.cumsum(derivative_taps(window, polyorder))[:-1]
    taps = np.convolve(increments, [0.5, 0.5])
    return np.asarray(taps / taps.sum(), dtype=np.float64)


class StreamingSmoother:
    """Weighted mean of a sample stream over a window, at its middle sample.

    The ring buffer of `StreamingDifferentiator`, without stamps: each
    `push` returns ``taps @ window`` once ``len(taps)`` samples are held,
    the product the batch path forms for each window.

    Parameters
    ----------
    taps : array_like, shape (window,)
        Weights, oldest sample first.

    Examples
    --------
    >>> m = StreamingSmoother([0.25, 0.5, 0.25])
    >>> [m.push([x]) for x in (1.0, 2.0)]
    [None, None]
    >>> m.push([4.0]).tolist()
    [2.25]
    """

    def __init__(self, taps: ArrayLike) -> None:
        self._taps = np.array(taps, dtype=np.float64)
        self.window = self._taps.size
        self._ring = _Ring(self.window)

    def reset(self) -> None:
        """Forget every sample, for example after a gap."""
        self._ring.reset()

    def push(self, value: ArrayLike) -> NDArray[np.float64] | None:
        """Add one sample; return the weighted mean of the last window, or None."""
        if not self._ring.push(0.0, np.asarray(value, dtype=np.float64)):
            return None
        mean: NDArray[np.float64] = self._taps @ self._ring.values()
        return mean


class _Ring:
    """The last ``window`` samples of a stream and their stamps, each one contiguous slice.

    Every sample is written twice, at ``i`` and ``i + window``, in a buffer
    allocated once (again only if the samples' shape changes), so the last
    ``window`` are always rows ``next .. next + window - 1``, oldest first.
    """

    def __init__(self, window: int) -> None:
        self.window = window
        self._stamps = np.zeros(2 * window)
        self._values: NDArray[np.float64] | None = None
        self._next = 0
        self._held = 0

    def reset(self) -> None:
        """Forget every sample."""
        self._next = 0
        self._held = 0

    def push(self, stamp_s: float, row: NDArray[np.float64]) -> bool:
        """Add one sample; return whether ``window`` samples are held."""
        w = self.window
        if self._values is None or self._values.shape[1:] != row.shape:
            self._values = np.zeros((2 * w, *row.shape))
            self._held = 0
        i = self._next
        self._stamps[i] = self._stamps[i + w] = stamp_s
        self._values[i] = self._values[i + w] = row
        self._next = (i + 1) % w
        self._held = min(self._held + 1, w)
        return self._held == w

    def stamps(self) -> NDArray[np.float64]:
        """The last window's stamps, oldest first."""
        return self._stamps[self._next:self._next + self.window]

    def values(self) -> NDArray[np.float64]:
        """The last window's samples, oldest first."""
        assert self._values is not None
        return self._values[self._next:self._next + self.window]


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
    The samples live in a ring buffer allocated once, and the taps are
    computed once: a sample costs one write and one dot product of
    ``window`` taps, with no allocation but the result. Every sample is
    written twice, at ``i`` and ``i + window``, so the last ``window``
    samples are always one contiguous slice, oldest first.

    In the interior of a uniformly sampled record the output equals
    `differentiate` (and `scipy.signal.savgol_filter` with ``deriv=1``) to
    rounding.

    Examples
    --------
    >>> d = StreamingDifferentiator(window=5)
    >>> [d.push(0.01 * i, [2.0 * 0.01 * i]) for i in range(4)]
    [None, None, None, None]
    >>> d.push(0.04, [0.08]).round(9).tolist()
    [2.0]
    """

    def __init__(self, window: int = 11, polyorder: int = 2) -> None:
        _check_window(window, polyorder)
        self.window = window
        self.half = (window - 1) // 2
        self._taps = derivative_taps(window, polyorder)
        self._ring = _Ring(window)

    def reset(self) -> None:
        """Forget every sample, for example after a gap."""
        self._ring.reset()

    def push(self, stamp_s: float, value: ArrayLike) -> NDArray[np.float64] | None:
        """Add one sample; return the derivative at the window's middle, or None."""
        w = self.window
        if not self._ring.push(stamp_s, np.asarray(value, dtype=np.float64)):
            return None
        stamps = self._ring.stamps()
        dt_s = (stamps[w - 1] - stamps[0]) / (w - 1)
        if not dt_s > 0:
            return None
        # xdot = sum_j c_j x_{n+j} / dt
        rates: NDArray[np.float64] = self._taps @ self._ring.values() / dt_s
        return rates
