"""`tirefriction calibrate --unlabelled`: classes from brakings on unknown surfaces."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pytest
from campaigns import simulated_bags

from tirefriction_ros.cli import main
from tirefriction_ros.core.paramfile import load_config

if TYPE_CHECKING:
    from pathlib import Path


def simulate(tmp: Path, truth: bool) -> Path:
    options = ('--jobs', '1') if truth else ('--jobs', '1', '--no-truth')
    out = simulated_bags(tmp, *options, seed=9, counts=(5, 4), name=f'mixed_{truth}')
    (out / 'labels.json').unlink()  # no labels either
    return out


@pytest.fixture(scope='module')
def bags(tmp_path_factory: pytest.TempPathFactory) -> dict[bool, Path]:
    tmp = tmp_path_factory.mktemp('unlabelled')
    return {truth: simulate(tmp, truth) for truth in (False, True)}


def test_unlabelled_calibration_learns_the_classes_and_ignores_truth(
    bags: dict[bool, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    learnt = {}
    for truth, path in bags.items():
        out = tmp_path / f'p_{truth}.yaml'
        assert main(['calibrate', str(path), '--unlabelled', '--out', str(out), '--quiet']) == 0
        assert 'truth ignored' in capsys.readouterr().out
        learnt[truth] = load_config(out).classifier
    params = learnt[False]
    low, high = params.k_mean
    # the two surfaces of the campaign: soapy slopes about 20% below dry ones
    assert 15.0 < low < high < 45.0 and high > 1.15 * low, params.k_mean
    assert low < params.k_threshold[0] < high
    # the same brakings with the truth topic give the same classes
    assert learnt[True] == params


def test_labelled_calibration_still_refuses_bags_without_truth(
    bags: dict[bool, Path], tmp_path: Path
) -> None:
    assert main(['calibrate', str(bags[False]), '--out', str(tmp_path / 'p.yaml'),
                 '--quiet']) == 1


def test_below_the_class_cut_the_classes_are_found_at_it(
    bags: dict[bool, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import dataclasses

    from tirefriction_ros.core.estimator import classes_at_cut
    from tirefriction_ros.tools.calibrate import unlabelled_brakings
    from tirefriction_ros.tools.evaluate import evaluate_bags

    params = tmp_path / 'cut.yaml'
    params.write_text('mu_max_classifier_node:\n  ros__parameters:\n'
                      '    classifier.mu_cut: 0.35\n')
    out = tmp_path / 'p.yaml'
    assert main(['calibrate', str(bags[False]), '--unlabelled', '--params', str(params),
                 '--out', str(out), '--quiet']) == 0
    assert 'classes found at mu_cut 0.4, by the slope and the curvature' in capsys.readouterr().out
    learnt = load_config(out).classifier
    assert learnt.mu_cut == 0.35
    # the shares are those of the classes at 0.4, not of a mixture of the slopes at 0.3
    config = load_config(params)
    paths = sorted(p for p in bags[False].iterdir() if p.is_dir() or p.suffix == '.mcap')
    results = evaluate_bags(paths, config, quiet=True)
    classes = classes_at_cut(config, unlabelled_brakings(results))
    assert classes is not None
    known = classes.responsibility[~np.isnan(classes.responsibility[:, 0])]
    shares = (known.sum(axis=0) + 1.0) / (known.shape[0] + 2)
    assert learnt.prior == pytest.approx(tuple(shares), rel=1e-6)
    # at or above the class cut the classes are the cut's own
    at = config.replace(classifier=dataclasses.replace(config.classifier, mu_cut=0.4))
    assert classes_at_cut(at, unlabelled_brakings(results)) is None
