"""`tirefriction accuracy` on further vehicles: a reduced stiff-tyre SUV campaign."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import pytest

from tirefriction_ros.core.paramfile import load_config
from tirefriction_ros.sim.scenario import Campaign, SurfaceSpec, load_campaign
from tirefriction_ros.tools.accuracy import METHODS, table_rows, vehicle_accuracy

ROOT = Path(__file__).resolve().parents[2]


def _reduced(name: str, dry: int, soapy: int) -> Campaign:
    campaign = load_campaign(ROOT / 'config' / f'campaign_{name}.yaml')
    counts = {'dry': dry, 'soapy': soapy}
    surfaces = tuple(dataclasses.replace(s, count=counts[s.name]) for s in campaign.surfaces)
    return dataclasses.replace(campaign, surfaces=surfaces)


@pytest.fixture(scope='module')
def suv() -> dict[str, Any]:
    """The SUV's part of the document, simulated once for the module: 2 x 7 brakings.

    The label-free method learns from the calibration campaign alone here.
    """
    campaigns = {'suv': _reduced('suv', 4, 3)}
    return vehicle_accuracy(campaigns, load_config(None), seeds=1, jobs=2, quiet=True,
                            unlabelled_campaigns=1)['suv']


def test_further_vehicles_are_shipped_with_other_tyres_and_a_much_stiffer_one() -> None:
    paper = load_campaign(ROOT / 'config' / 'campaign_paper.yaml')
    suv = load_campaign(ROOT / 'config' / 'campaign_suv.yaml')
    compact = load_campaign(ROOT / 'config' / 'campaign_compact.yaml')
    assert {paper.tire_model, suv.tire_model, compact.tire_model} == {
        'brush', 'magic_formula', 'burckhardt'}

    def dry(c: Campaign) -> SurfaceSpec:
        return next(s for s in c.surfaces if s.name == 'dry')

    assert sum(dry(suv).stiffness) > 2 * sum(dry(paper).stiffness)  # much stiffer
    assert suv.vehicle != paper.vehicle != compact.vehicle


def test_every_method_is_scored_on_the_vehicle_with_its_own_parameters(
    suv: dict[str, Any],
) -> None:
    assert suv['tire_model'] == 'magic_formula' and suv['mass_kg'] == 2300.0
    assert set(suv['results']) == set(METHODS)
    for method in ('paper', 'likelihood', 'shape'):
        for cut in ('0.2', '0.3', '0.4'):
            r = suv['results'][method][cut]
            if cut != '0.4' and 'calibration' in r:
                # at low demand the stiff tyre's slopes of the two roads may not part at all
                assert 'do not rise' in r['calibration'] or 'at least' in r['calibration'], r
                continue
            assert {'error', 'undecided', 'brier', 'error_mean_over_seeds'} <= set(r), r
            assert r['events'] == 7
    rows = table_rows({'scenarios': {}, 'vehicles': {'suv': suv}})
    assert [r['method'] for r in rows] == list(METHODS)
    assert rows[0]['scenario'] == 'suv (magic_formula)'


def test_the_fixed_default_thresholds_fail_on_the_stiff_tyre_vehicle(
    suv: dict[str, Any],
) -> None:
    """Uncalibrated, the SUV's slopes lie above the paper car's: its soapy road looks dry.

    Calibrated on these 7 brakings the methods do little better (2 wrong of 5 or 6
    decided); on the benchmark's 140 (`tirefriction accuracy`, README) the fixed defaults
    make 35.2% wrong with every method, calibrated `shape` 6.0%.
    """
    for method in ('paper', 'likelihood', 'shape'):
        fixed = suv['fixed_defaults'][method]
        # at least 2 of the 3 soapy brakings called dry: a third of the decided or more
        assert fixed['wrong'] >= 2 and fixed['error'] >= 1 / 3, (method, fixed)
