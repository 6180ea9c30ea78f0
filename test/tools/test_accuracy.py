"""`tirefriction accuracy`: methods side by side, on a small seeded campaign."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import pytest
import yaml

from tirefriction_ros.cli import main
from tirefriction_ros.core.params import EstimatorConfig
from tirefriction_ros.core.pipeline import estimate_recording
from tirefriction_ros.core.tonering import RingMemory
from tirefriction_ros.sim.scenario import load_campaign, simulate_event
from tirefriction_ros.tools.accuracy import run_events

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / 'config' / 'campaign_paper.yaml'


@pytest.fixture(scope='module')
def document(tmp_path_factory: pytest.TempPathFactory) -> dict:
    tmp = tmp_path_factory.mktemp('accuracy')
    tree = yaml.safe_load(PAPER.read_text())
    tree['seed'] = 40
    tree['surfaces'][0]['count'] = 2
    tree['surfaces'][1]['count'] = 2
    campaign = tmp / 'small.yaml'
    campaign.write_text(yaml.safe_dump(tree))
    out = tmp / 'a.json'
    assert main(['accuracy', '--campaign', str(campaign), '--seeds', '1', '--scenario', 'paper',
                 '--scenario', 'all_wheel_reference', '--scenario', 'traction_fwd',
                 '--json', str(out),
                 '--report', str(tmp / 'report'), '--quiet', '--jobs', '1',
                 '--vehicle', 'none', '--unlabelled-campaigns', '4']) == 0
    assert (tmp / 'report' / 'error_vs_demand.png').stat().st_size > 0
    text = (tmp / 'report' / 'accuracy.txt').read_text()
    assert 'all_wheel_reference' in text and 'traction_fwd' in text
    return json.loads(out.read_text())


def test_every_method_at_every_table_demand(document: dict) -> None:
    assert document['seeds'] == [40]
    assert document['calibration_seed'] == 1
    # the label-free method learns from the brakings of four campaigns, the labelled from one
    assert document['unlabelled_seeds'] == [1, 2, 3, 4]
    assert list(document['scenarios']) == ['paper', 'all_wheel_reference', 'traction_fwd']
    for name in ('paper', 'all_wheel_reference'):
        results = document['scenarios'][name]['results']
        assert set(results) == {'paper', 'likelihood', 'shape', 'unlabelled'}
        for by_cut in results.values():
            for cut in ('0.2', '0.3', '0.4'):
                r = by_cut[cut]
                assert {'error', 'undecided', 'brier', 'events', 'decided'} <= set(r), r
                assert 0.0 <= r['undecided'] <= 1.0
    rows = {(r['scenario'], r['method']): r for r in document['table']}
    assert ('all_wheel_reference', 'paper') in rows
    assert 'undecided' in rows['paper', 'unlabelled']['0.4']
    # the traction scenario's label-free method has its 4 accelerations alone: too few
    traction = document['scenarios']['traction_fwd']['results']['unlabelled']['0.15']
    assert 'needs at least 8' in traction['calibration']


def test_the_unlabelled_pools_follow_each_calibration_seed() -> None:
    from tirefriction_ros.core.errors import ConfigError
    from tirefriction_ros.tools.accuracy import seeds_to_run, split_calibrations, unlabelled_pools

    assert unlabelled_pools([1, 2], 3, [2003], ['paper']) == {}
    pools = unlabelled_pools([1, 2], 3, [2003], ['paper', 'unlabelled'])
    assert pools == {1: [1, 2, 3], 2: [2, 3, 4]}
    assert seeds_to_run([1, 2], pools, [2003]) == [1, 2, 3, 4, 2003]
    with pytest.raises(ConfigError, match='unlabelled campaigns must be at least 1'):
        unlabelled_pools([1], 0, [2003], ['unlabelled'])
    with pytest.raises(ConfigError, match='calibration seed 2003 is one of the test seeds'):
        unlabelled_pools([2000], 4, [2003], ['unlabelled'])
    by_seed = {s: [f'event of {s}'] for s in (1, 2, 3, 4, 2003)}
    calibrations, unlabelled = split_calibrations(by_seed, [1, 2], pools)
    assert calibrations == {1: ['event of 1'], 2: ['event of 2']}
    assert unlabelled == {1: ['event of 1', 'event of 2', 'event of 3'],
                          2: ['event of 2', 'event of 3', 'event of 4']}
    assert by_seed == {2003: ['event of 2003']}


def test_the_calibration_seed_is_chosen_and_never_a_test_seed(
        tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    args = ['accuracy', '--seeds', '1', '--scenario', 'paper', '--vehicle', 'none', '--method',
            'paper', '--quiet', '--jobs', '1']
    assert main([*args, '--calibration-seed', '2003']) == 1
    assert 'calibration seed 2003 is one of the test seeds [2003]' in capsys.readouterr().err
    out = tmp_path / 'a.json'
    assert main([*args, '--calibration-seed', '7', '--json', str(out)]) == 0
    document = json.loads(out.read_text())
    assert document['calibration_seed'] == 7 and document['seeds'] == [2003]


def test_every_braked_wheel_is_scored(document: dict) -> None:
    # 4 brakings: one wheel in the paper's protocol, four with every wheel braking
    paper = document['scenarios']['paper']['results']['paper']['0.4']
    all_wheel = document['scenarios']['all_wheel_reference']['results']['paper']['0.4']
    assert paper['events'] == 4
    assert all_wheel['events'] == 16
    assert document['scenarios']['all_wheel_reference']['reference'] == '20 Hz, 0.03 m/s'


def test_the_papers_rule_never_abstains_once_the_demand_is_reached(document: dict) -> None:
    r = document['scenarios']['paper']['results']['paper']['0.4']
    # every braking locks the wheel, so every one reaches 0.4 and is decided
    assert r['undecided'] == 0.0
    # a hard rule: its Brier score is its error rate
    assert math.isclose(r['brier'], r['error'])


def test_held_out_every_wheel_braking_with_a_reference_beats_the_adapted_papers_14_percent(
) -> None:
    """The issue's held-out check, on fixed seeds: calibrated on seed 1, scored on 2006.

    Every wheel brakes with the brake distribution and a 20 Hz reference speed (0.03 m/s
    noise) comes in; the single-braked-wheel case is the paper's protocol on the same
    vehicle and seeds. Per test seed the all-wheel likelihood error at mu_cut 0.4 spreads
    from 5.7% to 22.2% (seeds 2003-2007, measured with the refinements off, when every
    figure below held on seeds 2003 and 2006). Over the five together, with the shipped
    defaults, it is 9.2% against 6.1% (the default shape: 3.9% against 2.2%, README).
    """
    from tirefriction_ros.core.paramfile import load_config
    from tirefriction_ros.sim.scenario import load_campaign
    from tirefriction_ros.tools.accuracy import accuracy

    document = accuracy(
        load_campaign(PAPER), load_config(None), seeds=[2006],
        scenarios=('paper', 'all_wheel_reference', 'observer_only'),
        methods=('paper', 'likelihood'), jobs=2, quiet=True,
    )
    error = {(name, method): r['0.4']['error']
             for name, s in document['scenarios'].items() for method, r in s['results'].items()}
    # measured: paper rule 3.6% with the front-left wheel alone, 1.8% with every wheel;
    # likelihood none wrong in either (14.3%, 4.5%, 7.7% and 7.3% with the refinements off)
    for method in ('paper', 'likelihood'):
        assert error['all_wheel_reference', method] <= 1.5 * error['paper', method], error
    # below the 14% of the paper's method adapted to every wheel braking
    assert error['all_wheel_reference', 'likelihood'] < 0.14, error
    # the observer alone is reported, and decides (its IMU keeps the speed known): 2.7%
    observer = document['scenarios']['observer_only']['results']['paper']['0.4']
    assert observer['undecided'] == 0.0 and observer['error'] < 0.3, observer


@pytest.mark.parametrize('params', ['uncorrected_params.yaml', None])
def test_the_wheels_of_a_track_decided_together_abstain_less_and_score_better(
        params: str | None) -> None:
    """Every wheel braking with a reference, seeds 2003 and 2006 (224 wheel events), shape.

    Measured, each wheel alone -> with its track partner: with the refinements off
    (config/uncorrected_params.yaml) 14 of 207 decided wrong, 7.6% undecided, Brier 0.071
    -> 16 of 222, 0.9%, 0.054; shipped 10 of 222, 0.9%, 0.045 -> 8 of 224, none
    undecided, 0.034.
    """
    from tirefriction_ros.core.classifier import make_classifier
    from tirefriction_ros.core.paramfile import load_config
    from tirefriction_ros.tools.accuracy import (
        REFERENCE_RATE_HZ,
        calibrated,
        scenario_setup,
        score,
    )

    config = load_config(None if params is None else ROOT / 'config' / params)
    campaign, config = scenario_setup('all_wheel_reference', load_campaign(PAPER), config)
    campaign = dataclasses.replace(campaign, sensors=dataclasses.replace(
        campaign.sensors, reference_rate_hz=REFERENCE_RATE_HZ))
    events = run_events(campaign, {'a': config}, [1, 2003, 2006], jobs=2, quiet=True)['a']
    classifier = calibrated('shape', events.pop(1), config, 0.4)
    assert classifier.params.pool_track
    tests = [e for seed in events.values() for e in seed]
    pooled = score(classifier, tests, config)
    alone = score(make_classifier(dataclasses.replace(classifier.params, pool_track=False)),
                  tests, config)
    assert pooled['events'] == alone['events'] == 224
    assert pooled['undecided'] < 0.5 * alone['undecided'], (alone, pooled)
    assert pooled['brier'] < alone['brier'] - 0.01, (alone, pooled)
    if params is None:
        assert pooled['wrong'] < alone['wrong'], (alone, pooled)


def test_traction_is_scored_at_its_own_demand_beside_braking(document: dict) -> None:
    traction = document['scenarios']['traction_fwd']
    assert traction['kind'] == 'traction' and traction['driven'] == ['wheel_fl', 'wheel_fr']
    assert traction['mu_cuts'] == [0.1, 0.15, 0.2]
    r = traction['results']['paper']['0.15']
    # 4 accelerations: each driven wheel's traction event
    # an acceleration whose demand stays below events.min_demand (0.15) gives no event
    assert 4 <= r['events'] <= 8 and r['decided'] >= 4, r
    assert '0.4' not in traction['results']['paper'], 'not at the brakings\' demand'
    rows = {r['method']: r for r in document['traction_table']}
    assert set(rows) == {'paper', 'likelihood', 'shape', 'unlabelled'}
    assert rows['paper']['braking (paper) at 0.4'].endswith('undecided')
    assert all(r['scenario'] != 'traction_fwd' for r in document['table'])


def test_a_calibration_out_of_the_schema_range_is_reported_not_raised(monkeypatch) -> None:
    from tirefriction_ros.core.errors import ConfigError
    from tirefriction_ros.core.params import EstimatorConfig
    from tirefriction_ros.tools import accuracy

    def refuse(*_args: object) -> None:
        msg = 'classifier.k_std must lie in [1e-06, 10000.0], got (18.2, 17199.1)'
        raise ConfigError(msg)

    monkeypatch.setattr(accuracy, 'calibrated', refuse)
    result = accuracy.evaluate_scenario([], {2003: []}, EstimatorConfig(), ['paper'], (0.4,))
    assert result == {'paper': {'0.4': {'calibration': 'classifier.k_std must lie in '
                                                     '[1e-06, 10000.0], got (18.2, 17199.1)'}}}


def test_with_the_tone_ring_correction_each_seed_carries_its_ring_memory() -> None:
    campaign = load_campaign(ROOT / 'config' / 'campaign_tone_ring.yaml')
    base = EstimatorConfig()
    config = base.replace(observer=dataclasses.replace(base.observer,
                                                       tone_ring_correction=True))
    # three dry brakings, in order
    campaign = dataclasses.replace(
        campaign, surfaces=(dataclasses.replace(campaign.surfaces[0], count=3),))
    specs = campaign.events()
    chained = run_events(campaign, {'paper': config}, [campaign.seed], jobs=1, quiet=True)
    by_bag = {e.bag: e.estimate.k for e in chained['paper'][campaign.seed]}
    memory = RingMemory(50, 4)
    for i, spec in enumerate(specs):
        recording = simulate_event(campaign, spec).recording
        alone = max(estimate_recording(recording, config)[0], key=lambda e: e.demand)
        carried = max(estimate_recording(recording, config, ring_memory=memory)[0],
                      key=lambda e: e.demand)
        assert by_bag[spec.name] == carried.k
        if i:
            assert alone.k != carried.k, 'the memory changed nothing'


def test_calibration_draws_average_every_method_over_labelled_calibrations(
        tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    args = ['accuracy', '--seeds', '1', '--scenario', 'paper', '--vehicle', 'none', '--method',
            'paper', '--method', 'shape', '--quiet', '--jobs', '1']
    assert main([*args, '--calibration-draws', '0']) == 1
    assert 'calibration draws must be at least 1' in capsys.readouterr().err
    # a draw's seed may not be a test seed either
    assert main([*args, '--calibration-seed', '2002', '--calibration-draws', '2']) == 1
    assert 'calibration seed 2003 is one of the test seeds' in capsys.readouterr().err
    out = tmp_path / 'a.json'
    assert main([*args, '--calibration-draws', '3', '--json', str(out),
                 '--report', str(tmp_path / 'r')]) == 0
    printed = capsys.readouterr().out
    assert 'mean over 3 labelled calibration draws (seeds 1 to 3)' in printed
    document = json.loads(out.read_text())
    paper = document['scenarios']['paper']
    draws = paper['calibration_draws']
    assert draws['seeds'] == [1, 2, 3]
    for method in ('paper', 'shape'):
        cell = draws[method]['0.4']
        by_draw = cell['error_by_draw']
        assert len(by_draw) == 3 and cell['draws'] == 3
        # the first draw is the run of record's own calibration
        own = paper['results'][method]['0.4']['error_mean_over_seeds']
        assert by_draw[0] == pytest.approx(own)
        assert cell['error_mean'] == pytest.approx(sum(by_draw) / 3)
        assert 0.0 <= cell['undecided_mean'] <= 1.0
    # the draws are different calibrations: the paper rule's threshold moves with them
    assert len(set(draws['paper']['0.4']['error_by_draw'])) > 1
    assert 'labelled calibration draws' in (tmp_path / 'r' / 'accuracy.txt').read_text()


def test_the_help_gives_the_default_of_the_unlabelled_campaigns(
        capsys: pytest.CaptureFixture) -> None:
    from tirefriction_ros.tools.accuracy import UNLABELLED_CAMPAIGNS

    with pytest.raises(SystemExit):
        main(['accuracy', '--help'])
    assert f'(default {UNLABELLED_CAMPAIGNS})' in ' '.join(capsys.readouterr().out.split())
