"""Domain errors of the shared vocabulary; every one carries a message that says what was wrong."""

from __future__ import annotations


class HandMsgsError(Exception):
    """Base class for every error raised by hand_msgs_py."""


class ConversionError(HandMsgsError, ValueError):
    """A message could not be converted to or from numpy (size, step, encoding, field layout)."""


class EncodingError(ConversionError):
    """An image encoding is not one of the supported encodings."""


class IntrinsicsError(ConversionError):
    """Camera intrinsics are malformed: non-finite, wrong shape or impossible values."""


class ProfileError(HandMsgsError, ValueError):
    """A user profile is malformed; ``field`` names the offending field (dotted path)."""

    def __init__(self, field: str, message: str) -> None:
        super().__init__(f"profile field '{field}': {message}")
        self.field = field


class ProfileNameError(ProfileError):
    """A profile name or path is unsafe (bad characters, or it escapes the profile directory)."""


class ProfileExistsError(HandMsgsError, FileExistsError):
    """A profile or rig file already exists and overwriting was not requested."""


class RigError(HandMsgsError, ValueError):
    """A rig description (cameras, intrinsics, extrinsics) is malformed."""


class KinematicsError(HandMsgsError, ValueError):
    """Joint vectors or wrist poses given to the kinematics have the wrong shape or are non-finite."""


class BagError(HandMsgsError):
    """A bag cannot be read or written: missing metadata, truncated file, checksum mismatch, unknown type."""
