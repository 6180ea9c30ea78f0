"""The `tirefriction` command end to end: simulate, evaluate, calibrate, and bad input."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from campaigns import campaign_file

from tirefriction_ros.cli import main
from tirefriction_ros.core.paramfile import load_config

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / 'config' / 'campaign_paper.yaml'
CONTRACT_KEYS = {'bag', 'wheel', 't_start', 't_end', 'mu_cut', 'k', 'delta', 'surface',
                 'mu_max', 'confidence'}


def small_campaign(tmp_path: Path, seed: int = 5) -> Path:
    return campaign_file(tmp_path, seed=seed, counts=(2, 2))


@pytest.fixture(scope='module')
def small_bags(tmp_path_factory: pytest.TempPathFactory) -> Path:
    tmp = tmp_path_factory.mktemp('small')
    out = tmp / 'bags'
    assert main(['simulate', str(small_campaign(tmp)), '--out', str(out), '--quiet']) == 0
    return out


def tirefriction(*args: str) -> subprocess.CompletedProcess[str]:
    exe = Path(sys.executable).with_name('tirefriction')
    return subprocess.run([str(exe), *args], capture_output=True, text=True, timeout=120,
                          check=False)


def test_simulate_writes_bags_and_labels(small_bags: Path) -> None:
    bags = sorted(p.name for p in small_bags.iterdir() if p.is_dir())
    assert bags == ['event_000_dry', 'event_001_dry', 'event_002_soapy', 'event_003_soapy']
    labels = json.loads((small_bags / 'labels.json').read_text())
    assert [e['bag'] for e in labels['events']] == bags
    assert all((small_bags / b / 'metadata.yaml').exists() for b in bags)


def test_evaluate_json_keeps_the_contract(small_bags: Path, tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / 'eval.json'
    report = tmp_path / 'report'
    assert main(['evaluate', str(small_bags), '--json', str(out), '--report', str(report),
                 '--quiet']) == 0
    document = json.loads(out.read_text())
    assert len(document['events']) == 4
    for event in document['events']:
        assert set(event) >= CONTRACT_KEYS
        assert event['t_start'] < event['t_end']
        assert (event['mu_max'] is None) == (event['surface'] is None)
        assert 'truth_mu_max' in event  # the bags carry /vehicle/truth/mu_max
    assert sorted(p.name for p in report.iterdir()) == ['estimates', 'k_cut_vs_mu_cut.png',
                                                        'mu_max_vs_k.png', 'slip_curves.png']
    assert all(p.stat().st_size > 10_000 for p in report.glob('*.png'))
    printed = capsys.readouterr().out
    assert 'event_003_soapy' in printed and '4 events in 4 bags' in printed
    assert printed.count('estimates: ') == 4


def results_of(bags: Path) -> list:
    from tirefriction_ros.tools.evaluate import evaluate_bags

    return evaluate_bags(sorted(p for p in bags.iterdir() if p.is_dir()), load_config(None),
                         quiet=True)


def test_evaluate_report_writes_each_bags_estimates_as_a_bag(
        small_bags: Path, tmp_path: Path) -> None:
    from tirefriction_ros.bagio import read_estimates

    out = tmp_path / 'eval.json'
    report = tmp_path / 'report'
    args = ['evaluate', str(small_bags), '--json', str(out), '--report', str(report), '--quiet']
    assert main(args) == 0
    # a second run replaces the first's bags
    assert main(args) == 0
    events = json.loads(out.read_text())['events']
    folder = report / 'estimates'
    assert sorted(p.name for p in folder.iterdir()) == sorted({e['bag'] for e in events})
    for event in events:
        (got,) = read_estimates(folder / event['bag'])
        assert (got.wheel, got.kind, got.k, got.k_std, got.t_end) == (
            event['wheel'], event['kind'], event['k'], event['k_std'], event['t_end'])
        assert got.surface == (event['surface'] or '')
        assert got.fused_surface == (event['fused_surface'] or '')
        assert got.fused_probability == event['fused_probability']
        assert got.truth_mu_max == event['truth_mu_max']
        assert got.stamp_ns == round(event['t_end'] * 1e9)
    # bags of one name, and one named as the second of them would be: none overwrites another
    from tirefriction_ros.bagio import BagFormatError
    from tirefriction_ros.tools.evaluate import BagResult, write_estimate_bags

    first = results_of(small_bags)[0]
    twins = [first, first, BagResult(f'{first.bag}_2', first.path, first.estimates[:0], [])]
    written = write_estimate_bags(twins, tmp_path / 'twins')
    assert [p.name for p in written] == [first.bag, f'{first.bag}_2', f'{first.bag}_2_2']
    assert [len(read_estimates(p)) for p in written] == [len(first.estimates)] * 2 + [0]
    (tmp_path / 'file' / 'estimates').mkdir(parents=True)
    (tmp_path / 'file' / 'estimates' / first.bag).write_text('mine')
    with pytest.raises(BagFormatError, match='is not an estimates bag'):
        write_estimate_bags([first], tmp_path / 'file')
    # a directory of that name that is not an estimates bag is not replaced
    stray = folder / events[0]['bag']
    shutil.rmtree(stray)
    stray.mkdir()
    (stray / 'notes.txt').write_text('mine')
    assert main(args) == 1
    assert (stray / 'notes.txt').read_text() == 'mine'


def test_evaluate_accepts_a_lone_mcap_file(small_bags: Path, tmp_path: Path) -> None:
    mcap = next((small_bags / 'event_000_dry').glob('*.mcap'))
    out_dir, out_file = tmp_path / 'a.json', tmp_path / 'b.json'
    assert main(['evaluate', str(small_bags / 'event_000_dry'), '--json', str(out_dir),
                 '--quiet']) == 0
    assert main(['evaluate', str(mcap), '--json', str(out_file), '--quiet']) == 0
    a, b = (json.loads(p.read_text())['events'] for p in (out_dir, out_file))
    for x, y in zip(a, b, strict=True):
        assert {k: v for k, v in x.items() if k != 'bag'} == {
            k: v for k, v in y.items() if k != 'bag'}


def test_missing_bag_is_one_line_and_exit_1(tmp_path: Path) -> None:
    result = tirefriction('evaluate', str(tmp_path / 'nope'))
    assert result.returncode == 1
    assert result.stderr.count('\n') == 1 and 'does not exist' in result.stderr
    assert 'Traceback' not in result.stderr


def test_bag_without_wheel_speeds_is_refused(small_bags: Path, tmp_path: Path) -> None:
    from rosbags.rosbag2 import StoragePlugin, Writer

    from tirefriction_ros.bagio import make_typestore

    store = make_typestore()
    path = tmp_path / 'imu_only'
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection('/vehicle/truth/mu_max', 'std_msgs/msg/Float64',
                                     typestore=store)
        msg = store.types['std_msgs/msg/Float64'](data=1.0)
        writer.write(conn, 1, store.serialize_cdr(msg, 'std_msgs/msg/Float64'))
    result = tirefriction('evaluate', str(path))
    assert result.returncode == 1 and result.stderr.count('\n') == 1
    assert '/vehicle/wheel_speeds' in result.stderr and 'Traceback' not in result.stderr


@pytest.mark.parametrize('damage', ['truncate', 'garble'])
def test_corrupt_bag_is_one_line_and_exit_1(small_bags: Path, tmp_path: Path,
                                            damage: str) -> None:
    bag = tmp_path / 'broken'
    shutil.copytree(small_bags / 'event_000_dry', bag)
    mcap = next(bag.glob('*.mcap'))
    data = bytearray(mcap.read_bytes())
    if damage == 'truncate':
        data = data[: len(data) // 2]
    else:
        data[len(data) // 3: len(data) // 3 + 64] = b"\xa5" * 64  # the bags hold many zeros
    mcap.write_bytes(bytes(data))
    result = tirefriction('evaluate', str(bag))
    assert result.returncode == 1, result.stderr
    assert result.stderr.count('\n') == 1 and 'corrupt' in result.stderr
    assert 'Traceback' not in result.stderr


def test_bad_parameter_file_and_campaign_are_one_line(tmp_path: Path, small_bags: Path) -> None:
    params = tmp_path / 'p.yaml'
    params.write_text('mu_max_classifier_node:\n  ros__parameters:\n    classifier.mu_cut: 9.0\n')
    result = tirefriction('evaluate', str(small_bags), '--params', str(params), '--quiet')
    assert result.returncode == 1 and 'classifier.mu_cut' in result.stderr
    campaign = tmp_path / 'c.yaml'
    campaign.write_text('seed: 1\nsurfaces: [{name: dry, count: 1, mu_max: [2, 1], '
                        'stiffness: 30}]\n')
    result = tirefriction('simulate', str(campaign), '--out', str(tmp_path / 'o'))
    assert result.returncode == 1 and 'mu_max' in result.stderr
    assert 'Traceback' not in result.stderr


def test_simulate_refuses_to_overwrite_a_campaign(small_bags: Path) -> None:
    result = tirefriction('simulate', str(PAPER), '--out', str(small_bags))
    assert result.returncode == 1 and 'already holds' in result.stderr


def test_calibrate_needs_truth(small_bags: Path, tmp_path: Path) -> None:
    bags = tmp_path / 'no_truth'
    assert main(['simulate', str(small_campaign(tmp_path, 9)), '--out', str(bags), '--no-truth',
                 '--quiet']) == 0
    result = tirefriction('calibrate', str(bags), '--out', str(tmp_path / 'p.yaml'), '--quiet')
    assert result.returncode == 1 and 'truth' in result.stderr


def test_calibrate_then_evaluate_on_another_seed_without_truth(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The Done-when of the offline issue: at least 75% right on an unseen campaign."""
    train, test = tmp_path / 'train', tmp_path / 'test'
    assert main(['simulate', str(PAPER), '--out', str(train), '--seed', '1', '--quiet']) == 0
    assert main(['simulate', str(PAPER), '--out', str(test), '--seed', '2', '--no-truth',
                 '--quiet']) == 0
    params = tmp_path / 'params.yaml'
    assert main(['calibrate', str(train), '--out', str(params), '--quiet']) == 0
    calibrated = load_config(params)
    assert calibrated.classifier.k_threshold != load_config(None).classifier.k_threshold
    tree = yaml.safe_load(params.read_text())
    assert 'classifier.k_threshold' in tree['mu_max_classifier_node']['ros__parameters']
    out = tmp_path / 'eval.json'
    assert main(['evaluate', str(test), '--params', str(params), '--labels',
                 str(test / 'labels.json'), '--json', str(out), '--quiet']) == 0
    summary = json.loads(out.read_text())['summary']
    print(f"held-out accuracy: {summary['correct']}/{summary['scored']}")
    assert summary['scored'] >= 26
    assert summary['accuracy'] >= 0.75
