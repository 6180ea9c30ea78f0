"""The fused road belief on simulated surface-change drives, as `tirefriction accuracy` scores it.

One seeded drive (dry -> soapy -> dry, five brakings per stretch) with the
default classes; its hazard was tuned on other seeds (100 to 111). Seed 2011
is one of `accuracy`'s test drives.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from tirefriction_ros.core.paramfile import load_config
from tirefriction_ros.core.params import EstimatorConfig
from tirefriction_ros.interfaces import NS_PER_S
from tirefriction_ros.sim.scenario import SimulatedEvent, load_campaign
from tirefriction_ros.tools.accuracy import (
    DRIVES,
    drive_brakings,
    drive_summary,
    score_drives,
    simulate_drives,
)

ROOT = Path(__file__).resolve().parents[2]
SURFACE_CHANGE = ROOT / 'config' / 'campaign_surface_change.yaml'
SEED = 2011
CONFIG = EstimatorConfig()
#: The measurement refinements off: the paper's measurement, whose belief misses one braking.
UNCORRECTED = load_config(ROOT / 'config' / 'uncorrected_params.yaml')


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


def test_the_fused_belief_is_right_on_every_settled_braking(
    drive: list[SimulatedEvent],
) -> None:
    """The benchmark's target of 95%, on this drive: the tone rings, learnt within the drive,
    corrected.

    With the shipped defaults the brakings alone are right on 7 of the 9, the fused belief
    on all 9 (with the refinements off, config/uncorrected_params.yaml: 5 and 8).
    """
    assert CONFIG.observer.tone_ring_correction
    result = score_drives([drive], [SEED], CONFIG)
    uncorrected = score_drives([drive], [SEED], UNCORRECTED)
    assert result['settled'] == 9
    assert result['fused_accuracy'] >= 0.95, result['by_seed']
    assert result['fused_accuracy'] > uncorrected['fused_accuracy'], (result, uncorrected)
    assert all(d is not None and d <= 2 for d in result['delays']), result['delays']


def test_each_braking_is_reported_beside_a_belief_told_where_the_road_changes(
    drive: list[SimulatedEvent],
) -> None:
    result = score_drives([drive], [SEED], UNCORRECTED)
    rows = result['by_seed'][str(SEED)]['brakings']
    assert [r['since_change'] for r in rows] == [0, 1, 2, 3, 4] * 3
    assert [r['settled'] for r in rows] == [False, False, True, True, True] * 3
    assert all(0.0 < r['evidence'] < 1.0 for r in rows), 'every braking told the belief'
    assert [r['truth'] for r in rows] == ['dry'] * 5 + ['lubricated'] * 5 + ['dry'] * 5
    # told where the road changes, the same evidence is right on all 9 settled brakings,
    # where the belief that must find the changes misses one
    assert result['known_change_accuracy'] == 1.0
    assert result['fused_accuracy'] == pytest.approx(8 / 9)
    # on the first braking back on dry road, the fused belief still weighs the soapy stretch
    assert rows[10]['evidence'] > 0.5
    assert rows[10]['fused_surface'] == 'lubricated' != rows[10]['known_change_surface']
    summary = drive_summary({DRIVES: {**result, 'stretch_brakings': 5}})
    assert 'told where the road changes: 100.0%' in summary


def test_the_summary_keeps_the_accuracy_when_no_change_was_detected() -> None:
    document = {DRIVES: {
        'seeds': [1], 'stretch_brakings': 5, 'change_hazard': 0.05, 'settled': 9,
        'settle_brakings': 2, 'fused_accuracy': 6 / 9, 'single_accuracy': 5 / 9,
        'mean_delay': float('nan'), 'max_delay': None, 'missed': 2,
    }}
    summary = drive_summary(document)
    assert 'fused_surface right on 66.7% of the 9 brakings' in summary
    assert summary.endswith('no change detected.')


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


def test_the_report_shows_each_drive_braking_by_braking(drive: list[SimulatedEvent]) -> None:
    result = score_drives([drive], [SEED], UNCORRECTED)
    lines = drive_brakings({DRIVES: result})
    assert lines[0] == f'{SEED} truth DDDDD LLLLL DDDDD'
    assert [line.split()[0] for line in lines[1:]] == ['alone', 'fused', 'told']
    fused = lines[2].split()[1:]
    # wrong (lower case) where the belief had not yet followed a change, and on the soapy
    # stretch once, after two brakings that alone look dry
    assert fused == ['lDDDD', 'LLLdL', 'lDDDD'], lines
