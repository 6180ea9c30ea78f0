from __future__ import annotations

from pathlib import Path

import yaml

from tirefriction_ros.core.paramfile import load_config
from tirefriction_ros.core.params import EstimatorConfig
from tirefriction_ros.nodes.names import NODE_GROUPS
from tirefriction_ros.tools.docs import parameter_table

ROOT = Path(__file__).resolve().parents[2]


def test_parameter_reference_is_up_to_date() -> None:
    committed = (ROOT / 'docs' / 'PARAMETERS.md').read_text()
    assert committed == parameter_table(), 'run: python -m tirefriction_ros.tools.docs'


def test_shipped_parameter_file_holds_the_schema_defaults() -> None:
    path = ROOT / 'config' / 'tirefriction_params.yaml'
    assert load_config(path) == EstimatorConfig()
    tree = yaml.safe_load(path.read_text())
    for node, groups in NODE_GROUPS.items():
        names = {name for g in groups for name, _, _ in g.specs()}
        assert set(tree[node]['ros__parameters']) == names, node
