"""Domain errors of the laboratory; each carries a message saying what was wrong."""

from __future__ import annotations

from hand_msgs_py.params import ParamError


class LabError(Exception):
    """Base class for every error raised by hand_lab; the CLIs turn it into a one-line message and an exit code."""

    exit_code = 1


class ForceConfigError(LabError, ParamError):
    """A parameter of the virtual-force fitting is out of its documented range (names the parameter)."""

    def __init__(self, name: str, message: str) -> None:
        ParamError.__init__(self, name, message)


class FitError(LabError, RuntimeError):
    """The virtual-force fitter was used out of order (no frame set before fitting)."""


class BenchError(LabError):
    """A benchmark cannot run: missing input data, unknown run name, a stage that failed to start."""

    exit_code = 2


class CompareError(LabError):
    """The baseline comparison cannot score: no rig or silhouettes in a bag, no ground truth, an estimator silent."""

    exit_code = 5
