"""Road-surface classification from the slip slope k_cut (Sec. 4.3 of [1]_).

A larger slope at a given friction demand means a higher mu_max. The
classifier maps k_cut at the configured mu_cut to one of the calibrated
surface classes by thresholds, and reports a confidence: the posterior
probability of the chosen class under a Gaussian model of k_cut per class
with equal priors.

References
----------
.. [1] S. Mueller, M. Uchanski, K. Hedrick, ASME JDSMC 125 (2003) 607.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from tirefriction_ros.core.errors import EstimationError
from tirefriction_ros.core.params import ClassifierParams

if TYPE_CHECKING:

    from numpy.typing import ArrayLike, NDArray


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

    def classify(self, k: float, demand: float) -> Decision:
        """Classify a slope ``k`` fitted up to friction demand ``demand``."""
        p = self.params
        if not demand >= p.mu_cut:
            return undecided('demand below mu_cut')
        if not (math.isfinite(k) and k > 0):
            return undecided('no valid slope')
        index = int(np.searchsorted(np.asarray(p.k_threshold), k, side='right'))
        confidence = float(self.posterior(k)[index])
        return Decision(p.surfaces[index], p.mu_max[index], confidence)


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


def calibrate_classifier(
    k: ArrayLike,
    mu_max_truth: ArrayLike,
    template: ClassifierParams,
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
    order = np.argsort([float(np.median(g)) for g in groups])
    if list(order) != list(range(len(groups))):
        msg = (
            'calibration found slopes that do not rise with mu_max; medians by class: '
            f'{[round(float(np.median(g)), 2) for g in groups]!r}'
        )
        raise EstimationError(msg)
    thresholds = [best_threshold(lo, hi).threshold for lo, hi in itertools.pairwise(groups)]
    return ClassifierParams(
        mu_cut=template.mu_cut,
        surfaces=template.surfaces,
        mu_max=tuple(mu_max),
        k_mean=tuple(float(np.mean(g)) for g in groups),
        k_std=tuple(max(float(np.std(g, ddof=1)), 1e-3) for g in groups),
        k_threshold=tuple(sorted(thresholds)),
    )

