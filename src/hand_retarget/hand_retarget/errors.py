"""Domain errors of the retargeter; each one carries a message that says what was wrong and where."""

from __future__ import annotations


class RetargetError(Exception):
    """Base class for every error raised by hand_retarget."""


class UrdfError(RetargetError, ValueError):
    """A URDF is unsafe, malformed, or lacks a link/joint that the configuration needs."""


class ConfigError(RetargetError, ValueError):
    """A robot hand configuration (YAML or ROS parameters) is malformed; ``field`` names the offending field."""

    def __init__(self, field: str, message: str) -> None:
        super().__init__(f"config field '{field}': {message}")
        self.field = field


class SolverError(RetargetError, ValueError):
    """A solver was given inputs of the wrong shape or an unknown mode."""
