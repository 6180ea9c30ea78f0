"""`tirefriction demo`: the live pipeline as separate processes, then the offline check."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest
import yaml

from tirefriction_ros.bagio import read_road_estimates
from tirefriction_ros.core.errors import ConfigError
from tirefriction_ros.tools.demo import (
    MARKER,
    child_environment,
    compare,
    pipeline_argv,
    prepare,
)


def test_prepare_replaces_a_demo_output_but_refuses_other_folders(tmp_path: Path) -> None:
    out = tmp_path / 'demo'
    prepare(out)
    (out / 'old.txt').write_text('x')
    prepare(out)
    assert (out / MARKER).exists() and not (out / 'old.txt').exists()
    mine = tmp_path / 'mine'
    mine.mkdir()
    (mine / 'keep.txt').write_text('x')
    with pytest.raises(ConfigError, match='not a demo output'):
        prepare(mine)
    assert (mine / 'keep.txt').exists()


def demo_evidence(out: Path, summary: dict[str, object]) -> str:
    """What a failed demo leaves to read: the summary, the recorded counts, the logs' ends."""
    lines = [f'summary: {summary}']
    metadata = out / 'recording' / 'metadata.yaml'
    if metadata.exists():
        info = yaml.safe_load(metadata.read_text())['rosbag2_bagfile_information']
        lines.append('recorded: ' + ', '.join(
            f"{t['topic_metadata']['name']} {t['message_count']}"
            for t in info['topics_with_message_count']))
        live = read_road_estimates(out / 'recording')
        lines.append('live decisions end at: ' + ' '.join(v['t_end'] for v in live))
    for log in sorted((out / 'logs').glob('*.log')):
        lines += [f'--- {log.name}', *log.read_text().splitlines()[-8:]]
    return '\n'.join(lines)


def test_demo_runs_live_and_agrees_with_offline(tmp_path: Path) -> None:
    out = tmp_path / 'demo'
    exe = Path(sys.executable).with_name('tirefriction')
    # a hang guard, not a time limit: on one core shared with a busy loop the demo takes ~4 min
    result = subprocess.run([str(exe), 'demo', '--out', str(out), '--rate', '8'],
                            capture_output=True, text=True, timeout=1200, check=False)
    assert result.returncode == 0, result.stdout + result.stderr
    summary = json.loads((out / 'evaluation.json').read_text())['summary']
    evidence = demo_evidence(out, summary)
    assert summary['events'] == summary['live_decisions'] == 28, evidence
    assert summary['live_equals_offline'] == summary['compared'] == 28, evidence
    assert summary['accuracy'] >= 0.7, evidence  # thresholds calibrated on another seed
    assert (out / 'recording' / 'metadata.yaml').exists()
    assert len(list((out / 'report').glob('*.png'))) == 3
    assert 'live decisions equal to the offline evaluation' in result.stdout


def test_a_decision_missing_from_the_recording_costs_one_event() -> None:
    def offline(t_end: float, surface: str | None, k: float) -> SimpleNamespace:
        return SimpleNamespace(t_end=t_end, k=k, decision=SimpleNamespace(surface=surface))

    result = SimpleNamespace(estimates=[offline(4.5, 'dry', 80.0), offline(9.25, None, 30.0),
                                        offline(13.5, 'lubricated', 20.0),
                                        offline(17.0, None, float('nan'))])
    live = [{'t_end': '4.500000000', 'surface': 'dry', 'k': '80.0'},
            # 9.25 is missing; 13.5 disagrees on the surface
            {'t_end': '13.500000000', 'surface': 'dry', 'k': '20.0'},
            {'t_end': '17.000000000', 'surface': '', 'k': ''}]
    assert compare(live, result) == (2, 4)  # type: ignore[arg-type]
    live[1]['surface'] = 'lubricated'
    assert compare(live, result) == (3, 4)  # type: ignore[arg-type]
    live[1]['k'] = '20.1'
    assert compare(live, result) == (2, 4)  # type: ignore[arg-type]


def test_child_environment_stays_on_this_machine(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv('ROS_AUTOMATIC_DISCOVERY_RANGE', raising=False)
    monkeypatch.setenv('ROS_DOMAIN_ID', '42')
    env = child_environment()
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert env['ROS_DOMAIN_ID'] == '42'


def test_the_live_pipeline_gets_the_parameter_file_the_offline_check_uses(
        tmp_path: Path) -> None:
    params = tmp_path / 'p.yaml'
    argv = pipeline_argv(params)
    assert argv[0].endswith('tirefriction_pipeline')
    at = argv.index('--params-file')
    assert argv[at + 1] == str(params) and argv.index('--ros-args') < at
    assert '--params-file' not in pipeline_argv(None)
