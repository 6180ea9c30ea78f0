"""Segmentation of braking events in a stream of (mu, s) pairs.

An event is one brake application of one wheel: it starts when the
friction demand abs(mu) first exceeds ``mu_start`` and ends when the wheel
approaches lock (abs(s) above ``slip_lock``), when the brake is released
(abs(mu) below ``mu_end`` for ``release_hold_s``), or at a gap in the data.
After a lock or a gap, no new event starts until abs(mu) has fallen below
``mu_end``: a locked wheel hovering near ``slip_lock`` is not a new brake
application. The samples of the ``pre_roll_s`` before the start join the event: they
carry the mu near 0 that pins the offset delta of Eq. (6) of [1]_.

References
----------
.. [1] S. Mueller, M. Uchanski, K. Hedrick, ASME JDSMC 125 (2003) 607.
"""

from __future__ import annotations

import enum
from collections import deque
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, NamedTuple

from tirefriction_ros.interfaces import NS_PER_S

if TYPE_CHECKING:
    from tirefriction_ros.core.params import EventParams



class SlipSample(NamedTuple):
    """One (mu, s) pair of one wheel with its source stamp in ns.

    ``speed_std_mps`` is the standard deviation of the ground speed behind
    the slip, m/s (0 from free-rolling reference wheels).
    """

    stamp_ns: int
    mu: float
    s: float
    speed_std_mps: float = 0.0


class EndReason(enum.Enum):
    """Why an event ended."""

    LOCK = 'lock'
    RELEASE = 'release'
    GAP = 'gap'
    STREAM_END = 'stream_end'


@dataclass
class EventUpdate:
    """What one sample did to the detector.

    Attributes
    ----------
    started : list of SlipSample
        On the sample that starts an event, the pre-roll and that sample;
        empty otherwise.
    active : bool
        Whether the sample belongs to a running event (and is not the start).
    ended : EndReason or None
        Set on the sample that ends an event; that sample is not part of it.
    end_stamp_ns : int
        Stamp of the event's last sample when ``ended`` is set.
    """

    started: list[SlipSample] = field(default_factory=list)
    active: bool = False
    ended: EndReason | None = None
    end_stamp_ns: int = 0


class BrakingEventDetector:
    """Hysteresis state machine that cuts a (mu, s) stream into braking events.

    Parameters
    ----------
    params : EventParams
        Thresholds and times.
    direction : {0, -1, 1}, optional
        The sign of mu that starts an event: -1 braking (mu and slip
        negative), +1 traction (both positive), 0 either (default). The end
        conditions look at abs(mu) and abs(s), and with a direction an event
        also ends (as a release) once mu passes ``mu_start`` the other way.
    """

    def __init__(self, params: EventParams, direction: int = 0) -> None:
        if direction not in (-1, 0, 1):
            msg = f'direction must be -1, 0 or 1, got {direction!r}'
            raise ValueError(msg)
        self.params = params
        self.direction = direction
        self._pre_roll: deque[SlipSample] = deque()
        self.in_event = False
        self._armed = True
        self._last: SlipSample | None = None
        self._quiet_since_ns: int | None = None

    def reset(self) -> None:
        """Drop any running event and the pre-roll."""
        self._pre_roll.clear()
        self.in_event = False
        self._armed = True
        self._last = None
        self._quiet_since_ns = None

    def push(self, sample: SlipSample) -> EventUpdate:
        """Feed one sample; see `EventUpdate` for what comes back."""
        p = self.params
        update = EventUpdate()
        last = self._last
        gap = last is not None and sample.stamp_ns - last.stamp_ns > p.max_gap_s * NS_PER_S
        if self.in_event and last is not None:
            reason = None
            if gap:
                reason = EndReason.GAP
            elif abs(sample.s) > p.slip_lock:
                reason = EndReason.LOCK
            elif self.direction * sample.mu < -p.mu_start:
                # the force turned round: a driven wheel is no longer braked, or back
                reason = EndReason.RELEASE
            elif abs(sample.mu) < p.mu_end:
                if self._quiet_since_ns is None:
                    self._quiet_since_ns = sample.stamp_ns
                if sample.stamp_ns - self._quiet_since_ns >= p.release_hold_s * NS_PER_S:
                    reason = EndReason.RELEASE
            else:
                self._quiet_since_ns = None
            if reason is not None:
                self.in_event = False
                # after a lock or a gap, wait for the brake to come off before a new event
                self._armed = reason is EndReason.RELEASE
                self._quiet_since_ns = None
                self._pre_roll.clear()
                update.ended = reason
                update.end_stamp_ns = last.stamp_ns
            else:
                update.active = True
        elif gap:
            self._pre_roll.clear()
        self._last = sample
        if self.in_event:
            return update
        if abs(sample.mu) < p.mu_end:
            self._armed = True
        startable = self._armed and update.ended is None and abs(sample.s) <= p.slip_lock
        horizon = sample.stamp_ns - p.pre_roll_s * NS_PER_S
        while self._pre_roll and self._pre_roll[0].stamp_ns < horizon:
            self._pre_roll.popleft()
        pushed = sample.mu * self.direction if self.direction else abs(sample.mu)
        if startable and pushed > p.mu_start:
            self.in_event = True
            self._quiet_since_ns = None
            update.started = [*self._pre_roll, sample]
            self._pre_roll.clear()
            return update
        self._pre_roll.append(sample)
        return update

    def finish(self) -> EventUpdate:
        """End a running event at the end of the stream."""
        update = EventUpdate()
        if self.in_event and self._last is not None:
            update.ended = EndReason.STREAM_END
            update.end_stamp_ns = self._last.stamp_ns
        self.in_event = False
        self._pre_roll.clear()
        self._quiet_since_ns = None
        return update
