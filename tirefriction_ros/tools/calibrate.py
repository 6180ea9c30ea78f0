"""`tirefriction calibrate`: fit a vehicle's thresholds from bags with truth.

`sensitivity` then reports how the calibrated decisions move when one of the
vehicle parameters that are hard to know (mass, CG height, ...) is off, and
`rolling_radius` gives the one that matters most, as the bags' IMU shows it.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from tirefriction_ros.core.classifier import (
    CLASS_MU_CUT,
    best_threshold,
    calibrate_classifier,
    calibrate_shape,
    calibrate_shape_unlabelled,
    calibrate_unlabelled,
    make_classifier,
)
from tirefriction_ros.core.errors import EstimationError
from tirefriction_ros.core.estimator import classes_at_cut
from tirefriction_ros.core.paramfile import write_parameter_file
from tirefriction_ros.core.radius import RadiusEstimate, combine_radii
from tirefriction_ros.nodes.names import node_parameters

if TYPE_CHECKING:
    from collections.abc import Callable, Sequence
    from pathlib import Path

    from tirefriction_ros.core.estimator import EventEstimate
    from tirefriction_ros.core.params import ClassifierParams, EstimatorConfig, VehicleParams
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
    for event, mu_max in calibration_brakings(results):
        reached = event.demand >= mu_cut and math.isfinite(event.k)
        slopes.append(event.k if reached else math.nan)
        shapes.append(event.shape if reached else None)
        spread.append(event.k_std if reached else math.nan)
        truth.append(mu_max)
    return (np.asarray(slopes, dtype=np.float64), np.asarray(truth, dtype=np.float64),
            shapes, np.asarray(spread, dtype=np.float64))


def calibration_brakings(results: Sequence[BagResult]) -> list[tuple[EventEstimate, float]]:
    """Each bag's braking of highest demand, with its true mu_max; bags without one left out.

    Raises
    ------
    EstimationError
        If a bag carries no truth.
    """
    out = []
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
        out.append((event, mu_max))
    return out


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


def unlabelled_brakings(results: Sequence[BagResult]) -> list[EventEstimate]:
    """Every braked wheel's braking of highest demand, per bag, in bag and wheel order."""
    out: list[EventEstimate] = []
    for result in results:
        best: dict[str, EventEstimate] = {}
        for e in result.estimates:
            if e.kind != 'braking':
                continue
            if e.wheel not in best or e.demand > best[e.wheel].demand:
                best[e.wheel] = e
        out.extend(best.values())
    return out


def unlabelled_events(
    results: Sequence[BagResult], mu_cut: float
) -> tuple[np.ndarray, np.ndarray, list[CurvatureFit | None]]:
    """As `unlabelled_slopes`, with each event's curvature fit (None where k_cut is NaN)."""
    slopes: list[float] = []
    spread: list[float] = []
    shapes: list[CurvatureFit | None] = []
    for event in unlabelled_brakings(results):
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
    classes = classes_at_cut(config, unlabelled_brakings(results))
    # the shape's prior on the classes' gap comes from the configured k_mean
    fitted = _with_shape(config.classifier, lambda template: calibrate_shape_unlabelled(
        shapes, template, k, k_std, classes=classes))
    fitted = calibrate_unlabelled(k, fitted, k_std)
    lines = [f'calibrated without labels on {int(np.isfinite(k).sum())} of {k.size} events '
             f'at mu_cut {target:g} (truth ignored):']
    for i, name in enumerate(fitted.surfaces):
        lines.append(f'  {name:<12} k {fitted.k_mean[i]:.2f} +- {fitted.k_std[i]:.2f}  '
                     f'(mu_max {fitted.mu_max[i]:g}, nominal)')
    lines.append('  thresholds k = ' + ', '.join(f'{t:.2f}' for t in fitted.k_threshold))
    lines.append(_shape_line(fitted))
    if classes is not None:
        by = 'the slope and the curvature' if classes.by_curvature else 'the slope alone'
        lines.append(f'  classes found at mu_cut {CLASS_MU_CUT:g}, by {by}')
    return dataclasses.replace(config, classifier=fitted), '\n'.join(lines)


def write_calibration(path: Path, config: EstimatorConfig, report: str) -> None:
    """Write the calibrated parameters in the ROS 2 parameter-file format."""
    header = (
        'tirefriction_ros parameters written by `tirefriction calibrate`.\n'
        'Load with `--params` or `ros2 run ... --ros-args --params-file`.\n' + report
    )
    write_parameter_file(path, node_parameters(config), header)


# -- how much the vehicle parameters matter -------------------------------------------------

#: The vehicle parameters that `sensitivity` changes: those a fleet knows least well.
SENSITIVITY_PARAMETERS = ('mass_kg', 'cg_height_m', 'wheel_radius_m', 'wheel_inertia_kgm2')
#: Their relative change, each way.
SENSITIVITY_STEP = 0.1


@dataclass(frozen=True)
class Decisions:
    """The decisions of a labelled calibration set: one braking per bag.

    Attributes
    ----------
    k : ndarray
        Each braking's k_cut at the classifier's mu_cut; NaN where it has none.
    surfaces : list of str or None
        Each braking's decision; None when undecided.
    truth : list of str
        The class whose nominal mu_max is nearest each braking's truth.
    """

    k: np.ndarray
    surfaces: list[str | None]
    truth: list[str]

    @property
    def error(self) -> float:
        """The share of the decided brakings that are wrong; NaN if none is decided."""
        decided = [(s, t) for s, t in zip(self.surfaces, self.truth, strict=True) if s]
        return (sum(s != t for s, t in decided) / len(decided)) if decided else math.nan


def decisions_of(results: Sequence[BagResult], params: ClassifierParams) -> Decisions:
    """Each bag's braking of highest demand decided by the classifier of ``params``.

    Each braking is decided alone, from its own slope, k_std and curvature at
    the mu_cut of its estimate (the one ``params`` was evaluated with).
    """
    classifier = make_classifier(params)
    nominal = np.asarray(params.mu_max)
    k, surfaces, truth = [], [], []
    for event, mu_max in calibration_brakings(results):
        reached = event.demand >= params.mu_cut and math.isfinite(event.k)
        k.append(event.k if reached else math.nan)
        decision = (classifier.classify(event.k, event.demand, event.k_std, event.shape)
                    if reached else None)
        surfaces.append(decision.surface if decision is not None else None)
        truth.append(params.surfaces[int(np.argmin(np.abs(nominal - mu_max)))])
    return Decisions(np.asarray(k, dtype=np.float64), surfaces, truth)


@dataclass(frozen=True)
class ParameterSensitivity:
    """The calibration set's decisions with one vehicle parameter changed by a factor.

    Attributes
    ----------
    name : str
        The parameter, ``vehicle.<field>``.
    value : float
        Its configured value.
    factor : float
        The change: the estimator ran with ``value * factor``.
    k_shift : float
        Median relative change of k_cut, over the brakings with one both ways.
    changed : int
        Brakings whose decision (a class, or undecided) differs from the configured one's,
        the calibrated classifier kept.
    error_kept : float
        Share of the decided brakings that are wrong, the calibrated classifier kept:
        the vehicle changed after calibration (a load, a tyre).
    error_recalibrated : float
        The same once calibrated again with the changed value: the value was never
        right, but the same at calibration and in use.
    """

    name: str
    value: float
    factor: float
    k_shift: float
    changed: int
    error_kept: float
    error_recalibrated: float


def sensitivity(
    evaluate: Callable[[EstimatorConfig], Sequence[BagResult]], config: EstimatorConfig,
    parameters: Sequence[str] = SENSITIVITY_PARAMETERS, step: float = SENSITIVITY_STEP,
    advance: Callable[[str], None] | None = None,
) -> tuple[Decisions, list[ParameterSensitivity]]:
    """How the calibrated decisions move when each vehicle parameter is ``step`` off.

    Parameters
    ----------
    evaluate : callable
        Runs the estimator with a configuration on the calibration bags, in a
        fixed order (`tirefriction_ros.tools.evaluate.evaluate_fleet`).
    config : EstimatorConfig
        The calibrated configuration (`calibrate`).
    parameters : sequence of str, optional
        Fields of `VehicleParams`. Default `SENSITIVITY_PARAMETERS`.
    step : float, optional
        Relative change each way. Default `SENSITIVITY_STEP`.
    advance : callable, optional
        Called with a label after each run of the estimator (a progress bar).

    Returns
    -------
    nominal : Decisions
        The decisions with the configured values.
    rows : list of ParameterSensitivity
        Per parameter, ``1 - step`` then ``1 + step``.

    Raises
    ------
    EstimationError
        If the bags carry no truth, or a changed value leaves a class too few
        slopes to calibrate again.
    """
    nominal = decisions_of(evaluate(config), config.classifier)
    if advance is not None:
        advance('as configured')
    rows = []
    for name in parameters:
        value = float(getattr(config.vehicle, name))
        for factor in (1.0 - step, 1.0 + step):
            changed = config.replace(vehicle=dataclasses.replace(
                config.vehicle, **{name: value * factor}))
            results = evaluate(changed)
            kept = decisions_of(results, config.classifier)
            recalibrated, _ = calibrate(results, changed)
            both = np.isfinite(kept.k) & np.isfinite(nominal.k)
            rows.append(ParameterSensitivity(
                name=f'vehicle.{name}', value=value, factor=factor,
                k_shift=float(np.median(kept.k[both] / nominal.k[both] - 1.0))
                if both.any() else math.nan,
                changed=sum(a != b for a, b in zip(kept.surfaces, nominal.surfaces,
                                                   strict=True)),
                error_kept=kept.error,
                error_recalibrated=decisions_of(results, recalibrated.classifier).error,
            ))
            if advance is not None:
                advance(f'{name} x{factor:g}')
    return nominal, rows


def format_sensitivity(nominal: Decisions, rows: Sequence[ParameterSensitivity]) -> str:
    """The report of `sensitivity`: a line per parameter, the two changes side by side."""
    def pct(x: float) -> str:
        return '-' if not math.isfinite(x) else f'{100 * x:.1f}%'

    def signed(x: float) -> str:
        return '-' if not math.isfinite(x) else f'{100 * x:+.1f}%'

    n = len(nominal.surfaces)
    decided = sum(s is not None for s in nominal.surfaces)
    steps = sorted({r.factor for r in rows})
    label = ' / '.join(f'{100 * (f - 1):+g}%' for f in steps)
    lines = [f'sensitivity: the {n} brakings above, one vehicle parameter changed ({label}); '
             f'as configured {pct(nominal.error)} wrong of {decided} decided:',
             f"  {'parameter':<28}{'value':>9}{'k_cut':>17}{'decisions changed':>20}"
             f"{'wrong, kept':>17}{'wrong, recalibrated':>22}"]
    by_name: dict[str, list[ParameterSensitivity]] = {}
    for r in rows:
        by_name.setdefault(r.name, []).append(r)
    for name, pair in by_name.items():
        pair = sorted(pair, key=lambda r: r.factor)
        lines.append(
            f'  {name:<28}{pair[0].value:>9.4g}'
            f"{' / '.join(signed(r.k_shift) for r in pair):>17}"
            f"{' / '.join(str(r.changed) for r in pair):>20}"
            f"{' / '.join(pct(r.error_kept) for r in pair):>17}"
            f"{' / '.join(pct(r.error_recalibrated) for r in pair):>22}")
    lines.append('  kept: the thresholds above, the vehicle changed since; recalibrated: the '
                 'value wrong, but the same at calibration and in use')
    return '\n'.join(lines)


# -- the rolling radius ---------------------------------------------------------------------

#: A rolling radius this far (relative) from the configured one is worth a check: the
#: estimate's own error on simulated cars is below 2%.
RADIUS_CHECK = 0.03


def rolling_radius(results: Sequence[BagResult]) -> RadiusEstimate:
    """The rolling radius of the evaluated bags: the median of theirs.

    Each bag's comes from the reading that evaluated it
    (`tirefriction_ros.tools.evaluate.BagResult`); without reference wheels
    (every wheel brakes) or an IMU, no bag tells.
    """
    return combine_radii([result.rolling_radius_m for result in results])


def format_radius(estimate: RadiusEstimate, vehicle: VehicleParams,
                  fitted: bool = False) -> str:
    """The report line of `rolling_radius`, against ``vehicle``'s configured radius.

    ``fitted``: the calibration ran with the estimate, and wrote it.
    """
    if estimate.recordings == 0:
        return ('  rolling radius: not estimated (no IMU in the bags, or no free-rolling '
                'reference wheels)')
    configured = vehicle.wheel_radius_m
    off = estimate.radius_m / configured - 1.0
    doubt = f' +- {estimate.std_m:.4f}' if math.isfinite(estimate.std_m) else ''
    line = (f'  rolling radius from the IMU: {estimate.radius_m:.4f} m{doubt} '
            f'({estimate.recordings} bags), configured {configured:g} m ({100 * off:+.1f}%)')
    if fitted:
        line += f'; calibrated with it: vehicle.wheel_radius_m {estimate.radius_m:.4f}'
    elif abs(off) > RADIUS_CHECK:
        line += '; check vehicle.wheel_radius_m (or --fit-radius): the slopes scale with it'
    return line
