"""`tirefriction demo` helpers: output folder safety and the children's environment.

The live run itself is exercised by `make demo`; the equality of live and
offline decisions is tested in test/nodes (test_live_vs_recorded.py).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from tirefriction_ros.core.errors import ConfigError
from tirefriction_ros.tools.demo import MARKER, child_environment, prepare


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


def test_children_set_up_the_ros_wheels_themselves(monkeypatch: pytest.MonkeyPatch) -> None:
    import sys

    own = str(Path(sys.prefix) / 'lib')
    monkeypatch.setenv('_ROS_WHEELS_BOOTSTRAP_COMPLETE', '1')
    monkeypatch.setenv('LD_LIBRARY_PATH', f'/opt/ros/jazzy/lib:{own}:/x/ros_rcl.libs')
    env = child_environment()
    assert '_ROS_WHEELS_BOOTSTRAP_COMPLETE' not in env
    assert env['LD_LIBRARY_PATH'] == '/opt/ros/jazzy/lib'
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE']
