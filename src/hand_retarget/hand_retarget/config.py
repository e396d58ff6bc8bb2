"""Validated robot hand configuration (one YAML per robot hand, checked once against its model) and the
retargeter node's parameters (:class:`RetargeterNodeConfig`, :func:`node_params`).

Schema (version 1; angles in radians, lengths in metres, times in seconds)::

    schema_version: 1
    name: allegro_like
    model: allegro_like.urdf         # URDF or MJCF: relative to the YAML file, absolute, or package://pkg/path
    model_root: palm                 # optional: the body/link used as the root (joints above it are dropped)
    points:                          # optional: named points fixed to a link (xyz in its frame), usable as links
      index_fingertip: {link: index_distal, xyz: [0.0, 0.0, 0.027]}
    mode: vector                     # joint_map | vector (the node's `mode` parameter may override)
    joint_map:                       # robot joint = sum(scale * human joint) + offset
      index_joint_1: {human: {index_mcp_flex: 1.0}, offset: 0.0}
    couplings:                       # applied after the map: robot joint = multiplier * robot joint + offset
      ring_joint_3: {joint: ring_joint_2, multiplier: 0.8, offset: 0.0}
    vector:
      human_to_robot_rpy: [0, 0, 0]  # rotation of the human wrist frame into the robot's root link frame
      human_mirror: false            # reflect the human hand (y -> -y) first: a right human hand drives a left robot
      start: mid                     # first solve starts here: mid (mid-range) or {joint: value} (others mid-range)
      smoothness: 1.0e-4             # weight of ||q - q_last||^2 (m^2/rad^2 against the vector residual)
      max_nfev: 40
      pairs:                         # robot (task - origin) position ~ scale * (human b - human a)
        - {origin: palm, task: index_tip, human: [wrist, index_tip], scale: 1.25, weight: 1.0}
    safety:
      safe_pose: {index_joint_1: 0.3}  # joints not named: 0 clamped into the limits
      v_max: {thumb_joint_0: 3.0}      # per-joint velocity overrides (rad/s); default: the model's limit
      v_max_default: 0.0               # rad/s (m/s) for joints the model gives no velocity limit; 0: none
      v_max_scale: 1.0                 # multiplies every velocity limit (<= 1 to slow the robot down)
      filter_min_cutoff_hz: 1.0        # one-euro filter on the targets: cutoff at rest; 0 disables it
      filter_beta: 10.0                # one-euro speed coefficient (s/rad): cutoff grows with the joint speed
      filter_d_cutoff_hz: 3.0          # one-euro cutoff of the speed estimate
      lowpass_cutoff_hz: 0.0           # first-order low-pass on targets instead (0 disables it)
      input_timeout: 0.25              # input older than this (by header.stamp) is stale
      safe_pose_after: 1.0             # after this long stale/lost, ramp to the safe pose
      ramp_speed: 0.25                 # fraction of v_max used while ramping to the safe pose
      max_dt: 0.1                      # cap on the dt used by the rate limiter (no jumps after a pause)
      rate_hz: 50.0                    # watchdog rate: hold/ramp commands while input is stale

Human joints are the 29 names of :data:`hand_msgs_py.skeleton.JOINT_NAMES`; human keypoints are
:data:`hand_msgs_py.skeleton.KEYPOINT_NAMES`.  Robot joints and links (MJCF: bodies and named sites) are checked
against the model.  ``urdf:`` is accepted as another name of ``model:``.
"""

from __future__ import annotations

import dataclasses
import math
import os
import sys
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray

from hand_msgs_py.contract import TRACKING_OK_TOPIC
from hand_msgs_py.params import ParamError, ParamSpec, check_fields, describe
from hand_msgs_py.skeleton import JOINT_NAMES, KEYPOINT_NAMES

from .errors import ConfigError, ModelError
from .models import load_model
from .smoothing import DEFAULT_BETA, DEFAULT_D_CUTOFF_HZ, DEFAULT_MIN_CUTOFF_HZ
from .urdf import RobotModel

F64 = NDArray[np.float64]
SCHEMA_VERSION = 1
MODES = ("joint_map", "vector")
BACKENDS = ("lm", "scipy")
MAX_YAML_BYTES = 1024 * 1024
NODE_NAME = "retargeter"
TRAJECTORY_TOPIC = "/robot_hand/joint_trajectory"


@dataclass(frozen=True)
class MapEntry:
    """One robot joint of the joint map: sum of scale * human joint, plus offset."""

    robot: str
    terms: tuple[tuple[str, float], ...]
    offset: float = 0.0


@dataclass(frozen=True)
class Coupling:
    """robot joint = multiplier * source robot joint + offset (after the map)."""

    joint: str
    source: str
    multiplier: float = 1.0
    offset: float = 0.0


@dataclass(frozen=True)
class VectorPair:
    """A robot vector (task link origin - origin link origin) matched to scale * (human kp b - human kp a)."""

    origin: str
    task: str
    human: tuple[str, str]
    scale: float = 1.0
    weight: float = 1.0


@dataclass(frozen=True)
class SafetyConfig:
    """Safety-filter parameters: the ``safety`` section of a robot hand YAML (checked by :func:`validate`)."""

    safe_pose: dict[str, float] = field(default_factory=dict)
    """rad or m per robot joint; joints not named: 0 clamped into their limits."""
    v_max: dict[str, float] = field(default_factory=dict)
    """Per-joint velocity limits overriding the model's (rad/s or m/s)."""
    v_max_default: float = 0.0
    """rad/s or m/s for joints without a model velocity limit (MJCF gives none, some URDFs write 0); 0: none."""
    v_max_scale: float = 1.0
    """Multiplies every velocity limit (<= 1 slows the robot down), (0, 1]."""
    filter_min_cutoff_hz: float = DEFAULT_MIN_CUTOFF_HZ
    """Hz. One-euro filter on the targets (per joint): its cutoff at rest; 0 disables it."""
    filter_beta: float = DEFAULT_BETA
    """s/rad. One-euro speed coefficient: the cutoff grows by beta * |joint speed| (less lag when moving)."""
    filter_d_cutoff_hz: float = DEFAULT_D_CUTOFF_HZ
    """Hz. One-euro cutoff of the joint speed estimate."""
    lowpass_cutoff_hz: float = 0.0
    """Hz. First-order low-pass on the targets; when > 0 it replaces the one-euro filter; 0 disables it."""
    input_timeout: float = 0.25
    """s. Input older than this (by header.stamp) is stale."""
    safe_pose_after: float = 1.0
    """s. After this long stale or lost, ramp to the safe pose."""
    ramp_speed: float = 0.25
    """Fraction of v_max used while ramping to the safe pose, (0, 1]."""
    max_dt: float = 0.1
    """s. Cap on the dt the rate limiter uses (no jump after a pause)."""
    rate_hz: float = 50.0
    """Hz. Watchdog rate: hold/ramp commands while the input is stale."""


@dataclass(frozen=True)
class RobotHandConfig:
    """A robot hand: its model (URDF or MJCF), retargeting mode and maps, and safety parameters, validated together."""

    name: str
    urdf_path: Path
    """The robot model file (URDF or MJCF)."""
    model: RobotModel
    mode: str
    joint_map: tuple[MapEntry, ...]
    couplings: tuple[Coupling, ...]
    pairs: tuple[VectorPair, ...]
    smoothness: float
    human_to_robot_rpy: tuple[float, float, float]
    max_nfev: int
    safety: SafetyConfig
    source: str = "<dict>"
    start: dict[str, float] = field(default_factory=dict)
    """Joints of the first solve's start pose (others start mid-range)."""
    human_mirror: bool = False
    """Reflect the human hand (wrist-frame y -> -y) before ``human_to_robot_rpy``: a right hand drives a left robot."""

    def __post_init__(self) -> None:
        validate(self)

    @property
    def joints(self) -> tuple[str, ...]:
        """The commanded (actuated) joints in model file order."""
        return self.model.actuated

    @property
    def lower(self) -> F64:
        """Lower position limits of :attr:`joints`."""
        return self.model.limits(self.joints)[0]

    @property
    def upper(self) -> F64:
        """Upper position limits of :attr:`joints`."""
        return self.model.limits(self.joints)[1]

    @property
    def v_max(self) -> F64:
        """Per-joint velocity bound (rad/s or m/s): override, else the model's, else ``v_max_default``; times
        ``v_max_scale``."""
        v = self.model.velocity_limits(self.joints)
        for i, n in enumerate(self.joints):
            if n in self.safety.v_max:
                v[i] = self.safety.v_max[n]
            elif not np.isfinite(v[i]) and self.safety.v_max_default > 0:
                v[i] = self.safety.v_max_default
        return v * self.safety.v_max_scale

    @property
    def start_pose(self) -> F64:
        """Where the vector solver starts before it has a solution: mid-range, or the configured ``start`` joints."""
        q = 0.5 * (self.lower + self.upper)
        for i, n in enumerate(self.joints):
            if n in self.start:
                q[i] = self.start[n]
        return q

    @property
    def safe_pose(self) -> F64:
        """The configured safe pose (unnamed joints: 0 clamped into their limits)."""
        q = np.array([self.safety.safe_pose.get(n, 0.0) for n in self.joints], dtype=float)
        return np.clip(q, self.lower, self.upper)

    def replace(self, **changes: Any) -> RobotHandConfig:
        """A copy with top-level fields changed (``safety`` keys may be passed as ``safety={...}``), re-validated."""
        if isinstance(changes.get("safety"), Mapping):
            changes["safety"] = dataclasses.replace(self.safety, **changes["safety"])
        return dataclasses.replace(self, **changes)


def _num(v: Any, where: str, lo: float | None = None, hi: float | None = None, strict_lo: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ConfigError(where, f"must be a number, got {v!r}")
    x = float(v)
    if not math.isfinite(x):
        raise ConfigError(where, f"must be finite, got {v!r}")
    if lo is not None and (x <= lo if strict_lo else x < lo):
        raise ConfigError(where, f"must be {'>' if strict_lo else '>='} {lo}, got {x}")
    if hi is not None and x > hi:
        raise ConfigError(where, f"must be <= {hi}, got {x}")
    return x


def _robot_joint(cfg_model: RobotModel, name: Any, where: str) -> str:
    if not isinstance(name, str) or name not in cfg_model.joints:
        raise ConfigError(where, f"joint '{name}' is not in the model {cfg_model.source} "
                                 f"(actuated joints: {', '.join(cfg_model.actuated)})")
    j = cfg_model.joints[name]
    if j.mimic is not None:
        raise ConfigError(where, f"joint '{name}' is a <mimic> joint (it follows '{j.mimic.joint}'); "
                                 "configure its source joint instead")
    if not j.moving:
        raise ConfigError(where, f"joint '{name}' is fixed")
    return name


def validate(cfg: RobotHandConfig) -> None:
    """Check every name against the model and the skeleton, and every number's range; raise :class:`ConfigError`."""
    m = cfg.model
    if cfg.mode not in MODES:
        raise ConfigError("mode", f"must be one of {', '.join(MODES)}, got {cfg.mode!r}")
    seen: set[str] = set()
    for e in cfg.joint_map:
        where = f"joint_map.{e.robot}"
        _robot_joint(m, e.robot, where)
        if e.robot in seen:
            raise ConfigError(where, "is mapped twice")
        seen.add(e.robot)
        for hj, s in e.terms:
            if hj not in JOINT_NAMES:
                raise ConfigError(f"{where}.human.{hj}", f"'{hj}' is not a human joint (see skeleton.JOINT_NAMES)")
            _num(s, f"{where}.human.{hj}")
        _num(e.offset, f"{where}.offset")
    for c in cfg.couplings:
        where = f"couplings.{c.joint}"
        _robot_joint(m, c.joint, where)
        _robot_joint(m, c.source, f"{where}.joint")
        if c.joint == c.source:
            raise ConfigError(where, "a joint cannot be coupled to itself")
        if c.joint in seen:
            raise ConfigError(where, "is both in joint_map and couplings")
        if c.source not in seen:
            raise ConfigError(f"{where}.joint", f"source '{c.source}' must be a joint_map joint")
    if cfg.mode == "joint_map" and not cfg.joint_map:
        raise ConfigError("joint_map", "mode joint_map needs at least one joint_map entry")
    if cfg.mode == "vector" and not cfg.pairs:
        raise ConfigError("vector.pairs", "mode vector needs at least one vector pair")
    for i, p in enumerate(cfg.pairs):
        where = f"vector.pairs[{i}]"
        for role, ln in (("origin", p.origin), ("task", p.task)):
            if ln not in m.links:
                raise ConfigError(f"{where}.{role}", f"link '{ln}' is not in the model {m.source} "
                                                     f"(links: {', '.join(m.links)})")
        if p.origin == p.task:
            raise ConfigError(where, "origin and task links must differ")
        for k in p.human:
            if k not in KEYPOINT_NAMES:
                raise ConfigError(f"{where}.human", f"'{k}' is not a human keypoint (see skeleton.KEYPOINT_NAMES)")
        if p.human[0] == p.human[1]:
            raise ConfigError(f"{where}.human", "the two keypoints must differ")
        _num(p.scale, f"{where}.scale", 0.0, strict_lo=True)
        _num(p.weight, f"{where}.weight", 0.0, strict_lo=True)
    _num(cfg.smoothness, "vector.smoothness", 0.0)
    for axis, v in enumerate(cfg.human_to_robot_rpy):
        _num(v, f"vector.human_to_robot_rpy[{axis}]")
    if isinstance(cfg.max_nfev, bool) or not isinstance(cfg.max_nfev, int) or cfg.max_nfev < 1:
        raise ConfigError("vector.max_nfev", f"must be an integer >= 1, got {cfg.max_nfev!r}")
    saf = cfg.safety
    for n, v in saf.safe_pose.items():
        _robot_joint(m, n, f"safety.safe_pose.{n}")
        lo, hi = m.limits([n])
        _num(v, f"safety.safe_pose.{n}", float(lo[0]), float(hi[0]))
    for n, v in saf.v_max.items():
        _robot_joint(m, n, f"safety.v_max.{n}")
        _num(v, f"safety.v_max.{n}", 0.0, strict_lo=True)
    _num(saf.v_max_scale, "safety.v_max_scale", 0.0, 1.0, strict_lo=True)
    _num(saf.v_max_default, "safety.v_max_default", 0.0)
    _num(saf.lowpass_cutoff_hz, "safety.lowpass_cutoff_hz", 0.0)
    _num(saf.filter_min_cutoff_hz, "safety.filter_min_cutoff_hz", 0.0, 1000.0)
    _num(saf.filter_beta, "safety.filter_beta", 0.0, 1000.0)
    _num(saf.filter_d_cutoff_hz, "safety.filter_d_cutoff_hz", 0.0, 1000.0, strict_lo=True)
    for n, v in cfg.start.items():
        _robot_joint(m, n, f"vector.start.{n}")
        lo, hi = m.limits([n])
        _num(v, f"vector.start.{n}", float(lo[0]), float(hi[0]))
    if not isinstance(cfg.human_mirror, bool):
        raise ConfigError("vector.human_mirror", f"must be true or false, got {cfg.human_mirror!r}")
    _num(saf.input_timeout, "safety.input_timeout", 0.0, strict_lo=True)
    _num(saf.safe_pose_after, "safety.safe_pose_after", 0.0)
    _num(saf.ramp_speed, "safety.ramp_speed", 0.0, 1.0, strict_lo=True)
    _num(saf.max_dt, "safety.max_dt", 0.0, strict_lo=True)
    _num(saf.rate_hz, "safety.rate_hz", 0.0, strict_lo=True)
    missing_v = [n for n in m.actuated if m.joints[n].velocity is None and n not in saf.v_max]
    if missing_v and saf.v_max_default <= 0:
        raise ConfigError("safety.v_max", f"joints {missing_v} have no model velocity limit; give one here "
                                          "or set safety.v_max_default")


def _mapping(v: Any, where: str) -> Mapping[str, Any]:
    if v is None:
        return {}
    if not isinstance(v, Mapping):
        raise ConfigError(where, f"must be a mapping, got {type(v).__name__}")
    return v


_SAFETY_KEYS = {f.name for f in dataclasses.fields(SafetyConfig)}
_TOP_KEYS = {"schema_version", "name", "description", "urdf", "model", "model_root", "points", "mode", "joint_map",
             "couplings", "vector", "safety"}
_VECTOR_KEYS = {"human_to_robot_rpy", "human_mirror", "start", "smoothness", "max_nfev", "pairs"}


def _with_points(model: RobotModel, raw: Any) -> RobotModel:
    """The model with the config's ``points`` (name -> {link, xyz}) added as fixed links."""
    points: dict[str, tuple[str, tuple[float, float, float]]] = {}
    for name, spec in _mapping(raw, "points").items():
        where = f"points.{name}"
        spec = _mapping(spec, where)
        extra = set(spec) - {"link", "xyz"}
        if extra:
            raise ConfigError(f"{where}.{sorted(extra)[0]}", "unknown key (known: link, xyz)")
        link = spec.get("link")
        if not isinstance(link, str) or link not in model.links:
            raise ConfigError(f"{where}.link", f"link '{link}' is not in the model {model.source} "
                                               f"(links: {', '.join(model.links)})")
        xyz = spec.get("xyz", [0.0, 0.0, 0.0])
        if not isinstance(xyz, (list, tuple)) or len(xyz) != 3:
            raise ConfigError(f"{where}.xyz", f"must be [x, y, z] in metres, got {xyz!r}")
        x, y, z = (_num(v, f"{where}.xyz[{i}]") for i, v in enumerate(xyz))
        points[str(name)] = (link, (x, y, z))
    if not points:
        return model
    try:
        return model.with_points(points)
    except ModelError as exc:
        raise ConfigError("points", str(exc)) from exc


def config_from_dict(data: Any, base_dir: str | os.PathLike[str] = ".", source: str = "<dict>") -> RobotHandConfig:
    """Build and validate a :class:`RobotHandConfig` from parsed YAML (model paths relative to ``base_dir``)."""
    d = _mapping(data, "<root>")
    unknown = set(d) - _TOP_KEYS
    if unknown:
        raise ConfigError(sorted(unknown)[0], f"unknown key (known: {', '.join(sorted(_TOP_KEYS))})")
    ver = d.get("schema_version", SCHEMA_VERSION)
    if ver != SCHEMA_VERSION:
        raise ConfigError("schema_version", f"unsupported version {ver!r} (this software reads {SCHEMA_VERSION})")
    name = d.get("name")
    if not isinstance(name, str) or not name:
        raise ConfigError("name", f"must be a non-empty string, got {name!r}")
    if "urdf" in d and "model" in d:
        raise ConfigError("model", "give either model or urdf (the same key under its older name), not both")
    key = "urdf" if "urdf" in d else "model"
    locator = d.get(key)
    if not isinstance(locator, str) or not locator:
        raise ConfigError(key, f"must be a URDF/MJCF file path or package://<package>/<path>, got {locator!r}")
    root = d.get("model_root")
    if root is not None and (not isinstance(root, str) or not root):
        raise ConfigError("model_root", f"must be a body/link name, got {root!r}")
    try:
        urdf_path, model = load_model(locator, base_dir, root)
    except ModelError as exc:
        raise ConfigError(key, str(exc)) from exc
    model = _with_points(model, d.get("points"))
    entries = []
    for robot, spec in _mapping(d.get("joint_map"), "joint_map").items():
        spec = _mapping(spec, f"joint_map.{robot}")
        extra = set(spec) - {"human", "offset"}
        if extra:
            raise ConfigError(f"joint_map.{robot}.{sorted(extra)[0]}", "unknown key (known: human, offset)")
        terms = tuple((str(h), s) for h, s in _mapping(spec.get("human"), f"joint_map.{robot}.human").items())
        entries.append(MapEntry(str(robot), terms, spec.get("offset", 0.0)))
    couplings = []
    for joint, spec in _mapping(d.get("couplings"), "couplings").items():
        spec = _mapping(spec, f"couplings.{joint}")
        extra = set(spec) - {"joint", "multiplier", "offset"}
        if extra:
            raise ConfigError(f"couplings.{joint}.{sorted(extra)[0]}", "unknown key (known: joint, multiplier, offset)")
        couplings.append(Coupling(str(joint), spec.get("joint", ""),
                                  _num(spec.get("multiplier", 1.0), f"couplings.{joint}.multiplier"),
                                  _num(spec.get("offset", 0.0), f"couplings.{joint}.offset")))
    vec = _mapping(d.get("vector"), "vector")
    extra = set(vec) - _VECTOR_KEYS
    if extra:
        raise ConfigError(f"vector.{sorted(extra)[0]}", f"unknown key (known: {', '.join(sorted(_VECTOR_KEYS))})")
    pairs = []
    raw_pairs = vec.get("pairs") or []
    if not isinstance(raw_pairs, list):
        raise ConfigError("vector.pairs", "must be a list")
    for i, p in enumerate(raw_pairs):
        p = _mapping(p, f"vector.pairs[{i}]")
        hum = p.get("human")
        if not isinstance(hum, (list, tuple)) or len(hum) != 2:
            raise ConfigError(f"vector.pairs[{i}].human", f"must be [keypoint_a, keypoint_b], got {hum!r}")
        pairs.append(VectorPair(str(p.get("origin")), str(p.get("task")), (str(hum[0]), str(hum[1])),
                                p.get("scale", 1.0), p.get("weight", 1.0)))
    start = vec.get("start", "mid")
    if start == "mid" or start is None:
        start = {}
    start = dict(_mapping(start, "vector.start"))
    rpy = vec.get("human_to_robot_rpy", [0.0, 0.0, 0.0])
    if not isinstance(rpy, (list, tuple)) or len(rpy) != 3:
        raise ConfigError("vector.human_to_robot_rpy", f"must be [roll, pitch, yaw], got {rpy!r}")
    saf = dict(_mapping(d.get("safety"), "safety"))
    extra = set(saf) - _SAFETY_KEYS
    if extra:
        raise ConfigError(f"safety.{sorted(extra)[0]}", f"unknown key (known: {', '.join(sorted(_SAFETY_KEYS))})")
    for key in ("safe_pose", "v_max"):
        saf[key] = dict(_mapping(saf.get(key), f"safety.{key}"))
    safety = SafetyConfig(**saf)
    return RobotHandConfig(name=name, urdf_path=urdf_path, model=model, mode=str(d.get("mode", "joint_map")),
                           joint_map=tuple(entries), couplings=tuple(couplings), pairs=tuple(pairs),
                           smoothness=vec.get("smoothness", 1.0e-4), human_to_robot_rpy=tuple(rpy),
                           max_nfev=vec.get("max_nfev", 40), safety=safety, source=source, start=start,
                           human_mirror=vec.get("human_mirror", False))


def config_dirs() -> list[Path]:
    """Where built-in robot configs are looked up: the package's config/ (source/editable) and share/ (installed)."""
    return [Path(__file__).resolve().parent.parent / "config", Path(sys.prefix) / "share" / "hand_retarget" / "config"]


#: The node's generated ROS params file lives next to the robot configs but is not one.
PARAMS_SUFFIX = ".params.yaml"


def builtin_names() -> list[str]:
    """Names of the shipped robot hand configs (``config/*.yaml`` except the node's ``*.params.yaml``)."""
    names: set[str] = set()
    for d in config_dirs():
        if d.is_dir():
            names.update(p.stem for p in d.glob("*.yaml") if not p.name.endswith(PARAMS_SUFFIX))
    return sorted(names)


def resolve_config_path(path_or_name: str | os.PathLike[str]) -> Path:
    """A YAML path, or a built-in robot name (``allegro_like``, ``five_finger``) -> the YAML file path."""
    p = Path(path_or_name)
    if p.is_file():
        return p
    name = str(path_or_name)
    if "/" not in name and not name.endswith(".yaml") and not name.endswith(PARAMS_SUFFIX.removesuffix(".yaml")):
        for d in config_dirs():
            cand = d / f"{name}.yaml"
            if cand.is_file():
                return cand
    raise ConfigError("<file>", f"robot config {path_or_name} does not exist (built-ins: {', '.join(builtin_names())})")


def load_config(path_or_name: str | os.PathLike[str]) -> RobotHandConfig:
    """Load and validate a robot hand YAML (or a built-in robot by name)."""
    p = resolve_config_path(path_or_name)
    if p.stat().st_size > MAX_YAML_BYTES:
        raise ConfigError("<file>", f"{p} is larger than {MAX_YAML_BYTES} bytes")
    try:
        data = yaml.safe_load(p.read_text(encoding="utf-8"))
    except yaml.YAMLError as exc:
        raise ConfigError("<file>", f"{p}: malformed YAML: {exc}") from exc
    return config_from_dict(data, p.parent, str(p))


#: Node parameters that override the robot YAML's ``safety`` value of the same name when given (>= 0).
SAFETY_OVERRIDES = ("input_timeout", "safe_pose_after", "lowpass_cutoff_hz", "rate_hz", "v_max_scale",
                    "filter_min_cutoff_hz", "filter_beta")


@dataclass(frozen=True)
class RetargeterNodeConfig:
    """The retargeter node's parameters; the robot hand itself is the YAML named by ``robot``."""

    robot: str = "allegro_like"
    """Robot hand config: a built-in name (``allegro_like``, ``shadow_hand``, ``f5d6_right``, ...) or a YAML path."""
    mode: str = field(default="", metadata={"choices": ("",) + MODES})
    """``joint_map`` or ``vector``; empty: the robot config's mode."""
    profile: str = "user1"
    """Human profile for vector mode (built-in name or YAML path) until one arrives on /hand/user_model."""
    backend: str = field(default="lm", metadata={"choices": BACKENDS})
    """Vector-mode solver: ``lm`` (projected Levenberg-Marquardt) or ``scipy`` (scipy.optimize.least_squares)."""
    publish_trajectory: bool = False
    """Also publish each command as a one-point trajectory_msgs/JointTrajectory on ``trajectory_topic``."""
    trajectory_topic: str = TRAJECTORY_TOPIC
    """Topic of the one-point trajectories (with ``publish_trajectory``)."""
    tracking_ok_topic: str = TRACKING_OK_TOPIC
    """std_msgs/Bool from the tracker: false means tracking is lost (hold, then ramp to the safe pose)."""
    input_timeout: float = -1.0
    """s. Input older than this (by header.stamp) is stale; negative: the robot config's value. [-1, 3600]"""
    safe_pose_after: float = -1.0
    """s. After this long stale or lost, ramp to the safe pose; negative: the robot config's value. [-1, 3600]"""
    lowpass_cutoff_hz: float = -1.0
    """Hz. First-order low-pass on the targets (0 disables it); negative: the robot config's value. [-1, 1000]"""
    rate_hz: float = -1.0
    """Hz. Watchdog rate of the hold/ramp commands; negative: the robot config's value. [-1, 1000]"""
    v_max_scale: float = -1.0
    """Multiplies every velocity limit (<= 1 slows the robot down); negative: the robot config's value. [-1, 1]"""
    filter_min_cutoff_hz: float = -1.0
    """Hz. One-euro filter cutoff at rest (0 disables it); negative: the robot config's value. [-1, 1000]"""
    filter_beta: float = -1.0
    """s/rad. One-euro speed coefficient; negative: the robot config's value. [-1, 1000]"""

    def __post_init__(self) -> None:
        try:
            check_fields(self)
        except ParamError as exc:
            raise ConfigError(exc.name, str(exc).split(": ", 1)[-1]) from exc

    def safety_overrides(self) -> dict[str, float]:
        """The ``safety`` values this node config sets (the non-negative overrides)."""
        return {k: float(getattr(self, k)) for k in SAFETY_OVERRIDES if getattr(self, k) >= 0}

    def robot_config(self) -> RobotHandConfig:
        """The robot hand config named by ``robot`` with the safety overrides applied (validated)."""
        cfg = load_config(self.robot)
        overrides = self.safety_overrides()
        return cfg.replace(safety=overrides) if overrides else cfg


def node_params() -> list[ParamSpec]:
    """Every parameter the retargeter node declares (the fields of :class:`RetargeterNodeConfig`)."""
    return describe(RetargeterNodeConfig)
