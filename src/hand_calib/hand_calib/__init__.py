"""Per-user hand model calibration from a calibration motion."""

__version__ = "0.1.0"
