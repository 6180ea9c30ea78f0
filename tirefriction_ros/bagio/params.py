"""The parameters of the bag recorder node, in the schema of `tirefriction_ros.core.schema`.

They are the node's own settings, so the group has no prefix. All are read
only: a recording keeps one output, one topic list and one flush period.
"""

from __future__ import annotations

from dataclasses import dataclass

from tirefriction_ros.bagio.recorder import FLUSH_PERIOD_S
from tirefriction_ros.core.errors import ConfigError
from tirefriction_ros.core.schema import ParamGroup, param
from tirefriction_ros.interfaces import (
    IMU_TOPIC,
    K_CUT_TOPIC,
    REFERENCE_SPEED_TOPIC,
    ROAD_ESTIMATE_TOPIC,
    SLIP_CURVE_TOPIC,
    TRUTH_MU_MAX_TOPIC,
    WHEEL_SPEEDS_TOPIC,
)

#: What the recorder records unless told otherwise: the inputs and the estimator's outputs.
DEFAULT_TOPICS = (
    WHEEL_SPEEDS_TOPIC,
    IMU_TOPIC,
    REFERENCE_SPEED_TOPIC,
    TRUTH_MU_MAX_TOPIC,
    ROAD_ESTIMATE_TOPIC,
    SLIP_CURVE_TOPIC,
    K_CUT_TOPIC,
)


@dataclass(frozen=True)
class RecorderParams(ParamGroup):
    """Where and what `bag_recorder_node` records."""

    output: str = param(
        '', 'Bag directory to create; it must not exist. Empty: bags/recording_<start time>.',
        read_only=True,
    )
    topics: tuple[str, ...] = param(
        DEFAULT_TOPICS, 'Topics to record; any message type with a Python interface.',
        read_only=True,
    )
    flush_period_s: float = param(
        FLUSH_PERIOD_S, 'Longest time a received message waits in memory before its chunk is '
        'written and synced to disk, s: what a SIGKILL or a power loss can lose at most.',
        low=0.01, high=10.0, read_only=True,
    )

    def validate(self) -> None:
        """Require at least one topic."""
        if not self.topics:
            msg = 'topics must name at least one topic'
            raise ConfigError(msg)
