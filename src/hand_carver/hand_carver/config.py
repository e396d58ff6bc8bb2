"""The carver's validated configuration, built once from ROS parameters, a YAML file or keyword arguments.

Everything the node, the CLI and the benchmark share lives here, so the two front doors cannot drift apart.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Mapping

import yaml

from .errors import ConfigError
from .octree import CarveConfig
from .silhouette import SilhouetteConfig
from .sync import SYNC_MODES

IMAGE_QOS = ("sensor", "reliable")


@dataclass(frozen=True)
class CarverConfig:
    """All carver parameters (see src/hand_carver/README.md for the table)."""

    num_cameras: int = 8
    namespace: str = "/hand"
    rig_file: str = ""
    sync_mode: str = "exact"
    sync_slop: float = 0.005
    sync_timeout: float = 1.0
    sync_queue_size: int = 30
    image_qos: str = "sensor"
    image_queue_depth: int = 50
    carve: CarveConfig = field(default_factory=CarveConfig)
    silhouettes: tuple[SilhouetteConfig, ...] = ()
    publish_surface: bool = False
    warn_throttle_s: float = 5.0
    diagnostics_period_s: float = 1.0

    def __post_init__(self) -> None:
        if int(self.num_cameras) != self.num_cameras or self.num_cameras < 1:
            raise ConfigError("num_cameras", f"must be an integer >= 1, got {self.num_cameras!r}")
        object.__setattr__(self, "num_cameras", int(self.num_cameras))
        if not self.namespace.startswith("/"):
            raise ConfigError("namespace", f"must start with '/', got {self.namespace!r}")
        if self.rig_file and not Path(self.rig_file).is_file():
            raise ConfigError("rig_file", f"{self.rig_file} does not exist")
        if self.sync_mode not in SYNC_MODES:
            raise ConfigError("sync_mode", f"must be one of {SYNC_MODES}, got {self.sync_mode!r}")
        for name in ("sync_slop", "sync_timeout", "warn_throttle_s", "diagnostics_period_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ConfigError(name, f"must be a finite number >= 0, got {v!r}")
        if self.sync_timeout <= 0:
            raise ConfigError("sync_timeout", f"must be > 0 seconds, got {self.sync_timeout!r}")
        if self.diagnostics_period_s <= 0:
            raise ConfigError("diagnostics_period_s", f"must be > 0 seconds, got {self.diagnostics_period_s!r}")
        for name in ("sync_queue_size", "image_queue_depth"):
            v = getattr(self, name)
            if int(v) != v or v < 1:
                raise ConfigError(name, f"must be an integer >= 1, got {v!r}")
            object.__setattr__(self, name, int(v))
        if self.image_qos not in IMAGE_QOS:
            raise ConfigError("image_qos", f"must be one of {IMAGE_QOS}, got {self.image_qos!r}")
        sils = tuple(self.silhouettes)
        if len(sils) == 0:
            sils = (SilhouetteConfig(),) * self.num_cameras
        elif len(sils) == 1:
            sils = sils * self.num_cameras
        if len(sils) != self.num_cameras:
            raise ConfigError("silhouettes", f"need 1 or num_cameras={self.num_cameras} entries, got {len(sils)}")
        object.__setattr__(self, "silhouettes", sils)

    @classmethod
    def from_flat(cls, params: Mapping[str, Any]) -> "CarverConfig":
        """Build from flat parameter names (the node's ROS parameters; see :func:`flat_defaults`).

        Per-camera silhouette overrides come from ``silhouette.methods`` (one method per camera) and from a
        ``silhouettes`` section (``{cam2: {method: color, ...}}``) of the optional ``config_file`` YAML.
        """
        p = dict(params)
        defaults = flat_defaults()
        unknown = sorted(set(p) - set(defaults))
        if unknown:
            raise ConfigError(unknown[0], "unknown parameter")
        merged = normalise_flat({**defaults, **p})
        n = int(merged["num_cameras"])
        carve = CarveConfig(
            workspace_centre=tuple(merged["workspace.centre"]),
            workspace_size=tuple(merged["workspace.size"]),
            leaf_size=float(merged["leaf_size"]),
            max_misses=int(merged["max_misses"]),
            min_views=int(merged["min_views"]),
            out_of_view=str(merged["out_of_view"]),
        )
        base = {k.split(".", 1)[1]: v for k, v in merged.items()
                if k.startswith("silhouette.") and k not in ("silhouette.methods", "silhouette.bg_files")}
        base["roi"] = tuple(base["roi"]) or None
        methods = list(merged["silhouette.methods"]) or [base["method"]] * n
        bg_files = list(merged["silhouette.bg_files"]) or [base["bg_file"]] * n
        if len(methods) != n:
            raise ConfigError("silhouette.methods", f"needs {n} entries (one per camera), got {len(methods)}")
        if len(bg_files) != n:
            raise ConfigError("silhouette.bg_files", f"needs {n} entries (one per camera), got {len(bg_files)}")
        overrides: dict[str, Any] = {}
        if merged["config_file"]:
            path = Path(merged["config_file"])
            if not path.is_file():
                raise ConfigError("config_file", f"{path} does not exist")
            try:
                data = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
            except yaml.YAMLError as exc:
                raise ConfigError("config_file", f"{path} is not valid YAML: {exc}") from exc
            overrides = dict(data.get("silhouettes", {}) or {})
            bad = sorted(k for k in overrides if k not in [f"cam{i}" for i in range(n)])
            if bad:
                raise ConfigError(f"silhouettes.{bad[0]}", f"is not a camera of this {n}-camera rig")
        sils = []
        for i in range(n):
            entry = {**base, "method": methods[i], "bg_file": bg_files[i]}
            try:
                entry.update(overrides.get(f"cam{i}", {}) or {})
                sils.append(SilhouetteConfig.from_dict(entry))
            except ConfigError as exc:
                raise ConfigError(f"silhouette.cam{i}.{exc.field.split('.')[-1]}", str(exc)) from exc
        return cls(
            num_cameras=n,
            namespace=str(merged["namespace"]),
            rig_file=str(merged["rig_file"]),
            sync_mode=str(merged["sync.mode"]),
            sync_slop=float(merged["sync.slop"]),
            sync_timeout=float(merged["sync.timeout"]),
            sync_queue_size=int(merged["sync.queue_size"]),
            image_qos=str(merged["image_qos"]),
            image_queue_depth=int(merged["image_queue_depth"]),
            carve=carve,
            silhouettes=tuple(sils),
            publish_surface=bool(merged["publish_surface"]),
            warn_throttle_s=float(merged["warn_throttle_s"]),
            diagnostics_period_s=float(merged["diagnostics_period_s"]),
        )


def flat_defaults() -> dict[str, Any]:
    """Every flat parameter name with its default value (and thereby its type)."""
    c = CarveConfig()
    s = SilhouetteConfig()
    out: dict[str, Any] = {
        "num_cameras": 8,
        "namespace": "/hand",
        "rig_file": "",
        "config_file": "",
        "sync.mode": "exact",
        "sync.slop": 0.005,
        "sync.timeout": 1.0,
        "sync.queue_size": 30,
        "image_qos": "sensor",
        "image_queue_depth": 50,
        "workspace.centre": list(c.workspace_centre),
        "workspace.size": list(c.workspace_size),
        "leaf_size": c.leaf_size,
        "max_misses": c.max_misses,
        "min_views": c.min_views,
        "out_of_view": c.out_of_view,
        "publish_surface": False,
        "warn_throttle_s": 5.0,
        "diagnostics_period_s": 1.0,
        "silhouette.methods": [""],
        "silhouette.bg_files": [""],
    }
    for f in fields(SilhouetteConfig):
        v = getattr(s, f.name)
        if f.name == "roi":
            v = [0]
        out[f"silhouette.{f.name}"] = list(v) if isinstance(v, tuple) else v
    return out


def flatten_params(data: Mapping[str, Any]) -> dict[str, Any]:
    """A parameter mapping in any of three shapes -> flat dotted names.

    Accepts flat names (``{"sync.mode": "exact"}``), nested sections (``{"sync": {"mode": "exact"}}``) and a ROS 2
    params file (``{"carver": {"ros__parameters": {...}}}``).  ``silhouettes`` (the per-camera section of a
    ``config_file``) is not a parameter and is rejected here.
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


def normalise_flat(params: Mapping[str, Any]) -> dict[str, Any]:
    """Undo ROS parameter placeholders: ``[""]`` string arrays and ``[0]`` roi mean 'not set'."""
    out = dict(params)
    for key in ("silhouette.methods", "silhouette.bg_files"):
        if key in out and list(out[key]) == [""]:
            out[key] = []
    if "silhouette.roi" in out and list(out["silhouette.roi"]) == [0]:
        out["silhouette.roi"] = []
    return out
