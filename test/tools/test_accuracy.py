"""`tirefriction accuracy`: methods side by side, on a small seeded campaign."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
import yaml

from tirefriction_ros.cli import main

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
                 '--scenario', 'all_wheel_reference', '--json', str(out),
                 '--report', str(tmp / 'report'), '--quiet', '--jobs', '1',
                 '--vehicle', 'none']) == 0
    assert (tmp / 'report' / 'error_vs_demand.png').stat().st_size > 0
    assert 'all_wheel_reference' in (tmp / 'report' / 'accuracy.txt').read_text()
    return json.loads(out.read_text())


def test_every_method_at_every_table_demand(document: dict) -> None:
    assert document['seeds'] == [40]
    assert document['calibration_seed'] == 1
    for name in ('paper', 'all_wheel_reference'):
        results = document['scenarios'][name]['results']
        assert set(results) == {'paper', 'likelihood', 'shape', 'unlabelled'}
        for method, by_cut in results.items():
            for cut in ('0.2', '0.3', '0.4'):
                r = by_cut[cut]
                if name == 'paper' and method == 'unlabelled':
                    # 4 brakings are too few to learn two classes without labels
                    assert 'at least 8 slopes' in r['calibration']
                    continue
                assert {'error', 'undecided', 'brier', 'events', 'decided'} <= set(r), r
                assert 0.0 <= r['undecided'] <= 1.0
    rows = {(r['scenario'], r['method']): r for r in document['table']}
    assert ('all_wheel_reference', 'paper') in rows
    assert rows['paper', 'unlabelled']['0.4'] == 'not calibrated'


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


def test_every_wheel_braking_with_a_reference_is_within_1_5x_of_the_papers_protocol() -> None:
    """Issue claim on the paper campaign's own seed: calibrated on seed 1, scored on 2003."""
    from tirefriction_ros.core.paramfile import load_config
    from tirefriction_ros.sim.scenario import load_campaign
    from tirefriction_ros.tools.accuracy import accuracy

    document = accuracy(
        load_campaign(PAPER), load_config(None), seeds=[2003],
        scenarios=('paper', 'all_wheel_reference', 'observer_only'), methods=('paper',),
        jobs=2, quiet=True,
    )
    error = {name: s['results']['paper']['0.4']['error']
             for name, s in document['scenarios'].items()}
    # measured: 21.4% with the front-left wheel alone, 24.1% with every wheel and a reference
    assert error['all_wheel_reference'] <= 1.5 * error['paper'], error
    # the observer alone is reported, and decides (its IMU keeps the speed known): 18.8%
    observer = document['scenarios']['observer_only']['results']['paper']['0.4']
    assert observer['undecided'] == 0.0 and observer['error'] < 0.3, observer
