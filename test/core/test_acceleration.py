from __future__ import annotations

import numpy as np
import pytest

from tirefriction_ros.core.acceleration import (
    StreamingDifferentiator,
    StreamingSmoother,
    derivative_taps,
    differentiate,
    matched_taps,
)


def test_differentiate_is_exact_for_a_quadratic() -> None:
    t = np.arange(200) * 0.01
    x = 2.0 + 3.0 * t - 1.5 * t**2
    np.testing.assert_allclose(differentiate(x, 0.01, 21, 2), 3.0 - 3.0 * t, rtol=0, atol=1e-9,
                               err_msg='SG derivative of a quadratic')


def test_differentiate_smooths_noise_better_than_raw_differences() -> None:
    rng = np.random.default_rng(11)
    t = np.arange(2000) * 0.01
    x = 20.0 - 0.5 * t + rng.normal(0.0, 0.01, t.size)
    sg = differentiate(x, 0.01, 21, 2)[50:-50]
    raw = np.diff(x)[50:-50] / 0.01
    assert np.std(sg + 0.5) < 0.05 * np.std(raw + 0.5)


def test_streaming_equals_batch_in_the_interior() -> None:
    rng = np.random.default_rng(3)
    t = np.arange(300) * 0.01
    x = np.column_stack([np.sin(t), rng.normal(size=t.size)])
    batch = differentiate(x, 0.01, 11, 2)
    stream = StreamingDifferentiator(11, 2)
    out = [stream.push(ti, xi) for ti, xi in zip(t, x, strict=True)]
    assert all(o is None for o in out[:10])
    got = np.array(out[10:])
    # output k belongs to sample k - 5, the middle of the window
    np.testing.assert_allclose(got, batch[5:-5], rtol=1e-10, atol=1e-10,
                               err_msg='streaming vs batch Savitzky-Golay')


def test_streaming_takes_the_spacing_from_the_stamps() -> None:
    stream = StreamingDifferentiator(5, 1)
    t = 100.0 + np.arange(5) * 0.02
    for ti in t[:-1]:
        stream.push(ti, [4.0 * ti])
    np.testing.assert_allclose(stream.push(t[-1], [4.0 * t[-1]]), [4.0], rtol=1e-9)


@pytest.mark.parametrize(('window', 'order', 'match'), [(4, 2, 'odd'), (1, 0, 'odd'),
                                                        (5, 5, 'polyorder')])
def test_bad_windows_are_refused(window: int, order: int, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        StreamingDifferentiator(window, order)


def test_differentiate_checks_its_arguments() -> None:
    with pytest.raises(ValueError, match='dt_s'):
        differentiate(np.zeros(30), 0.0)
    with pytest.raises(ValueError, match='at least window'):
        differentiate(np.zeros(5), 0.01, 11)


@pytest.mark.parametrize(('window', 'order'), [(21, 2), (11, 3), (5, 1)])
def test_ring_buffer_equals_scipy_savgol_derivative(window: int, order: int) -> None:
    from scipy.signal import savgol_filter

    rng = np.random.default_rng(7)
    dt_s = 0.01
    x = np.cumsum(rng.normal(0.0, 1.0, (300, 5)), axis=0)
    expected = savgol_filter(x, window, order, deriv=1, delta=dt_s, axis=0)
    stream = StreamingDifferentiator(window, order)
    buffer = None
    half = (window - 1) // 2
    for n in range(x.shape[0]):
        out = stream.push(n * dt_s, x[n])
        if n < window - 1:
            assert out is None
            continue
        buffer = stream._ring._values if buffer is None else buffer
        assert stream._ring._values is buffer, 'the ring buffer is allocated once'
        np.testing.assert_allclose(out, expected[n - half], rtol=1e-9, atol=1e-9,
                                   err_msg=f'sample {n}, window {window}, order {order}')


def test_ring_buffer_restarts_after_reset() -> None:
    from scipy.signal import savgol_filter

    x = np.sin(np.arange(60) * 0.1)
    expected = savgol_filter(x, 7, 2, deriv=1, delta=0.01)
    stream = StreamingDifferentiator(7, 2)
    for n in range(20):
        stream.push(n * 0.01, [x[n] + 100.0])  # history that must not leak
    stream.reset()
    outs = [stream.push(n * 0.01, [x[n]]) for n in range(30, 60)]
    assert all(o is None for o in outs[:6])
    np.testing.assert_allclose([o[0] for o in outs[6:]], expected[33:57], rtol=1e-9,
                               atol=1e-9)


@pytest.mark.parametrize(('window', 'order'), [(5, 1), (11, 2), (21, 2), (7, 3), (9, 4)])
def test_numpy_taps_equal_scipy_savgol_coeffs(window: int, order: int) -> None:
    from scipy.signal import savgol_coeffs

    from tirefriction_ros.core.acceleration import derivative_taps

    np.testing.assert_allclose(derivative_taps(window, order),
                               savgol_coeffs(window, order, deriv=1, use='dot'), atol=1e-12)


@pytest.mark.parametrize(('window', 'order'), [(5, 2), (9, 2), (11, 3)])
def test_numpy_smoothing_taps_equal_scipy_savgol_coeffs(window: int, order: int) -> None:
    from scipy.signal import savgol_coeffs

    from tirefriction_ros.core.acceleration import savgol_taps

    np.testing.assert_allclose(savgol_taps(window, order, 0),
                               savgol_coeffs(window, order, deriv=0, use='dot'), atol=1e-12)


@pytest.mark.parametrize(('window', 'polyorder'), [(5, 1), (11, 2), (41, 2), (41, 3)])
def test_matched_taps_are_a_symmetric_weighting(window: int, polyorder: int) -> None:
    taps = matched_taps(window, polyorder)
    assert taps.shape == (window,)
    assert taps.sum() == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(taps, taps[::-1], atol=1e-12)
    if polyorder <= 2:
        assert (taps >= 0).all()


def test_the_matched_mean_of_a_rate_is_the_derivative_of_its_integral() -> None:
    """What the differentiator makes of a speed, the matched taps make of its rate.

    The rate bends at the window's middle, as a braking's deceleration does
    when the brakes come on: the differentiator smears the bend, and so do
    the matched taps, where the rate's own middle value does not.
    """
    dt, w = 0.01, 41
    t = np.arange(w) * dt
    rate = np.where(t < t[w // 2], -0.2, -0.2 - 8.0 * (t - t[w // 2]))
    # the speed whose samples' differences are the rate at the midpoints
    speed = np.concatenate([[20.0], 20.0 + np.cumsum(0.5 * (rate[1:] + rate[:-1]) * dt)])
    derivative = float(derivative_taps(w, 2) @ speed / dt)
    matched = float(matched_taps(w, 2) @ rate)
    assert abs(derivative - rate[w // 2]) > 0.05
    assert matched == pytest.approx(derivative, abs=0.005)


def test_streaming_smoother_is_the_weighted_mean_of_each_window() -> None:
    rng = np.random.default_rng(5)
    x = rng.normal(size=(60, 3))
    taps = matched_taps(9, 2)
    smoother = StreamingSmoother(taps)
    out = [smoother.push(row) for row in x]
    assert all(v is None for v in out[:8])
    expected = np.array([taps @ x[i:i + 9] for i in range(52)])
    np.testing.assert_array_equal(np.array(out[8:]), expected)
    smoother.reset()
    assert smoother.push(x[0]) is None
