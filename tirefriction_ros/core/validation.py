"""Checks on incoming wheel-speed messages, shared by the live node and offline evaluation.

A `WheelSpeedValidator` takes the content of one ``sensor_msgs/JointState``
message as plain values and either accepts it, returning the wheel speeds in
the order of ``wheels.names``, or refuses it with a `DropReason`. The live
wheel-speed node and `tirefriction_ros.core.pipeline.wheel_samples` run the
same validator, so both see the same samples.
"""

from __future__ import annotations

import enum
import math
from collections import Counter
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from tirefriction_ros.interfaces import NS_PER_S

if TYPE_CHECKING:
    from collections.abc import Sequence

    from numpy.typing import NDArray

    from tirefriction_ros.core.params import EstimatorConfig, IngestionParams, WheelParams


#: Distinct unknown names counted by name; the rest are counted together.
MAX_UNKNOWN_NAMES = 32
#: The key under which the names beyond `MAX_UNKNOWN_NAMES` are counted.
OTHER_NAMES = '...'


class DropReason(enum.Enum):
    """Why a wheel-speed message was not accepted."""

    #: The source field's length differs from the names, or a wheel is named twice.
    MALFORMED = 'malformed'
    #: A configured wheel is not in the message.
    MISSING_WHEEL = 'missing_wheel'
    #: A configured wheel's value is NaN or infinite.
    NON_FINITE = 'non_finite'
    #: The stamp is before the last accepted one, by up to ``ingestion.max_gap_s``.
    STAMP_BACKWARDS = 'stamp_backwards'
    #: The stamp equals the last accepted one.
    STAMP_REPEATED = 'stamp_repeated'
    #: The stamp is closer than half a nominal period to the last accepted one.
    RATE_LIMITED = 'rate_limited'
    #: The first sample in position mode: it only sets the reference angle.
    PRIMING = 'priming'
    #: A wheel speed is below zero (in position mode: an angle that decreased).
    NEGATIVE = 'negative'
    #: A wheel speed is above ``ingestion.max_speed_radps``.
    TOO_FAST = 'too_fast'


@dataclass(frozen=True, eq=False, slots=True)
class Verdict:
    """The outcome of checking one message.

    Attributes
    ----------
    omega_radps : ndarray, shape (4,), or None
        Wheel speeds in the order of ``wheels.names``, rad/s; None when
        dropped.
    reason : DropReason or None
        Why the message was dropped; None when accepted.
    gap_before : bool
        The accepted sample follows the previous one by more than
        ``ingestion.max_gap_s``.
    ignored_names : tuple of str
        Names in the message that are not configured wheels.
    restarted : bool
        The stamp went back by more than ``ingestion.max_gap_s``: the stream
        restarted (a looping replay, a reset clock) and this message is
        checked as the first of a new stream.
    """

    omega_radps: NDArray[np.float64] | None
    reason: DropReason | None
    gap_before: bool = False
    ignored_names: tuple[str, ...] = ()
    restarted: bool = False

    def __post_init__(self) -> None:
        if (self.omega_radps is None) == (self.reason is None):
            msg = (
                'a Verdict holds either omega_radps or a reason, got '
                f'omega_radps={self.omega_radps!r} and reason={self.reason!r}'
            )
            raise ValueError(msg)

    @property
    def accepted(self) -> bool:
        """True when the message was accepted."""
        return self.reason is None


class WheelSpeedValidator:
    r"""Accept or drop wheel-speed messages one at a time.

    Parameters
    ----------
    wheels : WheelParams
        The configured wheel names; the output follows their order.
    ingestion : IngestionParams
        Source field, speed limit, nominal rate and gap length.

    Attributes
    ----------
    counts : collections.Counter
        Dropped messages by ``DropReason.value``.
    accepted : int
        Accepted messages.
    gaps : int
        Accepted messages that followed a gap longer than
        ``ingestion.max_gap_s``.
    unknown_names : collections.Counter
        Ignored names that are not configured wheels, by name; at most
        `MAX_UNKNOWN_NAMES` distinct ones, the rest counted under ``'...'``.
    restarts : int
        Messages whose stamp went back by more than ``ingestion.max_gap_s``
        (see `Verdict.restarted`).

    Notes
    -----
    The checks run in this order, and the first that fails gives the reason:
    message structure, configured wheels present, finite values, stamp order
    and rate against the last accepted stamp :math:`t_{k-1}`, then the speed
    range. A stamp closer than half a nominal period,

    .. math:: t_k - t_{k-1} < \frac{0.5}{f_\mathrm{nom}},

    is rate limited. A stamp before :math:`t_{k-1}` by up to
    ``ingestion.max_gap_s`` is reordering (reason ``stamp_backwards``); by
    more, the stream restarted, as a looping replay does: the stamp and
    angle references are forgotten, and the message is checked as the first
    of a new stream. With ``ingestion.source == 'position'`` the field holds
    cumulative (never wrapped) wheel angles :math:`\theta`, and the speed is
    the backward difference

    .. math:: \omega_k = \frac{\theta_k - \theta_{k-1}}{t_k - t_{k-1}},

    which is the mean speed over the interval. The first position sample only
    sets :math:`\theta_{k-1}` (reason ``priming``). Dropped samples never
    change the state, so one bad message cannot corrupt the next.

    Examples
    --------
    >>> from tirefriction_ros.core.params import IngestionParams, WheelParams
    >>> v = WheelSpeedValidator(WheelParams(), IngestionParams())
    >>> names = ['wheel_rr', 'wheel_rl', 'wheel_fr', 'wheel_fl']
    >>> v.check(0, names, [4.0, 3.0, 2.0, 1.0], []).omega_radps.tolist()
    [1.0, 2.0, 3.0, 4.0]
    >>> v.check(0, names, [4.0, 3.0, 2.0, 1.0], []).reason.value
    'stamp_repeated'
    """

    def __init__(self, wheels: WheelParams, ingestion: IngestionParams) -> None:
        self.counts: Counter[str] = Counter()
        self.accepted = 0
        self.gaps = 0
        self.unknown_names: Counter[str] = Counter()
        self.restarts = 0
        self._last_stamp_ns: int | None = None
        self._last_angle_rad: NDArray[np.float64] | None = None
        self._apply(wheels, ingestion)

    def _apply(self, wheels: WheelParams, ingestion: IngestionParams) -> None:
        self.wheels = wheels
        self.ingestion = ingestion
        self._min_spacing_ns = 0.5 * NS_PER_S / ingestion.nominal_rate_hz
        self._max_gap_ns = ingestion.max_gap_s * NS_PER_S
        # the column layout of the last name list seen, recomputed for new wheel names
        self._names: tuple[str, ...] | None = None
        self._layout: tuple[list[int] | DropReason, tuple[str, ...]] = ([], ())

    @property
    def dropped(self) -> int:
        """Dropped messages, all reasons."""
        return sum(self.counts.values())

    @property
    def last_stamp_ns(self) -> int | None:
        """Stamp of the last accepted (or priming) message, ns; None before any."""
        return self._last_stamp_ns

    def reconfigure(self, config: EstimatorConfig) -> None:
        """Apply new ``wheels`` and ``ingestion`` parameters from the next message on.

        The counters and the last stamp are kept, so stamp order is still
        checked across the change. The position reference is kept only while
        the source field and the wheel names stay the same; otherwise the
        next message in position mode primes again.
        """
        same_angles = (config.ingestion.source == self.ingestion.source
                       and config.wheels.names == self.wheels.names)
        if not same_angles:
            self._last_angle_rad = None
        self._apply(config.wheels, config.ingestion)

    def check(
        self,
        stamp_ns: int,
        names: Sequence[str],
        velocity: Sequence[float],
        position: Sequence[float],
    ) -> Verdict:
        """Check one message and update the state and counters.

        Parameters
        ----------
        stamp_ns : int
            Measurement stamp of the message, ns.
        names : sequence of str
            Joint names, in any order; names that are not configured wheels
            are ignored.
        velocity : sequence of float
            Wheel speeds matching ``names``, rad/s; read when
            ``ingestion.source`` is ``'velocity'``.
        position : sequence of float
            Cumulative wheel angles matching ``names``, rad; read when
            ``ingestion.source`` is ``'position'``.

        Returns
        -------
        Verdict
            The wheel speeds in ``wheels.names`` order, or the drop reason.
        """
        stamp_ns = int(stamp_ns)
        source = position if self.ingestion.source == 'position' else velocity
        columns, ignored = self._columns(names)
        if ignored:
            self._count_unknown(ignored)
        if isinstance(columns, DropReason):
            return self._drop(columns, ignored)
        if len(source) != len(names):
            return self._drop(DropReason.MALFORMED, ignored)
        # a handful of floats: checked as a list, not through numpy's per-call cost
        try:
            row = [float(source[c]) for c in columns]
        except (TypeError, ValueError):
            # what numpy converts (or refuses) as it always did
            row = np.asarray(source, dtype=np.float64)[columns].tolist()
        if not all(map(math.isfinite, row)):
            return self._drop(DropReason.NON_FINITE, ignored)
        values = np.array(row, dtype=np.float64)

        last = self._last_stamp_ns
        dt_ns = math.inf if last is None else stamp_ns - last
        angle = self._last_angle_rad
        restarted = dt_ns < -self._max_gap_ns
        if restarted:
            # a new stream (a looping replay): check as the first message, without references
            last, dt_ns, angle = None, math.inf, None
        if dt_ns < 0:
            return self._drop(DropReason.STAMP_BACKWARDS, ignored)
        if dt_ns == 0:
            return self._drop(DropReason.STAMP_REPEATED, ignored)
        if dt_ns < self._min_spacing_ns:
            return self._drop(DropReason.RATE_LIMITED, ignored)

        if self.ingestion.source == 'position':
            if angle is None:
                self._last_angle_rad = values
                self._last_stamp_ns = stamp_ns
                self.restarts += restarted
                return self._drop(DropReason.PRIMING, ignored, restarted)
            # omega = (theta_k - theta_{k-1}) / (t_k - t_{k-1}); dt_ns > 0 was checked above
            omega = (values - angle) * (NS_PER_S / dt_ns)
            speeds = omega.tolist()
        else:
            omega, speeds = values, row
        if any(x < 0.0 for x in speeds):
            return self._drop(DropReason.NEGATIVE, ignored, restarted)
        top = self.ingestion.max_speed_radps
        if any(x > top for x in speeds):
            return self._drop(DropReason.TOO_FAST, ignored, restarted)

        gap = dt_ns > self._max_gap_ns and last is not None
        if gap:
            self.gaps += 1
        self.accepted += 1
        self.restarts += restarted
        self._last_stamp_ns = stamp_ns
        if self.ingestion.source == 'position':
            self._last_angle_rad = values
        return Verdict(omega, None, gap_before=gap, ignored_names=ignored, restarted=restarted)

    def reset(self) -> None:
        """Forget the last stamp and angle, as for a new stream; the counters stay."""
        self._last_stamp_ns = None
        self._last_angle_rad = None

    def _drop(self, reason: DropReason, ignored: tuple[str, ...],
              restarted: bool = False) -> Verdict:
        self.counts[reason.value] += 1
        return Verdict(None, reason, ignored_names=ignored, restarted=restarted)

    def _count_unknown(self, ignored: tuple[str, ...]) -> None:
        # bounded: a stream of ever new names must not grow the counter without end
        for name in ignored:
            if name in self.unknown_names or len(self.unknown_names) < MAX_UNKNOWN_NAMES:
                self.unknown_names[name] += 1
            else:
                self.unknown_names[OTHER_NAMES] += 1

    def _columns(
        self, names: Sequence[str]
    ) -> tuple[list[int] | DropReason, tuple[str, ...]]:
        """Column of each configured wheel in ``names``, and the ignored names; cached."""
        key = tuple(names)
        if key == self._names:
            return self._layout
        configured = self.wheels.names
        ignored = tuple(n for n in key if n not in configured)
        layout: list[int] | DropReason
        if any(key.count(n) > 1 for n in configured):
            layout = DropReason.MALFORMED
        elif any(n not in key for n in configured):
            layout = DropReason.MISSING_WHEEL
        else:
            layout = [key.index(n) for n in configured]
        self._names, self._layout = key, (layout, ignored)
        return self._layout
