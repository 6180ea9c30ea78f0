"""The nodes by name, and the parameter groups each one declares.

This module imports no rclpy, so the offline tools can write parameter files
for the nodes (`node_parameters`) and the parameter reference can be
generated without a ROS installation.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from tirefriction_ros.bagio.params import RecorderParams
from tirefriction_ros.core.params import (
    BaselineParams,
    ClassifierParams,
    EventParams,
    IngestionParams,
    ObserverParams,
    RegressionParams,
    TractionParams,
    VehicleParams,
    WheelParams,
)
from tirefriction_ros.sim.params import SimulatorParams

if TYPE_CHECKING:
    from tirefriction_ros.core.params import EstimatorConfig
    from tirefriction_ros.core.schema import ParamGroup

WHEEL_SPEED_NODE = 'wheel_speed_node'
SLIP_ESTIMATOR_NODE = 'slip_estimator_node'
MU_MAX_CLASSIFIER_NODE = 'mu_max_classifier_node'
VEHICLE_SIM_NODE = 'vehicle_sim_node'
BAG_RECORDER_NODE = 'bag_recorder_node'

#: The estimator's parameter groups each estimator node declares, by node name.
NODE_GROUPS: dict[str, tuple[type[ParamGroup], ...]] = {
    WHEEL_SPEED_NODE: (WheelParams, IngestionParams),
    SLIP_ESTIMATOR_NODE: (VehicleParams, WheelParams, ObserverParams),
    # the vehicle group for vehicle.driven_axle (which wheels have traction events), the
    # observer group for observer.max_speed_std_mps and the fit's lag (derivative_window)
    MU_MAX_CLASSIFIER_NODE: (VehicleParams, WheelParams, ObserverParams, EventParams,
                             RegressionParams, ClassifierParams, TractionParams, BaselineParams),
}

#: Every node's parameter groups: the estimator's, the simulator's and the recorder's.
ALL_NODE_GROUPS: dict[str, tuple[type[ParamGroup], ...]] = {
    **NODE_GROUPS,
    VEHICLE_SIM_NODE: (SimulatorParams,),
    BAG_RECORDER_NODE: (RecorderParams,),
}


def node_parameters(config: EstimatorConfig) -> dict[str, dict[str, Any]]:
    """The parameters of each estimator node, as a parameter file holds them.

    Examples
    --------
    >>> from tirefriction_ros.core.params import EstimatorConfig
    >>> params = node_parameters(EstimatorConfig())
    >>> sorted(params)
    ['mu_max_classifier_node', 'slip_estimator_node', 'wheel_speed_node']
    >>> params['mu_max_classifier_node']['classifier.mu_cut']
    0.4
    """
    return {
        node: {k: v for g in groups for k, v in getattr(config, g.prefix).to_flat().items()}
        for node, groups in NODE_GROUPS.items()
    }
