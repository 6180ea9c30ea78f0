"""The observer's float arithmetic equals the vectorised functions of forces.py and slip.py.

`SlipCurveObserver._point` computes each point wheel by wheel on Python
floats. `VectorisedObserver` below computes it with `core.forces` and
`core.slip` on arrays; on simulated brakings, every field of every point is
the same to the bit, for each way the observer can get its forces. The
measurement refinements, which change the speeds and the slip before the
point (`config/uncorrected_params.yaml` turns them off), have their own tests
(test_tonering.py, test_matched_slip.py, test_batch.py).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from tirefriction_ros.core.forces import (
    brake_torque_force,
    braked_wheel_force,
    distributed_brake_force,
    free_wheel_force,
    friction_coefficient,
    total_traction_force,
)
from tirefriction_ros.core.observer import (
    SlipCurveObserver,
    SlipCurvePoint,
    WheelSample,
    imu_to_acceleration,
    plausible_imu,
)
from tirefriction_ros.core.paramfile import load_config
from tirefriction_ros.core.params import EstimatorConfig
from tirefriction_ros.core.pipeline import wheel_samples
from tirefriction_ros.core.slip import reference_speed, slip
from tirefriction_ros.interfaces import NS_PER_S
from tirefriction_ros.sim.scenario import load_campaign, simulate_event

ROOT = Path(__file__).resolve().parents[2]


class VectorisedObserver(SlipCurveObserver):
    """The observer with its point computed by the array functions."""

    def _point(self, sample, rates, speed):  # type: ignore[no-untyped-def]
        p = self.config.vehicle
        omega = np.asarray(sample.omega_radps, dtype=np.float64)
        omega_dot = rates[:4]
        speed_std = 0.0
        if speed is not None:
            v, accel, speed_std = speed.speed_mps, speed.accel_mps2, speed.speed_std_mps
        else:
            v = float(reference_speed(omega, p.wheel_radius_m, self._reference))
            accel = p.wheel_radius_m * float(np.mean(omega_dot[self._reference]))
        if self.config.observer.use_imu and plausible_imu(sample.accel_mps2):
            accel = imu_to_acceleration(sample.accel_mps2, float(self.suspension.state[2]))
        dt_s = 0.0
        if self._last_point_ns is not None:
            dt_s = (sample.stamp_ns - self._last_point_ns) / NS_PER_S
        self._last_point_ns = sample.stamp_ns
        fx = free_wheel_force(omega_dot, p)
        if sample.brake_nm is not None and np.all(np.isfinite(sample.brake_nm[self._braked])):
            fx[self._braked] = brake_torque_force(
                omega_dot[self._braked], sample.brake_nm[self._braked], p)
        else:
            total = float(braked_wheel_force(accel, v, omega_dot[self._free], p))
            if len(self._braked) == 1:
                fx[self._braked] = total
            else:
                fx[self._braked] = distributed_brake_force(
                    total, omega_dot[self._braked], self._shares, p)
        nz = self.suspension.step(float(total_traction_force(accel, v, p)), dt_s)
        if v < self.config.observer.min_speed_mps:
            return None
        s = slip(np.maximum(omega, 0.0) * p.wheel_radius_m, v)
        return SlipCurvePoint(sample.stamp_ns, v, accel, s, fx, nz,
                              friction_coefficient(fx, nz), speed_std)


def configs() -> dict[str, EstimatorConfig]:
    base = load_config(ROOT / 'config' / 'uncorrected_params.yaml')
    wheels, obs = base.wheels, base.observer
    return {
        'one braked wheel': base,
        'IMU': dataclasses.replace(base, observer=dataclasses.replace(obs, use_imu=True)),
        'two braked wheels': dataclasses.replace(
            base, wheels=dataclasses.replace(wheels, braked=wheels.names[:2])),
        'every wheel braked': dataclasses.replace(
            base, wheels=dataclasses.replace(wheels, braked=wheels.names, reference=())),
    }


@pytest.fixture(scope='module')
def recording():
    campaign = load_campaign(ROOT / 'config' / 'campaign_paper.yaml')
    return simulate_event(campaign, campaign.events()[0]).recording


@pytest.mark.parametrize('name', list(configs()))
@pytest.mark.parametrize('torque', [False, True])
def test_points_equal_the_vectorised_functions(recording, name: str, torque: bool) -> None:
    config = configs()[name]
    fast, reference = SlipCurveObserver(config), VectorisedObserver(config)
    rng = np.random.default_rng(5)
    points = 0
    for sample in wheel_samples(recording, config):
        if torque:
            # a known brake torque on every wheel, NaN now and then (the fallback)
            brake = rng.uniform(0.0, 1500.0, 4)
            brake[rng.random(4) < 0.05] = np.nan
            sample = sample._replace(brake_nm=brake)
        got, want = fast.push(sample), reference.push(sample)
        assert (got is None) == (want is None), sample.stamp_ns
        if got is None or want is None:
            continue
        points += 1
        for field in dataclasses.fields(SlipCurvePoint):
            a, b = getattr(got, field.name), getattr(want, field.name)
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b), err_msg=field.name)
            assert np.asarray(a).tobytes() == np.asarray(b).tobytes(), field.name
    assert points > 100


def test_wheel_speeds_may_be_a_list() -> None:
    config = EstimatorConfig()
    observer = SlipCurveObserver(config)
    # equal wheels (no slip), slowing down: a constant speed would read as stuck sensors
    points = [observer.push(WheelSample(i * 10_000_000, [60.0 - 0.01 * i] * 4))
              for i in range(2 * config.observer.derivative_window)]
    found = [p for p in points if p is not None]
    assert found and all(p.slip.tolist() == [0.0] * 4 for p in found)
