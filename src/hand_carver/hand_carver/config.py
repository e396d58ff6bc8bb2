"""The carver's validated configuration and its ROS parameters, stated once.

:class:`CarverConfig` is what the node, ``hand-carve`` and the offline iterator share.  Its fields, with the
docstrings below them, are the node's parameters (:func:`node_params`): the nested ``sync`` and ``silhouette``
sections keep their dotted names (``sync.mode``, ``silhouette.threshold``), the carving section is flat
(``leaf_size``, ``min_views``; the box is ``workspace.centre`` / ``workspace.size``) and the per-camera lists are
``silhouette.methods`` / ``silhouette.bg_files``.  :meth:`CarverConfig.from_flat` builds the config from those flat
names, so a ROS params file, ``hand-carve --set`` and the node read the same names.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from hand_msgs_py.params import ParamError, ParamSpec, build, check_kind, describe

from .errors import ConfigError, check_config
from .octree import CarveConfig
from .silhouette import SilhouetteConfig
from .sync import SyncConfig

NODE_NAME = "carver"
IMAGE_QOS = ("sensor", "reliable")
IMAGE_TRANSPORTS = ("raw", "compressed")

#: Parameter names that are not the dataclass path: the carving section is flat, the box is ``workspace.*``.
_RENAMED = {"carve.workspace_centre": "workspace.centre", "carve.workspace_size": "workspace.size",
            "silhouette_methods": "silhouette.methods", "silhouette_bg_files": "silhouette.bg_files"}
_FIELD_PATH = {v: k for k, v in _RENAMED.items()}

#: An empty array cannot be a ROS parameter default (rclpy would type it as a byte array, and a params file cannot
#: hold an empty list), so such parameters are declared with this one-element placeholder, which means empty.
_EMPTY: dict[str, list[Any]] = {"int_array": [0], "string_array": [""]}


@dataclass(frozen=True)
class CarverConfig:
    """Every carver parameter (see :func:`node_params` for their ROS names)."""

    num_cameras: int = 8
    """Cameras cam0..cam{N-1}. [1, 64]"""
    namespace: str = "/hand"
    """Namespace of the camera topics and of the voxel output."""
    rig_file: str = ""
    """Rig YAML (hand_msgs_py.camera) to use instead of the camera_info/pose topics; empty: the topics."""
    config_file: str = ""
    """YAML with a per-camera ``silhouettes: {cam2: {method: color, ...}}`` section; empty: none."""
    image_qos: str = field(default="sensor", metadata={"choices": IMAGE_QOS})
    """QoS of the image and camera_info subscriptions: ``sensor`` (best effort, live cameras) or ``reliable``
    (lock-step replay)."""
    image_queue_depth: int = 50
    """Subscription depth of the image and camera_info topics. [1, 1000]"""
    image_transport: str = field(default="raw", metadata={"choices": IMAGE_TRANSPORTS})
    """``raw``: sensor_msgs/Image on ``{namespace}/cam{i}/image_raw``; ``compressed``: sensor_msgs/CompressedImage
    (lossless PNG or run-length mono8, hand_carver.transport) on ``{namespace}/cam{i}/image_raw/compressed``."""
    sync: SyncConfig = field(default_factory=SyncConfig)
    carve: CarveConfig = field(default_factory=CarveConfig)
    silhouette: SilhouetteConfig = field(default_factory=SilhouetteConfig)
    silhouette_methods: tuple[str, ...] = ()
    """One silhouette method per camera, overriding ``silhouette.method``; empty: every camera uses it."""
    silhouette_bg_files: tuple[str, ...] = ()
    """One background image per camera, overriding ``silhouette.bg_file``; empty: every camera uses it."""
    publish_surface: bool = False
    """Also publish the surface voxels (at least one empty face neighbour) on ``{namespace}/voxels_surface``."""
    warn_throttle_s: float = 5.0
    """s. One warning per drop reason per this long (every drop is counted in /diagnostics). [0, 3600]"""
    diagnostics_period_s: float = 1.0
    """s. Period of the /diagnostics message. (0, 60]"""
    silhouettes: tuple[SilhouetteConfig, ...] = field(default=(), metadata={"param": False})
    """Per-camera silhouette settings: derived from ``silhouette``, the per-camera lists and ``config_file`` unless
    given (one entry for every camera, or one per camera)."""

    def __post_init__(self) -> None:
        if isinstance(self.num_cameras, bool) or int(self.num_cameras) != self.num_cameras:
            raise ConfigError("num_cameras", f"must be an integer, got {self.num_cameras!r}")
        object.__setattr__(self, "num_cameras", int(self.num_cameras))
        object.__setattr__(self, "image_queue_depth", int(self.image_queue_depth))
        check_config(self)
        if not self.namespace.startswith("/"):
            raise ConfigError("namespace", f"must start with '/', got {self.namespace!r}")
        if self.rig_file and not Path(self.rig_file).is_file():
            raise ConfigError("rig_file", f"{self.rig_file} does not exist")
        sils = tuple(self.silhouettes) or self._derive_silhouettes()
        if len(sils) == 1:
            sils = sils * self.num_cameras
        if len(sils) != self.num_cameras:
            raise ConfigError("silhouettes", f"need 1 or num_cameras={self.num_cameras} entries, got {len(sils)}")
        object.__setattr__(self, "silhouettes", sils)

    def _derive_silhouettes(self) -> tuple[SilhouetteConfig, ...]:
        """One config per camera: ``silhouette``, then the per-camera lists, then the ``config_file`` section."""
        n = self.num_cameras
        base = self.silhouette
        methods = list(self.silhouette_methods) or [base.method] * n
        bg_files = list(self.silhouette_bg_files) or [base.bg_file] * n
        for name, values in (("silhouette.methods", methods), ("silhouette.bg_files", bg_files)):
            if len(values) != n:
                raise ConfigError(name, f"needs {n} entries (one per camera), got {len(values)}")
        overrides = self._config_file_overrides()
        if not overrides and all(m == base.method for m in methods) and all(b == base.bg_file for b in bg_files):
            return (base,)
        out = []
        for i in range(n):
            entry = {**dataclasses.asdict(base), "method": methods[i], "bg_file": bg_files[i],
                     **(overrides.get(f"cam{i}") or {})}
            try:
                out.append(SilhouetteConfig.from_dict(entry))
            except ConfigError as exc:
                raise ConfigError(f"silhouette.cam{i}.{exc.field.split('.')[-1]}", str(exc)) from exc
        return tuple(out)

    def _config_file_overrides(self) -> dict[str, Any]:
        """The ``silhouettes`` section of ``config_file`` (camera name -> silhouette keys); {} without a file."""
        if not self.config_file:
            return {}
        path = Path(self.config_file)
        if not path.is_file():
            raise ConfigError("config_file", f"{path} does not exist")
        try:
            data = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
        except yaml.YAMLError as exc:
            raise ConfigError("config_file", f"{path} is not valid YAML: {exc}") from exc
        if not isinstance(data, Mapping):
            raise ConfigError("config_file", f"{path} must hold a mapping")
        overrides = dict(data.get("silhouettes", {}) or {})
        cams = [f"cam{i}" for i in range(self.num_cameras)]
        bad = sorted(k for k in overrides if k not in cams)
        if bad:
            raise ConfigError(f"silhouettes.{bad[0]}", f"is not a camera of this {self.num_cameras}-camera rig")
        return overrides

    @classmethod
    def from_flat(cls, params: Mapping[str, Any]) -> CarverConfig:
        """Build from flat parameter names (those of :func:`node_params`; missing names keep their defaults).

        Unknown names, values of the wrong type and out-of-range values are a :class:`ConfigError` naming the
        parameter; a placeholder (``[""]``, ``[0]``) of an array parameter means empty.
        """
        specs = {s.name: s for s in node_params()}
        values: dict[str, Any] = {}
        for name, value in params.items():
            spec = specs.get(name)
            if spec is None:
                raise ConfigError(name, "unknown parameter")
            if isinstance(value, tuple):
                value = list(value)
            try:
                check_kind(spec, value)
            except ParamError as exc:
                raise ConfigError(name, str(exc).split(": ", 1)[-1]) from exc
            if spec.kind in _EMPTY and value == _EMPTY[spec.kind]:
                value = []
            values[_FIELD_PATH.get(name, _field_path(name))] = value
        try:
            built: CarverConfig = build(cls, values)
        except ParamError as exc:
            raise ConfigError(_ros_name(exc.name), str(exc).split(": ", 1)[-1]) from exc
        return built


def _ros_name(path: str) -> str:
    """The parameter name of a dataclass path (``carve.leaf_size`` -> ``leaf_size``)."""
    return _RENAMED.get(path, path.removeprefix("carve."))


def _field_path(name: str) -> str:
    """The dataclass path of a parameter name (the inverse of :func:`_ros_name`)."""
    carve = {f.name for f in dataclasses.fields(CarveConfig)}
    return f"carve.{name}" if name in carve else name


def node_params() -> list[ParamSpec]:
    """Every parameter the carver node declares, with its ROS name, default, description and range."""
    out = []
    for s in describe(CarverConfig):
        spec = dataclasses.replace(s, name=_ros_name(s.name))
        if spec.kind in _EMPTY and spec.default == []:
            placeholder = _EMPTY[spec.kind]
            spec = dataclasses.replace(spec, default=list(placeholder),
                                       description=f"{spec.description} Declared as {placeholder} (empty).")
        out.append(spec)
    return out


def flatten_params(data: Mapping[str, Any]) -> dict[str, Any]:
    """A parameter mapping in any of three shapes -> flat dotted names.

    Accepts flat names (``{"sync.mode": "exact"}``), nested sections (``{"sync": {"mode": "exact"}}``) and a ROS 2
    params file (``{"carver": {"ros__parameters": {...}}}`` or ``/**/carver``).
    """
    if len(data) == 1:
        (only,) = data.values()
        if isinstance(only, Mapping) and "ros__parameters" in only:
            data = only["ros__parameters"]
    out: dict[str, Any] = {}

    def walk(prefix: str, d: Mapping[str, Any]) -> None:
        for k, v in d.items():
            name = f"{prefix}{k}"
            if isinstance(v, Mapping):
                walk(f"{name}.", v)
            else:
                out[name] = v

    walk("", data)
    return out
