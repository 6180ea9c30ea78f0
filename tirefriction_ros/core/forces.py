"""Traction force observer, normal-force model and friction coefficient.

Eq. (2), (9), (10) and (11) of [1]_.

References
----------
.. [1] S. Mueller, M. Uchanski, K. Hedrick, "Estimation of the Maximum
   Tire-Road Friction Coefficient", ASME JDSMC 125 (2003) 607-617.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from tirefriction_ros.core.params import GRAVITY_MPS2
from tirefriction_ros.interfaces import NS_PER_S

if TYPE_CHECKING:
    from collections.abc import Sequence

    from numpy.typing import ArrayLike, NDArray

    from tirefriction_ros.core.params import VehicleParams

#: Below this normal force, N, mu is undefined (a wheel in the air).
MIN_NORMAL_FORCE_N = 1.0


def friction_coefficient(fx_n: ArrayLike, nz_n: ArrayLike) -> NDArray[np.float64]:
    r"""Normalised traction force of a wheel, Eq. (2) of [1]_.

    Parameters
    ----------
    fx_n : array_like
        Longitudinal tire force, N; negative when braking.
    nz_n : array_like
        Normal force, N.

    Returns
    -------
    mu : ndarray
        :math:`\mu = F_x / N_z`; NaN where :math:`N_z` is below 1 N.

    Notes
    -----
    .. math:: \mu = \frac{F_x}{N_z}

    Examples
    --------
    >>> from tirefriction_ros.core.forces import friction_coefficient
    >>> float(friction_coefficient(-2000.0, 4000.0))
    -0.5
    """
    fx = np.asarray(fx_n, dtype=np.float64)
    nz = np.asarray(nz_n, dtype=np.float64)
    loaded = nz >= MIN_NORMAL_FORCE_N
    return np.where(loaded, fx / np.where(loaded, nz, 1.0), np.nan)


def resistance_force(speed_mps: ArrayLike, vehicle: VehicleParams) -> NDArray[np.float64]:
    r"""Drag plus rolling resistance, :math:`F_d + F_r` of Eq. (10) of [1]_, N.

    Notes
    -----
    .. math:: F_d + F_r = c_d v^2 + f_r m g
    """
    v = np.asarray(speed_mps, dtype=np.float64)
    return vehicle.drag_coefficient_kgpm * v**2 + vehicle.rolling_resistance * (
        vehicle.mass_kg * GRAVITY_MPS2
    )


def total_traction_force(
    accel_mps2: ArrayLike, speed_mps: ArrayLike, vehicle: VehicleParams
) -> NDArray[np.float64]:
    r"""Sum of the four tire forces from Newton's law, Eq. (10) of [1]_.

    Parameters
    ----------
    accel_mps2 : array_like
        Longitudinal acceleration :math:`\dot u_x`, m/s^2.
    speed_mps : array_like
        Ground speed v, m/s.
    vehicle : VehicleParams
        Mass, drag and rolling resistance.

    Returns
    -------
    force : ndarray
        :math:`F_{11}+F_{12}+F_{21}+F_{22}`, N.

    Notes
    -----
    .. math:: m \dot u_x = F_{11}+F_{12}+F_{21}+F_{22} - F_d - F_r
    """
    a = np.asarray(accel_mps2, dtype=np.float64)
    return vehicle.mass_kg * a + resistance_force(speed_mps, vehicle)


def free_wheel_force(
    omega_dot_radps2: ArrayLike, vehicle: VehicleParams
) -> NDArray[np.float64]:
    r"""Tire force of a free-rolling wheel from its spin rate change, N.

    The free-wheel term of Eq. (11) of [1]_. A free wheel obeys
    :math:`J\dot\omega = -rF`, so while the vehicle slows down its inertia
    pushes forward with :math:`F = -J\dot\omega/r`.

    Examples
    --------
    >>> from tirefriction_ros.core.params import VehicleParams
    >>> from tirefriction_ros.core.forces import free_wheel_force
    >>> p = VehicleParams(wheel_inertia_kgm2=1.0, wheel_radius_m=0.5)
    >>> float(free_wheel_force(-10.0, p))
    20.0
    """
    return (
        -vehicle.wheel_inertia_kgm2
        * np.asarray(omega_dot_radps2, dtype=np.float64)
        / vehicle.wheel_radius_m
    )


def braked_wheel_force(
    accel_mps2: ArrayLike,
    speed_mps: ArrayLike,
    omega_dot_free_radps2: ArrayLike,
    vehicle: VehicleParams,
) -> NDArray[np.float64]:
    r"""Tire force of the braked wheels together, Eq. (11) of [1]_.

    Parameters
    ----------
    accel_mps2 : array_like, shape (...)
        Longitudinal acceleration, m/s^2.
    speed_mps : array_like, shape (...)
        Ground speed, m/s.
    omega_dot_free_radps2 : array_like, shape (..., n_free)
        Angular acceleration of each wheel that is not braked, rad/s^2.
    vehicle : VehicleParams
        Vehicle parameters.

    Returns
    -------
    force : ndarray, shape (...)
        Summed force of the braked wheels, N; negative when braking.

    Notes
    -----
    Eq. (10) less the free wheels' forces :math:`-J\dot\omega/r`:

    .. math::
        F_{11} = m\dot u_x + \sum_{ij \ne 11} \frac{J_{ij}\dot\omega_{ij}}{r_{ij}}
                 + F_d + F_r

    With free rolling, :math:`\dot\omega_{ij} = \dot u_x / r_{ij}`, this is the
    paper's :math:`(m + \sum J_{ij}/r_{ij}^2)\dot u_x + F_d + F_r`: the braked
    wheel also decelerates the spinning mass of the others.

    Examples
    --------
    A coasting vehicle whose deceleration is all drag and rolling
    resistance has no brake force:

    >>> from tirefriction_ros.core.params import VehicleParams
    >>> from tirefriction_ros.core.forces import braked_wheel_force, resistance_force
    >>> p = VehicleParams()
    >>> a = -float(resistance_force(20.0, p)) / p.mass_kg
    >>> round(float(braked_wheel_force(a, 20.0, [0.0, 0.0, 0.0], p)), 9)
    0.0
    """
    free = free_wheel_force(omega_dot_free_radps2, vehicle)
    total = total_traction_force(accel_mps2, speed_mps, vehicle)
    braked: NDArray[np.float64] = total - free.sum(axis=-1)
    return braked


class SuspensionModel:
    r"""Heave and pitch model of the sprung mass giving the four normal forces, Eq. (9).

    The states are body heave :math:`u_z` (up positive) and pitch
    :math:`\theta_y` (nose down positive) with their rates. The input is the
    summed tire force; acting below the centre of gravity it pitches the
    body, and the springs and dampers carry the load to the axles.

    Parameters
    ----------
    vehicle : VehicleParams
        Geometry, masses, springs and dampers.

    Notes
    -----
    Per corner, front and rear,

    .. math::
        N_{1j} = N^0_{1} + c_f(l_f\theta_y - u_z) + d_f(l_f\dot\theta_y - \dot u_z)

        N_{2j} = N^0_{2} + c_r(-l_r\theta_y - u_z) + d_r(-l_r\dot\theta_y - \dot u_z)

    with static loads :math:`N^0_1 = mgl_r/2L` and :math:`N^0_2 = mgl_f/2L`,
    and the body obeys
    :math:`m_b\ddot u_z = 2\Delta F_f + 2\Delta F_r`,
    :math:`I_y\ddot\theta_y = -2l_f\Delta F_f + 2l_r\Delta F_r - h\sum F_x`.
    In steady state this is the classic load transfer
    :math:`\Delta N_f = -h\sum F_x / 2L`. The model is discretised exactly for
    a zero-order-hold input, so any step size is stable.
    """

    def __init__(self, vehicle: VehicleParams) -> None:
        p = vehicle
        self.vehicle = p
        weight = p.mass_kg * GRAVITY_MPS2
        self.static_n = np.array(
            [weight * p.cg_to_rear_m / (2 * p.wheelbase_m)] * 2
            + [weight * p.cg_to_front_m / (2 * p.wheelbase_m)] * 2
        )
        cf, df = p.front_spring_npm, p.front_damper_nspm
        cr, dr = p.rear_spring_npm, p.rear_damper_nspm
        lf, lr = p.cg_to_front_m, p.cg_to_rear_m
        # output rows: dynamic corner force per wheel = C x
        front = np.array([-cf, -df, cf * lf, df * lf])
        rear = np.array([-cr, -dr, -cr * lr, -dr * lr])
        self.output = np.vstack([front, front, rear, rear])
        mb, iy = p.sprung_mass_kg, p.pitch_inertia_kgm2
        a = np.zeros((4, 4))
        a[0, 1] = 1.0
        a[2, 3] = 1.0
        a[1] = 2.0 * (front + rear) / mb
        a[3] = 2.0 * (-lf * front + lr * rear) / iy
        b = np.array([0.0, 0.0, 0.0, -p.cg_height_m / iy])
        self._a, self._b = a, b
        # A = V diag(lam) V^-1, once: then exp(A dt) costs a handful of small products
        self._lam, self._v = np.linalg.eig(a)
        self._v_inv = np.linalg.solve(self._v, np.eye(4))
        self._a_inv_b = np.linalg.solve(a, b)
        self._cache: dict[int, tuple[NDArray[np.float64], NDArray[np.float64]]] = {}
        self.state = np.zeros(4)

    @property
    def continuous(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        r"""The continuous model :math:`\dot x = Ax + bF`: copies of ``(A, b)``."""
        return self._a.copy(), self._b.copy()

    def reset(self) -> None:
        """Return to the static equilibrium."""
        self.state = np.zeros(4)

    def _discrete(self, dt_s: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The zero-order-hold discretisation ``(Ad, Bd)`` for a step of ``dt_s``.

        Stamps with jitter give a new step at every sample, so this is a
        closed form from the eigendecomposition of A made once, not a fresh
        ``expm`` (equal to ``scipy.linalg.expm`` of the augmented matrix to
        1e-9, tested). The last few steps are cached, for regular stamps.
        """
        key = round(dt_s * NS_PER_S)
        found = self._cache.get(key)
        if found is not None:
            return found
        # Ad = exp(A dt) = V diag(exp(lam dt)) V^-1
        ad = ((self._v * np.exp(self._lam * dt_s)) @ self._v_inv).real
        # Bd = int_0^dt exp(A t) dt B = A^-1 (Ad - I) B = Ad A^-1 B - A^-1 B  (A invertible)
        bd = ad @ self._a_inv_b - self._a_inv_b
        if len(self._cache) >= 16:
            self._cache.clear()
        self._cache[key] = (ad, bd)
        return ad, bd

    def normal_forces(self) -> NDArray[np.float64]:
        """Normal forces N at FL, FR, RL, RR for the current state, N."""
        return self.static_n + self.output @ self.state

    def step(self, total_force_n: float, dt_s: float) -> NDArray[np.float64]:
        """Advance by ``dt_s`` with the summed tire force held; return the normal forces."""
        if dt_s > 0:
            ad, bd = self._discrete(dt_s)
            # x' = Ad x + Bd F
            self.state = ad @ self.state + bd * total_force_n
        return self.normal_forces()

    def steady_state(self, total_force_n: float) -> NDArray[np.float64]:
        """Normal forces once the body has settled under a constant force, N."""
        x = np.linalg.solve(self._a, -self._b * total_force_n)
        loads: NDArray[np.float64] = self.static_n + self.output @ x
        return loads


def brake_torque_force(
    omega_dot_radps2: ArrayLike, brake_nm: ArrayLike, vehicle: VehicleParams
) -> NDArray[np.float64]:
    r"""Tire force of a braked wheel whose brake torque is known, N.

    The wheel's own dynamics, :math:`J\dot\omega = -T_b - rF_x`, solved for
    the force; it needs neither the vehicle's mass nor its acceleration.

    Parameters
    ----------
    omega_dot_radps2 : array_like
        Angular acceleration of each wheel, rad/s^2.
    brake_nm : array_like
        Brake torque of each wheel, N m, positive when braking.
    vehicle : VehicleParams
        Wheel inertia and radius.

    Returns
    -------
    force : ndarray
        :math:`F_x = -(J\dot\omega + T_b)/r`, negative when braking.

    Notes
    -----
    .. math:: F_x = -\frac{J\dot\omega + T_b}{r}

    Examples
    --------
    A wheel that keeps its speed under 310 N m of brake passes it all to the road:

    >>> from tirefriction_ros.core.params import VehicleParams
    >>> p = VehicleParams(wheel_radius_m=0.31)
    >>> round(float(brake_torque_force(0.0, 310.0, p)), 6)
    -1000.0
    """
    omega_dot = np.asarray(omega_dot_radps2, dtype=np.float64)
    torque = np.asarray(brake_nm, dtype=np.float64)
    force: NDArray[np.float64] = -(vehicle.wheel_inertia_kgm2 * omega_dot + torque) / (
        vehicle.wheel_radius_m
    )
    return force


def brake_shares(braked_index: Sequence[int], front_share: float) -> NDArray[np.float64]:
    r"""How the brake force divides between the braked wheels, from the axle distribution.

    Parameters
    ----------
    braked_index : sequence of int
        Columns (0, 1 front; 2, 3 rear) of the braked wheels.
    front_share : float
        Front axle share of the brake force at steady deceleration.

    Returns
    -------
    shares : ndarray, shape (len(braked_index),)
        Each braked wheel's share, summing to 1: the axle's share split
        equally between its braked wheels, renormalised over the axles that
        brake (one braked wheel takes it all, as in the paper).

    Examples
    --------
    >>> brake_shares([0, 1, 2, 3], 0.7).round(12).tolist()
    [0.35, 0.35, 0.15, 0.15]
    >>> brake_shares([0], 0.7).tolist()
    [1.0]
    """
    index = np.asarray(braked_index, dtype=np.int64)
    front = index < 2
    axle = np.where(front, front_share, 1.0 - front_share)
    per_axle = np.where(front, max(int(front.sum()), 1), max(int((~front).sum()), 1))
    weights = axle / per_axle
    total = float(weights.sum())
    if total <= 0:
        # the only braked axle has no share configured: split equally
        return np.full(index.size, 1.0 / index.size)
    return np.asarray(weights / total, dtype=np.float64)


def distributed_brake_force(
    braked_total_n: float,
    omega_dot_braked_radps2: ArrayLike,
    shares: ArrayLike,
    vehicle: VehicleParams,
) -> NDArray[np.float64]:
    r"""Split the braked wheels' total force (Eq. 10-11) by the brake distribution, N.

    The distribution divides the brake *torque*; each wheel's own spin
    inertia then adds its term of :math:`J\dot\omega = -T_b - rF_x`.

    Parameters
    ----------
    braked_total_n : float
        Summed force of the braked wheels, `braked_wheel_force`, N.
    omega_dot_braked_radps2 : array_like, shape (n,)
        Angular acceleration of each braked wheel, rad/s^2.
    shares : array_like, shape (n,)
        Share of the brake torque of each braked wheel, summing to 1.
    vehicle : VehicleParams
        Wheel inertia and radius.

    Returns
    -------
    force : ndarray, shape (n,)
        Force of each braked wheel, N; they sum to ``braked_total_n``.

    Notes
    -----
    With :math:`T_i = w_i T` and :math:`\sum_i F_i = F`,

    .. math::
        \frac{T}{r} = -F - \sum_i \frac{J\dot\omega_i}{r}, \qquad
        F_i = -\frac{J\dot\omega_i}{r} - w_i\frac{T}{r}

    Examples
    --------
    >>> from tirefriction_ros.core.params import VehicleParams
    >>> p = VehicleParams()
    >>> f = distributed_brake_force(-6000.0, [-30.0, -30.0, -30.0, -30.0],
    ...                             brake_shares([0, 1, 2, 3], 0.7), p)
    >>> round(float(f.sum()), 6)
    -6000.0
    """
    omega_dot = np.asarray(omega_dot_braked_radps2, dtype=np.float64)
    w = np.asarray(shares, dtype=np.float64)
    spin = vehicle.wheel_inertia_kgm2 * omega_dot / vehicle.wheel_radius_m
    # T/r = -F - sum J w'/r ;  F_i = -J w_i'/r - w_i T/r
    torque_over_r = -braked_total_n - float(np.sum(spin))
    force: NDArray[np.float64] = -spin - w * torque_over_r
    return force


def driven_wheel_force(
    drive_total_n: float, omega_dot_driven_radps2: ArrayLike, vehicle: VehicleParams
) -> NDArray[np.float64]:
    r"""Tire force of each driven wheel during acceleration, from Eq. (10-11) of [1]_, N.

    The traction counterpart of `distributed_brake_force`: the driven wheels
    together carry Eq. (10) less the free wheels' forces (`braked_wheel_force`
    over the wheels that are not driven), and an open differential gives each
    driven wheel the same drive torque :math:`T_d`; each wheel's own spin
    inertia then adds its term of :math:`J\dot\omega = T_d - rF_x`.

    Parameters
    ----------
    drive_total_n : float
        Summed force of the driven wheels, N; positive when accelerating.
    omega_dot_driven_radps2 : array_like, shape (n,)
        Angular acceleration of each driven wheel, rad/s^2.
    vehicle : VehicleParams
        Wheel inertia and radius.

    Returns
    -------
    force : ndarray, shape (n,)
        Force of each driven wheel, N, positive when driving; they sum to
        ``drive_total_n``.

    Notes
    -----
    With :math:`\sum_i F_i = F` and equal torques,

    .. math::
        F_i = \frac{F}{n} + \frac{J}{r}\Big(\frac{1}{n}\sum_j \dot\omega_j - \dot\omega_i\Big)

    Examples
    --------
    >>> from tirefriction_ros.core.params import VehicleParams
    >>> p = VehicleParams()
    >>> driven_wheel_force(3000.0, [8.0, 8.0], p).round(9).tolist()
    [1500.0, 1500.0]
    """
    omega_dot = np.asarray(omega_dot_driven_radps2, dtype=np.float64)
    shares = np.full(omega_dot.shape, 1.0 / max(omega_dot.size, 1))
    # a drive torque is a negative brake torque: the same split, F_i = -J w_i'/r - w_i T/r
    return distributed_brake_force(drive_total_n, omega_dot, shares, vehicle)
