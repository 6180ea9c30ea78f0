"""Errors raised by the science core, and the base of the project's hierarchy."""

from __future__ import annotations


class TireFrictionError(Exception):
    """Base of every error that the project raises on purpose."""


class ConfigError(TireFrictionError):
    """A parameter or configuration value is invalid."""


class EstimationError(TireFrictionError):
    """An estimate cannot be computed from the data given."""
