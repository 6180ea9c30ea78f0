"""The braking integrator against its fine-step limit and against the step it replaced.

`reference_vehicle.simulate_braking_reference` is the linearly implicit Euler
step of 0.5 ms that made every result before the Rosenbrock step; the
tolerances here are those stated in `simulate_braking` and `simulate_event`.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from numpy.testing import assert_allclose
from reference_vehicle import simulate_braking_reference

from tirefriction_ros.core.params import GRAVITY_MPS2, EstimatorConfig, VehicleParams
from tirefriction_ros.core.pipeline import estimate_recording
from tirefriction_ros.sim import scenario
from tirefriction_ros.sim.errors import ScenarioError
from tirefriction_ros.sim.scenario import (
    INTEGRATION_STEP_S,
    RIPPLE_STEP_S,
    load_campaign,
    ripple_at_steps,
    simulate_event,
)
from tirefriction_ros.sim.sensors import band_limited_noise
from tirefriction_ros.sim.tires import BrushTire, make_tire
from tirefriction_ros.sim.vehicle import Trajectory, simulate_braking

P = VehicleParams()
RADII = P.wheel_radius_m * np.array([1.002, 0.998, 1.001, 0.997])
STATIC_FRONT_N = P.mass_kg * GRAVITY_MPS2 * P.cg_to_rear_m / (2 * P.wheelbase_m)
LOCK_NM = 1.3 * STATIC_FRONT_N * P.wheel_radius_m
COAST_S, RAMP_S, SPEED = 0.3, 1.5, 20.0
DURATION = COAST_S + RAMP_S + 0.5
FACTOR = round(INTEGRATION_STEP_S / RIPPLE_STEP_S)
TIRE = BrushTire(1.0, 30.0)


def crescendo(t: float) -> np.ndarray:
    ramp = min(max(t - COAST_S, 0.0) / RAMP_S, 1.0)
    return np.array([ramp * LOCK_NM, 0.0, 0.0, 0.0])


def ripple() -> np.ndarray:
    rng = np.random.default_rng(4)
    n = round(DURATION / RIPPLE_STEP_S) + 1
    return np.column_stack([band_limited_noise(n, RIPPLE_STEP_S, 0.03, 8.0, rng)
                            for _ in range(4)])


def coarse_ripple(fine: np.ndarray, factor: int, dt_s: float) -> np.ndarray:
    out = ripple_at_steps(fine, factor)
    missing = round(DURATION / dt_s) + 1 - out.shape[0]
    return np.concatenate([out, np.repeat(out[-1:], max(missing, 0), axis=0)])


def errors(run: Trajectory, ref: Trajectory, mu_peak: float) -> dict[str, float]:
    """Largest differences to ``ref`` on ``run``'s grid, up to 0.9 mu_max on wheel 0."""
    pre = run.t_s < ref.t_s[np.argmax(np.abs(ref.mu[:, 0]) > 0.9 * mu_peak)]
    t = run.t_s[pre]

    def at(x: np.ndarray) -> np.ndarray:
        return np.column_stack([np.interp(t, ref.t_s, col) for col in x.reshape(x.shape[0], -1).T])

    def lock(x: Trajectory) -> float:
        return float(x.t_s[np.argmax(x.slip[:, 0] < -0.6)])

    return {
        'speed': float(np.abs(run.speed_mps[pre, None] - at(ref.speed_mps)).max()),
        'slip_braked': float(np.abs(run.slip[pre, :1] - at(ref.slip[:, :1])).max()),
        'slip_free': float(np.abs(run.slip[pre, 1:] - at(ref.slip[:, 1:])).max()),
        'mu': float(np.abs(run.mu[pre] - at(ref.mu)).max()),
        'omega_rel': float(np.abs(run.omega_radps[pre] / at(ref.omega_radps) - 1).max()),
        'lock_s': abs(lock(run) - lock(ref)),
        'peak_rel': abs(np.abs(run.mu[:, 0]).max() / np.abs(ref.mu[:, 0]).max() - 1),
    }


@pytest.fixture(scope='module')
def today() -> Trajectory:
    return simulate_braking_reference(P, [TIRE] * 4, RADII, crescendo, SPEED, DURATION,
                                      load_ripple=ripple())


@pytest.fixture(scope='module')
def fine() -> Trajectory:
    """The fine-step limit: the Rosenbrock step at 125 us, no ripple."""
    return simulate_braking(P, [TIRE] * 4, RADII, crescendo, SPEED, DURATION, dt_s=1.25e-4)


def test_same_step_without_ripple_matches_the_old_step_to_its_own_error(
    fine: Trajectory,
) -> None:
    # both schemes at 0.5 ms, against the fine-step limit: the new is the closer
    new = simulate_braking(P, [TIRE] * 4, RADII, crescendo, SPEED, DURATION, dt_s=5e-4)
    old = simulate_braking_reference(P, [TIRE] * 4, RADII, crescendo, SPEED, DURATION)
    e_new, e_old = errors(new, fine, TIRE.mu_max), errors(old, fine, TIRE.mu_max)
    for name in ('speed', 'slip_braked', 'slip_free', 'omega_rel'):
        assert e_new[name] < 0.2 * e_old[name], f'{name}: new {e_new[name]}, old {e_old[name]}'


def test_second_order_convergence(fine: Trajectory) -> None:
    # halving the step quarters the error: the Rosenbrock step is of order 2 (the free
    # wheels' tiny slip, a stiff component, converges at a reduced order but 10x below
    # the old step's error, see the test above)
    runs = {dt: simulate_braking(P, [TIRE] * 4, RADII, crescendo, SPEED, DURATION, dt_s=dt)
            for dt in (1e-3, 2e-3)}
    e1, e2 = errors(runs[1e-3], fine, TIRE.mu_max), errors(runs[2e-3], fine, TIRE.mu_max)
    for name in ('speed', 'slip_braked', 'omega_rel'):
        order = np.log2(e2[name] / e1[name])
        assert 1.6 < order < 2.6, f'{name}: observed order {order:.2f}'


def test_campaign_step_within_the_stated_tolerance_of_today(today: Trajectory) -> None:
    # the tolerance stated in simulate_event, on the truth of a crescendo with ripple
    dt = INTEGRATION_STEP_S
    run = simulate_braking(P, [TIRE] * 4, RADII, crescendo, SPEED, DURATION,
                           load_ripple=coarse_ripple(ripple(), FACTOR, dt), dt_s=dt)
    e = errors(run, today, TIRE.mu_max)
    limits = {'speed': 1e-3, 'slip_braked': 1e-3, 'slip_free': 1e-4, 'mu': 1.5e-2,
              'omega_rel': 1e-3, 'lock_s': 5e-3, 'peak_rel': 1e-4}
    for name, limit in limits.items():
        assert e[name] <= limit, f'{name}: {e[name]:.2e} above {limit:.0e}'


@pytest.mark.parametrize('case', ['traction', 'split_mu'])
def test_drive_torque_and_per_wheel_tires_within_tolerance(case: str) -> None:
    # a negative torque drives the rear wheels; split mu brakes on two roads at once
    if case == 'traction':
        tires = [TIRE] * 4

        def torque(t: float) -> np.ndarray:
            return np.array([0.0, 0.0, -1.0, -1.0]) * min(t / 1.0, 1.0) * 600.0
    else:
        wet = make_tire('magic_formula', 0.5, 25.0)
        tires = [TIRE, wet, TIRE, wet]

        def torque(t: float) -> np.ndarray:
            ramp = min(max(t - 0.2, 0.0) / 1.5, 1.0)
            return np.array([1.0, 1.0, 0.0, 0.0]) * ramp * 0.6 * LOCK_NM
    old = simulate_braking_reference(P, tires, RADII, torque, SPEED, 1.5)
    new = simulate_braking(P, tires, RADII, torque, SPEED, 1.5, dt_s=INTEGRATION_STEP_S)
    if case == 'traction':
        assert new.slip[-1, 2] > 0.01 and new.speed_mps[-1] > SPEED, 'the car accelerates'
    # up to 0.9 of any wheel's peak: past it a wheel locks within a few steps
    peaks = np.array([tire.mu_max for tire in tires])
    over = np.flatnonzero(np.any(np.abs(old.mu) > 0.9 * peaks, axis=1))
    t = new.t_s[new.t_s < (old.t_s[over[0]] if over.size else np.inf)]
    assert t.size > 200
    for field, limit in (('speed_mps', 1e-3), ('slip', 1e-3), ('omega_radps', 1e-3)):
        got = getattr(new, field)[:t.size].reshape(t.size, -1)
        want = getattr(old, field).reshape(old.t_s.size, -1)
        ref = np.column_stack([np.interp(t, old.t_s, c) for c in want.T])
        scale = np.abs(ref).max() if field == 'omega_radps' else 1.0
        assert np.abs(got - ref).max() <= limit * scale, f'{case}: {field}'


# ---------------------------------------------------------------- whole events


@pytest.fixture(scope='module')
def paper_events() -> list[tuple[scenario.SimulatedEvent, scenario.SimulatedEvent]]:
    campaign = load_campaign('config/campaign_paper.yaml')
    specs = [campaign.events()[i] for i in (0, 20)]
    mp = pytest.MonkeyPatch()
    # today's events: the old integrator at the fine step; the rest of the chain is the same
    mp.setattr(scenario, 'simulate_braking', simulate_braking_reference)
    old = [simulate_event(campaign, spec, step_s=RIPPLE_STEP_S) for spec in specs]
    mp.undo()
    return [(o, simulate_event(campaign, spec)) for o, spec in zip(old, specs, strict=True)]


def test_events_keep_their_noise_draws(
    paper_events: list[tuple[scenario.SimulatedEvent, scenario.SimulatedEvent]],
) -> None:
    for old, new in paper_events:
        a, b = old.recording, new.recording
        n = min(a.wheel_stamps_ns.size, b.wheel_stamps_ns.size)
        assert abs(a.wheel_stamps_ns.size - b.wheel_stamps_ns.size) <= 1
        assert np.array_equal(a.wheel_stamps_ns[:n], b.wheel_stamps_ns[:n])
        # the IMU noise and bias are the same draws: only the truth under them moved
        assert_allclose(b.imu_accel_mps2[:n], a.imu_accel_mps2[:n], rtol=0, atol=0.05)
        assert_allclose(b.imu_accel_mps2[:100], a.imu_accel_mps2[:100], rtol=0, atol=1e-3)
        assert_allclose(new.label['peak_demand'], old.label['peak_demand'], rtol=1e-4)
        # the wheel speeds agree to the ABS noise while the wheel rolls (here: before the lock)
        rolling = np.flatnonzero(a.omega_radps[:n, 0] < 0.9 * a.omega_radps[0, 0])
        upto = rolling[0] if rolling.size else n
        rel = b.omega_radps[:upto] / a.omega_radps[:upto] - 1
        assert np.abs(rel).max() < 1e-2 and np.abs(rel).mean() < 5e-4


def test_events_estimate_k_within_its_own_spread(
    paper_events: list[tuple[scenario.SimulatedEvent, scenario.SimulatedEvent]],
) -> None:
    # The tone ring's edges move by microseconds with any change of the truth, and each
    # 10 ms window then sees other teeth: the estimate is redrawn within its own noise.
    config = EstimatorConfig()
    for old, new in paper_events:
        (a, *_), _ = estimate_recording(old.recording, config)
        (b, *_), _ = estimate_recording(new.recording, config)
        assert abs(b.k - a.k) <= a.k_std, f'{old.spec.name}: k {a.k} -> {b.k}, k_std {a.k_std}'
        assert b.decision.surface == a.decision.surface


def test_simulate_event_rejects_a_step_off_the_ripple_grid() -> None:
    campaign = load_campaign('config/campaign_paper.yaml')
    spec = dataclasses.replace(campaign.events()[0], ramp_s=0.5)
    with pytest.raises(ScenarioError, match='whole multiple'):
        simulate_event(campaign, spec, step_s=1.2e-3)


def test_ripple_at_steps_keeps_the_mean_and_the_fine_grid() -> None:
    fine = ripple()
    assert ripple_at_steps(fine, 1) is fine
    coarse = ripple_at_steps(fine, 5)
    assert coarse.shape == (-(-fine.shape[0] // 5), 4)
    assert_allclose(coarse.mean(axis=0), fine.mean(axis=0), atol=2e-4)
    # a constant passes unchanged, and so does a ramp (the window is centred)
    ramp = np.tile(np.arange(40.0)[:, None], (1, 4))
    assert_allclose(ripple_at_steps(ramp, 4)[1:-1, 0], ramp[4:-4:4, 0], rtol=1e-12)
