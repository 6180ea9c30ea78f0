r"""A running belief about the road over the brakings of a drive.

Each braking is judged alone by the classifier; but the road under a car
rarely changes from one braking to the next. `RoadBelief` is a discrete
Bayesian filter over the surface classes with a change hazard h (a hidden
Markov model): before each event the road may have changed to another class
with probability h, and the event's slope then weighs the classes by its
likelihood under the calibrated class model (Gustafsson 1997 fuses events
with change detection; this is the Bayesian form of the same idea).

Notes
-----
Prediction and update, for classes :math:`c = 1..n`:

.. math::
    b^-_c = (1 - h)\, b_c + \frac{h}{n - 1} (1 - b_c), \qquad
    b_c \propto b^-_c \; p(k \mid c)

The belief sharpens while the road stays the same, and a change costs about
one braking: after it, the prior of the new class is at least h.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from numpy.typing import ArrayLike, NDArray


class RoadBelief:
    """Discrete Bayes filter of the surface class with a change hazard.

    Parameters
    ----------
    surfaces : sequence of str
        The classes.
    hazard : float
        Probability that the road changes between two brakings, in (0, 1).

    Examples
    --------
    >>> b = RoadBelief(('lubricated', 'dry'), 0.1)
    >>> for _ in range(3):
    ...     surface, p = b.update([0.2, 0.8])
    >>> surface, round(p, 3)
    ('dry', 0.953)
    """

    def __init__(self, surfaces: tuple[str, ...], hazard: float) -> None:
        if len(surfaces) < 2:
            msg = f'surfaces must hold at least 2 classes, got {list(surfaces)!r}'
            raise ValueError(msg)
        if not 0.0 < hazard < 1.0:
            msg = f'hazard must lie in (0, 1), got {hazard!r}'
            raise ValueError(msg)
        self.surfaces = tuple(surfaces)
        self.hazard = hazard
        self.reset()

    def reset(self) -> None:
        """Forget the drive: every class equally likely."""
        n = len(self.surfaces)
        self.belief: NDArray[np.float64] = np.full(n, 1.0 / n)
        self.events = 0

    def current(self) -> tuple[str | None, float]:
        """The most probable class and its probability; None before any evidence."""
        if self.events == 0:
            return None, 0.0
        index = int(np.argmax(self.belief))
        return self.surfaces[index], float(self.belief[index])

    def predict(self) -> None:
        """The road may have changed since the last braking."""
        n = len(self.surfaces)
        b = self.belief
        # b- = (1 - h) b + h/(n - 1) (1 - b)
        self.belief = (1.0 - self.hazard) * b + self.hazard / (n - 1) * (1.0 - b)

    def update(self, likelihood: ArrayLike | None) -> tuple[str | None, float]:
        r"""Fuse one braking; ``likelihood`` None (no usable slope) only predicts.

        Parameters
        ----------
        likelihood : array_like, shape (n,), or None
            :math:`p(k \mid c)` of the braking's slope for each class, up to a
            common factor (a posterior with equal priors will do).

        Returns
        -------
        surface, probability : str or None, float
            The belief after this braking.
        """
        self.predict()
        if likelihood is not None:
            weights = np.asarray(likelihood, dtype=np.float64)
            if weights.shape == self.belief.shape and np.all(np.isfinite(weights)):
                posterior = self.belief * weights
                total = float(posterior.sum())
                if total > 0 and math.isfinite(total):
                    self.belief = posterior / total
                    self.events += 1
        return self.current()
