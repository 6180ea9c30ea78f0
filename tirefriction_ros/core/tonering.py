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

`ToneRingCorrector` estimates them jointly with the wheel's speed, by a
Kalman filter per wheel whose state is the speed :math:`\bar\omega`, its
rate :math:`\dot\omega` (a random walk: white jerk) and the :math:`N` edge
errors (constant). The measurement, linearised about the sample itself, is

.. math::
    \omega_k = \bar\omega_k - \frac{\omega_k}{n p}\,(e_l - e_f) + v_k ,

:math:`v_k` the capture timer's noise. The filter is exact recursive least
squares for the errors, against the speed model as the reference, so the
errors are learnt in a few revolutions of the coast. Under the brakes
(the rate, smoothed over `RATE_MEMORY_S`, above `HOLD_RATE_RADPS2`, where
set) they are held: the gain of the
errors is set to 0, the covariance updated in Joseph form for that gain,
and only the speed and its rate follow the samples; so too for a sample
further than `MAX_INNOVATION_STD` from the prediction (a lock, a bump).
Learnt under braking, the errors absorb some of the wheel's own dynamics:
the slip noise falls further, but the slopes of dry and slippery roads
separate less (on the paper campaign, seeds 2003-2005, the area under the
ROC curve of k at mu_cut 0.4 was 0.84 learning always, 0.90 held, when the
teeth were counted from the integrated speed). Counted from the timing, the
errors learnt always keep k nearer its ring-free value than held at
2 rad/s^2 (paper campaign, rms of k from ring-free, seed 2003: 0.93 against
1.24; 2006: 1.26 against 1.94; at a relative noise of 1e-4), so none is held
by default.

The teeth of each sample are counted from the samples' own timing: the
first edge of a sample is the one after the last edge of the previous
sample, and the time from that last edge to the sample time is tracked
without integrating any speed. The edges' span of a sample is exactly
:math:`n p / \omega_k` (the nominal pitches over the sample), so the time
since the last edge is the previous one plus the period, less the pitch
before the first edge (at the sample's speed, with its learnt errors) and
less the span; the count is the one that puts it within the pitch after the
last edge. It is bounded as well: the span is at most the period, and the
time outside it (before the first edge and after the last) at most two
pitches. Where the position lies near an edge, the last edge is the one of
``l - 1``, ``l``, ``l + 1`` that the learnt errors explain best (its
innovation, plus the prior probability of the position lying there); an
edge so chosen re-anchors the time to it.

The angle of the ring at the start of a recording is unknown, and nothing
in ideal speed samples reveals it: only the ring's own error pattern does.
So each wheel runs `PHASES` filters, started at angles spread evenly over one
pitch, and each sample is corrected by the filter whose recent normalised
innovations (and timing misfits) are smallest. A constant shift of the angle only renames the
teeth. A sample period without two edges loses the count, and the wheel
starts again; a sample lost in between (a glitch dropped) teaches nothing,
and the count goes on from the tracked angle. After a gap the caller resets.

A ring stays with its wheel, so what was learnt need not be lost with the
count: a `RingMemory` keeps each wheel's errors from one restart (and one
recording) to the next. One coast of a second shows each tooth to only a
few samples (each gives one difference of two edges), and learns the ring
to about a third of its spread; the memory sums all the coasts seen. After a
restart, a filter that has learnt `MATCH_SAMPLES` samples correlates its
errors with the memory's 50 rotations (the ring's angle is unknown again);
once one fits (`MATCH_CORRELATION`, `MATCH_MARGIN`), the memory enters as a
measurement of its errors, an exact Kalman update since the memory comes
from other samples. At each restart and at the end of a recording
(`ToneRingCorrector.fold`), the best filter as it last rolled freely gives
its errors back. On the paper campaign (seed 2003, 28 brakings in order),
the corrected speeds' error from the ring-free ones while braking falls
from 5.7e-4 to 3.4e-4 (relative std); with the true errors given it is
1.8e-4, and 2.1e-3 uncorrected.

Once every wheel's best filter has settled (`SETTLED_MATCHED_SAMPLES`
learnt after a match, `SETTLED_SAMPLES` without), each wheel keeps only
its `SETTLED_PHASES` best filters, until its count is lost and it starts
again with all of them: that halves the CPU per sample
(``bench/tonering.py``), for 3.4e-4 against 3.2e-4 above.

References
----------
.. [1] S. Mueller, M. Uchanski, K. Hedrick, ASME JDSMC 125 (2003) 607.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.special import ndtr

from tirefriction_ros.core.errors import TireFrictionError

if TYPE_CHECKING:
    from collections.abc import Mapping

    from numpy.typing import NDArray


#: Above this wheel rate (|smoothed rate|, about 0.06 g of a car's wheel; a coast's drag
#: is below 1) the errors are held, rad/s^2: learnt while rolling, not under the brakes;
#: None learns always.
HOLD_RATE_RADPS2: float | None = None
#: Time constant of the smoothed wheel rate that holds the errors under the brakes, s.
RATE_MEMORY_S = 0.2
#: Filters per wheel, each started at another angle of the ring within one pitch.
PHASES = 16
#: Power spectral density of the wheel's jerk in the speed model, (rad/s^3)^2 s.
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
#: Standard deviation of the tracked angle when choosing a sample's last edge, pitch share.
ANGLE_STD = 0.05
#: Slack of the lower bound on a sample's count, pitches: the ring's errors of the two
#: pitches outside the edges' span.
LEAST_SLACK = 0.1
#: Scale of a filter's timing misfit in its score (how far the time since a sample's last
#: edge falls outside the pitch after it, when the errors chose that edge), pitch share.
EXCESS_STD = 0.02
#: Time constant of the innovation score that picks the best filter of a wheel, s.
SCORE_MEMORY_S = 0.5
#: A sample whose normalised innovation exceeds this many standard deviations
#: (a lock, a glitch, a bump, not a tooth) teaches nothing.
MAX_INNOVATION_STD = 5.0
#: A period longer than this many times the shortest seen has lost samples: the count is lost.
MAX_PERIOD_RATIO = 1.5
#: Samples a filter learns before its errors are matched to the ring memory, and between tries.
MATCH_SAMPLES = 10
#: A rotation of the ring memory is taken once the learnt errors correlate with it at least
#: this well (of 50 teeth, a wrong rotation's correlation has a standard deviation of 0.14)
MATCH_CORRELATION = 0.6
#: ... and this much better than with any other rotation.
MATCH_MARGIN = 0.25
#: What a wheel's best filter learnt goes into the memory as it stood when that wheel last
#: rolled freely (|smoothed rate| at most this, rad/s^2): under the brakes the errors absorb
#: some of the wheel's own dynamics.
ROLLING_RATE_RADPS2 = 2.0
#: Once every wheel's best filter has settled, each wheel keeps only this many of its filters
#: (the best by score) until its count is lost again: the bank's cost falls with it.
SETTLED_PHASES = 4
#: A filter has settled after learning this many samples, once matched to the memory...
SETTLED_MATCHED_SAMPLES = 50
#: ... and this many without.
SETTLED_SAMPLES = 200
#: Least standard deviation of a remembered edge error, pitch share: the memory stays open
#: to a ring that was miscounted once.
MEMORY_FLOOR = 0.002


#: The last-edge candidates around the predicted one, and the bounds of their pitches.
_NEIGHBOURS = np.array([-1, 0, 1], dtype=np.intp)[:, None]
_BOUNDS = np.array([-1, 0, 1, 2], dtype=np.intp)[:, None]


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

    def assign(self, other: RingMemory) -> None:
        """Take ``other``'s contents."""
        self.errors_rad = other.errors_rad.copy()
        self.variance_rad2 = other.variance_rad2.copy()
        self.known = other.known.copy()
        self.folds = other.folds.copy()
        self.matches = other.matches.copy()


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
        Filters per wheel, started at angles spread over one pitch. Default `PHASES`.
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
        self.full_phases = int(phases)
        self.phases = self.full_phases
        self.pitch = 2.0 * math.pi / self.teeth
        self.min_speed_radps = float(min_speed_radps)
        self.updates = 0
        self.memory = RingMemory(self.teeth, self.n_wheels) if memory is None else memory
        if not self.memory.fits(self.teeth, self.n_wheels):
            msg = (f'ring memory of shape {self.memory.errors_rad.shape}, '
                   f'expected {(self.n_wheels, self.teeth)}')
            raise ValueError(msg)
        self._x = np.zeros((0, self.teeth + 2))
        # rotation r of the teeth: row r holds (j + r) mod N
        self._turn = (np.arange(self.teeth)[None, :] + np.arange(self.teeth)[:, None]) % self.teeth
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
        self._period_s = math.inf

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
        skipped = dt > MAX_PERIOD_RATIO * self._period_s
        if dt > 0.0:
            self._period_s = min(self._period_s, dt)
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
        if ph > SETTLED_PHASES and np.all(np.where(
                self._rotation[best] >= 0, self._learnt[best] >= SETTLED_MATCHED_SAMPLES,
                self._learnt[best] >= SETTLED_SAMPLES)):
            self._prune()
        return out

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
