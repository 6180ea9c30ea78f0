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

from tirefriction_ros.core.forces import SuspensionModel
from tirefriction_ros.core.params import GRAVITY_MPS2
from tirefriction_ros.sim.errors import SimulationCancelledError
from tirefriction_ros.sim.tires import SlopedTireModel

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
    p = vehicle
    inertia = float(p.wheel_inertia_kgm2)
    radii = [float(r) for r in radii_m]
    ripple = [[0.0] * 4] * n if load_ripple is None else np.asarray(load_ripple).tolist()
    wheel_mu = [_scalar_tire(tire) for tire in tires]
    (a0, a1, a2, a3), bd, static_n, c_front, c_rear = _suspension_step(p, dt_s)
    front0, rear0 = static_n[0], static_n[2]
    drag, rolling = p.drag_coefficient_kgpm, p.rolling_resistance * p.mass_kg * GRAVITY_MPS2
    mass = p.mass_kg
    v = float(speed_mps)
    omega = [v / r for r in radii]
    angle = [0.0] * 4
    x0 = x1 = x2 = x3 = 0.0
    rows: list[list[float]] = []
    stop_at = math.inf
    wheels = tuple(zip(range(4), radii, wheel_mu, strict=True))
    for i in range(n):
        t_i = i * dt_s
        if cancelled is not None and i % CANCEL_CHECK_STEPS == 0 and cancelled():
            msg = f'braking simulation cancelled at t = {t_i:.3f} s'
            raise SimulationCancelledError(msg)
        torque = [float(q) for q in brake_torque(t_i)]
        # N = N0 + C x per axle, times the road's ripple per wheel
        front = front0 + c_front[0] * x0 + c_front[1] * x1 + c_front[2] * x2 + c_front[3] * x3
        rear = rear0 + c_rear[0] * x0 + c_rear[1] * x1 + c_rear[2] * x2 + c_rear[3] * x3
        ripple_i = ripple[i]
        row = [0.0] * 27
        total = 0.0
        min_slip = math.inf
        new_omega = [0.0] * 4
        for w, r, tire_mu in wheels:
            om, tq = omega[w], torque[w]
            nz = (front if w < 2 else rear) * (1.0 + ripple_i[w])
            # Eq. (4): s = (r w - v) / max(r w, v), and its derivative in w
            rw = om * r
            if rw > v:
                s, ds = (rw - v) / rw, v * r / (rw * rw)
            elif v > 0:
                s, ds = (rw - v) / v, r / v
            else:
                s, ds = 0.0, 0.0
            mu, dmu = tire_mu(s)
            fx = mu * nz
            # J w' = -r Fx - T
            rate = (-r * fx - tq) / inertia
            jac = min(-r * nz * dmu * ds / inertia, 0.0)
            # linearly implicit Euler: w+ = w + dt f / (1 - dt df/dw)
            new = max(om + dt_s * rate / (1.0 - dt_s * jac), 0.0)
            # a stopped wheel stays locked while the brake holds more than the road's torque
            if new <= 0.0 and tq >= -r * fx:
                applied = fx
            else:
                # the body feels the force the wheel step applied: J dw/dt = -r F - T
                applied = -(inertia * (new - om) / dt_s + tq) / r
            total += applied
            new_omega[w] = new
            if s < min_slip:
                min_slip = s
            row[w], row[4 + w], row[8 + w] = om, angle[w], s
            row[12 + w], row[16 + w], row[20 + w] = applied / nz, nz, tq
        a = (total - (drag * v * v + rolling)) / mass
        row[24], row[25], row[26] = v, a, x2
        rows.append(row)
        if i == n - 1 or t_i >= stop_at or v <= 0.5:
            break
        if min_slip < stop_slip and math.isinf(stop_at):
            stop_at = t_i + tail_s
        half = 0.5 * dt_s
        angle = [angle[0] + half * (omega[0] + new_omega[0]),
                 angle[1] + half * (omega[1] + new_omega[1]),
                 angle[2] + half * (omega[2] + new_omega[2]),
                 angle[3] + half * (omega[3] + new_omega[3])]
        omega = new_omega
        v = max(v + a * dt_s, 0.0)
        # x+ = Ad x + Bd F, the exact zero-order-hold step of the body
        x0, x1, x2, x3 = (
            a0[0] * x0 + a0[1] * x1 + a0[2] * x2 + a0[3] * x3 + bd[0] * total,
            a1[0] * x0 + a1[1] * x1 + a1[2] * x2 + a1[3] * x3 + bd[1] * total,
            a2[0] * x0 + a2[1] * x1 + a2[2] * x2 + a2[3] * x3 + bd[2] * total,
            a3[0] * x0 + a3[1] * x1 + a3[2] * x2 + a3[3] * x3 + bd[3] * total,
        )
    table = np.array(rows)
    out = table[:, :24].reshape(len(rows), 6, 4)
    return Trajectory(
        t_s=np.arange(len(rows)) * dt_s,
        speed_mps=table[:, 24],
        accel_mps2=table[:, 25],
        pitch_rad=table[:, 26],
        omega_radps=out[:, 0],
        angle_rad=out[:, 1],
        slip=out[:, 2],
        mu=out[:, 3],
        nz_n=out[:, 4],
        brake_nm=out[:, 5],
    )


def _scalar_tire(tire: TireModel) -> Callable[[float], tuple[float, float]]:
    """Mu and d mu / d s at one slip: the tire's own `mu_slope`, else a difference of `mu`."""
    if isinstance(tire, SlopedTireModel):
        return tire.mu_slope

    def mu_slope(s: float) -> tuple[float, float]:
        # a one-sided difference, as far from the kink at s = 0 as from its side
        h = 1e-7 if s >= 0 else -1e-7
        mu, mu_h = (float(m) for m in np.asarray(tire.mu(np.array([s, s + h]))).reshape(2))
        return mu, (mu_h - mu) / h

    return mu_slope


def _suspension_step(
    vehicle: VehicleParams, dt_s: float
) -> tuple[list[list[float]], list[float], list[float], list[float], list[float]]:
    """The body's step ``x+ = Ad x + Bd F`` and load rows ``N = N0 + C x`` as plain floats.

    Read off `SuspensionModel` by stepping it from the unit states and a unit
    force, so that both share one discretisation.
    """
    model = SuspensionModel(vehicle)
    columns = []
    for j in range(4):
        model.state = np.eye(4)[j]
        model.step(0.0, dt_s)
        columns.append(model.state)
    model.reset()
    model.step(1.0, dt_s)
    ad = np.column_stack(columns)
    return (ad.tolist(), model.state.tolist(), model.static_n.tolist(),
            model.output[0].tolist(), model.output[2].tolist())


def imu_acceleration(trajectory: Trajectory) -> NDArray[np.float64]:
    r"""Specific force along a body-fixed forward accelerometer, m/s^2.

    Notes
    -----
    A nose-down pitch tilts the sensor so that it also sees gravity:
    :math:`f_x = \dot u_x\cos\theta - g\sin\theta`.
    """
    theta = trajectory.pitch_rad
    return trajectory.accel_mps2 * np.cos(theta) - GRAVITY_MPS2 * np.sin(theta)
