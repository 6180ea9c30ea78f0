"""Bags and YAML are loaded as data: nothing in the package can run code from a file."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from tirefriction_ros.nodes.common import message_class

PACKAGE = Path(__file__).resolve().parents[2] / 'tirefriction_ros'
#: Calls that build objects or run code from data.
FORBIDDEN = re.compile(
    r'yaml\.(load|unsafe_load|full_load|load_all|unsafe_load_all)\(|yaml\.(Unsafe|Full)?Loader'
    r'|\bpickle\b|\bmarshal\b|\bshelve\b|\bdill\b|(?<![\w.])eval\(|(?<![\w.])exec\('
    r'|__import__\(|shell=True'
)


def test_no_unsafe_loader_or_eval_in_the_package() -> None:
    hits = []
    for path in sorted(PACKAGE.rglob('*.py')):
        for number, line in enumerate(path.read_text().splitlines(), 1):
            if FORBIDDEN.search(line):
                hits.append(f'{path.relative_to(PACKAGE.parent)}:{number}: {line.strip()}')
    assert hits == []


def test_yaml_is_read_with_safe_load_only() -> None:
    loads = [p.name for p in PACKAGE.rglob('*.py') if 'yaml.safe_load(' in p.read_text()]
    assert loads, 'the package reads YAML somewhere'


@pytest.mark.parametrize('msgtype', ['os/msg/path', '../x/msg/Y', 'a.b/msg/C', 'x/srv/Y',
                                     'sensor_msgs/msg/JointState; rm', '', 'msg/Imu'])
def test_bag_type_names_are_checked_before_any_import(msgtype: str) -> None:
    """A type name from a bag's metadata is only looked up when well formed."""
    assert message_class(msgtype) is None


def test_a_real_type_is_found() -> None:
    from sensor_msgs.msg import JointState

    assert message_class('sensor_msgs/msg/JointState') is JointState
