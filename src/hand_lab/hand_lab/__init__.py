"""The laboratory: what exists to measure, compare or reproduce, never what runs on a robot."""

__version__ = "0.1.0"
