"""The whole estimator on one stream: observer, then the event estimators of every wheel.

Offline evaluation feeds a recording through `FrictionPipeline`; the live
nodes run the same two stages, `SlipCurveObserver` in the slip estimator
node and `EventEstimator` in the classifier node.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING

import numpy as np

from tirefriction_ros.core.estimator import EventEstimate, WheelEstimators
from tirefriction_ros.core.observer import (
    AID_MAX_AGE_S,
    SlipCurveObserver,
    SlipCurvePoint,
    WheelSample,
)
from tirefriction_ros.core.validation import WheelSpeedValidator
from tirefriction_ros.interfaces import NS_PER_S

if TYPE_CHECKING:
    from collections.abc import Iterator

    from numpy.typing import NDArray

    from tirefriction_ros.core.params import EstimatorConfig
    from tirefriction_ros.core.recording import VehicleRecording


class FrictionPipeline:
    """Wheel samples in, per-event estimates out.

    Parameters
    ----------
    config : EstimatorConfig
        The validated configuration.
    keep_samples : bool, optional
        Keep each event's (mu, s) pairs in the estimates. Default True.
    """

    def __init__(self, config: EstimatorConfig, *, keep_samples: bool = True) -> None:
        self.config = config
        self.observer = SlipCurveObserver(config)
        self.estimators = WheelEstimators(config, keep_samples=keep_samples)
        self.points: list[SlipCurvePoint] = []
        self._column = {name: i for i, name in enumerate(config.wheels.names)}

    def reconfigure(self, config: EstimatorConfig) -> list[EventEstimate]:
        """Apply new parameters to both stages; return the events this decided at once."""
        self.config = config
        self._column = {name: i for i, name in enumerate(config.wheels.names)}
        self.observer.reconfigure(config)
        return self.estimators.reconfigure(config)

    def push(self, sample: WheelSample) -> list[EventEstimate]:
        """Feed one wheel sample; return the events it ended."""
        point = self.observer.push(sample)
        if point is None:
            return []
        return self.push_point(point)

    def push_point(self, point: SlipCurvePoint) -> list[EventEstimate]:
        """Feed one observer point to the event estimators (brakings and traction)."""
        return self.estimators.push(point.stamp_ns, self._column, point.mu, point.slip,
                                    point.speed_std_mps)

    def finish(self) -> list[EventEstimate]:
        """End the stream; return the events still running."""
        return self.estimators.finish()


def latest_before(
    stamps_ns: NDArray[np.int64], values: NDArray[np.float64], at_ns: NDArray[np.int64],
    max_age_s: float = AID_MAX_AGE_S,
) -> NDArray[np.float64]:
    """For each stamp in ``at_ns``, the last value stamped at or before it; NaN if none.

    A value older than ``max_age_s`` (default `AID_MAX_AGE_S`) counts as none,
    so an aid that stops mid-drive is not held.
    """
    if stamps_ns.size == 0:
        return np.full(at_ns.shape, math.nan)
    index = np.searchsorted(stamps_ns, at_ns, side='right') - 1
    clipped = np.clip(index, 0, None)
    out = values[clipped].astype(np.float64)
    out[index < 0] = math.nan
    out[at_ns - stamps_ns[clipped] > max_age_s * NS_PER_S] = math.nan
    return out


def wheel_samples(recording: VehicleRecording, config: EstimatorConfig) -> Iterator[WheelSample]:
    """Turn a recording into the wheel-sample stream the live nodes would see.

    Every row passes through the `WheelSpeedValidator` of the wheel-speed
    node, and only accepted rows are yielded. A recording holds wheel speeds,
    so its rows are checked as ``'velocity'`` whatever ``ingestion.source``.

    Raises
    ------
    KeyError
        If a configured wheel is not in the recording.
    """
    missing = [n for n in config.wheels.names if n not in recording.wheel_names]
    if missing:
        msg = f'wheels {missing!r} are not in the recording {list(recording.wheel_names)!r}'
        raise KeyError(msg)
    ingestion = dataclasses.replace(config.ingestion, source='velocity')
    validator = WheelSpeedValidator(config.wheels, ingestion)
    names = list(recording.wheel_names)
    stamps = recording.wheel_stamps_ns
    accel = latest_before(recording.imu_stamps_ns, recording.imu_accel_mps2, stamps)
    speed = latest_before(recording.ref_stamps_ns, recording.ref_speed_mps, stamps)
    ref_index = np.searchsorted(recording.ref_stamps_ns, stamps, side='right') - 1
    brake_index = np.searchsorted(recording.brake_stamps_ns, stamps, side='right') - 1
    brake = (recording.brake_nm[:, [names.index(n) for n in config.wheels.names]]
             if recording.brake_stamps_ns.size else None)
    for i in range(stamps.size):
        stamp_ns = int(stamps[i])
        verdict = validator.check(stamp_ns, names, recording.omega_radps[i], ())
        if verdict.omega_radps is not None:
            torque = None
            if brake is not None and brake_index[i] >= 0:
                torque = brake[brake_index[i]]
            yield WheelSample(
                stamp_ns, verdict.omega_radps, float(accel[i]), float(speed[i]),
                int(recording.ref_stamps_ns[ref_index[i]]) if ref_index[i] >= 0 else None,
                torque,
            )


def estimate_recording(
    recording: VehicleRecording, config: EstimatorConfig, *, keep_points: bool = False
) -> tuple[list[EventEstimate], list[SlipCurvePoint]]:
    """Run the estimator over a recording; return its events and, optionally, all points."""
    pipeline = FrictionPipeline(config)
    events: list[EventEstimate] = []
    points: list[SlipCurvePoint] = []
    for sample in wheel_samples(recording, config):
        point = pipeline.observer.push(sample)
        if point is None:
            continue
        if keep_points:
            points.append(point)
        events.extend(pipeline.push_point(point))
    events.extend(pipeline.finish())
    return events, points
