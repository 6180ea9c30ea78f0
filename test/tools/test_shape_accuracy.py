"""The default method against the paper's rule, on small seeded campaigns of two vehicles."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from tirefriction_ros.core.paramfile import load_config
from tirefriction_ros.sim.scenario import load_campaign
from tirefriction_ros.tools.accuracy import calibrated, run_events, score

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize('name', ['paper', 'compact'])
def test_shape_makes_no_more_errors_than_the_papers_rule_and_rarely_abstains(name: str) -> None:
    campaign = load_campaign(ROOT / 'config' / f'campaign_{name}.yaml')
    config = load_config(None)
    if name != 'paper':
        config = dataclasses.replace(config, vehicle=campaign.vehicle, wheels=campaign.wheels)
    # the labelled calibration campaign (seed 1, 28 brakings) and two others, not among the
    # seeds of `tirefriction accuracy`
    events = run_events(campaign, {'paper': config}, [1, 3003, 3004], jobs=1,
                        quiet=True)['paper']
    calibration = events.pop(1)
    tests = [e for seed in events.values() for e in seed]
    result = {method: score(calibrated(method, calibration, config, 0.4), tests, config)
              for method in ('paper', 'shape')}
    paper, shape = result['paper'], result['shape']
    assert shape['wrong'] <= paper['wrong'], result
    assert shape['undecided'] <= 0.1, result
    # its probabilities are sharper and truer than the paper rule's 0 or 1
    assert shape['brier'] < paper['brier'], result
