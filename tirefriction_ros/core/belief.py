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
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from collections.abc import Mapping, Sequence

    from numpy.typing import ArrayLike, NDArray

#: The sides of the car, as the road-belief topic names them.
SIDES = ('left', 'right')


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


def wheel_side(names: Sequence[str], wheel: str) -> str:
    """``'left'`` or ``'right'``: the side of ``wheel`` in ``names`` (FL, FR, RL, RR order).

    Examples
    --------
    >>> names = ('wheel_fl', 'wheel_fr', 'wheel_rl', 'wheel_rr')
    >>> wheel_side(names, 'wheel_rl'), wheel_side(names, 'wheel_fr')
    ('left', 'right')
    """
    return SIDES[list(names).index(wheel) % 2]


def combine_beliefs(beliefs: Sequence[ArrayLike]) -> NDArray[np.float64]:
    r"""The joint belief of several wheels' filters on one road: their normalised product.

    Each `RoadBelief` starts from equal priors, so its belief is the
    likelihood of its own brakings up to a factor; the wheels' evidence is
    independent, hence :math:`b_c \propto \prod_w b_{w,c}`.

    Examples
    --------
    >>> [round(float(p), 3) for p in combine_beliefs([[0.3, 0.7], [0.3, 0.7]])]
    [0.155, 0.845]
    """
    log_b = np.sum([np.log(np.maximum(np.asarray(b, dtype=np.float64), 1e-300))
                    for b in beliefs], axis=0)
    weights = np.exp(log_b - np.max(log_b))
    return np.asarray(weights / np.sum(weights), dtype=np.float64)


@dataclass(frozen=True)
class SideBelief:
    """The belief about the road under some wheels.

    Attributes
    ----------
    wheels : tuple of str
        The wheels whose brakings it fuses; empty before any usable braking.
    belief : tuple of float
        Probability of each class, in the order of the surfaces.
    surface : str or None
        The most probable class; None before any usable braking.
    probability : float
        Its probability; 0 when None.
    """

    wheels: tuple[str, ...]
    belief: tuple[float, ...]
    surface: str | None
    probability: float


@dataclass(frozen=True)
class RoadBeliefState:
    """The fused road belief of every braked wheel, and of each side of the car.

    Attributes
    ----------
    surfaces : tuple of str
        The classes, by rising slope (the first is the most slippery).
    fused : SideBelief
        Every wheel's brakings together.
    left, right : SideBelief
        The left wheels' and the right wheels' brakings (split-mu roads).
    """

    surfaces: tuple[str, ...]
    fused: SideBelief
    left: SideBelief
    right: SideBelief

    @property
    def slippery_side(self) -> str | None:
        """The side whose surface is a lower class than the other's; None if they agree."""
        lo, hi = self.left.surface, self.right.surface
        if lo is None or hi is None or lo == hi:
            return None
        return 'left' if self.surfaces.index(lo) < self.surfaces.index(hi) else 'right'


def _side(surfaces: tuple[str, ...], beliefs: Mapping[str, RoadBelief]) -> SideBelief:
    used = {w: b for w, b in beliefs.items() if b.events > 0}
    if not used:
        n = len(surfaces)
        return SideBelief((), tuple([1.0 / n] * n), None, 0.0)
    belief = combine_beliefs([b.belief for b in used.values()])
    index = int(np.argmax(belief))
    return SideBelief(tuple(used), tuple(float(p) for p in belief), surfaces[index],
                      float(belief[index]))


def road_belief_state(
    surfaces: tuple[str, ...], beliefs: Mapping[str, RoadBelief], names: Sequence[str],
) -> RoadBeliefState:
    """Fuse the per-wheel filters into one belief, and one per side of the car.

    Parameters
    ----------
    surfaces : tuple of str
        The classes.
    beliefs : mapping of str to RoadBelief
        Each braked wheel's filter; wheels without a usable braking are left out.
    names : sequence of str
        The wheel names in FL, FR, RL, RR order (``wheels.names``), for the sides.

    Examples
    --------
    >>> names = ('wheel_fl', 'wheel_fr', 'wheel_rl', 'wheel_rr')
    >>> left, right = RoadBelief(('soapy', 'dry'), 0.1), RoadBelief(('soapy', 'dry'), 0.1)
    >>> _ = left.update([0.9, 0.1]), right.update([0.1, 0.9])
    >>> state = road_belief_state(('soapy', 'dry'), {'wheel_fl': left, 'wheel_fr': right},
    ...                           names)
    >>> state.left.surface, state.right.surface, state.slippery_side
    ('soapy', 'dry', 'left')
    """
    by_side = {side: {w: b for w, b in beliefs.items() if wheel_side(names, w) == side}
               for side in SIDES}
    return RoadBeliefState(
        tuple(surfaces), _side(surfaces, beliefs), _side(surfaces, by_side['left']),
        _side(surfaces, by_side['right']),
    )
