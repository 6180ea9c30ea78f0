"""ROS 2 parameter files: reading, writing, and the estimator configuration they hold.

A parameter file uses the ROS 2 format::

    mu_max_classifier_node:
      ros__parameters:
        classifier.mu_cut: 0.4

Nested mappings are flattened with dots, as ROS 2 does. Files are read with
``yaml.safe_load``, which builds plain data and runs nothing from the file.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from tirefriction_ros.core.errors import ConfigError
from tirefriction_ros.core.params import EstimatorConfig

if TYPE_CHECKING:
    from collections.abc import Mapping


def flatten(tree: Mapping[str, Any], prefix: str = '') -> dict[str, Any]:
    """Flatten nested mappings into dotted names, as ROS 2 parameter files do."""
    out: dict[str, Any] = {}
    for key, value in tree.items():
        name = f'{prefix}.{key}' if prefix else str(key)
        if isinstance(value, dict):
            out.update(flatten(value, name))
        else:
            out[name] = value
    return out


def read_yaml(path: Path | str, what: str, error: type[ConfigError] = ConfigError) -> Any:
    """Load a YAML file, turning a missing or unreadable one into ``error``.

    ``what`` names the file in the message, e.g. ``'parameter file'``.
    """
    path = Path(path)
    try:
        return yaml.safe_load(path.read_text(encoding='utf-8'))
    except FileNotFoundError:
        msg = f'{what} {str(path)!r} does not exist'
        raise error(msg) from None
    except yaml.YAMLError as err:
        msg = f'{what} {str(path)!r} cannot be read: invalid YAML, {yaml_problem(err)}'
        raise error(msg) from None
    except (OSError, UnicodeDecodeError) as err:
        msg = f'{what} {str(path)!r} cannot be read: {err}'
        raise error(msg) from None


def yaml_problem(err: yaml.YAMLError) -> str:
    """A YAML error in one line: the problem and where it is.

    Examples
    --------
    >>> try:
    ...     yaml.safe_load('a: [unclosed')
    ... except yaml.YAMLError as err:
    ...     print(yaml_problem(err))
    expected ',' or ']', but got '<stream end>' at line 1, column 13
    """
    problem = getattr(err, 'problem', None) or str(err).splitlines()[0]
    mark = getattr(err, 'problem_mark', None)
    where = f' at line {mark.line + 1}, column {mark.column + 1}' if mark is not None else ''
    return f'{problem}{where}'.replace('\n', ' ')


def read_parameter_file(path: Path | str) -> dict[str, Any]:
    """Read a ROS 2 parameter file and merge the parameters of all its nodes.

    Raises
    ------
    ConfigError
        If the file is missing, is not YAML, or is not in the
        ``node_name: ros__parameters:`` format.
    """
    tree = read_yaml(path, 'parameter file')
    if not isinstance(tree, dict) or not tree:
        msg = f'parameter file {str(path)!r} must map node names to ros__parameters'
        raise ConfigError(msg)
    merged: dict[str, Any] = {}
    for node, body in tree.items():
        if not isinstance(body, dict) or not isinstance(body.get('ros__parameters'), dict):
            msg = f'parameter file {str(path)!r}: node {node!r} has no ros__parameters mapping'
            raise ConfigError(msg)
        merged.update(flatten(body['ros__parameters']))
    return merged


def load_config(path: Path | str | None = None) -> EstimatorConfig:
    """Load the estimator configuration from a parameter file, or the defaults."""
    if path is None:
        return EstimatorConfig()
    return EstimatorConfig.from_flat(read_parameter_file(path))


def write_parameter_file(
    path: Path | str, nodes: Mapping[str, Mapping[str, Any]], header: str = ''
) -> None:
    """Write ``{node: {dotted name: value}}`` in the ROS 2 parameter-file format."""
    tree = {node: {'ros__parameters': dict(values)} for node, values in nodes.items()}
    text = yaml.safe_dump(tree, sort_keys=False, default_flow_style=None)
    lines = ''.join(f'# {line}\n' for line in header.splitlines())
    Path(path).write_text(lines + text)
