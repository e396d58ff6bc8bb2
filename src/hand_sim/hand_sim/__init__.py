"""Multi-camera hand simulator: primitive-surface renderer, camera rigs, motions and rosbag2 writer."""

__version__ = "0.1.0"
