"""Tone-ring tooth-spacing errors, learnt and cancelled online."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from tirefriction_ros.core import tonering
from tirefriction_ros.core.params import EstimatorConfig
from tirefriction_ros.core.pipeline import estimate_recording, estimate_streaming
from tirefriction_ros.core.tonering import RingMemory, RingStateError, ToneRingCorrector
from tirefriction_ros.sim.scenario import load_campaign, simulate_event
from tirefriction_ros.sim.sensors import ToothWheel, abs_wheel_speed, edge_times

CONFIG = Path(__file__).resolve().parents[2] / 'config'
TONE_RING = CONFIG / 'campaign_tone_ring.yaml'


def ring_speeds(spacing_error: float, start_rad: float = 0.37, ring_seed: int = 0,
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """ABS speeds of a wheel rolling at 20 m/s for 2 s, then braking at 5 m/s^2."""
    ring = ToothWheel.random(50, spacing_error, np.random.default_rng(ring_seed))
    t = np.arange(0.0, 4.0, 1e-4)
    omega = np.where(t < 2.0, 20.0, 20.0 - 5.0 * (t - 2.0)) / 0.31
    angle = np.cumsum(omega) * 1e-4 + start_rad
    samples = np.arange(0.01, 4.0, 0.01)
    measured = abs_wheel_speed(edge_times(t, angle, ring, 1e-6), samples, ring.pitch_rad)
    return samples, measured, np.interp(samples, t, omega)


def aligned_residual(learnt: np.ndarray, true: np.ndarray) -> float:
    """Std of learnt minus true edge errors over the true std, at the best renaming of teeth."""
    true = true - true.mean()
    shift = max(range(true.size), key=lambda s: float(np.dot(np.roll(learnt, s), true)))
    return float(np.std(np.roll(learnt, shift) - true) / np.std(true))


# measured std ratios corrected / raw (rolling 1-2 s, braking 2-3 s): 0.13, 0.43 at 0.5%;
# 0.11, 0.08 at 1%; 0.40, 0.26 at 3%. The learning bank hands the wheel to the tracker as
# the braking starts; at 0.5% its first quarter second is corrected least well (0.56).
# (The bank throughout: 0.13, 0.16; 0.11, 0.10; 0.40, 0.21.)
@pytest.mark.parametrize(('spacing_error', 'rolling', 'braking'),
                         [(0.005, 0.4, 0.45), (0.01, 0.4, 0.4), (0.03, 0.8, 0.95)])
def test_the_speed_error_of_a_tone_ring_shrinks_once_learnt(
        spacing_error: float, rolling: float, braking: float) -> None:
    samples, measured, truth = ring_speeds(spacing_error)
    corrector = ToneRingCorrector(50, 1, 5.0)
    corrected = np.array([corrector.push(t, np.array([w]))[0]
                          for t, w in zip(samples, measured, strict=True)])
    raw_error = measured / truth - 1.0
    error = corrected / truth - 1.0

    def ratio(part: slice) -> float:
        return float(np.std(error[part]) / np.std(raw_error[part]))

    assert ratio(slice(100, 200)) < rolling
    assert ratio(slice(200, 300)) < braking
    assert ratio(slice(0, 20)) > 0.75, 'not yet learnt'
    assert corrector.updates > 0


@pytest.mark.parametrize('spacing_error', [0.005, 0.01])
def test_the_learnt_errors_approach_the_ring(spacing_error: float) -> None:
    # the ring's angle at the start (0.37 rad) is not told: only its own errors reveal it
    ring = ToothWheel.random(50, spacing_error, np.random.default_rng(0))
    samples, measured, _ = ring_speeds(spacing_error)
    corrector = ToneRingCorrector(50, 1, 5.0)
    assert aligned_residual(corrector.errors[0] + 1e-12, ring.spacing_error_rad) > 0.99
    for t, w in zip(samples[:200], measured[:200], strict=True):  # two seconds rolling
        corrector.push(t, np.array([w]))
    # measured: 0.12 and 0.09 of the ring's own spread (0.32 and 0.27 before)
    assert aligned_residual(corrector.errors[0], ring.spacing_error_rad) < 0.45


@pytest.mark.parametrize('name', ['paper', 'suv'])
def test_the_coast_of_one_braking_teaches_the_rings(name: str) -> None:
    campaign = load_campaign(CONFIG / f'campaign_{name}.yaml')
    recording = simulate_event(campaign, campaign.events()[0]).recording
    t = recording.wheel_stamps_ns / 1e9
    coast = t < t[0] + campaign.coast_s
    corrector = ToneRingCorrector(50, 4, 2.0 / campaign.vehicle.wheel_radius_m)
    corrected = np.array([corrector.push(tk, w)
                          for tk, w in zip(t[coast], recording.omega_radps[coast], strict=True)])
    residual = [aligned_residual(corrector.errors[i], ring.spacing_error_rad)
                for i, ring in enumerate(campaign.tone_rings())]
    # measured: paper 0.31 0.08 0.29 0.09, suv 0.03 0.03 0.20 0.25
    assert np.median(residual) < 0.4, residual
    assert max(residual) < 0.6, residual
    # the speed noise sample to sample (second differences) in the second half of the coast
    late = t[coast] > t[0] + 0.5
    raw = recording.omega_radps[coast][late]
    ratio = (np.std(np.diff(corrected[late], 2, axis=0), axis=0)
             / np.std(np.diff(raw, 2, axis=0), axis=0))
    # measured: paper 0.61 0.35 0.51 0.34, suv 0.12 0.29 0.26 0.35
    assert np.mean(ratio) < 0.7, ratio


def test_a_gap_forgets_the_phase() -> None:
    samples, measured, _ = ring_speeds(0.03)
    corrector = ToneRingCorrector(50, 1, 5.0)
    for t, w in zip(samples[:150], measured[:150], strict=True):
        corrector.push(t, np.array([w]))
    assert np.any(corrector.errors != 0.0)
    corrector.reset()
    assert np.all(corrector.errors == 0.0)
    np.testing.assert_array_equal(corrector.push(9.0, np.array([60.0])), [60.0])


def test_slip_noise_and_k_std_shrink_on_the_tone_ring_campaign() -> None:
    campaign = load_campaign(TONE_RING)
    # the 21-sample differentiator passes the ring's noise; the shipped 41-sample one
    # smooths it away by itself (mean k_std 1.26 off, 1.30 on)
    off = EstimatorConfig()
    off = off.replace(observer=dataclasses.replace(off.observer, derivative_window=21,
                                                   tone_ring_correction=False))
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
    # measured on these four brakings: mean k_std 8.34 -> 2.40, slip noise 4.8e-3 -> 1.8e-3
    # (counted from the integrated speed: 8.34 -> 2.85, 4.8e-3 -> 2.6e-3; the NLMS corrector
    # before: 8.77 -> 6.40 and 4.8e-3 -> 3.6e-3)
    assert np.mean(k_std['on']) < 0.5 * np.mean(k_std['off']), k_std
    assert np.mean(noise['on']) < 0.7 * np.mean(noise['off']), noise


def learn(corrector: ToneRingCorrector, samples: np.ndarray, measured: np.ndarray) -> np.ndarray:
    """Push the samples of one wheel; return the corrected speeds."""
    return np.array([corrector.push(t, np.array([w]))[0]
                     for t, w in zip(samples, measured, strict=True)])


def test_a_remembered_ring_is_placed_again_after_a_restart() -> None:
    ring = ToothWheel.random(50, 0.005, np.random.default_rng(0))
    memory = RingMemory(50, 1)
    first = ToneRingCorrector(50, 1, 5.0, memory=memory)
    learn(first, *ring_speeds(0.005)[:2])
    assert not memory.known[0]
    first.fold()
    assert memory.known[0], 'nothing folded into the memory'
    # the ring learnt over 2 s of rolling, in the memory's numbering (measured: 0.13)
    assert aligned_residual(memory.errors_rad[0], ring.spacing_error_rad) < 0.3
    # the same ring at another angle, 13 teeth and a bit further: only 0.4 s of rolling
    samples, measured, _ = ring_speeds(0.005, start_rad=0.37 + 13.4 * ring.pitch_rad)
    told = ToneRingCorrector(50, 1, 5.0, memory=memory.copy())
    fresh = ToneRingCorrector(50, 1, 5.0)
    learn(told, samples[:40], measured[:40])
    learn(fresh, samples[:40], measured[:40])
    assert told.memory.matches[0] >= 1
    # measured: 0.13 with the memory, 0.66 without
    assert aligned_residual(told.errors[0], ring.spacing_error_rad) < 0.3
    assert aligned_residual(fresh.errors[0], ring.spacing_error_rad) > 0.45
    # placed, the wheel is tracked at one position; without the memory, the bank still
    # learns it
    assert told.tracking.tolist() == [True]
    assert fresh.tracking.tolist() == [False]
    # the speed error while braking (measured: 0.25 of the raw error)
    corrected = learn(told, samples[40:], measured[40:])
    _, _, truth = ring_speeds(0.005, start_rad=0.37 + 13.4 * ring.pitch_rad)
    raw_error = measured[200:300] / truth[200:300] - 1.0
    assert np.std(corrected[160:260] / truth[200:300] - 1.0) < 0.35 * np.std(raw_error)
    # a gap loses the angle: the ring is placed again
    told.reset()
    assert told.tracking.tolist() == [False]


def test_the_memory_of_another_ring_is_never_placed_and_is_replaced() -> None:
    memory = RingMemory(50, 1)
    other = ToneRingCorrector(50, 1, 5.0, memory=memory)
    learn(other, *ring_speeds(0.005, ring_seed=1)[:2])
    other.fold()
    assert memory.known[0]
    samples, measured, truth = ring_speeds(0.005)
    told = ToneRingCorrector(50, 1, 5.0, memory=memory)
    corrected = learn(told, samples, measured)
    assert memory.matches[0] == 0
    # while no rotation of the memory fits, the speeds go uncorrected; then the ring is
    # learnt afresh, as well as without the memory (measured, braking: 0.41 of the raw
    # error, and 0.43 without)
    np.testing.assert_array_equal(corrected[:tonering.ACQUIRE_FREE],
                                  measured[:tonering.ACQUIRE_FREE])
    fresh = learn(ToneRingCorrector(50, 1, 5.0), samples, measured)
    raw_error = np.std(measured[200:300] / truth[200:300] - 1.0)
    assert np.std(corrected[200:300] / truth[200:300] - 1.0) < 0.6 * raw_error
    assert np.std(fresh[200:300] / truth[200:300] - 1.0) < 0.6 * raw_error
    # and it takes the memory's place (measured: 0.34 of the ring's own spread)
    told.fold()
    ring = ToothWheel.random(50, 0.005, np.random.default_rng(0))
    assert aligned_residual(memory.errors_rad[0], ring.spacing_error_rad) < 0.5


def test_the_ring_memory_carries_alike_through_batch_and_stream() -> None:
    campaign = load_campaign(TONE_RING)
    config = EstimatorConfig()
    config = config.replace(observer=dataclasses.replace(config.observer,
                                                         tone_ring_correction=True))
    batch, stream = RingMemory(50, 4), RingMemory(50, 4)
    for spec in campaign.events()[:3]:
        recording = simulate_event(campaign, spec).recording
        events, _ = estimate_recording(recording, config, ring_memory=batch)
        streamed, _ = estimate_streaming(recording, config, ring_memory=stream)
        assert [e.curve.fit_at(0.3).k for e in events if e.demand >= 0.3] == [
            e.curve.fit_at(0.3).k for e in streamed if e.demand >= 0.3]
    np.testing.assert_array_equal(batch.errors_rad, stream.errors_rad)
    np.testing.assert_array_equal(batch.folds, stream.folds)
    assert np.all(batch.folds >= 3)
    assert np.all(batch.matches >= 1), batch.matches


def test_a_ring_memory_survives_its_state_document() -> None:
    memory = RingMemory(50, 2)
    first = ToneRingCorrector(50, 1, 5.0)
    learn(first, *ring_speeds(0.005)[:2])
    first.fold()
    memory.errors_rad[1] = first.memory.errors_rad[0]
    memory.variance_rad2[1] = first.memory.variance_rad2[0]
    memory.known[1] = True
    memory.folds[1] = 3
    state = json.loads(json.dumps(memory.to_state()))
    back = RingMemory.from_state(state, 50, 2)
    np.testing.assert_array_equal(back.errors_rad, memory.errors_rad)
    np.testing.assert_array_equal(back.variance_rad2, memory.variance_rad2)
    assert back.known.tolist() == [False, True] and back.folds.tolist() == [0, 3]
    with pytest.raises(RingStateError, match='expected 4 of 50'):
        RingMemory.from_state(state, 50, 4)
    state['variance_rad2'][1][7] = -1.0
    with pytest.raises(RingStateError, match='wheel 1'):
        RingMemory.from_state(state, 50, 2)
    with pytest.raises(RingStateError, match='malformed'):
        RingMemory.from_state({'teeth': 50, 'wheels': 2}, 50, 2)


def test_a_burst_of_samples_does_not_make_every_later_one_look_lost() -> None:
    # a remembered ring, then a stream whose second sample came 2 ms after the first: the
    # usual period is the median of the recent ones, so the later periods lost nothing and
    # the ring is placed and corrected as on a regular stream
    memory = RingMemory(50, 1)
    first = ToneRingCorrector(50, 1, 5.0, memory=memory)
    learn(first, *ring_speeds(0.005)[:2])
    first.fold()
    samples, measured, truth = ring_speeds(0.005)
    regular = learn(ToneRingCorrector(50, 1, 5.0, memory=memory.copy()), samples, measured)
    burst = ToneRingCorrector(50, 1, 5.0, memory=memory)
    corrected = learn(burst, np.concatenate([[samples[0] - 0.002], samples]),
                      np.concatenate([[measured[0]], measured]))[1:]
    assert memory.matches[0] == 1 and burst.tracking.tolist() == [True]

    def ratio(speeds: np.ndarray, part: slice) -> float:
        return float(np.std(speeds[part] / truth[part] - 1.0)
                     / np.std(measured[part] / truth[part] - 1.0))

    # measured: 0.06 of the raw error rolling, 0.52 braking, as the regular stream
    assert ratio(corrected, slice(100, 200)) < 0.2
    assert ratio(corrected, slice(200, 300)) < 1.05 * ratio(regular, slice(200, 300))


@pytest.mark.parametrize('lost', [True, False])
def test_a_ring_is_placed_again_after_a_lock(lost: bool) -> None:
    # rolling at 20 m/s, a lock at 2 m/s (too slow to count two edges in a period), rolling
    # again, the first sample after the lock lost or not. Spread in time at the lock's
    # speed, the positions would span ten pitches at 20 m/s; a lost sample, counted by the
    # timing alone, carried that into their numbering, so that several rotations of the
    # memory fitted alike and the ring was learnt afresh. They are spread at the first
    # sample that counts again.
    ring = ToothWheel.random(50, 0.005, np.random.default_rng(0))
    t = np.arange(0.0, 4.0, 1e-4)
    omega = np.where((t >= 2.0) & (t < 2.2), 2.0, 20.0) / 0.31
    angle = np.cumsum(omega) * 1e-4 + 0.37
    samples = np.arange(0.01, 4.0, 0.01)
    if lost:
        samples = samples[np.abs(samples - 2.21) > 1e-6]
    measured = abs_wheel_speed(edge_times(t, angle, ring, 1e-6), samples, ring.pitch_rad)
    memory = RingMemory(50, 1)
    first = ToneRingCorrector(50, 1, 5.0, memory=memory)
    learn(first, *ring_speeds(0.005)[:2])
    first.fold()
    corrector = ToneRingCorrector(50, 1, 5.0, memory=memory)
    lock = int(np.searchsorted(samples, 2.0))
    learn(corrector, samples[:lock], measured[:lock])
    assert corrector.tracking.tolist() == [True] and memory.matches[0] == 1
    later = int(np.searchsorted(samples, 2.8))
    learn(corrector, samples[lock:later], measured[lock:later])
    # placed again from the memory, not learnt afresh
    assert memory.matches[0] == 2, memory.matches
    assert corrector.tracking.tolist() == [True]
    assert corrector._bank is None


def test_the_sample_clock_follows_the_sensor_not_the_stamps() -> None:
    rng = np.random.default_rng(1)
    true = 0.01 * np.arange(300) + 1e-4 * np.arange(300) / 300  # the sensor's clock drifts
    stamps = true + rng.uniform(-1e-3, 1e-3, true.size)
    stamps[150] = stamps[149] + 0.002  # a burst
    stamps = np.delete(stamps, 200)  # a lost sample
    true = np.delete(true, 200)
    clock = tonering._SampleClock()
    times = np.array([clock.time(t) for t in stamps])
    steps = np.round(np.diff(times) / 0.01)
    assert steps[199] == 2 and np.all(np.delete(steps[30:], [119, 120, 169]) == 1)
    assert times[150] == stamps[150]
    # once locked, the periods are the sensor's to within 0.05 ms, against 0.8 ms stamped
    periods = np.diff(times)[60:]
    kept = np.abs(periods - 0.01) < 0.003
    assert np.std(periods[kept]) < 5e-5 < 8e-4 < np.std(np.diff(stamps)[60:][kept])
    # the sensor's rate halves: the period is found again
    later = stamps[-1] + 0.02 * np.arange(1, 60)
    times = [clock.time(t) for t in later]
    assert np.allclose(np.diff(times)[-20:], 0.02)


def test_stamps_that_jitter_about_the_sample_times_are_corrected_nearly_as_regular_ones(
) -> None:
    # a remembered ring, then the same stream stamped on receipt, each stamp up to 1 ms off
    # its sample's time (the speeds are the sensor's, over its own period)
    memory = RingMemory(50, 1)
    first = ToneRingCorrector(50, 1, 5.0, memory=memory)
    learn(first, *ring_speeds(0.005)[:2])
    first.fold()
    samples, measured, truth = ring_speeds(0.005)

    def ratio(speeds: np.ndarray, part: slice) -> float:
        return float(np.std(speeds[part] / truth[part] - 1.0)
                     / np.std(measured[part] / truth[part] - 1.0))

    ratios = []
    for seed in range(3, 8):
        stamps = samples + np.random.default_rng(seed).uniform(-1e-3, 1e-3, samples.size)
        corrected = learn(ToneRingCorrector(50, 1, 5.0, memory=memory.copy()), stamps,
                          measured)
        ratios.append((ratio(corrected, slice(100, 200)), ratio(corrected, slice(200, 300))))
    rolling, braking = np.mean(ratios, axis=0)
    # measured: 0.36 rolling and 0.48 braking (0.06 and 0.52 on the sample times; 0.63 and
    # 0.64 when the stamps were taken for the sample times)
    assert rolling < 0.45 and braking < 0.55, ratios


def test_wheels_solved_in_one_stack_are_solved_as_each_alone() -> None:
    rng = np.random.default_rng(11)
    pitch = 2 * np.pi / 50

    def window(rows: int) -> list[tuple[float, float, float, int, int]]:
        """Samples of a ring of its own, rolling at a speed that rises in time."""
        ring = rng.normal(0.0, 0.01 * pitch, 50)
        t = 0.01 * np.arange(rows)
        n = rng.integers(4, 7, rows)
        last = rng.integers(0, 50, rows)
        first = (last - n) % 50
        c = (60.0 + 5.0 * t) / (n * pitch)
        raw = 60.0 + 5.0 * t - c * (ring[last] - ring[first])
        return [(float(a), float(b), float(k), int(li), int(fi))
                for a, b, k, li, fi in zip(t, raw, c, last, first, strict=True)]

    stacked = ToneRingCorrector(50, 3, 5.0)
    alone = ToneRingCorrector(50, 3, 5.0)
    for c in (stacked, alone):
        for w in range(3):
            c._restart(w, 60.0)
    # two windows of 40 samples and one of 35: the stack holds two counts of rows
    windows = [window(40), window(35), window(40)]
    stacked._add([2, 0, 1], [windows[2], windows[0], windows[1]])
    for w in range(3):
        alone._add([w], [windows[w]])
    for w in range(3):
        assert np.allclose(stacked._e[w], alone._e[w], rtol=1e-12, atol=1e-15), w
        assert np.allclose(stacked._v[w], alone._v[w], rtol=1e-12, atol=1e-18), w
        assert np.allclose(stacked._info[w], alone._info[w], rtol=1e-12), w
    # and each wheel learnt from its own window: the solutions differ
    assert not np.allclose(stacked._e[0], stacked._e[1])


def test_the_learning_bank_pruned_early_corrects_as_the_whole_bank(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """The bank keeps its best filters once the best has learnt `PRUNE_SAMPLES` samples.

    Those filters run on as they would have, so the corrected speeds equal the whole
    bank's to the bit while the best filter stays among them (here to the end).
    """
    samples, measured, _ = ring_speeds(0.01)
    prune_samples = tonering.PRUNE_SAMPLES
    pruned = tonering._LearningBank(50, 1, 5.0)
    out_pruned, phases = [], []
    for t, w in zip(samples, measured, strict=True):
        out_pruned.append(pruned.push(t, np.array([w]))[0])
        phases.append(pruned.phases)
    monkeypatch.setattr(tonering, 'PRUNE_SAMPLES', 10**9)
    whole = tonering._LearningBank(50, 1, 5.0)
    out_whole, whole_phases = [], []
    for t, w in zip(samples, measured, strict=True):
        out_whole.append(whole.push(t, np.array([w]))[0])
        whole_phases.append(whole.phases)
    pruned_at = phases.index(tonering.SETTLED_PHASES)
    settled_at = whole_phases.index(tonering.SETTLED_PHASES)
    # learnt from the first counted sample on: pruned early, long before the bank settles
    assert pruned_at <= prune_samples + 2 < settled_at
    assert np.array_equal(out_pruned, out_whole)
