"""The fused road belief on simulated surface-change drives, as `tirefriction accuracy` scores it.

One seeded drive (dry -> soapy -> dry, five brakings per stretch) with the
default classes; its hazard was tuned on other seeds (100 to 111). Seed 2011
is one of `accuracy`'s test drives.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from tirefriction_ros.core.params import EstimatorConfig
from tirefriction_ros.interfaces import NS_PER_S
from tirefriction_ros.sim.scenario import SimulatedEvent, load_campaign
from tirefriction_ros.tools.accuracy import (
    DRIVES,
    drive_summary,
    score_drives,
    simulate_drives,
)

ROOT = Path(__file__).resolve().parents[2]
SURFACE_CHANGE = ROOT / 'config' / 'campaign_surface_change.yaml'
SEED = 2011
CONFIG = EstimatorConfig()


@pytest.fixture(scope='module')
def drive() -> list[SimulatedEvent]:
    return simulate_drives(load_campaign(SURFACE_CHANGE), [SEED], jobs=1, quiet=True)[0]


def brakings_only(event: SimulatedEvent, cut_s: float) -> SimulatedEvent:
    """The event without its first ``cut_s`` of coasting: a bag that kept only the braking."""
    rec = event.recording
    start = rec.wheel_stamps_ns[0] + round(cut_s * NS_PER_S)
    wheel = rec.wheel_stamps_ns >= start
    imu = rec.imu_stamps_ns >= start
    return dataclasses.replace(event, recording=dataclasses.replace(
        rec, wheel_stamps_ns=rec.wheel_stamps_ns[wheel], omega_radps=rec.omega_radps[wheel],
        imu_stamps_ns=rec.imu_stamps_ns[imu], imu_accel_mps2=rec.imu_accel_mps2[imu]))


def test_fused_belief_beats_each_braking_and_follows_each_change_within_two(
    drive: list[SimulatedEvent],
) -> None:
    result = score_drives([drive], [SEED], CONFIG)
    assert [e.label['surface'] for e in drive] == ['dry'] * 5 + ['soapy'] * 5 + ['dry'] * 5
    assert result['settled'] == 9
    # right on at least 8 of the 9 brakings that are not among the first two of a stretch ...
    assert result['fused_accuracy'] >= 8 / 9, result['by_seed']
    # ... where the brakings alone are right on 6
    assert result['fused_accuracy'] > result['single_accuracy'] + 0.2
    assert result['delays'] == [1, 2], 'each change is followed within two brakings'
    summary = drive_summary({DRIVES: {**result, 'stretch_brakings': 5}})
    assert 'of the 9 brakings not among the first 2 after a change' in summary
    assert 'at most 2' in summary


def test_a_bag_that_kept_only_the_brakings_seconds_apart_works(
    drive: list[SimulatedEvent],
) -> None:
    whole = score_drives([drive], [SEED], CONFIG, gap_s=1.0)
    # each braking keeps 0.5 s of rolling before the brake; 8 s without samples between them
    cut = score_drives([[brakings_only(e, 0.5) for e in drive]], [SEED], CONFIG, gap_s=8.0)
    fused = cut['by_seed'][str(SEED)]['fused']
    assert None not in fused, 'every braking was found and fused'
    assert cut['settled'] == whole['settled'] == 9
    assert cut['delays'] == [1, 2], 'each change is followed within two brakings'
    # the belief does at least as well as each braking alone (6 of 9 with the default classes)
    assert cut['fused_accuracy'] >= cut['single_accuracy']
    assert fused[-3:] == ['dry'] * 3, 'the belief settles on the last stretch'
