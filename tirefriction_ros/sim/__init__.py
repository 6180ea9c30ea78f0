"""The synthetic vehicle: tyre models, braking dynamics, ABS sensors and campaigns."""

from __future__ import annotations

from tirefriction_ros.sim.background import BackgroundSimulation
from tirefriction_ros.sim.errors import ScenarioError, SimulationCancelledError
from tirefriction_ros.sim.scenario import (
    Campaign,
    EventSpec,
    SensorSpec,
    SimulatedEvent,
    SurfaceSpec,
    campaign_from_dict,
    load_campaign,
    simulate_event,
    with_overrides,
)
from tirefriction_ros.sim.sensors import (
    ToothWheel,
    abs_wheel_speed,
    band_limited_noise,
    edge_times,
)
from tirefriction_ros.sim.tires import (
    BrushTire,
    BurckhardtTire,
    MagicFormulaTire,
    TireModel,
    brush_mu,
    brush_slip,
    make_tire,
    secant_slope,
)
from tirefriction_ros.sim.vehicle import Trajectory, imu_acceleration, simulate_braking

__all__ = [
    'BackgroundSimulation',
    'BrushTire',
    'BurckhardtTire',
    'Campaign',
    'EventSpec',
    'MagicFormulaTire',
    'ScenarioError',
    'SensorSpec',
    'SimulatedEvent',
    'SimulationCancelledError',
    'SurfaceSpec',
    'TireModel',
    'ToothWheel',
    'Trajectory',
    'abs_wheel_speed',
    'band_limited_noise',
    'brush_mu',
    'brush_slip',
    'campaign_from_dict',
    'edge_times',
    'imu_acceleration',
    'load_campaign',
    'make_tire',
    'secant_slope',
    'simulate_braking',
    'simulate_event',
    'with_overrides',
]
