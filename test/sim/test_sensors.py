"""ABS tooth-wheel speed, timer quantisation and band-limited load noise."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from tirefriction_ros.sim.errors import ScenarioError
from tirefriction_ros.sim.sensors import (
    ToothWheel,
    abs_wheel_speed,
    band_limited_noise,
    edge_times,
    hermite_angle,
)

TEETH = 50
PITCH = 2 * math.pi / TEETH
PERIOD = 0.01  # 100 Hz wheel-speed samples
# pitches swept per sample period; not an integer, so the count of edges seen
# in a period is floor(L) or floor(L) + 1 and the span is L - 1 pitches on average
PITCHES_PER_PERIOD = 8.3
OMEGA = PITCHES_PER_PERIOD * PITCH / PERIOD  # about 104 rad/s, 32 m/s on a 0.31 m wheel


def perfect_ring() -> ToothWheel:
    return ToothWheel(TEETH, np.zeros(TEETH))


def constant_spin(omega: float, duration_s: float, dt_s: float = 1e-4) -> tuple[
    np.ndarray, np.ndarray
]:
    t = np.arange(round(duration_s / dt_s) + 1) * dt_s
    return t, omega * t


def samples(duration_s: float) -> np.ndarray:
    return np.arange(1, round(duration_s / PERIOD)) * PERIOD


# ---------------------------------------------------------------- edge times


def test_edge_times_of_a_perfect_ring_at_constant_speed() -> None:
    t, angle = constant_spin(OMEGA, 1.0)
    edges = edge_times(t, angle, perfect_ring(), 0.0)
    n = math.floor(OMEGA * 1.0 / PITCH) + 1
    assert edges.size == n, f'{edges.size} edges in 1 s, expected {n}'
    assert_allclose(edges, np.arange(n) * PITCH / OMEGA, rtol=1e-12, atol=1e-15,
                    err_msg='edge k at k pitch / omega')


def test_edge_times_carry_the_spacing_error() -> None:
    ring = ToothWheel.random(TEETH, 0.02, np.random.default_rng(3))
    t, angle = constant_spin(OMEGA, 0.5)
    edges = edge_times(t, angle, ring, 0.0)
    index = np.arange(edges.size) + (1 if ring.spacing_error_rad[0] < 0 else 0)
    expected = (index * PITCH + ring.spacing_error_rad[index % TEETH]) / OMEGA
    assert_allclose(edges, expected, rtol=1e-12, atol=1e-15, err_msg='edge k at angle k p + e_k')


def test_edge_times_are_quantised_down_to_the_timer() -> None:
    resolution = 1e-5
    ring = ToothWheel.random(TEETH, 0.01, np.random.default_rng(4))
    t, angle = constant_spin(OMEGA, 0.5)
    exact = edge_times(t, angle, ring, 0.0)
    quantised = edge_times(t, angle, ring, resolution)
    ticks = quantised / resolution
    assert_allclose(ticks, np.round(ticks), rtol=0, atol=1e-6, err_msg='multiples of the tick')
    lag = exact - quantised
    assert np.all((lag >= -1e-15) & (lag < resolution)), f'lag range {lag.min()}, {lag.max()}'
    assert lag.max() > 0.5 * resolution, f'quantisation not applied: max lag {lag.max()}'


# ---------------------------------------------------------------- ABS wheel speed


def test_abs_speed_exact_for_a_perfect_ring() -> None:
    for omega in (OMEGA, 37.3, 12.9 * PITCH / PERIOD):
        t, angle = constant_spin(omega, 2.0)
        edges = edge_times(t, angle, perfect_ring(), 0.0)
        st = samples(2.0)
        speed = abs_wheel_speed(edges, st, PITCH)
        has_edges = np.searchsorted(edges, st, side='right') >= 2
        assert has_edges.sum() > 150, f'omega {omega}: too few samples with edges'
        assert_allclose(speed[has_edges], omega, rtol=1e-9, err_msg=f'omega {omega}')
        assert_array_equal(speed[~has_edges], 0.0, err_msg=f'omega {omega}: before two edges')


def test_abs_speed_reads_zero_before_two_edges() -> None:
    # 2 rad/s: the edges come at 0 and pitch / 2 = 63 ms
    t, angle = constant_spin(2.0, 0.3)
    edges = edge_times(t, angle, perfect_ring(), 0.0)
    st = samples(0.3)
    speed = abs_wheel_speed(edges, st, PITCH)
    early = st < edges[1]
    assert early.sum() == 6, f'{early.sum()} samples before the second edge'
    assert_array_equal(speed[early], 0.0, err_msg='speed before two edges')
    # fewer than two edges per period: one pitch over the larger of the last edge interval
    # and the time since the last edge, which at constant speed never exceeds the speed
    assert np.all(speed[~early] > 0), 'no speed after two edges'
    assert np.all(speed[~early] <= 2.0 * (1 + 1e-9)), 'reads above the true speed'


def test_abs_speed_error_from_tooth_spacing() -> None:
    # The speed of a period is N p / (t_last - t_first) with N pitches between the first and
    # last edge. Edge angle errors e_f, e_l (rad) shift those times by e / omega, so
    #   omega_hat / omega - 1 = -(e_l - e_f) / (N p + e_l - e_f) ~ -(e_l - e_f) / (N p).
    # With e iid of std sigma p, the relative error has std sqrt(2) sigma / N, N about
    # L - 1 = 7.3 here, the edges per period less one; and |e| <= e_max bounds it by
    # 2 e_max / (N_min p - 2 e_max), N_min = 7 pitches.
    sigma = 0.01
    t, angle = constant_spin(OMEGA, 3.0)
    st = samples(3.0)
    errors, bounds = [], []
    for seed in range(5):
        ring = ToothWheel.random(TEETH, sigma, np.random.default_rng([seed, 9]))
        speed = abs_wheel_speed(edge_times(t, angle, ring, 0.0), st, PITCH)
        rel = speed[1:] / OMEGA - 1.0
        e_max = np.abs(ring.spacing_error_rad).max()
        bound = 2 * e_max / (7 * PITCH - 2 * e_max)
        assert np.abs(rel).max() <= bound, f'ring {seed}: error {np.abs(rel).max()} > {bound}'
        errors.append(rel)
        bounds.append(bound)
    rel = np.concatenate(errors)
    estimate = math.sqrt(2) * sigma / (PITCHES_PER_PERIOD - 1)
    assert 0.5 * estimate < rel.std() < 2.0 * estimate, f'std {rel.std()} vs {estimate}'
    # every tooth pair is visited alike, so the errors average out
    assert abs(rel.mean()) < 0.1 * estimate, f'mean error {rel.mean()}'
    assert np.abs(rel).max() > 0.2 * min(bounds), 'spacing errors have no effect'


def test_abs_speed_error_from_timer_quantisation() -> None:
    # Both edge times are floored to the tick q, so the span t_l - t_f is off by less than
    # q and |omega_hat / omega - 1| < q / (span - q). The span is at least N_min = 7
    # pitches at this speed, 7 / 8.3 of the period: about 1.2 q / T in all.
    resolution = 1e-5
    t, angle = constant_spin(OMEGA, 3.0)
    st = samples(3.0)
    speed = abs_wheel_speed(edge_times(t, angle, perfect_ring(), resolution), st, PITCH)
    rel = np.abs(speed[1:] / OMEGA - 1.0)
    span_min = 7 * PITCH / OMEGA
    bound = resolution / (span_min - resolution)
    assert bound < 1.2 * resolution / PERIOD
    assert rel.max() < bound, f'quantisation error {rel.max()} above {bound}'
    assert rel.max() > 0.2 * bound, f'quantisation error {rel.max()} implausibly small'


def test_abs_speed_of_a_wheel_that_stops() -> None:
    # omega = omega0 (1 - t / t_stop) until t_stop, then the wheel is locked
    omega0, t_stop, duration = 60.0, 1.5, 3.5
    t = np.arange(round(duration / 1e-5) + 1) * 1e-5
    moving = np.minimum(t, t_stop)
    angle = omega0 * (moving - moving**2 / (2 * t_stop))
    edges = edge_times(t, angle, perfect_ring(), 0.0)
    st = samples(duration)
    speed = abs_wheel_speed(edges, st, PITCH)

    def truth(x: np.ndarray) -> np.ndarray:
        return omega0 * np.clip(1.0 - x / t_stop, 0.0, None)

    # while at least 3 edges fall in a period, the reading is a mean speed over part of the
    # past period, so it lies between the true speeds at its ends
    fast = truth(st) > 3 * PITCH / PERIOD
    assert fast.sum() > 40
    assert np.all(speed[fast] <= truth(st[fast] - PERIOD) * (1 + 1e-6)), 'above the past speed'
    assert np.all(speed[fast] >= truth(st[fast]) * (1 - 1e-6)), 'below the present speed'
    stopped = st > t_stop
    after = speed[stopped]
    assert np.all(np.diff(after) <= 0), 'speed rises after the wheel stopped'
    assert np.all(after > 0), 'a stopped wheel is bounded, not cut to 0'
    # the bound one pitch over the time since the last edge
    assert_allclose(after[-1], PITCH / (st[-1] - edges[-1]), rtol=1e-12, err_msg='last reading')
    assert after[-1] < 0.005 * omega0, f'last reading {after[-1]} not near 0'


def test_abs_speed_without_edges_is_zero() -> None:
    st = samples(0.2)
    assert_array_equal(abs_wheel_speed(np.zeros(0), st, PITCH), np.zeros(st.size))


# ---------------------------------------------------------------- tone ring


@pytest.mark.parametrize('teeth', [3, 0, -10])
def test_tooth_wheel_needs_four_teeth(teeth: int) -> None:
    with pytest.raises(ScenarioError, match=f'teeth must be at least 4, got {teeth}'):
        ToothWheel.random(teeth, 0.01, np.random.default_rng(0))


def test_tooth_wheel_random() -> None:
    assert ToothWheel.random(4, 0.01, np.random.default_rng(0)).spacing_error_rad.shape == (4,)
    ring = ToothWheel.random(20_000, 0.01, np.random.default_rng(5))
    assert_allclose(ring.pitch_rad, 2 * math.pi / 20_000, rtol=1e-15)
    assert_allclose(ring.spacing_error_rad.std(), 0.01 * ring.pitch_rad, rtol=0.03,
                    err_msg='edge error std is spacing_error pitches')
    again = ToothWheel.random(20_000, 0.01, np.random.default_rng(5))
    assert_array_equal(again.spacing_error_rad, ring.spacing_error_rad, err_msg='seeded')


# ---------------------------------------------------------------- load ripple


@pytest.mark.parametrize(('corner_hz', 'dt_s', 'std'), [(8.0, 5e-4, 0.03), (50.0, 1e-3, 2.0)])
def test_band_limited_noise_std_and_bandwidth(corner_hz: float, dt_s: float, std: float) -> None:
    n = 200_000
    x = band_limited_noise(n, dt_s, std, corner_hz, np.random.default_rng(21))
    case = f'corner {corner_hz} Hz, dt {dt_s} s'
    assert x.shape == (n,)
    assert_allclose(x.std(), std, rtol=0.1, err_msg=case)
    assert abs(x.mean()) < 0.1 * std, f'{case}: mean {x.mean()}'
    lag1 = np.corrcoef(x[:-1], x[1:])[0, 1]
    assert_allclose(lag1, math.exp(-2 * math.pi * corner_hz * dt_s), atol=0.01, err_msg=case)


def test_band_limited_noise_is_seeded_and_trivial_cases() -> None:
    a = band_limited_noise(1000, 5e-4, 0.03, 8.0, np.random.default_rng(2))
    b = band_limited_noise(1000, 5e-4, 0.03, 8.0, np.random.default_rng(2))
    c = band_limited_noise(1000, 5e-4, 0.03, 8.0, np.random.default_rng(3))
    assert_array_equal(a, b, err_msg='same seed')
    assert not np.allclose(a, c), 'another seed gives the same noise'
    assert_array_equal(band_limited_noise(10, 5e-4, 0.0, 8.0, np.random.default_rng(0)),
                       np.zeros(10))
    assert band_limited_noise(0, 5e-4, 1.0, 8.0, np.random.default_rng(0)).shape == (0,)


def test_band_limited_noise_starts_in_steady_state() -> None:
    rng = np.random.default_rng(17)
    first = np.array([band_limited_noise(2, 5e-4, 1.0, 8.0, rng)[0] for _ in range(4000)])
    # the variance estimate of 4000 normal draws has a relative std of sqrt(2/4000) = 2.2 %
    assert_allclose(first.var(), 1.0, rtol=0.1, err_msg='variance of the first sample')


def abs_wheel_speed_by_sample(
    edges_s: np.ndarray, sample_times_s: np.ndarray, pitch_rad: float
) -> np.ndarray:
    """The sample-by-sample loop that `abs_wheel_speed` vectorises."""
    out = np.zeros(sample_times_s.shape)
    upto = np.searchsorted(edges_s, sample_times_s, side='right')
    first_period = np.median(np.diff(sample_times_s))
    period = np.diff(sample_times_s, prepend=sample_times_s[0] - first_period)
    start = np.searchsorted(edges_s, sample_times_s - period, side='right')
    for k, (lo, hi) in enumerate(zip(start, upto, strict=True)):
        if hi - lo >= 2:
            out[k] = (hi - 1 - lo) * pitch_rad / (edges_s[hi - 1] - edges_s[lo])
        elif hi >= 2:
            span = edges_s[hi - 1] - edges_s[hi - 2]
            since = sample_times_s[k] - edges_s[hi - 1]
            out[k] = pitch_rad / max(span, since)
    return out


@pytest.mark.parametrize('n_edges', [0, 1, 2, 30, 3000])
def test_abs_speed_equals_the_sample_by_sample_loop(n_edges: int) -> None:
    # edges dense and sparse by turns, so that every branch is taken
    rng = np.random.default_rng(n_edges)
    edges = np.sort(rng.uniform(0.0, 3.0, n_edges) ** 2 / 3.0)
    st = samples(3.0)
    assert_array_equal(abs_wheel_speed(edges, st, PITCH),
                       abs_wheel_speed_by_sample(edges, st, PITCH))


def test_hermite_angle_is_exact_for_a_cubic_and_keeps_the_nodes() -> None:
    t = np.linspace(0.0, 1.0, 11)
    angle, omega = 3 * t + t**2 - 0.5 * t**3, 3 + 2 * t - 1.5 * t**2
    t_fine, fine = hermite_angle(t, angle, omega, 4)
    assert_allclose(t_fine, np.linspace(0.0, 1.0, 41), rtol=0, atol=1e-15)
    assert_allclose(fine, 3 * t_fine + t_fine**2 - 0.5 * t_fine**3, rtol=1e-13)
    assert_array_equal(fine[::4], angle)
    same_t, same = hermite_angle(t, angle, omega, 1)
    assert same_t is t and same is angle
    with pytest.raises(ValueError, match='at least 1'):
        hermite_angle(t, angle, omega, 0)


def test_hermite_angle_is_monotone_over_trapezoidal_steps() -> None:
    # speeds that jump to and from zero, the angle their trapezoid
    rng = np.random.default_rng(8)
    omega = np.where(rng.uniform(size=200) < 0.3, 0.0, rng.uniform(0.0, 80.0, 200))
    t = np.arange(200) * 2.5e-3
    angle = np.concatenate([[0.0], np.cumsum(0.5 * 2.5e-3 * (omega[:-1] + omega[1:]))])
    _, fine = hermite_angle(t, angle, omega, 5)
    assert np.all(np.diff(fine) >= -1e-12), 'the angle turns back between steps'
