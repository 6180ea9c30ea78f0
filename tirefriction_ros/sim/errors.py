"""Errors of the synthetic vehicle."""

from __future__ import annotations

from tirefriction_ros.core.errors import ConfigError, TireFrictionError


class ScenarioError(ConfigError):
    """A scenario or campaign file is invalid."""


class SimulationCancelledError(TireFrictionError):
    """A simulation was stopped on request before it finished."""
