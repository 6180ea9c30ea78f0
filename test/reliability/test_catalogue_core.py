"""The bad-input catalogue, offline: each bad input through the estimator's core.

Every drive runs through `estimate_recording` with numpy floating-point
errors raised (`reliability_data.evaluate`), so a division by zero anywhere
fails the test. The answer must be the clean drive's decision, or an
explicit undecided or invalid with the reason; never a confident decision
from garbage (`reliability_data.judge`).
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from reliability_data import CRUISE, drive, evaluate, judge, replace

from tirefriction_ros.core.errors import ConfigError
from tirefriction_ros.core.params import (
    ClassifierParams,
    EstimatorConfig,
    IngestionParams,
    ObserverParams,
    WheelParams,
)
from tirefriction_ros.core.validation import DropReason, WheelSpeedValidator

if TYPE_CHECKING:
    from pathlib import Path

    from conftest import Catalogue

#: Bounded, reproducible property tests: the same examples on every run.
BOUNDED = settings(max_examples=8, derandomize=True, deadline=None, database=None,
                   suppress_health_check=[HealthCheck.function_scoped_fixture,
                                          HealthCheck.too_slow])
NAMES = ['wheel_fl', 'wheel_fr', 'wheel_rl', 'wheel_rr']
DRY, SOAPY = 0, 18
#: Wheel-speed samples of the braking (after the cruise).
BRAKING = st.integers(CRUISE, CRUISE + 380)


def answer_drive(catalogue: Catalogue, events: list, clean: list) -> None:
    kind, reason = judge(events, clean)
    catalogue.answer(kind, reason)


# --- wheel speeds ----------------------------------------------------------------------------

def test_standstill_gives_no_event_and_no_division_by_zero(catalogue: Catalogue) -> None:
    rec = drive(DRY)
    assert evaluate(replace(rec, omega_radps=np.zeros_like(rec.omega_radps))) == []
    # a car that brakes to a stop and stands: zero speeds after the braking
    omega = np.concatenate([rec.omega_radps, np.zeros((300, 4))])
    stamps = np.concatenate([rec.wheel_stamps_ns,
                             rec.wheel_stamps_ns[-1] + 10_000_000 * np.arange(1, 301)])
    events = evaluate(replace(rec, omega_radps=omega, wheel_stamps_ns=stamps,
                              imu_stamps_ns=np.zeros(0, np.int64), imu_accel_mps2=np.zeros(0)))
    answer_drive(catalogue, events, evaluate(rec))


def test_reverse_driving_is_invalid_not_estimated(catalogue: Catalogue) -> None:
    rec = drive(DRY)
    assert evaluate(replace(rec, omega_radps=-rec.omega_radps)) == []
    v = WheelSpeedValidator(WheelParams(), IngestionParams())
    assert v.check(0, NAMES, [-5.0, -5.0, -5.0, -5.0], []).reason is DropReason.NEGATIVE
    catalogue.answer('invalid', 'negative')


@pytest.mark.parametrize('wheels', [[0], [0, 1], [2, 3], [0, 1, 2, 3]],
                         ids=['braked', 'front', 'rear', 'all'])
def test_locked_wheels_give_no_confident_decision(catalogue: Catalogue,
                                                  wheels: list[int]) -> None:
    rec = drive(DRY)
    omega = rec.omega_radps.copy()
    omega[:, wheels] = 0.0
    answer_drive(catalogue, evaluate(replace(rec, omega_radps=omega)), evaluate(rec))


@BOUNDED
@given(at=st.one_of(st.integers(50, CRUISE - 50), BRAKING), wheel=st.integers(0, 3),
       factor=st.sampled_from([0.0, 0.5, 0.9, 0.98, 1.02, 1.1, 2.0, 5.0]),
       surface=st.sampled_from([DRY, SOAPY]))
def test_one_sample_spike(catalogue: Catalogue, at: int, wheel: int, factor: float,
                          surface: int) -> None:
    catalogue.example()
    rec = drive(surface)
    omega = rec.omega_radps.copy()
    omega[at, wheel] *= factor
    answer_drive(catalogue, evaluate(replace(rec, omega_radps=omega)), evaluate(rec))


@BOUNDED
@given(at=st.one_of(st.integers(50, CRUISE), BRAKING),
       wheels=st.sampled_from([[0], [1], [2], [3], [2, 3], [0, 1, 2, 3]]),
       surface=st.sampled_from([DRY, SOAPY]))
def test_stuck_sensor(catalogue: Catalogue, at: int, wheels: list[int], surface: int) -> None:
    catalogue.example()
    rec = drive(surface)
    omega = rec.omega_radps.copy()
    omega[at:, wheels] = omega[at, wheels]
    answer_drive(catalogue, evaluate(replace(rec, omega_radps=omega)), evaluate(rec))


@BOUNDED
@given(at=st.one_of(st.integers(50, CRUISE), BRAKING), seconds=st.floats(0.5, 5.0),
       surface=st.sampled_from([DRY, SOAPY]))
def test_dropout_of_seconds(catalogue: Catalogue, at: int, seconds: float,
                            surface: int) -> None:
    catalogue.example()
    rec = drive(surface)
    keep = np.ones(rec.wheel_stamps_ns.size, dtype=bool)
    keep[at:at + round(100 * seconds)] = False
    events = evaluate(replace(rec, omega_radps=rec.omega_radps[keep],
                              wheel_stamps_ns=rec.wheel_stamps_ns[keep]))
    answer_drive(catalogue, events, evaluate(rec))


@pytest.mark.parametrize('hours', [1.0, 30.0, 24 * 365.0])
def test_stamps_jump_forward_by_hours(catalogue: Catalogue, hours: float) -> None:
    """The jump is a gap: the filters restart, and the braking after it is decided."""
    rec = drive(DRY)
    stamps = rec.wheel_stamps_ns.copy()
    stamps[CRUISE // 2:] += int(hours * 3600e9)
    imu = rec.imu_stamps_ns.copy()
    imu[CRUISE // 2:] += int(hours * 3600e9)
    jumped = replace(rec, wheel_stamps_ns=stamps, imu_stamps_ns=imu)
    events, clean = evaluate(jumped), evaluate(rec)
    assert [e.decision.surface for e in events] == [e.decision.surface for e in clean]
    # the restart places the tone ring again, from what was learnt before the gap
    # (measured: k 0.07% off)
    np.testing.assert_allclose([e.k for e in events], [e.k for e in clean], rtol=0.005)
    # without the correction nothing else changes: epoch-sized stamps round differently
    # in float seconds, equal to 1e-9
    plain = EstimatorConfig()
    plain = plain.replace(observer=dataclasses.replace(plain.observer,
                                                       tone_ring_correction=False))
    np.testing.assert_allclose([e.k for e in evaluate(jumped, plain)],
                               [e.k for e in evaluate(rec, plain)], rtol=1e-9)
    catalogue.answer('correct')


@pytest.mark.parametrize('hours', [0.5, 30.0])
def test_stamps_jump_back_by_hours_restart_the_stream(catalogue: Catalogue,
                                                      hours: float) -> None:
    v = WheelSpeedValidator(WheelParams(), IngestionParams())
    t0 = 1_700_000_000_000_000_000
    assert v.check(t0, NAMES, [60.0] * 4, []).accepted
    back = v.check(t0 - int(hours * 3600e9), NAMES, [60.0] * 4, [])
    assert back.accepted and back.restarted and v.restarts == 1
    # a small step back is reordering: dropped with its reason, no restart
    assert v.check(t0 - int(hours * 3600e9) - 5_000_000, NAMES, [60.0] * 4, []).reason is (
        DropReason.STAMP_BACKWARDS)
    catalogue.answer('correct')


@BOUNDED
@given(names=st.lists(st.sampled_from([*NAMES, 'x']), max_size=6),
       values=st.lists(st.floats(0.0, 100.0), max_size=6))
def test_duplicate_names_and_empty_arrays(catalogue: Catalogue, names: list[str],
                                          values: list[float]) -> None:
    catalogue.example()
    v = WheelSpeedValidator(WheelParams(), IngestionParams())
    verdict = v.check(1, names, values, [])
    duplicated = any(names.count(n) > 1 for n in NAMES)
    if duplicated:
        assert verdict.reason is DropReason.MALFORMED
    elif not set(NAMES) <= set(names):
        assert verdict.reason is DropReason.MISSING_WHEEL
    elif len(values) != len(names):
        assert verdict.reason is DropReason.MALFORMED
    else:
        assert verdict.accepted
    if verdict.accepted:
        catalogue.answer('correct')
    else:
        catalogue.answer('invalid', verdict.reason.value)
    assert v.accepted + v.dropped == 1


def test_empty_message_is_invalid(catalogue: Catalogue) -> None:
    v = WheelSpeedValidator(WheelParams(), IngestionParams())
    assert v.check(1, [], [], []).reason is DropReason.MISSING_WHEEL
    assert v.check(1, NAMES, [], []).reason is DropReason.MALFORMED
    catalogue.answer('invalid', 'missing_wheel, malformed')


# --- IMU -------------------------------------------------------------------------------------

IMU = EstimatorConfig(observer=ObserverParams(use_imu=True))


@pytest.mark.parametrize('rail', [-156.9, 156.9, -39.2, math.inf, math.nan])
def test_saturated_imu_falls_back_to_the_wheels(catalogue: Catalogue, rail: float) -> None:
    rec = drive(DRY)
    accel = np.full_like(rec.imu_accel_mps2, rail)
    events = evaluate(replace(rec, imu_accel_mps2=accel), IMU)
    # a rail value is not used: the decision is the one without an IMU
    without = evaluate(rec)
    assert [e.decision for e in events] == [e.decision for e in without]
    catalogue.answer('correct')


@BOUNDED
@given(at=st.one_of(st.integers(0, CRUISE), BRAKING), surface=st.sampled_from([DRY, SOAPY]))
def test_imu_missing_mid_drive(catalogue: Catalogue, at: int, surface: int) -> None:
    catalogue.example()
    rec = drive(surface)
    events = evaluate(replace(rec, imu_stamps_ns=rec.imu_stamps_ns[:at],
                              imu_accel_mps2=rec.imu_accel_mps2[:at]), IMU)
    answer_drive(catalogue, events, evaluate(rec, IMU))


@pytest.mark.parametrize('surface', [DRY, SOAPY])
def test_flaky_imu_keeps_the_clean_decision(catalogue: Catalogue, surface: int) -> None:
    # one sample in twenty NaN or saturated: the last good one stands in for it
    rec = drive(surface)
    accel = rec.imu_accel_mps2.copy()
    bad = np.random.default_rng(11).random(accel.size) < 0.05
    accel[bad] = np.where(np.arange(accel.size)[bad] % 2, math.nan, 156.9)
    events = evaluate(replace(rec, imu_accel_mps2=accel), IMU)
    clean = evaluate(rec, IMU)
    assert [e.k for e in events] == pytest.approx([e.k for e in clean], rel=0.02)
    answer_drive(catalogue, events, clean)


# --- parameters and files --------------------------------------------------------------------

@pytest.mark.parametrize(('changes', 'match'), [
    ({'k_threshold': (30.0, 25.0), 'surfaces': ('ice', 'wet', 'dry'),
      'mu_max': (0.2, 0.6, 1.0), 'k_mean': (10.0, 20.0, 35.0), 'k_std': (1.0, 1.0, 1.0)},
     'k_threshold must hold 2 rising values'),
    ({'k_mean': (32.4, 22.2)}, 'k_mean must rise with the classes'),
    ({'mu_max': (1.0, 0.6)}, 'mu_max must rise with the classes'),
    ({'surfaces': ('dry', 'dry')}, 'surfaces must be distinct'),
])
def test_thresholds_with_classes_out_of_order(catalogue: Catalogue, changes: dict,
                                               match: str) -> None:
    with pytest.raises(ConfigError, match=match) as err:
        ClassifierParams(**changes)
    assert '\n' not in str(err.value)
    catalogue.answer('invalid', str(err.value))


@pytest.mark.parametrize('text', ['[1, 2]', '42', '', 'just text', 'a: [unclosed', '- a: 1'])
def test_yaml_files_that_are_not_a_mapping(catalogue: Catalogue, tmp_path: Path,
                                           text: str) -> None:
    from tirefriction_ros.bagio.foreign import load_wheel_mappings
    from tirefriction_ros.core.paramfile import load_config
    from tirefriction_ros.sim.scenario import load_campaign

    path = tmp_path / 'bad.yaml'
    path.write_text(text + '\n')
    reasons = []
    for load in (load_config, load_campaign, load_wheel_mappings):
        with pytest.raises(ConfigError) as err:
            load(path)
        message = str(err.value)
        assert '\n' not in message and str(path) in message, message
        reasons.append(message)
    catalogue.answer('invalid', '; '.join(reasons))
