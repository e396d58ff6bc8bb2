"""Domain errors of the live-rig package; each one is raised with a message that says what was wrong."""

from __future__ import annotations


class HandRigError(Exception):
    """Base class for every error raised by hand_rig."""


class BoardSpecError(HandRigError, ValueError):
    """The ChArUco board description is inconsistent (sizes, dictionary too small, bad field)."""


class DetectionError(HandRigError, ValueError):
    """Board detections are unusable: wrong shapes, unknown corner ids, images of the wrong size."""


class TooFewCornersError(HandRigError, ValueError):
    """A camera has too few usable board corners (or views) to be calibrated."""


class CameraNeverSawBoardError(HandRigError, ValueError):
    """A camera of the rig has no view of the board at all."""


class ViewGraphError(HandRigError, ValueError):
    """The view graph is disconnected: some cameras share no view with the others."""


class CalibOptionsError(HandRigError, ValueError):
    """Calibration options are out of range (corner/view minimums, loss, incidence, outlier factor, world)."""


class CalibrationError(HandRigError, RuntimeError):
    """The optimisation failed or produced a non-finite or implausible result."""


class InputError(HandRigError, ValueError):
    """Calibration input (image folders, bag) is missing, empty or malformed."""


class CaptureConfigError(HandRigError, ValueError):
    """The camera-node configuration (rig YAML extras, parameters) is invalid."""


class CaptureError(HandRigError, RuntimeError):
    """A capture device could not be opened, grabbed or retrieved."""
