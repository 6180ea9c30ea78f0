"""Campaigns of crescendo braking events, read from YAML, and their simulation.

A campaign is the paper's experiment in data: surfaces with an event count
and ranges for mu_max and tyre stiffness, speeds, brake ramp times, the
vehicle and its sensors, and one seed. Each event is a straight-line
braking of the chosen wheels, the car in neutral, with the brake torque
ramped until the wheel locks.

A campaign with ``manoeuvre: traction`` is ordinary acceleration instead:
the engine torque on the driven axle (``vehicle.driven_axle``) ramps up to
a peak friction demand drawn from ``demand`` (0.1 to 0.3 by default, what
ordinary driving asks), holds, and comes off again; the brakes stay off.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from tirefriction_ros.core.errors import ConfigError
from tirefriction_ros.core.paramfile import read_yaml
from tirefriction_ros.core.params import VehicleParams, WheelParams
from tirefriction_ros.core.recording import VehicleRecording
from tirefriction_ros.interfaces import NS_PER_S
from tirefriction_ros.sim.errors import ScenarioError
from tirefriction_ros.sim.sensors import (
    ToothWheel,
    abs_wheel_speed,
    band_limited_noise,
    edge_times,
    hermite_angle,
)
from tirefriction_ros.sim.tires import make_tire
from tirefriction_ros.sim.vehicle import imu_acceleration, simulate_braking

if TYPE_CHECKING:
    from collections.abc import Callable, Mapping

    from numpy.typing import NDArray

#: Step of the load ripple's noise, and the fine reference integration step, s.
RIPPLE_STEP_S = 5e-4
#: Integration step of the campaigns, s: a fifth of the steps of the 0.5 ms
#: reference, within the tolerances stated in `simulate_event`.
INTEGRATION_STEP_S = 2.5e-3


#: The campaign values of ``manoeuvre``.
MANOEUVRES = ('braking', 'traction')
#: A traction event's drive torque holds its peak this long, then comes off in as long, s.
TRACTION_HOLD_S = 0.3
#: After the drive torque came off, the car coasts this long, s.
TRACTION_TAIL_S = 1.0


def _range(name: str, value: Any) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in (value if isinstance(value, (list, tuple)) else [value] * 2))
    except (TypeError, ValueError):
        msg = f'{name} must be a number or a [low, high] pair, got {value!r}'
        raise ScenarioError(msg) from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
        msg = f'{name} must be a finite [low, high] with low <= high, got {value!r}'
        raise ScenarioError(msg)
    return lo, hi


@dataclass(frozen=True)
class SurfaceSpec:
    """One road surface of a campaign: how many events and what road."""

    name: str
    count: int
    mu_max: tuple[float, float]
    stiffness: tuple[float, float]
    right: str | None = None

    def __post_init__(self) -> None:
        if self.count < 0:
            msg = f'surface {self.name!r}: count must be >= 0, got {self.count!r}'
            raise ScenarioError(msg)
        if self.mu_max[0] <= 0 or self.stiffness[0] <= 0:
            msg = f'surface {self.name!r}: mu_max and stiffness must be positive'
            raise ScenarioError(msg)


@dataclass(frozen=True)
class SensorSpec:
    """Sensor imperfections of the simulated vehicle.

    Attributes
    ----------
    sample_rate_hz : float
        Wheel-speed and IMU sample rate, Hz.
    teeth : int
        ABS tone-ring teeth per revolution.
    spacing_error : float
        Std of tooth-edge position errors, as a fraction of the pitch.
    timer_resolution_s : float
        Edge-capture timer resolution, s.
    radius_mismatch : float
        Std of each wheel's relative rolling-radius error.
    load_ripple : float
        Std of the road-induced relative normal-force ripple.
    ripple_corner_hz : float
        Bandwidth of that ripple, Hz.
    imu : bool
        Whether an IMU is fitted.
    imu_noise_mps2, imu_bias_mps2 : float
        IMU white-noise std and constant-bias std, m/s^2.
    reference_rate_hz : float
        Rate of the GNSS/radar ground speed on ``/vehicle/reference_speed``,
        Hz; 0 for none.
    reference_noise_mps : float
        Its white-noise std, m/s.
    reference_latency_s : float
        Its latency: the value stamped t is the speed at t minus this, s.
    brake_torque : bool
        Whether the brake torque per wheel is published on
        ``/vehicle/brake_torque`` (as an ESC unit estimates it).
    brake_torque_error : float
        Std of each wheel's relative gain error of that estimate (pad
        friction), drawn per event.
    """

    sample_rate_hz: float = 100.0
    teeth: int = 50
    spacing_error: float = 0.01
    timer_resolution_s: float = 1e-6
    radius_mismatch: float = 0.003
    load_ripple: float = 0.03
    ripple_corner_hz: float = 8.0
    imu: bool = True
    imu_noise_mps2: float = 0.05
    imu_bias_mps2: float = 0.02
    reference_rate_hz: float = 0.0
    reference_noise_mps: float = 0.03
    reference_latency_s: float = 0.0
    brake_torque: bool = False
    brake_torque_error: float = 0.03

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            wanted = {'int': int, 'bool': bool}.get(str(f.type), float)
            kinds = (wanted,) if wanted is not float else (int, float)
            if isinstance(value, bool) is not (wanted is bool) or not isinstance(value, kinds):
                msg = f'sensors.{f.name} must be of type {wanted.__name__}, got {value!r}'
                raise ScenarioError(msg)
        if self.teeth < 4:
            msg = f'sensors.teeth must be at least 4, got {self.teeth!r}'
            raise ScenarioError(msg)
        if not 10.0 <= self.sample_rate_hz <= 2000.0:
            msg = f'sensors.sample_rate_hz must lie in [10, 2000], got {self.sample_rate_hz!r}'
            raise ScenarioError(msg)
        for name in ('spacing_error', 'timer_resolution_s', 'radius_mismatch', 'load_ripple',
                     'imu_noise_mps2', 'imu_bias_mps2', 'reference_rate_hz',
                     'reference_noise_mps', 'reference_latency_s', 'brake_torque_error'):
            if getattr(self, name) < 0:
                msg = f'sensors.{name} must be >= 0, got {getattr(self, name)!r}'
                raise ScenarioError(msg)


@dataclass(frozen=True)
class EventSpec:
    """The drawn parameters of one braking event.

    ``right_mu_max`` and ``right_stiffness`` are the road under the right
    wheels on a split-mu surface; equal to the left's otherwise. ``demand``
    is a traction event's peak drive force over the driven wheels' static
    load (None for a braking).
    """

    index: int
    surface: str
    mu_max: float
    stiffness: float
    speed_mps: float
    ramp_s: float
    seed: int
    right_mu_max: float | None = None
    right_stiffness: float | None = None
    demand: float | None = None

    @property
    def name(self) -> str:
        """Name of the event's bag directory."""
        return f'event_{self.index:03d}_{self.surface}'


@dataclass(frozen=True)
class Campaign:
    """A list of crescendo braking events and the vehicle that drives them."""

    name: str
    seed: int
    surfaces: tuple[SurfaceSpec, ...]
    tire_model: str = 'brush'
    speed_mps: tuple[float, float] = (15.0, 25.0)
    ramp_s: tuple[float, float] = (2.0, 3.0)
    coast_s: float = 1.0
    lock_torque_factor: float = 1.3
    vehicle: VehicleParams = field(default_factory=VehicleParams)
    wheels: WheelParams = field(default_factory=WheelParams)
    sensors: SensorSpec = field(default_factory=SensorSpec)
    truth_topic: bool = True
    manoeuvre: str = 'braking'
    demand: tuple[float, float] = (0.1, 0.3)

    def __post_init__(self) -> None:
        if self.manoeuvre not in MANOEUVRES:
            msg = f'manoeuvre must be one of {list(MANOEUVRES)!r}, got {self.manoeuvre!r}'
            raise ScenarioError(msg)
        if self.manoeuvre == 'traction' and not self.vehicle.driven_columns:
            msg = ("manoeuvre 'traction' needs vehicle.driven_axle front, rear or all, "
                   f'got {self.vehicle.driven_axle!r}')
            raise ScenarioError(msg)
        if not 0.0 < self.demand[0] <= self.demand[1] <= 1.5:
            msg = f'demand must lie in (0, 1.5], got {list(self.demand)!r}'
            raise ScenarioError(msg)
        checks = {
            'speed_mps': self.speed_mps[0] > 0,
            'ramp_s': self.ramp_s[0] > 0,
            'coast_s': self.coast_s >= 0,
            'lock_torque_factor': self.lock_torque_factor > 0,
        }
        for name, ok in checks.items():
            if not ok:
                msg = f'{name} must be positive, got {getattr(self, name)!r}'
                raise ScenarioError(msg)

    def events(self) -> list[EventSpec]:
        """Draw every event's parameters from the campaign seed, surface by surface."""
        rng = np.random.default_rng(self.seed)
        seeds = np.random.SeedSequence(self.seed).generate_state(
            sum(s.count for s in self.surfaces)
        )
        # the right side of split-mu roads draws from its own stream, so that adding
        # one leaves every other draw of the campaign as it was
        right_rng = np.random.default_rng([self.seed, 71])
        # and so do traction demands
        demand_rng = np.random.default_rng([self.seed, 72])
        by_name = {s.name: s for s in self.surfaces}
        out: list[EventSpec] = []
        for surface in self.surfaces:
            for _ in range(surface.count):
                spec = EventSpec(
                    index=len(out),
                    surface=surface.name,
                    mu_max=float(rng.uniform(*surface.mu_max)),
                    stiffness=float(rng.uniform(*surface.stiffness)),
                    speed_mps=float(rng.uniform(*self.speed_mps)),
                    ramp_s=float(rng.uniform(*self.ramp_s)),
                    seed=int(seeds[len(out)]),
                )
                if surface.right is not None:
                    right = by_name[surface.right]
                    spec = dataclasses.replace(
                        spec,
                        right_mu_max=float(right_rng.uniform(*right.mu_max)),
                        right_stiffness=float(right_rng.uniform(*right.stiffness)),
                    )
                if self.manoeuvre == 'traction':
                    spec = dataclasses.replace(
                        spec, demand=float(demand_rng.uniform(*self.demand)))
                out.append(spec)
        return out

    def tone_rings(self) -> list[ToothWheel]:
        """The vehicle's four tone rings; fixed for the campaign."""
        rng = np.random.default_rng([self.seed, 50])
        return [
            ToothWheel.random(self.sensors.teeth, self.sensors.spacing_error, rng)
            for _ in range(4)
        ]


def campaign_from_dict(tree: Mapping[str, Any], *, source: str = 'campaign') -> Campaign:
    """Validate a campaign mapping.

    Raises
    ------
    ScenarioError
        On a missing or invalid key, naming it.
    """
    if not isinstance(tree, dict):
        msg = f'{source}: a campaign must be a mapping, got {type(tree).__name__}'
        raise ScenarioError(msg)
    known = {'name', 'seed', 'surfaces', 'tire_model', 'speed_mps', 'ramp_s', 'coast_s',
             'lock_torque_factor', 'vehicle', 'wheels', 'sensors', 'truth_topic',
             'manoeuvre', 'demand'}
    unknown = sorted(set(tree) - known)
    if unknown:
        msg = f'{source}: unknown campaign keys {unknown!r}'
        raise ScenarioError(msg)
    try:
        surfaces = tuple(
            SurfaceSpec(
                name=str(s['name']),
                count=int(s['count']),
                mu_max=_range(f"surfaces.{s['name']}.mu_max", s['mu_max']),
                stiffness=_range(f"surfaces.{s['name']}.stiffness", s['stiffness']),
                right=None if s.get('right') is None else str(s['right']),
            )
            for s in tree['surfaces']
        )
        names = {s.name for s in surfaces}
        for s in surfaces:
            if s.right is not None and s.right not in names:
                msg = (f'{source}: surfaces.{s.name}.right must name a surface of the '
                       f'campaign, got {s.right!r}')
                raise ScenarioError(msg)
        vehicle = VehicleParams.from_flat(
            {f'vehicle.{k}': v for k, v in (tree.get('vehicle') or {}).items()}
        )
        wheels = WheelParams.from_flat(
            {f'wheels.{k}': v for k, v in (tree.get('wheels') or {}).items()}
        )
        sensor_tree = dict(tree.get('sensors') or {})
        sensors = SensorSpec(**sensor_tree)
        campaign = Campaign(
            name=str(tree.get('name', Path(source).stem)),
            seed=int(tree['seed']),
            surfaces=surfaces,
            tire_model=str(tree.get('tire_model', 'brush')),
            speed_mps=_range('speed_mps', tree.get('speed_mps', (15.0, 25.0))),
            ramp_s=_range('ramp_s', tree.get('ramp_s', (2.0, 3.0))),
            coast_s=float(tree.get('coast_s', 1.0)),
            lock_torque_factor=float(tree.get('lock_torque_factor', 1.3)),
            vehicle=vehicle,
            wheels=wheels,
            sensors=sensors,
            truth_topic=bool(tree.get('truth_topic', True)),
            manoeuvre=str(tree.get('manoeuvre', 'braking')),
            demand=_range('demand', tree.get('demand', (0.1, 0.3))),
        )
    except KeyError as err:
        msg = f'{source}: missing key {err.args[0]!r}'
        raise ScenarioError(msg) from None
    except TypeError as err:
        msg = f'{source}: {err}'
        raise ScenarioError(msg) from None
    except ConfigError as err:
        msg = f'{source}: {err}'
        raise ScenarioError(msg) from None
    if not campaign.surfaces or sum(s.count for s in campaign.surfaces) == 0:
        msg = f'{source}: a campaign needs at least one event'
        raise ScenarioError(msg)
    make_tire(campaign.tire_model, 1.0, 30.0)
    return campaign


def load_campaign(path: Path | str) -> Campaign:
    """Read and validate a campaign YAML file."""
    tree = read_yaml(path, 'campaign file', ScenarioError)
    return campaign_from_dict(tree, source=str(path))


@dataclass(frozen=True)
class SimulatedEvent:
    """One simulated event: the recording a vehicle would log, and its truth."""

    spec: EventSpec
    recording: VehicleRecording
    label: dict[str, Any]


def with_overrides(campaign: Campaign, seed: int | None, truth: bool | None) -> Campaign:
    """Return the campaign with another seed and/or truth-topic setting.

    Parameters
    ----------
    campaign : Campaign
        The campaign as read.
    seed : int or None
        The new seed; None keeps the campaign's.
    truth : bool or None
        Whether the bags carry ``/vehicle/truth/mu_max``; None keeps the
        campaign's setting.
    """
    changes: dict[str, Any] = {}
    if seed is not None:
        changes['seed'] = seed
    if truth is not None:
        changes['truth_topic'] = truth
    return dataclasses.replace(campaign, **changes)


def simulate_event(
    campaign: Campaign,
    spec: EventSpec,
    *,
    cancelled: Callable[[], bool] | None = None,
    step_s: float = INTEGRATION_STEP_S,
) -> SimulatedEvent:
    """Simulate one crescendo braking and sample its sensors.

    Parameters
    ----------
    campaign : Campaign
        The vehicle, sensors and campaign settings.
    spec : EventSpec
        The event's drawn parameters.
    cancelled : callable, optional
        Asked regularly during the integration; True stops it (see
        `tirefriction_ros.sim.vehicle.simulate_braking`). Default: never stop.
    step_s : float, optional
        Integration step, s, a whole multiple of `RIPPLE_STEP_S`; default
        `INTEGRATION_STEP_S`. ``RIPPLE_STEP_S`` gives the reference results of
        the fine step.

    Raises
    ------
    SimulationCancelledError
        If ``cancelled()`` returned True.
    ScenarioError
        If ``step_s`` is not a whole multiple of `RIPPLE_STEP_S`.

    Notes
    -----
    Every random draw is made as with the 0.5 ms step of earlier versions:
    the load ripple is drawn on the grid of `RIPPLE_STEP_S` and averaged to
    the integration step (`ripple_at_steps`), and the tone-ring edges come
    from the wheel angle interpolated between the steps (`hermite_angle`).
    So the IMU, reference-speed and brake-torque noise are the same draws.

    Tolerance against the results of the old 0.5 ms step: the truth within
    the tolerance stated in `simulate_braking`; the peak demand label within
    1e-4 relative; wheel speeds within 1e-2 relative (5e-4 on average) while
    the wheel rolls; and the estimated slope k of each event within one of
    its own ``k_std`` (``test/sim/test_integrator.py``). The edges move by
    microseconds with any change of the truth, so each 10 ms period sees
    other teeth and k is redrawn within its noise: on the 28 events of the
    paper campaign, k moved by 0.7% (median) and 5.9% at most, 0.25 k_std
    rms and 0.81 k_std at most, and no decision changed. An exact
    integration at the old step (this step at 0.5 ms) moves k as much
    (0.9% median, 0.22 k_std rms): that spread is the old step's own error,
    not the new one's.
    """
    rng = np.random.default_rng(spec.seed)
    p, sensors, wheels = campaign.vehicle, campaign.sensors, campaign.wheels
    tire = make_tire(campaign.tire_model, spec.mu_max, spec.stiffness)
    tires = [tire] * 4
    if spec.right_mu_max is not None and spec.right_stiffness is not None:
        right = make_tire(campaign.tire_model, spec.right_mu_max, spec.right_stiffness)
        tires = [tire, right, tire, right]
    radii = p.wheel_radius_m * (1.0 + rng.normal(0.0, sensors.radius_mismatch, 4))
    braked = np.zeros(4)
    braked[list(wheels.braked_index)] = 1.0
    if braked[:2].any() and braked[2:].any():
        # brake proportioning: the rear wheels get (1 - share)/share of a front wheel's torque
        rear = (1.0 - p.brake_front_share) / max(p.brake_front_share, 1e-6)
        braked[2:] *= rear
    static_front_n = p.mass_kg * 9.80665 * p.cg_to_rear_m / (2 * p.wheelbase_m)
    full_nm = campaign.lock_torque_factor * static_front_n * p.wheel_radius_m

    gains = braked.tolist()

    def brake_torque(t_s: float) -> list[float]:
        ramp = min(max(t_s - campaign.coast_s, 0.0) / spec.ramp_s, 1.0)
        level = ramp * full_nm
        return [gain * level for gain in gains]

    # the load ripple is drawn on the fine grid, as it always was, so that every later
    # draw of the event's stream is the same at any integration step
    factor = round(step_s / RIPPLE_STEP_S)
    if factor < 1 or not math.isclose(factor * RIPPLE_STEP_S, step_s, rel_tol=1e-9):
        msg = f'step_s must be a whole multiple of {RIPPLE_STEP_S} s, got {step_s!r}'
        raise ScenarioError(msg)
    duration_s = campaign.coast_s + spec.ramp_s + 0.5
    torque = brake_torque
    if campaign.manoeuvre == 'traction':
        torque, duration_s = _drive_torque(campaign, spec)
    n_steps = round(duration_s / RIPPLE_STEP_S) + 1
    ripple = np.column_stack([
        band_limited_noise(n_steps, RIPPLE_STEP_S, sensors.load_ripple,
                           sensors.ripple_corner_hz, rng)
        for _ in range(4)
    ])
    dt_s = factor * RIPPLE_STEP_S
    coarse = ripple_at_steps(ripple, factor)
    # the coarse grid may reach one step past the fine one: hold the last value there
    missing = round(duration_s / dt_s) + 1 - coarse.shape[0]
    coarse = np.concatenate([coarse, np.repeat(coarse[-1:], max(missing, 0), axis=0)])
    truth = simulate_braking(
        p, tires, radii, torque, spec.speed_mps, duration_s,
        load_ripple=coarse, dt_s=dt_s, cancelled=cancelled,
    )
    period = 1.0 / sensors.sample_rate_hz
    sample_t = np.arange(period, truth.t_s[-1], period)
    omega = np.zeros((sample_t.size, 4))
    for i, ring in enumerate(campaign.tone_rings()):
        # the tone ring's edges from the angle between the steps
        t_fine, angle = hermite_angle(truth.t_s, truth.angle_rad[:, i],
                                      truth.omega_radps[:, i], factor)
        edges = edge_times(t_fine, angle, ring, sensors.timer_resolution_s)
        omega[:, i] = abs_wheel_speed(edges, sample_t, ring.pitch_rad)
    # start once every wheel has given a speed
    valid = np.all(omega > 0, axis=1)
    first = int(np.argmax(valid))
    sample_t, omega = sample_t[first:], omega[first:]
    stamps = np.round(sample_t * NS_PER_S).astype(np.int64)
    imu_stamps = np.zeros(0, dtype=np.int64)
    imu_accel = np.zeros(0)
    if sensors.imu:
        specific = np.interp(sample_t, truth.t_s, imu_acceleration(truth))
        bias = rng.normal(0.0, sensors.imu_bias_mps2)
        imu_accel = specific + bias + rng.normal(0.0, sensors.imu_noise_mps2, sample_t.size)
        imu_stamps = stamps.copy()
    ref_stamps, ref_speed = _reference_stream(truth.t_s, truth.speed_mps, sample_t[0],
                                              sensors, spec.seed)
    brake_stamps = np.zeros(0, dtype=np.int64)
    brake_nm = np.zeros((0, 4))
    if sensors.brake_torque:
        side = np.random.default_rng([spec.seed, 5])
        gain = 1.0 + side.normal(0.0, sensors.brake_torque_error, 4)
        brake_nm = np.column_stack([
            np.interp(sample_t, truth.t_s, truth.brake_nm[:, i]) for i in range(4)
        ]) * gain
        brake_stamps = stamps.copy()
    braked_col = wheels.braked_index[0]
    if campaign.manoeuvre == 'traction':
        braked_col = p.driven_columns[0]
    tire_by_wheel = dict(zip(wheels.names, tires, strict=True))
    label = {
        'bag': spec.name,
        'surface': spec.surface,
        'mu_max': float(tire.mu_max),
        'stiffness': spec.stiffness,
        'speed_mps': spec.speed_mps,
        'ramp_s': spec.ramp_s,
        'seed': spec.seed,
        'wheel': wheels.names[braked_col],
        'peak_demand': float(np.max(np.abs(truth.mu[:, braked_col]))),
        'mu_max_by_wheel': {n: float(t.mu_max) for n, t in tire_by_wheel.items()},
        'manoeuvre': campaign.manoeuvre,
    }
    recording = VehicleRecording(
        wheel_names=wheels.names,
        wheel_stamps_ns=stamps,
        omega_radps=omega,
        imu_stamps_ns=imu_stamps,
        imu_accel_mps2=imu_accel,
        ref_stamps_ns=ref_stamps,
        ref_speed_mps=ref_speed,
        brake_stamps_ns=brake_stamps,
        brake_nm=brake_nm,
        truth_mu_max=float(tire.mu_max) if campaign.truth_topic else None,
    )
    return SimulatedEvent(spec, recording, label)


def ripple_at_steps(ripple: NDArray[np.float64], factor: int) -> NDArray[np.float64]:
    """The fine load ripple as the coarse step sees it: its mean about each step's time.

    Parameters
    ----------
    ripple : ndarray, shape (n, 4)
        Ripple on the fine grid of `RIPPLE_STEP_S`.
    factor : int
        Fine steps per integration step, at least 1.

    Returns
    -------
    ripple : ndarray, shape (ceil(n / factor), 4)
        At fine index ``0, factor, 2 factor, ...``: the trapezoidal mean of the
        ``factor + 1`` fine samples centred there (the ends repeated), so that
        the coarse step integrates the load the fine one did. ``factor == 1``
        returns the input.
    """
    if factor <= 1:
        return ripple
    half = factor // 2
    padded = np.concatenate([np.repeat(ripple[:1], half, axis=0), ripple,
                             np.repeat(ripple[-1:], factor - half, axis=0)])
    weights = np.ones(factor + 1)
    weights[[0, -1]] = 0.5
    weights /= weights.sum()
    means = np.column_stack([
        np.convolve(padded[:, j], weights, mode='valid') for j in range(ripple.shape[1])
    ])
    return means[:ripple.shape[0]:factor]


def _drive_torque(
    campaign: Campaign, spec: EventSpec
) -> tuple[Callable[[float], NDArray[np.float64]], float]:
    """The engine torque of a traction event on each wheel, and the time to simulate, s.

    The torque is negative (a drive torque, as `simulate_braking` takes it),
    split equally over the driven wheels (an open differential). It ramps
    over the event's ramp time to the peak that asks ``spec.demand`` of the
    driven wheels' static load, holds it for `TRACTION_HOLD_S`, and comes
    off in as long.
    """
    p = campaign.vehicle
    driven = list(p.driven_columns)
    weight = p.mass_kg * 9.80665
    axle = np.array([p.cg_to_rear_m] * 2 + [p.cg_to_front_m] * 2)
    static = axle * weight / (2 * p.wheelbase_m)
    demand = 0.2 if spec.demand is None else spec.demand
    # the drive force the demand asks of the static load (load transfer adds a little)
    force = demand * float(static[driven].sum())
    per_wheel = np.zeros(4)
    per_wheel[driven] = force * p.wheel_radius_m / len(driven)
    start = campaign.coast_s
    top = start + spec.ramp_s
    hold = top + TRACTION_HOLD_S
    off = hold + TRACTION_HOLD_S

    def drive_torque(t_s: float) -> NDArray[np.float64]:
        if t_s <= top:
            level = max(t_s - start, 0.0) / spec.ramp_s
        else:
            level = min(max((off - t_s) / TRACTION_HOLD_S, 0.0), 1.0)
        return -level * per_wheel

    return drive_torque, off + TRACTION_TAIL_S


def _reference_stream(
    t_s: NDArray[np.float64], speed_mps: NDArray[np.float64], start_s: float,
    sensors: SensorSpec, seed: int,
) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """The GNSS/radar ground speed: stamps, ns, and speeds, m/s; empty when not fitted.

    The value stamped t is the true speed at t - latency plus white noise;
    its noise comes from its own random stream, so the other sensors are
    drawn as without it.
    """
    if sensors.reference_rate_hz <= 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0)
    rng = np.random.default_rng([seed, 3])
    period = 1.0 / sensors.reference_rate_hz
    times = np.arange(start_s, t_s[-1], period)
    truth = np.interp(times - sensors.reference_latency_s, t_s, speed_mps)
    values = truth + rng.normal(0.0, sensors.reference_noise_mps, times.size)
    return np.round(times * NS_PER_S).astype(np.int64), values
