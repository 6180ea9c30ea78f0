from __future__ import annotations

import math

import numpy as np
import pytest

from tirefriction_ros.core.params import EstimatorConfig, IngestionParams, WheelParams
from tirefriction_ros.core.pipeline import wheel_samples
from tirefriction_ros.core.recording import VehicleRecording
from tirefriction_ros.core.validation import DropReason, Verdict, WheelSpeedValidator

NAMES = ['wheel_fl', 'wheel_fr', 'wheel_rl', 'wheel_rr']
SPEEDS = [10.0, 20.0, 30.0, 40.0]
MS = 1_000_000
T0 = 1_700_000_000 * 1_000_000_000  # a realistic epoch stamp, ns


def make(**ingestion: object) -> WheelSpeedValidator:
    return WheelSpeedValidator(WheelParams(), IngestionParams(**ingestion))  # type: ignore[arg-type]


def good(v: WheelSpeedValidator, t_ms: float, speeds: list[float] = SPEEDS) -> Verdict:
    return v.check(T0 + round(t_ms * MS), NAMES, speeds, [])


def test_accepts_in_configured_order() -> None:
    v = make()
    verdict = good(v, 0)
    assert verdict.accepted
    assert verdict.reason is None
    assert not verdict.gap_before
    np.testing.assert_array_equal(verdict.omega_radps, SPEEDS)
    assert verdict.omega_radps.dtype == np.float64
    assert v.accepted == 1
    assert v.dropped == 0
    assert v.last_stamp_ns == T0


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_reordered_names_map_by_name(seed: int) -> None:
    rng = np.random.default_rng(seed)
    v = make()
    for k in range(20):
        order = rng.permutation(4)
        names = [NAMES[i] for i in order]
        speeds = rng.uniform(0.0, 100.0, 4)
        verdict = v.check(T0 + 10 * MS * k, names, speeds[order].tolist(), [])
        np.testing.assert_allclose(
            verdict.omega_radps, speeds, rtol=0, atol=0, err_msg=f'order {order}'
        )
    assert v.accepted == 20


def test_custom_wheel_names_set_the_output_order() -> None:
    wheels = WheelParams(names=('d', 'c', 'b', 'a'), braked=('d',), reference=('b', 'a'))
    v = WheelSpeedValidator(wheels, IngestionParams())
    verdict = v.check(T0, ['a', 'b', 'c', 'd'], [1.0, 2.0, 3.0, 4.0], [])
    np.testing.assert_array_equal(verdict.omega_radps, [4.0, 3.0, 2.0, 1.0])


def test_unknown_names_are_ignored_and_counted() -> None:
    v = make()
    names = ['steering', *NAMES, 'spare']
    verdict = v.check(T0, names, [99.0, *SPEEDS, -5.0], [])
    assert verdict.accepted, 'a negative unknown joint must not drop the message'
    assert verdict.ignored_names == ('steering', 'spare')
    np.testing.assert_array_equal(verdict.omega_radps, SPEEDS)
    v.check(T0 + 10 * MS, names, [math.nan, *SPEEDS, 0.0], [])
    assert v.accepted == 2, 'a NaN in an unknown joint must not drop the message'
    assert v.unknown_names == {'steering': 2, 'spare': 2}


def test_missing_wheel_drops() -> None:
    v = make()
    verdict = v.check(T0, NAMES[:3], SPEEDS[:3], [])
    assert verdict.reason is DropReason.MISSING_WHEEL
    assert verdict.omega_radps is None
    assert not verdict.accepted
    verdict = v.check(T0, ['a', 'b', 'c', 'd'], SPEEDS, [])
    assert verdict.reason is DropReason.MISSING_WHEEL
    assert verdict.ignored_names == ('a', 'b', 'c', 'd')
    assert v.check(T0, [], [], []).reason is DropReason.MISSING_WHEEL
    assert v.counts == {'missing_wheel': 3}
    assert v.accepted == 0
    assert v.last_stamp_ns is None


def test_malformed_messages_drop() -> None:
    v = make()
    assert v.check(T0, NAMES, SPEEDS[:3], []).reason is DropReason.MALFORMED
    assert v.check(T0, NAMES, [], [1.0, 2.0, 3.0, 4.0]).reason is DropReason.MALFORMED
    twice = [*NAMES, 'wheel_fl']
    assert v.check(T0, twice, [*SPEEDS, 5.0], []).reason is DropReason.MALFORMED
    assert v.counts == {'malformed': 3}


@pytest.mark.parametrize('bad', [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize('column', range(4))
def test_non_finite_drops(bad: float, column: int) -> None:
    v = make()
    speeds = list(SPEEDS)
    speeds[column] = bad
    assert good(v, 0, speeds).reason is DropReason.NON_FINITE
    assert v.counts == {'non_finite': 1}
    assert good(v, 0).accepted, 'a dropped stamp must not block the next good message'


def test_negative_speed_drops_but_zero_is_accepted() -> None:
    v = make()
    assert good(v, 0, [10.0, -1e-9, 30.0, 40.0]).reason is DropReason.NEGATIVE
    assert good(v, 0, [0.0, 0.0, 0.0, 0.0]).accepted, 'a locked wheel reads 0 rad/s'
    assert v.counts == {'negative': 1}


def test_speed_limit_is_inclusive() -> None:
    v = make(max_speed_radps=100.0)
    assert good(v, 0, [100.0, 0.0, 0.0, 0.0]).accepted
    assert good(v, 10, [100.000001, 0.0, 0.0, 0.0]).reason is DropReason.TOO_FAST
    assert v.counts == {'too_fast': 1}


def test_backwards_and_repeated_stamps_drop() -> None:
    v = make()
    assert good(v, 100).accepted
    assert good(v, 100).reason is DropReason.STAMP_REPEATED
    assert v.check(T0 + 100 * MS - 1, NAMES, SPEEDS, []).reason is DropReason.STAMP_BACKWARDS
    assert good(v, 50).reason is DropReason.STAMP_BACKWARDS
    assert good(v, 110).accepted
    assert v.counts == {'stamp_repeated': 1, 'stamp_backwards': 2}
    assert v.last_stamp_ns == T0 + 110 * MS


def test_dropped_sample_does_not_move_the_reference_stamp() -> None:
    v = make()
    assert good(v, 0).accepted
    assert good(v, 200, [math.nan] * 4).reason is DropReason.NON_FINITE
    assert good(v, 100).accepted, 'compared against the last accepted stamp, not the dropped'
    assert v.last_stamp_ns == T0 + 100 * MS


def test_burst_is_thinned_to_half_a_nominal_period() -> None:
    # nominal 100 Hz: a sample closer than 5 ms to the last accepted one is rate limited
    v = make(nominal_rate_hz=100.0)
    assert good(v, 0).accepted
    accepted = [t for t in range(1, 21) if good(v, t).accepted]  # a 1 kHz burst
    assert accepted == [5, 10, 15, 20]
    assert v.counts == {'rate_limited': 16}
    assert v.check(T0 + 25 * MS - 1, NAMES, SPEEDS, []).reason is DropReason.RATE_LIMITED
    assert good(v, 25).accepted


def test_regular_stream_at_nominal_rate_with_jitter_is_all_accepted() -> None:
    rng = np.random.default_rng(7)
    v = make(nominal_rate_hz=100.0, max_gap_s=0.1)
    stamps = np.arange(500) * 10 * MS + rng.integers(-2 * MS, 2 * MS, 500)
    for stamp in stamps:
        v.check(T0 + int(stamp), NAMES, rng.uniform(0.0, 100.0, 4).tolist(), [])
    assert v.accepted == 500
    assert v.dropped == 0
    assert v.gaps == 0


def test_gap_is_flagged_and_counted_but_not_dropped() -> None:
    v = make(max_gap_s=0.1)
    assert not good(v, 0).gap_before, 'the first sample follows no gap'
    assert not good(v, 100).gap_before, 'exactly max_gap_s is not a gap'
    verdict = good(v, 200.001)
    assert verdict.accepted
    assert verdict.gap_before
    assert not good(v, 210).gap_before
    assert v.gaps == 1
    assert v.dropped == 0


def test_gap_is_measured_between_accepted_samples() -> None:
    v = make(max_gap_s=0.1)
    good(v, 0)
    for t in range(10, 300, 10):
        assert good(v, t, [-1.0] * 4).reason is DropReason.NEGATIVE
    assert good(v, 300).gap_before, 'dropped samples do not bridge a gap'
    assert v.gaps == 1


def position_check(v: WheelSpeedValidator, t_ms: float, angles: list[float]) -> Verdict:
    return v.check(T0 + round(t_ms * MS), NAMES, [], angles)


def test_position_mode_derives_speed_from_cumulative_angles() -> None:
    v = make(source='position')
    first = position_check(v, 0, [0.0, 1.0, 2.0, 3.0])
    assert first.reason is DropReason.PRIMING
    assert v.last_stamp_ns == T0
    # angles far beyond 2 pi: cumulative, never wrapped
    verdict = position_check(v, 10, [0.5, 1.2, 2.0, 3.0 + 1e-3])
    np.testing.assert_allclose(
        verdict.omega_radps, [50.0, 20.0, 0.0, 0.1], rtol=1e-9, atol=1e-9,
        err_msg='(theta_k - theta_{k-1}) / dt over 10 ms',
    )
    verdict = position_check(v, 30, [100.5, 1.2, 2.0, 3.0 + 1e-3])
    assert verdict.reason is DropReason.TOO_FAST  # 100 rad in 20 ms is 5000 rad/s
    verdict = position_check(v, 40, [2.5, 1.2, 2.0, 3.0 + 1e-3])
    np.testing.assert_allclose(
        verdict.omega_radps, [2.0 / 0.03, 0.0, 0.0, 0.0], rtol=1e-9, atol=1e-9,
        err_msg='the dropped sample must not move the reference angle',
    )
    assert v.accepted == 2
    assert v.counts == {'priming': 1, 'too_fast': 1}


def test_position_mode_reads_position_not_velocity() -> None:
    v = make(source='position')
    v.check(T0, NAMES, [math.nan] * 4, [0.0] * 4)
    verdict = v.check(T0 + 10 * MS, NAMES, [-1.0] * 4, [0.1] * 4)
    np.testing.assert_allclose(verdict.omega_radps, [10.0] * 4, rtol=1e-9, atol=0)
    v = make(source='velocity')
    assert v.check(T0, NAMES, SPEEDS, [math.nan] * 4).accepted


def test_position_mode_decreasing_angle_is_negative() -> None:
    v = make(source='position')
    position_check(v, 0, [5.0, 5.0, 5.0, 5.0])
    assert position_check(v, 10, [5.0, 4.999, 5.0, 5.0]).reason is DropReason.NEGATIVE
    assert position_check(v, 20, [5.0, 5.0, 5.0, 5.0]).accepted, 'standstill is 0 rad/s'


def test_position_mode_rejects_bad_angles_and_stamps() -> None:
    v = make(source='position')
    assert position_check(v, 0, [math.nan, 0.0, 0.0, 0.0]).reason is DropReason.NON_FINITE
    assert position_check(v, 0, [0.0] * 4).reason is DropReason.PRIMING
    assert position_check(v, 0, [0.1] * 4).reason is DropReason.STAMP_REPEATED
    assert position_check(v, -5, [0.1] * 4).reason is DropReason.STAMP_BACKWARDS
    assert position_check(v, 1, [0.1] * 4).reason is DropReason.RATE_LIMITED
    assert v.check(T0 + 10 * MS, NAMES, [], [0.1] * 3).reason is DropReason.MALFORMED
    assert position_check(v, 10, [0.1] * 4).accepted


def test_position_mode_gap_is_flagged() -> None:
    v = make(source='position', max_gap_s=0.1)
    position_check(v, 0, [0.0] * 4)
    verdict = position_check(v, 500, [5.0] * 4)
    assert verdict.gap_before
    np.testing.assert_allclose(verdict.omega_radps, [10.0] * 4, rtol=1e-9, atol=0)
    assert v.gaps == 1


def test_reconfigure_keeps_counters_and_stamp_and_uses_new_limits() -> None:
    v = make()
    good(v, 0)
    good(v, 0)
    good(v, 100, [500.0] * 4)
    v.reconfigure(EstimatorConfig(ingestion=IngestionParams(max_speed_radps=1000.0)))
    assert v.accepted == 1
    assert v.counts == {'stamp_repeated': 1, 'too_fast': 1}
    assert v.last_stamp_ns == T0
    assert good(v, 0).reason is DropReason.STAMP_REPEATED, 'stamp order survives a change'
    assert good(v, 100, [500.0] * 4).accepted
    assert v.ingestion.max_speed_radps == 1000.0


def test_reconfigure_into_position_mode_primes_again() -> None:
    v = make()
    good(v, 0)
    v.reconfigure(EstimatorConfig(ingestion=IngestionParams(source='position')))
    assert position_check(v, 10, [1.0] * 4).reason is DropReason.PRIMING
    assert position_check(v, 20, [1.5] * 4).accepted
    assert v.accepted == 2


def test_reconfigure_keeps_the_position_reference_when_source_and_names_stay() -> None:
    v = make(source='position')
    assert position_check(v, 10, [1.0] * 4).reason is DropReason.PRIMING
    v.reconfigure(EstimatorConfig(ingestion=IngestionParams(source='position',
                                                            max_speed_radps=900.0)))
    assert position_check(v, 20, [1.5] * 4).accepted, 'no second priming'
    renamed = WheelParams(names=('a', 'b', 'c', 'd'), braked=('a',), reference=('c', 'd'))
    v.reconfigure(EstimatorConfig(wheels=renamed,
                                  ingestion=IngestionParams(source='position')))
    verdict = v.check(T0 + 30_000_000, ['a', 'b', 'c', 'd'], [], [2.0] * 4)
    assert verdict.reason is DropReason.PRIMING, 'other wheels: their angles start again'


def test_verdict_holds_exactly_one_outcome() -> None:
    with pytest.raises(ValueError, match='either omega_radps or a reason'):
        Verdict(None, None)
    with pytest.raises(ValueError, match='either omega_radps or a reason'):
        Verdict(np.zeros(4), DropReason.NEGATIVE)


def test_reason_values_are_distinct_strings() -> None:
    values = [r.value for r in DropReason]
    assert len(set(values)) == len(values)
    assert 'rate_limited' in values


def test_wheel_samples_yields_only_accepted_rows() -> None:
    stamps = np.array([0, 10, 10, 5, 20, 21, 30, 500], dtype=np.int64) * MS
    omega = np.tile(np.array([[40.0, 30.0, 20.0, 10.0]]), (stamps.size, 1))
    omega[6, 1] = math.nan
    recording = VehicleRecording(('wheel_rr', 'wheel_rl', 'wheel_fr', 'wheel_fl'), stamps, omega)
    samples = list(wheel_samples(recording, EstimatorConfig()))
    assert [s.stamp_ns // MS for s in samples] == [0, 10, 20, 500]
    for s in samples:
        np.testing.assert_array_equal(s.omega_radps, [10.0, 20.0, 30.0, 40.0])


def test_wheel_samples_checks_speeds_in_position_mode_too() -> None:
    # a recording holds speeds, so its rows are never differentiated
    stamps = np.array([0, 10, 20], dtype=np.int64) * MS
    omega = np.full((3, 4), 12.0)
    recording = VehicleRecording(tuple(NAMES), stamps, omega)
    config = EstimatorConfig(ingestion=IngestionParams(source='position'))
    samples = list(wheel_samples(recording, config))
    assert len(samples) == 3
    np.testing.assert_array_equal(samples[0].omega_radps, [12.0] * 4)


def test_wheel_samples_missing_wheel_raises() -> None:
    recording = VehicleRecording(('a', 'b', 'c', 'd'), np.zeros(1, np.int64), np.zeros((1, 4)))
    with pytest.raises(KeyError, match='wheel_fl'):
        list(wheel_samples(recording, EstimatorConfig()))
