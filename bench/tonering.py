"""CPU and accuracy of the tone-ring corrector, and its cost in the whole offline estimator.

The paper campaign's brakings (seed 2003) run through the corrector in
order, sharing one `RingMemory`, as `tirefriction accuracy` runs them with the
correction on. Two correctors alternate in one run:

* the shipped `ToneRingCorrector`: each braking places the remembered ring
  and tracks one position per wheel;
* its learning bank alone, on every braking (the bank of Kalman filters that
  corrected every sample before): what the tracker saves.

The first braking (nothing to remember yet, the bank in both) is left out.
Besides the CPU per four-wheel sample, each gives the corrected speeds'
relative error from the same brakings simulated with a perfect ring, while
braking.

Then the whole vectorised estimator (`estimate_recording`, as `evaluate`
runs it) on the same brakings, with the correction off and on, alternating:
what turning it on costs offline. Last, the corrector alone on the stream
that `tirefriction bench` publishes live (4000 messages at 100 Hz), from
nothing and with the rings known (learnt on another braking, as a node's
state file keeps them), alternating: its own work per message in a node.

    python bench/tonering.py [--events 8] [--repeats 3]
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from tirefriction_ros.core import tonering
from tirefriction_ros.core.params import EstimatorConfig
from tirefriction_ros.core.pipeline import estimate_recording
from tirefriction_ros.core.tonering import RingMemory, ToneRingCorrector
from tirefriction_ros.interfaces import NS_PER_S
from tirefriction_ros.sim.scenario import load_campaign, simulate_event
from tirefriction_ros.tools.bench import (
    cpu_model,
    held_out_stream,
    learnt_rings,
    rows_at,
)

if TYPE_CHECKING:
    from tirefriction_ros.core.recording import VehicleRecording

CAMPAIGN = Path(__file__).resolve().parents[1] / 'config' / 'campaign_paper.yaml'
#: Minimum wheel speed of the correction, rad/s.
MIN_SPEED_RADPS = 5.0
#: The span scored, from the end of the coast, s.
BRAKING_S = 1.5


def braking(t_s: np.ndarray, coast_s: float) -> np.ndarray:
    """The samples of the braking's first `BRAKING_S`, after the coast."""
    return (t_s >= t_s[0] + coast_s) & (t_s < t_s[0] + coast_s + BRAKING_S)


def speed_error(omega: np.ndarray, perfect: VehicleRecording, coast_s: float) -> float:
    """Mean over wheels of the relative speed error's standard deviation while braking."""
    scored = braking(perfect.wheel_stamps_ns / NS_PER_S, coast_s)
    return float(np.mean(np.std(omega[scored] / perfect.omega_radps[scored] - 1.0, axis=0)))


def run(recordings: list[tuple[VehicleRecording, VehicleRecording]], coast_s: float,
        corrector: type[ToneRingCorrector] | type[tonering._LearningBank],
        ) -> tuple[float, float]:
    """CPU seconds per sample after the first recording, and the relative speed error."""
    memory = RingMemory(50, 4)
    spent, samples, errors = 0.0, 0, []
    for i, (recording, perfect) in enumerate(recordings):
        t = recording.wheel_stamps_ns / NS_PER_S
        c = corrector(50, 4, MIN_SPEED_RADPS, memory=memory)
        start = time.process_time()
        out = np.array([c.push(tk, w) for tk, w in zip(t.tolist(), recording.omega_radps,
                                                          strict=True)])
        c.fold()
        if i:
            spent += time.process_time() - start
            samples += t.size
            errors.append(speed_error(out, perfect, coast_s))
    return spent / samples, float(np.mean(errors))


def run_estimator(recordings: list[tuple[VehicleRecording, VehicleRecording]],
                  correction: bool) -> float:
    """CPU seconds per sample of `estimate_recording`, the rings carried as in `run`."""
    config = EstimatorConfig()
    config = config.replace(observer=dataclasses.replace(config.observer,
                                                         tone_ring_correction=correction))
    memory = RingMemory(50, 4)
    spent, samples = 0.0, 0
    for i, (recording, _) in enumerate(recordings):
        start = time.process_time()
        estimate_recording(recording, config, ring_memory=memory)
        if i:
            spent += time.process_time() - start
            samples += recording.wheel_stamps_ns.size
    return spent / samples


def run_live_stream(stamps_s: list[float], rows: list[np.ndarray],
                    memory: RingMemory | None) -> float:
    """CPU seconds per message of one corrector over the live stream, from ``memory``."""
    corrector = ToneRingCorrector(50, 4, MIN_SPEED_RADPS,
                                  memory=memory.copy() if memory is not None else None)
    start = time.process_time()
    for t, omega in zip(stamps_s, rows, strict=True):
        corrector.push(t, omega)
    return (time.process_time() - start) / len(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--events', type=int, default=8)
    parser.add_argument('--repeats', type=int, default=3)
    args = parser.parse_args()
    campaign = dataclasses.replace(load_campaign(CAMPAIGN), seed=2003)
    perfect = dataclasses.replace(campaign, sensors=dataclasses.replace(campaign.sensors,
                                                                        spacing_error=0.0))
    recordings = [(simulate_event(campaign, spec).recording,
                   simulate_event(perfect, spec).recording)
                  for spec in campaign.events()[:args.events]]
    shipped, bank = [], []
    for _ in range(args.repeats):
        shipped.append(run(recordings, campaign.coast_s, ToneRingCorrector))
        bank.append(run(recordings, campaign.coast_s, tonering._LearningBank))
    off, on = [], []
    for _ in range(args.repeats):
        off.append(run_estimator(recordings, False))
        on.append(run_estimator(recordings, True))
    a, b = min(s[0] for s in shipped), min(s[0] for s in bank)
    print(f'machine: {cpu_model()}; {args.events} brakings in order, best of {args.repeats}')
    print('corrector alone               ms per 4-wheel sample   relative speed error')
    print(f'  shipped (placed, tracked)   {1e3 * a:>10.3f}             {shipped[0][1]:.2e}')
    print(f'  learning bank throughout    {1e3 * b:>10.3f}             {bank[0][1]:.2e}')
    raw = np.mean([speed_error(r.omega_radps, p, campaign.coast_s) for r, p in recordings[1:]])
    print(f'  uncorrected                                          {raw:.2e}')
    print('estimate_recording, ms per sample')
    print(f'  correction off              {1e3 * min(off):>10.3f}')
    print(f'  correction on               {1e3 * min(on):>10.3f}')
    print(f'ratio bank / shipped: {b / a:.2f}; estimator on / off: {min(on) / min(off):.1f}')
    # the paper campaign of seed 2003 is the one the bench streams
    _, speeds = held_out_stream(campaign, 2)
    stream = list(rows_at(speeds, campaign.sensors.sample_rate_hz, 100.0, 4000))
    stamps = (1.7e9 + np.arange(len(stream)) / 100.0).tolist()
    rings = learnt_rings([simulate_event(campaign, campaign.events()[-1])])
    afresh, known = [], []
    for _ in range(args.repeats):
        afresh.append(run_live_stream(stamps, stream, None))
        known.append(run_live_stream(stamps, stream, rings))
    print(f'the live stream (bench, 100 Hz), us per message: from nothing '
          f'{1e6 * min(afresh):.1f}, the rings known {1e6 * min(known):.1f}')


if __name__ == '__main__':
    main()
