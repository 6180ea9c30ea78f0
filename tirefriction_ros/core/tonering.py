r"""Online cancellation of tone-ring tooth-spacing errors, periodic in wheel angle.

An ABS speed sample is the nominal angle between the first and the last
tooth edge seen in the sample period over the time between them. Edge
:math:`j` of a ring of :math:`N` teeth sits at :math:`j p + e_{j \bmod N}`
(pitch :math:`p = 2\pi/N`), so with :math:`n` pitches counted from edge
:math:`f` to edge :math:`l = f + n` the sample reads

.. math::
    \omega_k = \omega \frac{n p}{n p + e_l - e_f}, \qquad
    \omega = \omega_k \left(1 + \frac{e_l - e_f}{n p}\right)

The errors :math:`e` are fixed by the ring, hence periodic in the wheel
angle. `ToneRingCorrector` tracks each wheel's angle by integrating its
corrected speed, takes the edges of a sample from the angle at the last
sample (the first edge after it) and at this one (the last edge before it),
and learns :math:`e` per tooth by normalised least mean squares: each
sample's relative deviation from a local quadratic fit of the corrected
speeds (the centred Savitzky-Golay smoother of the differentiator's window)
is the measured :math:`(e_l - e_f)/(n p)`; a sample more than
`MAX_LEARN_DEVIATION` off the fit (a lock, a bump) teaches nothing, and the
learnt errors stay within `MAX_EDGE_ERROR` of the pitch. The angle origin is arbitrary: a
constant shift only renames the teeth. After a gap in the samples the angle
is lost, and learning starts again.
"""

from __future__ import annotations

import math
from collections import deque
from typing import TYPE_CHECKING

import numpy as np

from tirefriction_ros.core.acceleration import savgol_taps

if TYPE_CHECKING:
    from numpy.typing import NDArray


#: A sample further than this (relative) from the local fit teaches nothing: a lock, a
#: glitch or a bump, not a tooth.
MAX_LEARN_DEVIATION = 0.03
#: The learnt edge errors are bounded by this share of the pitch.
MAX_EDGE_ERROR = 0.1


class ToneRingCorrector:
    """Per-tooth correction of the ABS speeds of several wheels.

    Parameters
    ----------
    teeth : int
        Teeth per revolution of the tone rings.
    n_wheels : int
        Wheels (columns of the speed vector).
    window : int
        Samples of the centred quadratic fit the errors are learnt against; odd.
    gain : float
        Step size of the normalised LMS update, in (0, 1].
    min_speed_radps : float
        Below this a wheel neither learns nor is corrected (an edge per
        sample or fewer: the angle cannot be tracked).

    Examples
    --------
    >>> c = ToneRingCorrector(50, 1, 21, 0.5, 5.0)
    >>> c.push(0.01, np.array([60.0]))
    array([60.])
    """

    def __init__(self, teeth: int, n_wheels: int, window: int, gain: float,
                 min_speed_radps: float) -> None:
        self.teeth = int(teeth)
        self.pitch = 2.0 * math.pi / self.teeth
        self.gain = float(gain)
        self.min_speed_radps = float(min_speed_radps)
        self.window = int(window)
        self.half = self.window // 2
        # the centred value of a quadratic least-squares fit over the window
        self._smoother = savgol_taps(self.window, 2, 0)
        #: learnt edge errors per wheel and tooth, rad
        self.errors: NDArray[np.float64] = np.zeros((n_wheels, self.teeth))
        self.updates = 0
        self.reset()

    def reset(self) -> None:
        """Forget the angles and the errors: after a gap the phase of the ring is lost."""
        self._angle: NDArray[np.float64] | None = None
        self._last_s = 0.0
        self._raw: deque[NDArray[np.float64]] = deque(maxlen=self.window)
        self._corrected: deque[NDArray[np.float64]] = deque(maxlen=self.window)
        self._edges: deque[tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.float64]]] = (
            deque(maxlen=self.window))
        self.errors[:] = 0.0

    def push(self, t_s: float, omega: NDArray[np.float64]) -> NDArray[np.float64]:
        """Correct one sample of wheel speeds (rad/s) at time ``t_s``; learn from the past."""
        omega = np.asarray(omega, dtype=np.float64)
        if self._angle is None or self._angle.shape != omega.shape:
            self._angle = np.zeros(omega.shape)
            self._last_s = t_s
            self._remember(omega, omega, None)
            return omega
        dt = t_s - self._last_s
        self._last_s = t_s
        before = self._angle
        p = self.pitch
        first_tooth = np.floor(before / p).astype(np.intp) + 1
        last_tooth = np.floor((before + omega * dt) / p).astype(np.intp)
        n = np.maximum(last_tooth - first_tooth, 1).astype(np.float64)
        rows = np.arange(omega.size)
        e_last = self.errors[rows, last_tooth % self.teeth]
        e_first = self.errors[rows, first_tooth % self.teeth]
        tracked = omega * dt > 1.5 * p
        tracked &= omega > self.min_speed_radps
        factor = np.where(tracked, 1.0 + (e_last - e_first) / (n * p), 1.0)
        corrected = omega * factor
        self._angle = before + corrected * dt
        self._remember(omega, corrected, (first_tooth, last_tooth, np.where(tracked, n, 0.0)))
        self._learn()
        return corrected

    def _remember(self, raw: NDArray[np.float64], corrected: NDArray[np.float64],
                  edges: tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.float64]] | None,
                  ) -> None:
        self._raw.append(raw)
        self._corrected.append(corrected)
        if edges is None:
            zeros = np.zeros(raw.shape, dtype=np.intp)
            edges = (zeros, zeros, np.zeros(raw.shape))
        self._edges.append(edges)

    def _learn(self) -> None:
        """NLMS step for the window's middle sample against the fit of its neighbours."""
        if len(self._corrected) < self.window:
            return
        smooth = self._smoother @ np.asarray(self._corrected)
        raw = self._raw[self.half]
        first, last, n = self._edges[self.half]
        deviation = np.divide(smooth, raw, out=np.full(raw.shape, np.inf), where=raw > 0) - 1.0
        ok = (n > 0) & (np.abs(deviation) < MAX_LEARN_DEVIATION)
        if not np.any(ok):
            return
        rows = np.flatnonzero(ok)
        # measured e_l - e_f, rad, against the model's
        target = deviation[rows] * n[rows] * self.pitch
        li, fi = last[rows] % self.teeth, first[rows] % self.teeth
        residual = target - (self.errors[rows, li] - self.errors[rows, fi])
        step = 0.5 * self.gain * residual
        np.add.at(self.errors, (rows, li), step)
        np.subtract.at(self.errors, (rows, fi), step)
        # the errors are defined up to a constant: keep their mean at 0
        self.errors[rows] -= self.errors[rows].mean(axis=1, keepdims=True)
        bound = MAX_EDGE_ERROR * self.pitch
        np.clip(self.errors, -bound, bound, out=self.errors)
        self.updates += 1
