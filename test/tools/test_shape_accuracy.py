"""The default method against the paper's rule, on small seeded campaigns of two vehicles."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tirefriction_ros.core.paramfile import load_config
from tirefriction_ros.sim.scenario import load_campaign
from tirefriction_ros.tools.accuracy import calibrated, run_events, score

ROOT = Path(__file__).resolve().parents[2]


def paper_rule_and_shape(name: str, params: Path | None) -> dict[str, dict[str, Any]]:
    """`paper` and `shape` calibrated on seed 1 of vehicle ``name``, scored at mu_cut 0.4.

    Scored on seeds 3003-3004 (56 brakings), not among `tirefriction accuracy`'s seeds,
    with the parameter file ``params`` (None: the shipped defaults) and the vehicle's own
    parameters.
    """
    campaign = load_campaign(ROOT / 'config' / f'campaign_{name}.yaml')
    config = load_config(params)
    if name != 'paper':
        config = dataclasses.replace(config, vehicle=campaign.vehicle, wheels=campaign.wheels)
    events = run_events(campaign, {'paper': config}, [1, 3003, 3004], jobs=2,
                        quiet=True)['paper']
    calibration = events.pop(1)
    tests = [e for seed in events.values() for e in seed]
    return {method: score(calibrated(method, calibration, config, 0.4), tests, config)
            for method in ('paper', 'shape')}


@pytest.mark.parametrize('name', ['paper', 'compact'])
def test_with_the_refinements_off_shape_still_beats_the_papers_rule_and_rarely_abstains(
        name: str) -> None:
    """With config/uncorrected_params.yaml (the paper's measurement): 2 and 5 errors
    against the paper rule's 6 and 9."""
    result = paper_rule_and_shape(name, ROOT / 'config' / 'uncorrected_params.yaml')
    paper, shape = result['paper'], result['shape']
    assert shape['wrong'] <= paper['wrong'], result
    assert shape['undecided'] <= 0.1, result
    # its probabilities are sharper and truer than the paper rule's 0 or 1
    assert shape['brier'] < paper['brier'], result


@pytest.mark.parametrize('name', ['paper', 'suv', 'compact'])
def test_shape_makes_at_most_half_the_papers_rule_errors(name: str) -> None:
    """The benchmark's first target at mu_cut 0.4, with the shipped defaults.

    With the tone rings corrected and remembered, the slip matched and the curvature
    trusted, `shape` makes 1, 3 and 2 errors against the paper rule's 11, 12 and 8 (paper
    car, SUV, compact), at most 8.9% undecided. With the refinements off
    (config/uncorrected_params.yaml), on the same brakings: 2, 9 and 5 against 6, 14 and 9.
    """
    result = paper_rule_and_shape(name, None)
    paper, shape = result['paper'], result['shape']
    assert paper['wrong'] >= 4, result  # enough for half of it to mean something
    assert shape['wrong'] <= 0.5 * paper['wrong'], result
    assert shape['undecided'] <= 0.1, result


def test_the_matched_slip_parts_the_curvature_of_the_stiff_tyres_classes_better() -> None:
    """On the SUV's calibration brakings, with the tone rings corrected and remembered.

    Measured: the curvature b tells soapy from dry brakings with an AUC of 0.65 at mu_cut
    0.3 and 0.78 at 0.4 with the slip of the window's middle sample, 0.81 and 0.86 with
    the slip matched to mu's filter.
    """
    campaign = load_campaign(ROOT / 'config' / 'campaign_suv.yaml')
    both = dataclasses.replace(load_config(None), vehicle=campaign.vehicle,
                               wheels=campaign.wheels)
    ring = dataclasses.replace(both, observer=dataclasses.replace(both.observer,
                                                                  matched_slip=False))
    events = run_events(campaign, {'ring': ring, 'matched': both}, [1], jobs=1, quiet=True)
    lag = ring.observer.derivative_window
    for mu_cut in (0.3, 0.4):
        auc = {}
        for name, by_seed in events.items():
            soapy, dry = [], []
            for e in by_seed[1]:
                fit = e.shape_at(mu_cut, lag)
                if fit.valid:
                    (soapy if e.truth_mu_max < 0.8 else dry).append(fit.curvature)
            # the share of (soapy, dry) pairs in which the soapy braking bends more
            auc[name] = float(np.mean(np.array(soapy)[:, None] > np.array(dry)[None, :]))
        assert auc['matched'] >= auc['ring'] + 0.05, (mu_cut, auc)


def test_keeping_the_curvature_the_refinements_inform_beats_the_papers_rule_a_step_lower() -> None:
    """The SUV at mu_cut 0.3, with the tone rings corrected and the slip matched.

    On its 28 labelled calibration brakings the leave-one-out test drops the curvature,
    which then decides 27% wrong and leaves 14% undecided on two further seeds. Kept
    (classifier.trust_curvature, as shipped), it decides 20% wrong:
    fewer than the paper's rule does at mu_cut 0.4 (22%), although it decides at less
    demand.
    """
    campaign = load_campaign(ROOT / 'config' / 'campaign_suv.yaml')
    kept = dataclasses.replace(load_config(None), vehicle=campaign.vehicle,
                               wheels=campaign.wheels)
    assert kept.classifier.trust_curvature
    tested = dataclasses.replace(kept, classifier=dataclasses.replace(
        kept.classifier, trust_curvature=False))
    events = run_events(campaign, {'paper': kept}, [1, 3003, 3004], jobs=1, quiet=True)['paper']
    calibration = events.pop(1)
    tests = [e for seed in events.values() for e in seed]
    result = {}
    for name, config in (('kept', kept), ('tested', tested)):
        classifier = calibrated('shape', calibration, config, 0.3)
        means = np.asarray(classifier.params.shape_mean).reshape(-1, 2)
        result[name] = score(classifier, tests, config)
        result[name]['curvature_means'] = means[:, 1].tolist()
    result['paper'] = score(calibrated('paper', calibration, kept, 0.4), tests, kept)
    # the test cancels the curvature (one mean for both classes); kept, soapy bends more
    low, high = result['tested']['curvature_means']
    assert low == high, result
    low, high = result['kept']['curvature_means']
    assert low > 2.0 * high, result
    assert result['kept']['error'] < result['tested']['error'], result
    assert result['kept']['error'] <= result['paper']['error'], result
    assert result['kept']['undecided'] <= 0.1, result
    assert result['kept']['brier'] < result['tested']['brier'] < result['paper']['brier'], result


def test_without_labels_four_campaigns_match_one_labelled_campaign() -> None:
    """The compact, with the tone rings corrected and the slip matched, at mu_cut 0.4.

    Learnt from the 112 brakings of seeds 1-4 without their truth, the classes of the
    joint (log k_cut, b) mixture decide the brakings of two further seeds about as well as
    the labelled calibration on seed 1 (1 wrong against 2); the slope's classes with the
    brush model's curvature, what the label-free calibration learns without the trusted
    curvature, get 7 wrong (9 from seeds 1-9).
    """
    campaign = load_campaign(ROOT / 'config' / 'campaign_compact.yaml')
    config = dataclasses.replace(load_config(None), vehicle=campaign.vehicle,
                                 wheels=campaign.wheels)
    slope = dataclasses.replace(config, classifier=dataclasses.replace(
        config.classifier, trust_curvature=False))
    events = run_events(campaign, {'paper': config}, [*range(1, 5), 3003, 3004], jobs=2,
                        quiet=True)['paper']
    tests = [e for seed in (3003, 3004) for e in events.pop(seed)]
    unlabelled = [e for seed in range(1, 5) for e in events[seed]]
    labelled = score(calibrated('shape', events[1], config, 0.4), tests, config)
    joint = score(calibrated('unlabelled', unlabelled, config, 0.4), tests, config)
    slopes = score(calibrated('unlabelled', unlabelled, slope, 0.4), tests, slope)
    assert joint['wrong'] <= max(1.5 * labelled['wrong'], 1), (joint, labelled)
    assert joint['undecided'] <= 0.1, joint
    assert joint['wrong'] <= 0.5 * slopes['wrong'], (joint, slopes)
