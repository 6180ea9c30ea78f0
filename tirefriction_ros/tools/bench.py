"""`tirefriction bench`: throughput of the estimator's stages, as ratios to real time.

Each figure is measured in the same run, on the same data, and is reported
as a ratio so that a slow or busy machine shifts all of them together:

* the real-time factor of the whole offline estimator (samples processed per
  second over the 100 Hz the vehicle produces);
* the same for reading a bag, and for the simulator;
* the recursive fit against refitting the batch least squares at every new
  sample, which is what a live estimator would otherwise have to do.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from tirefriction_ros.bagio import read_recording, write_recording
from tirefriction_ros.core.params import EstimatorConfig
from tirefriction_ros.core.pipeline import estimate_recording
from tirefriction_ros.core.regression import RecursiveSlipSlope, fit_slip_slope
from tirefriction_ros.resources import default_campaign_path
from tirefriction_ros.sim.scenario import load_campaign, simulate_event

if TYPE_CHECKING:
    from collections.abc import Callable


def _best_of(repeats: int, work: Callable[[], Any]) -> float:
    """Shortest wall time of ``repeats`` runs, s: the least disturbed by other load."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        work()
        times.append(time.perf_counter() - start)
    return min(times)


def run_bench(repeats: int = 3, campaign_path: Path | None = None) -> dict[str, Any]:
    """Measure every stage; return the figures as a JSON-ready mapping."""
    campaign = load_campaign(campaign_path or default_campaign_path())
    spec = campaign.events()[0]
    config = EstimatorConfig()
    sim_s = _best_of(repeats, lambda: simulate_event(campaign, spec))
    event = simulate_event(campaign, spec)
    recording = event.recording
    samples = recording.wheel_stamps_ns.size
    data_s = recording.duration_s
    estimate_s = _best_of(repeats, lambda: estimate_recording(recording, config))
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / 'bag'
        write_recording(bag, recording)
        read_s = _best_of(repeats, lambda: read_recording(bag, config.wheels.names))
    rng = np.random.default_rng(0)
    mu = -np.linspace(0, 0.4, 100) + rng.normal(0, 0.01, 100)
    s = mu / 30.0 + rng.normal(0, 0.001, 100)

    def recursive() -> None:
        rls = RecursiveSlipSlope()
        for m, y in zip(mu, s, strict=True):
            rls.update(m, y)
            rls.estimate()

    def batch() -> None:
        for i in range(2, mu.size + 1):
            fit_slip_slope(mu[:i], s[:i])

    rls_s = _best_of(repeats, recursive)
    batch_s = _best_of(repeats, batch)
    return {
        'samples': samples,
        'recorded_s': data_s,
        'estimator_real_time_factor': data_s / estimate_s,
        'estimator_samples_per_s': samples / estimate_s,
        'bag_read_real_time_factor': data_s / read_s,
        'simulator_real_time_factor': data_s / sim_s,
        'rls_vs_batch_refit_speedup': batch_s / rls_s,
        'repeats': repeats,
    }


def format_bench(document: dict[str, Any]) -> str:
    """The figures as a two-column table."""
    rows = [
        ('one braking event', f"{document['samples']} samples, {document['recorded_s']:.2f} s"),
        ('estimator, x real time', f"{document['estimator_real_time_factor']:.1f}"),
        ('estimator, samples/s', f"{document['estimator_samples_per_s']:.0f}"),
        ('bag read, x real time', f"{document['bag_read_real_time_factor']:.1f}"),
        ('simulator, x real time', f"{document['simulator_real_time_factor']:.1f}"),
        ('RLS vs batch refit per sample, x faster',
         f"{document['rls_vs_batch_refit_speedup']:.1f}"),
    ]
    width = max(len(r[0]) for r in rows)
    return '\n'.join(f'{name.ljust(width)}  {value}' for name, value in rows)
