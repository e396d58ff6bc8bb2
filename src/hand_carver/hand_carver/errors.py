"""Domain errors of the carver; every one carries a message that says what was wrong."""

from __future__ import annotations

from typing import Any

from hand_msgs_py.params import ParamError, check_fields


class CarverError(Exception):
    """Base class for every error raised by hand_carver."""


class ConfigError(CarverError, ValueError):
    """A carver parameter is invalid; ``field`` names it (dotted path, e.g. ``silhouette.cam2.method``)."""

    def __init__(self, field: str, message: str) -> None:
        super().__init__(f"carver parameter '{field}': {message}")
        self.field = field


def check_config(instance: Any, prefix: str = "") -> None:
    """Check a config dataclass's fields against their declared ranges and choices; :class:`ConfigError` if not."""
    try:
        check_fields(instance, prefix)
    except ParamError as exc:
        raise ConfigError(exc.name, str(exc).split(": ", 1)[-1]) from exc


class CarveInputError(CarverError, ValueError):
    """Silhouettes and cameras given to the carving core do not fit together (count, shape, dtype)."""


class SilhouetteError(CarverError, ValueError):
    """A silhouette extractor got an image it cannot use (shape, channels) or is not ready (no background)."""


class FrameError(CarverError, ValueError):
    """One camera frame of a capture set is unusable; ``reason`` is a short key counted in diagnostics."""

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason = reason


class SyncError(CarverError, ValueError):
    """The stamp synchronizer was configured or fed inconsistently (unknown camera index, bad slop)."""


class BagCarveError(CarverError):
    """A bag cannot be carved: no camera topics, missing calibration, output exists."""
