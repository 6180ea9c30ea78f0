r"""Longitudinal vehicle with four spinning wheels, brakes and pitch load transfer.

The state is ground speed, the four wheel speeds and angles, and the body's
heave and pitch. Slip dynamics have time constants of milliseconds
(:math:`\tau = Jv/(r^2 N k)`), so the wheel speeds are advanced by a
linearly implicit Euler step, stable at any step size; the slow states use
explicit Euler and the exact discretisation of the load model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from tirefriction_ros.core.forces import SuspensionModel, resistance_force
from tirefriction_ros.core.params import GRAVITY_MPS2
from tirefriction_ros.core.slip import slip
from tirefriction_ros.sim.errors import SimulationCancelledError

if TYPE_CHECKING:
    from collections.abc import Callable, Sequence

    from numpy.typing import NDArray

    from tirefriction_ros.core.params import VehicleParams
    from tirefriction_ros.sim.tires import TireModel

#: Integration steps between two checks of ``cancelled``: 0.1 s simulated at
#: the default step, a few milliseconds of wall time.
CANCEL_CHECK_STEPS = 200


@dataclass(frozen=True)
class Trajectory:
    """The simulated truth on the integration grid.

    Attributes
    ----------
    t_s : ndarray, shape (n,)
        Time, s.
    speed_mps : ndarray, shape (n,)
        Ground speed, m/s.
    accel_mps2 : ndarray, shape (n,)
        Longitudinal acceleration, m/s^2.
    pitch_rad : ndarray, shape (n,)
        Body pitch, nose down positive, rad.
    omega_radps, angle_rad, slip, mu, nz_n, brake_nm : ndarray, shape (n, 4)
        Per wheel: speed, angle, slip, friction coefficient, normal force and
        brake torque.
    """

    t_s: NDArray[np.float64]
    speed_mps: NDArray[np.float64]
    accel_mps2: NDArray[np.float64]
    pitch_rad: NDArray[np.float64]
    omega_radps: NDArray[np.float64]
    angle_rad: NDArray[np.float64]
    slip: NDArray[np.float64]
    mu: NDArray[np.float64]
    nz_n: NDArray[np.float64]
    brake_nm: NDArray[np.float64]


def simulate_braking(
    vehicle: VehicleParams,
    tires: Sequence[TireModel],
    radii_m: NDArray[np.float64],
    brake_torque: Callable[[float], NDArray[np.float64]],
    speed_mps: float,
    duration_s: float,
    *,
    load_ripple: NDArray[np.float64] | None = None,
    dt_s: float = 5e-4,
    stop_slip: float = -0.6,
    tail_s: float = 0.2,
    cancelled: Callable[[], bool] | None = None,
) -> Trajectory:
    """Integrate a straight-line braking manoeuvre in neutral.

    Parameters
    ----------
    vehicle : VehicleParams
        True vehicle parameters.
    tires : sequence of TireModel, length 4
        Tire of each wheel (FL, FR, RL, RR) on the road of the run.
    radii_m : ndarray, shape (4,)
        True effective rolling radius of each wheel, m.
    brake_torque : callable
        ``brake_torque(t_s)`` gives the brake torque on each wheel, N m.
    speed_mps : float
        Initial speed; all wheels start rolling freely, m/s.
    duration_s : float
        Longest simulated time, s.
    load_ripple : ndarray, shape (n_steps, 4), optional
        Relative road-induced load variation per step and wheel. Default none.
    dt_s : float, optional
        Integration step, s. Default 0.5 ms.
    stop_slip : float, optional
        Stop ``tail_s`` after any wheel's slip falls below this. Default -0.6.
    tail_s : float, optional
        Time simulated after the stop condition, s. Default 0.2.
    cancelled : callable, optional
        Asked every `CANCEL_CHECK_STEPS` steps; when it returns True the
        simulation stops. Default: never stop.

    Returns
    -------
    trajectory : Trajectory
        Truth at every step.

    Raises
    ------
    SimulationCancelledError
        If ``cancelled()`` returned True.
    """
    if not (speed_mps > 0 and duration_s > 0 and dt_s > 0):
        msg = (
            'speed_mps, duration_s and dt_s must be positive, '
            f'got {speed_mps!r}, {duration_s!r}, {dt_s!r}'
        )
        raise ValueError(msg)
    n = round(duration_s / dt_s) + 1
    suspension = SuspensionModel(vehicle)
    inertia = vehicle.wheel_inertia_kgm2
    ripple = np.zeros((n, 4)) if load_ripple is None else load_ripple
    v = speed_mps
    omega = v / radii_m
    angle = np.zeros(4)
    out = {k: np.zeros((n, 4)) for k in ('omega', 'angle', 'slip', 'mu', 'nz', 'brake')}
    speed = np.zeros(n)
    accel = np.zeros(n)
    pitch = np.zeros(n)
    t = np.arange(n) * dt_s
    stop_at = math.inf

    shared = tires[0] if len(set(tires)) == 1 else None

    def wheel_rate(w: NDArray[np.float64], nz: NDArray[np.float64],
                   torque: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:
        s = slip(np.maximum(w, 0.0) * radii_m, v)
        if shared is not None:
            mu = shared.mu(s)
        else:
            mu = np.array([tire.mu(si) for tire, si in zip(tires, s, strict=True)]).reshape(4)
        fx = mu * nz
        # J w' = -r Fx - T
        return (-radii_m * fx - torque) / inertia, s, mu, fx

    last = n - 1
    for i in range(n):
        if cancelled is not None and i % CANCEL_CHECK_STEPS == 0 and cancelled():
            msg = f'braking simulation cancelled at t = {t[i]:.3f} s'
            raise SimulationCancelledError(msg)
        nz = suspension.normal_forces() * (1.0 + ripple[i])
        torque = brake_torque(t[i])
        rate, s, _, fx = wheel_rate(omega, nz, torque)
        # linearly implicit Euler: w+ = w + dt f / (1 - dt df/dw)
        h = 1e-6 * np.maximum(omega, 1.0)
        rate_h = wheel_rate(omega + h, nz, torque)[0]
        jac = np.minimum((rate_h - rate) / h, 0.0)
        new_omega = np.maximum(omega + dt_s * rate / (1.0 - dt_s * jac), 0.0)
        # a stopped wheel stays locked while the brake holds more than the road's torque
        locked = (new_omega <= 0.0) & (torque >= -radii_m * fx)
        new_omega[locked] = 0.0
        # the body feels the force the wheel step applied: J dw/dt = -r F - T
        spin = -(inertia * (new_omega - omega) / dt_s + torque) / radii_m
        applied = np.where(locked, fx, spin)
        total = float(np.sum(applied))
        a = (total - float(resistance_force(v, vehicle))) / vehicle.mass_kg
        out['omega'][i], out['angle'][i], out['slip'][i] = omega, angle, s
        out['mu'][i], out['nz'][i], out['brake'][i] = applied / nz, nz, torque
        speed[i], accel[i], pitch[i] = v, a, suspension.state[2]
        if i == n - 1 or t[i] >= stop_at or v <= 0.5:
            last = i
            break
        if np.min(s) < stop_slip and math.isinf(stop_at):
            stop_at = t[i] + tail_s
        angle = angle + 0.5 * (omega + new_omega) * dt_s
        omega = new_omega
        v = max(v + a * dt_s, 0.0)
        suspension.step(total, dt_s)
    sl = slice(0, last + 1)
    return Trajectory(
        t_s=t[sl],
        speed_mps=speed[sl],
        accel_mps2=accel[sl],
        pitch_rad=pitch[sl],
        omega_radps=out['omega'][sl],
        angle_rad=out['angle'][sl],
        slip=out['slip'][sl],
        mu=out['mu'][sl],
        nz_n=out['nz'][sl],
        brake_nm=out['brake'][sl],
    )


def imu_acceleration(trajectory: Trajectory) -> NDArray[np.float64]:
    r"""Specific force along a body-fixed forward accelerometer, m/s^2.

    Notes
    -----
    A nose-down pitch tilts the sensor so that it also sees gravity:
    :math:`f_x = \dot u_x\cos\theta - g\sin\theta`.
    """
    theta = trajectory.pitch_rad
    return trajectory.accel_mps2 * np.cos(theta) - GRAVITY_MPS2 * np.sin(theta)
