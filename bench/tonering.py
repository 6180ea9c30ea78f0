"""CPU of the tone-ring corrector: per four-wheel sample, and in the whole offline estimator.

The paper campaign's brakings (seed 2003) run through `correct_speeds` in
order, sharing one `RingMemory`, as `tirefriction accuracy` runs them with the
correction on. Each wheel's bank either keeps all its phases throughout, or
keeps only its `SETTLED_PHASES` best once settled (the shipped behaviour).
The two alternate in one run, and the first braking (nothing to remember
yet) is left out of the timing.

Then the whole vectorised estimator (`estimate_recording`, as `evaluate`
runs it) on the same brakings, with the correction off and on, alternating:
what turning it on costs offline.

    python bench/tonering.py [--events 8] [--repeats 3]
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np

from tirefriction_ros.core import tonering
from tirefriction_ros.core.params import EstimatorConfig
from tirefriction_ros.core.pipeline import estimate_recording
from tirefriction_ros.core.tonering import RingMemory, correct_speeds
from tirefriction_ros.interfaces import NS_PER_S
from tirefriction_ros.sim.scenario import load_campaign, simulate_event
from tirefriction_ros.tools.bench import cpu_model

CAMPAIGN = Path(__file__).resolve().parents[1] / 'config' / 'campaign_paper.yaml'


def run(recordings: list, settled_phases: int) -> tuple[float, int]:
    """CPU seconds per sample after the first recording, and the wheels' matches."""
    tonering.SETTLED_PHASES = settled_phases
    memory = RingMemory(50, 4)
    spent, samples = 0.0, 0
    for i, recording in enumerate(recordings):
        t = recording.wheel_stamps_ns / NS_PER_S
        start = time.process_time()
        correct_speeds(t, recording.omega_radps, np.zeros(t.size, np.intp), 50, 5.0, memory)
        if i:
            spent += time.process_time() - start
            samples += t.size
    return spent / samples, int(memory.matches.sum())


def run_estimator(recordings: list, correction: bool) -> float:
    """CPU seconds per sample of `estimate_recording`, the rings carried as in `run`."""
    config = EstimatorConfig()
    config = config.replace(observer=dataclasses.replace(config.observer,
                                                         tone_ring_correction=correction))
    memory = RingMemory(50, 4)
    spent, samples = 0.0, 0
    for i, recording in enumerate(recordings):
        start = time.process_time()
        estimate_recording(recording, config, ring_memory=memory)
        if i:
            spent += time.process_time() - start
            samples += recording.wheel_stamps_ns.size
    return spent / samples


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--events', type=int, default=8)
    parser.add_argument('--repeats', type=int, default=3)
    args = parser.parse_args()
    campaign = dataclasses.replace(load_campaign(CAMPAIGN), seed=2003)
    recordings = [simulate_event(campaign, spec).recording
                  for spec in campaign.events()[:args.events]]
    shipped = tonering.SETTLED_PHASES
    full, settled = [], []
    for _ in range(args.repeats):
        full.append(run(recordings, tonering.PHASES)[0])
        settled.append(run(recordings, shipped)[0])
    tonering.SETTLED_PHASES = shipped
    off, on = [], []
    for _ in range(args.repeats):
        off.append(run_estimator(recordings, False))
        on.append(run_estimator(recordings, True))
    a, b = min(full), min(settled)
    print(f'machine: {cpu_model()}; {args.events} brakings in order, best of {args.repeats}')
    rows = [('corrector alone, ms per 4-wheel sample', None),
            (f'full bank ({tonering.PHASES} phases throughout)', a),
            (f'settled bank ({shipped} phases once settled)', b),
            ('estimate_recording, ms per sample', None),
            ('correction off', min(off)),
            ('correction on', min(on))]
    for name, value in rows:
        print(name if value is None else f'  {name:<40} {1e3 * value:.3f}')
    print(f'ratio full / settled: {a / b:.2f}; estimator on / off: {min(on) / min(off):.1f}')


if __name__ == '__main__':
    main()
