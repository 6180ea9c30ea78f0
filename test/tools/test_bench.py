"""`tirefriction bench --quick`: the document's structure, every figure finite and positive.

No figure is held to a threshold: the machine that runs the tests is shared
and its speed unknown. The bench itself compares layouts side by side.
"""

from __future__ import annotations

import json
import math
from typing import TYPE_CHECKING, Any

import numpy as np
import pytest

from tirefriction_ros.cli import main
from tirefriction_ros.core.baseline import save_state
from tirefriction_ros.core.paramfile import load_config
from tirefriction_ros.core.params import EstimatorConfig
from tirefriction_ros.core.tonering import RingMemory
from tirefriction_ros.interfaces import NS_PER_S
from tirefriction_ros.sim.scenario import load_campaign
from tirefriction_ros.tools.bench import (
    KNOWN_RINGS_LAYOUT,
    LAYOUTS,
    UNCORRECTED_LAYOUT,
    _paper_campaign,
    completion_latency,
    decision_latency,
    expected_points,
    format_bench,
    held_out_stream,
    layout_config,
    layout_setup,
    loglog_slope,
    rows_at,
    uncorrected_params,
)

if TYPE_CHECKING:
    from pathlib import Path


def positive(value: Any, what: str) -> None:
    assert isinstance(value, (int, float)) and math.isfinite(value) and value > 0, (what, value)


def non_negative(value: Any, what: str) -> None:
    assert isinstance(value, (int, float)) and math.isfinite(value) and value >= 0, (what, value)


def test_quick_bench_writes_every_figure(tmp_path: Path) -> None:
    out = tmp_path / 'bench.json'
    assert main(['bench', '--quick', '--tone-ring', '--json', str(out)]) == 0
    doc = json.loads(out.read_text())
    m = doc['machine']
    assert isinstance(m['cpu_model'], str) and m['cpu_model']
    for key in ('cpu_count', 'usable_cpus', 'python_loops_per_s'):
        positive(m[key], key)
    for key in ('estimator_real_time_factor', 'bag_read_real_time_factor',
                'simulator_real_time_factor', 'rls_vs_batch_refit_speedup',
                'vectorised_estimator_samples_per_s', 'vectorised_vs_streaming'):
        positive(doc['offline'][key], key)
    for key in ('bags', 'events_per_bag', 'messages', 'evaluate_workers', 'evaluate_s',
                'decode_mcap_ros2_s', 'decode_rosbags_s', 'evaluate_vs_mcap_ros2',
                'evaluate_vs_rosbags', 'evaluate_uncorrected_s',
                'evaluate_uncorrected_vs_mcap_ros2', 'evaluate_known_rings_s',
                'evaluate_known_rings_vs_mcap_ros2'):
        positive(doc['offline_processes'][key], key)
    for section in ('scaling', 'scaling_uncorrected', 'scaling_known_rings'):
        scaling = doc[section]
        assert scaling['events'] == [1, 10]
        # one braking replayed: each copy is found as one event
        assert scaling['events_found'] == scaling['events'], section
        assert scaling['samples'][1] == 10 * scaling['samples'][0]
        for t in scaling['seconds']:
            positive(t, f'{section} seconds')
        assert math.isfinite(scaling['exponent'])
    live = doc['live']
    assert set(live['layouts']) == {'relay', 'composed', 'separate', UNCORRECTED_LAYOUT}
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
    # each composed pipeline and the relay at the same time, on the same messages
    assert set(live['side_by_side']) == {'composed', UNCORRECTED_LAYOUT}
    for pipeline, pair in live['side_by_side'].items():
        assert set(pair['rates']) == {'100', '1000'}
        for rate, both in pair['rates'].items():
            positive(both[pipeline]['cpu_ratio_to_relay'], f'side by side at {rate} Hz')
            for name in ('relay', pipeline):
                case = f'side by side: {name} at {rate} Hz'
                positive(both[name]['delivered'], case)
                positive(both[name]['cpu_us_per_message'], case)
                lat = both[name]['latency']
                positive(lat['count'], case)
                assert lat['p50_ms'] <= lat['p99_ms'] <= lat['max_ms'], case


def test_the_uncorrected_layout_runs_the_composed_pipeline_with_the_refinements_off() -> None:
    setup = layout_setup(UNCORRECTED_LAYOUT)
    (command,) = setup.commands
    assert command[:3] == LAYOUTS['composed'][0]
    assert command[3:] == ['--ros-args', '--params-file', str(uncorrected_params())]
    # its expected points are counted with the same configuration
    assert setup.config == load_config(uncorrected_params())
    uncorrected = layout_config(UNCORRECTED_LAYOUT).observer
    assert not (uncorrected.tone_ring_correction or uncorrected.matched_slip)
    shipped = layout_config('composed').observer
    assert shipped.tone_ring_correction and shipped.matched_slip


def test_latency_counts_from_the_input_that_completed_each_output() -> None:
    sent = np.array([100, 200, 300, 400, 500], dtype=np.int64)
    # points stamped with samples 0 and 2, completed two samples later
    completed_by = np.array([2, -1, 4, -1, -1], dtype=np.intp)
    rows = np.array([[100, 350], [300, 560]], dtype=np.int64)
    assert completion_latency(rows, sent, completed_by).tolist() == [50, 60]
    # an output that no sent input completed is left out
    assert completion_latency(np.array([[400, 900]]), sent, completed_by).size == 0
    # a decision stamped 100 (its event's last sample) was ended by the point at 300
    decisions = np.array([[100, 620]], dtype=np.int64)
    assert decision_latency(decisions, rows, sent, completed_by).tolist() == [120]
    # a point held back by the validator for two more samples counts from the later one
    held = np.array([4, -1, -1, -1, -1], dtype=np.intp)
    assert completion_latency(np.array([[100, 530]]), sent, held).tolist() == [30]


def test_expected_points_name_the_input_that_completed_each_point() -> None:
    names, omega = held_out_stream(load_campaign(_paper_campaign()), 1)
    rows = rows_at(omega, 100.0, 100.0, 300)
    sent = 1_700_000_000 * NS_PER_S + np.arange(300, dtype=np.int64) * 10_000_000
    points, completed_by = expected_points(names, sent, rows)
    stamped = np.flatnonzero(completed_by >= 0)
    assert points == stamped.size > 200
    # the differentiator's centring: a point is completed half a window after its sample
    half = (EstimatorConfig().observer.derivative_window - 1) // 2
    assert np.all(completed_by[stamped] >= stamped + half)
    assert np.median(completed_by[stamped] - stamped) == half


def test_rows_at_resamples_in_data_time() -> None:
    omega = np.column_stack([np.arange(10.0), 2 * np.arange(10.0)])
    rows = rows_at(omega, 100.0, 1000.0, 25)
    np.testing.assert_allclose(rows[::10], omega[:3], rtol=0, atol=1e-12)
    np.testing.assert_allclose(rows[5], [0.5, 1.0], rtol=0, atol=1e-12)


def test_scaling_exponent_is_the_log_log_slope() -> None:
    events = [1, 10, 100, 1000]
    assert loglog_slope(events, [0.01 * n for n in events]) == pytest.approx(1.0)
    assert loglog_slope(events, [0.01 * n**2 for n in events]) == pytest.approx(2.0)
    # a fixed cost flattens the slope below 1
    assert loglog_slope(events, [1.0 + 0.001 * n for n in events]) < 0.5


def format_document(**sections: Any) -> dict[str, Any]:
    """A bench document of fixed figures, with ``sections`` added or replaced."""
    document: dict[str, Any] = {
        'machine': {'cpu_model': 'cpu', 'cpu_count': 2, 'usable_cpus': 2,
                    'load_average_1min': 1.0, 'python': '3.11', 'python_loops_per_s': 1e7},
        'offline': {'samples': 396, 'recorded_s': 3.95, 'estimator_real_time_factor': 100.0,
                    'estimator_samples_per_s': 1e4, 'bag_read_real_time_factor': 600.0,
                    'vectorised_estimator_samples_per_s': 2e5, 'vectorised_vs_streaming': 20.0,
                    'simulator_real_time_factor': 5.0, 'rls_vs_batch_refit_speedup': 11.0},
        'offline_processes': {'bags': 8, 'events_per_bag': 12, 'messages': 68096,
                              'evaluate_workers': 2, 'evaluate_s': 2.0,
                              'decode_mcap_ros2_s': 4.0, 'decode_rosbags_s': 3.5,
                              'evaluate_vs_mcap_ros2': 2.0, 'evaluate_vs_rosbags': 1.75},
        'scaling': {'events': [1, 10, 100, 1000], 'seconds': [0.05, 0.5, 5.0, 50.0],
                    'exponent': 1.0},
    }
    document.update(sections)
    return document


def test_format_bench_names_the_scaling_exponent() -> None:
    text = format_bench(format_document())
    assert '8 bags of 12 brakings (68096 messages): evaluate (2 workers) 2.00 s' in text
    assert '(2.00x)' in text
    assert '1: 0.05 s, 10: 0.5 s, 100: 5 s, 1000: 50 s; exponent 1.00' in text
    assert 'uncorrected' not in text and 'rings known' not in text


def test_format_bench_puts_the_uncorrected_figures_beside_the_shipped_ones() -> None:
    processes = {**format_document()['offline_processes'], 'evaluate_uncorrected_s': 1.0,
                 'evaluate_uncorrected_vs_mcap_ros2': 2.2, 'evaluate_known_rings_s': 4.0,
                 'evaluate_known_rings_vs_mcap_ros2': 1.1}
    text = format_bench(format_document(
        offline_processes=processes,
        scaling_uncorrected={'events': [1, 10], 'seconds': [0.2, 0.8], 'exponent': 0.6},
        scaling_known_rings={'events': [1, 10], 'seconds': [0.1, 1.0], 'exponent': 1.0}))
    assert 'the refinements off (uncorrected): evaluate 1.00 s (2.20x mcap_ros2)' in text
    assert 'shipped, the rings known (a node\'s state file): evaluate 4.00 s (1.10x ' \
        'mcap_ros2)' in text
    assert 'scaling, the refinements off, estimate_recording' in text
    assert '1: 0.2 s, 10: 0.8 s; exponent 0.60' in text
    assert 'scaling, shipped, the rings known, estimate_recording against events per ' \
        'recording: 1: 0.1 s, 10: 1 s; exponent 1.00' in text


def test_the_known_rings_reach_evaluate_through_the_parameter_file(tmp_path: Path) -> None:
    from tirefriction_ros.sim.scenario import load_campaign, simulate_event
    from tirefriction_ros.tools.bench import _paper_campaign, known_rings_params, learnt_rings
    from tirefriction_ros.tools.evaluate import known_rings

    campaign = load_campaign(_paper_campaign())
    rings = learnt_rings([simulate_event(campaign, campaign.events()[-1])])
    assert rings.known.all()
    config = load_config(known_rings_params(tmp_path, rings))
    assert config.observer.tone_ring_correction
    read = known_rings(config)
    assert read is not None
    assert np.array_equal(read.errors_rad, rings.errors_rad)
    assert np.array_equal(read.variance_rad2, rings.variance_rad2)


def test_the_known_rings_layout_starts_from_the_ring_state_file(tmp_path: Path) -> None:
    memory = RingMemory(50, 4)
    memory.errors_rad[:] = np.random.default_rng(3).normal(0.0, 1e-3, (4, 50))
    memory.variance_rad2[:] = 1e-6
    memory.known[:] = True
    state = tmp_path / 'tone_rings.json'
    save_state(state, memory.to_state())
    setup = layout_setup(KNOWN_RINGS_LAYOUT, state)
    (command,) = setup.commands
    assert command[:len(LAYOUTS['composed'][0])] == LAYOUTS['composed'][0]
    assert command[-3:] == ['--ros-args', '-p', f'observer.tone_ring_state_file:={state}']
    assert setup.config.observer.tone_ring_correction
    # its expected points are counted from the same rings
    assert setup.rings is not None and setup.rings.known.all()
    assert np.allclose(setup.rings.errors_rad, memory.errors_rad)
    with pytest.raises(ValueError, match='ring state file'):
        layout_setup(KNOWN_RINGS_LAYOUT)
    # the other layouts start as they are
    assert layout_setup('composed').commands == LAYOUTS['composed']
    assert layout_setup('composed').rings is None
