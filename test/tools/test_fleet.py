"""A fleet survives its bad bags: each is named on one line, skipped, and the exit status is 1."""

from __future__ import annotations

import json
import pickle
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from tirefriction_ros.cli import expand_bags, main
from tirefriction_ros.core.params import EstimatorConfig
from tirefriction_ros.tools.evaluate import BagFailure, BagResult, evaluate_bag, evaluate_fleet

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / 'config' / 'campaign_paper.yaml'
BAD = 'event_004_dry'


def short_campaign(tmp_path: Path) -> Path:
    """Ten short brakings (5 dry, 5 soapy): a small fleet that simulates in seconds."""
    tree = yaml.safe_load(PAPER.read_text())
    tree.update(seed=3, coast_s=0.2, ramp_s=[1.0, 1.2], speed_mps=[12.0, 14.0])
    for surface in tree['surfaces']:
        surface['count'] = 5
    path = tmp_path / 'short.yaml'
    path.write_text(yaml.safe_dump(tree))
    return path


@pytest.fixture(scope='module')
def fleet(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Ten simulated bags, one of them truncated: its .mcap cut in half."""
    tmp = tmp_path_factory.mktemp('fleet')
    out = tmp / 'bags'
    assert main(['simulate', str(short_campaign(tmp)), '--out', str(out), '--quiet']) == 0
    mcap = out / BAD / f'{BAD}.mcap'
    data = mcap.read_bytes()
    mcap.write_bytes(data[: len(data) // 2])
    return out


def tirefriction(*args: str) -> subprocess.CompletedProcess[str]:
    exe = Path(sys.executable).with_name('tirefriction')
    return subprocess.run([str(exe), *args], capture_output=True, text=True, timeout=300,
                          check=False)


def good_bags(fleet: Path) -> list[str]:
    return sorted(p.name for p in fleet.iterdir() if p.is_dir() and p.name != BAD)


def test_evaluate_skips_the_bad_bag_and_writes_the_rest(fleet: Path, tmp_path: Path) -> None:
    out, report = tmp_path / 'eval.json', tmp_path / 'report'
    result = tirefriction('evaluate', str(fleet), '--json', str(out), '--report', str(report),
                          '--quiet')
    assert result.returncode == 1, result.stderr
    lines = result.stderr.splitlines()
    assert len(lines) == 1, lines
    assert lines[0].startswith(f'tirefriction: bad bag {fleet / BAD}: corrupt or truncated')
    document = json.loads(out.read_text())
    assert len(good_bags(fleet)) == 9
    assert sorted({e['bag'] for e in document['events']}) == good_bags(fleet)
    summary = document['summary']
    assert summary['bags'] == 9
    assert [b['bag'] for b in summary['bad_bags']] == [BAD]
    assert summary['bad_bags'][0]['path'] == str(fleet / BAD)
    assert '1 bad bag skipped' in result.stdout
    assert sorted(p.name for p in report.iterdir()) == ['estimates', 'k_cut_vs_mu_cut.png',
                                                        'mu_max_vs_k.png', 'slip_curves.png']
    # the good bags' estimates, and none of the bad one's
    assert sorted(p.name for p in (report / 'estimates').iterdir()) == good_bags(fleet)


def test_strict_stops_at_the_first_bad_bag(fleet: Path, tmp_path: Path) -> None:
    out = tmp_path / 'eval.json'
    result = tirefriction('evaluate', str(fleet), '--strict', '--json', str(out), '--quiet')
    assert result.returncode == 1
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f'tirefriction: bad bag {fleet / BAD}: ')
    assert not out.exists(), 'strict writes no results'
    assert 'Traceback' not in result.stderr


def test_calibrate_skips_the_bad_bag(fleet: Path, tmp_path: Path) -> None:
    params = tmp_path / 'p.yaml'
    result = tirefriction('calibrate', str(fleet), '--out', str(params), '--quiet')
    assert result.returncode == 1, result.stderr
    assert len(result.stderr.splitlines()) == 1
    assert result.stderr.startswith(f'tirefriction: bad bag {fleet / BAD}: ')
    text = params.read_text()
    assert f'skipped, as bad: {BAD}' in text
    tree = yaml.safe_load(text)
    assert 'classifier.k_threshold' in tree['mu_max_classifier_node']['ros__parameters']
    strict = tirefriction('calibrate', str(fleet), '--out', str(tmp_path / 'q.yaml'),
                          '--strict', '--quiet')
    assert strict.returncode == 1 and not (tmp_path / 'q.yaml').exists()


def test_a_good_fleet_still_exits_0(fleet: Path, tmp_path: Path) -> None:
    bags = [str(fleet / name) for name in good_bags(fleet)[:2]]
    out = tmp_path / 'eval.json'
    assert main(['evaluate', *bags, '--json', str(out), '--quiet']) == 0
    assert json.loads(out.read_text())['summary']['bad_bags'] == []


def test_a_bad_bag_is_a_value_that_pickles(fleet: Path, tmp_path: Path) -> None:
    """evaluate_bag returns its failure, so a worker pool can send it back."""
    config = EstimatorConfig()
    outcome = evaluate_bag(fleet / BAD, config)
    assert isinstance(outcome, BagFailure)
    assert outcome.bag == BAD and 'corrupt or truncated' in outcome.reason
    assert pickle.loads(pickle.dumps(outcome)) == outcome
    missing = evaluate_bag(tmp_path / 'nope', config)
    assert isinstance(missing, BagFailure) and missing.reason == 'does not exist'
    good = evaluate_bag(fleet / good_bags(fleet)[0], config)
    assert isinstance(good, BagResult) and good.estimates
    fleet_run = evaluate_fleet([tmp_path / 'nope', fleet / BAD, good.path], config, quiet=True)
    assert [f.bag for f in fleet_run.failures] == ['nope', BAD]
    assert [r.bag for r in fleet_run.results] == [good.bag]
    strict = evaluate_fleet([tmp_path / 'nope', good.path], config, quiet=True, strict=True)
    assert len(strict.failures) == 1 and strict.results == []


def test_a_recording_without_metadata_is_reported_not_passed_over(
        fleet: Path, tmp_path: Path) -> None:
    folder = tmp_path / 'folder'
    folder.mkdir()
    shutil.copytree(fleet / good_bags(fleet)[0], folder / 'good')
    shutil.copytree(fleet / good_bags(fleet)[1], folder / 'killed')
    (folder / 'killed' / 'metadata.yaml').unlink()
    shutil.copy(fleet / good_bags(fleet)[2] / f'{good_bags(fleet)[2]}.mcap', folder / 'lone.mcap')
    assert [p.name for p in expand_bags([folder])] == ['good', 'killed', 'lone.mcap']
    outcome = evaluate_bag(folder / 'killed', EstimatorConfig())
    assert isinstance(outcome, BagFailure) and 'reindex' in outcome.reason
