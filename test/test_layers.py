"""The package's layers import only downward, and each only the libraries its row allows.

The table is the one in ``docs/ARCHITECTURE.md``; a test below checks that the
document still shows it.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / 'tirefriction_ros'

ROS = frozenset({
    'rclpy', 'builtin_interfaces', 'diagnostic_msgs', 'geometry_msgs', 'rcl_interfaces',
    'rosgraph_msgs', 'sensor_msgs', 'std_msgs',
})
#: layer -> (rank, third-party top-level modules it may import); a layer imports its own
#: rank and below.
LAYERS: dict[str, tuple[int, frozenset[str]]] = {
    'interfaces': (0, frozenset()),
    'resources': (1, frozenset({'ament_index_python'})),
    'core': (1, frozenset({'numpy', 'scipy', 'yaml'})),
    'sim': (2, frozenset({'numpy', 'scipy', 'yaml'})),
    'bagio': (3, frozenset({'numpy', 'yaml', 'rosbags', 'mcap', 'mcap_ros2'})),
    'nodes': (4, frozenset({'numpy', 'yaml'}) | ROS),
    'tools': (5, frozenset({'numpy', 'scipy', 'yaml', 'matplotlib', 'rosbags', 'mcap',
                            'mcap_ros2', 'distributed'}) | ROS),
    'cli': (6, frozenset()),
}
#: Only the parameter-file module of core reads YAML.
YAML_IN_CORE = {'tirefriction_ros/core/paramfile.py'}


def layer_of(module: str) -> str:
    """``tirefriction_ros.core.estimator`` -> ``core``; the package root counts as cli."""
    parts = module.split('.')
    return parts[1] if len(parts) > 1 and parts[1] in LAYERS else 'cli'


def module_name(path: Path) -> str:
    relative = path.relative_to(ROOT).with_suffix('')
    parts = list(relative.parts)
    if parts[-1] == '__init__':
        parts.pop()
    return '.'.join(parts)


def imports(path: Path) -> list[tuple[int, str]]:
    """Every module ``path`` imports, anywhere in it (type-checking blocks too)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            if node.module == 'tirefriction_ros':
                found += [(node.lineno, f'tirefriction_ros.{a.name}') for a in node.names]
            else:
                found.append((node.lineno, node.module))
    return found


MODULES = sorted(p for p in PACKAGE.rglob('*.py'))


def violations(path: Path) -> list[str]:
    own = layer_of(module_name(path))
    rank, allowed = LAYERS[own]
    rel = str(path.relative_to(ROOT))
    out = []
    for line, name in imports(path):
        top = name.split('.')[0]
        where = f'{rel}:{line} ({own}) imports {name}'
        if top == '__future__' or top in sys.stdlib_module_names:
            continue
        if top == 'tirefriction_ros':
            target = layer_of(name)
            if LAYERS[target][0] > rank:
                out.append(f'{where}, a layer above ({target})')
        elif own == 'cli':
            continue
        elif top not in allowed or (own == 'core' and top == 'yaml' and rel not in YAML_IN_CORE):
            out.append(f'{where}, a library its layer may not use')
    return out


def test_every_module_belongs_to_a_layer() -> None:
    assert len(MODULES) > 40
    names = {layer_of(module_name(p)) for p in MODULES}
    assert names == set(LAYERS)


@pytest.mark.parametrize('path', MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_imports_go_only_downward(path: Path) -> None:
    assert violations(path) == []


def test_the_check_catches_an_upward_import(tmp_path: Path) -> None:
    fake = PACKAGE / 'core' / '_upward_probe.py'
    text = 'from tirefriction_ros.nodes.common import spin\nimport rclpy\nimport yaml\n'
    try:
        fake.write_text(text)
        found = violations(fake)
    finally:
        fake.unlink()
    assert len(found) == 3, found
    assert 'a layer above (nodes)' in found[0]


def test_architecture_document_shows_the_layers() -> None:
    text = (ROOT / 'docs' / 'ARCHITECTURE.md').read_text()
    for layer in ('interfaces', 'core', 'sim', 'bagio', 'nodes', 'tools', 'cli'):
        assert f'| `{layer}' in text, layer
