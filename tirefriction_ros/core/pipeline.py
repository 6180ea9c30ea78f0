"""The whole estimator on one stream: observer, then the event estimators of every wheel.

The live nodes run the two stages of `FrictionPipeline`, `SlipCurveObserver`
in the slip estimator node and `EventEstimator` in the classifier node.
Offline, `estimate_recording` computes the same over a whole recording at
once (`tirefriction_ros.core.batch`), and `estimate_streaming` feeds the
recording through `FrictionPipeline` sample by sample; a test checks that
the two agree.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import numpy as np

from tirefriction_ros.core.batch import estimate_batch, imu_before, latest_before
from tirefriction_ros.core.estimator import EventEstimate, WheelEstimators
from tirefriction_ros.core.observer import SlipCurveObserver, SlipCurvePoint, WheelSample
from tirefriction_ros.core.validation import WheelSpeedValidator

if TYPE_CHECKING:
    from collections.abc import Iterator

    from tirefriction_ros.core.params import EstimatorConfig
    from tirefriction_ros.core.recording import VehicleRecording
    from tirefriction_ros.core.tonering import RingMemory


class FrictionPipeline:
    """Wheel samples in, per-event estimates out.

    Parameters
    ----------
    config : EstimatorConfig
        The validated configuration.
    keep_samples : bool, optional
        Keep each event's (mu, s) pairs in the estimates. Default True.
    ring_memory : RingMemory, optional
        As `SlipCurveObserver`.
    """

    def __init__(self, config: EstimatorConfig, *, keep_samples: bool = True,
                 ring_memory: RingMemory | None = None) -> None:
        self.config = config
        self.observer = SlipCurveObserver(config, ring_memory=ring_memory)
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
        self.observer.finish()
        return self.estimators.finish()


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
    accel = imu_before(recording.imu_stamps_ns, recording.imu_accel_mps2, stamps)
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
    recording: VehicleRecording, config: EstimatorConfig, *, keep_points: bool = False,
    ring_memory: RingMemory | None = None,
) -> tuple[list[EventEstimate], list[SlipCurvePoint]]:
    """Run the estimator over a recording; return its events and, optionally, all points.

    The vectorised `tirefriction_ros.core.batch.estimate_batch` computes
    them; where it does not handle an input (see its module), this runs
    `estimate_streaming`. Both give the same events and points.

    Parameters
    ----------
    recording : VehicleRecording
        The input topics.
    config : EstimatorConfig
        The configuration.
    keep_points : bool, optional
        Also return every slip-curve point. Default False.
    ring_memory : RingMemory, optional
        With ``observer.tone_ring_correction``: the vehicle's tone rings as
        learnt from its earlier recordings; updated in place with this one's.

    Returns
    -------
    events : list of EventEstimate
        In the order the streaming pipeline ends them.
    points : list of SlipCurvePoint
        Empty unless ``keep_points``.

    Raises
    ------
    KeyError
        If a configured wheel is not in the recording.
    """
    # the batch path may hand over to the streaming one: it learns on a copy
    trial = None if ring_memory is None else ring_memory.copy()
    result = estimate_batch(recording, config, keep_points=keep_points, ring_memory=trial)
    if result is not None:
        if ring_memory is not None and trial is not None:
            ring_memory.assign(trial)
        return result
    return estimate_streaming(recording, config, keep_points=keep_points,
                              ring_memory=ring_memory)


def estimate_streaming(
    recording: VehicleRecording, config: EstimatorConfig, *, keep_points: bool = False,
    ring_memory: RingMemory | None = None,
) -> tuple[list[EventEstimate], list[SlipCurvePoint]]:
    """`estimate_recording` sample by sample, through the live nodes' `FrictionPipeline`."""
    pipeline = FrictionPipeline(config, ring_memory=ring_memory)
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
