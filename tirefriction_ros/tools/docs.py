"""Generated reference tables: the parameter table is rendered from the config schema.

``python -m tirefriction_ros.tools.docs`` rewrites ``docs/PARAMETERS.md``; a
test checks that the committed file matches the schema.
"""

from __future__ import annotations

import sys
from pathlib import Path

from tirefriction_ros.nodes.names import ALL_NODE_GROUPS


def _value(value: object) -> str:
    if isinstance(value, tuple):
        return '[' + ', '.join(str(v) for v in value) + ']'
    return str(value).lower() if isinstance(value, bool) else str(value)


def parameter_table() -> str:
    """Markdown: one table per node, one row per declared parameter."""
    lines = [
        '# Parameters',
        '',
        'Generated from the parameter schema by '
        '`python -m tirefriction_ros.tools.docs`; do not edit by hand.',
        'Every parameter is declared with this description and range, validated once by the',
        'schema, and refused at run time with the reason when invalid. Defaults ship in',
        '`config/tirefriction_params.yaml`.',
        '',
    ]
    for node, groups in ALL_NODE_GROUPS.items():
        lines += [f'## `{node}`', '', '| parameter | default | range | description |',
                  '|---|---|---|---|']
        for group in groups:
            for name, default, meta in group.specs():
                low, high = meta.get('low'), meta.get('high')
                span = f'[{low:g}, {high:g}]' if low is not None and high is not None else ''
                fixed = ' (read only)' if meta.get('read_only') else ''
                lines.append(f"| `{name}` | `{_value(default)}` | {span} | "
                             f"{meta['description']}{fixed} |")
        lines.append('')
    return '\n'.join(lines)


def main() -> int:
    """Rewrite docs/PARAMETERS.md next to the package."""
    path = Path(__file__).resolve().parents[2] / 'docs' / 'PARAMETERS.md'
    path.write_text(parameter_table())
    print(f'wrote {path}', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
