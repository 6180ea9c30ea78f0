"""Real vehicle logs as they are: a Dataspeed drive-by-wire log through `tirefriction`.

Such a log holds ``dbw_ford_msgs/msg/WheelSpeedReport`` on
``/vehicle/wheel_speed_report`` and the IMU on ``/vehicle/imu/data_raw``, not
the project's topics. The same simulated drive, recorded both ways, must give
the same decisions; a log whose topics cannot be resolved gives one line.
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pytest
import yaml
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer

from tirefriction_ros.bagio import (
    load_wheel_mappings,
    make_typestore,
    read_recording,
    write_recording,
)
from tirefriction_ros.cli import main
from tirefriction_ros.sim.scenario import load_campaign
from tirefriction_ros.tools.simulate import simulated_events

if TYPE_CHECKING:
    from collections.abc import Sequence

ROOT = Path(__file__).resolve().parents[2]
SPEED = 'dbw_ford_msgs/msg/WheelSpeedReport'
TICKS = 'dbw_ford_msgs/msg/WheelPositionReport'
WHEEL_REPORT = '/vehicle/wheel_speed_report'
IMU_RAW = '/vehicle/imu/data_raw'
IMU = 'sensor_msgs/msg/Imu'


@pytest.fixture(scope='module')
def pair(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """One seeded simulation of 2 dry and 2 soapy brakings, as JointState and as Dataspeed.

    A WheelSpeedReport holds float32: the speeds are rounded to float32 first,
    so that both folders hold the same numbers.
    """
    tmp = tmp_path_factory.mktemp('foreign')
    tree = yaml.safe_load((ROOT / 'config' / 'campaign_paper.yaml').read_text())
    tree['seed'] = 11
    tree['surfaces'][0]['count'] = 2
    tree['surfaces'][1]['count'] = 2
    (tmp / 'small.yaml').write_text(yaml.safe_dump(tree))
    mapping = load_wheel_mappings()[SPEED]
    for event in simulated_events(load_campaign(tmp / 'small.yaml'), jobs=2):
        rec = dataclasses.replace(
            event.recording, omega_radps=event.recording.omega_radps.astype(np.float32)
            .astype(np.float64),
        )
        write_recording(tmp / 'joint_state' / event.spec.name, rec)
        write_recording(tmp / 'dataspeed' / event.spec.name, rec, wheel_topic=WHEEL_REPORT,
                        wheel_mapping=mapping, imu_topic=IMU_RAW)
    return tmp / 'joint_state', tmp / 'dataspeed'


def evaluate(capsys: pytest.CaptureFixture[str], tmp_path: Path, *args: str) -> list[dict]:
    out = tmp_path / 'eval.json'
    out.unlink(missing_ok=True)
    status = main(['evaluate', *args, '--json', str(out), '--quiet'])
    assert status == 0, capsys.readouterr().err
    return json.loads(out.read_text())['events']


def assert_same_decisions(expected: Sequence[dict], got: Sequence[dict], rtol: float) -> None:
    assert len(got) == len(expected) > 0
    for e, g in zip(expected, got, strict=True):
        where = f"{e['bag']} at {e['t_start']}"
        for key in ('bag', 'wheel', 't_start', 't_end', 'surface', 'n_samples', 'end_reason'):
            assert g[key] == e[key], (key, where)
        for key in ('k', 'delta', 'mu_cut', 'confidence', 'fused_probability'):
            if key in e:
                np.testing.assert_allclose(g[key], e[key], rtol=rtol, atol=rtol,
                                           err_msg=f'{key} of {where}')


def error_line(capsys: pytest.CaptureFixture[str], *argv: str) -> str:
    """Run the CLI, expect exit 1 and exactly one line on stderr; return it."""
    assert main(list(argv)) == 1
    err = capsys.readouterr().err
    # evaluate and calibrate skip a bad bag with one line; replay has one bag, and stops
    prefix = 'tirefriction: error: bag ' if argv[0] == 'replay' else 'tirefriction: bad bag '
    assert err.count('\n') == 1 and err.startswith(prefix), err
    assert 'Traceback' not in err
    return err


def copy_bag(source: Path, dest: Path, extra: dict[str, str] | None = None,
             drop: Sequence[str] = ()) -> Path:
    """Copy a bag's messages, leaving out ``drop`` and adding empty topics ``extra``."""
    store = make_typestore()
    with AnyReader([source], default_typestore=store) as reader, \
            Writer(dest, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        out = {c.id: writer.add_connection(c.topic, c.msgtype, typestore=store)
               for c in reader.connections if c.topic not in drop}
        for topic, msgtype in (extra or {}).items():
            writer.add_connection(topic, msgtype, typestore=store)
        for connection, log_ns, raw in reader.messages():
            if connection.id in out:
                writer.write(out[connection.id], log_ns, raw)
    return dest


def test_dataspeed_log_decides_as_joint_state(
    pair: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    joint_state, dataspeed = pair
    expected = evaluate(capsys, tmp_path, str(joint_state))
    got = evaluate(capsys, tmp_path, str(dataspeed))
    # the default method may abstain on one; what it decides is right
    wanted = ['dry', 'dry', 'lubricated', 'lubricated']
    assert all(e['surface'] in (None, w) for e, w in zip(expected, wanted, strict=True)), expected
    assert sum(e['surface'] is not None for e in expected) >= 3
    assert_same_decisions(expected, got, rtol=1e-9)
    # the IMU was found on /vehicle/imu/data_raw and read
    name = 'event_000_dry'
    a, b = read_recording(joint_state / name), read_recording(dataspeed / name)
    assert b.imu_stamps_ns.size > 0
    np.testing.assert_array_equal(b.imu_accel_mps2, a.imu_accel_mps2)
    np.testing.assert_array_equal(b.omega_radps, a.omega_radps)


def test_dataspeed_log_calibrates_as_joint_state(
    pair: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    texts = []
    for folder in pair:
        out = tmp_path / f'{folder.name}.yaml'
        assert main(['calibrate', str(folder), '--out', str(out), '--quiet']) == 0
        texts.append(yaml.safe_load(out.read_text()))
    assert texts[0] == texts[1]
    capsys.readouterr()


def test_named_topics_resolve_an_ambiguous_log(
    pair: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    joint_state, dataspeed = pair
    bag = copy_bag(dataspeed / 'event_000_dry', tmp_path / 'two_reports',
                   extra={'/vehicle/wheel_position_report': TICKS, '/vehicle/imu/data': IMU})
    err = error_line(capsys, 'evaluate', str(bag), '--quiet')
    assert f'{bag}' in err and '/vehicle/wheel_position_report and /vehicle/wheel_speed_report' \
        in err and '--wheel-topic' in err
    err = error_line(capsys, 'evaluate', str(bag), '--wheel-topic', WHEEL_REPORT, '--quiet')
    assert '/vehicle/imu/data and /vehicle/imu/data_raw' in err and '--imu-topic' in err
    got = evaluate(capsys, tmp_path, str(bag), '--wheel-topic', WHEEL_REPORT,
                   '--imu-topic', IMU_RAW)
    expected = evaluate(capsys, tmp_path, str(joint_state / 'event_000_dry'))
    assert_same_decisions(expected, [{**g, 'bag': 'event_000_dry'} for g in got], rtol=1e-9)
    # calibrate and replay resolve the same way, before anything else happens
    for command in (['calibrate', str(bag), '--out', str(tmp_path / 'p.yaml')],
                    ['replay', str(bag)]):
        err = error_line(capsys, *command, '--quiet')
        assert 'several wheel-report topics' in err and '--wheel-topic' in err


@pytest.mark.parametrize('command', ['evaluate', 'calibrate', 'replay'])
def test_unresolvable_logs_are_one_line(
    pair: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str], command: str
) -> None:
    source = pair[1] / 'event_000_dry'
    extra = ['--out', str(tmp_path / 'p.yaml')] if command == 'calibrate' else []
    # no wheel report: the wheel speeds were dropped; the bag's topics are listed
    bag = copy_bag(source, tmp_path / 'no_wheels', drop=[WHEEL_REPORT])
    err = error_line(capsys, command, str(bag), *extra, '--quiet')
    assert str(bag) in err and 'has no wheel report' in err
    assert f'{IMU_RAW} ({IMU})' in err and '--wheel-topic' in err
    # an unmapped type where the wheel speeds should be
    bag = copy_bag(source, tmp_path / 'unmapped', drop=[WHEEL_REPORT],
                   extra={'/vehicle/wheel_speeds': 'std_msgs/msg/Float64'})
    err = error_line(capsys, command, str(bag), *extra, '--quiet')
    assert 'wheel topic /vehicle/wheel_speeds has type std_msgs/msg/Float64, which has no ' \
        'mapping' in err and 'wheel_speed_mappings.yaml' in err
    # a named topic that is not there
    err = error_line(capsys, command, str(source), *extra, '--wheel-topic', '/nothing',
                     '--quiet')
    assert 'has no topic /nothing (--wheel-topic)' in err and WHEEL_REPORT in err


def test_installed_command_gives_no_traceback(pair: tuple[Path, Path], tmp_path: Path) -> None:
    bag = copy_bag(pair[1] / 'event_000_dry', tmp_path / 'no_wheels', drop=[WHEEL_REPORT])
    exe = Path(sys.executable).with_name('tirefriction')
    result = subprocess.run([str(exe), 'evaluate', str(bag), '--quiet'], capture_output=True,
                            text=True, timeout=120, check=False)
    assert result.returncode == 1
    assert result.stderr.count('\n') == 1 and 'Traceback' not in result.stderr, result.stderr
    assert result.stderr.startswith(f'tirefriction: bad bag {bag}: has no wheel report')
