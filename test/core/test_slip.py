from __future__ import annotations

import numpy as np
import pytest

from tirefriction_ros.core.slip import reference_speed, slip


def test_slip_is_zero_when_wheel_and_ground_agree() -> None:
    np.testing.assert_allclose(slip([0.5, 10.0, 33.0], [0.5, 10.0, 33.0]), 0.0, atol=0)


def test_braking_slip_is_negative_and_normalised_by_ground_speed() -> None:
    # (19 - 20) / max(19, 20) = -0.05
    np.testing.assert_allclose(slip(19.0, 20.0), -0.05, rtol=1e-15, err_msg='braking')


def test_locked_wheel_has_slip_minus_one() -> None:
    np.testing.assert_allclose(slip(0.0, 20.0), -1.0, rtol=0, err_msg='wheel lock limit')


def test_traction_slip_is_positive_and_spinning_at_standstill_is_plus_one() -> None:
    # (21 - 20) / max(21, 20) = 1/21
    np.testing.assert_allclose(slip(21.0, 20.0), 1.0 / 21.0, rtol=1e-15, err_msg='traction')
    np.testing.assert_allclose(slip(5.0, 0.0), 1.0, rtol=0, err_msg='spin at standstill')


def test_slip_is_bounded_and_antisymmetric_in_the_speed_ratio() -> None:
    rng = np.random.default_rng(4)
    wheel = rng.uniform(0.0, 40.0, 1000)
    ground = rng.uniform(0.0, 40.0, 1000)
    s = slip(wheel, ground)
    assert np.all((s >= -1.0) & (s <= 1.0))
    # swapping the speeds flips the sign of Eq. 4
    np.testing.assert_allclose(slip(ground, wheel), -s, rtol=1e-12, atol=1e-15)


def test_standstill_gives_zero_not_nan() -> None:
    assert float(slip(0.0, 0.0)) == 0.0


def test_negative_speed_is_an_error() -> None:
    with pytest.raises(ValueError, match='non-negative'):
        slip(-1.0, 2.0)


def test_reference_speed_averages_the_reference_wheels() -> None:
    omega = np.array([[10.0, 11.0, 50.0, 52.0], [0.0, 0.0, 40.0, 40.0]])
    radius = np.array([0.3, 0.3, 0.5, 0.4])
    # row 0: (50*0.5 + 52*0.4) / 2 = 22.9
    np.testing.assert_allclose(reference_speed(omega, radius, [2, 3]), [22.9, 18.0], rtol=1e-12)


def test_reference_speed_needs_a_wheel() -> None:
    with pytest.raises(ValueError, match='reference'):
        reference_speed([1.0, 1.0, 1.0, 1.0], 0.3, [])
