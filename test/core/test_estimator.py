from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from tirefriction_ros.core.estimator import EventEstimator
from tirefriction_ros.core.events import EndReason, SlipSample
from tirefriction_ros.core.params import ClassifierParams, EstimatorConfig, RegressionParams
from tirefriction_ros.core.regression import fit_slip_slope

CONFIG = EstimatorConfig(regression=RegressionParams(initial_covariance=1e9))


def braking(rng: np.random.Generator, k: float, peak: float = 0.8,
            n: int = 300, bend: float = 0.0) -> list[SlipSample]:
    """A braking whose slip is |s| = |mu| / k + ``bend`` mu^2 (a soapy road bends more)."""
    mu = np.concatenate([np.zeros(50), -np.linspace(0.0, peak, n)]) + rng.normal(0, 0.005, n + 50)
    s = mu / k - bend * mu**2 + 0.002 + rng.normal(0.0, 0.0005, mu.size)
    s[-20:] = -0.5  # the wheel locks
    return [SlipSample(i * 10_000_000, float(m), float(x))
            for i, (m, x) in enumerate(zip(mu, s, strict=True))]


def run(estimator: EventEstimator, samples: list[SlipSample]) -> list:
    out = [r for x in samples if (r := estimator.push(x)) is not None]
    if (last := estimator.finish()) is not None:
        out.append(last)
    return out


def test_event_slope_at_mu_cut_equals_the_batch_fit_of_its_samples() -> None:
    estimator = EventEstimator(CONFIG, 'wheel_fl')
    (event,) = run(estimator, braking(np.random.default_rng(1), k=30.0))
    assert event.end_reason is EndReason.LOCK
    mu = np.array([x.mu for x in event.samples])
    s = np.array([x.s for x in event.samples])
    batch = fit_slip_slope(mu, s, mu_cut=0.4)
    np.testing.assert_allclose([event.k, event.delta, event.mu_cut], [batch.k, batch.delta,
                               batch.mu_cut], rtol=1e-6, err_msg='RLS k_cut vs batch')
    assert event.k == pytest.approx(30.0, rel=0.05)
    assert event.decision.surface == 'dry' and event.decision.mu_max == 1.0


def test_whole_k_cut_curve_equals_batch_fits() -> None:
    estimator = EventEstimator(CONFIG, 'wheel_fl')
    # the slope and the bend of the soapy class (the secant effect)
    (event,) = run(estimator, braking(np.random.default_rng(2), k=22.0, bend=0.04))
    mu = np.array([x.mu for x in event.samples])
    s = np.array([x.s for x in event.samples])
    for cut in (0.15, 0.25, 0.4, 0.6):
        fit = event.curve.fit_at(cut)
        batch = fit_slip_slope(mu, s, mu_cut=cut)
        np.testing.assert_allclose(fit.k, batch.k, rtol=1e-5, err_msg=f'mu_cut {cut}')
        assert fit.n == batch.n
    assert event.decision.surface == 'lubricated'


def test_undecided_when_the_demand_stays_below_mu_cut() -> None:
    estimator = EventEstimator(CONFIG, 'wheel_fl')
    samples = braking(np.random.default_rng(3), k=30.0, peak=0.3)[:-20]
    (event,) = run(estimator, samples)
    assert event.end_reason is EndReason.STREAM_END
    assert not event.decision.decided and event.decision.reason == 'demand below mu_cut'
    assert event.mu_cut == pytest.approx(event.demand) and math.isfinite(event.k)


def test_weak_or_short_events_are_discarded() -> None:
    estimator = EventEstimator(CONFIG, 'wheel_fl')
    samples = braking(np.random.default_rng(4), k=30.0, peak=0.12)[:-20]
    assert run(estimator, samples) == []


def test_configured_mu_cut_is_used() -> None:
    config = dataclasses.replace(CONFIG, classifier=ClassifierParams(mu_cut=0.2))
    (event,) = run(EventEstimator(config, 'w'), braking(np.random.default_rng(5), k=30.0))
    assert event.mu_cut <= 0.2 < event.demand


def test_non_finite_samples_are_skipped() -> None:
    estimator = EventEstimator(CONFIG, 'wheel_fl')
    samples = braking(np.random.default_rng(6), k=30.0)
    samples.insert(200, SlipSample(samples[199].stamp_ns + 1, math.nan, 0.0))
    (event,) = run(estimator, samples)
    assert event.decision.decided


def test_record_holds_the_contract_keys_with_none_for_missing_numbers() -> None:
    (event,) = run(EventEstimator(CONFIG, 'wheel_fl'), braking(np.random.default_rng(4), k=30.0))
    record = event.to_record()
    contract = ['wheel', 't_start', 't_end', 'mu_cut', 'k', 'delta', 'surface', 'mu_max',
                'confidence']
    assert list(record)[:len(contract)] == contract
    assert record['t_start'] == event.t_start_ns / 1e9
    assert record['k'] == event.k and record['surface'] == event.decision.surface
    assert record['end_reason'] == 'lock'
    blank = dataclasses.replace(event, k=math.nan, delta=math.inf)
    assert blank.to_record()['k'] is None and blank.to_record()['delta'] is None


def test_reconfigure_defers_segmentation_and_fit_values_until_the_live_event_ends() -> None:
    samples = braking(np.random.default_rng(5), k=30.0)
    (reference,) = run(EventEstimator(CONFIG, 'wheel_fl'), samples)
    estimator = EventEstimator(CONFIG, 'wheel_fl')
    middle = next(i for i, s in enumerate(samples) if s.stamp_ns > reference.t_start_ns) + 50
    assert not [r for s in samples[:middle] if (r := estimator.push(s)) is not None]
    assert estimator.live
    changed = dataclasses.replace(
        CONFIG,
        regression=RegressionParams(initial_covariance=1e9, forgetting=0.9),
        classifier=ClassifierParams(method='paper', k_threshold=(500.0,)),
    )
    estimator.reconfigure(changed)
    assert estimator.pending_config == changed
    assert estimator.rls.forgetting == 1.0, 'the live fit keeps its forgetting factor'
    (event,) = [r for s in samples[middle:] if (r := estimator.push(s)) is not None]
    assert event.k == reference.k and event.t_start_ns == reference.t_start_ns
    assert event.decision.surface == 'lubricated', 'the new threshold decides the event'
    assert estimator.pending_config is None
    assert estimator.rls.forgetting == 0.9 and estimator.config == changed


def test_wheel_estimators_decide_a_wheel_that_is_no_longer_braked() -> None:
    from tirefriction_ros.core.estimator import WheelEstimators
    from tirefriction_ros.core.params import WheelParams

    samples = braking(np.random.default_rng(6), k=30.0)
    both = dataclasses.replace(CONFIG, wheels=WheelParams(braked=('wheel_fl', 'wheel_fr')))
    estimators = WheelEstimators(both)
    for sample in samples[:250]:
        for estimator in estimators.values():
            estimator.push(sample)
    assert estimators['wheel_fr'].live
    done = estimators.reconfigure(CONFIG)
    assert [e.wheel for e in done] == ['wheel_fr']
    assert list(estimators) == ['wheel_fl'] and estimators['wheel_fl'].live
