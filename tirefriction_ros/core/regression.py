"""Slip-curve regressions: the linear slope fit (Eq. 6-7) and the nonlinear fit (Eq. 5).

References
----------
.. [1] S. Mueller, M. Uchanski, K. Hedrick, "Estimation of the Maximum
   Tire-Road Friction Coefficient", ASME JDSMC 125 (2003) 607-617.
.. [2] F. Gustafsson, "Slip-based tire-road friction estimation",
   Automatica 33 (1997) 1087-1099.
.. [3] U. Kiencke, A. Daiss, "Estimation of tyre friction for enhanced
   ABS-systems", Proc. AVEC (1994).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from collections.abc import Sequence

    from numpy.typing import ArrayLike, NDArray


@dataclass(frozen=True)
class SlopeFit:
    """A fit of s = mu/k + delta.

    Attributes
    ----------
    k : float
        Slip slope, dimensionless (mu per unit slip); NaN if undefined.
    delta : float
        Slip offset from radius mismatch, dimensionless.
    n : int
        Number of (mu, s) pairs used.
    mu_cut : float
        Largest abs(mu) among those pairs: the friction demand.
    """

    k: float
    delta: float
    n: int
    mu_cut: float

    @property
    def valid(self) -> bool:
        """Whether the slope is finite and positive."""
        return math.isfinite(self.k) and self.k > 0


def _slope_from_theta(inverse_k: float) -> float:
    # guard: a flat or reversed fit has no meaningful slope
    return 1.0 / inverse_k if inverse_k > 0 else math.nan


def fit_slip_slope(mu: ArrayLike, s: ArrayLike, mu_cut: float | None = None) -> SlopeFit:
    r"""Batch least-squares slip slope, Eq. (6)-(7) of [1]_.

    Parameters
    ----------
    mu : array_like, shape (n,)
        Friction coefficients, negative when braking.
    s : array_like, shape (n,)
        Slips at the same instants.
    mu_cut : float, optional
        If given, use only the samples before abs(mu) first exceeds it, as
        the paper defines :math:`k_{cut}`. Default is all samples.

    Returns
    -------
    fit : SlopeFit
        ``k`` is NaN when fewer than 2 samples remain or mu does not vary.

    Raises
    ------
    ValueError
        If `mu` and `s` differ in length or hold NaN.

    Notes
    -----
    Slip is the regressand so that its noise stays out of the regressor
    ([2]_):

    .. math::
        s_i = \frac{1}{k}\mu_i + \delta, \qquad
        (1/k, \delta) = \arg\min \sum_i \left(s_i - \frac{\mu_i}{k} - \delta\right)^2

    Examples
    --------
    >>> import numpy as np
    >>> from tirefriction_ros.core.regression import fit_slip_slope
    >>> mu = -np.linspace(0.0, 0.5, 20)
    >>> fit = fit_slip_slope(mu, mu / 25.0 + 0.002)
    >>> round(fit.k, 6), round(fit.delta, 6)
    (25.0, 0.002)
    """
    m = np.asarray(mu, dtype=np.float64)
    y = np.asarray(s, dtype=np.float64)
    if m.shape != y.shape or m.ndim != 1:
        msg = f'mu and s must be 1-D of one length, got shapes {m.shape} and {y.shape}'
        raise ValueError(msg)
    if np.isnan(m).any() or np.isnan(y).any():
        msg = 'mu and s must not hold NaN'
        raise ValueError(msg)
    if mu_cut is not None:
        exceeded = np.flatnonzero(np.abs(m) > mu_cut)
        stop = exceeded[0] if exceeded.size else m.size
        m, y = m[:stop], y[:stop]
    demand = float(np.max(np.abs(m))) if m.size else 0.0
    if m.size < 2 or np.ptp(m) == 0.0:
        return SlopeFit(math.nan, math.nan, int(m.size), demand)
    phi = np.column_stack([m, np.ones_like(m)])
    theta = np.linalg.lstsq(phi, y, rcond=None)[0]
    return SlopeFit(_slope_from_theta(float(theta[0])), float(theta[1]), int(m.size), demand)


def slip_slope_std(mu: ArrayLike, s: ArrayLike, lag: int) -> float:
    r"""Standard deviation of the slope k of Eq. (6), with noisy and correlated samples.

    The residual of :math:`s = \mu/k + \delta` holds the slip noise and,
    because mu is measured rather than known, :math:`1/k` times the noise of
    the regressor mu. Both are smoothed by the differentiator behind the
    force, so neighbouring residuals are correlated; the sandwich
    (Newey-West) covariance with Bartlett weights over ``lag`` samples counts
    that, where the textbook :math:`\sigma^2 (\Phi^T\Phi)^{-1}` would treat
    every sample as new information.

    Parameters
    ----------
    mu, s : array_like, shape (n,)
        The samples of the fit (the ones before abs(mu) first exceeded mu_cut).
    lag : int
        Correlation length of the residuals, samples (the differentiator window).

    Returns
    -------
    k_std : float
        Standard deviation of k, from that of :math:`\theta_1 = 1/k` by the
        delta method, :math:`\sigma_k = \sigma_{\theta_1}/\theta_1^2`; NaN
        when there is no slope.

    Notes
    -----
    .. math::
        \operatorname{cov}\theta = (\Phi^T\Phi)^{-1}
            \Big(\sum_{|j| \le L} w_j \sum_i \varphi_i e_i e_{i+j} \varphi_{i+j}^T\Big)
            (\Phi^T\Phi)^{-1}, \qquad w_j = 1 - \frac{|j|}{L + 1}

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> mu = -np.linspace(0.05, 0.4, 300)
    >>> s = mu / 30.0 + rng.normal(0.0, 1e-4, 300)
    >>> 0.0 < slip_slope_std(mu, s, 1) < 0.5
    True
    """
    m = np.asarray(mu, dtype=np.float64)
    y = np.asarray(s, dtype=np.float64)
    if m.shape != y.shape or m.ndim != 1:
        msg = f'mu and s must be 1-D of one length, got shapes {m.shape} and {y.shape}'
        raise ValueError(msg)
    if lag < 0:
        msg = f'lag must be >= 0, got {lag!r}'
        raise ValueError(msg)
    if m.size < 3 or np.ptp(m) == 0.0:
        return math.nan
    phi = np.column_stack([m, np.ones_like(m)])
    theta = np.linalg.lstsq(phi, y, rcond=None)[0]
    if not theta[0] > 0:
        return math.nan
    e = y - phi @ theta
    scores = phi * e[:, None]
    # meat = sum_j w_j sum_i g_i g_{i+j}'   (Bartlett weights, symmetric in j)
    meat = scores.T @ scores
    for j in range(1, min(lag, m.size - 1) + 1):
        w = 1.0 - j / (lag + 1.0)
        cross = scores[:-j].T @ scores[j:]
        meat += w * (cross + cross.T)
    bread = phi.T @ phi
    # cov = B^-1 M B^-1, by two solves rather than an inverse
    cov = np.linalg.solve(bread, np.linalg.solve(bread, meat).T)
    var_theta1 = max(float(cov[0, 0]), 0.0)
    return math.sqrt(var_theta1) / float(theta[0]) ** 2


class RecursiveSlipSlope:
    r"""Recursive least squares of s = mu/k + delta, Eq. (7) of [1]_ with forgetting.

    Parameters
    ----------
    forgetting : float, optional
        Forgetting factor :math:`\lambda \in (0, 1]`. With 1 (the default)
        every sample weighs the same and the estimate equals the batch fit
        `fit_slip_slope` up to the prior :math:`P_0`.
    initial_covariance : float, optional
        :math:`P_0 = p_0 I`; large means a weak prior. Default is 1e6.

    Notes
    -----
    With regressor :math:`\varphi = [\mu, 1]^T` and
    :math:`\theta = [1/k, \delta]^T`,

    .. math::
        K = \frac{P\varphi}{\lambda + \varphi^T P \varphi}, \quad
        \theta \leftarrow \theta + K (s - \varphi^T\theta), \quad
        P \leftarrow (P - K\varphi^T P)/\lambda
    """

    def __init__(self, forgetting: float = 1.0, initial_covariance: float = 1e6) -> None:
        if not 0.0 < forgetting <= 1.0:
            msg = f'forgetting must lie in (0, 1], got {forgetting!r}'
            raise ValueError(msg)
        if not initial_covariance > 0:
            msg = f'initial_covariance must be positive, got {initial_covariance!r}'
            raise ValueError(msg)
        self.forgetting = forgetting
        self.initial_covariance = initial_covariance
        self.reset()

    def reset(self) -> None:
        """Forget all samples."""
        p0 = self.initial_covariance
        # 2x2 algebra in plain floats: numpy's per-call overhead dominates at this size
        self._theta = [0.0, 0.0]
        self._p = [p0, 0.0, p0]  # P11, P12 (= P21), P22
        self.n = 0
        self.demand = 0.0
        self._mu_min = math.inf
        self._mu_max = -math.inf

    @property
    def theta(self) -> NDArray[np.float64]:
        r"""Parameter estimate :math:`[1/k, \delta]`."""
        return np.array(self._theta)

    @property
    def covariance(self) -> NDArray[np.float64]:
        """Covariance P, symmetric by construction."""
        p11, p12, p22 = self._p
        return np.array([[p11, p12], [p12, p22]])

    def update(self, mu: float, s: float) -> None:
        """Add one (mu, s) pair."""
        lam = self.forgetting
        p11, p12, p22 = self._p
        # P phi with phi = [mu, 1]
        g1 = p11 * mu + p12
        g2 = p12 * mu + p22
        # K = P phi / (lam + phi' P phi)
        denominator = lam + mu * g1 + g2
        k1, k2 = g1 / denominator, g2 / denominator
        # theta = theta + K (s - phi' theta)
        error = s - (self._theta[0] * mu + self._theta[1])
        self._theta = [self._theta[0] + k1 * error, self._theta[1] + k2 * error]
        # P = (P - K phi' P) / lam; storing one off-diagonal keeps P exactly symmetric
        self._p = [(p11 - k1 * g1) / lam, (p12 - k1 * g2) / lam, (p22 - k2 * g2) / lam]
        self.n += 1
        self.demand = max(self.demand, abs(mu))
        self._mu_min = min(self._mu_min, mu)
        self._mu_max = max(self._mu_max, mu)

    def estimate(self) -> SlopeFit:
        """Return the current fit; ``k`` is NaN until mu has varied."""
        if self.n < 2 or self._mu_max <= self._mu_min:
            return SlopeFit(math.nan, math.nan, self.n, self.demand)
        return SlopeFit(
            _slope_from_theta(self._theta[0]), self._theta[1], self.n, self.demand
        )


@dataclass(frozen=True)
class KCutCurve:
    """The slope fitted as the friction demand grows: k_cut versus mu_cut (Fig. 9 of [1]_).

    Attributes
    ----------
    mu_cut : ndarray, shape (m,)
        Friction demand at each new record of abs(mu), rising.
    k : ndarray, shape (m,)
        k_cut fitted from the samples up to that demand.
    delta : ndarray, shape (m,)
        delta_cut at the same points.
    n : ndarray of int, shape (m,)
        Samples behind each fit.
    """

    mu_cut: NDArray[np.float64]
    k: NDArray[np.float64]
    delta: NDArray[np.float64]
    n: NDArray[np.int64]

    @classmethod
    def from_fits(cls, fits: Sequence[SlopeFit]) -> KCutCurve:
        """Build the curve from fits recorded at rising demand."""
        return cls(
            np.array([f.mu_cut for f in fits], dtype=np.float64),
            np.array([f.k for f in fits], dtype=np.float64),
            np.array([f.delta for f in fits], dtype=np.float64),
            np.array([f.n for f in fits], dtype=np.int64),
        )

    def fit_at(self, mu_cut: float) -> SlopeFit:
        """The fit of all samples before abs(mu) first exceeded ``mu_cut``.

        Its ``mu_cut`` is the demand those samples reached; ``k`` is NaN if
        the curve starts above ``mu_cut``.
        """
        index = int(np.searchsorted(self.mu_cut, mu_cut, side='right')) - 1
        if index < 0:
            return SlopeFit(math.nan, math.nan, 0, 0.0)
        return SlopeFit(float(self.k[index]), float(self.delta[index]), int(self.n[index]),
                        float(self.mu_cut[index]))


def kiencke_dai_curve(s: ArrayLike, k0: float, c1: float, c2: float) -> NDArray[np.float64]:
    r"""Rational slip curve of Kiencke and Daiss, Eq. (5) of [1]_.

    Notes
    -----
    .. math:: \mu(s) = \frac{k_0 s}{c_1 s^2 + c_2 s + 1}

    Examples
    --------
    >>> from tirefriction_ros.core.regression import kiencke_dai_curve
    >>> float(kiencke_dai_curve(0.0, 30.0, 100.0, 0.0))
    0.0
    """
    x = np.asarray(s, dtype=np.float64)
    return k0 * x / (c1 * x**2 + c2 * x + 1.0)


@dataclass(frozen=True)
class KienckeDaiFit:
    """Result of `fit_kiencke_dai`: shape parameters and the peak of the fitted curve."""

    c1: float
    c2: float
    mu_max: float
    slip_at_peak: float


def fit_kiencke_dai(mu: ArrayLike, s: ArrayLike, k0: float) -> KienckeDaiFit:
    r"""Least-squares fit of Eq. (5) of [1]_ with the initial slope ``k0`` fixed.

    Parameters
    ----------
    mu : array_like, shape (n,)
        Friction coefficients, negative when braking.
    s : array_like, shape (n,)
        Slips.
    k0 : float
        Slope of the curve at zero slip, held fixed as in the paper.

    Returns
    -------
    fit : KienckeDaiFit
        ``mu_max`` is the largest abs(mu) of the fitted curve over braking
        slips [-1, 0], at ``slip_at_peak``; NaN when the fitted denominator
        vanishes there (a pole: the fit is degenerate).

    Raises
    ------
    ValueError
        If fewer than 3 samples are given or `k0` is not positive.

    Notes
    -----
    Multiplying Eq. (5) out makes it linear in :math:`c_1, c_2`,

    .. math:: c_1 \mu s^2 + c_2 \mu s = k_0 s - \mu,

    which is solved by least squares. Fitted to low-demand data, the peak
    lands just beyond the most extreme sample, so mu_max is underestimated
    unless the demand exceeds about 0.5 (Sec. 2.2, Fig. 4 of [1]_).

    Examples
    --------
    Data from the curve itself give back its parameters and peak:

    >>> import numpy as np
    >>> from tirefriction_ros.core.regression import fit_kiencke_dai, kiencke_dai_curve
    >>> s = -np.linspace(0.0, 0.3, 50)
    >>> fit = fit_kiencke_dai(kiencke_dai_curve(s, 30.0, 400.0, 10.0), s, 30.0)
    >>> round(fit.c1, 6), round(fit.c2, 6), round(fit.mu_max, 4)
    (400.0, 10.0, 1.0)
    """
    m = np.asarray(mu, dtype=np.float64)
    x = np.asarray(s, dtype=np.float64)
    if m.size < 3 or m.shape != x.shape:
        msg = f'need at least 3 (mu, s) pairs of one shape, got {m.shape} and {x.shape}'
        raise ValueError(msg)
    if not k0 > 0:
        msg = f'k0 must be positive, got {k0!r}'
        raise ValueError(msg)
    design = np.column_stack([m * x**2, m * x])
    c1, c2 = (float(v) for v in np.linalg.lstsq(design, k0 * x - m, rcond=None)[0])
    grid = np.linspace(-1.0, 0.0, 4001)
    if np.any(c1 * grid**2 + c2 * grid + 1.0 <= 0.0):
        return KienckeDaiFit(c1, c2, math.nan, math.nan)
    curve = np.abs(kiencke_dai_curve(grid, k0, c1, c2))
    peak = int(np.argmax(curve))
    return KienckeDaiFit(c1, c2, float(curve[peak]), float(grid[peak]))


@dataclass(frozen=True)
class CurvatureFit:
    r"""A fit of :math:`|s| = a|\mu| + b\mu^2 + \delta`: the slip curve's bend below mu_cut.

    Attributes
    ----------
    compliance : float
        :math:`a`, slip per unit mu at zero demand: the inverse of the
        tangent slope k_0.
    curvature : float
        :math:`b`, the secant effect: :math:`b/a` grows as mu_max falls.
    cov : tuple of float
        Covariance of :math:`(a, b)` as (var a, cov ab, var b), with the
        regressor noise and the correlation of neighbouring samples.
    n : int
        Samples behind the fit.
    """

    compliance: float
    curvature: float
    cov: tuple[float, float, float]
    n: int

    @property
    def valid(self) -> bool:
        """Whether both coefficients and their covariance are finite."""
        return all(math.isfinite(v) for v in (self.compliance, self.curvature, *self.cov))

    @property
    def vector(self) -> NDArray[np.float64]:
        """:math:`(a, b)`."""
        return np.array([self.compliance, self.curvature])

    @property
    def covariance(self) -> NDArray[np.float64]:
        """The 2x2 covariance of :math:`(a, b)`."""
        va, cab, vb = self.cov
        return np.array([[va, cab], [cab, vb]])


#: The fit of too few samples.
NO_CURVATURE = CurvatureFit(math.nan, math.nan, (math.nan, math.nan, math.nan), 0)


def secant_curvature(mu_max: ArrayLike, mu_cut: float) -> NDArray[np.float64]:
    r"""The relative curvature b/a of the brush model's slip curve (Eq. 8) below mu_cut.

    `fit_slip_curvature` of the noise-free brush curve

    .. math::
        \mu = \mu_{max}\big(1 - (1 - \sigma)^3\big), \qquad
        |s| \propto 3\mu_{max}\sigma, \quad 0 \le \sigma \le 1,

    for each ``mu_max``, with mu spread evenly over [0, mu_cut] as a crescendo
    braking spreads it. To first order b/a = 1/(3 mu_max), the secant effect;
    the higher terms widen the gap between surfaces as mu_cut nears mu_max.
    The stiffness cancels, so the ratio between surfaces is the tyre's own
    whatever its stiffness.

    Parameters
    ----------
    mu_max : array_like, shape (c,)
        Each surface's maximum friction coefficient, positive.
    mu_cut : float
        The fit's upper friction demand, positive; a surface with mu_max at
        or below it is fitted up to just below its mu_max.

    Returns
    -------
    ndarray, shape (c,)
        b/a of each surface, 1/mu units.

    Raises
    ------
    ValueError
        If a mu_max or mu_cut is not positive.

    Examples
    --------
    >>> [round(float(v), 3) for v in secant_curvature([0.6, 1.0], 0.01)]
    [0.563, 0.336]
    >>> r = secant_curvature([0.6, 1.0], 0.4)
    >>> round(float(r[0] / r[1]), 2)
    2.68
    """
    peaks = np.asarray(mu_max, dtype=np.float64).ravel()
    if not (mu_cut > 0 and np.all(peaks > 0)):
        msg = f'mu_max and mu_cut must be positive, got {peaks.tolist()!r} and {mu_cut!r}'
        raise ValueError(msg)
    out = np.empty(peaks.size)
    for i, peak in enumerate(peaks):
        mu = np.linspace(0.0, min(mu_cut, 0.999 * peak), 400)
        sigma = 1.0 - np.cbrt(1.0 - mu / peak)
        fit = fit_slip_curvature(-mu, -3.0 * peak * sigma, 0)
        out[i] = fit.curvature / fit.compliance
    return out


def _sandwich(phi: NDArray[np.float64], e: NDArray[np.float64], lag: int) -> NDArray[np.float64]:
    """Newey-West covariance of least-squares coefficients, Bartlett weights over ``lag``."""
    scores = phi * e[:, None]
    # meat = sum_j w_j sum_i g_i g_{i+j}'   (Bartlett weights, symmetric in j)
    meat = scores.T @ scores
    for j in range(1, min(lag, e.size - 1) + 1):
        w = 1.0 - j / (lag + 1.0)
        cross = scores[:-j].T @ scores[j:]
        meat += w * (cross + cross.T)
    bread = phi.T @ phi
    # cov = B^-1 M B^-1, by two solves rather than an inverse
    cov = np.linalg.solve(bread, np.linalg.solve(bread, meat).T)
    return np.asarray((cov + cov.T) / 2, dtype=np.float64)


def fit_slip_curvature(mu: ArrayLike, s: ArrayLike, lag: int) -> CurvatureFit:
    r"""Least squares of the slip curve to second order in mu, below mu_cut.

    Eq. (6) of [1]_ keeps the first term of the slip curve's expansion; the
    second carries mu_max. Every shape of the form
    :math:`\mu = \mu_{max} f(k_0 s / \mu_{max})` (the brush model of Eq. 8,
    the Magic Formula, a scaled Burckhardt curve) inverts to

    .. math::
        |s| = \frac{|\mu|}{k_0} + \frac{c_f}{k_0\,\mu_{max}}\mu^2 + O(\mu^3),
        \qquad \frac{b}{a} = \frac{c_f}{\mu_{max}},

    with :math:`c_f = 1/3` for the brush model: the curvature relative to
    the compliance does not depend on the tyre's stiffness, only on mu_max
    (the secant effect of Sec. 3.1).

    Parameters
    ----------
    mu, s : array_like, shape (n,)
        The samples of the fit (the ones before abs(mu) first exceeded mu_cut).
    lag : int
        Correlation length of the residuals, samples (the differentiator window).

    Returns
    -------
    fit : CurvatureFit
        `NO_CURVATURE` when there are fewer than 4 samples or mu does not vary.

    Raises
    ------
    ValueError
        If `mu` and `s` differ in shape, or `lag` is negative.

    Examples
    --------
    >>> import numpy as np
    >>> mu = -np.linspace(0.0, 0.4, 100)
    >>> fit = fit_slip_curvature(mu, -(np.abs(mu) / 30 + mu**2 / 90) + 0.002, 1)
    >>> round(1 / fit.compliance, 6), round(fit.curvature / fit.compliance, 6)
    (30.0, 0.333333)
    """
    m = np.abs(np.asarray(mu, dtype=np.float64))
    y = -np.asarray(s, dtype=np.float64)
    if m.shape != y.shape or m.ndim != 1:
        msg = f'mu and s must be 1-D of one length, got shapes {m.shape} and {y.shape}'
        raise ValueError(msg)
    if lag < 0:
        msg = f'lag must be >= 0, got {lag!r}'
        raise ValueError(msg)
    if m.size < 4 or np.ptp(m) == 0.0:
        return NO_CURVATURE
    # |s| = a |mu| + b mu^2 + delta    (Eq. 6 with the second-order term)
    phi = np.column_stack([m, m**2, np.ones_like(m)])
    theta, _, rank, _ = np.linalg.lstsq(phi, y, rcond=None)
    if rank < 3:
        return NO_CURVATURE
    cov = _sandwich(phi, y - phi @ theta, lag)
    return CurvatureFit(float(theta[0]), float(theta[1]),
                        (float(cov[0, 0]), float(cov[0, 1]), float(cov[1, 1])), int(m.size))
