"""The fused road belief over the brakings of one drive."""

from __future__ import annotations

import numpy as np
import pytest

from tirefriction_ros.core.belief import RoadBelief
from tirefriction_ros.core.estimator import EventEstimator
from tirefriction_ros.core.events import SlipSample
from tirefriction_ros.core.params import ClassifierParams, EstimatorConfig

# the belief fuses the likelihoods of k_cut; its decisions are those of that method
CONFIG = EstimatorConfig(classifier=ClassifierParams(method='likelihood'))
# the road of each braking: changes after 8, 16, 24, ... brakings
ROADS = (['dry'] * 8 + ['lubricated'] * 8) * 4


def drive(seed: int) -> list[SlipSample]:
    """Successive crescendo brakings on one stream, each with its class's slope."""
    rng = np.random.default_rng(seed)
    p = CONFIG.classifier
    samples: list[SlipSample] = []
    t = 0
    for road in ROADS:
        index = p.surfaces.index(road)
        k = rng.normal(p.k_mean[index], p.k_std[index])
        mu = np.concatenate([np.zeros(50), -np.linspace(0.0, 0.5, 250), np.zeros(60)])
        mu = mu + rng.normal(0.0, 0.003, mu.size)
        s = mu / k + rng.normal(0.0, 3e-4, mu.size)
        for m, x in zip(mu, s, strict=True):
            samples.append(SlipSample(t, float(m), float(x)))
            t += 10_000_000
        t += 5 * 1_000_000_000  # seconds between brakings: only the brakings were kept
    return samples


def run(config: EstimatorConfig, samples: list[SlipSample]) -> list:
    estimator = EventEstimator(config, 'wheel_fl', keep_samples=False)
    out = [r for x in samples if (r := estimator.push(x)) is not None]
    if (last := estimator.finish()) is not None:
        out.append(last)
    return out


def test_fused_belief_is_right_after_the_first_two_brakings_of_a_change() -> None:
    fused, alone, second = [], [], []
    true_prob = np.zeros((8, 8))  # seed, position after a change: P(true road)
    for seed in range(1, 9):
        events = run(CONFIG, drive(seed))
        assert len(events) == len(ROADS)
        for i, e in enumerate(events):
            if i % 8 >= 2:
                fused.append(e.fused_surface == ROADS[i])
                alone.append(e.decision.surface == ROADS[i])
            if i % 8 == 1 and i > 1:
                second.append(e.fused_surface == ROADS[i])
            p = e.fused_probability if e.fused_surface == ROADS[i] else 1 - e.fused_probability
            true_prob[seed - 1, i % 8] += p / (len(ROADS) // 8)
    # measured: 97.4% fused against 90.1% for each braking alone (hazard 0.1)
    assert np.mean(fused) >= 0.95, (np.mean(fused), np.mean(alone))
    assert np.mean(fused) > np.mean(alone) + 0.04
    # it follows a change by the second braking after it (measured 94%)
    assert np.mean(second) >= 0.85
    # and sharpens while the road stays the same
    by_position = true_prob.mean(axis=0)
    # (measured 0.72, 0.89, then 0.93-0.97: saturated, with an outlier now and then)
    assert by_position[0] < by_position[1] < by_position[2:].mean(), by_position
    record = run(CONFIG, drive(1))[-1].to_record()
    assert record['fused_surface'] in CONFIG.classifier.surfaces
    assert 0.5 < record['fused_probability'] <= 1.0


def test_belief_follows_a_change_within_two_brakings() -> None:
    b = RoadBelief(('lubricated', 'dry'), 0.1)
    for _ in range(10):
        b.update([0.1, 0.9])
    assert b.current()[0] == 'dry'
    b.update([0.9, 0.1])
    surface, _ = b.update([0.9, 0.1])
    assert surface == 'lubricated'


def test_no_usable_slope_only_lets_the_road_change() -> None:
    b = RoadBelief(('lubricated', 'dry'), 0.2)
    assert b.update(None) == (None, 0.0)
    b.update([0.1, 0.9])
    before = b.current()[1]
    surface, after = b.update(None)
    assert surface == 'dry' and after < before
    np.testing.assert_allclose(after, 0.8 * before + 0.2 * (1 - before), rtol=1e-12)


def test_hazard_is_checked() -> None:
    with pytest.raises(ValueError, match='hazard'):
        RoadBelief(('a', 'b'), 1.0)
    # tuned on the simulated surface-change drives of seeds 100 to 111 (tools/accuracy.py);
    # on seeds 100 to 229 no other hazard (0.02-0.3) is right on more settled brakings
    assert ClassifierParams().change_hazard == 0.05


def test_every_record_carries_k_std_and_the_fused_belief() -> None:
    events = run(CONFIG, drive(4)[:3 * 360])
    assert len(events) == 3
    for e in events:
        record = e.to_record()
        assert {'k_std', 'fused_surface', 'fused_probability', 'speed_std_mps'} <= set(record)
        # k of about 22-32 from 250 samples with slip noise 3e-4: a fraction of a unit
        assert 0.0 < record['k_std'] < 0.1 * record['k'], record
    # the first braking's belief is its own posterior (widened by its k_std)
    first = events[0]
    assert first.fused_surface == first.decision.surface
    assert first.fused_probability == pytest.approx(first.decision.confidence, abs=0.01)


def gentle_braking(t0: int) -> list[SlipSample]:
    """One braking that peaks at |mu| 0.3, below mu_cut 0.4: no usable slope."""
    mu = np.concatenate([np.zeros(50), -np.linspace(0.0, 0.3, 150), np.zeros(60)])
    return [SlipSample(t0 + i * 10_000_000, float(m), float(m / 30.0)) for i, m in enumerate(mu)]


def test_the_fused_belief_is_the_filter_of_each_events_evidence() -> None:
    samples = drive(3)[:6 * 360]
    samples += gentle_braking(samples[-1].stamp_ns + 5 * 1_000_000_000)
    events = run(CONFIG, samples)
    assert len(events) == 7
    assert events[-1].evidence == (), 'a braking below mu_cut tells the belief nothing'
    belief = RoadBelief(CONFIG.classifier.surfaces, CONFIG.classifier.change_hazard)
    for e in events:
        if e.evidence:
            assert len(e.evidence) == 2 and sum(e.evidence) == pytest.approx(1.0)
        surface, p = belief.update(e.evidence or None)
        assert surface == e.fused_surface
        assert p == pytest.approx(e.fused_probability, rel=1e-12)
    # the first braking's belief is its own evidence; one that tells nothing only predicts
    assert events[0].fused_probability == pytest.approx(max(events[0].evidence), rel=1e-12)
    h = CONFIG.classifier.change_hazard
    before = events[-2].fused_probability
    assert events[-1].fused_surface == events[-2].fused_surface
    assert events[-1].fused_probability == pytest.approx((1 - h) * before + h * (1 - before))
