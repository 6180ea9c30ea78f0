"""Road-surface classification from the slip curve below mu_cut (Sec. 4.3 of [1]_).

A larger slope at a given friction demand means a higher mu_max. Three
methods (``classifier.method``): ``paper`` maps k_cut at the configured
mu_cut to one of the calibrated surface classes by thresholds, and reports
a confidence, the posterior of the chosen class under a Gaussian model of
k_cut per class with equal priors; ``likelihood`` decides by those class
likelihoods with the event's own slope uncertainty and abstains when
unsure; ``shape``, the default, adds the curve's curvature below mu_cut
(the secant effect) to log k_cut in explicit class likelihoods with
calibrated priors, keeps the curvature only where it helps the calibration
events, and abstains on at most a set share of them.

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
from tirefriction_ros.core.regression import secant_curvature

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
    >>> c.classify(36.0, 0.5).surface, c.classify(25.0, 0.5).reason[:6]
    ('dry', 'unsure')
    """

    def __init__(self, params: ClassifierParams, k_noise_std: float = 0.0) -> None:
        super().__init__(params)
        self.k_noise_std = k_noise_std

    def _k_log_likelihood(self, k: float, k_std: float) -> NDArray[np.float64]:
        """The log N(k; m_c, s_c^2 + extra) of each class, up to a shared constant."""
        mean = np.asarray(self.params.k_mean)
        extra = max(k_std**2 - self.k_noise_std**2, 0.0) if math.isfinite(k_std) else 0.0
        std = np.sqrt(np.square(self.params.k_std) + extra)
        return np.asarray(-0.5 * ((k - mean) / std) ** 2 - np.log(std), dtype=np.float64)

    def posterior(self, k: float, k_std: float = 0.0) -> NDArray[np.float64]:
        """Posterior probability of each class given ``k`` and its std, equal priors."""
        log_like = self._k_log_likelihood(k, k_std)
        weights = np.exp(log_like - np.max(log_like))
        return np.asarray(weights / np.sum(weights), dtype=np.float64)

    def log_prior(self) -> NDArray[np.float64]:
        """Log prior probability of each class: equal."""
        n = len(self.params.surfaces)
        return np.full(n, -math.log(n))

    def log_likelihood(self, k: float, k_std: float = 0.0,
                       shape: CurvatureFit | None = None) -> NDArray[np.float64]:
        """Log-likelihood of each class given the event, up to a shared constant (max 0).

        ``posterior`` is its softmax with `log_prior`; `decide_pooled` adds
        the log-likelihoods of several events of one road.
        """
        del shape
        return _shifted(self._k_log_likelihood(k, k_std))

    def decide(self, post: NDArray[np.float64], note: str = '') -> Decision:
        """The most probable class of ``post``, or undecided when it is not probable enough."""
        p = self.params
        index = int(np.argmax(post))
        if post[index] < p.min_probability:
            return undecided(
                f'unsure: P({p.surfaces[index]}) = {post[index]:.2f} below '
                f'classifier.min_probability {p.min_probability:g}{note}'
            )
        return Decision(p.surfaces[index], p.mu_max[index], float(post[index]))

    def pooled_posterior(self, log_likelihoods: Sequence[ArrayLike]) -> NDArray[np.float64]:
        r"""Posterior of each class given several events of one road.

        The events are taken as independent given the class:
        :math:`P(c \mid \theta_1, \ldots) \propto \pi_c \prod_i p(\theta_i \mid c)`,
        with the classifier's prior :math:`\pi` (`log_prior`).
        """
        total = self.log_prior() + np.sum(np.asarray(log_likelihoods, dtype=np.float64), axis=0)
        return np.asarray(np.exp(_normalised(total)), dtype=np.float64)

    def decide_pooled(self, log_likelihoods: Sequence[ArrayLike], note: str = '') -> Decision:
        """Decide from the log-likelihoods of several events of one road (`pooled_posterior`).

        Examples
        --------
        Two events that each lean to ``lubricated`` make it surer than either:

        >>> from tirefriction_ros.core.params import ClassifierParams
        >>> c = LikelihoodClassifier(ClassifierParams(method='likelihood'))
        >>> one = c.log_likelihood(24.0)
        >>> alone, both = c.classify(24.0, 0.5), c.decide_pooled([one, one])
        >>> round(alone.confidence, 3), round(both.confidence, 3)
        (0.753, 0.903)
        """
        return self.decide(self.pooled_posterior(log_likelihoods), note)

    def classify(self, k: float, demand: float, k_std: float = 0.0,
                 shape: CurvatureFit | None = None) -> Decision:
        """The most probable class, or undecided when it is not probable enough."""
        del shape
        p = self.params
        if not demand >= p.mu_cut:
            return undecided('demand below mu_cut')
        if not (math.isfinite(k) and k > 0):
            return undecided('no valid slope')
        return self.decide(self.posterior(k, k_std))


def _cov(values: Sequence[float]) -> NDArray[np.float64]:
    """The 2x2 covariance of (var, cov, var)."""
    va, cab, vb = values
    return np.array([[va, cab], [cab, vb]], dtype=np.float64)


def shape_features(
    k: float, k_std: float, shape: CurvatureFit | None
) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
    r"""One braking's features of method 'shape' and their own variances.

    :math:`\theta = (\log k_{cut}, b)`: the paper's statistic, on the log
    scale where one class's spread is about the same share of the slope on
    a soft or a stiff tyre, and the curvature :math:`b` of
    `tirefriction_ros.core.regression.fit_slip_curvature` (the secant
    effect). Their own variances are :math:`(\sigma_k/k)^2` (the delta
    method) and the fit's :math:`\operatorname{var} b`.

    Returns
    -------
    features : tuple of ndarray or None
        ``(theta, variance)``, both shape (2,); None without a positive
        finite slope or a valid curvature fit.
    """
    if shape is None or not shape.valid or not (math.isfinite(k) and k > 0):
        return None
    spread = (k_std / k) ** 2 if math.isfinite(k_std) and k_std >= 0 else 0.0
    return (np.array([math.log(k), shape.curvature]),
            np.array([spread, max(shape.cov[2], 0.0)]))


def _log_likelihood(
    x: NDArray[np.float64], mean: NDArray[np.float64], cov: NDArray[np.float64],
) -> NDArray[np.float64]:
    """The log N(x; mean_c, cov) of each class up to a shared constant (cov is shared)."""
    d = x[None, :] - mean
    return np.asarray(-0.5 * np.einsum('ci,ci->c', d, np.linalg.solve(cov, d.T).T),
                      dtype=np.float64)


def _shifted(log_weight: NDArray[np.float64]) -> NDArray[np.float64]:
    """Log weights shifted so that the largest is 0."""
    return np.asarray(log_weight - np.max(log_weight), dtype=np.float64)


def _normalised(log_weight: NDArray[np.float64]) -> NDArray[np.float64]:
    """Log probabilities from unnormalised log weights along the last axis."""
    top = np.max(log_weight, axis=-1, keepdims=True)
    shifted = np.maximum(log_weight - top, -700.0)
    return np.asarray(shifted - np.log(np.sum(np.exp(shifted), axis=-1, keepdims=True)),
                      dtype=np.float64)


def _log_posterior(
    x: NDArray[np.float64], mean: NDArray[np.float64], cov: NDArray[np.float64],
    log_prior: NDArray[np.float64], sharpness: float = 1.0,
) -> NDArray[np.float64]:
    """The log P(c | x) of Gaussians N(mean_c, cov) (shared) with log priors, normalised.

    ``sharpness`` multiplies the log-likelihoods (Platt's slope, `_platt`).
    """
    return _normalised(log_prior + sharpness * _log_likelihood(x, mean, cov))


class ShapeClassifier(LikelihoodClassifier):
    r"""Explicit class likelihoods of the slope k_cut and the slip curve's curvature below mu_cut.

    Each braking's samples up to mu_cut give :math:`\theta = (\log k_{cut},
    b)` (`shape_features`): the paper's own statistic, so that the method
    keeps what the paper's rule knows, and the curvature :math:`b` of
    :math:`|s| = a|\mu| + b\mu^2 + \delta`
    (`tirefriction_ros.core.regression.fit_slip_curvature`), which grows as
    mu_max falls (the secant effect). Each class c has
    :math:`\theta \sim N(m_c, S)` across brakings (``classifier.shape_mean``,
    ``classifier.shape_cov``, shared) and a prior :math:`\pi_c`
    (``classifier.prior``). A braking whose own variances :math:`v`
    exceed the calibration's typical ones :math:`\bar v`
    (``classifier.shape_noise_cov``) gets wider likelihoods:

    .. math::
        p(\theta \mid c) = N\big(\theta;\, m_c,\, S + \operatorname{diag}[v - \bar v]_+\big),
        \qquad P(c \mid \theta) = \frac{\pi_c\, p(\theta \mid c)^\alpha}
                                      {\sum_j \pi_j\, p(\theta \mid j)^\alpha}

    so that a curvature too noisy to tell leaves the decision to the slope;
    :math:`\alpha` (``classifier.shape_sharpness``) and the priors are
    calibrated on left-out calibration events (`calibrate_shape`).
    The event is undecided when the most probable class is below
    ``classifier.min_probability``. Without a curvature fit (a caller that
    passes only k), or without two ``shape_mean`` values per class, it
    decides as `LikelihoodClassifier`.

    Parameters
    ----------
    params : ClassifierParams
        Classes, their (log k, b) statistics, priors and ``min_probability``.

    Examples
    --------
    >>> import math
    >>> from tirefriction_ros.core.params import ClassifierParams
    >>> from tirefriction_ros.core.regression import CurvatureFit
    >>> c = ShapeClassifier(ClassifierParams(
    ...     shape_mean=(math.log(22.0), 0.02, math.log(32.0), 0.006),
    ...     shape_cov=(0.01, 0.0, 1e-4), shape_noise_cov=(0.0, 0.0, 0.0)))
    >>> wet = CurvatureFit(0.045, 0.02, (0.0, 0.0, 1e-5), 80)
    >>> c.classify(23.0, 0.5, 1.0, shape=wet).surface
    'lubricated'
    """

    def __init__(self, params: ClassifierParams) -> None:
        super().__init__(params, params.k_noise_std)

    def log_prior(self) -> NDArray[np.float64]:
        """Log prior probability of each class: ``classifier.prior``, or equal."""
        n = len(self.params.surfaces)
        prior = np.asarray(self.params.prior if len(self.params.prior) == n else np.ones(n),
                           dtype=np.float64)
        return np.asarray(np.log(prior / prior.sum()), dtype=np.float64)

    def _shape_log_likelihood(self, k: float, k_std: float,
                              shape: CurvatureFit) -> NDArray[np.float64]:
        """The sharpened log N((log k, b); m_c, S + extra) of each class, up to a constant."""
        p = self.params
        features = shape_features(k, k_std, shape)
        if features is None:
            msg = 'shape_posterior needs a positive slope and a valid curvature fit'
            raise ValueError(msg)
        x, variance = features
        noise = np.array([p.shape_noise_cov[0], p.shape_noise_cov[2]])
        cov = _cov(p.shape_cov) + np.diag(np.maximum(variance - noise, 0.0))
        # a tiny ridge keeps a degenerate calibration solvable
        cov += np.eye(2) * 1e-12 * (1.0 + float(np.trace(cov)))
        mean = np.asarray(p.shape_mean, dtype=np.float64).reshape(-1, 2)
        return p.shape_sharpness * _log_likelihood(x, mean, cov)

    def shape_posterior(self, k: float, k_std: float,
                        shape: CurvatureFit) -> NDArray[np.float64]:
        """Posterior probability of each class given one braking's (log k, b)."""
        log_like = self._shape_log_likelihood(k, k_std, shape)
        return np.asarray(np.exp(_normalised(self.log_prior() + log_like)), dtype=np.float64)

    def log_likelihood(self, k: float, k_std: float = 0.0,
                       shape: CurvatureFit | None = None) -> NDArray[np.float64]:
        """Log-likelihood of each class given the event, up to a shared constant (max 0).

        Of (log k, b) where there is a curvature fit; of k alone, as
        'likelihood' has it, where there is not.
        """
        if self._uses(shape, k):
            return _shifted(self._shape_log_likelihood(k, k_std, shape))
        return super().log_likelihood(k, k_std)

    def posterior(self, k: float, k_std: float = 0.0,
                  shape: CurvatureFit | None = None) -> NDArray[np.float64]:
        """Posterior of each class: from (log k, b) when there is a fit, else from k."""
        if self._uses(shape, k):
            return self.shape_posterior(k, k_std, shape)
        return super().posterior(k, k_std)

    def _uses(self, shape: CurvatureFit | None, k: float) -> TypeGuard[CurvatureFit]:
        """Whether ``shape`` is a fit, k a slope, and the classes have shape statistics."""
        p = self.params
        return (shape is not None and shape.valid and math.isfinite(k) and k > 0
                and len(p.shape_mean) == 2 * len(p.surfaces))

    def classify(self, k: float, demand: float, k_std: float = 0.0,
                 shape: CurvatureFit | None = None) -> Decision:
        """The most probable class, or undecided when it is not probable enough."""
        if not self._uses(shape, k):
            return super().classify(k, demand, k_std)
        p = self.params
        if not demand >= p.mu_cut:
            return undecided('demand below mu_cut')
        return self.decide(self.shape_posterior(k, k_std, shape))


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
    iterations: int = 300,
) -> ClassifierParams:
    r"""Learn the classes from unlabelled slopes: a robust mixture of log k_cut, fitted by EM.

    A vehicle's ordinary brakings on mixed, unknown surfaces give slopes
    from several classes at once. The mixture of `_slope_mixture` finds
    them, the one `calibrate_shape_unlabelled` uses: Student-t components
    in log k_cut with one shared scale, a prior on the gaps between the
    classes (centred on those of ``template.k_mean``,
    ``classifier.unlabelled_gap_std`` wide, so the same on a tyre twice as
    stiff) and on the weights. A few very stiff brakings therefore cannot
    pass for a class of their own, as they could in a Gaussian mixture with
    free variances. The class of the lowest mean is the first surface
    (slopes rise with mu_max).

    Parameters
    ----------
    k : array_like, shape (n,)
        k_cut of each braking at ``template.mu_cut``; NaN and non-positive
        ones are left out.
    template : ClassifierParams
        Gives the classes, ``k_mean`` (for the gaps' prior),
        ``unlabelled_gap_std`` and their nominal mu_max, which the mixture
        cannot learn and keeps.
    k_std : array_like, shape (n,), optional
        Each slope's standard deviation; their RMS becomes ``k_noise_std``.
    iterations : int, optional
        EM iterations. Default 300.

    Returns
    -------
    params : ClassifierParams
        ``k_mean`` and ``k_std``: each class's moments of k_cut, weighted by
        the mixture's responsibilities; each threshold where neighbouring
        classes, as Gaussians of those moments weighted by their shares, are
        equally likely.

    Raises
    ------
    EstimationError
        If there are fewer than 4 slopes per class, or a class loses its slopes.

    Notes
    -----
    With responsibilities :math:`r_{ic}` (`_slope_mixture`):

    .. math::
        w_c = \frac{1 + \sum_i r_{ic}}{n + C}, \qquad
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
    ([22, 34], True)

    Two stiff outliers stay in the stiffer class:

    >>> k = [23.9, 24.3, 25.1, 26.3, 29.9, 30.3, 33.2, 34.7, 35.6, 35.8, 36.1, 36.8,
    ...      38.6, 39.9, 51.5, 52.8]
    >>> [round(m) for m in calibrate_unlabelled(k, ClassifierParams()).k_mean]
    [27, 38]
    """
    slopes = np.asarray(k, dtype=np.float64)
    ok = np.isfinite(slopes) & (slopes > 0.0)
    x = slopes[ok]
    n_class = len(template.surfaces)
    if x.size < 4 * n_class:
        msg = f'unlabelled calibration needs at least {4 * n_class} slopes, got {x.size}'
        raise EstimationError(msg)
    gap = np.diff(np.log(np.asarray(template.k_mean, dtype=np.float64)))
    r = _slope_mixture(np.log(x), gap, template.unlabelled_gap_std, iterations)
    total = r.sum(axis=0)
    if np.any(total < 2.0):
        msg = 'unlabelled calibration: a class lost its slopes; the surfaces do not separate'
        raise EstimationError(msg)
    weight = (total + 1.0) / (x.size + n_class)
    mean = (r * x[:, None]).sum(axis=0) / total
    floor = 1e-3 * float(np.std(x)) + 1e-9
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
    shape: Sequence[CurvatureFit | None], n: int, k: ArrayLike | None,
    k_std: ArrayLike | None,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """Each event's (log k, b) and their own variances (`shape_features`), and which are usable."""
    if len(shape) != n:
        msg = f'shape must hold one fit per event ({n}), got {len(shape)}'
        raise ValueError(msg)
    if k is None:
        # without the slopes, the fit's tangent slope 1/a stands in for k_cut
        slopes = np.array([1.0 / f.compliance if f is not None and f.compliance > 0
                           else math.nan for f in shape], dtype=np.float64)
    else:
        slopes = np.asarray(k, dtype=np.float64)
    spread = (np.full(n, math.nan) if k_std is None
              else np.asarray(k_std, dtype=np.float64))
    if slopes.shape != (n,) or spread.shape != (n,):
        msg = f'k and k_std must hold one value per event ({n})'
        raise ValueError(msg)
    vectors = np.full((n, 2), math.nan)
    variance = np.full((n, 2), math.nan)
    for i, fit in enumerate(shape):
        features = shape_features(float(slopes[i]), float(spread[i]), fit)
        if features is not None:
            vectors[i], variance[i] = features
    ok = np.all(np.isfinite(vectors), axis=1) & np.all(np.isfinite(variance), axis=1)
    return vectors, variance, ok


def _as_triple(cov: NDArray[np.float64]) -> tuple[float, float, float]:
    return float(cov[0, 0]), float(cov[0, 1]), float(cov[1, 1])


def shrink_covariance(cov: ArrayLike, weight: float) -> NDArray[np.float64]:
    r"""The covariance shrunk towards its diagonal, :math:`(1-\lambda) S + \lambda D`.

    :math:`D = \mathrm{diag}(S)`.

    A covariance from a few events is poorly conditioned: its correlation
    is the least well known part. Shrinking it towards the diagonal keeps
    the variances and bounds the correlation by :math:`1 - \lambda`, so the
    condition number stays finite for any :math:`\lambda > 0`.

    Parameters
    ----------
    cov : array_like, shape (d, d)
        A symmetric positive semi-definite matrix.
    weight : float
        :math:`\lambda` in [0, 1].

    Returns
    -------
    ndarray, shape (d, d)

    Examples
    --------
    >>> float(shrink_covariance([[1.0, 0.999], [0.999, 1.0]], 0.5)[0, 1])
    0.4995
    """
    matrix = np.asarray(cov, dtype=np.float64)
    if not 0.0 <= weight <= 1.0:
        msg = f'weight must lie in [0, 1], got {weight!r}'
        raise ValueError(msg)
    return np.asarray((1.0 - weight) * matrix + weight * np.diag(np.diag(matrix)),
                      dtype=np.float64)


def shrinkage_intensity(residual: ArrayLike) -> float:
    r"""The data's own weight of the diagonal for `shrink_covariance` (Schaefer and Strimmer).

    With :math:`w_{kij} = z_{ki} z_{kj}` of the standardised residuals
    :math:`z`, the sample correlations :math:`r_{ij} = \bar w_{ij}` have
    the estimated variance :math:`\widehat{\operatorname{Var}}(r_{ij}) =
    \frac{n}{(n-1)^3}\sum_k (w_{kij} - \bar w_{ij})^2`, and the weight that
    minimises the expected squared error of the shrunk correlations is

    .. math::
        \lambda^* = \frac{\sum_{i \ne j} \widehat{\operatorname{Var}}(r_{ij})}
                         {\sum_{i \ne j} r_{ij}^2}, \quad \text{clipped to } [0, 1]:

    large when the correlation is small against its own uncertainty, as it
    is from a few brakings, small when many events show it clearly.

    Parameters
    ----------
    residual : array_like, shape (n, d)
        Each event's deviation from its class mean.

    Returns
    -------
    float
        :math:`\lambda^*`; 1 with fewer than 3 events or a zero correlation.
    """
    z = np.asarray(residual, dtype=np.float64)
    n = z.shape[0]
    if n < 3 or z.shape[1] < 2:
        return 1.0
    scale = z.std(axis=0, ddof=1)
    if np.any(scale <= 0):
        return 1.0
    z = (z - z.mean(axis=0)) / scale
    w = z[:, :, None] * z[:, None, :]
    r = w.sum(axis=0) / (n - 1)
    var = n / (n - 1) ** 3 * ((w - w.mean(axis=0)) ** 2).sum(axis=0)
    off = ~np.eye(z.shape[1], dtype=bool)
    denominator = float(np.sum(r[off] ** 2))
    if denominator <= 0:
        return 1.0
    return float(np.clip(np.sum(var[off]) / denominator, 0.0, 1.0))


def _pooled(x: NDArray[np.float64], r: NDArray[np.float64],
            curvature: NDArray[np.float64] | None = None) -> tuple[
        NDArray[np.float64], NDArray[np.float64], float]:
    """Class means, pooled covariance and `shrinkage_intensity`, as `_pooled_moments`, robust.

    The moments of a Student t with `DOF` degrees of freedom (iteratively
    reweighted: an event far from its class in the shared metric weighs
    less), so that the heavy tail of a few very stiff or very noisy brakings
    neither drags a class mean nor widens the classes for all.
    """
    u = np.ones(x.shape[0])
    dim = x.shape[1]
    mean, cov, intensity = _pooled_moments(x, r, curvature)
    for _ in range(ROBUST_ITERATIONS):
        mean, cov, intensity = _pooled_moments(x, r * u[:, None], curvature)
        d = x - mean[np.argmax(r, axis=1)]
        c = cov + np.eye(dim) * 1e-12 * (1.0 + float(np.trace(cov)))
        maha = np.einsum('ni,ni->n', d, np.linalg.solve(c, d.T).T)
        u = (DOF + dim) / (DOF + maha)
    return mean, cov, intensity


def _pooled_moments(x: NDArray[np.float64], r: NDArray[np.float64],
                    curvature: NDArray[np.float64] | None = None) -> tuple[
        NDArray[np.float64], NDArray[np.float64], float]:
    """Class means, pooled covariance and `shrinkage_intensity` of ``x`` with weights ``r``.

    ``curvature``, when given, holds the classes' curvature means (the
    second column), and the covariance is about them. The intensity is
    that of the residuals from each event's likeliest class.
    """
    total = r.sum(axis=0)
    mean = (r.T @ x) / total[:, None]
    if curvature is not None:
        mean[:, 1] = curvature
    scatter = np.zeros((x.shape[1], x.shape[1]))
    for c in range(r.shape[1]):
        d = x - mean[c]
        scatter += (r[:, c, None] * d).T @ d
    intensity = shrinkage_intensity(x - mean[np.argmax(r, axis=1)])
    return mean, scatter / max(float(total.sum()) - r.shape[1], 1.0), intensity


def _abstention_threshold(confidence: NDArray[np.float64], template: ClassifierParams) -> float:
    """The largest min_probability up to the template's that leaves at most max_undecided."""
    if confidence.size == 0:
        return template.min_probability
    # at most floor(max_undecided * n) events may fall below the threshold
    allowed = math.floor(template.max_undecided * confidence.size + 1e-9)
    ordered = np.sort(confidence)
    limit = float(ordered[allowed]) if allowed < ordered.size else 1.0
    return float(min(template.min_probability, max(0.5, limit)))


def _regularised(cov: NDArray[np.float64], weight: float,
                 floor: float) -> NDArray[np.float64]:
    """The covariance shrunk with the larger of ``weight`` and ``floor``, and a tiny ridge."""
    shrunk = shrink_covariance(cov, max(weight, floor))
    return shrunk + np.eye(cov.shape[0]) * 1e-12 * (1.0 + float(np.trace(shrunk)))


def calibrate_shape(
    shape: Sequence[CurvatureFit | None],
    label: ArrayLike,
    template: ClassifierParams,
    k: ArrayLike | None = None,
    k_std: ArrayLike | None = None,
) -> ClassifierParams:
    """The (log k, b) statistics of method 'shape' from labelled events.

    Parameters
    ----------
    shape : sequence of CurvatureFit or None, length n
        Each event's fit at ``template.mu_cut``; None or a non-finite fit
        for an event without one, which is left out.
    label : array_like of int, shape (n,)
        Each event's class index.
    template : ClassifierParams
        Gives the classes, ``shape_shrinkage``, ``trust_curvature``,
        ``min_probability`` and ``max_undecided``.
    k, k_std : array_like, shape (n,), optional
        Each event's k_cut and its standard deviation. Default: the fit's
        tangent slope 1/a and no slope noise.

    Returns
    -------
    params : ClassifierParams
        ``shape_mean`` the class means, ``shape_cov`` the pooled within-class
        covariance shrunk towards its diagonal (`shrink_covariance`),
        ``shape_noise_cov`` the events' own mean variances, ``prior`` the
        labelled share of each class shifted so that the probabilities of the
        events, each judged by the classes fitted to the others (leave one
        out), are calibrated (`_platt`), ``shape_sharpness`` the factor on
        the log-likelihoods that calibrates them as well, and ``min_probability``
        lowered (never raised) until at most ``max_undecided`` of them are
        undecided. Unless ``trust_curvature``, when the curvature does not
        raise the left-out events' log score above the slope's alone, its
        class means are one and its correlation 0: it cancels, and the
        slope decides.

    Raises
    ------
    EstimationError
        If a class has fewer than 2 events with a fit.
    """
    classes = np.asarray(label, dtype=np.int64)
    vectors, variance, ok = _shape_arrays(shape, classes.size, k, k_std)
    n_class = len(template.surfaces)
    for index, name in enumerate(template.surfaces):
        count = int(np.sum(ok & (classes == index)))
        if count < 2:
            msg = (
                f'calibration needs at least 2 events of surface {name!r} with a curvature '
                f'fit, got {count}'
            )
            raise EstimationError(msg)
    x = vectors[ok]
    r = np.eye(n_class)[classes[ok]]
    noise = variance[ok].mean(axis=0)
    floor = template.shape_shrinkage
    log_like, log_prior, score = _leave_one_out(x, r, variance[ok], noise, floor)
    slope = _leave_one_out(x[:, :1], r, variance[ok][:, :1], noise[:1], floor)
    mean, pooled, intensity = _pooled(x, r)
    cov = _regularised(pooled, intensity, floor)
    if not template.trust_curvature and slope[2] > score:
        # the curvature does not help these classes: one mean for all, uncorrelated, so that
        # it cancels from every likelihood ratio and the slope decides alone
        mean[:, 1] = np.mean(x[:, 1])
        cov[0, 1] = cov[1, 0] = 0.0
        log_like, log_prior = slope[0], slope[1]
    # the labelled shares shifted, and the likelihoods sharpened or softened, so that the
    # left-out events' probabilities are calibrated
    offset, sharpness = _platt(log_like, log_prior, r)
    prior = np.exp(_normalised(np.log(r.sum(axis=0) / r.shape[0]) + offset))
    confidence = np.exp(_normalised(sharpness * log_like + log_prior + offset)).max(axis=1)
    return dataclasses.replace(
        template,
        shape_mean=tuple(float(v) for m in mean for v in m),
        shape_cov=_as_triple(cov),
        shape_noise_cov=(float(noise[0]), 0.0, float(noise[1])),
        prior=tuple(float(v) for v in prior),
        shape_sharpness=sharpness,
        min_probability=_abstention_threshold(confidence, template),
    )


#: Standard deviation of the Gaussian prior on the calibrated shift of the log priors.
PRIOR_SHIFT_STD = 1.0
#: Standard deviation of the Gaussian prior on the log of the calibrated sharpness.
LOG_SHARPNESS_STD = 0.5


def _platt(
    log_like: NDArray[np.float64], log_prior: NDArray[np.float64], r: NDArray[np.float64]
) -> tuple[NDArray[np.float64], float]:
    r"""The shift of the log priors and the sharpness that make the left-out labels likeliest.

    Platt's calibration of the class probabilities: the intercept
    :math:`\beta` (the first class's held at 0) and the slope
    :math:`\alpha` of :math:`P(c) \propto \exp(\alpha \ell_c + \log\pi_c
    + \beta_c)`, with the left-out log-likelihoods :math:`\ell`, maximise
    :math:`\sum_i \log P_{-i}(y_i) - |\beta|^2 / 2\sigma_\beta^2 -
    (\log\alpha)^2 / 2\sigma_\alpha^2` (`PRIOR_SHIFT_STD`,
    `LOG_SHARPNESS_STD`), so that the probabilities mean what they say on
    events the classes were not fitted to.
    """
    # imported here: scipy.optimize is slow to import, and only calibration needs it
    from scipy.optimize import minimize

    labels = np.argmax(r, axis=1)
    rows = np.arange(labels.size)

    def loss(free: NDArray[np.float64]) -> float:
        shift = np.concatenate([[0.0], free[1:]])
        z = _normalised(math.exp(free[0]) * log_like + log_prior + shift)
        return float(-np.sum(z[rows, labels]) + 0.5 * np.sum(free[1:] ** 2) / PRIOR_SHIFT_STD**2
                     + 0.5 * free[0] ** 2 / LOG_SHARPNESS_STD**2)

    result = minimize(loss, np.zeros(r.shape[1]), method='BFGS')
    return np.concatenate([[0.0], result.x[1:]]), float(math.exp(result.x[0]))


def _leave_one_out(
    x: NDArray[np.float64], r: NDArray[np.float64], variance: NDArray[np.float64],
    noise: NDArray[np.float64], floor: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
    """Each event judged by the classes fitted to the others (labels ``r``, one-hot).

    Returns each event's log-likelihood of every class (up to a constant)
    and log prior, both shape (n, c), and the mean log probability of its
    true class (the log score).
    """
    log_like = np.zeros(r.shape)
    log_prior = np.zeros(r.shape)
    for i in range(x.shape[0]):
        keep = np.arange(x.shape[0]) != i
        if np.any(r[keep].sum(axis=0) < 2):
            # too few left in its class to fit it: the event counts as a sure one
            log_prior[i] = np.log(np.maximum(r[i], 1e-300))
            continue
        m_i, s_i, w_i = _pooled(x[keep], r[keep])
        c_i = _regularised(s_i, w_i, floor) + np.diag(np.maximum(variance[i] - noise, 0.0))
        log_prior[i] = np.log(r[keep].sum(axis=0) / keep.sum())
        log_like[i] = _log_likelihood(x[i], m_i, c_i)
    labels = np.argmax(r, axis=1)
    log_post = _normalised(log_like + log_prior)
    return log_like, log_prior, float(np.mean(log_post[np.arange(labels.size), labels]))


#: Reweighting steps of the robust class moments (0: the plain moments).
ROBUST_ITERATIONS = 10
#: Degrees of freedom of the Student-t components of the label-free slope mixture
#: and of the robust class moments.
DOF = 4.0


def _equal_shares(score: NDArray[np.float64], n_class: int) -> NDArray[np.float64]:
    """Responsibilities that split the events into equal shares of rising ``score``."""
    rank = np.argsort(np.argsort(score))
    return np.asarray(np.eye(n_class)[np.minimum(rank * n_class // score.size, n_class - 1)],
                      dtype=np.float64)


def _slope_mixture(
    x: NDArray[np.float64], gap: NDArray[np.float64], gap_std: float, iterations: int
) -> NDArray[np.float64]:
    r"""Responsibilities of a mixture of log k_cut with a prior on the gaps between classes.

    Student-t components (`DOF` degrees of freedom), so that a tail of very
    stiff brakings weighs less, with one shared scale :math:`s^2`; class
    means :math:`m_c` rising, their gaps
    :math:`m_{c+1} - m_c \sim N(g_c, \tau^2)` a priori, and the weights
    with a Dirichlet(2) prior, so that a class can neither swallow the
    others nor shrink onto a tail. The M step maximises the posterior: the
    means solve the linear system of

    .. math::
        \frac{n_c(\bar x_c - m_c)}{s^2} + \frac{m_{c+1} - m_c - g_c}{\tau^2}
        - \frac{m_c - m_{c-1} - g_{c-1}}{\tau^2} = 0 .

    Raises
    ------
    EstimationError
        If a class loses its events.
    """
    n_class = gap.size + 1
    r = _equal_shares(x, n_class)
    u = np.ones((x.size, n_class))
    for _ in range(iterations):
        total = r.sum(axis=0)
        r_w = r * u
        if np.any(total < 1.0):
            msg = 'unlabelled calibration: a class lost its events; the surfaces do not separate'
            raise EstimationError(msg)
        weight = (total + 1.0) / (x.size + n_class)
        weighted = r_w.sum(axis=0)
        centre = (r_w * x[:, None]).sum(axis=0) / weighted
        variance = float(np.sum(r_w * (x[:, None] - centre) ** 2) / x.size) + 1e-12
        # normal equations of the means: data terms n_c / s^2, gap terms 1 / tau^2
        system = np.diag(weighted / variance)
        rhs = weighted * centre / variance
        for c in range(n_class - 1):
            t = 1.0 / gap_std**2
            system[c, c] += t
            system[c + 1, c + 1] += t
            system[c, c + 1] -= t
            system[c + 1, c] -= t
            rhs[c] -= t * gap[c]
            rhs[c + 1] += t * gap[c]
        mean = np.linalg.solve(system, rhs)
        variance = float(np.sum(r_w * (x[:, None] - mean) ** 2) / x.size) + 1e-12
        # Student t with DOF degrees of freedom: a far event weighs less (u < 1)
        d2 = (x[:, None] - mean) ** 2 / variance
        u = (DOF + 1.0) / (DOF + d2)
        log_p = np.log(weight) - 0.5 * (DOF + 1.0) * np.log1p(d2 / DOF)
        log_p -= log_p.max(axis=1, keepdims=True)
        r = np.exp(log_p)
        r /= r.sum(axis=1, keepdims=True)
    return np.asarray(r, dtype=np.float64)


def _secant_means(
    b: NDArray[np.float64], compliance: NDArray[np.float64], r: NDArray[np.float64],
    relative: NDArray[np.float64],
) -> NDArray[np.float64] | None:
    r"""The classes' curvature means as the brush model shapes them; None if it does not fit.

    Each event's curvature is modelled as :math:`b_i = \beta \rho_c a_i`:
    :math:`a_i = 1/k_i` its compliance, :math:`\rho_c` the brush model's
    b/a of its class (``relative``, `secant_curvature`), :math:`\beta` one
    scale for the tyre. The class is uncertain, so :math:`\beta` is the least
    squares of :math:`b_i` on :math:`a_i \sum_c r_{ic} \rho_c`, the expected
    regressor given the responsibilities ``r`` (regression calibration: a
    sum of the squares over the classes would attenuate it). The class
    means are then :math:`\beta \rho_c \bar a_c`, :math:`\bar a_c` the
    class's mean compliance under ``r``. That one parameter must explain the
    curvature better than one mean for all classes does: a curvature that
    is noise does not show the secant effect.
    """
    design = (r * relative[None, :]).sum(axis=1) * compliance
    scale = float(design @ b / (design @ design + 1e-300))
    secant = float(np.sum((b - scale * design) ** 2))
    if not (scale > 0 and secant < float(np.sum((b - b.mean()) ** 2))):
        return None
    return np.asarray(scale * relative * (r * compliance[:, None]).sum(axis=0) / r.sum(axis=0),
                      dtype=np.float64)


#: Degrees of freedom of the joint (log k_cut, b) mixture's components. Nearly
#: normal: each class has its own covariance, so a class's spread is not a tail.
JOINT_DOF = 30.0
#: The friction demand at which the label-free calibration finds the classes, for
#: every mu_cut below it: a braking's road does not depend on the cut, and the
#: curvature below the cut tells the roads apart best where the demand is highest.
CLASS_MU_CUT = 0.4


def _joint_mixture(
    x: NDArray[np.float64], r: NDArray[np.float64], iterations: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    r"""Responsibilities and means of a mixture of (log k_cut, b), from responsibilities ``r``.

    Student-t components (`JOINT_DOF`) with a full covariance each: the
    curvature of a low-mu_max road spreads several times as widely as a
    dry road's and falls with its slope, so one shared covariance would
    part the events by their spread, not by their road. Weights with a
    Dirichlet(2) prior, as in `_slope_mixture`.

    Raises
    ------
    EstimationError
        If a class keeps too few events for its covariance.
    """
    n, dim = x.shape
    n_class = r.shape[1]
    u = np.ones_like(r)
    mean = np.zeros((n_class, dim))
    for _ in range(iterations):
        total = r.sum(axis=0)
        if np.any(total < dim + 1):
            msg = 'unlabelled calibration: a class of the joint mixture lost its events'
            raise EstimationError(msg)
        weight = (total + 1.0) / (n + n_class)
        r_w = r * u
        mean = (r_w.T @ x) / r_w.sum(axis=0)[:, None]
        d = x[:, None, :] - mean[None]
        cov = (np.einsum('nc,nci,ncj->cij', r_w, d, d) / total[:, None, None]
               + np.eye(dim)[None] * 1e-12)
        maha = np.einsum('nci,cij,ncj->nc', d, np.linalg.inv(cov), d)
        u = (JOINT_DOF + dim) / (JOINT_DOF + maha)
        log_p = (np.log(weight)[None] - 0.5 * np.linalg.slogdet(cov)[1][None]
                 - 0.5 * (JOINT_DOF + dim) * np.log1p(maha / JOINT_DOF))
        log_p -= log_p.max(axis=1, keepdims=True)
        r = np.exp(log_p)
        r /= r.sum(axis=1, keepdims=True)
    return np.asarray(r, dtype=np.float64), np.asarray(mean, dtype=np.float64)


@dataclass(frozen=True)
class UnlabelledClasses:
    """The classes the label-free calibration found for its events.

    Attributes
    ----------
    responsibility : ndarray, shape (n, c)
        Each event's class probabilities, the classes in the template's
        order (slopes rising); NaN rows for events without usable features.
    by_curvature : bool
        Whether the curvature helped find them (`unlabelled_classes`); if
        not, the slope alone did.
    """

    responsibility: NDArray[np.float64]
    by_curvature: bool


def unlabelled_classes(
    shape: Sequence[CurvatureFit | None],
    template: ClassifierParams,
    k: ArrayLike | None = None,
    k_std: ArrayLike | None = None,
    *,
    iterations: int = 300,
) -> UnlabelledClasses:
    r"""The classes of unlabelled events: the slope mixture, refined by the curvature.

    First the paper's statistic alone: a mixture of log k_cut with priors on
    the classes' gaps and weights (`_slope_mixture`). Where the curvature is
    trusted (``classifier.trust_curvature``: measured with the slip matched
    to mu's filter and the tone rings corrected) and taken at a demand of at
    least `CLASS_MU_CUT`, a mixture of (log k_cut, b) with a covariance per
    class follows from it (`_joint_mixture`), kept where its classes show
    the secant effect: the curvature falls as the slope rises, class by
    class. Where they do not, or a class loses its events, the slope's
    classes stand. A curvature that is mostly noise (untrusted, or from a
    lower demand) would let the joint mixture part the events by that noise.

    Parameters
    ----------
    shape, k, k_std
        As `calibrate_shape_unlabelled`'s.
    template : ClassifierParams
        Gives the classes, ``k_mean`` (for the gaps' prior) and
        ``unlabelled_gap_std``.
    iterations : int, optional
        EM iterations of each mixture. Default 300.

    Raises
    ------
    EstimationError
        If there are fewer than 4 fits per class, or a slope class loses its events.

    Examples
    --------
    >>> import numpy as np
    >>> from tirefriction_ros.core.params import ClassifierParams
    >>> from tirefriction_ros.core.regression import CurvatureFit
    >>> rng = np.random.default_rng(0)
    >>> k = np.concatenate([rng.normal(22, 2, 20), rng.normal(32, 3, 30)])
    >>> b = np.concatenate([rng.normal(0.04, 0.01, 20), rng.normal(0.01, 0.002, 30)])
    >>> fits = [CurvatureFit(1 / v, c, (1e-6, 0.0, 1e-6), 80) for v, c in zip(k, b)]
    >>> found = unlabelled_classes(fits, ClassifierParams(), k)
    >>> found.by_curvature, found.responsibility.argmax(axis=1).tolist() == [0] * 20 + [1] * 30
    (True, True)
    >>> unlabelled_classes(fits, ClassifierParams(trust_curvature=False), k).by_curvature
    False
    """
    vectors, _, ok = _shape_arrays(shape, len(shape), k, k_std)
    x = vectors[ok]
    n_class = len(template.surfaces)
    if x.shape[0] < 4 * n_class:
        msg = (f'unlabelled calibration needs at least {4 * n_class} curvature fits, '
               f'got {x.shape[0]}')
        raise EstimationError(msg)
    gap = np.diff(np.log(np.asarray(template.k_mean, dtype=np.float64)))
    r = _slope_mixture(x[:, 0], gap, template.unlabelled_gap_std, iterations)
    by_curvature = False
    if template.trust_curvature and template.mu_cut >= CLASS_MU_CUT:
        try:
            joint, mean = _joint_mixture(x, r, iterations)
        except EstimationError:
            pass
        else:
            order = np.argsort(mean[:, 0])
            if np.all(np.diff(mean[order, 1]) < 0):
                r, by_curvature = joint[:, order], True
    responsibility = np.full((len(shape), n_class), math.nan)
    responsibility[ok] = r
    return UnlabelledClasses(responsibility, by_curvature)


def calibrate_shape_unlabelled(
    shape: Sequence[CurvatureFit | None],
    template: ClassifierParams,
    k: ArrayLike | None = None,
    k_std: ArrayLike | None = None,
    *,
    classes: UnlabelledClasses | None = None,
    iterations: int = 300,
) -> ClassifierParams:
    r"""The (log k, b) statistics of method 'shape' from unlabelled events.

    The classes are `unlabelled_classes`: a mixture of Student-t components
    in log k_cut (`_slope_mixture`), fitted by EM with a prior on the gaps
    between the classes (centred on those of ``template.k_mean``,
    ``classifier.unlabelled_gap_std`` wide) and on the weights, so that a
    heavy tail of very stiff brakings cannot pass for a class of its own
    and the classes cannot swap; then refined by a mixture of (log k_cut, b)
    where that shows the secant effect. Given the responsibilities, the
    (log k, b) statistics are the weighted robust moments of
    `calibrate_shape`, uncorrelated. Classes found by the slope alone would
    lend the curvature a spurious gap and correlation, so their curvature
    means are the brush model's (`_secant_means`): the surfaces' ratio is
    the secant effect's (`secant_curvature`), the scale the tyre's. Where
    that model explains the curvature no better than one mean, the
    curvature has one mean for all classes and cancels.

    Parameters
    ----------
    shape : sequence of CurvatureFit or None
        Each event's fit at ``template.mu_cut``; None or non-finite fits are
        left out.
    template : ClassifierParams
        Gives the classes, ``k_mean`` (for the gaps' prior),
        ``shape_shrinkage``, ``unlabelled_gap_std``, ``min_probability`` and
        ``max_undecided``.
    k, k_std : array_like, shape (n,), optional
        Each event's k_cut and its standard deviation. Default: the fit's
        tangent slope 1/a and no slope noise.
    classes : UnlabelledClasses, optional
        The events' classes, found elsewhere: at `CLASS_MU_CUT` for a lower
        mu_cut. Events without a class are left out. Default: found here,
        by `unlabelled_classes`.
    iterations : int, optional
        EM iterations. Default 300.

    Returns
    -------
    params : ClassifierParams
        ``shape_mean``, ``shape_cov`` and ``shape_noise_cov`` as
        `calibrate_shape` gives them; ``prior`` the mixture weights, and
        ``min_probability`` lowered until at most ``max_undecided`` of the
        events are undecided under the mixture.

    Raises
    ------
    EstimationError
        If there are fewer than 4 fits per class, or a component loses its events.

    Notes
    -----
    E step, responsibilities of the t components (:math:`\nu` = `DOF`,
    shared scale :math:`s`) with weights :math:`w_c`:

    .. math::
        r_{ic} \propto w_c \Big(1 + \frac{(x_i - m_c)^2}{\nu s^2}\Big)^{-(\nu+1)/2},
        \qquad u_{ic} = \frac{\nu + 1}{\nu + (x_i - m_c)^2 / s^2}

    M step, the moments weighted by :math:`r_{ic} u_{ic}`, with the means
    also drawn towards the prior gaps.

    Examples
    --------
    >>> import numpy as np
    >>> from tirefriction_ros.core.params import ClassifierParams
    >>> from tirefriction_ros.core.regression import CurvatureFit
    >>> rng = np.random.default_rng(0)
    >>> k = np.concatenate([rng.normal(22, 2, 20), rng.normal(32, 3, 30)])
    >>> fits = [CurvatureFit(1 / v, 0.01, (1e-6, 0.0, 1e-4), 80) for v in k]
    >>> p = calibrate_shape_unlabelled(fits, ClassifierParams(), k)
    >>> [round(float(np.exp(m))) for m in p.shape_mean[::2]]
    [22, 33]
    """
    if classes is None:
        classes = unlabelled_classes(shape, template, k, k_std, iterations=iterations)
    vectors, variance, ok = _shape_arrays(shape, len(shape), k, k_std)
    if classes.responsibility.shape != (len(shape), len(template.surfaces)):
        msg = (f'classes must hold one row of {len(template.surfaces)} per event '
               f'({len(shape)}), got shape {classes.responsibility.shape}')
        raise ValueError(msg)
    ok &= np.all(np.isfinite(classes.responsibility), axis=1)
    x = vectors[ok]
    r = classes.responsibility[ok]
    n_class = len(template.surfaces)
    if x.shape[0] < 4 * n_class:
        msg = (f'unlabelled calibration needs at least {4 * n_class} curvature fits '
               f'with a class, got {x.shape[0]}')
        raise EstimationError(msg)
    weight = (r.sum(axis=0) + 1.0) / (x.shape[0] + n_class)
    curvature = None
    if not classes.by_curvature:
        curvature = _secant_means(x[:, 1], np.exp(-x[:, 0]), r,
                                  secant_curvature(template.mu_max, template.mu_cut))
    mean, pooled, intensity = _pooled(x, r, curvature)
    cov = _regularised(pooled, intensity, template.shape_shrinkage)
    if curvature is None and not classes.by_curvature:
        # a curvature without the secant effect: one mean for all, so that it cancels
        mean[:, 1] = np.mean(x[:, 1])
    cov[0, 1] = cov[1, 0] = 0.0
    order = np.argsort(mean[:, 0])
    mean, weight = mean[order], weight[order]
    noise = variance[ok].mean(axis=0)
    confidence = np.array([float(np.exp(_log_posterior(xi, mean, cov, np.log(weight))).max())
                           for xi in x])
    return dataclasses.replace(
        template,
        shape_mean=tuple(float(v) for m in mean for v in m),
        shape_cov=_as_triple(cov),
        shape_noise_cov=(float(noise[0]), 0.0, float(noise[1])),
        prior=tuple(float(v) for v in weight),
        min_probability=_abstention_threshold(confidence, template),
    )
