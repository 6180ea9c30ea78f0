"""Reading and writing the project's topics in rosbag2 (MCAP) bags."""

from __future__ import annotations

from tirefriction_ros.bagio.errors import BagFormatError
from tirefriction_ros.bagio.foreign import (
    WheelConverter,
    WheelKind,
    WheelMapping,
    WheelSample,
    load_wheel_mappings,
)
from tirefriction_ros.bagio.reader import (
    bag_topics,
    read_estimates,
    read_recording,
    read_road_estimates,
    resolve_bag,
)
from tirefriction_ros.bagio.recorder import BagRecorder
from tirefriction_ros.bagio.reindex import ReindexReport, reindex
from tirefriction_ros.bagio.stream import BagStream
from tirefriction_ros.bagio.topics import InputTopics, resolve_topics
from tirefriction_ros.bagio.typestore import make_typestore, msg_defs_dir
from tirefriction_ros.bagio.writer import (
    RoadEstimateRecord,
    write_estimates,
    write_recording,
)

__all__ = [
    'BagFormatError',
    'BagRecorder',
    'BagStream',
    'InputTopics',
    'ReindexReport',
    'RoadEstimateRecord',
    'WheelConverter',
    'WheelKind',
    'WheelMapping',
    'WheelSample',
    'bag_topics',
    'load_wheel_mappings',
    'make_typestore',
    'msg_defs_dir',
    'read_estimates',
    'read_recording',
    'read_road_estimates',
    'reindex',
    'resolve_bag',
    'resolve_topics',
    'write_estimates',
    'write_recording',
]
