"""Seeded drives for the bad-input catalogue, and how to judge the answers to them."""

from __future__ import annotations

import dataclasses
import functools
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from tirefriction_ros.core.params import EstimatorConfig
from tirefriction_ros.core.pipeline import estimate_recording
from tirefriction_ros.core.recording import VehicleRecording
from tirefriction_ros.sim.scenario import load_campaign, simulate_event

if TYPE_CHECKING:
    from tirefriction_ros.core.estimator import EventEstimate

CAMPAIGN = Path(__file__).resolve().parents[2] / 'config' / 'campaign_paper.yaml'
#: Epoch-sized stamps, as a vehicle's clock gives.
T0_NS = 1_700_000_000_000_000_000
#: Steady driving before the braking, samples (5 s at 100 Hz).
CRUISE = 500


@functools.cache
def drive(surface: int = 0) -> VehicleRecording:
    """5 s of cruising, then one seeded braking of the paper campaign (dry: 0, soapy: 18)."""
    campaign = load_campaign(CAMPAIGN)
    rec = simulate_event(campaign, campaign.events()[surface]).recording
    rng = np.random.default_rng(7)
    cruise = rec.omega_radps[0] * (1.0 + rng.normal(0.0, 2e-4, (CRUISE, 4)))
    omega = np.concatenate([cruise, rec.omega_radps])
    period = int(np.median(np.diff(rec.wheel_stamps_ns)))
    stamps = T0_NS + period * np.arange(omega.shape[0], dtype=np.int64)
    imu = np.concatenate([np.zeros(CRUISE), rec.imu_accel_mps2])
    return VehicleRecording(wheel_names=rec.wheel_names, wheel_stamps_ns=stamps,
                            omega_radps=omega, imu_stamps_ns=stamps.copy(), imu_accel_mps2=imu)


def evaluate(rec: VehicleRecording, config: EstimatorConfig | None = None) -> list[EventEstimate]:
    """Offline events of ``rec``, with every numpy floating-point warning raised as an error.

    No division by zero, overflow or invalid operation may happen anywhere in
    the estimator, whatever the input.
    """
    with np.errstate(all='raise'):
        events, _ = estimate_recording(rec, config or EstimatorConfig())
    return events


def replace(rec: VehicleRecording, **changes: object) -> VehicleRecording:
    """``rec`` with some fields replaced."""
    return dataclasses.replace(rec, **changes)  # type: ignore[arg-type]


def judge(events: list[EventEstimate], clean: list[EventEstimate]) -> tuple[str, str]:
    """The answer kind of a corrupted drive's events, against the clean drive's.

    A decided event must overlap a clean decided event and name the same
    surface: anything else is a confident decision from garbage, and fails.
    Returns ``('correct', '')`` when the decisions are those of the clean
    drive, else ``('undecided', reasons)``.
    """
    truth = [e for e in clean if e.decision.decided]
    for event in events:
        if not event.decision.decided:
            continue
        match = [c for c in truth
                 if event.t_start_ns <= c.t_end_ns and c.t_start_ns <= event.t_end_ns]
        assert match, (f'confident {event.decision.surface!r} '
                       f'(confidence {event.decision.confidence:.2f}) outside any braking')
        assert event.decision.surface == match[0].decision.surface, (
            f'{event.decision.surface!r} where the clean drive gives '
            f'{match[0].decision.surface!r}')
    decided = [e.decision.surface for e in events if e.decision.decided]
    if decided == [c.decision.surface for c in truth]:
        return 'correct', ''
    reasons = sorted({e.decision.reason for e in events if not e.decision.decided})
    return 'undecided', ', '.join(reasons) or 'no braking event found'
