"""The science: pure numpy/scipy implementations of the paper's equations."""

from __future__ import annotations

from tirefriction_ros.core.classifier import (
    Decision,
    SurfaceClassifier,
    best_threshold,
    calibrate_classifier,
)
from tirefriction_ros.core.errors import ConfigError, EstimationError, TireFrictionError
from tirefriction_ros.core.estimator import EventEstimate, EventEstimator
from tirefriction_ros.core.observer import SlipCurveObserver, SlipCurvePoint, WheelSample
from tirefriction_ros.core.paramfile import load_config
from tirefriction_ros.core.params import EstimatorConfig
from tirefriction_ros.core.pipeline import FrictionPipeline, estimate_recording
from tirefriction_ros.core.recording import VehicleRecording
from tirefriction_ros.core.regression import (
    RecursiveSlipSlope,
    fit_kiencke_dai,
    fit_slip_slope,
)
from tirefriction_ros.core.slip import slip

__all__ = [
    'ConfigError',
    'Decision',
    'EstimationError',
    'EstimatorConfig',
    'EventEstimate',
    'EventEstimator',
    'FrictionPipeline',
    'RecursiveSlipSlope',
    'SlipCurveObserver',
    'SlipCurvePoint',
    'SurfaceClassifier',
    'TireFrictionError',
    'VehicleRecording',
    'WheelSample',
    'best_threshold',
    'calibrate_classifier',
    'estimate_recording',
    'fit_kiencke_dai',
    'fit_slip_slope',
    'load_config',
    'slip',
]
