"""Errors raised while reading or writing bags."""

from __future__ import annotations

from tirefriction_ros.core.errors import TireFrictionError


class BagFormatError(TireFrictionError):
    """A bag is missing, unreadable, or lacks the topics the project needs."""
