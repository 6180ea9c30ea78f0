"""Sensor records of one drive, as plain arrays: what a bag holds and the simulator makes."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from tirefriction_ros.interfaces import NS_PER_S

if TYPE_CHECKING:
    from numpy.typing import NDArray


def _empty_stamps() -> NDArray[np.int64]:
    return np.zeros(0, dtype=np.int64)


def _empty_values() -> NDArray[np.float64]:
    return np.zeros(0, dtype=np.float64)


@dataclass(frozen=True)
class VehicleRecording:
    """Time series of the vehicle-side input topics.

    Attributes
    ----------
    wheel_names : tuple of str
        Names of the columns of `omega_radps`.
    wheel_stamps_ns : ndarray of int64, shape (n,)
        Measurement stamps of the wheel-speed samples, ns, rising.
    omega_radps : ndarray, shape (n, n_wheels)
        Wheel angular speeds, rad/s.
    imu_stamps_ns : ndarray of int64, shape (m,)
        IMU stamps, ns; empty without an IMU.
    imu_accel_mps2 : ndarray, shape (m,)
        Forward acceleration, m/s^2.
    ref_stamps_ns : ndarray of int64, shape (q,)
        Ground-speed reference stamps, ns; empty without one.
    ref_speed_mps : ndarray, shape (q,)
        Ground speed, m/s.
    brake_stamps_ns : ndarray of int64, shape (b,)
        Brake-torque stamps, ns; empty when no brake torque is published.
    brake_nm : ndarray, shape (b, n_wheels)
        Brake torque per wheel, N m, columns as `omega_radps`.
    truth_mu_max : float or None
        True mu_max under the braked wheel (simulator only); the last value
        when it changes during the recording.
    truth_stamps_ns, truth_series : ndarray, shape (p,)
        Every truth value with its stamp, ns; empty when only
        ``truth_mu_max`` is known.
    """

    wheel_names: tuple[str, ...]
    wheel_stamps_ns: NDArray[np.int64]
    omega_radps: NDArray[np.float64]
    imu_stamps_ns: NDArray[np.int64] = field(default_factory=_empty_stamps)
    imu_accel_mps2: NDArray[np.float64] = field(default_factory=_empty_values)
    ref_stamps_ns: NDArray[np.int64] = field(default_factory=_empty_stamps)
    ref_speed_mps: NDArray[np.float64] = field(default_factory=_empty_values)
    truth_mu_max: float | None = None
    brake_stamps_ns: NDArray[np.int64] = field(default_factory=_empty_stamps)
    brake_nm: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 4)))
    truth_stamps_ns: NDArray[np.int64] = field(default_factory=_empty_stamps)
    truth_series: NDArray[np.float64] = field(default_factory=_empty_values)

    def __post_init__(self) -> None:
        n = self.wheel_stamps_ns.shape[0]
        if self.omega_radps.shape != (n, len(self.wheel_names)):
            msg = (
                f'omega_radps must have shape ({n}, {len(self.wheel_names)}), '
                f'got {self.omega_radps.shape}'
            )
            raise ValueError(msg)
        if self.imu_stamps_ns.shape != self.imu_accel_mps2.shape:
            msg = 'imu_stamps_ns and imu_accel_mps2 differ in length'
            raise ValueError(msg)
        if self.truth_stamps_ns.shape != self.truth_series.shape:
            msg = 'truth_stamps_ns and truth_series differ in length'
            raise ValueError(msg)
        if self.brake_nm.shape != (self.brake_stamps_ns.shape[0], len(self.wheel_names)) and (
            self.brake_stamps_ns.size
        ):
            msg = (
                f'brake_nm must have shape ({self.brake_stamps_ns.shape[0]}, '
                f'{len(self.wheel_names)}), got {self.brake_nm.shape}'
            )
            raise ValueError(msg)
        if self.ref_stamps_ns.shape != self.ref_speed_mps.shape:
            msg = 'ref_stamps_ns and ref_speed_mps differ in length'
            raise ValueError(msg)

    def truth_at(self, stamp_ns: int) -> float | None:
        """The true mu_max in force at ``stamp_ns``: the last value stamped before it."""
        if self.truth_stamps_ns.size == 0:
            return self.truth_mu_max
        index = int(np.searchsorted(self.truth_stamps_ns, stamp_ns, side='right')) - 1
        return float(self.truth_series[max(index, 0)])

    @property
    def duration_s(self) -> float:
        """Time from the first to the last wheel-speed sample, s."""
        if self.wheel_stamps_ns.size < 2:
            return 0.0
        return float(self.wheel_stamps_ns[-1] - self.wheel_stamps_ns[0]) / NS_PER_S

    def columns(self, names: tuple[str, ...]) -> NDArray[np.float64]:
        """Wheel speeds with columns in the order of ``names``, rad/s.

        Raises
        ------
        KeyError
            If a name is not recorded.
        """
        index = [self.wheel_names.index(n) for n in names]
        return self.omega_radps[:, index]
