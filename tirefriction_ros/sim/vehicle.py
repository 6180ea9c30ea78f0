r"""Longitudinal vehicle with four spinning wheels, brakes and pitch load transfer.

The state is ground speed, the four wheel speeds and angles, and the body's
heave and pitch. Slip dynamics have time constants of milliseconds
(:math:`\tau = Jv/(r^2 N k)`), so the state is advanced by the two-stage
Rosenbrock step ROS2 of [1]_, second order and L-stable: its matrix
:math:`W = I - \gamma h J` carries the stiff part of the Jacobian, each
wheel's slope :math:`\partial\dot\omega/\partial\omega` and the slip's
coupling of wheel and ground speed, so a step of milliseconds stays stable
and accurate down to low speed; the slow body is explicit in it. The step
is plain float arithmetic over the four wheels, with analytic tire slopes
(`~tirefriction_ros.sim.tires.SlopedTireModel`).

References
----------
.. [1] J. G. Verwer, E. J. Spee, J. G. Blom, W. Hundsdorfer, "A second-order
   Rosenbrock method applied to photochemical dispersion problems", SIAM J.
   Sci. Comput. 20 (1999) 1456-1480.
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

    from numpy.typing import ArrayLike, NDArray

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
    brake_torque: Callable[[float], ArrayLike],
    speed_mps: float,
    duration_s: float,
    *,
    load_ripple: NDArray[np.float64] | None = None,
    dt_s: float = 5e-4,
    stop_slip: float = -0.6,
    tail_s: float = 0.2,
    cancelled: Callable[[], bool] | None = None,
) -> Trajectory:
    r"""Integrate a straight-line braking manoeuvre in neutral.

    Parameters
    ----------
    vehicle : VehicleParams
        True vehicle parameters.
    tires : sequence of TireModel, length 4
        Tire of each wheel (FL, FR, RL, RR) on the road of the run; tires
        with a `mu_slope` method are evaluated in scalar arithmetic, others
        through `mu` with a difference slope.
    radii_m : ndarray, shape (4,)
        True effective rolling radius of each wheel, m.
    brake_torque : callable
        ``brake_torque(t_s)`` gives the brake torque on each wheel, N m, as an
        array or a list of four floats; a negative value is a drive torque.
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
        Truth at every step: ``mu`` is the tire curve's at the step's slip
        (for a locked wheel, the sliding friction), ``accel_mps2`` the speed's
        rate there.

    Raises
    ------
    SimulationCancelledError
        If ``cancelled()`` returned True.

    Notes
    -----
    One step of ROS2 [1]_ for :math:`\dot y = F(t, y)`, with
    :math:`\gamma = 1 + 1/\sqrt 2`:

    .. math::
        W k_1 = F(t_n, y_n), \quad
        W k_2 = F(t_n + h, y_n + h k_1) - 2k_1, \quad
        y_{n+1} = y_n + \tfrac32 h k_1 + \tfrac12 h k_2.

    The wheels obey :math:`J\dot\omega = -rF_x - T` with
    :math:`F_x = \mu(s)N`, the speed :math:`m\dot v = \sum F_x - F_d - F_r`
    (Eq. 10) and the body Eq. (9). :math:`W` holds each wheel's
    :math:`\partial\dot\omega/\partial\omega` and
    :math:`\partial\dot\omega/\partial v` and the speed's
    :math:`\partial\dot v/\partial\omega`, :math:`\partial\dot v/\partial v`
    (an arrow matrix, solved in closed form), where the tire is stable; past
    the peak of the curve, and for a locked wheel, the wheel is explicit. A
    wheel cannot turn backwards; one at rest stays locked while the brake
    holds more than the road's torque. The angle is the trapezoid of the
    speeds.

    Accuracy, against the step at 125 us (its fine-step limit) on a crescendo
    braking from 20 m/s, up to 0.9 of the peak demand: at a 2.5 ms step the
    ground speed is within 1e-5 m/s, the braked wheel's slip 8e-5, the free
    wheels' 3e-6 and the wheel speeds 8e-5 relative; halving the step
    quarters the error (tested). The linearly implicit Euler step of 0.5 ms
    that this replaced was 6e-4 m/s, 1.2e-4, 8e-5 and 1.6e-4 off that limit.
    With the campaigns' load ripple, the step at 2.5 ms stays within
    1e-3 m/s, 1e-3 in slip (1e-4 on the free wheels), 1.5e-2 in mu and 1e-3
    relative in wheel speed of the old step's results, and locks the wheel
    within 5 ms of it (``test/sim/test_integrator.py``).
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
    ripple.append(ripple[-1])
    wheel_mu = [_scalar_tire(tire) for tire in tires]
    wheel_index = range(4)
    a_body, b_body, static_n, c_front, c_rear = _body_model(p)
    (_, _, _, _), (a10, a11, a12, a13), _, (a30, a31, a32, a33) = a_body
    b3 = b_body[3]
    f0, f1, f2, f3 = c_front
    r0, r1, r2, r3 = c_rear
    front0, rear0 = static_n[0], static_n[2]
    drag, rolling = p.drag_coefficient_kgpm, p.rolling_resistance * p.mass_kg * GRAVITY_MPS2
    mass = p.mass_kg
    h = float(dt_s)
    gamma = 1.0 + 1.0 / math.sqrt(2.0)

    def derivative(
        omega: list[float], v: float, x: tuple[float, float, float, float],
        torque: list[float], ripple_i: list[float], stiff: list[float] | None,
    ) -> tuple[list[float], list[float], list[float], list[float], float, float]:
        """Wheel rates, slips, tire forces and loads; the total force and dv/dt.

        With ``stiff`` given, also fills it with the Jacobian entries of W:
        per wheel dw'/dw, dw'/dv and dv'/dw, then dv'/dv.
        """
        x0, x1, x2, x3 = x
        # Eq. (9): N = N0 + C x per axle, times the road's ripple per wheel
        front = front0 + f0 * x0 + f1 * x1 + f2 * x2 + f3 * x3
        rear = rear0 + r0 * x0 + r1 * x1 + r2 * x2 + r3 * x3
        rates: list[float] = []
        slips: list[float] = []
        forces: list[float] = []
        loads: list[float] = []
        total = 0.0
        dv_dv = -2.0 * drag * v
        for w, r, tire_mu, om, tq, ripple_w in zip(
            wheel_index, radii, wheel_mu, omega, torque, ripple_i, strict=True,
        ):
            nz = (front if w < 2 else rear) * (1.0 + ripple_w)
            # Eq. (4): s = (r w - v) / max(r w, v), and its derivatives in w and v
            rw = om * r if om > 0 else 0.0
            if rw > v:
                sl, ds_dw, ds_dv = (rw - v) / rw, v * r / (rw * rw), -1.0 / rw
            elif v > 0:
                sl, ds_dw, ds_dv = (rw - v) / v, r / v, -rw / (v * v)
            else:
                sl, ds_dw, ds_dv = 0.0, 0.0, 0.0
            mu, dmu = tire_mu(sl)
            fx = mu * nz
            total += fx
            slips.append(sl)
            forces.append(fx)
            loads.append(nz)
            if om <= 0 and tq >= -r * fx:
                # a stopped wheel stays locked while the brake holds more than the road's torque
                rates.append(0.0)
                if stiff is not None:
                    stiff[w] = stiff[4 + w] = stiff[8 + w] = 0.0
                continue
            # J w' = -r Fx - T
            rates.append((-r * fx - tq) / inertia)
            if stiff is None:
                continue
            if dmu > 0:
                # implicit where the tire is stable: dw'/dw, dw'/dv and dv'/dw
                grip = -r * nz * dmu / inertia
                stiff[w], stiff[4 + w], stiff[8 + w] = (
                    grip * ds_dw, grip * ds_dv, nz * dmu * ds_dw / mass)
                dv_dv += nz * dmu * ds_dv
            else:
                stiff[w] = stiff[4 + w] = stiff[8 + w] = 0.0
        if stiff is not None:
            stiff[12] = dv_dv / mass
        return rates, slips, forces, loads, total, (total - (drag * v * v + rolling)) / mass

    g = gamma * h
    stiff = [0.0] * 13
    v = float(speed_mps)
    omega = [v / r for r in radii]
    angle = [0.0] * 4
    x = (0.0, 0.0, 0.0, 0.0)
    rows: list[list[float]] = []
    stop_at = math.inf
    torque = _floats(brake_torque(0.0))
    for i in range(n):
        t_i = i * h
        if cancelled is not None and i % CANCEL_CHECK_STEPS == 0 and cancelled():
            msg = f'braking simulation cancelled at t = {t_i:.3f} s'
            raise SimulationCancelledError(msg)
        rates, slips, forces, loads, total, a = derivative(
            omega, v, x, torque, ripple[i], stiff)
        row = [*omega, *angle, *slips, forces[0] / loads[0], forces[1] / loads[1],
               forces[2] / loads[2], forces[3] / loads[3], *loads, *torque, v, a, x[2]]
        rows.append(row)
        if i == n - 1 or t_i >= stop_at or v <= 0.5:
            break
        if min(slips) < stop_slip and math.isinf(stop_at):
            stop_at = t_i + tail_s
        # W = I - gamma h J, J the arrow of the wheels' own slopes and their coupling to v:
        # (1 - g j_w) k_w - g c_w k_v = f_w;  -g sum e_w k_w + (1 - g d) k_v = f_v
        inv = [1.0 / (1.0 - g * stiff[0]), 1.0 / (1.0 - g * stiff[1]),
               1.0 / (1.0 - g * stiff[2]), 1.0 / (1.0 - g * stiff[3])]
        gc = [g * stiff[4] * inv[0], g * stiff[5] * inv[1],
              g * stiff[6] * inv[2], g * stiff[7] * inv[3]]
        ge = [g * stiff[8] * inv[0], g * stiff[9] * inv[1],
              g * stiff[10] * inv[2], g * stiff[11] * inv[3]]
        lhs = (1.0 - g * stiff[12] - ge[0] * g * stiff[4] - ge[1] * g * stiff[5]
               - ge[2] * g * stiff[6] - ge[3] * g * stiff[7])
        # stage 1 of ROS2: W k1 = F(t, y)
        kv1 = (a + ge[0] * rates[0] + ge[1] * rates[1] + ge[2] * rates[2]
               + ge[3] * rates[3]) / lhs
        k1 = [rates[0] * inv[0] + gc[0] * kv1, rates[1] * inv[1] + gc[1] * kv1,
              rates[2] * inv[2] + gc[2] * kv1, rates[3] * inv[3] + gc[3] * kv1]
        x0, x1, x2, x3 = x
        # the body is slow: x' = A x + b F, explicit there (W = I)
        kx1 = (x1, a10 * x0 + a11 * x1 + a12 * x2 + a13 * x3, x3,
               a30 * x0 + a31 * x1 + a32 * x2 + a33 * x3 + b3 * total)
        # stage 2: W k2 = F(t + h, y + h k1) - 2 k1
        next_torque = _floats(brake_torque(t_i + h))
        omega_s = [omega[0] + h * k1[0], omega[1] + h * k1[1],
                   omega[2] + h * k1[2], omega[3] + h * k1[3]]
        x_s = (x0 + h * x1, x1 + h * kx1[1], x2 + h * x3, x3 + h * kx1[3])
        v_s = v + h * kv1
        rates2, _, _, _, total2, a2 = derivative(
            omega_s, v_s, x_s, next_torque, ripple[i + 1], None)
        e2 = [rates2[0] - 2.0 * k1[0], rates2[1] - 2.0 * k1[1],
              rates2[2] - 2.0 * k1[2], rates2[3] - 2.0 * k1[3]]
        kv2 = (a2 - 2.0 * kv1 + ge[0] * e2[0] + ge[1] * e2[1] + ge[2] * e2[2]
               + ge[3] * e2[3]) / lhs
        xs0, xs1, xs2, xs3 = x_s
        kx2 = (xs1, a10 * xs0 + a11 * xs1 + a12 * xs2 + a13 * xs3, xs3,
               a30 * xs0 + a31 * xs1 + a32 * xs2 + a33 * xs3 + b3 * total2)
        # y+ = y + 3/2 h k1 + 1/2 h k2, with k2 = W^-1 (F2 - 2 k1); no wheel turns backwards
        new_omega = [max(om + 1.5 * h * p1 + 0.5 * h * (fw * iw + gw * kv2), 0.0)
                     for om, p1, fw, iw, gw in zip(omega, k1, e2, inv, gc, strict=True)]
        angle = [angle[0] + 0.5 * h * (omega[0] + new_omega[0]),
                 angle[1] + 0.5 * h * (omega[1] + new_omega[1]),
                 angle[2] + 0.5 * h * (omega[2] + new_omega[2]),
                 angle[3] + 0.5 * h * (omega[3] + new_omega[3])]
        omega = new_omega
        v = max(v + 1.5 * h * kv1 + 0.5 * h * kv2, 0.0)
        x = (x0 + 0.5 * h * (kx1[0] + kx2[0]), x1 + 0.5 * h * (kx1[1] + kx2[1]),
             x2 + 0.5 * h * (kx1[2] + kx2[2]), x3 + 0.5 * h * (kx1[3] + kx2[3]))
        torque = next_torque
    table = np.array(rows)
    out = table[:, :24].reshape(len(rows), 6, 4)
    return Trajectory(
        t_s=np.arange(len(rows), dtype=np.float64) * h,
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


def _floats(values: ArrayLike) -> list[float]:
    """Four torques as plain floats; a list is taken as it is."""
    if isinstance(values, list) and len(values) == 4:
        return values
    out: list[float] = np.asarray(values, dtype=np.float64).reshape(4).tolist()
    return out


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


def _body_model(
    vehicle: VehicleParams,
) -> tuple[list[list[float]], list[float], list[float], list[float], list[float]]:
    """The body's model ``x' = A x + b F`` and load rows ``N = N0 + C x`` as plain floats.

    Taken from `SuspensionModel`, so that both share one model of Eq. (9).
    """
    model = SuspensionModel(vehicle)
    a, b = model.continuous
    return (a.tolist(), b.tolist(), model.static_n.tolist(),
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
