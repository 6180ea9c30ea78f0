"""A folder named on the command line stands for every bag under it."""

from __future__ import annotations

from typing import TYPE_CHECKING

from tirefriction_ros.cli import expand_bags

if TYPE_CHECKING:
    from pathlib import Path


def bag_dir(path: Path) -> Path:
    path.mkdir(parents=True)
    (path / 'metadata.yaml').write_text('rosbag2_bagfile_information: {}\n')
    (path / f'{path.name}.mcap').write_bytes(b'')
    return path


def test_folders_are_searched_recursively(tmp_path: Path) -> None:
    top = tmp_path / 'bags'
    a = bag_dir(top / 'a')
    b = bag_dir(top / 'fleet' / 'car1' / 'b')
    lone = top / 'fleet' / 'c.mcap'
    lone.write_bytes(b'')
    (top / 'empty').mkdir()
    (top / 'README.md').write_text('sample bags\n')
    (top / 'labels.json').write_text('{}\n')
    assert expand_bags([top]) == [a, lone, b]
    # a bag or a file named directly stays as it is, and so does a folder without bags
    assert expand_bags([a, lone, top / 'empty']) == [a, lone, top / 'empty']
