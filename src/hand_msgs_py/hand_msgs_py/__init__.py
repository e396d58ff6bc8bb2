"""Shared vocabulary: topic/frame contract, numpy<->message conversions, hand skeleton and kinematics, user profiles,
bag I/O."""

__version__ = "0.1.0"
