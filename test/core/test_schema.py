from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import pytest

from tirefriction_ros.bagio.params import DEFAULT_TOPICS, RecorderParams
from tirefriction_ros.core.errors import ConfigError
from tirefriction_ros.core.schema import ParamGroup, param
from tirefriction_ros.sim.params import SimulatorParams


@dataclass(frozen=True)
class Own(ParamGroup):
    rate: float = param(1.0, 'A rate.', low=0.1, high=10.0)
    name: str = param('', 'A name.', read_only=True)


@dataclass(frozen=True)
class Grouped(ParamGroup):
    prefix: ClassVar[str] = 'grouped'
    gain: int = param(2, 'A gain.', low=0, high=5, integer=True)


def test_a_group_without_prefix_names_its_parameters_plainly() -> None:
    assert [name for name, _, _ in Own.specs()] == ['rate', 'name']
    assert [name for name, _, _ in Grouped.specs()] == ['grouped.gain']
    assert Own.from_flat({'rate': 2, 'grouped.gain': 4}).to_flat() == {'rate': 2.0, 'name': ''}
    with pytest.raises(ConfigError, match=r'^rate must lie in \[0.1, 10.0\], got 20.0$'):
        Own(rate=20.0)


def test_read_only_is_field_metadata() -> None:
    meta = {name: m for name, _, m in Own.specs()}
    assert meta['name']['read_only'] and not meta['rate']['read_only']


def test_simulator_and_recorder_parameters_are_schema_groups() -> None:
    assert SimulatorParams().rate == 1.0 and SimulatorParams().seed == -1
    with pytest.raises(ConfigError, match='rate'):
        SimulatorParams.from_flat({'rate': 0.0})
    assert RecorderParams().topics == DEFAULT_TOPICS
    with pytest.raises(ConfigError, match='topics must name at least one topic'):
        RecorderParams(topics=())
    with pytest.raises(ConfigError, match='flush_period_s'):
        RecorderParams(flush_period_s=60.0)
