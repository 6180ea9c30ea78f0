"""Errors of the synthetic vehicle."""

from __future__ import annotations

from tirefriction_ros.core.errors import ConfigError


class ScenarioError(ConfigError):
    """A scenario or campaign file is invalid."""
