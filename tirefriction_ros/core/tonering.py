r"""Online cancellation of tone-ring tooth-spacing errors, periodic in wheel angle.

An ABS speed sample is the nominal angle between the first and the last
tooth edge seen in the sample period over the time between them. Edge
:math:`j` of a ring of :math:`N` teeth sits at :math:`j p + e_{j \bmod N}`
(pitch :math:`p = 2\pi/N`), so with :math:`n` pitches counted from edge
:math:`f` to edge :math:`l = f + n` the sample reads

.. math::
    \omega_k = \bar\omega_k \frac{n p}{n p + e_l - e_f}, \qquad
    \bar\omega_k = \omega_k \left(1 + \frac{e_l - e_f}{n p}\right)

with :math:`\bar\omega_k` the true mean speed between the two edges. The
errors :math:`e` are fixed by the ring, hence periodic in the wheel angle.
Linearised about the sample itself, each sample is one linear measurement
of two of them,

.. math::
    \omega_k = \bar\omega_k - c_k\,(e_l - e_f) + v_k, \qquad c_k = \frac{\omega_k}{n p},

:math:`v_k` the capture timer's noise.

**Counting the teeth.** The teeth of each sample are counted from the
samples' own timing: the first edge of a sample is the one after the last
edge of the previous sample, and the time from that last edge to the sample
time is tracked without integrating any speed. The edges' span of a sample
is exactly :math:`n p / \omega_k` (the nominal pitches over the sample), so
the time since the last edge is the previous one plus the period, less the
pitch before the first edge (at the sample's speed, with its errors) and
less the span; the count is the one that puts it within the pitch after the
last edge, bounded by the period (the span is at most the period, the time
outside it at most two pitches). Where the position lies near an edge, the
last edge is the one of ``l - 1``, ``l``, ``l + 1`` that the errors explain
best: its innovation against a two-state speed filter (speed and rate, white
jerk) plus the prior that the position lies in its pitch (`TRACK_ANGLE_STD`). An
edge so chosen re-anchors the time to it.

**Learning a ring afresh.** Nothing in ideal speed samples reveals the
ring's angle at the start of a recording: only its error pattern does. A
wheel with no memory of its ring is learnt by a bank of `PHASES` Kalman
filters, started at angles spread evenly over one pitch, whose state is the
speed, its rate and the :math:`N` edge errors (constant): exact recursive
least squares for the errors, against the speed model as the reference, so
a coast of a second learns the ring to about a third of its spread. The last
edge of each filter's sample is chosen as above (with `ANGLE_STD`), and each
sample is corrected by the filter whose recent normalised innovations and
timing misfits are smallest (`SCORE_MEMORY_S`). A sample further than
`MAX_INNOVATION_STD` from the prediction (a lock, a bump) teaches nothing.
Once every wheel's best filter has learnt `PRUNE_SAMPLES` samples, the bank
keeps only its `SETTLED_PHASES` best filters per wheel: those run on exactly
as they would have, at about half the cost. Once the wheel's best filter
has learnt `SETTLED_SAMPLES` samples (or `SETTLED_MATCHED_SAMPLES` after
matching the memory, as below), its state (position, speed, errors and their
covariance, whose inverse is their information) goes to the tracker, its
`RACE` best filters that count the same edges racing on as positions (as
below), and the bank stops once no wheel needs it.

**Placing a remembered ring.** A `RingMemory` keeps each wheel's errors from
one restart (and one recording) to the next, since the ring stays with its
wheel. After a restart a wheel with a memory counts at `PHASES` positions
spread over one pitch, by the timing alone; after a lost count, from the
first sample it counts again (spread at the speed of the lock, they would
span several pitches). After `ACQUIRE` samples, and
every `ACQUIRE_EVERY` after, the last `TRY_SAMPLES` samples of every position
test every rotation of the remembered errors: the truncated chi-square
(`CLIP`) of the corrected speeds about a quadratic in time. A rotation is
taken when it beats every other but its two neighbours (a rotation by one
tooth is a position one pitch on) by `ROTATION_MARGIN`, and fits within
`ROTATION_CHI2` per sample given the memory's own doubt; the memory is then
the prior of the errors, an exact measurement of them from other samples.
With no rotation fitting after `ACQUIRE_FREE` samples (the ring changed, or
the memory is poor), the bank learns the ring afresh, and what it learns
replaces the memory at the fold. The positions that explain the samples
equally well (`TIE_CHI2`) count the same edges for now, but not for ever: up
to `RACE` of them, spread over that interval, run on for `RACE_SAMPLES`
samples, each sample corrected by the best scored; then only it remains.

**Tracking.** Once placed (or learnt), a wheel is tracked at one position:
the errors are known, and each sample costs a few dozen floating-point
operations in plain Python (numpy's call overhead would be most of the cost
of arrays this small). Every `WINDOW` samples the wheel adds them to the
errors' information: weighted least squares against a quadratic speed over
the window, the speed eliminated, so only the ring's pattern is learnt; the
errors are solved again, exact least squares of all seen since the restart
(by the information's Cholesky factor: the variances need only the
covariance's diagonal and row means). The wheels whose windows fill at the
same sample, as do most, are solved in one stack, and so are those that try
the memory's rotations at the same sample.
The count is lost in a sample period without two edges, and the wheel
starts again; a sample lost in between (a glitch dropped: a period longer
than `MAX_PERIOD_RATIO` times the median of the last `PERIOD_MEMORY`) teaches
nothing, and the count goes on from the tracked angle. After a gap the caller
resets.

At each restart and at the end of a recording (`ToneRingCorrector.fold`) the
errors as they stood when the wheel last rolled freely (`ROLLING_RATE_RADPS2`;
under the brakes they absorb some of the wheel's own dynamics) go back into
the memory.

On the paper campaign (seeds 2003-2005, 16 brakings in order, one memory),
the corrected speeds' relative error from the ring-free ones while braking
is 1.80e-4, against 2.25e-4 when the bank corrected every braking
(2.19e-4 against 2.54e-4 on the SUV, 1.89e-4 against 2.02e-4 on the
compact); uncorrected it is 1.9e-3. Past the first braking, it costs a ninth
of the bank's CPU per sample (``bench/tonering.py``).

References
----------
.. [1] S. Mueller, M. Uchanski, K. Hedrick, ASME JDSMC 125 (2003) 607.
"""

from __future__ import annotations

import math
from collections import deque
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.linalg import lapack
from scipy.special import ndtr

from tirefriction_ros.core.baseline import load_state
from tirefriction_ros.core.errors import TireFrictionError

if TYPE_CHECKING:
    from collections.abc import Mapping, Sequence, Sized

    from numpy.typing import NDArray


#: Positions per wheel, spread over one pitch, that count after a restart.
PHASES = 16
#: Power spectral density of the wheel's jerk in the speed filter, (rad/s^3)^2 s.
JERK_PSD = 1.0e3
#: Standard deviation of a sample's relative speed noise besides the ring: the timer, and the
#: linearised model's own error under a coarse ring (1e-4 would be the timer alone).
RELATIVE_NOISE = 1.0e-3
#: Prior standard deviation of an edge error, as a share of the pitch.
PRIOR_EDGE_ERROR = 0.03
#: Prior standard deviation of the wheel's speed about its first sample, rad/s.
PRIOR_SPEED_RADPS = 1.0
#: Prior standard deviation of the wheel's rate at the start, rad/s^2.
PRIOR_RATE_RADPS2 = 50.0
#: Standard deviation of the tracked angle when choosing a sample's last edge, pitch share:
#: in the learning bank, whose positions are as many as its filters ...
ANGLE_STD = 0.05
#: ... and once the errors are known, where one position is left.
TRACK_ANGLE_STD = 0.25
#: Slack of the lower bound on a sample's count, pitches: the ring's errors of the two
#: pitches outside the edges' span.
LEAST_SLACK = 0.1
#: Scale of a position's timing misfit in its score (how far the time since a sample's last
#: edge falls outside the pitch after it, when the errors chose that edge), pitch share.
EXCESS_STD = 0.02
#: Time constant of the score that picks the best of a wheel's racing positions, s.
SCORE_MEMORY_S = 0.5
#: Time constant of the smoothed wheel rate that tells rolling from braking, s.
RATE_MEMORY_S = 0.2
#: A sample whose normalised innovation exceeds this many standard deviations
#: (a lock, a glitch, a bump, not a tooth) teaches nothing.
MAX_INNOVATION_STD = 5.0
#: A period longer than this many times the usual one has lost samples: the count goes on
#: from the tracked angle.
MAX_PERIOD_RATIO = 1.5
#: The usual period is the median of this many recent ones: a burst of samples close
#: together, or a late one, does not move it.
PERIOD_MEMORY = 9
#: The sensor's period is first the stamps' mean over this many periods.
CLOCK_PERIODS = 20
#: The gain of the phase-locked loop by which the sample times and the sensor's period follow
#: the stamps: the stamps' jitter passes at this share.
CLOCK_GAIN = 0.05
#: Samples a wheel counts at every position before the memory's rotations are tried, and the
#: recent samples that try them.
ACQUIRE = 30
#: Samples between tries.
ACQUIRE_EVERY = 10
#: The most recent samples that try them.
TRY_SAMPLES = 60
#: Samples after which, without a fitting rotation, the errors are fitted afresh.
ACQUIRE_FREE = 100
#: Most truncated chi-square per sample of the rotation taken.
ROTATION_CHI2 = 1.0
#: Least chi-square by which it beats every rotation but its two neighbours.
ROTATION_MARGIN = 25.0
#: Normalised residual beyond which a sample is an outlier in these fits.
CLIP = 3.0
#: Positions whose chi-square is within this of the best explain the samples as well.
TIE_CHI2 = 1.0
#: At most this many of them race ...
RACE = 4
#: ... for this many samples.
RACE_SAMPLES = 50
#: Samples per learning window.
WINDOW = 40
#: What a wheel learnt goes into the memory as it stood when that wheel last rolled freely
#: (|smoothed rate| at most this, rad/s^2): under the brakes the errors absorb some of the
#: wheel's own dynamics.
ROLLING_RATE_RADPS2 = 2.0
#: Least standard deviation of a remembered edge error, pitch share: the memory stays open
#: to a ring that was miscounted once.
MEMORY_FLOOR = 0.002
#: Above this wheel rate (|smoothed rate|, about 0.06 g of a car's wheel; a coast's drag
#: is below 1) the learning bank holds its errors, rad/s^2: learnt while rolling, not under
#: the brakes; None learns always.
HOLD_RATE_RADPS2: float | None = None
#: Samples a bank's filter learns before its errors are matched to the ring memory, and
#: between tries.
MATCH_SAMPLES = 10
#: A rotation of the ring memory is taken by a bank's filter once its learnt errors
#: correlate with it at least this well (of 50 teeth, a wrong rotation's correlation has a
#: standard deviation of 0.14) ...
MATCH_CORRELATION = 0.6
#: ... and this much better than with any other rotation.
MATCH_MARGIN = 0.25
#: Once every wheel's best filter has learnt `PRUNE_SAMPLES` samples (or settled), the bank
#: keeps only this many filters per wheel (the best by score) until a count is lost again:
#: the bank's cost falls with it.
SETTLED_PHASES = 4
#: Samples after which the bank keeps only `SETTLED_PHASES` filters per wheel, settled or
#: not: those kept run on as they would have (a push costs about half: most of its cost is
#: numpy's per call, not the filters' arithmetic).
PRUNE_SAMPLES = 100
#: A bank's filter has settled after learning this many samples, once matched to the
#: memory, and hands its wheel to the tracker ...
SETTLED_MATCHED_SAMPLES = 50
#: ... and this many without.
SETTLED_SAMPLES = 200

#: The last-edge candidates around the predicted one, and the bounds of their pitches.
_NEIGHBOURS = np.array([-1, 0, 1], dtype=np.intp)[:, None]
_BOUNDS = np.array([-1, 0, 1, 2], dtype=np.intp)[:, None]

_SQRT2 = math.sqrt(2.0)
# the per-sample loop's functions, looked up once, and the constants its steps share: dt,
# the speed filter's process noise, the decays of the rate and of the score, the pitch,
# the teeth, and the scale of the angle's prior
_Steps = tuple[float, float, float, float, float, float, float, int, float]
_ceil, _erfc, _floor, _log, _INF = math.ceil, math.erfc, math.floor, math.log, math.inf
# what a wheel's corrector is doing: counting at every position, a rotation of the memory
# still to be found; learning its ring afresh in the bank; tracking one position
_COUNTING, _LEARNING, _TRACKING = 0, 1, 2
_MAX_NIS = MAX_INNOVATION_STD**2


def _centred(e: NDArray[np.float64], pe: NDArray[np.float64],
             ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Edge errors ``e`` (..., N) less their mean, and those differences' variances.

    ``pe`` (..., N, N) is the errors' covariance. Only differences of the
    errors are measured: their mean carries the prior's variance, which a
    pattern to be matched must not.
    """
    var = (np.einsum('...jj->...j', pe) - 2.0 * pe.mean(axis=-1)
           + pe.mean(axis=(-2, -1))[..., None])
    return e - e.mean(axis=-1, keepdims=True), np.maximum(var, 0.0)


def _solved(info: NDArray[np.float64], eta: NDArray[np.float64],
            ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The errors of information ``info`` (N, N) and vector ``eta``, and `_centred` variances.

    By the Cholesky factor :math:`L` of the information, without the whole
    covariance :math:`P = L^{-T} L^{-1}`: its diagonal is the column sums of
    :math:`(L^{-1})^2`, and its row means come from :math:`P 1`.

    Examples
    --------
    >>> info = np.array([[4.0, 1.0], [1.0, 3.0]])
    >>> e, v = _solved(info, np.array([1.0, 2.0]))
    >>> cov = np.linalg.inv(info)
    >>> bool(np.allclose(e, cov @ [1.0, 2.0]) and np.allclose(v, _centred(e, cov)[1]))
    True

    An information that is not positive definite is inverted as it is:

    >>> odd = np.array([[1.0, 2.0], [2.0, 1.0]])
    >>> bool(np.allclose(_solved(odd, np.array([1.0, 0.0]))[0], np.linalg.inv(odd) @ [1.0, 0.0]))
    True
    """
    factor, failed = lapack.dpotrf(info, lower=True, clean=True)
    if failed:
        cov = np.asarray(np.linalg.inv(info), dtype=np.float64)  # not positive definite
        e = cov @ eta
        return e, _centred(e, cov)[1]
    inverse, _ = lapack.dtrtri(factor, lower=True)
    n = eta.size
    # L^-1 [eta, 1], then P [eta, 1] = L^-T L^-1 [eta, 1]
    half = inverse @ np.column_stack([eta, np.ones(n)])
    both = inverse.T @ half
    diagonal = np.einsum('ij,ij->j', inverse, inverse)
    var = diagonal - 2.0 * both[:, 1] / n + (half[:, 1] @ half[:, 1]) / n**2
    return both[:, 0], np.maximum(var, 0.0)


class _Period:
    """The usual sample period, by which a longer one has lost samples (`MAX_PERIOD_RATIO`).

    Examples
    --------
    >>> period = _Period()
    >>> [period.lost(dt) for dt in (0.01, 0.002, 0.01, 0.01, 0.025, 0.01)]
    [False, False, False, False, True, False]
    """

    def __init__(self) -> None:
        self._recent: deque[float] = deque(maxlen=PERIOD_MEMORY)

    def lost(self, dt_s: float) -> bool:
        """Whether a period of ``dt_s`` lost samples; it then joins the recent ones."""
        recent = sorted(self._recent)
        lost = bool(recent) and dt_s > MAX_PERIOD_RATIO * recent[len(recent) // 2]
        if dt_s > 0.0:
            self._recent.append(dt_s)
        return lost


class _SampleClock:
    """The sensor's sample times, from stamps that may jitter about them.

    An ABS sensor samples at a fixed period; a stamp taken on receipt adds
    the bus's and the scheduler's jitter, which the counting of the teeth
    (it reads the period as the time between two samples' edges) would take
    for the wheel's motion. So each sample's time is a whole number of the
    sensor's periods after the last one's, the number nearest its stamp.
    The period is first the stamps' mean over `CLOCK_PERIODS` periods, each
    counted as the whole number of their median nearest it (a burst as
    none); then a phase-locked loop (`CLOCK_GAIN`, critically damped) makes
    the times and the period follow the stamps, so that the sensor's clock
    and the stamps' may drift apart slowly while the jitter passes at that
    share. A
    stamp within half a period of the last time (a burst) keeps its own
    time; `PERIOD_MEMORY` samples in a row off the period (the rate changed)
    start the estimate again. Until the period is known, and for regular
    stamps, the times are the stamps.

    Examples
    --------
    Stamps 10 ms apart, each up to 0.5 ms late or early, the last after a
    lost sample:

    >>> clock = _SampleClock()
    >>> jitter = np.random.default_rng(0).uniform(-5e-4, 5e-4, 60)
    >>> stamps = [0.01 * k + j for k, j in enumerate(jitter)]
    >>> stamps[-1] += 0.01
    >>> times = [clock.time(t) for t in stamps]
    >>> [round(1e3 * (b - a), 1) for a, b in zip(times[-4:], times[-3:])]
    [10.0, 10.0, 20.0]
    """

    def __init__(self) -> None:
        self._stamps: list[float] = []
        self._time = 0.0
        self._period: float | None = None
        self._irregular = 0

    def time(self, stamp_s: float) -> float:
        """The sensor's time of the sample stamped ``stamp_s``, s."""
        stamp_s = float(stamp_s)
        period = self._period
        if period is None:
            self._stamps.append(stamp_s)
            self._time = stamp_s
            if len(self._stamps) > CLOCK_PERIODS:
                dt = np.diff(self._stamps)
                median = float(np.median(dt))
                if median > 0.0:
                    # a burst, under half the median, is none of the sensor's periods
                    counts = np.round(dt / median)
                    whole = counts >= 1.0
                    if whole.any():
                        self._period = float(dt[whole].sum() / counts[whole].sum())
                self._stamps = [] if self._period is not None else self._stamps[1:]
            return stamp_s
        ahead = stamp_s - self._time
        n = round(ahead / period)
        self._irregular = 0 if n == 1 else self._irregular + 1
        if self._irregular >= PERIOD_MEMORY:
            # so many samples in a row off the period: the sensor's rate changed
            self._period, self._stamps, self._irregular = None, [stamp_s], 0
            self._time = max(stamp_s, self._time)
            return self._time
        if n < 1:
            return max(stamp_s, self._time)
        residual = ahead - n * period
        self._time += n * period + CLOCK_GAIN * residual
        self._period = period + CLOCK_GAIN**2 / 4.0 * residual / n
        return self._time


class RingStateError(TireFrictionError):
    """A ring-memory state that cannot be used: of other rings, or not the right numbers."""


class RingMemory:
    """What a vehicle's tone rings are known to be, carried from one recording to the next.

    The edge errors of each wheel's ring (mean 0) and their variances, in the
    memory's own numbering of the teeth. A ring is physical: it stays with the
    car, but where it stood when a recording started does not. So a corrector
    matches its learnt errors to the memory's rotations (`MATCH_CORRELATION`), takes
    the memory in as a measurement of its errors once one rotation fits, and
    gives back what it learnt (`ToneRingCorrector.fold`).

    Parameters
    ----------
    teeth : int
        Teeth per revolution.
    n_wheels : int
        Wheels.

    Examples
    --------
    >>> m = RingMemory(50, 4)
    >>> m.known.tolist()
    [False, False, False, False]
    """

    def __init__(self, teeth: int, n_wheels: int) -> None:
        self.errors_rad = np.zeros((n_wheels, teeth))
        self.variance_rad2 = np.full((n_wheels, teeth), np.inf)
        self.known = np.zeros(n_wheels, dtype=bool)
        #: Recordings (or restarts) whose learnt errors went into each wheel's memory.
        self.folds = np.zeros(n_wheels, dtype=np.intp)
        #: Times a wheel's filters found the memory's rotation.
        self.matches = np.zeros(n_wheels, dtype=np.intp)

    def fits(self, teeth: int, n_wheels: int) -> bool:
        """Whether this memory is of ``n_wheels`` rings of ``teeth`` teeth."""
        return self.errors_rad.shape == (n_wheels, teeth)

    def copy(self) -> RingMemory:
        """An independent copy."""
        out = RingMemory(self.errors_rad.shape[1], self.errors_rad.shape[0])
        out.assign(self)
        return out

    def to_state(self) -> dict[str, Any]:
        """A JSON-ready document of the memory (`from_state` reads it back)."""
        def rows(values: NDArray[np.float64]) -> list[list[float] | None]:
            return [v.tolist() if known else None
                    for v, known in zip(values, self.known, strict=True)]
        return {
            'teeth': int(self.errors_rad.shape[1]), 'wheels': int(self.errors_rad.shape[0]),
            'errors_rad': rows(self.errors_rad), 'variance_rad2': rows(self.variance_rad2),
            'folds': self.folds.tolist(), 'matches': self.matches.tolist(),
        }

    @classmethod
    def from_state(cls, state: Mapping[str, Any], teeth: int, n_wheels: int) -> RingMemory:
        """The memory a `to_state` document holds, for ``n_wheels`` rings of ``teeth`` teeth.

        Raises
        ------
        RingStateError
            If the document is of other rings, or its numbers are not finite
            (the variances positive).
        """
        if state.get('teeth') != teeth or state.get('wheels') != n_wheels:
            msg = (f"ring state of {state.get('wheels')!r} rings of {state.get('teeth')!r} "
                   f'teeth, expected {n_wheels} of {teeth}')
            raise RingStateError(msg)
        out = cls(teeth, n_wheels)
        try:
            for w, (e, v) in enumerate(zip(state['errors_rad'], state['variance_rad2'],
                                           strict=True)):
                if e is None and v is None:
                    continue
                errors = np.asarray(e, dtype=np.float64)
                variance = np.asarray(v, dtype=np.float64)
                if (errors.shape != (teeth,) or variance.shape != (teeth,)
                        or not np.all(np.isfinite(errors)) or not np.all(variance > 0)
                        or not np.all(np.isfinite(variance))):
                    msg = f'ring state of wheel {w} is not {teeth} finite errors and variances'
                    raise RingStateError(msg)
                out.errors_rad[w], out.variance_rad2[w], out.known[w] = errors, variance, True
            out.folds[:] = np.asarray(state['folds'], dtype=np.intp)
            out.matches[:] = np.asarray(state['matches'], dtype=np.intp)
        except (KeyError, TypeError, ValueError) as err:
            msg = f'ring state is malformed: {err}'
            raise RingStateError(msg) from None
        return out

    @classmethod
    def read(cls, path: str, teeth: int, n_wheels: int) -> RingMemory | None:
        """The memory kept in the state file ``path`` (`to_state`); None while there is none.

        Raises
        ------
        BaselineStateError
            If the file cannot be read or holds no JSON object.
        RingStateError
            If it holds other rings or damaged numbers (`from_state`).
        """
        state = load_state(path, 'tone-ring')
        return None if state is None else cls.from_state(state, teeth, n_wheels)

    def assign(self, other: RingMemory) -> None:
        """Take ``other``'s contents."""
        self.errors_rad = other.errors_rad.copy()
        self.variance_rad2 = other.variance_rad2.copy()
        self.known = other.known.copy()
        self.folds = other.folds.copy()
        self.matches = other.matches.copy()




def _memory_of(memory: RingMemory | None, teeth: int, n_wheels: int) -> RingMemory:
    """``memory`` (a new, empty one if None), checked to be of ``n_wheels`` rings of ``teeth``."""
    out = RingMemory(teeth, n_wheels) if memory is None else memory
    if not out.fits(teeth, n_wheels):
        msg = f'ring memory of shape {out.errors_rad.shape}, expected {(n_wheels, teeth)}'
        raise ValueError(msg)
    return out


def _rotations(teeth: int) -> NDArray[np.intp]:
    """The rotations of a ring's teeth: row r holds (j + r) mod N."""
    return (np.arange(teeth)[None, :] + np.arange(teeth)[:, None]) % teeth


class _LearningBank:
    """Edge errors learnt from nothing: a bank of Kalman filters per wheel (module docstring).

    Parameters
    ----------
    teeth : int
        Teeth per revolution of the tone rings.
    n_wheels : int
        Wheels (columns of the speed vector).
    min_speed_radps : float
        Below this a wheel neither learns nor is corrected.
    phases : int, optional
        Filters per wheel, started at angles spread over one pitch. Default `PHASES`.
    memory : RingMemory, optional
        The rings as known from earlier recordings; updated in place as this
        corrector learns (`fold`). Default: a new, empty one.

    Examples
    --------
    >>> c = _LearningBank(50, 1, 5.0)
    >>> c.push(0.01, np.array([60.0]))
    array([60.])
    """

    def __init__(self, teeth: int, n_wheels: int, min_speed_radps: float,
                 phases: int = PHASES, memory: RingMemory | None = None) -> None:
        self.teeth = int(teeth)
        self.n_wheels = int(n_wheels)
        self.full_phases = int(phases)
        self.phases = self.full_phases
        self.pitch = 2.0 * math.pi / self.teeth
        self.min_speed_radps = float(min_speed_radps)
        self.updates = 0
        self.memory = _memory_of(memory, self.teeth, self.n_wheels)
        self._x = np.zeros((0, self.teeth + 2))
        self._turn = _rotations(self.teeth)
        self.reset()

    def reset(self) -> None:
        """Forget the angles: after a gap the phase of the ring is lost (`memory` keeps it)."""
        if self._x.shape[0]:
            self.fold()
        self.phases = self.full_phases
        b, d = self.n_wheels * self.phases, self.teeth + 2
        self._x = np.zeros((b, d))
        self._p = np.zeros((b, d, d))
        self._since: NDArray[np.float64] | None = None
        self._last_edge = np.zeros(b, dtype=np.intp)
        self._score = np.zeros(b)
        self._rate = np.zeros(b)
        self._locked = np.zeros(b, dtype=bool)
        self._best = np.zeros(self.n_wheels, dtype=np.intp)
        self._learnt = np.zeros(b, dtype=np.intp)
        self._rotation = np.full(b, -1, dtype=np.intp)
        # each wheel's best filter as it last rolled freely: whether there is one, its row
        # (-1 once the bank no longer holds it), rotation, centred errors and variances
        self._has_rolled = np.zeros(self.n_wheels, dtype=bool)
        self._rolled = np.full(self.n_wheels, -1, dtype=np.intp)
        self._rolled_rotation = np.full(self.n_wheels, -1, dtype=np.intp)
        self._rolled_x = np.zeros((self.n_wheels, self.teeth))
        self._rolled_p = np.zeros((self.n_wheels, self.teeth, self.teeth))
        self._last_s = 0.0
        self._period = _Period()

    def _restart(self, rows: NDArray[np.bool_], raw: NDArray[np.float64]) -> None:
        """Start the filters of ``rows`` afresh at speed ``raw``, angles over one pitch."""
        e = np.arange(2, self.teeth + 2)
        self._x[rows] = 0.0
        self._x[rows, 0] = raw[rows]
        self._p[rows] = 0.0
        sel = np.flatnonzero(rows)
        self._p[sel[:, None], e, e] = (PRIOR_EDGE_ERROR * self.pitch) ** 2
        self._p[sel, 0, 0] = PRIOR_SPEED_RADPS ** 2
        self._p[sel, 1, 1] = PRIOR_RATE_RADPS2 ** 2
        assert self._since is not None
        offset = (np.arange(self.n_wheels * self.phases) % self.phases + 0.5) / self.phases
        self._since[sel] = offset[sel] * self.pitch / np.maximum(raw[sel], 1e-9)
        self._last_edge[sel] = 0
        self._score[sel] = 0.0
        self._rate[sel] = 0.0
        self._locked[sel] = False
        self._learnt[sel] = 0
        self._rotation[sel] = -1
        self._has_rolled[np.unique(sel // self.phases)] = False

    @property
    def errors(self) -> NDArray[np.float64]:
        """Learnt edge errors of each wheel's best filter, rad, mean 0; shape (wheels, teeth)."""
        rows = np.arange(self.n_wheels) * self.phases + self._best
        e = self._x[rows, 2:]
        return np.asarray(e - e.mean(axis=1, keepdims=True), dtype=np.float64)

    def push(self, t_s: float, omega: NDArray[np.float64]) -> NDArray[np.float64]:
        """Correct one sample of wheel speeds (rad/s) at time ``t_s``; learn from it.

        Each sample is corrected with the errors learnt from the earlier ones,
        then teaches the filters.
        """
        omega = np.asarray(omega, dtype=np.float64)
        if self._since is None:
            raw = np.repeat(omega, self.phases)
            self._since = np.zeros(raw.size)
            self._last_s = t_s
            self._restart(np.ones(raw.size, dtype=bool), raw)
            return omega
        p = self.pitch
        dt = t_s - self._last_s
        if self.phases < self.full_phases:
            counting = (omega * dt > 1.5 * p) & (omega > self.min_speed_radps)
            if np.any(~counting & self._locked.reshape(self.n_wheels, -1).any(axis=1)):
                self._expand()  # a wheel starts again: all its phases
        ph, n_teeth = self.phases, self.teeth
        raw = np.repeat(omega, ph)
        b = raw.size
        rows = np.arange(b)
        self._last_s = t_s
        skipped = self._period.lost(dt)
        # two edges at least in the period, and fast enough to count them
        counted = (raw * dt > 1.5 * p) & (raw > self.min_speed_radps)
        lost = ~counted & self._locked
        if lost.any():
            # the count of the edges is lost: the wheel starts again once it is fast enough;
            # what its best filter learnt goes into the memory first
            self.fold(np.asarray(lost.reshape(self.n_wheels, ph).any(axis=1), dtype=bool))
            self._restart(lost, raw)
        # a lost sample: its edges were not seen, the count goes on from the angle
        tracked = counted & (not skipped)
        x, cov = self._x, self._p
        # predict: w' = w + wdot dt, wdot' = wdot + jerk; P = F P F^T + Q
        x[:, 0] += x[:, 1] * dt
        cov[:, 0, :] += dt * cov[:, 1, :]
        cov[:, :, 0] += dt * cov[:, :, 1]
        cov[:, :2, :2] += JERK_PSD * np.array([[dt**3 / 3.0, dt**2 / 2.0], [dt**2 / 2.0, dt]])
        first = self._last_edge + 1
        fi = first % n_teeth + 2
        # the sensor's position past the first edge, re-anchored on the samples: the time
        # since the last edge counted, plus the period, less the pitch between that edge
        # and the first of this sample (its learnt errors), at this sample's speed
        since = self._since
        assert since is not None
        speed = np.maximum(raw, 1e-9)
        lpi = self._last_edge % n_teeth + 2
        # that pitch passed half a period before the span's mean speed: at the rate's speed
        gap_speed = np.maximum(speed - np.where(self._locked, x[:, 1], 0.0) * 0.5 * dt, 1e-9)
        gap = (p + x[rows, fi] - x[rows, lpi]) / gap_speed
        theta = first * p + (since + dt - gap) * speed
        # N pitches over the edges' span, at most the period (and a timer tick): a bound
        pitches = raw * dt / p
        most = first + np.floor(pitches + 1e-3).astype(np.intp)
        # and the time outside the span, before its first edge and after its last, is at
        # most two pitches (with their errors): so the count is one of two
        least = first + np.ceil(pitches - 2.0 - LEAST_SLACK).astype(np.intp)
        noise = (RELATIVE_NOISE * raw) ** 2
        predicted = np.floor(theta / p).astype(np.intp)
        # the last edge: one of three around the predicted one, by its innovation and the
        # prior that the true angle lies in its pitch, given theta ~ N(theta, sigma^2)
        candidates = predicted + _NEIGHBOURS
        cost = self._cost(candidates, first, fi, raw, noise, rows)
        below = ndtr(((predicted + _BOUNDS) * p - theta) / (ANGLE_STD * p))
        cost -= np.log(np.maximum(below[1:] - below[:-1], 1e-300))
        cost[(candidates <= first) | (candidates > most)] = np.inf
        pick = np.argmin(cost, axis=0)
        last = np.where(np.isfinite(cost[pick, rows]), candidates[pick, rows], predicted)
        last = np.minimum(np.maximum(last, least, out=last), most)
        last = np.maximum(last, first + 1, out=last)
        n = (last - first).astype(np.float64)
        li = last % n_teeth + 2
        # Eq. of the module docstring: w_bar = w_k (1 + (e_l - e_f) / (n p))
        de = x[rows, li] - x[rows, fi]
        corrected = np.where(tracked, raw * (1.0 + de / (n * p)), raw)
        # update with H = [1, 0, ..., -c at l, +c at f], c = w_k / (n p)
        c = np.where(tracked, raw / (n * p), 0.0)
        ph_col, s, innovation = self._innovation(c, li, fi, raw, noise, rows)
        nis = innovation * innovation / s
        # the errors learn from a plausible sample while rolling; the speed follows every one
        ok = tracked & (nis < MAX_INNOVATION_STD**2)
        learn = ok
        if HOLD_RATE_RADPS2 is not None:
            learn = ok & (np.abs(self._rate) <= HOLD_RATE_RADPS2)
        gain = np.where(tracked[:, None], ph_col / s[:, None], 0.0)
        held = tracked & ~learn
        if held.any():
            gain[held, 2:] = 0.0
            # Joseph form, for a gain that leaves the errors alone:
            # P = P - K (P H^T)^T - (P H^T) K^T + S K K^T
            cov -= gain[:, :, None] * ph_col[:, None, :]
            cov -= ph_col[:, :, None] * gain[:, None, :]
            cov += s[:, None, None] * gain[:, :, None] * gain[:, None, :]
        else:
            # the optimal gain: P -= K (P H^T)^T
            np.subtract(cov, np.einsum('bi,bj->bij', gain, ph_col), out=cov)
        # x += K nu
        x += gain * innovation[:, None]
        # the smoothed rate: first-order low pass of the filtered one
        r = math.exp(-dt / RATE_MEMORY_S)
        self._rate = np.where(tracked, r * self._rate + (1.0 - r) * x[:, 1], self._rate)
        # the time since the last edge: the period less the edges' span (exact: n p / w_k)
        # and the gaps before it; it lies within one pitch of that edge
        li_next = (last + 1) % n_teeth + 2
        window = (p + x[rows, li_next] - x[rows, li]) / speed
        after = since + dt - gap - n * p / speed
        # an edge chosen by the errors, not by the timing: the time is re-anchored to it,
        # and the filter scored by how far (a share of the pitch) its timing was out
        excess = (np.maximum(-after, 0.0) + np.maximum(after - window, 0.0)) * speed / p
        after = np.minimum(np.maximum(after, 1e-3 * window), (1.0 - 1e-3) * window)
        # a sample not counted: the count goes on from the time since the last edge
        drift = np.floor(theta / p).astype(np.intp)
        self._since = np.where(tracked, after, (theta - drift * p) / speed)
        self._last_edge = np.where(tracked, last, drift)
        self._locked |= learn
        self._learnt += learn
        # a filter that has learnt enough tries, now and then, to place the memory's ring
        tries = (learn & (self._rotation < 0) & self.memory.known[rows // ph]
                 & (self._learnt % MATCH_SAMPLES == 0))
        if tries.any():
            self._match(np.flatnonzero(tries))
        # each wheel's best filter: the smallest recent normalised innovations and timing misfits
        a = math.exp(-dt / SCORE_MEMORY_S)
        misfit = (np.minimum(nis, MAX_INNOVATION_STD**2)
                  + np.minimum(excess / EXCESS_STD, MAX_INNOVATION_STD) ** 2)
        self._score = np.where(tracked, a * self._score + (1.0 - a) * misfit, self._score)
        self._best = np.argmin(self._score.reshape(self.n_wheels, ph), axis=1)
        best = np.arange(self.n_wheels) * ph + self._best
        rolling = best[tracked[best] & (np.abs(self._rate[best]) <= ROLLING_RATE_RADPS2)
                       & (self._learnt[best] >= MATCH_SAMPLES)]
        if rolling.size:
            # its state is kept as it is; centred only when folded
            wheels = rolling // ph
            self._has_rolled[wheels] = True
            self._rolled[wheels] = rolling
            self._rolled_rotation[wheels] = self._rotation[rolling]
            self._rolled_x[wheels] = x[rolling, 2:]
            self._rolled_p[wheels] = cov[rolling, 2:, 2:]
        if learn.any():
            self.updates += 1
        out = np.asarray(corrected[best], dtype=np.float64)
        if ph > SETTLED_PHASES and (self._learnt[best].min() >= PRUNE_SAMPLES
                                    or self.settled.all()):
            self._prune()
        return out

    @property
    def settled(self) -> NDArray[np.bool_]:
        """Whether each wheel's best filter has settled (`SETTLED_SAMPLES`)."""
        best = np.arange(self.n_wheels) * self.phases + self._best
        return np.asarray(np.where(self._rotation[best] >= 0,
                                   self._learnt[best] >= SETTLED_MATCHED_SAMPLES,
                                   self._learnt[best] >= SETTLED_SAMPLES), dtype=bool)

    def _prune(self) -> None:
        """Keep each wheel's `SETTLED_PHASES` best filters, the best first."""
        scores = self._score.reshape(self.n_wheels, self.phases)
        order = np.argsort(scores, axis=1, kind='stable')[:, :SETTLED_PHASES]
        self._keep(order + (np.arange(self.n_wheels) * self.phases)[:, None])

    def _expand(self) -> None:
        """Back to `full_phases` filters per wheel: the kept ones, then copies of the best."""
        fill = np.repeat(self._best[:, None], self.full_phases - self.phases, axis=1)
        own = np.arange(self.n_wheels)[:, None] * self.phases
        self._keep(np.concatenate([own + np.arange(self.phases), own + fill], axis=1))

    def _keep(self, rows: NDArray[np.intp]) -> None:
        """Rebuild the bank from ``rows`` (wheels by phases, rows of the present bank)."""
        flat = rows.reshape(-1)
        for name in ('_x', '_p', '_since', '_last_edge', '_score', '_rate', '_locked',
                     '_learnt', '_rotation'):
            setattr(self, name, getattr(self, name)[flat])
        # each wheel's rolling snapshot names its row: the first copy of it
        rolled = self._rolled
        for w in np.flatnonzero(self._has_rolled & (rolled >= 0)):
            at = np.flatnonzero(rows[w] == rolled[w])
            rolled[w] = w * rows.shape[1] + at[0] if at.size else -1
        self.phases = rows.shape[1]
        self._best = np.argmin(self._score.reshape(self.n_wheels, self.phases), axis=1)

    def fold(self, wheels: NDArray[np.bool_] | None = None) -> None:
        """Put what each wheel's best filter had learnt into `memory` (all wheels by default).

        The filter is taken as it stood when its wheel last rolled freely
        (`ROLLING_RATE_RADPS2`). A filter matched to the memory already holds
        it, fused with this recording's samples: its errors replace the
        memory's. A wheel without memory takes the filter's errors as they
        are, in that filter's numbering. A filter that never matched the
        memory leaves it alone.
        """
        mem, n_teeth = self.memory, self.teeth
        chosen = np.ones(self.n_wheels, dtype=bool) if wheels is None else wheels
        for w in np.flatnonzero(chosen & self._has_rolled):
            row, rotation = self._rolled[w], self._rolled_rotation[w]
            if rotation < 0 and row >= 0:
                rotation = self._rotation[row]  # matched since: its numbering is the same
            if rotation < 0:
                if mem.known[w]:
                    continue
                rotation = 0
                if row >= 0:
                    self._rotation[row] = 0
            # filter tooth j is the memory's tooth j + rotation
            at = (np.arange(n_teeth) + rotation) % n_teeth
            e, v = _centred(self._rolled_x[w], self._rolled_p[w])
            mem.errors_rad[w, at] = e
            mem.variance_rad2[w, at] = np.maximum(v, (MEMORY_FLOOR * self.pitch) ** 2)
            mem.known[w] = True
            mem.folds[w] += 1

    def _match(self, sel: NDArray[np.intp]) -> None:
        """Find the memory's rotation for the filters ``sel``; where one fits, take it in.

        The remembered errors are a measurement of the filter's centred
        errors, independent of this recording's samples, so the update is an
        exact Kalman update with the memory's variances as the noise.
        """
        mem, n_teeth = self.memory, self.teeth
        wheel = sel // self.phases
        e, v = _centred(self._x[sel, 2:], self._p[sel, 2:, 2:])
        # rotation r: the filter's tooth j is the memory's tooth (j + r) mod N
        m = mem.errors_rad[wheel][:, self._turn]
        mv = mem.variance_rad2[wheel][:, self._turn]
        # the filter's own variances overstate its doubt (its prior is wide): the pattern's
        # correlation, weighted by both, decides
        weight = np.reciprocal(np.add(v[:, None, :], mv, out=mv), out=mv)
        wm = weight * m
        correlation = np.einsum('nrj,nj->nr', wm, e) / np.sqrt(
            np.einsum('nrj,nj->nr', weight, e * e) * np.einsum('nrj,nrj->nr', wm, m) + 1e-300)
        order = np.argsort(-correlation, axis=1)
        best = order[:, 0]
        k = np.arange(sel.size)
        first, second = correlation[k, best], correlation[k, order[:, 1]]
        fits = (first >= MATCH_CORRELATION) & (first - second >= MATCH_MARGIN)
        if not fits.any():
            return
        sel, k, best = sel[fits], k[fits], best[fits]
        at = (np.arange(n_teeth) + best[:, None]) % n_teeth
        z = m[k, best]
        r = mem.variance_rad2[wheel[fits][:, None], at]
        cov = self._p[sel]
        # H = [0, 0, I - 1 1^T / N]: the centred errors
        ph_t = cov[:, :, 2:] - cov[:, :, 2:].mean(axis=2, keepdims=True)
        s = ph_t[:, 2:, :] - ph_t[:, 2:, :].mean(axis=1, keepdims=True)
        s[:, np.arange(n_teeth), np.arange(n_teeth)] += r
        gain = np.linalg.solve(s, ph_t.transpose(0, 2, 1)).transpose(0, 2, 1)
        self._x[sel] += np.einsum('ndt,nt->nd', gain, z - e[fits])
        cov -= np.einsum('ndt,net->nde', gain, ph_t)
        self._p[sel] = 0.5 * (cov + cov.transpose(0, 2, 1))
        self._rotation[sel] = best
        for w in np.unique(wheel[fits]):
            mem.matches[w] += 1

    def _cost(self, last: NDArray[np.intp], first: NDArray[np.intp], fi: NDArray[np.intp],
              raw: NDArray[np.float64], noise: NDArray[np.float64], rows: NDArray[np.intp],
              ) -> NDArray[np.float64]:
        """Negative log-likelihood of the sample if ``last`` were its last edge.

        ``last`` holds candidates by rows (any leading shape over the bank).

        Only the innovation's variance is needed, not the whole of P H^T: three
        entries of each row, in the order `_innovation` sums them.
        """
        x, cov = self._x, self._p
        c = raw / (np.maximum(last - first, 1) * self.pitch)
        li = last % self.teeth + 2
        h0 = cov[:, 0, 0] - c * cov[rows, 0, li] + c * cov[rows, 0, fi]
        hl = cov[rows, li, 0] - c * cov[rows, li, li] + c * cov[rows, li, fi]
        hf = cov[rows, fi, 0] - c * cov[rows, fi, li] + c * cov[rows, fi, fi]
        s = h0 - c * hl + c * hf + noise
        innovation = raw - (x[:, 0] - c * (x[rows, li] - x[rows, fi]))
        return np.asarray(0.5 * np.minimum(innovation * innovation / s, 50.0), dtype=np.float64)

    def _innovation(
        self, c: NDArray[np.float64], li: NDArray[np.intp], fi: NDArray[np.intp],
        raw: NDArray[np.float64], noise: NDArray[np.float64], rows: NDArray[np.intp],
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """P H^T, the innovation's variance and the innovation, for H = [1, 0, .., -c, .., c]."""
        x, cov = self._x, self._p
        ph_col = cov[:, :, 0] - c[:, None] * cov[rows, :, li] + c[:, None] * cov[rows, :, fi]
        s = ph_col[:, 0] - c * ph_col[rows, li] + c * ph_col[rows, fi] + noise
        innovation = raw - (x[:, 0] - c * (x[rows, li] - x[rows, fi]))
        return ph_col, s, innovation



def _by_length(lists: Sequence[Sized]) -> list[list[int]]:
    """The indices of ``lists``, grouped by length: each group stacks into one array.

    Examples
    --------
    >>> _by_length([[1, 2], [3], [4, 5], []])
    [[3], [1], [0, 2]]
    """
    lengths = [len(item) for item in lists]
    return [[i for i, n in enumerate(lengths) if n == length] for length in sorted(set(lengths))]


def _tied_run(chi2: NDArray[np.float64], tol: float) -> NDArray[np.intp]:
    """The positions (on the circle of one pitch) within ``tol`` of the best, as one run.

    The run starts after the largest gap of the circle, so that a run that
    wraps past the last position stays in order; all positions tied give the
    best alone.
    """
    ph = chi2.size
    tied = np.flatnonzero(chi2 <= chi2.min() + tol)
    if tied.size == ph:
        return np.array([int(np.argmin(chi2))], dtype=np.intp)
    gaps = np.diff(np.concatenate([tied, tied[:1] + ph]))
    start = (int(np.argmax(gaps)) + 1) % tied.size
    return np.asarray(np.concatenate([tied[start:], tied[:start] + ph]) % ph, dtype=np.intp)


class _Position:
    """One hypothesis of where a wheel's sensor stands: its count, speed filter and score."""

    __slots__ = ('last', 'locked', 'p00', 'p01', 'p11', 'rate', 'samples', 'score', 'since',
                 'w', 'wd')

    def __init__(self, since_s: float, raw: float) -> None:
        #: Time from the last edge counted to the last sample, s; that edge's number.
        self.since = since_s
        self.last = 0
        #: The speed filter: speed, rate and their covariance.
        self.w = raw
        self.wd = 0.0
        self.p00 = PRIOR_SPEED_RADPS ** 2
        self.p01 = 0.0
        self.p11 = PRIOR_RATE_RADPS2 ** 2
        #: The rate smoothed over `RATE_MEMORY_S`; whether a sample was counted yet.
        self.rate = 0.0
        self.locked = False
        #: The samples to learn from: time, speed, c_k, last and first edge (mod N).
        self.samples: list[tuple[float, float, float, int, int]] = []
        self.score = 0.0


class ToneRingCorrector:
    """Per-tooth correction of the ABS speeds of several wheels (module docstring).

    Parameters
    ----------
    teeth : int
        Teeth per revolution of the tone rings.
    n_wheels : int
        Wheels (columns of the speed vector).
    min_speed_radps : float
        Below this a wheel neither learns nor is corrected.
    phases : int, optional
        Positions per wheel counted after a restart. Default `PHASES`.
    memory : RingMemory, optional
        The rings as known from earlier recordings; updated in place as this
        corrector learns (`fold`). Default: a new, empty one.

    Examples
    --------
    >>> c = ToneRingCorrector(50, 1, 5.0)
    >>> c.push(0.01, np.array([60.0]))
    array([60.])
    """

    def __init__(self, teeth: int, n_wheels: int, min_speed_radps: float,
                 phases: int = PHASES, memory: RingMemory | None = None) -> None:
        self.teeth = int(teeth)
        self.n_wheels = int(n_wheels)
        self.phases = int(phases)
        self.pitch = 2.0 * math.pi / self.teeth
        self.min_speed_radps = float(min_speed_radps)
        self.memory = _memory_of(memory, self.teeth, self.n_wheels)
        self._turn = _rotations(self.teeth)
        # an error's variance at the prior (`_restart`), and two of them as `_count` adds them
        self._prior = (PRIOR_EDGE_ERROR * self.pitch) ** 2
        self._twice_prior = self._prior + self._prior
        self._started = False
        self.reset()

    def reset(self) -> None:
        """Forget the angles: after a gap the phase of the ring is lost (`memory` keeps it)."""
        if self._started:
            self.fold()
        self._started = False
        n, w = self.teeth, self.n_wheels
        self._mode = [_COUNTING] * w
        self._positions: list[list[_Position]] = [[] for _ in range(w)]
        self._race = [0] * w
        self._counted = [0] * w
        # whether each wheel's positions were spread at a sample it counted
        self._anchored = [True] * w
        # the errors (lists, for indexing in the per-sample loop), their variances, and
        # their information and information vector, in each wheel's own numbering
        self._e = [[0.0] * n for _ in range(w)]
        self._v = [[0.0] * n for _ in range(w)]
        self._info = [np.zeros((n, n)) for _ in range(w)]
        self._eta = [np.zeros(n) for _ in range(w)]
        # the memory's tooth of a wheel's tooth j is (j + rotation) mod N; -1: not matched
        self._rotation = [-1] * w
        # the errors, their variances and rotation as the wheel last rolled freely
        self._rolled: list[tuple[NDArray[np.float64], NDArray[np.float64], int] | None] = (
            [None] * w)
        self._bank: _LearningBank | None = None
        self._windows = 0
        self._bank_updates = 0
        self._last_s = 0.0
        self._period = _Period()
        self._clock = _SampleClock()

    @property
    def updates(self) -> int:
        """Samples the learning bank learnt from, and windows the tracker learnt from."""
        return self._windows + self._bank_updates + (self._bank.updates if self._bank else 0)

    @property
    def tracking(self) -> NDArray[np.bool_]:
        """Whether each wheel's ring is placed, and the wheel tracked at its own cost."""
        return np.asarray(np.array(self._mode) == _TRACKING, dtype=bool)

    @property
    def errors(self) -> NDArray[np.float64]:
        """Learnt edge errors of each wheel, rad, mean 0; shape (wheels, teeth)."""
        e = np.array(self._e)
        if self._bank is not None:
            learning = np.array(self._mode) == _LEARNING
            e[learning] = self._bank.errors[learning]
        return np.asarray(e - e.mean(axis=1, keepdims=True), dtype=np.float64)

    def _restart(self, w: int, raw: float, anchored: bool = True) -> None:
        """Start wheel ``w`` afresh at speed ``raw``: the prior errors, its ring to be found.

        With a memory of its ring, the wheel counts at every position until a
        rotation fits; without, the learning bank learns it. Not ``anchored``
        (the count was lost at this sample), the positions are spread again
        at the first sample the wheel counts.
        """
        prior = self._prior
        self._e[w] = [0.0] * self.teeth
        self._v[w] = [prior] * self.teeth
        self._info[w] = np.eye(self.teeth) / prior
        self._eta[w] = np.zeros(self.teeth)
        self._rotation[w] = -1
        self._rolled[w] = None
        self._race[w] = 0
        self._counted[w] = 0
        self._anchored[w] = anchored
        if self.memory.known[w]:
            self._spread(w, raw)
            self._mode[w] = _COUNTING
        else:
            self._learn_afresh(w)

    def _spread(self, w: int, raw: float) -> None:
        """Wheel ``w``'s positions, spread evenly over one pitch at speed ``raw``."""
        ph, p = self.phases, self.pitch
        speed = max(raw, 1e-9)
        self._positions[w] = [_Position((i + 0.5) / ph * p / speed, raw) for i in range(ph)]

    def _learn_afresh(self, w: int) -> None:
        """Hand wheel ``w`` to the learning bank; start one if none runs."""
        self._positions[w] = []
        self._mode[w] = _LEARNING
        if self._bank is None:
            # its folds go to a copy: what it learnt comes back through this corrector's
            self._bank = _LearningBank(self.teeth, self.n_wheels, self.min_speed_radps,
                                       phases=self.phases, memory=self.memory.copy())

    def _locked(self, w: int) -> bool:
        """Whether wheel ``w`` has counted since its restart."""
        if self._mode[w] == _LEARNING:
            bank = self._bank
            return bank is not None and bool(
                bank._locked[w * bank.phases:(w + 1) * bank.phases].any())
        return self._positions[w][0].locked

    def push(self, t_s: float, omega: NDArray[np.float64]) -> NDArray[np.float64]:
        """Correct one sample of wheel speeds (rad/s) at time ``t_s``; learn from it.

        Each sample is corrected with the errors learnt from the earlier ones.
        """
        omega = np.asarray(omega, dtype=np.float64)
        raws: list[float] = omega.tolist()
        # the sensor's time, not the stamp's (`_SampleClock`); the bank runs on it too
        t_s = self._clock.time(t_s)
        if not self._started:
            self._started = True
            self._last_s = t_s
            for w, raw in enumerate(raws):
                self._restart(w, raw)
            if self._bank is not None:
                self._bank.push(t_s, omega)
            return omega
        dt = t_s - self._last_s
        self._last_s = t_s
        # a lost sample: its edges were not seen, the count goes on from the angle
        tracked = not self._period.lost(dt)
        # what every wheel's step shares: the speed filter's, and the counting's constants
        steps = (dt, JERK_PSD * dt**3 / 3.0, JERK_PSD * dt**2 / 2.0, JERK_PSD * dt,
                 math.exp(-dt / RATE_MEMORY_S), math.exp(-dt / SCORE_MEMORY_S),
                 self.pitch, self.teeth, _SQRT2 * TRACK_ANGLE_STD * self.pitch)
        out = list(raws)
        # the wheels that try the memory, and those with a window to learn: each in one stack
        trying: list[int] = []
        windows: list[tuple[int, _Position]] = []
        for w, raw in enumerate(raws):
            mode = self._mode[w]
            if not (raw * dt > 1.5 * self.pitch and raw > self.min_speed_radps):
                # two edges at least in the period, and fast enough to count them; else the
                # count is lost, and the wheel starts again (what it learnt folded first)
                if self._locked(w):
                    self.fold(np.arange(self.n_wheels) == w)
                    self._restart(w, raw, anchored=False)
                continue
            if mode == _LEARNING:
                continue
            if mode == _COUNTING and not self._anchored[w]:
                # spread in time at the speed the count was lost at, the positions would span
                # several pitches at this one, and a lost sample, counted by the timing
                # alone, would carry that into their numbering: they start here instead
                self._spread(w, raw)
                self._anchored[w] = True
                continue
            positions = self._positions[w]
            if mode == _COUNTING:
                self._count(positions, t_s, raw, tracked, steps)
                self._counted[w] += 1
                trying.append(w)
                continue
            if len(positions) == 1:
                best = positions[0]
                out[w] = self._step(best, w, t_s, raw, tracked, steps, False)
            else:
                values = [self._step(position, w, t_s, raw, tracked, steps, True)
                          for position in positions]
                at = min(range(len(positions)), key=lambda i: positions[i].score)
                out[w], best = values[at], positions[at]
                self._race[w] -= 1
                if self._race[w] <= 0:
                    self._positions[w] = [best]
            if len(best.samples) >= WINDOW:
                windows.append((w, best))
        if trying:
            self._acquire(trying)
        if windows:
            self._learn(windows)
        if self._bank is not None:
            self._push_bank(t_s, omega, out)
        return np.array(out)

    def _push_bank(self, t_s: float, omega: NDArray[np.float64], out: list[float]) -> None:
        """Run the learning bank; its wheels take its speeds, until each has settled."""
        bank = self._bank
        assert bank is not None
        corrected = bank.push(t_s, omega).tolist()
        settled = bank.settled.tolist()
        learning = False
        for w in range(self.n_wheels):
            if self._mode[w] != _LEARNING:
                continue
            out[w] = corrected[w]
            if settled[w]:
                self._take_over(w)
            else:
                learning = True
        if not learning:
            self._bank_updates += bank.updates
            self._bank = None

    def _take_over(self, w: int) -> None:
        """Track wheel ``w`` from its best filters in the learning bank, as they stand."""
        bank = self._bank
        assert bank is not None
        # the bank is this corrector's own: its state is read as it is
        row = w * bank.phases + int(bank._best[w])
        since = bank._since
        assert since is not None
        x, cov = bank._x[row], bank._p[row]
        # its best filters race on, those that count the same edges as the best
        rows = w * bank.phases + np.argsort(
            bank._score[w * bank.phases:(w + 1) * bank.phases], kind='stable')[:RACE]
        racing = []
        for r in rows[bank._last_edge[rows] == bank._last_edge[row]].tolist():
            position = _Position(float(since[r]), float(bank._x[r, 0]))
            position.last = int(bank._last_edge[r])
            position.wd = float(bank._x[r, 1])
            position.p00, position.p01, position.p11 = (
                float(bank._p[r, 0, 0]), float(bank._p[r, 0, 1]), float(bank._p[r, 1, 1]))
            position.rate = float(bank._rate[r])
            position.locked = bool(bank._locked[r])
            racing.append(position)
        e, pe = x[2:], cov[2:, 2:]
        info = np.linalg.inv(pe)
        self._info[w] = 0.5 * (info + info.T)
        self._eta[w] = self._info[w] @ e
        self._e[w] = e.tolist()
        self._v[w] = _centred(e, pe)[1].tolist()
        self._rotation[w] = int(bank._rotation[row])
        self._rolled[w] = None
        if bank._has_rolled[w]:
            rolled = bank._rolled[w]
            rotation = int(bank._rolled_rotation[w])
            if rotation < 0 and rolled >= 0:
                rotation = int(bank._rotation[rolled])
            self._rolled[w] = (*_centred(bank._rolled_x[w], bank._rolled_p[w]),
                               rotation)
        self._positions[w] = racing
        self._mode[w] = _TRACKING
        self._race[w] = RACE_SAMPLES

    def _step(self, pos: _Position, w: int, t_s: float, raw: float, tracked: bool,
              steps: _Steps, scored: bool) -> float:
        """Count one sample at ``pos``; return the speed corrected by the wheel's errors.

        The last edge is the one of three the errors explain best. Only a
        position that races (``scored``) keeps its score. A wheel still
        counting for its ring's rotation takes `_count`, the same step with
        the errors at their prior and the timing's edge.
        """
        dt, q3, q2, q1, rate_decay, score_decay, p, n_teeth, scale = steps
        e, v = self._e[w], self._v[w]
        # predict the speed filter: w' = w + wdot dt, P = F P F^T + Q
        wd = pos.wd
        pos.w += wd * dt
        p01, p11 = pos.p01, pos.p11
        p00 = pos.p00 + dt * (2.0 * p01 + dt * p11) + q3
        p01 += dt * p11 + q2
        p11 += q1
        first = pos.last + 1
        fi = first % n_teeth
        speed = raw if raw > 1e-9 else 1e-9
        # the pitch before the first edge passed half a period before the span's mean speed
        gap_speed = speed - wd * 0.5 * dt if pos.locked else speed
        if gap_speed < 1e-9:
            gap_speed = 1e-9
        gap = (p + e[fi] - e[pos.last % n_teeth]) / gap_speed
        theta = first * p + (pos.since + dt - gap) * speed
        if not tracked:
            drift = _floor(theta / p)
            pos.since = (theta - drift * p) / speed
            pos.last = drift
            pos.p00, pos.p01, pos.p11 = p00, p01, p11
            return raw
        pitches = raw * dt / p
        most = first + _floor(pitches + 1e-3)
        noise = (RELATIVE_NOISE * raw) ** 2
        predicted = _floor(theta / p)
        last = predicted
        # innovation of each candidate, plus the prior that the position lies in its
        # pitch, theta ~ N(theta, ANGLE_STD p): erfc differences are twice those odds
        ef, vf, w_pred = e[fi], v[fi], pos.w
        x = (predicted - 1) * p - theta
        b0 = _erfc(-x / scale)
        b1 = _erfc(-(x + p) / scale)
        b2 = _erfc(-(x + 2.0 * p) / scale)
        b3 = _erfc(-(x + 3.0 * p) / scale)
        cost_least = _INF
        # the timing's edge first: a neighbour whose prior alone loses to it is not tried
        # (ties go to the earlier edge)
        for candidate, odds in ((predicted, b2 - b1), (predicted - 1, b1 - b0),
                                (predicted + 1, b3 - b2)):
            if candidate <= first or candidate > most or odds <= 1e-300:
                continue
            prior = -_log(0.5 * odds)
            earlier = candidate < predicted
            if prior > cost_least or (prior == cost_least and not earlier):
                continue
            c = raw / ((candidate - first) * p)
            li = candidate % n_teeth
            nu = raw - w_pred + c * (e[li] - ef)
            chi2 = nu * nu / (p00 + c * c * (v[li] + vf) + noise)
            cost = 0.5 * (chi2 if chi2 < 50.0 else 50.0) + prior
            if cost < cost_least or (earlier and cost == cost_least):
                cost_least, last = cost, candidate
        least = first + _ceil(pitches - 2.0 - LEAST_SLACK)
        if last < least:
            last = least
        if last > most:
            last = most
        if last <= first:
            last = first + 1
        n = last - first
        li = last % n_teeth
        c = raw / (n * p)
        # Eq. of the module docstring: w_bar = w_k (1 + (e_l - e_f) / (n p))
        corrected = raw + c * (e[li] - e[fi])
        # the speed filter follows the corrected sample (H = [1, 0]), as uncertain as the
        # errors that corrected it
        s = p00 + noise + c * c * (v[li] + v[fi])
        nu = corrected - pos.w
        k0, k1 = p00 / s, p01 / s
        pos.w += k0 * nu
        pos.wd = wd + k1 * nu
        pos.p00, pos.p01, pos.p11 = p00 - k0 * p00, p01 - k0 * p01, p11 - k1 * p01
        pos.rate = rate_decay * pos.rate + (1.0 - rate_decay) * pos.wd
        # the time since the last edge: the period less the edges' span (exact: n p / w_k)
        # and the gap before it; it lies within the pitch after that edge
        window = (p + e[(last + 1) % n_teeth] - e[li]) / speed
        after = pos.since + dt - gap - n * p / speed
        # where the errors, not the timing, chose the edge: re-anchored to it, and the
        # position scored by how far (a share of the pitch) its timing was out
        if after < 1e-3 * window:
            pos.since = 1e-3 * window
        elif after > (1.0 - 1e-3) * window:
            pos.since = (1.0 - 1e-3) * window
        else:
            pos.since = after
        pos.last = last
        pos.locked = True
        nis = nu * nu / s
        if nis < _MAX_NIS:
            pos.samples.append((t_s, raw, c, li, fi))
        else:
            nis = _MAX_NIS
        if scored:
            if after < 0.0:
                excess = -after * speed / p
            elif after > window:
                excess = (after - window) * speed / p
            else:
                excess = 0.0
            excess = min(excess / EXCESS_STD, MAX_INNOVATION_STD)
            pos.score = score_decay * pos.score + (1.0 - score_decay) * (nis + excess * excess)
        return corrected

    def _count(self, positions: list[_Position], t_s: float, raw: float, tracked: bool,
               steps: _Steps) -> None:
        """`_step` at each of ``positions`` for errors still at the prior: the timing's edges.

        The errors are then 0 and their variances the prior's, so the edges
        are the timing's, every sample is its raw speed, and the positions'
        scores are not kept (`_track` starts them afresh): what is left of
        `_step`, the same operations in the same order.
        """
        dt, q3, q2, q1, rate_decay, _, p, n_teeth, _ = steps
        speed = raw if raw > 1e-9 else 1e-9
        noise = (RELATIVE_NOISE * raw) ** 2
        pitches = raw * dt / p
        twice_prior = self._twice_prior
        for pos in positions:
            wd = pos.wd
            pos.w += wd * dt
            p01, p11 = pos.p01, pos.p11
            p00 = pos.p00 + dt * (2.0 * p01 + dt * p11) + q3
            p01 += dt * p11 + q2
            p11 += q1
            first = pos.last + 1
            gap_speed = speed - wd * 0.5 * dt if pos.locked else speed
            if gap_speed < 1e-9:
                gap_speed = 1e-9
            gap = p / gap_speed
            theta = first * p + (pos.since + dt - gap) * speed
            if not tracked:
                drift = _floor(theta / p)
                pos.since = (theta - drift * p) / speed
                pos.last = drift
                pos.p00, pos.p01, pos.p11 = p00, p01, p11
                continue
            most = first + _floor(pitches + 1e-3)
            last = _floor(theta / p)
            least = first + _ceil(pitches - 2.0 - LEAST_SLACK)
            if last < least:
                last = least
            if last > most:
                last = most
            if last <= first:
                last = first + 1
            n = last - first
            c = raw / (n * p)
            s = p00 + noise + c * c * twice_prior
            nu = raw - pos.w
            k0, k1 = p00 / s, p01 / s
            pos.w += k0 * nu
            pos.wd = wd + k1 * nu
            pos.p00, pos.p01, pos.p11 = p00 - k0 * p00, p01 - k0 * p01, p11 - k1 * p01
            pos.rate = rate_decay * pos.rate + (1.0 - rate_decay) * pos.wd
            window = p / speed
            after = pos.since + dt - gap - n * p / speed
            if after < 1e-3 * window:
                pos.since = 1e-3 * window
            elif after > (1.0 - 1e-3) * window:
                pos.since = (1.0 - 1e-3) * window
            else:
                pos.since = after
            pos.last = last
            pos.locked = True
            if nu * nu / s < _MAX_NIS:
                pos.samples.append((t_s, raw, c, last % n_teeth, first % n_teeth))

    # -- the errors, by least squares over windows -----------------------------------------

    @staticmethod
    def _speed_basis(samples: NDArray[np.float64]) -> NDArray[np.float64]:
        """An orthonormal basis of the whitened quadratics in time over ``samples``' rows.

        ``samples`` is (rows, 5), or a stack of such (..., rows, 5) with a
        basis for each.
        """
        t, sigma = samples[..., 0], RELATIVE_NOISE * samples[..., 1]
        span = np.maximum(np.ptp(t, axis=-1, keepdims=True), 1e-9)
        tau = (t - t.mean(axis=-1, keepdims=True)) / span
        vander = tau[..., None] ** np.arange(3)
        q, _ = np.linalg.qr(vander / sigma[..., None])
        return np.asarray(q, dtype=np.float64)

    def _design(self, samples: NDArray[np.float64],
                ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The whitened design of the errors and the observations, the speed eliminated.

        ``samples`` holds rows (time, speed, c, last edge, first edge), or is
        a stack of such, (..., rows, 5), each with its own design. The speed
        over them is a quadratic in time (its `_speed_basis`);
        projecting its columns out of the weighted least squares leaves what
        only the errors explain.
        """
        q = self._speed_basis(samples)
        raw, c = samples[..., 1], samples[..., 2]
        li, fi = samples[..., 3].astype(np.intp), samples[..., 4].astype(np.intp)
        sigma = RELATIVE_NOISE * raw
        rows = np.arange(raw.size)
        d = np.zeros((*raw.shape, self.teeth))
        flat = d.reshape(raw.size, self.teeth)
        # omega_k = w_bar - c (e_l - e_f): the errors' columns, whitened
        flat[rows, li.ravel()] -= (c / sigma).ravel()
        flat[rows, fi.ravel()] += (c / sigma).ravel()
        y = (raw / sigma)[..., None]
        qt = np.swapaxes(q, -1, -2)
        return d - q @ (qt @ d), (y - q @ (qt @ y))[..., 0]

    def _add(self, wheels: list[int], samples: list[list[tuple[float, float, float, int, int]]],
             ) -> None:
        """Add each wheel's samples' information (`_design`), and solve for their errors.

        The wheels are solved in one stack: their windows mostly fill at the
        same sample.
        """
        for at in _by_length(samples):
            d, y = self._design(np.array([samples[i] for i in at]))
            dt = np.swapaxes(d, -1, -2)
            info, eta = dt @ d, (dt @ y[..., None])[..., 0]
            for j, i in enumerate(at):
                self._info[wheels[i]] += info[j]
                self._eta[wheels[i]] += eta[j]
        for w in wheels:
            e, v = _solved(self._info[w], self._eta[w])
            self._e[w] = e.tolist()
            self._v[w] = v.tolist()

    def _learn(self, windows: list[tuple[int, _Position]]) -> None:
        """Learn from the window of each wheel's best position."""
        self._add([w for w, _ in windows], [best.samples for _, best in windows])
        for w, best in windows:
            for position in self._positions[w]:
                position.samples = []
            self._windows += 1
            if abs(best.rate) <= ROLLING_RATE_RADPS2:
                self._rolled[w] = (np.array(self._e[w]), np.array(self._v[w]),
                                   self._rotation[w])

    def _acquire(self, wheels: list[int]) -> None:
        """Once enough samples are counted, find each wheel's rotation, or fit it afresh."""
        trying = [w for w in wheels if self.memory.known[w] and self._counted[w] >= ACQUIRE
                  and self._counted[w] % ACQUIRE_EVERY == 0]
        placed = self._match(trying) if trying else []
        for w in wheels:
            if w not in placed and self._counted[w] >= ACQUIRE_FREE:
                self._learn_afresh(w)

    def _match(self, wheels: list[int]) -> list[int]:
        """Try every rotation of the memory at every position of ``wheels``; take those that fit.

        Returns the wheels placed.
        """
        mem, n_teeth = self.memory, self.teeth
        rows = [(w, i) for w in wheels for i, position in enumerate(self._positions[w])
                if position.samples]  # none: every sample lost, or none plausible
        tries = [self._positions[w][i].samples[-TRY_SAMPLES:] for w, i in rows]
        # rotation r: the wheel's tooth j is the memory's tooth (j + r) mod N
        rotated = np.swapaxes(mem.errors_rad[:, self._turn], -1, -2)
        chi2 = np.empty((len(rows), n_teeth))
        r2: list[NDArray[np.float64]] = [np.empty(0)] * len(rows)
        # the positions mostly hold as many samples: each count is one stack
        for at in _by_length(tries):
            wheel = np.array([rows[k][0] for k in at])
            chi2[at], residual = self._rotation_fits(np.array([tries[k] for k in at]),
                                                     rotated[wheel])
            for j, k in enumerate(at):
                r2[k] = residual[j]
        placed: list[tuple[int, list[int], int, int]] = []
        for w in wheels:
            mine = [k for k, (v, _) in enumerate(rows) if v == w]
            if not mine:
                continue
            own = chi2[mine]
            per_rotation = own.min(axis=0)
            best = int(np.argmin(per_rotation))
            # a rotation by one tooth is a position one pitch on: the neighbours do not compete
            others = np.delete(per_rotation, [best, (best + 1) % n_teeth, (best - 1) % n_teeth])
            k = mine[int(np.argmin(own[:, best]))]
            if (others.min() - per_rotation[best] < ROTATION_MARGIN
                    or self._fit(w, tries[k], r2[k][:, best], best) > ROTATION_CHI2):
                continue
            teeth = (np.arange(n_teeth) + best) % n_teeth
            variance = mem.variance_rad2[w, teeth]
            # the memory is a measurement of the errors, independent of these samples
            self._info[w] += np.diag(1.0 / variance)
            self._eta[w] += mem.errors_rad[w, teeth] / variance
            run = _tied_run(own[:, best], TIE_CHI2)
            placed.append((w, [rows[mine[j]][1] for j in run.tolist()],
                           mine[int(run[run.size // 2])], best))
        if placed:
            self._add([w for w, *_ in placed], [tries[middle] for _, _, middle, _ in placed])
        for w, spread, middle, rotation in placed:
            self._track(w, spread, rows[middle][1], rotation)
            mem.matches[w] += 1
        return [w for w, *_ in placed]

    def _rotation_fits(self, samples: NDArray[np.float64], rotated: NDArray[np.float64],
                       ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """How well each rotation of the memory explains a stack of positions' samples.

        ``samples`` (positions, rows, 5) as `_design`'s; ``rotated``
        (positions, teeth, rotations) the rotated errors of each position's
        wheel. Returns the truncated chi-square of the corrected speeds
        (`CLIP`), (positions, rotations), and the squared residuals,
        (positions, rows, rotations).
        """
        q = self._speed_basis(samples)
        raw = samples[..., 1]
        li, fi = samples[..., 3].astype(np.intp), samples[..., 4].astype(np.intp)
        cs = samples[..., 2] / (RELATIVE_NOISE * raw)
        qt = np.swapaxes(q, -1, -2)
        # the design's rows have two entries (`_design`): D @ rotated gathers two rows of it
        stack = np.arange(raw.shape[0])[:, None]
        dr = cs[..., None] * (rotated[stack, fi] - rotated[stack, li])
        dr -= q @ (qt @ dr)
        y = (raw / (RELATIVE_NOISE * raw))[..., None]
        y -= q @ (qt @ y)
        # corrected speeds w_bar = omega + c (e_l - e_f): the residual y - D e
        r2 = (y - dr) ** 2
        return np.minimum(r2, CLIP**2).sum(axis=-2), r2

    def _fit(self, w: int, samples: list[tuple[float, float, float, int, int]],
             r2: NDArray[np.float64], rotation: int) -> float:
        """How well ``rotation`` fits ``samples``: their squared residuals ``r2``'s mean.

        Truncated at `CLIP`, and as uncertain as the remembered errors too.
        """
        rows = np.array(samples)
        li, fi = rows[:, 3].astype(np.intp), rows[:, 4].astype(np.intp)
        doubt = self.memory.variance_rad2[w]
        c = rows[:, 2] / (RELATIVE_NOISE * rows[:, 1])
        spread = 1.0 + c * c * (doubt[(li + rotation) % self.teeth]
                                + doubt[(fi + rotation) % self.teeth])
        return float(np.minimum(r2 / spread, CLIP**2).mean())

    def _track(self, w: int, run: list[int], middle: int, rotation: int) -> None:
        """Race up to `RACE` positions spread over ``run``; ``middle`` has been learnt from."""
        positions = self._positions[w]
        centre = positions[middle]
        if len(run) > RACE:
            run = [run[i] for i in np.round(np.linspace(0, len(run) - 1, RACE)).astype(int)
                   .tolist()]
        # positions counting other edges now are numbered otherwise: they do not race
        racing = [positions[i] for i in run if positions[i].last == centre.last]
        for position in racing:
            position.samples = []
            position.score = 0.0
        self._positions[w] = racing
        self._mode[w] = _TRACKING
        self._race[w] = RACE_SAMPLES
        self._rotation[w] = rotation
        if abs(centre.rate) <= ROLLING_RATE_RADPS2:
            self._rolled[w] = (np.array(self._e[w]), np.array(self._v[w]), rotation)

    def fold(self, wheels: NDArray[np.bool_] | None = None) -> None:
        """Put what each wheel had learnt into `memory` (all wheels by default).

        The errors are taken as they stood when the wheel last rolled freely
        (`ROLLING_RATE_RADPS2`). A wheel matched to the memory holds it already,
        fused with this recording's samples: its errors replace the memory's.
        A wheel that learnt its ring afresh gives it in its own numbering, and
        replaces the memory (none, or one that did not fit).
        """
        mem, n_teeth = self.memory, self.teeth
        chosen = np.ones(self.n_wheels, dtype=bool) if wheels is None else wheels
        for w in np.flatnonzero(chosen).tolist():
            if self._mode[w] == _LEARNING and self._bank is not None:
                self._take_over(w)
            rolled = self._rolled[w]
            if rolled is None:
                continue
            e, v, rotation = rolled
            # the wheel's tooth j is the memory's tooth j + rotation
            at = (np.arange(n_teeth) + max(rotation, 0)) % n_teeth
            mem.errors_rad[w, at] = e - e.mean()
            mem.variance_rad2[w, at] = np.maximum(v, (MEMORY_FLOOR * self.pitch) ** 2)
            mem.known[w] = True
            mem.folds[w] += 1
            self._rolled[w] = None


def correct_speeds(
    stamps_s: NDArray[np.float64], omega: NDArray[np.float64], segment: NDArray[np.intp],
    teeth: int, min_speed_radps: float, memory: RingMemory | None = None,
) -> NDArray[np.float64]:
    """Run `ToneRingCorrector` over the rows of a recording, afresh in each segment.

    The sequential pre-pass of the vectorised estimator: the same pushes, in
    the same order, as the streaming observer makes.

    Parameters
    ----------
    stamps_s : ndarray, shape (n,)
        Sample times, s.
    omega : ndarray, shape (n, wheels)
        Wheel speeds, rad/s.
    segment : ndarray, shape (n,)
        Filter segment of each row, non-decreasing; each starts a new corrector.
    teeth : int
        Teeth per revolution.
    min_speed_radps : float
        As `ToneRingCorrector`.
    memory : RingMemory, optional
        The rings as known before the recording; updated in place with what
        it taught, as the streaming observer's `SlipCurveObserver.finish` does.

    Returns
    -------
    corrected : ndarray, shape (n, wheels)
        The corrected speeds, rad/s.
    """
    out = np.array(omega, dtype=np.float64, copy=True)
    if memory is not None and not memory.fits(teeth, omega.shape[1]):
        memory = None  # other rings: what was learnt does not apply
    corrector = ToneRingCorrector(teeth, omega.shape[1], min_speed_radps, memory=memory)
    previous = None
    times = stamps_s.tolist()
    for i in range(out.shape[0]):
        if segment[i] != previous:
            corrector.reset()
            previous = segment[i]
        out[i] = corrector.push(times[i], out[i])
    corrector.fold()
    return out
