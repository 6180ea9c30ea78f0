"""The classifier node learns its vehicle's classes online and keeps them across a restart."""

from __future__ import annotations

import json
from typing import TYPE_CHECKING

import numpy as np
import pytest
from rclpy.parameter import Parameter

from tirefriction_ros.core.observer import SlipCurvePoint
from tirefriction_ros.core.params import ClassifierParams
from tirefriction_ros.nodes.mu_max_classifier_node import MuMaxClassifierNode

if TYPE_CHECKING:
    from pathlib import Path

    from rclpy.context import Context

NAMES = ('wheel_fl', 'wheel_fr', 'wheel_rl', 'wheel_rr')
#: A stiff-tyred car: every slope lies above the default threshold (23.0)
SLIPPERY_K, DRY_K = 45.0, 70.0


def brakings(seed: int, roads: list[str], start_ns: int = 0) -> list[SlipCurvePoint]:
    """Crescendo brakings of the front-left wheel, one per road, seconds apart."""
    rng = np.random.default_rng(seed)
    points = []
    t = start_ns
    for road in roads:
        k = rng.normal(SLIPPERY_K, 2.0) if road == 'slippery' else rng.normal(DRY_K, 3.0)
        for m in np.concatenate([np.zeros(50), -np.linspace(0.0, 0.5, 250), np.zeros(60)]):
            mu = np.zeros(4)
            mu[0] = m + rng.normal(0.0, 0.003)
            slip = np.zeros(4)
            slip[0] = mu[0] / k + rng.normal(0.0, 2e-4)
            points.append(SlipCurvePoint(t, 20.0, -5.0, slip, np.zeros(4), np.full(4, 4e3), mu))
            t += 10_000_000
        t += 4_000_000_000
    return points


def make(context: Context, state: Path) -> MuMaxClassifierNode:
    return MuMaxClassifierNode(context=context, upstream=False, parameter_overrides=[
        Parameter('baseline.learn', value=True),
        Parameter('baseline.state_file', value=str(state)),
        Parameter('baseline.min_brakings', value=8),
    ])


def feed(node: MuMaxClassifierNode, points: list[SlipCurvePoint]) -> list[str | None]:
    surfaces = []
    original = node.publish_decision

    def record(estimate: object) -> None:
        surfaces.append(estimate.decision.surface)  # type: ignore[attr-defined]
        original(estimate)  # type: ignore[arg-type]

    node.publish_decision = record  # type: ignore[method-assign]
    for point in points:
        node.on_point(point, NAMES)
    node.finish()
    node.publish_decision = original  # type: ignore[method-assign]
    return surfaces


ROADS = ['slippery', 'dry'] * 6


def test_learns_the_classes_saves_them_and_reloads_them_after_a_restart(
    ros_context: Context, tmp_path: Path,
) -> None:
    state = tmp_path / 'baseline.json'
    node = make(ros_context, state)
    try:
        assert node.baseline_status().startswith('0 of 8 brakings')
        first = feed(node, brakings(1, ROADS))
        # the default classes call every braking of this car dry ...
        assert first[:8] == ['dry'] * 8
        # ... until the baseline has learnt its own: then the slippery ones come out right
        assert first[8:] == ['lubricated', 'dry'] * 2
        learnt = node.effective_config().classifier
        assert learnt.k_mean[0] == pytest.approx(SLIPPERY_K, abs=3.0)
        assert learnt.k_mean[1] == pytest.approx(DRY_K, abs=4.0)
        assert node.config.classifier.k_mean == ClassifierParams().k_mean, 'kept as set'
        # the brakings' curvature fits teach the default shape method its classes too
        assert learnt.method == 'shape' and learnt.shape_mean != node.config.classifier.shape_mean
        saved = json.loads(state.read_text())
        assert len(saved['slopes']) == 12 and node.baseline_saved == 12
        assert 'learnt from 12 brakings: k_mean' in node.health()[2]['baseline']
        assert 'slope classes only' not in node.health()[2]['baseline']
    finally:
        node.destroy_node()

    restarted = make(ros_context, state)
    try:
        assert restarted.baseline_status().startswith('learnt from 12 brakings')
        assert restarted.effective_config().classifier == learnt
        # the first braking after the restart is decided with the reloaded classes
        assert feed(restarted, brakings(2, ['slippery', 'dry'], 10**12)) == ['lubricated', 'dry']
        assert len(json.loads(state.read_text())['slopes']) == 14
    finally:
        restarted.destroy_node()


def test_a_corrupt_or_missing_state_file_starts_a_fresh_baseline(
    ros_context: Context, tmp_path: Path,
) -> None:
    state = tmp_path / 'baseline.json'
    state.write_text('{"version": 1, "slopes": [[45.0, nul')
    node = make(ros_context, state)
    try:
        assert node.baseline_status() == '0 of 8 brakings for a first fit'
        assert node.effective_config().classifier == node.config.classifier
        feed(node, brakings(3, ['dry']))
        assert len(json.loads(state.read_text())['slopes']) == 1, 'replaced by a good state'
    finally:
        node.destroy_node()
    missing = make(ros_context, tmp_path / 'new' / 'baseline.json')
    try:
        assert missing.baseline_status() == '0 of 8 brakings for a first fit'
    finally:
        missing.destroy_node()


def test_without_learning_the_classes_are_the_parameters(ros_context: Context,
                                                         tmp_path: Path) -> None:
    node = MuMaxClassifierNode(context=ros_context, upstream=False)
    try:
        assert feed(node, brakings(4, ROADS)) == ['dry'] * 12
        assert node.baseline_status() == 'off'
        assert list(tmp_path.iterdir()) == []
    finally:
        node.destroy_node()

