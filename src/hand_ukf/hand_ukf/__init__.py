"""Unscented Kalman Filter hand tracker: wrist pose, palm orientation and finger joint angles from voxels."""

__version__ = "0.1.0"
