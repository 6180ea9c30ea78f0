"""The soak, short: two simulated minutes through the composed pipeline, nothing lost.

The full run is ``python bench/soak.py --hours 2``; its figures (RSS growth,
wall time) are in docs/RELIABILITY.md. This test checks what must hold on any
machine: no message lost, every stage's counters add up (received = accepted
+ dropped, by reason), and each live decision equals the offline one.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from rclpy.context import Context

ROOT = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location('soak', ROOT / 'bench' / 'soak.py')
assert _spec is not None and _spec.loader is not None
soak = importlib.util.module_from_spec(_spec)
sys.modules['soak'] = soak  # dataclasses look their module up
_spec.loader.exec_module(soak)


def test_two_simulated_minutes_lose_nothing_and_decide_as_offline(
        ros_context: Context) -> None:
    recording = soak.soak_stream(2.0 / 60.0, brakings=2)
    report = soak.run_soak(recording, ros_context, timeout_s=120.0)
    assert report.messages == recording.wheel_stamps_ns.size > 11_000
    assert report.published == report.messages
    assert report.lost == 0
    assert report.counters_consistent() == []
    assert report.live_events == report.offline_events >= 4
    assert report.equal_decisions == report.offline_events, report.mismatches
    for name, stage in report.stages.items():
        assert stage['defects'] == 0 and stage['restarts'] == 0, name
