"""Several simulated brakings on one timeline: a drive whose road can change between them.

`join_events` puts the events of a campaign one after another, as
``vehicle_sim_node`` plays them live: each event's stamps are offset so that
it starts ``gap_s`` after the previous one ended. The drive's true mu_max is a
series that changes at the start of each event, so a campaign whose surfaces
are listed dry, soapy, dry is a drive from dry road onto soapy road and back.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from tirefriction_ros.core.recording import VehicleRecording
from tirefriction_ros.interfaces import NS_PER_S
from tirefriction_ros.sim.errors import ScenarioError

if TYPE_CHECKING:
    from collections.abc import Sequence

    from tirefriction_ros.sim.scenario import SimulatedEvent



@dataclass(frozen=True)
class Drive:
    """Simulated events joined into one recording.

    Attributes
    ----------
    recording : VehicleRecording
        Every event's samples, offset onto one timeline; ``truth_series``
        holds each event's true mu_max from its first wheel stamp on, or is
        empty when the events carry no truth.
    labels : list of dict
        Each event's label with ``t_start`` and ``t_end``, the drive's stamps
        of its first and last wheel sample, s.
    """

    recording: VehicleRecording
    labels: list[dict[str, Any]]


def join_events(events: Sequence[SimulatedEvent], gap_s: float = 1.0) -> Drive:
    r"""Join simulated events into one drive, each ``gap_s`` after the last.

    Parameters
    ----------
    events : sequence of SimulatedEvent
        In driving order; all with the same wheels.
    gap_s : float, optional
        Time from one event's last wheel sample to the next event's start
        (its stamp 0), s; default 1.0, as ``vehicle_sim_node`` plays events.

    Returns
    -------
    Drive
        The joined recording and the labels.

    Raises
    ------
    ScenarioError
        If ``events`` is empty, their wheels differ, some but not all carry
        the truth, or ``gap_s`` is negative or not finite.

    Notes
    -----
    Event :math:`j` is offset by
    :math:`o_j = o_{j-1} + t^{last}_{j-1} + \mathrm{gap}` with :math:`o_0 = 0`,
    where :math:`t^{last}` is an event's last wheel stamp.
    """
    if not events:
        msg = 'a drive needs at least one event, got none'
        raise ScenarioError(msg)
    if not (math.isfinite(gap_s) and gap_s >= 0):
        msg = f'gap_s must be a finite number >= 0, got {gap_s!r}'
        raise ScenarioError(msg)
    names = events[0].recording.wheel_names
    if any(e.recording.wheel_names != names for e in events):
        msg = f'the events of a drive must have the same wheels, not {names!r} and others'
        raise ScenarioError(msg)
    truths = [e.recording.truth_mu_max for e in events]
    with_truth = [t is not None for t in truths]
    if any(with_truth) and not all(with_truth):
        msg = 'either every event of a drive carries the truth or none does'
        raise ScenarioError(msg)

    gap_ns = round(gap_s * NS_PER_S)
    offset_ns = 0
    wheel_stamps, omega, imu_stamps, imu_accel, truth_stamps = [], [], [], [], []
    labels: list[dict[str, Any]] = []
    for event in events:
        rec = event.recording
        wheel_stamps.append(rec.wheel_stamps_ns + offset_ns)
        omega.append(rec.omega_radps)
        imu_stamps.append(rec.imu_stamps_ns + offset_ns)
        imu_accel.append(rec.imu_accel_mps2)
        truth_stamps.append(int(wheel_stamps[-1][0]))
        labels.append({
            **event.label,
            't_start': int(wheel_stamps[-1][0]) / NS_PER_S,
            't_end': int(wheel_stamps[-1][-1]) / NS_PER_S,
        })
        # the next event starts gap_s after this one's last sample
        offset_ns = int(wheel_stamps[-1][-1]) + gap_ns
    truth = [float(t) for t in truths if t is not None]
    recording = VehicleRecording(
        wheel_names=names,
        wheel_stamps_ns=np.concatenate(wheel_stamps),
        omega_radps=np.concatenate(omega),
        imu_stamps_ns=np.concatenate(imu_stamps),
        imu_accel_mps2=np.concatenate(imu_accel),
        truth_mu_max=truth[-1] if truth else None,
        truth_stamps_ns=np.array(truth_stamps if truth else [], dtype=np.int64),
        truth_series=np.array(truth, dtype=np.float64),
    )
    return Drive(recording, labels)
