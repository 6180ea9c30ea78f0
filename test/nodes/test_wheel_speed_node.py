from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from tirefriction_ros.core.validation import DropReason
from tirefriction_ros.interfaces import (
    DIAGNOSTICS_TOPIC,
    VALIDATED_WHEEL_SPEEDS_TOPIC,
    WHEEL_SPEEDS_TOPIC,
)
from tirefriction_ros.nodes.common import (
    ERROR,
    OK,
    PIPELINE_QOS,
    SENSOR_QOS,
    WARN,
    ns_to_stamp,
    stamp_to_ns,
)
from tirefriction_ros.nodes.wheel_speed_node import WheelSpeedNode

if TYPE_CHECKING:
    from collections.abc import Callable, Iterator, Sequence

    from diagnostic_msgs.msg import DiagnosticStatus
    from rclpy.context import Context
    from rclpy.executors import Executor

NAMES = ['wheel_fl', 'wheel_fr', 'wheel_rl', 'wheel_rr']
MS = 1_000_000
T0 = 1_700_000_000 * 1_000_000_000
HEALTH = 'wheel_speed_node: health'


def speeds(t_ms: int) -> list[float]:
    """Distinct speeds per wheel and per message, so order and identity can be checked."""
    return [10.0 + t_ms / 1000, 20.0 + t_ms / 1000, 30.0 + t_ms / 1000, 40.0 + t_ms / 1000]


class Harness:
    """The node under test plus a probe node that feeds it and records its outputs."""

    def __init__(self, context: Context, make_executor: Callable[..., Executor]) -> None:
        self.node = WheelSpeedNode(context=context)
        self.probe = Node('wheel_speed_probe', context=context)
        self.executor = make_executor(context=context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.probe)
        self.outputs: list[JointState] = []
        self.health: list[DiagnosticStatus] = []
        self.publisher = self.probe.create_publisher(JointState, WHEEL_SPEEDS_TOPIC, SENSOR_QOS)
        self.output_sub = self.probe.create_subscription(
            JointState, VALIDATED_WHEEL_SPEEDS_TOPIC, self.outputs.append, PIPELINE_QOS
        )
        self.diag_sub = self.probe.create_subscription(
            DiagnosticArray, DIAGNOSTICS_TOPIC, self._on_diagnostics, 10
        )
        discovered = self.spin_until(
            lambda: self.publisher.get_subscription_count() > 0
            and self.node.publisher.get_subscription_count() > 0
            and self.node.diagnostics.publisher.get_subscription_count() > 0
        )
        assert discovered, 'the probe and the node did not discover each other'

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        self.health.extend(s for s in msg.status if s.name == HEALTH)

    def spin_until(self, condition: Callable[[], bool], timeout_s: float = 10.0) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if condition():
                return True
            self.executor.spin_once(timeout_sec=0.02)
        return condition()

    def send(
        self,
        t_ms: float,
        names: Sequence[str],
        velocity: Sequence[float],
        position: Sequence[float] = (),
    ) -> None:
        """Publish one message and wait until the node has taken it."""
        msg = JointState(name=list(names), velocity=list(velocity), position=list(position))
        ns_to_stamp(T0 + round(t_ms * MS), msg.header.stamp)
        msg.header.frame_id = 'base_link'
        count = self.node.received.total
        self.publisher.publish(msg)
        assert self.spin_until(lambda: self.node.received.total > count, 5.0), (
            f'the node never received the message stamped {t_ms} ms'
        )

    def close(self) -> None:
        self.executor.shutdown()
        self.probe.destroy_node()
        self.node.destroy_node()


# the production executor (see nodes.common.make_executor) and the reference one
@pytest.fixture(params=[EventsExecutor, SingleThreadedExecutor], ids=['events', 'single'])
def harness(request: pytest.FixtureRequest, ros_context: Context) -> Iterator[Harness]:
    h = Harness(ros_context, request.param)
    try:
        yield h
    finally:
        h.close()


def values_of(status: DiagnosticStatus) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def test_hostile_stream(harness: Harness) -> None:
    h = harness
    reordered = [3, 0, 2, 1]
    expected: list[int] = []  # stamps, ms, of the messages that must come out

    def ok(t_ms: int) -> None:
        h.send(t_ms, NAMES, speeds(t_ms))
        expected.append(t_ms)

    ok(0)
    h.send(10, NAMES, [math.nan, 20.0, 30.0, 40.0])
    ok(20)
    h.send(30, NAMES, [10.0, 20.0, math.inf, 40.0])
    h.send(40, NAMES, [10.0, -3.0, 30.0, 40.0])
    h.send(50, NAMES[:3], [10.0, 20.0, 30.0])
    h.send(60, ['fl', 'fr', 'rl', 'rr'], [10.0, 20.0, 30.0, 40.0])
    h.send(70, [NAMES[i] for i in reordered], [speeds(70)[i] for i in reordered])
    expected.append(70)
    h.send(80, ['steering', *NAMES], [-1.0, *speeds(80)])
    expected.append(80)
    h.send(75, NAMES, speeds(75))
    h.send(80, NAMES, speeds(80))
    h.send(90, NAMES, [10.0, 20.0, 500.0, 40.0])
    ok(100)
    for t in range(101, 111):  # a burst at 1 kHz, ten times the nominal rate
        h.send(t, NAMES, speeds(t))
    expected += [105, 110]  # thinned to one per half nominal period
    ok(120)
    ok(400)  # after a gap of 290 ms
    h.send(410, NAMES, [10.0, 20.0])
    h.send(415, NAMES, [math.nan] * 4, [0.0] * 4)  # position is not the source
    ok(420)

    assert h.spin_until(lambda: len(h.outputs) >= len(expected)), (
        f'only {len(h.outputs)} of {len(expected)} good messages came out'
    )
    h.spin_until(lambda: False, 0.3)  # anything extra would arrive now
    assert [(stamp_to_ns(m.header.stamp) - T0) / MS for m in h.outputs] == expected
    for m in h.outputs:
        t_ms = (stamp_to_ns(m.header.stamp) - T0) // MS
        assert list(m.name) == NAMES
        assert list(m.velocity) == pytest.approx(speeds(t_ms), rel=0, abs=1e-12)
        assert m.header.frame_id == 'base_link'
        assert len(m.position) == 0

    want = {
        'non_finite': 3, 'negative': 1, 'missing_wheel': 2, 'stamp_backwards': 1,
        'stamp_repeated': 1, 'too_fast': 1, 'rate_limited': 8, 'malformed': 1,
    }
    total = sum(want.values())
    assert h.spin_until(
        lambda: any(values_of(s).get('dropped') == str(total) for s in h.health), 5.0
    ), f'no health status with {total} drops; got {[values_of(s) for s in h.health]}'
    status = next(s for s in h.health if values_of(s).get('dropped') == str(total))
    values = values_of(status)
    for reason in DropReason:
        assert values[f'dropped.{reason.value}'] == str(want.get(reason.value, 0)), reason
    assert values['accepted'] == str(len(expected))
    assert values['received'] == str(len(expected) + total)
    assert values['gaps'] == '1'
    assert values['ignored_names'] == '5'
    assert values['last_stamp'] == f'{T0 // 10**9}.420000000'
    assert float(values['rate_hz']) > 0.0
    assert status.hardware_id == 'tirefriction_ros'


def test_health_levels(harness: Harness) -> None:
    h = harness
    h.node.diagnostics.timer.cancel()  # the test takes every report itself
    level, message, _ = h.node.health()
    assert level == OK, message
    h.send(0, NAMES, [math.nan] * 4)
    level, message, _ = h.node.health()
    assert level == ERROR, message
    h.send(10, NAMES, speeds(10))
    h.send(20, NAMES, [-1.0] * 4)
    level, message, _ = h.node.health()
    assert (level, message) == (WARN, '1 messages dropped in the last period')
    h.send(30, NAMES, speeds(30))
    level, message, _ = h.node.health()
    assert level == OK, message
    time.sleep(1.1)
    level, message, _ = h.node.health()
    assert level == WARN, message
    assert message.startswith('no wheel speeds for')


def test_runtime_parameters(harness: Harness) -> None:
    h = harness
    node = h.node
    h.send(0, NAMES, [500.0] * 4)  # above the default 400 rad/s
    before = node.validator

    result = node.set_parameters([Parameter('ingestion.source', value='speed')])[0]
    assert not result.successful
    assert 'ingestion.source' in result.reason
    assert node.get_parameter('ingestion.source').value == 'velocity'

    result = node.set_parameters([Parameter('ingestion.max_speed_radps', value=1e6)])[0]
    assert not result.successful
    assert result.reason
    assert node.get_parameter('ingestion.max_speed_radps').value == 400.0

    result = node.set_parameters([Parameter('wheels.names', value=['a', 'b', 'c', 'a'])])[0]
    assert not result.successful
    assert 'wheels.names' in result.reason
    assert node.validator is before, 'a refused change must leave the validator alone'

    result = node.set_parameters([Parameter('ingestion.max_speed_radps', value=600.0)])[0]
    assert result.successful, result.reason
    assert node.validator.ingestion.max_speed_radps == 600.0
    assert node.validator.counts[DropReason.TOO_FAST.value] == 1, 'counters are kept'
    h.send(10, NAMES, [500.0] * 4)
    assert h.spin_until(lambda: len(h.outputs) == 1)
    assert list(h.outputs[0].velocity) == [500.0] * 4

    result = node.set_parameters([Parameter('ingestion.source', value='position')])[0]
    assert result.successful, result.reason
    h.send(20, NAMES, [], [0.0, 0.0, 0.0, 0.0])
    h.send(30, NAMES, [], [0.1, 0.2, 0.3, 0.4])
    assert h.spin_until(lambda: len(h.outputs) == 2)
    assert list(h.outputs[1].velocity) == pytest.approx([10.0, 20.0, 30.0, 40.0], rel=1e-9)
    assert node.validator.counts == {'too_fast': 1, 'priming': 1}


def test_rate_meter_keeps_only_its_window() -> None:
    from tirefriction_ros.nodes.common import RateMeter

    meter = RateMeter(window_s=0.0)
    for _ in range(10_000):
        meter.tick()
        if meter.total % 100 == 0:
            assert meter.rate_hz > 0.0
    assert meter.total == 10_000
    # every read drops the notes that left the window: the meter does not grow
    assert len(meter._notes) <= 2
    assert RateMeter().rate_hz == 0.0
    # no message since the last read older than the window: no rate
    stopped = RateMeter(window_s=0.0)
    stopped.tick()
    assert stopped.rate_hz > 0.0
    assert stopped.rate_hz == 0.0
