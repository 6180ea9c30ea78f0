"""The label-free baseline of a vehicle, learnt online from the brakings it makes.

The dry-road slope spans 15 to 100 across vehicles and drifts with tyre
wear, pressure and temperature, so fixed class statistics cannot serve every
car. `OnlineBaseline` keeps the slopes k_cut (their k_std, and the slip
curve's curvature fit) of the newest brakings and refits the classes after
each one with the same fits as ``tirefriction calibrate --unlabelled``
(`calibrate_shape_unlabelled`, then `calibrate_unlabelled`: one code path).
Its state is a small JSON document that `save_state` writes
atomically (a temporary file in the same directory, flushed, then
``os.replace``), so a crash leaves the old state or the new one, never half
of one; `load_state` checks it.

Examples
--------
>>> import numpy as np
>>> from tirefriction_ros.core.params import BaselineParams, ClassifierParams
>>> rng = np.random.default_rng(0)
>>> baseline = OnlineBaseline(BaselineParams(learn=True, min_brakings=20), ClassifierParams())
>>> for k in np.concatenate([rng.normal(40, 3, 15), rng.normal(60, 4, 15)]):
...     fitted = baseline.push(float(k), 1.0)
>>> [round(m) for m in baseline.apply(ClassifierParams()).k_mean]
[39, 60]
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import tempfile
from collections import deque
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from tirefriction_ros.core.classifier import calibrate_shape_unlabelled, calibrate_unlabelled
from tirefriction_ros.core.errors import EstimationError, TireFrictionError
from tirefriction_ros.core.regression import CurvatureFit

if TYPE_CHECKING:
    from tirefriction_ros.core.estimator import EventEstimate
    from tirefriction_ros.core.params import BaselineParams, ClassifierParams, EstimatorConfig

#: Version of the state document; another version is not read, but for version 1
#: (slopes without curvature fits).
STATE_VERSION = 2
#: The fields of ``classifier`` that the baseline learns.
LEARNT = ('k_mean', 'k_std', 'k_threshold', 'k_noise_std')
#: The fields of method 'shape' it learns as well, once the curvature fits allow.
LEARNT_SHAPE = ('shape_mean', 'shape_cov', 'shape_noise_cov', 'prior', 'min_probability')

#: One braking as the baseline keeps it: k_cut, its k_std (NaN if unknown) and the
#: curvature fit behind it (None if there is none).
Braking = tuple[float, float, CurvatureFit | None]


def learnable(estimate: EventEstimate, config: EstimatorConfig) -> bool:
    """Whether a braking's slope may teach the baseline: a fit at mu_cut on a known speed.

    Traction events are not: their slopes are taken at ``traction.mu_cut``.
    """
    return (
        estimate.kind == 'braking'
        and estimate.demand >= config.classifier.mu_cut
        and math.isfinite(estimate.k) and estimate.k > 0
        and estimate.speed_std_mps <= config.observer.max_speed_std_mps
        and estimate.decision.reason != 'too few samples'
    )


class BaselineStateError(TireFrictionError):
    """A baseline state file that cannot be used: unreadable, corrupt or of other classes."""


class OnlineBaseline:
    """The newest brakings' slopes and curvatures, and the classes fitted to them.

    Parameters
    ----------
    params : BaselineParams
        ``min_brakings`` and ``window``.
    template : ClassifierParams
        The classes (``surfaces``, nominal ``mu_max``) and ``mu_cut`` the
        slopes are taken at; the fit keeps them.

    Attributes
    ----------
    fitted : ClassifierParams or None
        The last fit; None before ``min_brakings`` slopes, or while the
        slopes do not separate into the classes.
    shape_learnt : bool
        Whether ``fitted`` holds the statistics of method 'shape' too: the
        curvature fits allowed them (`calibrate_shape_unlabelled`).
    """

    def __init__(self, params: BaselineParams, template: ClassifierParams) -> None:
        self.params = params
        self.template = template
        self.slopes: deque[Braking] = deque(maxlen=params.window)
        self.shape_learnt = False
        self.fitted: ClassifierParams | None = None
        self.last_error = ''

    def push(self, k: float, k_std: float,
             shape: CurvatureFit | None = None) -> ClassifierParams | None:
        """Add one braking's slope (and curvature fit) at ``template.mu_cut``; refit.

        A slope that is not finite and positive is ignored. Returns the new
        fit, or None when nothing was refitted (too few slopes, or the fit
        failed: the old fit stays, and ``last_error`` says why).
        """
        if not (math.isfinite(k) and k > 0):
            return None
        self.slopes.append((float(k), float(k_std) if math.isfinite(k_std) else math.nan,
                            shape))
        return self.refit()

    def refit(self) -> ClassifierParams | None:
        """Fit the classes to the brakings kept; None if the slopes do not allow it.

        The slope classes by `calibrate_unlabelled`; where the curvature fits
        allow, after the statistics of method 'shape' by
        `calibrate_shape_unlabelled`, as ``calibrate --unlabelled`` does.
        """
        if len(self.slopes) < self.params.min_brakings:
            return None
        k = np.array([x[0] for x in self.slopes])
        k_std = np.array([x[1] for x in self.slopes])
        try:
            shaped = calibrate_shape_unlabelled([x[2] for x in self.slopes], self.template,
                                                k, k_std)
        except EstimationError:
            shaped = None
        try:
            fitted = calibrate_unlabelled(k, shaped or self.template, k_std)
        except EstimationError as err:
            self.last_error = str(err)
            return None
        self.last_error = ''
        self.fitted = fitted
        self.shape_learnt = shaped is not None
        return fitted

    def apply(self, classifier: ClassifierParams) -> ClassifierParams:
        """``classifier`` with the learnt class statistics, or as it is before a fit.

        A ``shape`` classifier takes the learnt (log k, b) statistics too;
        while the curvature fits do not allow them (too few, or none), it
        decides by the learnt slope likelihoods (``likelihood``).
        """
        if self.fitted is None or self.fitted.surfaces != classifier.surfaces:
            return classifier
        learnt = {f: getattr(self.fitted, f) for f in LEARNT}
        if classifier.method == 'shape' and self.shape_learnt:
            learnt.update({f: getattr(self.fitted, f) for f in LEARNT_SHAPE})
        elif classifier.method == 'shape':
            learnt['method'] = 'likelihood'
        return dataclasses.replace(classifier, **learnt)

    def state(self) -> dict[str, Any]:
        """The baseline as a JSON-ready document."""
        return {
            'version': STATE_VERSION,
            'surfaces': list(self.template.surfaces),
            'mu_cut': self.template.mu_cut,
            'slopes': [[k, None if math.isnan(s) else s, _shape_state(shape)]
                       for k, s, shape in self.slopes],
        }

    def restore(self, state: dict[str, Any]) -> None:
        """Take the slopes of a state document and refit.

        Raises
        ------
        BaselineStateError
            If the document is malformed, or was learnt for other classes or
            another ``mu_cut``.
        """
        try:
            version = state['version']
            surfaces = tuple(state['surfaces'])
            mu_cut = float(state['mu_cut'])
            if version not in (1, STATE_VERSION):
                msg = f'baseline state version {version!r}, expected {STATE_VERSION}'
                raise BaselineStateError(msg)
            slopes: list[Braking] = [
                (float(row[0]), math.nan if row[1] is None else float(row[1]),
                 _shape_of(row[2]) if version > 1 else None)
                for row in state['slopes']]
        except (KeyError, IndexError, TypeError, ValueError) as err:
            msg = f'malformed baseline state ({type(err).__name__}: {err})'
            raise BaselineStateError(msg) from None
        if surfaces != self.template.surfaces or mu_cut != self.template.mu_cut:
            msg = (f'baseline state learnt for classes {list(surfaces)!r} at mu_cut {mu_cut:g}, '
                   f'not {list(self.template.surfaces)!r} at {self.template.mu_cut:g}')
            raise BaselineStateError(msg)
        if not all(math.isfinite(k) and k > 0 for k, _, _ in slopes):
            msg = 'baseline state holds slopes that are not finite and positive'
            raise BaselineStateError(msg)
        self.slopes = deque(slopes, maxlen=self.params.window)
        self.fitted = None
        self.refit()


def _shape_state(shape: CurvatureFit | None) -> list[float] | None:
    """A curvature fit as the state keeps it: a, b, the covariance triple and n."""
    if shape is None or not shape.valid:
        return None
    return [shape.compliance, shape.curvature, *shape.cov, shape.n]


def _shape_of(row: list[float] | None) -> CurvatureFit | None:
    """The curvature fit of `_shape_state`'s row."""
    if row is None:
        return None
    a, b, va, cab, vb, n = row
    return CurvatureFit(float(a), float(b), (float(va), float(cab), float(vb)), int(n))


def save_state(path: str | os.PathLike[str], state: dict[str, Any]) -> None:
    """Write a state document atomically: a temporary file beside ``path``, then replace.

    Raises
    ------
    OSError
        If the directory cannot be written; ``path`` is then left as it was.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f'.{target.name}.', suffix='.tmp', dir=target.parent)
    try:
        with os.fdopen(fd, 'w', encoding='utf-8') as f:
            json.dump(state, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, target)  # noqa: PTH105  (the atomic rename, by its name)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def load_state(path: str | os.PathLike[str], what: str = 'baseline') -> dict[str, Any] | None:
    """Read a state document (of ``what``, for the messages); None if there is no file.

    Raises
    ------
    BaselineStateError
        If the file cannot be read or is not a JSON object.
    """
    try:
        text = Path(path).read_text(encoding='utf-8')
    except FileNotFoundError:
        return None
    except (OSError, UnicodeDecodeError) as err:
        msg = f'cannot read {str(path)!r}: {err}'
        raise BaselineStateError(msg) from None
    try:
        state = json.loads(text)
    except json.JSONDecodeError as err:
        msg = f'{str(path)!r} is not JSON: {err}'
        raise BaselineStateError(msg) from None
    if not isinstance(state, dict):
        msg = f'{str(path)!r} holds no {what} state object'
        raise BaselineStateError(msg)
    return state
