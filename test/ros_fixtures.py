"""What every test that spins rclpy nodes in its own process shares.

`test/conftest.py` registers `ros_context` for the whole suite; tests import
`spin_until` from here.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import pytest
import rclpy

if TYPE_CHECKING:
    from collections.abc import Callable, Iterator

    from rclpy.context import Context
    from rclpy.executors import Executor


@pytest.fixture
def ros_context() -> Iterator[Context]:
    """An initialised rclpy context, shut down after the test."""
    context = rclpy.context.Context()
    rclpy.init(context=context)
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)


def spin_until(
    executor: Executor, condition: Callable[[], bool], timeout_s: float = 10.0
) -> bool:
    """Spin ``executor`` until ``condition()`` holds or the timeout passes."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if condition():
            return True
        executor.spin_once(timeout_sec=0.02)
    return condition()
