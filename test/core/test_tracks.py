"""Pooling a braking's decision over the two wheels of one track."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tirefriction_ros.core.classifier import LikelihoodClassifier, ShapeClassifier, make_classifier
from tirefriction_ros.core.estimator import EventEstimate, WheelEstimators, evidence_stamp
from tirefriction_ros.core.events import SlipSample
from tirefriction_ros.core.params import (
    ClassifierParams,
    EstimatorConfig,
    EventParams,
    RegressionParams,
    WheelParams,
)
from tirefriction_ros.core.regression import CurvatureFit
from tirefriction_ros.core.tracks import TrackEvidence, pool_events, track_partner

NAMES = ('wheel_fl', 'wheel_fr', 'wheel_rl', 'wheel_rr')
CONFIG = EstimatorConfig(
    regression=RegressionParams(initial_covariance=1e9),
    wheels=WheelParams(names=NAMES, braked=NAMES, reference=()),
)
DT_NS = 10_000_000
N = 600
#: (start, ramp length, k) of each wheel's braking, in samples: the ramp reaches mu 0.8
#: and the wheel locks. The rear-left crosses mu_cut before the front-left locks; the
#: rear-right only after the front-right has locked.
BRAKINGS = {'wheel_fl': (50, 200, 26.0), 'wheel_rl': (50, 300, 25.0),
            'wheel_fr': (50, 150, 27.0), 'wheel_rr': (150, 300, 24.0)}


def streams(seed: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """mu and slip, shape (N, 4), of one braking on every wheel."""
    rng = np.random.default_rng(seed)
    mu = np.zeros((N, 4))
    s = np.zeros((N, 4))
    for j, name in enumerate(NAMES):
        start, ramp, k = BRAKINGS[name]
        mu[start:start + ramp, j] = -np.linspace(0.0, 0.8, ramp)
        s[:, j] = mu[:, j] / k + 0.002
        s[start + ramp:start + ramp + 20, j] = -0.5  # the wheel locks
        mu[start + ramp:start + ramp + 20, j] = -0.8
    mu += rng.normal(0.0, 0.005, mu.shape)
    s += rng.normal(0.0, 0.0005, s.shape)
    return mu, s


def run(config: EstimatorConfig) -> list[EventEstimate]:
    mu, s = streams()
    estimators = WheelEstimators(config)
    column = {name: j for j, name in enumerate(NAMES)}
    out = []
    for i in range(N):
        out += estimators.push(i * DT_NS, column, mu[i], s[i])
    return out + estimators.finish()


def with_classifier(**changes: object) -> EstimatorConfig:
    return dataclasses.replace(CONFIG, classifier=dataclasses.replace(CONFIG.classifier,
                                                                      **changes))


def test_track_partners_are_front_and_rear_of_one_side() -> None:
    assert [track_partner(NAMES, w) for w in NAMES] == [
        'wheel_rl', 'wheel_rr', 'wheel_fl', 'wheel_fr']
    assert track_partner(NAMES[:2], 'wheel_fl') is None
    assert track_partner(NAMES, 'spare') is None


def test_each_wheel_pools_the_evidence_its_partner_had_by_its_end() -> None:
    events = {e.wheel: e for e in run(CONFIG)}
    assert set(events) == set(NAMES)
    # the rear-left had passed mu_cut, live, when the front-left locked; the front-left's
    # ended event overlaps the rear-left's
    assert events['wheel_fl'].pooled_with == 'wheel_rl'
    assert events['wheel_rl'].pooled_with == 'wheel_fl'
    # the rear-right passed mu_cut only after the front-right had ended
    assert events['wheel_fr'].pooled_with is None
    assert events['wheel_rr'].pooled_with == 'wheel_fr'
    assert events['wheel_rl'].evidence_ns <= events['wheel_fl'].t_end_ns
    assert events['wheel_rr'].evidence_ns > events['wheel_fr'].t_end_ns
    classifier = make_classifier(CONFIG.classifier)
    assert isinstance(classifier, LikelihoodClassifier)
    fl, rl = events['wheel_fl'], events['wheel_rl']
    both = classifier.decide_pooled([fl.decision_evidence, rl.decision_evidence])
    assert fl.decision.surface == rl.decision.surface == both.surface
    assert fl.decision.confidence == rl.decision.confidence == both.confidence
    assert fl.to_record()['pooled_with'] == 'wheel_rl'


def test_the_streaming_estimators_and_the_recording_rule_pool_alike() -> None:
    pooled = run(CONFIG)
    alone = run(with_classifier(pool_track=False))
    assert all(e.pooled_with is None for e in alone)
    assert [e.decision for e in alone] != [e.decision for e in pooled]
    again = pool_events(alone, NAMES, {'braking': make_classifier(CONFIG.classifier)})
    assert [(e.wheel, e.decision, e.pooled_with) for e in again] == [
        (e.wheel, e.decision, e.pooled_with) for e in pooled]


def test_the_papers_rule_is_never_pooled() -> None:
    events = run(with_classifier(method='paper'))
    assert len(events) == 4
    assert all(e.pooled_with is None and not e.decision_evidence for e in events)


def test_an_event_without_a_usable_slope_gives_and_takes_nothing() -> None:
    # a mu_cut above the demand of every braking: no slope at mu_cut, nothing to pool
    events = run(with_classifier(mu_cut=0.9))
    assert all(e.pooled_with is None and not e.decision_evidence for e in events)
    assert all(e.evidence_ns is None for e in events)


def test_evidence_counts_once_its_event_cannot_be_discarded() -> None:
    """Past mu_cut, and long and strong enough for close_event to keep the event."""
    events = EventParams(min_duration_s=0.2, min_demand=0.15)
    stamps = [i * DT_NS for i in range(40)]

    def samples(mu: list[float]) -> list[SlipSample]:
        return [SlipSample(t, -m, -m / 25.0) for t, m in zip(stamps, mu, strict=True)]

    ramp = [0.01 * i for i in range(40)]
    # abs(mu) passes 0.1 at sample 11, but the event has lasted 0.2 s only at sample 20
    assert evidence_stamp(samples(ramp), 0.1, events) == stamps[20]
    # past mu_cut 0.05 at sample 6 and lasted at 20, but 0.15 is reached at 15: 20 still
    assert evidence_stamp(samples(ramp), 0.05, events) == stamps[20]
    late = dataclasses.replace(events, min_duration_s=0.0)
    # mu_cut below events.min_demand: the demand must reach min_demand too
    assert evidence_stamp(samples(ramp), 0.05, late) == stamps[15]
    assert evidence_stamp(samples(ramp), 0.5, events) is None
    assert evidence_stamp([], 0.1, events) is None
    e = run(CONFIG)[0]
    assert e.evidence_ns is not None
    assert TrackEvidence.of(e) == TrackEvidence(e.wheel, e.t_start_ns, e.t_end_ns,
                                                e.evidence_ns, e.decision_evidence)


@pytest.mark.parametrize('method', ['likelihood', 'shape'])
def test_one_events_pooled_decision_is_its_own(method: str) -> None:
    classifier = make_classifier(ClassifierParams(method=method))
    assert isinstance(classifier, LikelihoodClassifier)
    shape = CurvatureFit(0.04, 0.012, (1e-6, 0.0, 1e-5), 80)
    for k in (18.0, 24.0, 25.5, 33.0):
        alone = classifier.classify(k, 0.5, 1.0, shape)
        pooled = classifier.decide_pooled([classifier.log_likelihood(k, 1.0, shape)])
        assert pooled.surface == alone.surface
        assert pooled.confidence == pytest.approx(alone.confidence, abs=1e-12)
        if isinstance(classifier, ShapeClassifier):
            post = classifier.posterior(k, 1.0, shape)
            log_like = classifier.log_likelihood(k, 1.0, shape)
            mixed = np.exp(classifier.log_prior() + log_like)
            np.testing.assert_allclose(mixed / mixed.sum(), post, rtol=1e-12)


def test_two_events_that_agree_are_surer_than_either() -> None:
    classifier = make_classifier(ClassifierParams(method='shape'))
    assert isinstance(classifier, LikelihoodClassifier)
    shape = CurvatureFit(0.04, 0.035, (1e-6, 0.0, 1e-5), 80)  # a soapy road's bend
    one = classifier.log_likelihood(24.0, 1.0, shape)
    alone = classifier.classify(24.0, 0.5, 1.0, shape)
    both = classifier.decide_pooled([one, one])
    assert both.surface == alone.surface == 'lubricated'
    assert both.confidence > alone.confidence
