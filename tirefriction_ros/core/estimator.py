"""Per-event slip-slope estimation: segmentation, recursive fit and decision.

This is the classifier stage of the pipeline. It takes the (mu, s) stream
of one braked wheel, runs the recursive fit of Eq. (7) of [1]_ while an
event is live, records k_cut as the friction demand grows (Fig. 9), and at
the end of the event classifies k_cut at the configured mu_cut.

References
----------
.. [1] S. Mueller, M. Uchanski, K. Hedrick, ASME JDSMC 125 (2003) 607.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from tirefriction_ros.core.belief import RoadBelief
from tirefriction_ros.core.classifier import (
    CLASS_MU_CUT,
    Decision,
    LikelihoodClassifier,
    SurfaceClassifier,
    UnlabelledClasses,
    make_classifier,
    undecided,
    unlabelled_classes,
)
from tirefriction_ros.core.errors import EstimationError
from tirefriction_ros.core.events import BrakingEventDetector, EndReason, SlipSample
from tirefriction_ros.core.regression import (
    NO_CURVATURE,
    CurvatureFit,
    KCutCurve,
    RecursiveSlipSlope,
    SlopeFit,
    fit_slip_curvature,
    slip_slope_std,
)
from tirefriction_ros.core.tracks import TrackEvidence, pooled, track_partner
from tirefriction_ros.interfaces import NS_PER_S

if TYPE_CHECKING:
    from collections.abc import Iterator, Sequence

    from numpy.typing import NDArray

    from tirefriction_ros.core.events import EventUpdate
    from tirefriction_ros.core.params import ClassifierParams, EstimatorConfig, EventParams



@dataclass(frozen=True)
class EventEstimate:
    """The estimate of one braking event of one wheel.

    Attributes
    ----------
    wheel : str
        Wheel name.
    t_start_ns, t_end_ns : int
        Stamps of the event's first and last sample (pre-roll included), ns.
    mu_cut : float
        Friction demand of the samples behind ``k``: at most the configured
        mu_cut, and the event's full demand if it never reached that.
    k, delta : float
        Slope and offset of s = mu/k + delta at ``mu_cut``; NaN if no fit.
    demand : float
        Largest abs(mu) in the event.
    n_samples : int
        Samples in the event.
    end_reason : EndReason
        Why the event ended.
    decision : Decision
        Surface, mu_max estimate and confidence.
    curve : KCutCurve
        k_cut and delta_cut versus mu_cut over the whole event.
    samples : tuple of SlipSample
        The event's (mu, s) pairs, for plots.
    speed_std_mps : float
        Largest standard deviation of the ground speed behind the samples of
        the fit, m/s; 0 with free-rolling reference wheels.
    k_std : float
        Standard deviation of ``k``, with the noise of the measured mu and the
        correlation of neighbouring samples (`slip_slope_std`); NaN if no fit.
    fused_surface : str or None
        The road belief after this event, from it and the earlier events of
        the stream (`tirefriction_ros.core.belief`): its most probable class;
        None before any usable event.
    fused_probability : float
        The probability of ``fused_surface``; 0 when None.
    kind : str
        ``'braking'`` (mu and slip negative, decided at ``classifier.mu_cut``)
        or ``'traction'`` (the driven wheel accelerating: mu and slip
        positive, decided at ``traction.mu_cut``).
    shape : CurvatureFit
        Compliance and curvature of the slip curve behind ``k``
        (`fit_slip_curvature`); `NO_CURVATURE` if no fit.
    evidence : tuple of float
        What this event told the road belief: the likelihood p(k | c) of each
        class, normalised, in the order of ``classifier.surfaces``; empty
        when it told nothing (no usable slope).
    evidence_ns : int or None
        Stamp from which ``decision_evidence`` was final and the event sure
        to count (`evidence_stamp`); None if never.
    decision_evidence : tuple of float
        The log-likelihood of each class under the decision's own method
        (`LikelihoodClassifier.log_likelihood`, largest 0); empty for the
        paper's rule and without a usable slope. The wheel in the same track
        pools it (`tirefriction_ros.core.tracks`).
    pooled_with : str or None
        The wheel whose braking's evidence the decision pooled with this
        one's; None when it was decided alone.
    """

    wheel: str
    t_start_ns: int
    t_end_ns: int
    mu_cut: float
    k: float
    delta: float
    demand: float
    n_samples: int
    end_reason: EndReason
    decision: Decision
    curve: KCutCurve
    samples: tuple[SlipSample, ...] = field(repr=False, default=())
    speed_std_mps: float = 0.0
    k_std: float = math.nan
    fused_surface: str | None = None
    fused_probability: float = 0.0
    kind: str = 'braking'
    shape: CurvatureFit = NO_CURVATURE
    evidence: tuple[float, ...] = ()
    evidence_ns: int | None = None
    decision_evidence: tuple[float, ...] = field(repr=False, default=())
    pooled_with: str | None = None

    @property
    def t_start(self) -> float:
        """Start stamp, s."""
        return self.t_start_ns / NS_PER_S

    @property
    def t_end(self) -> float:
        """End stamp, s."""
        return self.t_end_ns / NS_PER_S

    def to_record(self) -> dict[str, Any]:
        """The event as plain values, keyed as the interface contract names them.

        This one record is what the ``evaluate`` JSON, the road-estimate
        status of the classifier node and the estimate bags hold.

        Returns
        -------
        dict
            ``wheel``; ``t_start`` and ``t_end`` in s; ``mu_cut``, ``k`` and
            ``delta`` of the fit (None where not finite); ``surface`` and
            ``mu_max`` (None when undecided); ``confidence``; ``demand``,
            the largest abs(mu); ``n_samples``; ``end_reason`` and ``reason``;
            ``speed_std_mps``, how well the ground speed was known; ``k_std``,
            the standard deviation of ``k`` (None where not finite);
            ``fused_surface`` and ``fused_probability``, the road belief after
            this event; ``kind``, ``'braking'`` or ``'traction'``;
            ``pooled_with``, the wheel in the same track whose braking the
            decision pooled (None when decided alone).

        Examples
        --------
        >>> from tirefriction_ros.core.classifier import undecided
        >>> from tirefriction_ros.core.regression import KCutCurve
        >>> e = EventEstimate('wheel_fl', 1_500_000_000, 4_000_000_000, 0.4, math.nan,
        ...                   math.nan, 0.4, 3, EndReason.LOCK, undecided('too few samples'),
        ...                   KCutCurve.from_fits([]))
        >>> record = e.to_record()
        >>> record['t_start'], record['k'], record['surface'], record['end_reason']
        (1.5, None, None, 'lock')
        """
        d = self.decision
        return {
            'wheel': self.wheel,
            't_start': self.t_start,
            't_end': self.t_end,
            'mu_cut': _finite(self.mu_cut),
            'k': _finite(self.k),
            'delta': _finite(self.delta),
            'surface': d.surface,
            'mu_max': d.mu_max,
            'confidence': float(d.confidence),
            'demand': _finite(self.demand),
            'n_samples': int(self.n_samples),
            'end_reason': self.end_reason.value,
            'reason': d.reason,
            'speed_std_mps': float(self.speed_std_mps),
            'k_std': _finite(self.k_std),
            'fused_surface': self.fused_surface,
            'fused_probability': float(self.fused_probability),
            'kind': self.kind,
            'pooled_with': self.pooled_with,
        }


def fit_samples(samples: Sequence[SlipSample], mu_cut: float) -> list[SlipSample]:
    """The samples behind k_cut: those before abs(mu) first exceeded ``mu_cut``."""
    for i, x in enumerate(samples):
        if abs(x.mu) > mu_cut:
            return list(samples[:i])
    return list(samples)


def evidence_stamp(samples: Sequence[SlipSample], mu_cut: float,
                   events: EventParams) -> int | None:
    """Stamp from which an event's decision evidence is final and the event sure to count.

    The first sample by which abs(mu) has passed ``mu_cut`` (the fit behind
    the decision is then that of the samples before), reached
    ``events.min_demand`` and the event has lasted ``events.min_duration_s``
    (so `close_event` will not discard it); None if never.
    """
    if not samples:
        return None
    start = samples[0].stamp_ns
    passed = False
    peak = 0.0
    for x in samples:
        demand = abs(x.mu)
        peak = max(peak, demand)
        passed = passed or demand > mu_cut
        # the tests of close_event, on what the event holds by this sample
        if (passed and peak >= events.min_demand
                and (x.stamp_ns - start) / NS_PER_S >= events.min_duration_s):
            return x.stamp_ns
    return None


@dataclass(frozen=True)
class CutFit:
    """What the samples behind k_cut give besides the slope: the inputs of a decision."""

    speed_std_mps: float
    k_std: float
    shape: CurvatureFit


def cut_fit(config: EstimatorConfig, samples: Sequence[SlipSample], chosen: SlopeFit) -> CutFit:
    """The ground-speed std, k_std and curvature of the samples behind ``chosen``."""
    behind = fit_samples(samples, chosen.mu_cut)
    speed_std = max((x.speed_std_mps for x in behind), default=0.0)
    lag = config.observer.derivative_window
    behind_mu, behind_s = [x.mu for x in behind], [x.s for x in behind]
    return CutFit(speed_std, slip_slope_std(behind_mu, behind_s, lag),
                  fit_slip_curvature(behind_mu, behind_s, lag))


def features_at(config: EstimatorConfig, estimate: EventEstimate,
                mu_cut: float) -> tuple[float, float, CurvatureFit]:
    """An event's k_cut, k_std and curvature fit at another ``mu_cut``.

    NaN, NaN and `NO_CURVATURE` where its demand never reached ``mu_cut``, it
    kept no samples, or its ground speed was too uncertain.
    """
    if not (estimate.demand >= mu_cut and estimate.samples
            and estimate.speed_std_mps <= config.observer.max_speed_std_mps):
        return math.nan, math.nan, NO_CURVATURE
    chosen = estimate.curve.fit_at(mu_cut)
    fit = cut_fit(config, estimate.samples, chosen)
    return chosen.k, fit.k_std, fit.shape


def classes_at_cut(config: EstimatorConfig,
                   estimates: Sequence[EventEstimate]) -> UnlabelledClasses | None:
    """The label-free classes of brakings, found at `CLASS_MU_CUT` (`unlabelled_classes`).

    None where ``classifier.mu_cut`` is not below it (the classes are then
    found at mu_cut itself) or they cannot be found there. A braking that
    never reached `CLASS_MU_CUT` gets no class.
    """
    if config.classifier.mu_cut >= CLASS_MU_CUT:
        return None
    deep = [features_at(config, e, CLASS_MU_CUT) for e in estimates]
    try:
        return unlabelled_classes(
            [d[2] for d in deep], dataclasses.replace(config.classifier, mu_cut=CLASS_MU_CUT),
            [d[0] for d in deep], [d[1] for d in deep])
    except EstimationError:
        return None


def usable_slope(config: EstimatorConfig, chosen: SlopeFit, fit: CutFit, demand: float,
                 mu_cut: float) -> bool:
    """Whether the slope behind a decision counts as evidence of the road."""
    return (chosen.n >= config.regression.min_points
            and fit.speed_std_mps <= config.observer.max_speed_std_mps
            and demand >= mu_cut and math.isfinite(chosen.k) and chosen.k > 0)


def decision_evidence(classifier: SurfaceClassifier, chosen: SlopeFit,
                      fit: CutFit) -> tuple[float, ...]:
    """The classes' log-likelihoods of a usable slope (`EventEstimate.decision_evidence`)."""
    if not isinstance(classifier, LikelihoodClassifier):
        return ()
    return tuple(float(x) for x in classifier.log_likelihood(chosen.k, fit.k_std, fit.shape))


def _finite(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


@dataclass(frozen=True)
class LiveFit:
    """The running fit of a live event, for the node's k_cut topic."""

    wheel: str
    stamp_ns: int
    fit: SlopeFit


#: The kinds of event, and the sign of mu (and slip) of each.
EVENT_KINDS: dict[str, int] = {'braking': -1, 'traction': 1}


def decision_params(config: EstimatorConfig, kind: str) -> ClassifierParams:
    """The classifier values that decide events of ``kind``.

    Brakings are decided with ``classifier``; traction events at their own
    demand with the ``traction`` values (`EstimatorConfig.traction_classifier`).
    """
    return config.traction_classifier() if kind == 'traction' else config.classifier


class EventEstimator:
    """Segments one wheel's (mu, s) stream and estimates each event of one kind.

    Parameters
    ----------
    config : EstimatorConfig
        Uses the ``events``, ``regression`` and ``classifier`` groups, and
        ``traction`` for traction events.
    wheel : str
        Name of the wheel, copied into the estimates.
    keep_samples : bool, optional
        Keep each event's samples in the estimate (for plots). Default True.
    kind : {'braking', 'traction'}, optional
        Brakings start when mu falls below ``-events.mu_start``, traction
        events when it rises above ``events.mu_start``. Default 'braking'.
    belief : RoadBelief, optional
        The road belief this estimator's events feed; shared by the braking
        and the traction estimator of one wheel. Default a fresh one.
    """

    def __init__(self, config: EstimatorConfig, wheel: str, *, keep_samples: bool = True,
                 kind: str = 'braking', belief: RoadBelief | None = None) -> None:
        if kind not in EVENT_KINDS:
            msg = f'kind must be one of {list(EVENT_KINDS)!r}, got {kind!r}'
            raise ValueError(msg)
        self.config = config
        self.wheel = wheel
        self.kind = kind
        self.keep_samples = keep_samples
        self.detector = BrakingEventDetector(config.events, EVENT_KINDS[kind])
        self.params = decision_params(config, kind)
        self.classifier = make_classifier(self.params)
        self.rls = RecursiveSlipSlope(
            config.regression.forgetting, config.regression.initial_covariance
        )
        self._samples: list[SlipSample] = []
        self._records: list[SlopeFit] = []
        self._start_ns = 0
        self._deferred: EstimatorConfig | None = None
        self.belief = belief if belief is not None else RoadBelief(
            config.classifier.surfaces, config.classifier.change_hazard)

    def reconfigure(self, config: EstimatorConfig) -> None:
        """Apply new parameters without a half-changed event.

        The ``classifier`` group applies at once: it acts only on the
        decision, so a live event is decided with the new values. The
        ``events`` and ``regression`` groups shape an event's samples and
        fit, so while an event is live they wait until it ends; every event
        is segmented and fitted with one set of values.
        """
        self.params = decision_params(config, self.kind)
        self.classifier = make_classifier(self.params)
        if config.classifier.surfaces != self.belief.surfaces:
            # in place: the belief may be shared with the wheel's other kind of event
            self.belief.surfaces = tuple(config.classifier.surfaces)
            self.belief.reset()
        self.belief.hazard = config.classifier.change_hazard
        if self.live:
            self._deferred = config
            self.config = dataclasses.replace(
                self.config, classifier=config.classifier, traction=config.traction)
        else:
            self._apply(config)

    def _apply(self, config: EstimatorConfig) -> None:
        self.config = config
        self._deferred = None
        self.detector.params = config.events
        self.rls.forgetting = config.regression.forgetting
        self.rls.initial_covariance = config.regression.initial_covariance

    @property
    def pending_config(self) -> EstimatorConfig | None:
        """Parameters that wait for the live event to end; None if there are none."""
        return self._deferred

    @property
    def live(self) -> bool:
        """Whether an event is running."""
        return self.detector.in_event

    def current_fit(self) -> SlopeFit:
        """The running fit of the live event."""
        return self.rls.estimate()

    def track_evidence(self, until_ns: int) -> TrackEvidence | None:
        """The live event's evidence for its track partner, if final by ``until_ns``.

        It is final once the demand has passed mu_cut: the decision's fit is
        then that of the samples before (`evidence_stamp`,
        `tirefriction_ros.core.tracks`). None while no event is live, before
        that, or without a usable slope.
        """
        samples = self._samples
        if not self.live or not samples:
            return None
        target = self.params.mu_cut
        ready = evidence_stamp(samples, target, self.config.events)
        if ready is None or ready > until_ns:
            return None
        chosen = KCutCurve.from_fits(self._records).fit_at(target)
        fit = cut_fit(self.config, samples, chosen)
        if not usable_slope(self.config, chosen, fit, self.rls.demand, target):
            return None
        evidence = decision_evidence(self.classifier, chosen, fit)
        if not evidence:
            return None
        return TrackEvidence(self.wheel, self._start_ns, samples[-1].stamp_ns, ready, evidence)

    def push(self, sample: SlipSample) -> EventEstimate | None:
        """Feed one sample; return the estimate of an event that this sample ended."""
        if not (math.isfinite(sample.mu) and math.isfinite(sample.s)):
            return None
        update = self.detector.push(sample)
        result = self._close(update) if update.ended is not None else None
        if update.ended is not None:
            self._apply_deferred()
        if update.started:
            self._open(update.started)
        elif update.active:
            self._add(sample)
        return result

    def finish(self) -> EventEstimate | None:
        """End the stream; return the estimate of an event still running."""
        update = self.detector.finish()
        result = self._close(update) if update.ended is not None else None
        self._apply_deferred()
        return result

    def _apply_deferred(self) -> None:
        if self._deferred is not None:
            self._apply(self._deferred)

    def _open(self, samples: list[SlipSample]) -> None:
        self.rls.reset()
        self._samples = []
        self._records = []
        self._start_ns = samples[0].stamp_ns
        for s in samples:
            self._add(s)

    def _add(self, sample: SlipSample) -> None:
        demand = abs(sample.mu)
        if demand > self.rls.demand and self.rls.n > 0:
            # record the fit of every sample before the demand first exceeded its old record
            self._records.append(self.rls.estimate())
        self.rls.update(sample.mu, sample.s)
        self._samples.append(sample)

    def _close(self, update: EventUpdate) -> EventEstimate | None:
        samples = self._samples
        reason = update.ended if update.ended is not None else EndReason.STREAM_END
        self._samples = []
        return close_event(
            self.config, self.wheel, self.classifier, self.belief, samples,
            self._records, self.rls.estimate(), self._start_ns, update.end_stamp_ns, reason,
            keep_samples=self.keep_samples, params=self.params, kind=self.kind,
        )


def close_event(
    config: EstimatorConfig,
    wheel: str,
    classifier: SurfaceClassifier,
    belief: RoadBelief,
    samples: Sequence[SlipSample],
    records: Sequence[SlopeFit],
    final: SlopeFit,
    start_ns: int,
    end_ns: int,
    reason: EndReason,
    *,
    keep_samples: bool = True,
    curve: KCutCurve | None = None,
    params: ClassifierParams | None = None,
    kind: str = 'braking',
) -> EventEstimate | None:
    """Decide one ended event; None when it is too short or too weak to count.

    The streaming `EventEstimator` and the vectorised offline path
    (`tirefriction_ros.core.batch`) both end their events here, so they
    decide alike. ``belief`` is updated with a counted event.

    Parameters
    ----------
    config : EstimatorConfig
        Uses the ``events``, ``regression``, ``observer`` and ``classifier`` groups.
    wheel : str
        Wheel name, copied into the estimate.
    classifier : SurfaceClassifier
        The decision rule (`make_classifier`).
    belief : RoadBelief
        The wheel's road belief, updated in place.
    samples : sequence of SlipSample
        The event's samples, pre-roll included.
    records : sequence of SlopeFit
        The fits recorded at each new record of abs(mu), before ``final``.
    final : SlopeFit
        The fit of all samples.
    start_ns, end_ns : int
        Stamps of the first and the last sample, ns.
    reason : EndReason
        Why the event ended.
    keep_samples : bool, optional
        Keep the samples in the estimate. Default True.
    curve : KCutCurve, optional
        The k_cut curve of ``records`` and ``final``, when already built.
    params : ClassifierParams, optional
        The values that decide the event (`decision_params`); default
        ``config.classifier``.
    kind : {'braking', 'traction'}, optional
        The event's kind, copied into the estimate. Default 'braking'.

    Returns
    -------
    EventEstimate or None
        The estimate; None for an event shorter than ``events.min_duration_s``
        or weaker than ``events.min_demand``.
    """
    duration_s = (end_ns - start_ns) / NS_PER_S
    if not samples or duration_s < config.events.min_duration_s:
        return None
    if final.mu_cut < config.events.min_demand:
        return None
    if curve is None:
        curve = KCutCurve.from_fits([*records, final])
    if params is None:
        params = config.classifier
    target = params.mu_cut
    chosen = final if final.mu_cut <= target else curve.fit_at(target)
    fit = cut_fit(config, samples, chosen)
    speed_std, k_std, shape = fit.speed_std_mps, fit.k_std, fit.shape
    limit = config.observer.max_speed_std_mps
    if chosen.n < config.regression.min_points:
        decision = undecided('too few samples')
    elif speed_std > limit:
        decision = undecided(
            f'ground speed too uncertain: std {speed_std:.3f} m/s above '
            f'observer.max_speed_std_mps {limit:g}'
        )
    else:
        decision = classifier.classify(chosen.k, final.mu_cut, k_std, shape)
    usable = usable_slope(config, chosen, fit, final.mu_cut, target)
    likelihood = (
        LikelihoodClassifier(params, params.k_noise_std).posterior(chosen.k, k_std)
        if usable else None
    )
    fused_surface, fused_probability = belief.update(likelihood)
    return EventEstimate(
        wheel=wheel,
        t_start_ns=start_ns,
        t_end_ns=end_ns,
        mu_cut=chosen.mu_cut,
        k=chosen.k,
        delta=chosen.delta,
        demand=final.mu_cut,
        n_samples=len(samples),
        end_reason=reason,
        decision=decision,
        curve=curve,
        samples=tuple(samples) if keep_samples else (),
        speed_std_mps=speed_std,
        k_std=k_std,
        fused_surface=fused_surface,
        fused_probability=fused_probability,
        kind=kind,
        shape=shape,
        evidence=() if likelihood is None else tuple(float(x) for x in likelihood),
        evidence_ns=evidence_stamp(samples, target, config.events),
        decision_evidence=decision_evidence(classifier, chosen, fit) if usable else (),
    )


class WheelEstimators(Mapping[str, EventEstimator]):
    """The event estimators of a stream, reconfigured together.

    As a mapping: one braking `EventEstimator` per braked wheel
    (``wheels.braked``). With ``vehicle.driven_axle`` set, each driven wheel
    also has a traction estimator (`traction`); the braking and the traction
    estimator of one wheel feed one road belief, so traction events and
    brakings are fused.

    Parameters
    ----------
    config : EstimatorConfig
        The configuration; ``wheels.braked`` and ``vehicle.driven_axle`` name
        the wheels.
    keep_samples : bool, optional
        Keep each event's samples in the estimates. Default True.
    """

    def __init__(self, config: EstimatorConfig, *, keep_samples: bool = True) -> None:
        self.keep_samples = keep_samples
        self._names = config.wheels.names
        # each wheel's and kind's latest ended event with track evidence
        self._evidence: dict[tuple[str, str], TrackEvidence] = {}
        self._beliefs: dict[str, RoadBelief] = {}
        self._by_wheel = {w: self._make(config, w, 'braking') for w in config.wheels.braked}
        self.traction: dict[str, EventEstimator] = {
            w: self._make(config, w, 'traction') for w in config.driven_wheels
        }
        self._pairs = self._list()

    def _make(self, config: EstimatorConfig, wheel: str, kind: str) -> EventEstimator:
        belief = self._beliefs.get(wheel)
        if belief is None:
            belief = RoadBelief(config.classifier.surfaces, config.classifier.change_hazard)
            self._beliefs[wheel] = belief
        return EventEstimator(config, wheel, keep_samples=self.keep_samples, kind=kind,
                              belief=belief)

    def _list(self) -> list[tuple[str, EventEstimator]]:
        return [*self._by_wheel.items(), *self.traction.items()]

    def __getitem__(self, wheel: str) -> EventEstimator:
        return self._by_wheel[wheel]

    def __iter__(self) -> Iterator[str]:
        return iter(self._by_wheel)

    def __len__(self) -> int:
        return len(self._by_wheel)

    def every(self) -> list[tuple[str, EventEstimator]]:
        """Every estimator with its wheel: the brakings', then the traction ones."""
        return self._pairs

    @property
    def beliefs(self) -> dict[str, RoadBelief]:
        """The road belief of every wheel estimated, braked or driven (one per wheel)."""
        return {w: e.belief for w, e in self._pairs}

    @property
    def wheels(self) -> tuple[str, ...]:
        """Every wheel an estimator needs, braked wheels first."""
        return tuple(dict.fromkeys(w for w, _ in self._pairs))

    def push(self, stamp_ns: int, column: Mapping[str, int], mu: Sequence[float] | NDArray[Any],
             slip: Sequence[float] | NDArray[Any],
             speed_std_mps: float = 0.0) -> list[EventEstimate]:
        """Feed one instant to every estimator; return the events it ended.

        ``column`` maps a wheel name to its index in ``mu`` and ``slip``.
        """
        done = []
        for wheel, estimator in self._pairs:
            i = column[wheel]
            result = estimator.push(SlipSample(stamp_ns, float(mu[i]), float(slip[i]),
                                               speed_std_mps))
            if result is not None:
                done.append(result)
        return self._pool(done) if done else done

    def _estimator(self, wheel: str, kind: str) -> EventEstimator | None:
        return (self._by_wheel if kind == 'braking' else self.traction).get(wheel)

    def _pool(self, done: list[EventEstimate]) -> list[EventEstimate]:
        """The ended events decided with their track partners' evidence (`core.tracks`)."""
        for e in done:
            if (found := TrackEvidence.of(e)) is not None:
                self._evidence[e.wheel, e.kind] = found
        out = []
        for e in done:
            partner = track_partner(self._names, e.wheel)
            own = self._estimator(e.wheel, e.kind)
            if partner is None or own is None or not e.decision_evidence:
                out.append(e)
                continue
            other = self._estimator(partner, e.kind)
            evidence = None if other is None else other.track_evidence(e.t_end_ns)
            if evidence is None:
                last = self._evidence.get((partner, e.kind))
                evidence = last if last is not None and last.joins(e) else None
            out.append(pooled(e, evidence, own.classifier))
        return out

    def reconfigure(self, config: EstimatorConfig) -> list[EventEstimate]:
        """Apply new parameters; return the events of wheels that are no longer estimated.

        A wheel that leaves ``wheels.braked`` (or the driven axle) has its
        live event decided at once; a wheel that joins starts with no
        history; the others keep their live events (see
        `EventEstimator.reconfigure`).
        """
        self._names = config.wheels.names
        done = []
        for wanted, estimators, kind in ((config.wheels.braked, self._by_wheel, 'braking'),
                                         (config.driven_wheels, self.traction, 'traction')):
            for wheel in [w for w in estimators if w not in wanted]:
                if (estimate := estimators.pop(wheel).finish()) is not None:
                    done.append(estimate)
            for estimator in estimators.values():
                estimator.reconfigure(config)
            for wheel in wanted:
                if wheel not in estimators:
                    estimators[wheel] = self._make(config, wheel, kind)
        self._pairs = self._list()
        return self._pool(done) if done else done

    def finish(self) -> list[EventEstimate]:
        """End the stream of every wheel; return the events still running."""
        return self._pool([r for _, e in self._pairs if (r := e.finish()) is not None])
