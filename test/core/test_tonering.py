"""Tone-ring tooth-spacing errors, learnt and cancelled online."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from tirefriction_ros.core.params import EstimatorConfig
from tirefriction_ros.core.pipeline import estimate_recording
from tirefriction_ros.core.tonering import ToneRingCorrector
from tirefriction_ros.sim.scenario import load_campaign, simulate_event
from tirefriction_ros.sim.sensors import ToothWheel, abs_wheel_speed, edge_times

TONE_RING = Path(__file__).resolve().parents[2] / 'config' / 'campaign_tone_ring.yaml'


def ring_speeds(spacing_error: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """ABS speeds of a wheel rolling at 20 m/s for 2 s, then braking at 5 m/s^2."""
    ring = ToothWheel.random(50, spacing_error, np.random.default_rng(0))
    t = np.arange(0.0, 4.0, 1e-4)
    omega = np.where(t < 2.0, 20.0, 20.0 - 5.0 * (t - 2.0)) / 0.31
    angle = np.cumsum(omega) * 1e-4 + 0.37
    samples = np.arange(0.01, 4.0, 0.01)
    measured = abs_wheel_speed(edge_times(t, angle, ring, 1e-6), samples, ring.pitch_rad)
    return samples, measured, np.interp(samples, t, omega)


@pytest.mark.parametrize('spacing_error', [0.005, 0.03])
def test_the_speed_error_of_a_tone_ring_shrinks_once_learnt(spacing_error: float) -> None:
    samples, measured, truth = ring_speeds(spacing_error)
    corrector = ToneRingCorrector(50, 1, 21, 0.5, 5.0)
    corrected = np.array([corrector.push(t, np.array([w]))[0]
                          for t, w in zip(samples, measured, strict=True)])
    raw_error = measured / truth - 1.0
    error = corrected / truth - 1.0
    late = slice(100, 300)  # after one second of learning: rolling, then braking
    # measured: 0.0013 -> 0.0007 and 0.0080 -> 0.0048 while rolling
    assert np.std(error[late]) < 0.75 * np.std(raw_error[late])
    assert np.std(error[:20]) == pytest.approx(np.std(raw_error[:20]), rel=0.2), 'not yet learnt'
    assert corrector.updates > 0


def test_a_gap_forgets_the_phase() -> None:
    samples, measured, _ = ring_speeds(0.03)
    corrector = ToneRingCorrector(50, 1, 21, 0.5, 5.0)
    for t, w in zip(samples[:150], measured[:150], strict=True):
        corrector.push(t, np.array([w]))
    assert np.any(corrector.errors != 0.0)
    corrector.reset()
    assert np.all(corrector.errors == 0.0)
    np.testing.assert_array_equal(corrector.push(9.0, np.array([60.0])), [60.0])


def test_slip_noise_and_k_std_shrink_on_the_tone_ring_campaign() -> None:
    campaign = load_campaign(TONE_RING)
    off = EstimatorConfig()
    on = off.replace(observer=dataclasses.replace(off.observer, tone_ring_correction=True))
    k_std = {'off': [], 'on': []}
    noise = {'off': [], 'on': []}
    for spec in campaign.events()[::7]:
        recording = simulate_event(campaign, spec).recording
        for name, config in (('off', off), ('on', on)):
            events, points = estimate_recording(recording, config, keep_points=True)
            event = max(events, key=lambda e: e.demand)
            k_std[name].append(event.k_std)
            # the braked wheel's slip while braking lightly, sample to sample
            slip = np.array([p.slip[0] for p in points if event.t_start_ns <= p.stamp_ns
                             <= event.t_end_ns and abs(p.mu[0]) < 0.3])
            noise[name].append(np.std(np.diff(slip)))
    assert len(k_std['on']) == 4
    # measured on these four brakings: mean k_std 8.77 -> 6.40, slip noise 4.8e-3 -> 3.6e-3
    assert np.mean(k_std['on']) < 0.95 * np.mean(k_std['off']), k_std
    assert np.mean(noise['on']) < 0.9 * np.mean(noise['off']), noise
