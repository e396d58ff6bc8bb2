"""The thesis's baselines: the virtual-force model fitting and the generic (uncalibrated) quadric hand model."""
