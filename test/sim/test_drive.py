"""Several brakings on one timeline: `join_events`, and a drive written to a bag and read back."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from tirefriction_ros.bagio import read_recording, write_recording
from tirefriction_ros.core.recording import VehicleRecording
from tirefriction_ros.sim.drive import join_events
from tirefriction_ros.sim.errors import ScenarioError
from tirefriction_ros.sim.scenario import EventSpec, SimulatedEvent

if TYPE_CHECKING:
    from pathlib import Path

NAMES = ('wheel_fl', 'wheel_fr', 'wheel_rl', 'wheel_rr')
MS = 1_000_000


def event(index: int, surface: str, mu_max: float | None, n: int, first_ms: int = 10) -> \
        SimulatedEvent:
    """An event of ``n`` samples, 10 ms apart from ``first_ms`` on; speeds encode (index, i)."""
    stamps = (first_ms + 10 * np.arange(n)) * MS
    omega = np.tile(100.0 * index + np.arange(n)[:, None], (1, 4)).astype(np.float64)
    rec = VehicleRecording(
        wheel_names=NAMES, wheel_stamps_ns=stamps.astype(np.int64), omega_radps=omega,
        imu_stamps_ns=stamps.astype(np.int64), imu_accel_mps2=-np.full(n, float(index)),
        truth_mu_max=mu_max,
    )
    spec = EventSpec(index, surface, mu_max or 1.0, 30.0, 20.0, 2.0, seed=index)
    return SimulatedEvent(spec, rec, {'bag': spec.name, 'surface': surface, 'mu_max': mu_max})


def test_events_follow_each_other_gap_apart_with_their_truth() -> None:
    events = [event(0, 'dry', 1.0, 5), event(1, 'soapy', 0.6, 3), event(2, 'dry', 0.9, 4, 20)]
    drive = join_events(events, gap_s=0.5)
    rec = drive.recording
    # event 0: 10..50 ms; event 1 starts 0.5 s after 50 ms: 560..580; event 2: 1100..1130 ms
    expected_ms = [10, 20, 30, 40, 50, 560, 570, 580, 1100, 1110, 1120, 1130]
    assert_array_equal(rec.wheel_stamps_ns, np.array(expected_ms) * MS)
    assert_array_equal(rec.imu_stamps_ns, rec.wheel_stamps_ns)
    assert_array_equal(rec.omega_radps[:, 0], [0, 1, 2, 3, 4, 100, 101, 102, 200, 201, 202, 203])
    assert_array_equal(rec.imu_accel_mps2, [0] * 5 + [-1] * 3 + [-2] * 4)
    # the truth changes at each event's first sample and holds through it
    assert [rec.truth_at(t * MS) for t in expected_ms] == [1.0] * 5 + [0.6] * 3 + [0.9] * 4
    assert rec.truth_at(555 * MS) == 1.0 and rec.truth_mu_max == 0.9
    assert [(d['t_start'], d['t_end']) for d in drive.labels] == \
        [(0.01, 0.05), (0.56, 0.58), (1.1, 1.13)]
    assert [d['surface'] for d in drive.labels] == ['dry', 'soapy', 'dry']


def test_drive_without_truth_has_none() -> None:
    rec = join_events([event(0, 'dry', None, 3), event(1, 'soapy', None, 3)]).recording
    assert rec.truth_mu_max is None and rec.truth_series.size == 0
    assert rec.truth_at(0) is None


@pytest.mark.parametrize(('events', 'gap_s', 'match'), [
    ([], 1.0, 'at least one event'),
    ([event(0, 'dry', 1.0, 3)], -0.1, 'gap_s'),
    ([event(0, 'dry', 1.0, 3)], float('nan'), 'gap_s'),
    ([event(0, 'dry', 1.0, 3), event(1, 'dry', None, 3)], 1.0, 'every event'),
])
def test_bad_drives(events: list[SimulatedEvent], gap_s: float, match: str) -> None:
    with pytest.raises(ScenarioError, match=match):
        join_events(events, gap_s)


def test_drive_bag_keeps_the_truth_series(tmp_path: Path) -> None:
    """The truth topic of a drive holds each event's value from its first sample on."""
    drive = join_events([event(0, 'dry', 1.0, 30), event(1, 'soapy', 0.6, 30)], gap_s=0.25)
    write_recording(tmp_path / 'drive', drive.recording)
    back = read_recording(tmp_path / 'drive')
    assert_array_equal(back.wheel_stamps_ns, drive.recording.wheel_stamps_ns)
    for stamp in drive.recording.wheel_stamps_ns:
        assert back.truth_at(int(stamp)) == drive.recording.truth_at(int(stamp)), stamp
