"""`evaluate --carry-rings`: one vehicle's bags in order, its tone rings carried along."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from tirefriction_ros.cli import expand_bags, main
from tirefriction_ros.core.params import EstimatorConfig
from tirefriction_ros.core.pipeline import estimate_recording
from tirefriction_ros.core.tonering import RingMemory
from tirefriction_ros.sim.scenario import load_campaign, simulate_event
from tirefriction_ros.tools.evaluate import evaluate_fleet

ROOT = Path(__file__).resolve().parents[2]
TONE_RING = ROOT / 'config' / 'campaign_tone_ring.yaml'


def corrected() -> EstimatorConfig:
    config = EstimatorConfig()
    return config.replace(observer=dataclasses.replace(config.observer,
                                                       tone_ring_correction=True))


@pytest.fixture(scope='module')
def bags(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    out = tmp_path_factory.mktemp('rings') / 'bags'
    assert main(['simulate', str(TONE_RING), '--out', str(out), '--events', '0,1,2',
                 '--quiet']) == 0
    return expand_bags([out])


def test_carried_rings_are_the_memory_of_the_bags_before(bags: list[Path]) -> None:
    config = corrected()
    carried = evaluate_fleet(bags, config, quiet=True, carry_rings=True, workers=2)
    fresh = evaluate_fleet(bags, config, quiet=True)
    campaign = load_campaign(TONE_RING)
    memory = RingMemory(50, 4)
    for i, spec in enumerate(campaign.events()[:3]):
        recording = simulate_event(campaign, spec).recording
        expected, _ = estimate_recording(recording, config, ring_memory=memory)
        assert [e.k for e in carried.results[i].estimates] == [e.k for e in expected]
        same = [e.k for e in fresh.results[i].estimates] == [e.k for e in expected]
        assert same == (i == 0), 'only the first bag has nothing to remember'


def test_without_the_correction_carrying_changes_nothing(bags: list[Path]) -> None:
    config = EstimatorConfig()
    carried = evaluate_fleet(bags, config, quiet=True, carry_rings=True)
    fresh = evaluate_fleet(bags, config, quiet=True)
    assert [[e.k for e in r.estimates] for r in carried.results] == [
        [e.k for e in r.estimates] for r in fresh.results]
