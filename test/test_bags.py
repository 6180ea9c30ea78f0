"""The sample bags of ``bags/``: small, decided by `tirefriction evaluate bags/`, regenerable."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tirefriction_ros.bagio import bag_topics, read_recording
from tirefriction_ros.cli import main

ROOT = Path(__file__).resolve().parents[1]
BAGS = ROOT / 'bags'
MAX_BYTES = 20 * 1024 * 1024
PAPER_BAGS = ['event_000_dry', 'event_001_dry', 'event_018_soapy', 'event_019_soapy']
FOREIGN = BAGS / 'dataspeed' / 'event_000_dry_dataspeed'


def make_bags_module() -> Any:
    spec = importlib.util.spec_from_file_location('make_bags', BAGS / 'make_bags.py')
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope='module')
def evaluated(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    out = tmp_path_factory.mktemp('bags') / 'eval.json'
    assert main(['evaluate', str(BAGS), '--json', str(out), '--quiet']) == 0
    return json.loads(out.read_text())


def test_bags_stay_at_most_20_mib() -> None:
    files = [p for p in BAGS.rglob('*') if p.is_file()]
    total = sum(p.stat().st_size for p in files)
    assert any(p.suffix == '.mcap' for p in files)
    assert total <= MAX_BYTES, f'bags/ holds {total / 2**20:.1f} MiB, more than 20 MiB'


def test_evaluate_bags_decides_every_event(evaluated: dict[str, Any]) -> None:
    summary, events = evaluated['summary'], evaluated['events']
    assert summary['bags'] == 6 and summary['bags_without_event'] == []
    assert summary['events'] == 11 and summary['decided'] == 11, summary
    assert all(e['surface'] is not None and e['mu_max'] is not None for e in events)
    by_bag: dict[str, list[dict[str, Any]]] = {}
    for e in events:
        by_bag.setdefault(e['bag'], []).append(e)
    assert sorted(by_bag) == sorted(['event_000_dry_dataspeed', *PAPER_BAGS, 'surface_change'])
    assert all(len(by_bag[b]) == 1 for b in PAPER_BAGS)
    # the drive: two brakings on each stretch of road, dry, soapy, dry
    drive = by_bag['surface_change']
    assert [e['truth_surface'] for e in drive] == ['dry'] * 2 + ['lubricated'] * 2 + ['dry'] * 2
    assert {e['surface'] for e in drive} == {'dry', 'lubricated'}
    assert [e['t_start'] for e in drive] == sorted(e['t_start'] for e in drive)


def test_committed_dataspeed_log_holds_and_decides_as_its_joint_state_twin(
    evaluated: dict[str, Any]
) -> None:
    twin = read_recording(BAGS / 'paper' / 'event_000_dry')
    foreign = read_recording(FOREIGN)
    assert bag_topics(FOREIGN)['/vehicle/wheel_speed_report'] == \
        'dbw_ford_msgs/msg/WheelSpeedReport'
    assert '/vehicle/wheel_speeds' not in bag_topics(FOREIGN)
    # the same data, the speeds as the float32 of the Dataspeed message
    np.testing.assert_array_equal(foreign.wheel_stamps_ns, twin.wheel_stamps_ns)
    np.testing.assert_array_equal(foreign.omega_radps, twin.omega_radps.astype(np.float32))
    np.testing.assert_array_equal(foreign.imu_accel_mps2, twin.imu_accel_mps2)
    events = {e['bag']: e for e in evaluated['events']}
    a, b = events['event_000_dry'], events['event_000_dry_dataspeed']
    for key in ('wheel', 't_start', 't_end', 'surface', 'mu_max', 'n_samples'):
        assert a[key] == b[key], key
    # float32 rounding of the speeds moves k by about 2e-6 of itself
    np.testing.assert_allclose(b['k'], a['k'], rtol=1e-5, err_msg='k of the Dataspeed twin')


def test_bags_regenerate_from_the_committed_script(tmp_path: Path) -> None:
    """make_bags.py's steps, run again, give the committed data (one braking and the log)."""
    campaign = ROOT / 'config' / 'campaign_paper.yaml'
    assert main(['simulate', str(campaign), '--out', str(tmp_path / 'paper'), '--events', '0',
                 '--quiet', '--jobs', '1']) == 0
    again = read_recording(tmp_path / 'paper' / 'event_000_dry')
    committed = read_recording(BAGS / 'paper' / 'event_000_dry')
    np.testing.assert_array_equal(again.wheel_stamps_ns, committed.wheel_stamps_ns)
    np.testing.assert_allclose(again.omega_radps, committed.omega_radps, rtol=1e-12, atol=0)
    make_bags_module().write_dataspeed(BAGS / 'paper', tmp_path / 'dataspeed')
    assert (tmp_path / 'dataspeed' / FOREIGN.name / f'{FOREIGN.name}.mcap').read_bytes() == \
        (FOREIGN / f'{FOREIGN.name}.mcap').read_bytes()
