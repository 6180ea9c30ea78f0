"""The machinery of the parameter schema: fields with ranges, validated once.

Every tunable value is a field of a frozen dataclass derived from
`ParamGroup`. Field metadata carries the description, unit and allowed
range, so the ROS nodes declare their parameters from the schema, the
parameter reference is generated from it, and a parameter file is checked
by the same code whether a node or an offline tool loads it.

Examples
--------
>>> from dataclasses import dataclass
>>> @dataclass(frozen=True)
... class Demo(ParamGroup):
...     prefix: ClassVar[str] = 'demo'
...     gain: float = param(1.0, 'A gain.', low=0.0, high=2.0)
>>> Demo.from_flat({'demo.gain': 1}).to_flat()
{'demo.gain': 1.0}
>>> Demo(gain=3.0)
Traceback (most recent call last):
...
tirefriction_ros.core.errors.ConfigError: demo.gain must lie in [0.0, 2.0], got 3.0
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar, Self

from tirefriction_ros.core.errors import ConfigError

if TYPE_CHECKING:
    from collections.abc import Iterator, Mapping


def param(
    default: Any,
    description: str,
    *,
    low: float | None = None,
    high: float | None = None,
    integer: bool = False,
    read_only: bool = False,
) -> Any:
    """Declare a schema field with its description and closed range ``[low, high]``.

    A ``read_only`` parameter is set at start and refused at run time.
    """
    meta = {'description': description, 'low': low, 'high': high, 'integer': integer,
            'read_only': read_only}
    if isinstance(default, (list, tuple)):
        return field(default_factory=lambda: tuple(default), metadata=meta)
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class ParamGroup:
    """Base of the parameter groups: range checks, flattening, and loading.

    A group's parameters are named ``prefix.field``; a group without a
    prefix (a node's own settings) names them ``field``.
    """

    prefix: ClassVar[str] = ''

    @classmethod
    def dotted(cls, name: str) -> str:
        """The parameter name of field ``name``."""
        return f'{cls.prefix}.{name}' if cls.prefix else name

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            check_value(self.dotted(f.name), value, f.metadata)
        self.validate()

    def validate(self) -> None:
        """Check constraints between fields; override in groups that have them."""

    @classmethod
    def specs(cls) -> Iterator[tuple[str, Any, Mapping[str, Any]]]:
        """Yield ``(dotted name, default, metadata)`` for every field."""
        for f in dataclasses.fields(cls):
            factory: Any = f.default_factory
            default = factory() if f.default is dataclasses.MISSING else f.default
            yield cls.dotted(f.name), default, f.metadata

    @classmethod
    def from_flat(cls, values: Mapping[str, Any]) -> Self:
        """Build the group from dotted names; names of other groups are ignored."""
        kwargs: dict[str, Any] = {}
        for f in dataclasses.fields(cls):
            key = cls.dotted(f.name)
            if key in values:
                kwargs[f.name] = coerce(key, values[key], f.type, f.metadata)
        return cls(**kwargs)

    def to_flat(self) -> dict[str, Any]:
        """Return the group as dotted names mapped to plain YAML values."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            out[self.dotted(f.name)] = list(value) if isinstance(value, tuple) else value
        return out


def check_value(name: str, value: Any, meta: Mapping[str, Any]) -> None:
    """Raise `ConfigError` when ``value`` is outside the range in ``meta``."""
    items = value if isinstance(value, tuple) else (value,)
    for item in items:
        if isinstance(item, bool) or not isinstance(item, (int, float)):
            continue
        if not math.isfinite(item):
            msg = f'{name} must be finite, got {value!r}'
            raise ConfigError(msg)
        low, high = meta.get('low'), meta.get('high')
        if (low is not None and item < low) or (high is not None and item > high):
            msg = f'{name} must lie in [{low}, {high}], got {value!r}'
            raise ConfigError(msg)


def coerce(name: str, value: Any, annotation: Any, meta: Mapping[str, Any]) -> Any:
    """Convert a YAML or ROS value to the field's type, or raise `ConfigError`."""
    kind = str(annotation)
    try:
        if kind == 'bool':
            if not isinstance(value, bool):
                raise TypeError
            return value
        if kind == 'int':
            if isinstance(value, bool) or int(value) != value:
                raise TypeError
            return int(value)
        if kind == 'float':
            if isinstance(value, bool):
                raise TypeError
            return float(value)
        if kind == 'str':
            if not isinstance(value, str):
                raise TypeError
            return value
        if kind.startswith('tuple[str'):
            if isinstance(value, str) or not all(isinstance(v, str) for v in value):
                raise TypeError
            return tuple(value)
        if kind.startswith('tuple[float'):
            if isinstance(value, str) or any(isinstance(v, bool) for v in value):
                raise TypeError
            return tuple(float(v) for v in value)
    except (TypeError, ValueError):
        msg = f'{name} must be of type {kind}, got {value!r}'
        raise ConfigError(msg) from None
    msg = f'{name}: unsupported schema type {kind}'
    raise ConfigError(msg)
