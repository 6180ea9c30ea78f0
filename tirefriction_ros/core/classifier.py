"""Road-surface classification from the slip curve below mu_cut (Sec. 4.3 of [1]_).

A larger slope at a given friction demand means a higher mu_max. Three
methods (``classifier.method``): ``paper`` maps k_cut at the configured
mu_cut to one of the calibrated surface classes by thresholds, and reports
a confidence, the posterior of the chosen class under a Gaussian model of
k_cut per class with equal priors; ``likelihood`` decides by those class
likelihoods with the event's own slope uncertainty and abstains when
unsure; ``shape``, the default, adds the curve's curvature below mu_cut
(the secant effect) to its compliance in explicit class likelihoods.

References
----------
.. [1] S. Mueller, M. Uchanski, K. Hedrick, ASME JDSMC 125 (2003) 607.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, TypeGuard

import numpy as np

from tirefriction_ros.core.errors import EstimationError

if TYPE_CHECKING:
    from collections.abc import Sequence

    from numpy.typing import ArrayLike, NDArray

    from tirefriction_ros.core.params import ClassifierParams
    from tirefriction_ros.core.regression import CurvatureFit


@dataclass(frozen=True)
class Decision:
    """A classification of one event.

    Attributes
    ----------
    surface : str or None
        Surface class; None when undecided.
    mu_max : float or None
        Estimated maximum friction coefficient; None when undecided.
    confidence : float
        Posterior probability of ``surface`` in [0, 1]; 0 when undecided.
    reason : str
        Why it is undecided, or ``'decided'``.
    """

    surface: str | None
    mu_max: float | None
    confidence: float
    reason: str = 'decided'

    @property
    def decided(self) -> bool:
        """Whether a surface was chosen."""
        return self.surface is not None


def undecided(reason: str) -> Decision:
    """Return the decision of an event that cannot be classified."""
    return Decision(None, None, 0.0, reason)


class SurfaceClassifier:
    """Threshold classifier on k_cut with Gaussian confidences.

    Parameters
    ----------
    params : ClassifierParams
        Classes, their mu_max, k statistics and the thresholds.

    Examples
    --------
    >>> from tirefriction_ros.core.classifier import SurfaceClassifier
    >>> from tirefriction_ros.core.params import ClassifierParams
    >>> c = SurfaceClassifier(ClassifierParams())
    >>> c.classify(35.0, demand=0.5).surface, c.classify(35.0, demand=0.2).reason
    ('dry', 'demand below mu_cut')
    """

    def __init__(self, params: ClassifierParams) -> None:
        self.params = params

    def posterior(self, k: float) -> NDArray[np.float64]:
        """Posterior probability of each class given ``k``, equal priors."""
        mean = np.asarray(self.params.k_mean)
        std = np.asarray(self.params.k_std)
        # log N(k; mean, std), shifted by its maximum so exp cannot underflow to 0/0;
        # floored at -700, where exp is 1e-304 (a zero weight) but not yet subnormal
        log_like = -0.5 * ((k - mean) / std) ** 2 - np.log(std)
        weights = np.exp(np.maximum(log_like - np.max(log_like), -700.0))
        return np.asarray(weights / np.sum(weights), dtype=np.float64)

    def classify(self, k: float, demand: float, k_std: float = 0.0,
                 shape: CurvatureFit | None = None) -> Decision:
        """Classify a slope ``k`` fitted up to friction demand ``demand``.

        ``k_std`` is not used by the paper's rule; `LikelihoodClassifier` uses
        it; ``shape``, the fit of the curve's bend, only `ShapeClassifier`.
        """
        del k_std, shape
        p = self.params
        if not demand >= p.mu_cut:
            return undecided('demand below mu_cut')
        if not (math.isfinite(k) and k > 0):
            return undecided('no valid slope')
        index = int(np.searchsorted(np.asarray(p.k_threshold), k, side='right'))
        confidence = float(self.posterior(k)[index])
        return Decision(p.surfaces[index], p.mu_max[index], confidence)


class LikelihoodClassifier(SurfaceClassifier):
    r"""Explicit class likelihoods of k_cut, with the event's own slope uncertainty.

    Each class c has slopes :math:`k \sim N(m_c, s_c^2)` across events, where
    :math:`s_c` (``classifier.k_std``) is the calibrated spread. An event's
    slope is also measured with its own standard deviation ``k_std``
    (`tirefriction_ros.core.regression.slip_slope_std`); an event whose fit
    is poorer than the calibration's typical one (``k_std`` above
    ``k_noise_std``) gets wider likelihoods:

    .. math::
        p(k \mid c) = N\big(k;\, m_c,\, s_c^2 + \max(0, \sigma_k^2 - \bar\sigma_k^2)\big),
        \qquad P(c \mid k) = \frac{p(k \mid c)}{\sum_j p(k \mid j)}

    with equal priors. The decision is the most probable class, and the
    event is undecided when that probability is below
    ``classifier.min_probability``: the confidence is the probability.

    Parameters
    ----------
    params : ClassifierParams
        Classes, their slope statistics and ``min_probability``.
    k_noise_std : float, optional
        The typical ``k_std`` of the calibration events, already inside
        ``k_std`` (``classifier.k_noise_std``). Default 0.

    Examples
    --------
    >>> from tirefriction_ros.core.params import ClassifierParams
    >>> c = LikelihoodClassifier(ClassifierParams(method='likelihood'))
    >>> c.classify(36.0, 0.5).surface, c.classify(27.0, 0.5).reason[:6]
    ('dry', 'unsure')
    """

    def __init__(self, params: ClassifierParams, k_noise_std: float = 0.0) -> None:
        super().__init__(params)
        self.k_noise_std = k_noise_std

    def posterior(self, k: float, k_std: float = 0.0) -> NDArray[np.float64]:
        """Posterior probability of each class given ``k`` and its std, equal priors."""
        mean = np.asarray(self.params.k_mean)
        extra = max(k_std**2 - self.k_noise_std**2, 0.0) if math.isfinite(k_std) else 0.0
        std = np.sqrt(np.square(self.params.k_std) + extra)
        log_like = -0.5 * ((k - mean) / std) ** 2 - np.log(std)
        weights = np.exp(log_like - np.max(log_like))
        return np.asarray(weights / np.sum(weights), dtype=np.float64)

    def classify(self, k: float, demand: float, k_std: float = 0.0,
                 shape: CurvatureFit | None = None) -> Decision:
        """The most probable class, or undecided when it is not probable enough."""
        del shape
        p = self.params
        if not demand >= p.mu_cut:
            return undecided('demand below mu_cut')
        if not (math.isfinite(k) and k > 0):
            return undecided('no valid slope')
        post = self.posterior(k, k_std)
        index = int(np.argmax(post))
        if post[index] < p.min_probability:
            return undecided(
                f'unsure: P({p.surfaces[index]}) = {post[index]:.2f} below '
                f'classifier.min_probability {p.min_probability:g}'
            )
        return Decision(p.surfaces[index], p.mu_max[index], float(post[index]))


def _cov(values: Sequence[float]) -> NDArray[np.float64]:
    """The 2x2 covariance of (var a, cov ab, var b)."""
    va, cab, vb = values
    return np.array([[va, cab], [cab, vb]], dtype=np.float64)


def _psd(matrix: NDArray[np.float64]) -> NDArray[np.float64]:
    """The symmetric matrix with its negative eigenvalues set to 0."""
    values, vectors = np.linalg.eigh((matrix + matrix.T) / 2)
    return np.asarray((vectors * np.maximum(values, 0.0)) @ vectors.T, dtype=np.float64)


class ShapeClassifier(LikelihoodClassifier):
    r"""Explicit class likelihoods of the slip curve's compliance and curvature below mu_cut.

    Each braking's samples up to mu_cut give :math:`\theta = (a, b)` of
    :math:`|s| = a|\mu| + b\mu^2 + \delta`
    (`tirefriction_ros.core.regression.fit_slip_curvature`), with their
    covariance :math:`\Sigma`. :math:`a` is the inverse of the tangent
    slope; :math:`b/a` grows as mu_max falls whatever the tyre's stiffness
    (the secant effect), so the pair separates the classes where the slope
    alone mixes a soft dry tyre with a stiff wet one. Each class c has
    :math:`\theta \sim N(m_c, S)` across brakings (``classifier.shape_mean``,
    ``classifier.shape_cov``, shared), and a fit poorer than the
    calibration's typical one (``classifier.shape_noise_cov``,
    :math:`\bar\Sigma`) widens the likelihoods:

    .. math::
        p(\theta \mid c) = N\big(\theta;\, m_c,\, S + [\Sigma - \bar\Sigma]_+\big),
        \qquad P(c \mid \theta) = \frac{p(\theta \mid c)}{\sum_j p(\theta \mid j)}

    with equal priors and :math:`[\cdot]_+` the positive semi-definite part.
    The event is undecided when the most probable class is below
    ``classifier.min_probability``. Without a curvature fit (a caller that
    passes only k), or without two ``shape_mean`` values per class, it
    decides as `LikelihoodClassifier`.

    Parameters
    ----------
    params : ClassifierParams
        Classes, their (a, b) statistics and ``min_probability``.

    Examples
    --------
    >>> from tirefriction_ros.core.params import ClassifierParams
    >>> from tirefriction_ros.core.regression import CurvatureFit
    >>> c = ShapeClassifier(ClassifierParams(shape_mean=(0.04, 0.02, 0.03, 0.006),
    ...                                      shape_cov=(1e-5, 0.0, 1e-5)))
    >>> wet = CurvatureFit(0.04, 0.02, (0.0, 0.0, 0.0), 80)
    >>> c.classify(25.0, 0.5, shape=wet).surface
    'lubricated'
    """

    def __init__(self, params: ClassifierParams) -> None:
        super().__init__(params, params.k_noise_std)

    def shape_posterior(self, shape: CurvatureFit) -> NDArray[np.float64]:
        """Posterior probability of each class given one braking's (a, b), equal priors."""
        p = self.params
        mean = np.asarray(p.shape_mean, dtype=np.float64).reshape(-1, 2)
        cov = _cov(p.shape_cov) + _psd(shape.covariance - _cov(p.shape_noise_cov))
        # a tiny ridge keeps a degenerate calibration solvable
        cov += np.eye(2) * 1e-12 * (1.0 + float(np.trace(cov)))
        d = shape.vector[None, :] - mean
        # log N(theta; m_c, C): the shared C makes the log-determinant cancel
        log_like = -0.5 * np.einsum('ci,ci->c', d, np.linalg.solve(cov, d.T).T)
        weights = np.exp(np.maximum(log_like - np.max(log_like), -700.0))
        return np.asarray(weights / np.sum(weights), dtype=np.float64)

    def posterior(self, k: float, k_std: float = 0.0,
                  shape: CurvatureFit | None = None) -> NDArray[np.float64]:
        """Posterior of each class: from (a, b) when given and finite, else from k."""
        if self._uses(shape):
            return self.shape_posterior(shape)
        return super().posterior(k, k_std)

    def _uses(self, shape: CurvatureFit | None) -> TypeGuard[CurvatureFit]:
        """Whether ``shape`` is a fit and the classes have curvature statistics."""
        p = self.params
        return shape is not None and shape.valid and len(p.shape_mean) == 2 * len(p.surfaces)

    def classify(self, k: float, demand: float, k_std: float = 0.0,
                 shape: CurvatureFit | None = None) -> Decision:
        """The most probable class, or undecided when it is not probable enough."""
        if not self._uses(shape):
            return super().classify(k, demand, k_std)
        p = self.params
        if not demand >= p.mu_cut:
            return undecided('demand below mu_cut')
        post = self.shape_posterior(shape)
        index = int(np.argmax(post))
        if post[index] < p.min_probability:
            return undecided(
                f'unsure: P({p.surfaces[index]}) = {post[index]:.2f} below '
                f'classifier.min_probability {p.min_probability:g}'
            )
        return Decision(p.surfaces[index], p.mu_max[index], float(post[index]))


def make_classifier(params: ClassifierParams) -> SurfaceClassifier:
    """The classifier of ``params.method``."""
    if params.method == 'shape':
        return ShapeClassifier(params)
    if params.method == 'likelihood':
        return LikelihoodClassifier(params, params.k_noise_std)
    return SurfaceClassifier(params)


@dataclass(frozen=True)
class ThresholdFit:
    """Best single threshold between two groups of slopes."""

    threshold: float
    errors: int
    n: int

    @property
    def error_rate(self) -> float:
        """Fraction misclassified."""
        return self.errors / self.n if self.n else math.nan


def best_threshold(k_low: ArrayLike, k_high: ArrayLike) -> ThresholdFit:
    """The threshold on k with the fewest errors: the paper's "perfectly calibrated" one.

    Parameters
    ----------
    k_low, k_high : array_like
        Slopes of the low-friction and the high-friction events. NaN slopes
        (no fit) count as errors whatever the threshold.

    Returns
    -------
    fit : ThresholdFit
        Among the thresholds with the fewest errors, the midpoint of the
        widest gap between neighbouring slopes.

    Raises
    ------
    ValueError
        If either group is empty.

    Examples
    --------
    >>> from tirefriction_ros.core.classifier import best_threshold
    >>> fit = best_threshold([18.0, 20.0, 27.0], [25.0, 30.0, 33.0])
    >>> fit.errors, fit.threshold
    (1, 22.5)
    """
    low = np.asarray(k_low, dtype=np.float64)
    high = np.asarray(k_high, dtype=np.float64)
    if low.size == 0 or high.size == 0:
        msg = f'both groups need slopes, got {low.size} and {high.size}'
        raise ValueError(msg)
    invalid = int(np.sum(~np.isfinite(low)) + np.sum(~np.isfinite(high)))
    low, high = low[np.isfinite(low)], high[np.isfinite(high)]
    values = np.unique(np.concatenate([low, high]))
    if values.size == 0:
        return ThresholdFit(math.nan, invalid, invalid)
    midpoints = (values[1:] + values[:-1]) / 2
    candidates = np.concatenate([[values[0] - 1.0], midpoints, [values[-1] + 1.0]])
    widths = np.concatenate([[0.0], np.diff(values), [0.0]])
    # errors(t) = #low above t + #high below t
    errors = np.sum(low[None, :] >= candidates[:, None], axis=1) + np.sum(
        high[None, :] < candidates[:, None], axis=1
    )
    best = np.flatnonzero(errors == errors.min())
    choice = best[np.argmax(widths[best])]
    return ThresholdFit(float(candidates[choice]), int(errors[choice]) + invalid,
                        low.size + high.size + invalid)


def _pooled_noise(default: float, k_std: ArrayLike | None, ok: NDArray[np.bool_]) -> float:
    """The root mean square of the events' own slope deviations, or ``default``."""
    if k_std is None:
        return default
    spread = np.asarray(k_std, dtype=np.float64)[ok]
    spread = spread[np.isfinite(spread)]
    return float(np.sqrt(np.mean(np.square(spread)))) if spread.size else default


def calibrate_classifier(
    k: ArrayLike,
    mu_max_truth: ArrayLike,
    template: ClassifierParams,
    k_std: ArrayLike | None = None,
) -> ClassifierParams:
    """Fit the class statistics and thresholds from labelled events.

    Parameters
    ----------
    k : array_like, shape (n,)
        k_cut of each event at ``template.mu_cut``; NaN for undecided events,
        which are left out.
    mu_max_truth : array_like, shape (n,)
        True mu_max of each event.
    template : ClassifierParams
        Gives the classes and their nominal mu_max; each event joins the
        class whose nominal mu_max is nearest its truth.
    k_std : array_like, shape (n,), optional
        Each event's slope standard deviation; their RMS becomes
        ``k_noise_std``. Default: keep the template's.

    Returns
    -------
    params : ClassifierParams
        ``mu_max`` becomes each class's mean truth, ``k_mean`` and ``k_std``
        its slope statistics, and each threshold the best one between
        neighbouring classes (`best_threshold`).

    Raises
    ------
    EstimationError
        If a class has fewer than 2 events with a slope.
    """
    slopes = np.asarray(k, dtype=np.float64)
    truth = np.asarray(mu_max_truth, dtype=np.float64)
    if slopes.shape != truth.shape:
        msg = f'k and mu_max_truth differ in shape: {slopes.shape} and {truth.shape}'
        raise ValueError(msg)
    nominal = np.asarray(template.mu_max)
    label = np.argmin(np.abs(truth[:, None] - nominal[None, :]), axis=1)
    ok = np.isfinite(slopes)
    groups: list[NDArray[np.float64]] = []
    mu_max: list[float] = []
    for index, name in enumerate(template.surfaces):
        members = ok & (label == index)
        if members.sum() < 2:
            msg = (
                f'calibration needs at least 2 decided events of surface {name!r}, '
                f'got {int(members.sum())}'
            )
            raise EstimationError(msg)
        groups.append(slopes[members])
        mu_max.append(float(np.mean(truth[members])))
    medians = [float(np.median(g)) for g in groups]
    means = [float(np.mean(g)) for g in groups]
    if any(b <= a for values in (medians, means) for a, b in itertools.pairwise(values)):
        msg = (
            'calibration found slopes that do not rise with mu_max; medians by class: '
            f'{[round(m, 2) for m in medians]!r}, means {[round(m, 2) for m in means]!r}'
        )
        raise EstimationError(msg)
    thresholds = [best_threshold(lo, hi).threshold for lo, hi in itertools.pairwise(groups)]
    noise = _pooled_noise(template.k_noise_std, k_std, ok)
    return dataclasses.replace(
        template,
        mu_max=tuple(mu_max),
        k_mean=tuple(float(np.mean(g)) for g in groups),
        k_std=tuple(max(float(np.std(g, ddof=1)), 1e-3) for g in groups),
        k_threshold=tuple(sorted(thresholds)),
        k_noise_std=noise,
    )



def calibrate_unlabelled(
    k: ArrayLike,
    template: ClassifierParams,
    k_std: ArrayLike | None = None,
    *,
    iterations: int = 200,
) -> ClassifierParams:
    r"""Learn the classes from unlabelled slopes: a Gaussian mixture fitted by EM.

    A vehicle's ordinary brakings on mixed, unknown surfaces give slopes
    from several classes at once. A mixture of ``len(template.surfaces)``
    Gaussians, fitted by expectation-maximisation, finds them; the class of
    the lowest mean is the first surface (slopes rise with mu_max).

    Parameters
    ----------
    k : array_like, shape (n,)
        k_cut of each braking at ``template.mu_cut``; NaN ones are left out.
    template : ClassifierParams
        Gives the classes and their nominal mu_max, which the mixture cannot
        learn and keeps.
    k_std : array_like, shape (n,), optional
        Each slope's standard deviation; their RMS becomes ``k_noise_std``.
    iterations : int, optional
        EM iterations. Default 200.

    Returns
    -------
    params : ClassifierParams
        ``k_mean`` and ``k_std`` of the components, and each threshold where
        neighbouring weighted components are equally likely.

    Raises
    ------
    EstimationError
        If there are fewer than 4 slopes per class, or the components merge.

    Notes
    -----
    E step, responsibilities; M step, weighted moments:

    .. math::
        r_{ic} = \frac{w_c N(k_i; m_c, s_c^2)}{\sum_j w_j N(k_i; m_j, s_j^2)}, \qquad
        m_c = \frac{\sum_i r_{ic} k_i}{\sum_i r_{ic}}, \quad
        s_c^2 = \frac{\sum_i r_{ic} (k_i - m_c)^2}{\sum_i r_{ic}}

    Examples
    --------
    >>> import numpy as np
    >>> from tirefriction_ros.core.params import ClassifierParams
    >>> rng = np.random.default_rng(0)
    >>> k = np.concatenate([rng.normal(22, 2, 40), rng.normal(33, 3, 60)])
    >>> p = calibrate_unlabelled(k, ClassifierParams())
    >>> [round(m) for m in p.k_mean], 25 < p.k_threshold[0] < 28
    ([22, 33], True)
    """
    slopes = np.asarray(k, dtype=np.float64)
    ok = np.isfinite(slopes)
    x = slopes[ok]
    n_class = len(template.surfaces)
    if x.size < 4 * n_class:
        msg = f'unlabelled calibration needs at least {4 * n_class} slopes, got {x.size}'
        raise EstimationError(msg)
    # start from the quantiles: one component per equal share of the sorted slopes
    mean = np.quantile(x, (np.arange(n_class) + 0.5) / n_class)
    std = np.full(n_class, float(np.std(x)) / n_class)
    weight = np.full(n_class, 1.0 / n_class)
    floor = 1e-3 * float(np.std(x)) + 1e-9
    for _ in range(iterations):
        # E step, in logs so that far tails cannot underflow to 0/0
        log_p = (np.log(weight) - np.log(std) - 0.5 * ((x[:, None] - mean) / std) ** 2)
        log_p -= log_p.max(axis=1, keepdims=True)
        r = np.exp(log_p)
        r /= r.sum(axis=1, keepdims=True)
        # M step
        total = r.sum(axis=0)
        if np.any(total < 2.0):
            msg = 'unlabelled calibration: a class lost its slopes; the surfaces do not separate'
            raise EstimationError(msg)
        weight = total / x.size
        mean = (r * x[:, None]).sum(axis=0) / total
        std = np.maximum(np.sqrt((r * (x[:, None] - mean) ** 2).sum(axis=0) / total), floor)
    order = np.argsort(mean)
    mean, std, weight = mean[order], std[order], weight[order]
    thresholds = []
    for a, b in itertools.pairwise(range(n_class)):
        grid = np.linspace(mean[a], mean[b], 2001)
        # log w_a N_a - log w_b N_b changes sign at the boundary
        diff = (np.log(weight[a] / std[a]) - 0.5 * ((grid - mean[a]) / std[a]) ** 2
                - np.log(weight[b] / std[b]) + 0.5 * ((grid - mean[b]) / std[b]) ** 2)
        crossing = np.flatnonzero(np.diff(np.sign(diff)) != 0)
        thresholds.append(float(grid[crossing[0]]) if crossing.size else
                          float((mean[a] + mean[b]) / 2))
    noise = _pooled_noise(template.k_noise_std, k_std, ok)
    return dataclasses.replace(
        template,
        k_mean=tuple(float(m) for m in mean),
        k_std=tuple(float(s) for s in std),
        k_threshold=tuple(thresholds),
        k_noise_std=noise,
    )


def _shape_arrays(
    shape: Sequence[CurvatureFit | None], n: int
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """(a, b) and (var a, cov ab, var b) of each event, and which are usable."""
    if len(shape) != n:
        msg = f'shape must hold one fit per event ({n}), got {len(shape)}'
        raise ValueError(msg)
    nan3 = (math.nan, math.nan, math.nan)
    vectors = np.array([(f.compliance, f.curvature) if f is not None else (math.nan,) * 2
                        for f in shape], dtype=np.float64).reshape(n, 2)
    covs = np.array([f.cov if f is not None else nan3 for f in shape],
                    dtype=np.float64).reshape(n, 3)
    ok = np.all(np.isfinite(vectors), axis=1) & np.all(np.isfinite(covs), axis=1)
    return vectors, covs, ok


def _as_triple(cov: NDArray[np.float64]) -> tuple[float, float, float]:
    return float(cov[0, 0]), float(cov[0, 1]), float(cov[1, 1])


def calibrate_shape(
    shape: Sequence[CurvatureFit | None],
    label: ArrayLike,
    template: ClassifierParams,
) -> ClassifierParams:
    """The (a, b) statistics of method 'shape' from labelled events.

    Parameters
    ----------
    shape : sequence of CurvatureFit or None, length n
        Each event's fit at ``template.mu_cut``; None or a non-finite fit
        for an event without one, which is left out.
    label : array_like of int, shape (n,)
        Each event's class index.
    template : ClassifierParams
        Gives the classes.

    Returns
    -------
    params : ClassifierParams
        ``shape_mean`` the class means, ``shape_cov`` the pooled within-class
        covariance and ``shape_noise_cov`` the mean of the events' own
        covariances.

    Raises
    ------
    EstimationError
        If a class has fewer than 2 events with a fit.
    """
    classes = np.asarray(label, dtype=np.int64)
    vectors, covs, ok = _shape_arrays(shape, classes.size)
    means = []
    scatter = np.zeros((2, 2))
    for index, name in enumerate(template.surfaces):
        members = vectors[ok & (classes == index)]
        if members.shape[0] < 2:
            msg = (
                f'calibration needs at least 2 events of surface {name!r} with a curvature '
                f'fit, got {members.shape[0]}'
            )
            raise EstimationError(msg)
        mean = members.mean(axis=0)
        means.append(mean)
        scatter += (members - mean).T @ (members - mean)
    # S = sum_c sum_i (theta_i - m_c)(theta_i - m_c)' / (n - C)   (pooled covariance)
    pooled = scatter / max(int(ok.sum()) - len(means), 1)
    return dataclasses.replace(
        template,
        shape_mean=tuple(float(v) for m in means for v in m),
        shape_cov=_as_triple(pooled),
        shape_noise_cov=tuple(float(v) for v in covs[ok].mean(axis=0)),
    )


def calibrate_shape_unlabelled(
    shape: Sequence[CurvatureFit | None],
    template: ClassifierParams,
    *,
    iterations: int = 300,
) -> ClassifierParams:
    r"""The (a, b) statistics of method 'shape' from unlabelled events: a mixture fitted by EM.

    A mixture of ``len(template.surfaces)`` Gaussians with one shared
    covariance, fitted by expectation-maximisation to the events' (a, b).
    The components start from the curvature that the compliance does not
    explain (the residual of a line of b on a, split at its quantiles), so
    that they part by :math:`b/a`, that is by mu_max, and not along the
    stiffness that spreads :math:`a` within every class. They are ordered by
    the compliance they predict at mu_cut, :math:`a + b\,\mu_{cut}`, falling:
    the least compliant is the grippiest road (slopes rise with mu_max); that
    order holds where the curvature is too noisy to tell.

    Parameters
    ----------
    shape : sequence of CurvatureFit or None
        Each event's fit at ``template.mu_cut``; None or non-finite fits are
        left out.
    template : ClassifierParams
        Gives the classes.
    iterations : int, optional
        EM iterations. Default 300.

    Returns
    -------
    params : ClassifierParams
        ``shape_mean``, ``shape_cov`` and ``shape_noise_cov`` as
        `calibrate_shape` gives them.

    Raises
    ------
    EstimationError
        If there are fewer than 4 fits per class, or a component loses its events.

    Notes
    -----
    E step, responsibilities; M step, weighted moments with a shared covariance:

    .. math::
        r_{ic} = \frac{w_c N(\theta_i; m_c, S)}{\sum_j w_j N(\theta_i; m_j, S)}, \qquad
        m_c = \frac{\sum_i r_{ic}\theta_i}{\sum_i r_{ic}}, \quad
        S = \frac{1}{n}\sum_{i,c} r_{ic}(\theta_i - m_c)(\theta_i - m_c)^T
    """
    vectors, covs, ok = _shape_arrays(shape, len(shape))
    x = vectors[ok]
    n_class = len(template.surfaces)
    if x.shape[0] < 4 * n_class:
        msg = (f'unlabelled calibration needs at least {4 * n_class} curvature fits, '
               f'got {x.shape[0]}')
        raise EstimationError(msg)
    # start from the curvature the compliance does not explain: the residual of b on a
    # splits by b/a, that is by mu_max, and not by the stiffness that spreads a in every class
    line = np.polynomial.polynomial.polyfit(x[:, 0], x[:, 1], 1)
    residual = x[:, 1] - np.polynomial.polynomial.polyval(x[:, 0], line)
    edges = np.quantile(-residual, np.linspace(0.0, 1.0, n_class + 1))
    share = np.clip(np.searchsorted(edges[1:-1], -residual, side='right'), 0, n_class - 1)
    r = np.eye(n_class)[share]
    for _ in range(iterations):
        # M step
        total = r.sum(axis=0)
        if np.any(total < 2.0):
            msg = 'unlabelled calibration: a class lost its events; the surfaces do not separate'
            raise EstimationError(msg)
        weight = total / x.shape[0]
        mean = (r.T @ x) / total[:, None]
        scatter = np.zeros((2, 2))
        for c in range(n_class):
            d = x - mean[c]
            scatter += (r[:, c, None] * d).T @ d
        cov = scatter / x.shape[0] + np.eye(2) * 1e-12 * (1.0 + float(np.trace(scatter)))
        # E step, in logs so that far tails cannot underflow to 0/0
        d = x[:, None, :] - mean[None, :, :]
        # (theta - m)' S^-1 (theta - m), by a solve rather than an inverse
        solved = np.linalg.solve(cov, d.reshape(-1, 2).T).T.reshape(d.shape)
        maha = np.einsum('nci,nci->nc', d, solved)
        log_p = np.log(weight)[None, :] - 0.5 * maha
        log_p -= log_p.max(axis=1, keepdims=True)
        r = np.exp(log_p)
        r /= r.sum(axis=1, keepdims=True)
    # the compliance predicted at mu_cut, a + b mu_cut, falls as mu_max rises (k rises)
    order = np.argsort(-(mean @ np.array([1.0, template.mu_cut])))
    return dataclasses.replace(
        template,
        shape_mean=tuple(float(v) for m in mean[order] for v in m),
        shape_cov=_as_triple(cov),
        shape_noise_cov=tuple(float(v) for v in covs[ok].mean(axis=0)),
    )
