"""Human hand joint states to robot hand joint commands, within the robot's limits."""

__version__ = "0.1.0"
