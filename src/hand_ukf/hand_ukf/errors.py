"""Domain errors of the tracker; every one carries a message saying what was wrong and where."""

from __future__ import annotations


class HandUkfError(Exception):
    """Base class for every error raised by hand_ukf."""


class ConfigError(HandUkfError, ValueError):
    """A tracker parameter is missing, of the wrong type or out of its documented range."""

    def __init__(self, name: str, msg: str) -> None:
        super().__init__(f"parameter '{name}': {msg}")
        self.name = name


class DofSetError(ConfigError):
    """The requested DOF set names an unknown joint or an unknown preset."""


class NumericalError(HandUkfError, ArithmeticError):
    """The covariance lost positive definiteness (a Cholesky factorization failed) or the state became non-finite."""


class ObservationError(HandUkfError, ValueError):
    """The voxel input cannot be used (wrong shape, no finite points, non-positive voxel size)."""


class InitializationError(HandUkfError):
    """Automatic initialization could not find a hand in the voxel cloud (too few voxels)."""


class ProfileSourceError(HandUkfError):
    """No hand profile arrived from the expected source (parameter ``profile`` or the user-model topic)."""
