"""The braking integrator as it was before its scalar rewrite, kept as the tests' reference.

`simulate_braking_reference` is the numpy step of each 0.5 ms with a
finite-difference tire slope; `tirefriction_ros.sim.vehicle.simulate_braking`
must equal it at the same step, and stay within the stated tolerance of it
at the coarser step the campaigns use.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from tirefriction_ros.core.forces import SuspensionModel, resistance_force
from tirefriction_ros.core.slip import slip
from tirefriction_ros.sim.errors import SimulationCancelledError
from tirefriction_ros.sim.vehicle import CANCEL_CHECK_STEPS, Trajectory

if TYPE_CHECKING:
    from collections.abc import Callable, Sequence

    from numpy.typing import NDArray

    from tirefriction_ros.core.params import VehicleParams
    from tirefriction_ros.sim.tires import TireModel


def simulate_braking_reference(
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
    """The integrator as it was: numpy on the 4 wheels, a finite-difference slope."""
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
