"""Validated configuration of the camera node: its parameters (:class:`CameraNodeConfig`, :func:`node_params`) plus
the per-camera capture keys of the rig YAML.

The rig YAML is the one ``hand-rig-calib`` writes (hand_msgs_py.camera schema).  The camera node reads these extra
keys in each ``cameras[i]`` entry:

=============  ==========================================================================================
``device``     required: an int (OpenCV device index, e.g. 0 for /dev/video0) or a string (video file path,
               relative paths are relative to the YAML file; or a URL such as ``rtsp://...``)
``exposure``   optional float: CAP_PROP_EXPOSURE (backend units; auto exposure is switched off when given)
``fps``        optional float: CAP_PROP_FPS requested from the device
``width``,     the rig's image size (already in the schema): requested as CAP_PROP_FRAME_WIDTH/HEIGHT;
``height``     frames of any other size are rejected and reported, since the intrinsics are for this size
=============  ==========================================================================================
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from hand_msgs_py.camera import Rig, load_rig_dict, rig_from_dict
from hand_msgs_py.contract import NAMESPACE, camera_index
from hand_msgs_py.params import ParamError, ParamSpec, check_fields, describe

from .errors import CaptureConfigError

NODE_NAME = "camera"
ENCODINGS = ("mono8", "bgr8")


@dataclass(frozen=True)
class CameraSource:
    """Where one camera's frames come from and which capture properties to request."""

    index: int
    name: str
    device: int | str
    width: int
    height: int
    exposure: float | None = None
    fps: float | None = None

    @property
    def is_file(self) -> bool:
        """True for a video file (rewound at its end when looping), False for a device index or a URL."""
        return isinstance(self.device, str) and "://" not in self.device


def _opt_float(entry: dict[str, Any], key: str, where: str, positive: bool) -> float | None:
    if entry.get(key) is None:
        return None
    v = entry[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise CaptureConfigError(f"{where}: '{key}' must be a number, got {v!r}")
    if positive and v <= 0:
        raise CaptureConfigError(f"{where}: '{key}' must be positive, got {v}")
    return float(v)


def sources_from_rig_dict(data: dict[str, Any], base_dir: str | os.PathLike[str] = ".", source: str = "<rig>"
                          ) -> tuple[Rig, tuple[CameraSource, ...]]:
    """Validate a rig dict with capture extras: the Rig and one CameraSource per camera."""
    rig = rig_from_dict(data, source)
    out = []
    for i, entry in enumerate(data["cameras"]):
        where = f"{source}: cameras[{i}] ({entry.get('name')})"
        try:
            index = camera_index(str(entry["name"]))
        except ValueError as exc:
            raise CaptureConfigError(f"{where}: {exc}") from exc
        if "device" not in entry:
            raise CaptureConfigError(f"{where}: missing 'device' (an int device index or a video file path)")
        dev = entry["device"]
        if isinstance(dev, bool) or not isinstance(dev, (int, str)):
            raise CaptureConfigError(f"{where}: 'device' must be an int index or a path string, got {dev!r}")
        if isinstance(dev, int) and dev < 0:
            raise CaptureConfigError(f"{where}: device index must be >= 0, got {dev}")
        if isinstance(dev, str):
            if not dev:
                raise CaptureConfigError(f"{where}: 'device' is an empty string")
            if "://" not in dev:
                p = Path(dev)
                if not p.is_absolute():
                    p = Path(base_dir) / p
                if not p.is_file():
                    raise CaptureConfigError(f"{where}: video file {p} does not exist")
                dev = str(p)
        out.append(CameraSource(index, str(entry["name"]), dev, int(entry["width"]), int(entry["height"]),
                                _opt_float(entry, "exposure", where, False), _opt_float(entry, "fps", where, True)))
    idx = [s.index for s in out]
    if len(set(idx)) != len(idx):
        raise CaptureConfigError(f"{source}: camera names map to duplicate indices {idx}")
    return rig, tuple(out)


@dataclass(frozen=True)
class CameraNodeConfig:
    """Parameters of the camera node, validated once (the node declares them from here)."""

    rig: str = ""
    """Path of the rig YAML (hand-rig-calib's, with a ``device`` key per camera); required."""
    encoding: str = field(default="bgr8", metadata={"choices": ENCODINGS})
    """Image encoding published: ``mono8`` or ``bgr8``."""
    rate_hz: float = 30.0
    """Hz. Capture sets per second (grab all, stamp, retrieve all). (0, 1000]"""
    grab_timeout_s: float = 0.5
    """s. A camera that has not grabbed within this is missing from the set. (0, 60]"""
    retry_initial_s: float = 0.5
    """s. First wait before reopening a failed device (doubling up to ``retry_max_s``). (0, 3600]"""
    retry_max_s: float = 10.0
    """s. Longest wait between reopening attempts (at least ``retry_initial_s``). (0, 3600]"""
    loop_video: bool = True
    """Rewind a video file at its end instead of reporting it finished."""
    namespace: str = NAMESPACE
    """Namespace of the camera topics (absolute)."""
    diagnostics_period_s: float = 1.0
    """s. Period of the /diagnostics message. (0, 60]"""

    def __post_init__(self) -> None:
        if not self.rig:
            raise CaptureConfigError("parameter 'rig' (path of the rig YAML) is required")
        try:
            check_fields(self)
        except ParamError as exc:
            raise CaptureConfigError(str(exc)) from exc
        if self.retry_max_s < self.retry_initial_s:
            raise CaptureConfigError(f"retry_max_s ({self.retry_max_s}) must be >= retry_initial_s "
                                     f"({self.retry_initial_s})")
        if not self.namespace.startswith("/"):
            raise CaptureConfigError(f"namespace must be absolute (start with '/'), got {self.namespace!r}")

    def load_sources(self) -> tuple[Rig, tuple[CameraSource, ...]]:
        """Read and validate the rig YAML named by ``rig``."""
        p = Path(self.rig)
        try:
            data = load_rig_dict(p)
        except FileNotFoundError as exc:
            raise CaptureConfigError(f"rig file {p} does not exist") from exc
        except (ValueError, yaml.YAMLError) as exc:
            raise CaptureConfigError(f"{p}: {exc}") from exc
        return sources_from_rig_dict(data, p.parent, str(p))


def node_params() -> list[ParamSpec]:
    """Every parameter the camera node declares (the fields of :class:`CameraNodeConfig`)."""
    return describe(CameraNodeConfig)
