"""`tirefriction calibrate`: fit a vehicle's thresholds from bags with truth."""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING

import numpy as np

from tirefriction_ros.core.classifier import (
    best_threshold,
    calibrate_classifier,
    calibrate_shape,
    calibrate_shape_unlabelled,
    calibrate_unlabelled,
)
from tirefriction_ros.core.errors import EstimationError
from tirefriction_ros.core.paramfile import write_parameter_file
from tirefriction_ros.nodes.names import node_parameters

if TYPE_CHECKING:
    from collections.abc import Callable, Sequence
    from pathlib import Path

    from tirefriction_ros.core.estimator import EventEstimate
    from tirefriction_ros.core.params import ClassifierParams, EstimatorConfig
    from tirefriction_ros.core.regression import CurvatureFit
    from tirefriction_ros.tools.evaluate import BagResult


def calibration_pairs(
    results: Sequence[BagResult], mu_cut: float
) -> tuple[np.ndarray, np.ndarray]:
    """One (k_cut, true mu_max) pair per bag, from its braking of highest demand.

    k_cut is NaN where the event never reached ``mu_cut`` or has no slope;
    bags without a braking are left out (traction events are decided with
    the ``traction`` values, not calibrated here).

    Raises
    ------
    EstimationError
        If a bag carries no truth.
    """
    slopes, truth, _, _ = calibration_events(results, mu_cut)
    return slopes, truth


def calibration_events(
    results: Sequence[BagResult], mu_cut: float
) -> tuple[np.ndarray, np.ndarray, list[CurvatureFit | None], np.ndarray]:
    """As `calibration_pairs`, with each event's curvature fit and k_std (None, NaN: no k_cut).

    Raises
    ------
    EstimationError
        If a bag carries no truth.
    """
    slopes: list[float] = []
    truth: list[float] = []
    shapes: list[CurvatureFit | None] = []
    spread: list[float] = []
    for result in results:
        brakings = [pair for pair in result.labelled() if pair[0].kind == 'braking']
        if not brakings:
            continue
        event, mu_max = max(brakings, key=lambda pair: pair[0].demand)
        if mu_max is None:
            msg = (
                f'bag {result.bag!r} carries no /vehicle/truth/mu_max; calibration needs truth'
                ' (or pass --labels)'
            )
            raise EstimationError(msg)
        reached = event.demand >= mu_cut and math.isfinite(event.k)
        slopes.append(event.k if reached else math.nan)
        shapes.append(event.shape if reached else None)
        spread.append(event.k_std if reached else math.nan)
        truth.append(mu_max)
    return (np.asarray(slopes, dtype=np.float64), np.asarray(truth, dtype=np.float64),
            shapes, np.asarray(spread, dtype=np.float64))


def calibrate(
    results: Sequence[BagResult], config: EstimatorConfig
) -> tuple[EstimatorConfig, str]:
    """Fit the classifier to labelled results; return the new config and a report.

    Raises
    ------
    EstimationError
        If a class has too few usable events.
    """
    target = config.classifier.mu_cut
    k, mu, shapes, k_std = calibration_events(results, target)
    fitted = calibrate_classifier(k, mu, config.classifier)
    nominal = np.asarray(config.classifier.mu_max)
    label = np.argmin(np.abs(mu[:, None] - nominal[None, :]), axis=1)
    # the curvature statistics are learnt whatever the method, so that 'shape' can be chosen
    # later; without enough fits (a method that never needs them) they keep their defaults
    fitted = _with_shape(fitted, lambda template: calibrate_shape(shapes, label, template,
                                                                  k, k_std))
    lines = [f'calibrated on {int(np.isfinite(k).sum())} of {k.size} events at mu_cut {target:g}:']
    for i, name in enumerate(fitted.surfaces):
        lines.append(
            f'  {name:<12} n={int(np.sum((label == i) & np.isfinite(k))):3d}  '
            f'mu_max {fitted.mu_max[i]:.3f}  k {fitted.k_mean[i]:.2f} +- {fitted.k_std[i]:.2f}'
        )
    if len(fitted.surfaces) == 2:
        fit = best_threshold(k[label == 0], k[label == 1])
        lines.append(
            f'  threshold k = {fitted.k_threshold[0]:.2f}: '
            f'{fit.errors}/{fit.n} training events misclassified ({100 * fit.error_rate:.1f}%)'
        )
    lines.append(_shape_line(fitted))
    return dataclasses.replace(config, classifier=fitted), '\n'.join(lines)


def _shape_line(fitted: ClassifierParams) -> str:
    """The statistics of method 'shape': each class's mean k_cut and curvature b, its prior."""
    means = np.asarray(fitted.shape_mean).reshape(-1, 2)
    if means.shape[0] != len(fitted.surfaces):
        return '  shape: no curvature statistics for these classes'
    classes = ', '.join(
        f'{name} k {math.exp(logk):.2f} b {b:.4f} prior {prior:.2f}'
        for name, (logk, b), prior in zip(fitted.surfaces, means, fitted.prior, strict=True))
    used = ('' if abs(means[0, 1] - means[-1, 1]) > 0 else
            ' (the curvature did not help these classes: the slope decides)')
    return (f'  shape: {classes}; undecided below P = {fitted.min_probability:.2f}{used}')


def unlabelled_slopes(
    results: Sequence[BagResult], mu_cut: float
) -> tuple[np.ndarray, np.ndarray]:
    """k_cut and k_std of every braked wheel's event of highest demand, per bag; no truth.

    Truth is never read, even when the bags carry it. An event that never
    reached ``mu_cut`` gives NaN.
    """
    slopes, spread, _ = unlabelled_events(results, mu_cut)
    return slopes, spread


def unlabelled_events(
    results: Sequence[BagResult], mu_cut: float
) -> tuple[np.ndarray, np.ndarray, list[CurvatureFit | None]]:
    """As `unlabelled_slopes`, with each event's curvature fit (None where k_cut is NaN)."""
    slopes: list[float] = []
    spread: list[float] = []
    shapes: list[CurvatureFit | None] = []
    for result in results:
        best: dict[str, EventEstimate] = {}
        for e in result.estimates:
            if e.kind != 'braking':
                continue
            if e.wheel not in best or e.demand > best[e.wheel].demand:
                best[e.wheel] = e
        for event in best.values():
            reached = event.demand >= mu_cut and math.isfinite(event.k)
            slopes.append(event.k if reached else math.nan)
            spread.append(event.k_std if reached else math.nan)
            shapes.append(event.shape if reached else None)
    return (np.asarray(slopes, dtype=np.float64), np.asarray(spread, dtype=np.float64),
            shapes)


def _with_shape(
    fitted: ClassifierParams, fit: Callable[[ClassifierParams], ClassifierParams]
) -> ClassifierParams:
    """``fit(fitted)``; when that fails, ``fitted`` itself unless the method needs the shape.

    Raises
    ------
    EstimationError
        If the curvature statistics cannot be learnt and ``classifier.method`` is 'shape'.
    """
    try:
        return fit(fitted)
    except EstimationError:
        if fitted.method == 'shape':
            raise
        return fitted


def calibrate_without_labels(
    results: Sequence[BagResult], config: EstimatorConfig
) -> tuple[EstimatorConfig, str]:
    """Learn the classes from unlabelled brakings (a Gaussian mixture); config and report.

    Raises
    ------
    EstimationError
        If there are too few slopes, or the classes do not separate.
    """
    target = config.classifier.mu_cut
    k, k_std, shapes = unlabelled_events(results, target)
    # the shape's prior on the classes' gap comes from the configured k_mean
    fitted = _with_shape(config.classifier, lambda template: calibrate_shape_unlabelled(
        shapes, template, k, k_std))
    fitted = calibrate_unlabelled(k, fitted, k_std)
    lines = [f'calibrated without labels on {int(np.isfinite(k).sum())} of {k.size} events '
             f'at mu_cut {target:g} (truth ignored):']
    for i, name in enumerate(fitted.surfaces):
        lines.append(f'  {name:<12} k {fitted.k_mean[i]:.2f} +- {fitted.k_std[i]:.2f}  '
                     f'(mu_max {fitted.mu_max[i]:g}, nominal)')
    lines.append('  thresholds k = ' + ', '.join(f'{t:.2f}' for t in fitted.k_threshold))
    lines.append(_shape_line(fitted))
    return dataclasses.replace(config, classifier=fitted), '\n'.join(lines)


def write_calibration(path: Path, config: EstimatorConfig, report: str) -> None:
    """Write the calibrated parameters in the ROS 2 parameter-file format."""
    header = (
        'tirefriction_ros parameters written by `tirefriction calibrate`.\n'
        'Load with `--params` or `ros2 run ... --ros-args --params-file`.\n' + report
    )
    write_parameter_file(path, node_parameters(config), header)
