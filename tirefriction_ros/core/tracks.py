r"""One road under two wheels: a braking's decision pooled over the wheels of one track.

When every wheel brakes, each rear wheel runs in the track of the front
wheel ahead of it, on the same road, and brakes at the same time. Their two
events of one braking are two measurements of one surface, whose errors
(the tyre-force split, the load model, the wheel's own noise) are largely
their own. So each wheel's decision takes its track partner's evidence too:
with log-likelihoods :math:`\ell_i(c)` of the two events under the
classifier's method and its prior :math:`\pi`,

.. math:: P(c \mid \theta_1, \theta_2) \propto \pi_c\, e^{\ell_1(c) + \ell_2(c)}

(`tirefriction_ros.core.classifier.LikelihoodClassifier.decide_pooled`). The
left and right tracks stay apart, so a split-mu road still gives different
decisions on each side. The paper's rule (``classifier.method: paper``) is
never pooled: it stays the paper's. Under the paper's protocol only one
wheel brakes, and nothing changes.

A partner's evidence is final once its demand has passed mu_cut (the fit
behind the decision never changes after that; its event must also have
lasted and reached what makes it count, so that it cannot be discarded
later). A wheel's event pools with the latest partner event that overlaps it
in time and whose evidence was final by the wheel's last sample: the
streaming estimators ask the partner's live event
(`tirefriction_ros.core.estimator.EventEstimator.track_evidence`) and need
not wait for it to end, and `pool_events`, the same rule over a whole
recording, gives the offline path the very same decisions.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, NamedTuple

from tirefriction_ros.core.classifier import LikelihoodClassifier

if TYPE_CHECKING:
    from collections.abc import Mapping, Sequence

    from tirefriction_ros.core.classifier import SurfaceClassifier
    from tirefriction_ros.core.estimator import EventEstimate


def track_partner(names: Sequence[str], wheel: str) -> str | None:
    """The wheel in the same track as ``wheel``; None without four wheels.

    ``wheels.names`` lists front-left, front-right, rear-left, rear-right.

    Examples
    --------
    >>> names = ('wheel_fl', 'wheel_fr', 'wheel_rl', 'wheel_rr')
    >>> track_partner(names, 'wheel_fl'), track_partner(names, 'wheel_rr')
    ('wheel_rl', 'wheel_fr')
    """
    names = list(names)
    if len(names) != 4 or wheel not in names:
        return None
    return names[names.index(wheel) ^ 2]


class TrackEvidence(NamedTuple):
    """What one wheel's event tells the decision of the wheel in its track.

    Attributes
    ----------
    wheel : str
        The wheel.
    t_start_ns, t_end_ns : int
        Its first and (so far) last sample, ns.
    ready_ns : int
        The stamp from which the evidence is final and its event sure to count
        (`tirefriction_ros.core.estimator.evidence_stamp`).
    log_likelihood : tuple of float
        `EventEstimate.decision_evidence`.
    """

    wheel: str
    t_start_ns: int
    t_end_ns: int
    ready_ns: int
    log_likelihood: tuple[float, ...]

    @classmethod
    def of(cls, event: EventEstimate) -> TrackEvidence | None:
        """The evidence of an ended event; None if it has none."""
        ready = event.evidence_ns
        if ready is None or not event.decision_evidence:
            return None
        return cls(event.wheel, event.t_start_ns, event.t_end_ns, ready, event.decision_evidence)

    def joins(self, event: EventEstimate) -> bool:
        """Whether this may join ``event``'s decision: final by its end, and overlapping it."""
        return self.ready_ns <= event.t_end_ns and self.t_end_ns >= event.t_start_ns


def pooled(event: EventEstimate, partner: TrackEvidence | None,
           classifier: SurfaceClassifier) -> EventEstimate:
    """``event`` decided with ``partner``'s evidence, where both have some and pooling is on."""
    if (partner is None or not event.decision_evidence
            or not classifier.params.pool_track
            or not isinstance(classifier, LikelihoodClassifier)):
        return event
    decision = classifier.decide_pooled([event.decision_evidence, partner.log_likelihood],
                                        note=f', pooled with {partner.wheel}')
    return dataclasses.replace(event, decision=decision, pooled_with=partner.wheel)


def pool_events(events: Sequence[EventEstimate], names: Sequence[str],
                classifiers: Mapping[str, SurfaceClassifier]) -> list[EventEstimate]:
    """Every event of a recording decided with its track partner's evidence.

    Parameters
    ----------
    events : sequence of EventEstimate
        The recording's events, each decided alone.
    names : sequence of str
        ``wheels.names``.
    classifiers : mapping of str to SurfaceClassifier
        The classifier of each event kind.

    Returns
    -------
    list of EventEstimate
        The same events in the same order; where a partner's event joins
        (`TrackEvidence.joins`, the latest started one), decided with both.
    """
    evidence: dict[tuple[str, str], list[TrackEvidence]] = {}
    for e in events:
        if (found := TrackEvidence.of(e)) is not None:
            evidence.setdefault((e.wheel, e.kind), []).append(found)
    out = []
    for e in events:
        partner = track_partner(names, e.wheel)
        joining = [x for x in evidence.get((partner or '', e.kind), []) if x.joins(e)]
        best = max(joining, key=lambda x: x.t_start_ns, default=None)
        out.append(pooled(e, best, classifiers[e.kind]) if best is not None else e)
    return out
