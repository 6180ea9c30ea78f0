"""`tirefriction reproduce` against the paper's anchors (the Done-when of the offline issue)."""

from __future__ import annotations

import json

import pytest

from tirefriction_ros.cli import main
from tirefriction_ros.tools.reproduce import secant_effect


def overlaps(a: list[float], b: list[float]) -> bool:
    return a[0] <= b[1] and b[0] <= a[1]


@pytest.fixture(scope='module')
def document(tmp_path_factory: pytest.TempPathFactory) -> dict:
    out = tmp_path_factory.mktemp('reproduce')
    assert main(['reproduce', '--json', str(out / 'r.json'), '--report', str(out / 'plots'),
                 '--repeats', '1', '--quiet']) == 0
    assert len(list((out / 'plots').glob('*.png'))) == 4
    return json.loads((out / 'r.json').read_text())


def test_secant_effect_of_the_brush_model() -> None:
    sec = secant_effect()
    assert sec['k_mu_max_1.0'] == pytest.approx(24.3, rel=1e-6)  # the anchor
    assert sec['k_mu_max_0.6'] == pytest.approx(21.8, rel=0.05)  # the prediction
    assert sec['relative_difference'] > 0.10


def test_contract_keys(document: dict) -> None:
    assert {'k_mu_max_0.6', 'k_mu_max_1.0', 'relative_difference'} <= set(document['secant'])
    assert {'dry_k04', 'soapy_k04', 'error_mu_cut_0.2',
            'error_mu_cut_0.4'} <= set(document['campaign'])
    assert document['paper']['campaign']['dry_k04'] == [23.0, 40.0]


def test_k04_ranges_overlap_the_papers(document: dict) -> None:
    campaign, paper = document['campaign'], document['paper']['campaign']
    assert overlaps(campaign['dry_k04'], paper['dry_k04'])
    assert overlaps(campaign['soapy_k04'], paper['soapy_k04'])
    assert campaign['events_dry'] == 18 and campaign['events_soapy'] == 10


def test_misclassification_needs_demand(document: dict) -> None:
    campaign = document['campaign']
    assert 0.05 <= campaign['error_mu_cut_0.4'] <= 0.35
    assert campaign['error_mu_cut_0.2'] > campaign['error_mu_cut_0.4']


def test_monte_carlo_spread_is_reported(document: dict) -> None:
    mc = document['monte_carlo']
    assert len(mc['seeds']) == 1
    assert 0.0 <= mc['error_mu_cut_0.4']['min'] <= mc['error_mu_cut_0.4']['max'] <= 1.0


def test_nonlinear_fit_underestimates_at_low_demand(document: dict) -> None:
    ratios = document['nonlinear']['mu_max_ratio_by_demand']
    assert ratios['0.3'] < 0.8 < ratios['0.8'] + 0.25
    assert ratios['0.3'] < ratios['0.7']
