"""Live rigs: multi-camera capture node and ChArUco rig calibration."""

__version__ = "0.1.0"
