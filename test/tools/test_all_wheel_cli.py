"""Every wheel braking through bags: simulate, then evaluate with the all-wheel parameters."""

from __future__ import annotations

import json
from pathlib import Path

import yaml

from tirefriction_ros.bagio import read_recording
from tirefriction_ros.cli import main

ROOT = Path(__file__).resolve().parents[2]


def test_all_wheel_bags_carry_brake_torque_and_every_wheel_is_decided(tmp_path: Path) -> None:
    tree = yaml.safe_load((ROOT / 'config' / 'campaign_all_wheel.yaml').read_text())
    tree['surfaces'][0]['count'] = 1
    tree['surfaces'][1]['count'] = 0
    campaign = tmp_path / 'one.yaml'
    campaign.write_text(yaml.safe_dump(tree))
    bags = tmp_path / 'bags'
    assert main(['simulate', str(campaign), '--out', str(bags), '--quiet', '--jobs', '1']) == 0
    (bag,) = sorted(p for p in bags.iterdir() if p.is_dir())
    rec = read_recording(bag)
    assert rec.brake_nm.shape == (rec.brake_stamps_ns.size, 4) and rec.brake_nm.max() > 100.0
    assert rec.ref_stamps_ns.size > 0
    out = tmp_path / 'e.json'
    assert main(['evaluate', str(bags), '--params', str(ROOT / 'config' / 'all_wheel_params.yaml'),
                 '--json', str(out), '--quiet']) == 0
    events = json.loads(out.read_text())['events']
    assert sorted(e['wheel'] for e in events) == ['wheel_fl', 'wheel_fr', 'wheel_rl', 'wheel_rr']
    for e in events:
        assert e['surface'] == 'dry' and e['correct'] is True, e
        assert e['k_std'] > 0 and e['fused_surface'] == 'dry' and e['speed_std_mps'] > 0
