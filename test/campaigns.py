"""Small campaigns for the tests: a shipped campaign with its seed and surface counts changed."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import yaml

from tirefriction_ros.cli import main

if TYPE_CHECKING:
    from collections.abc import Sequence

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / 'config' / 'campaign_paper.yaml'


def campaign_file(folder: Path, *, seed: int | None = None,
                  counts: Sequence[int] | None = None, base: Path = PAPER,
                  name: str = 'small') -> Path:
    """A copy of campaign ``base`` as ``folder/name.yaml``, with ``seed`` and the surfaces'
    ``counts`` (in their order) changed where given."""
    tree = yaml.safe_load(base.read_text())
    if seed is not None:
        tree['seed'] = seed
    for surface, count in zip(tree['surfaces'], counts or (), strict=False):
        surface['count'] = count
    path = folder / f'{name}.yaml'
    path.write_text(yaml.safe_dump(tree))
    return path


def simulated_bags(folder: Path, *options: str, seed: int | None = None,
                   counts: Sequence[int] | None = None, base: Path = PAPER,
                   name: str = 'small') -> Path:
    """The bags of `campaign_file`, simulated into ``folder/name`` by ``tirefriction simulate``
    with ``options``."""
    out = folder / name
    campaign = campaign_file(folder, seed=seed, counts=counts, base=base, name=name)
    assert main(['simulate', str(campaign), '--out', str(out), '--quiet', *options]) == 0
    return out
