"""The online label-free baseline: learnt from slopes, kept in an atomically written state."""

from __future__ import annotations

import dataclasses
import json
from typing import TYPE_CHECKING

import numpy as np
import pytest

from tirefriction_ros.core import baseline as baseline_module
from tirefriction_ros.core.baseline import (
    BaselineStateError,
    OnlineBaseline,
    load_state,
    save_state,
)
from tirefriction_ros.core.classifier import calibrate_shape_unlabelled, calibrate_unlabelled
from tirefriction_ros.core.params import BaselineParams, ClassifierParams

if TYPE_CHECKING:
    from pathlib import Path

PARAMS = BaselineParams(learn=True, min_brakings=10, window=40)
TEMPLATE = ClassifierParams()


def slopes(seed: int, n: int) -> np.ndarray:
    """A stiff-tyred car: slopes near 45 on the slippery road and 70 on the dry one."""
    rng = np.random.default_rng(seed)
    k = np.where(rng.random(n) < 0.4, rng.normal(45, 3, n), rng.normal(70, 5, n))
    return np.asarray(k)


def test_the_fit_is_the_offline_unlabelled_calibration_of_the_newest_slopes() -> None:
    baseline = OnlineBaseline(PARAMS, TEMPLATE)
    k = slopes(1, 60)
    fits = [baseline.push(float(x), 1.5) for x in k]
    assert fits[:9] == [None] * 9, 'no fit before min_brakings'
    assert fits[9] is not None
    # one code path: the window's slopes through calibrate --unlabelled's mixture fit
    assert baseline.fitted == calibrate_unlabelled(k[-40:], TEMPLATE, np.full(40, 1.5))
    learnt = baseline.apply(TEMPLATE)
    assert learnt.k_mean[0] == pytest.approx(45, abs=3)
    assert learnt.k_mean[1] == pytest.approx(70, abs=4)
    assert learnt.mu_cut == TEMPLATE.mu_cut
    # slope classes are learnt: the default shape method decides by their likelihoods
    assert TEMPLATE.method == 'shape' and learnt.method == 'likelihood'
    paper = dataclasses.replace(TEMPLATE, method='paper')
    assert baseline.apply(paper).method == 'paper'
    assert baseline.push(float('nan'), 1.0) is None and len(baseline.slopes) == 40


def brakings(seed: int, n: int) -> tuple[np.ndarray, list]:
    """`slopes` with curvature fits that bend as the brush model says (b/a 0.68 and 0.25)."""
    from tirefriction_ros.core.regression import CurvatureFit

    rng = np.random.default_rng(seed)
    k = slopes(seed, n)
    relative = np.where(k < 57.0, 0.68, 0.25)
    b = relative / k + rng.normal(0.0, 0.002, n)
    return k, [CurvatureFit(1.0 / v, w, (1e-7, 0.0, 1e-6), 80) for v, w in zip(k, b, strict=True)]


def test_with_curvature_fits_it_learns_the_shape_classes_as_calibrate_unlabelled_does(
        tmp_path: Path) -> None:
    baseline = OnlineBaseline(PARAMS, TEMPLATE)
    k, shapes = brakings(3, 50)
    for x, shape in zip(k, shapes, strict=True):
        baseline.push(float(x), 1.5, shape)
    spread = np.full(40, 1.5)
    offline = calibrate_unlabelled(
        k[-40:], calibrate_shape_unlabelled(shapes[-40:], TEMPLATE, k[-40:], spread), spread)
    assert baseline.fitted == offline and baseline.shape_learnt
    learnt = baseline.apply(TEMPLATE)
    assert learnt.method == 'shape' and learnt.shape_mean == offline.shape_mean
    # the lubricated class bends more for its compliance: the secant effect was learnt
    means = np.asarray(learnt.shape_mean).reshape(-1, 2)
    assert means[0, 1] * np.exp(means[0, 0]) > 2.0 * means[1, 1] * np.exp(means[1, 0])
    # the likelihood method keeps its own abstention and priors
    likelihood = dataclasses.replace(TEMPLATE, method='likelihood')
    assert baseline.apply(likelihood).min_probability == likelihood.min_probability
    path = tmp_path / 'baseline.json'
    save_state(path, baseline.state())
    state = load_state(path)
    assert state is not None
    restored = OnlineBaseline(PARAMS, TEMPLATE)
    restored.restore(state)
    assert restored.fitted == baseline.fitted and restored.shape_learnt
    assert [x[2] for x in restored.slopes] == list(shapes[-40:])


def test_a_state_of_slopes_alone_still_restores_them() -> None:
    baseline = OnlineBaseline(PARAMS, TEMPLATE)
    k = slopes(4, 20)
    baseline.restore({'version': 1, 'surfaces': list(TEMPLATE.surfaces),
                      'mu_cut': TEMPLATE.mu_cut, 'slopes': [[float(x), None] for x in k]})
    assert baseline.fitted == calibrate_unlabelled(k, TEMPLATE, np.full(20, np.nan))
    assert not baseline.shape_learnt and baseline.apply(TEMPLATE).method == 'likelihood'


def test_state_round_trip_restores_the_same_fit(tmp_path: Path) -> None:
    first = OnlineBaseline(PARAMS, TEMPLATE)
    for x in slopes(2, 25):
        first.push(float(x), float('nan'))
    path = tmp_path / 'state' / 'baseline.json'
    save_state(path, first.state())
    second = OnlineBaseline(PARAMS, TEMPLATE)
    state = load_state(path)
    assert state is not None
    second.restore(state)
    assert second.fitted == first.fitted
    assert [x[0] for x in second.slopes] == [x[0] for x in first.slopes]  # exact: JSON floats
    assert [p.name for p in path.parent.iterdir()] == ['baseline.json'], 'no temporary left'


def test_a_failed_write_leaves_the_old_state(tmp_path: Path,
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / 'baseline.json'
    save_state(path, {'version': 1, 'old': True})

    def broken(*args: object, **kwargs: object) -> None:
        raise OSError('disk full')

    monkeypatch.setattr(baseline_module.json, 'dump', broken)
    with pytest.raises(OSError, match='disk full'):
        save_state(path, {'version': 1, 'old': False})
    assert json.loads(path.read_text()) == {'version': 1, 'old': True}
    assert [p.name for p in tmp_path.iterdir()] == ['baseline.json']


@pytest.mark.parametrize(('text', 'message'), [
    ('{"version": 1, "surf', 'not JSON'),
    ('[1, 2]', 'no baseline state object'),
])
def test_corrupt_files_are_refused_with_the_reason(tmp_path: Path, text: str,
                                                   message: str) -> None:
    path = tmp_path / 'baseline.json'
    path.write_text(text)
    with pytest.raises(BaselineStateError, match=message):
        load_state(path)
    assert load_state(tmp_path / 'missing.json') is None


@pytest.mark.parametrize(('change', 'message'), [
    ({'version': 99}, 'version'),
    ({'mu_cut': 0.3}, 'mu_cut 0.3'),
    ({'surfaces': ['ice', 'dry']}, 'classes'),
    ({'slopes': [[-3.0, None, None]]}, 'finite and positive'),
    ({'slopes': [[30.0, None]]}, 'malformed'),
    ({'slopes': [[30.0, None, [0.03, 0.01]]]}, 'malformed'),
    ({'version': 3}, 'version 3'),
    ({'slopes': 'many'}, 'malformed'),
])
def test_states_of_other_classes_or_malformed_ones_are_refused(change: dict,
                                                               message: str) -> None:
    baseline = OnlineBaseline(PARAMS, TEMPLATE)
    state = {**baseline.state(), **change}
    with pytest.raises(BaselineStateError, match=message):
        baseline.restore(state)
