"""`tirefriction bench --quick`: the document's structure, every figure finite and positive.

No figure is held to a threshold: the machine that runs the tests is shared
and its speed unknown. The bench itself compares layouts side by side.
"""

from __future__ import annotations

import json
import math
from typing import TYPE_CHECKING, Any

import numpy as np

from tirefriction_ros.cli import main
from tirefriction_ros.tools.bench import completion_latency, decision_latency, rows_at

if TYPE_CHECKING:
    from pathlib import Path


def positive(value: Any, what: str) -> None:
    assert isinstance(value, (int, float)) and math.isfinite(value) and value > 0, (what, value)


def non_negative(value: Any, what: str) -> None:
    assert isinstance(value, (int, float)) and math.isfinite(value) and value >= 0, (what, value)


def test_quick_bench_writes_every_figure(tmp_path: Path) -> None:
    out = tmp_path / 'bench.json'
    assert main(['bench', '--quick', '--json', str(out)]) == 0
    doc = json.loads(out.read_text())
    m = doc['machine']
    assert isinstance(m['cpu_model'], str) and m['cpu_model']
    for key in ('cpu_count', 'usable_cpus', 'python_loops_per_s'):
        positive(m[key], key)
    for key in ('estimator_real_time_factor', 'bag_read_real_time_factor',
                'simulator_real_time_factor', 'rls_vs_batch_refit_speedup',
                'vectorised_estimator_samples_per_s', 'vectorised_vs_streaming'):
        positive(doc['offline'][key], key)
    for key in ('bags', 'messages', 'evaluate_s', 'decode_mcap_ros2_s', 'decode_rosbags_s',
                'evaluate_vs_mcap_ros2', 'evaluate_vs_rosbags'):
        positive(doc['offline_processes'][key], key)
    live = doc['live']
    assert set(live['layouts']) == {'relay', 'composed', 'separate'}
    for name, layout in live['layouts'].items():
        assert set(layout['trials']) == {'100', '1000'}, name
        positive(layout['cpu_us_per_message_100hz'], f'{name} CPU')
        non_negative(layout['idle_cpu_share_of_a_core'], f'{name} idle')
        non_negative(layout['highest_lossless_hz'], f'{name} lossless rate')
        if name != 'relay':
            positive(layout['cpu_ratio_to_relay_100hz'], f'{name} CPU ratio')
            ratio = layout['highest_lossless_ratio_to_relay']
            assert ratio is None or (math.isfinite(ratio) and ratio >= 0), ratio
        for rate, trial in layout['trials'].items():
            case = f'{name} at {rate} Hz'
            assert trial['sent'] == live['messages_per_rate'], case
            positive(trial['achieved_hz'], case)
            positive(trial['delivered'], case)
            positive(trial['cpu_us_per_message'], case)
            assert isinstance(trial['lossless'], bool), case
            outputs = ('relay',) if name == 'relay' else ('slip_curve', 'decision')
            assert set(trial['latency']) == set(outputs), case
            for output in outputs:
                lat = trial['latency'][output]
                if output == 'decision' and lat['count'] == 0:
                    continue  # a quick run may hold no whole braking
                positive(lat['count'], f'{case} {output}')
                for key in ('p50_ms', 'p99_ms', 'max_ms'):
                    positive(lat[key], f'{case} {output} {key}')
                assert lat['p50_ms'] <= lat['p99_ms'] <= lat['max_ms'], case


def test_latency_counts_from_the_input_that_completed_each_output() -> None:
    sent = np.array([100, 200, 300, 400, 500], dtype=np.int64)
    # points stamped with samples 0 and 2, completed two samples later
    rows = np.array([[100, 350], [300, 560]], dtype=np.int64)
    assert completion_latency(rows, sent, 2).tolist() == [50, 60]
    # an output whose completing sample was never sent is left out
    assert completion_latency(np.array([[400, 900]]), sent, 2).size == 0
    # a decision stamped 100 (its event's last sample) was ended by the point at 300
    decisions = np.array([[100, 620]], dtype=np.int64)
    assert decision_latency(decisions, rows, sent, 2).tolist() == [120]


def test_rows_at_resamples_in_data_time() -> None:
    omega = np.column_stack([np.arange(10.0), 2 * np.arange(10.0)])
    rows = rows_at(omega, 100.0, 1000.0, 25)
    np.testing.assert_allclose(rows[::10], omega[:3], rtol=0, atol=1e-12)
    np.testing.assert_allclose(rows[5], [0.5, 1.0], rtol=0, atol=1e-12)
