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
    config = config.replace(observer=dataclasses.replace(config.observer,
                                                         tone_ring_correction=False))
    carried = evaluate_fleet(bags, config, quiet=True, carry_rings=True)
    fresh = evaluate_fleet(bags, config, quiet=True)
    assert [[e.k for e in r.estimates] for r in carried.results] == [
        [e.k for e in r.estimates] for r in fresh.results]


def with_state_file(config: EstimatorConfig, path: Path) -> EstimatorConfig:
    return config.replace(observer=dataclasses.replace(config.observer,
                                                       tone_ring_state_file=str(path)))


def test_each_bag_starts_from_the_rings_of_the_nodes_state_file(
        bags: list[Path], tmp_path: Path) -> None:
    from tirefriction_ros.core.baseline import save_state

    campaign = load_campaign(TONE_RING)
    # the rings a node learnt on this vehicle, from a braking none of the bags holds
    learnt = RingMemory(50, 4)
    estimate_recording(simulate_event(campaign, campaign.events()[5]).recording, corrected(),
                       ring_memory=learnt)
    assert learnt.known.all()
    state = tmp_path / 'rings.json'
    save_state(state, learnt.to_state())
    before = state.read_bytes()
    config = with_state_file(corrected(), state)
    known = evaluate_fleet(bags, config, quiet=True, workers=2)
    for i, spec in enumerate(campaign.events()[:3]):
        recording = simulate_event(campaign, spec).recording
        # every bag from the file's rings, whatever the order or the workers
        expected, _ = estimate_recording(recording, corrected(), ring_memory=learnt.copy())
        assert [e.k for e in known.results[i].estimates] == [e.k for e in expected]
    fresh = evaluate_fleet(bags[:1], corrected(), quiet=True)
    assert [e.k for e in fresh.results[0].estimates] != [
        e.k for e in known.results[0].estimates]
    assert state.read_bytes() == before, 'the state file is only read'
    # carried, the rings start from the file's too
    carried = evaluate_fleet(bags[:1], config, quiet=True, carry_rings=True)
    assert [e.k for e in carried.results[0].estimates] == [
        e.k for e in known.results[0].estimates]


def test_a_state_file_not_written_yet_starts_afresh_and_a_damaged_one_is_refused(
        bags: list[Path], tmp_path: Path) -> None:
    from tirefriction_ros.core.errors import ConfigError

    missing = evaluate_fleet(bags[:1], with_state_file(corrected(), tmp_path / 'none.json'),
                             quiet=True)
    fresh = evaluate_fleet(bags[:1], corrected(), quiet=True)
    assert [e.k for e in missing.results[0].estimates] == [
        e.k for e in fresh.results[0].estimates]
    damaged = tmp_path / 'rings.json'
    damaged.write_text('{"teeth": 48, "wheels": 4}')
    with pytest.raises(ConfigError, match=r'tone_ring_state_file: ring state of 4 rings of 48'):
        evaluate_fleet(bags[:1], with_state_file(corrected(), damaged), quiet=True)
    damaged.write_text('not json')
    with pytest.raises(ConfigError, match='is not JSON'):
        evaluate_fleet(bags[:1], with_state_file(corrected(), damaged), quiet=True)
