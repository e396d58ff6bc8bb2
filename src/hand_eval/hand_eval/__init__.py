"""Graph launcher, bag player and recorder, replay evaluator and report."""

__version__ = "0.1.0"
