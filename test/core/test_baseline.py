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
from tirefriction_ros.core.classifier import calibrate_unlabelled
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
    assert [k for k, _ in second.slopes] == [k for k, _ in first.slopes]  # exact: JSON floats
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
    ({'slopes': [[-3.0, None]]}, 'finite and positive'),
    ({'slopes': 'many'}, 'malformed'),
])
def test_states_of_other_classes_or_malformed_ones_are_refused(change: dict,
                                                               message: str) -> None:
    baseline = OnlineBaseline(PARAMS, TEMPLATE)
    state = {**baseline.state(), **change}
    with pytest.raises(BaselineStateError, match=message):
        baseline.restore(state)
