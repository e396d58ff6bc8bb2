"""The tracker's parameters, stated once: every field is a ROS parameter of the node, its docstring the description.

:class:`ObservationParams` holds what the observation compares and how noisy it is; :class:`TrackerConfig` extends
it with the filter's parameters (one flat set of names, robot_localization's where it has one);
:class:`TrackerNodeConfig` holds the node's own.  A description ending in an interval such as ``(0, 1]`` is that
parameter's range (:mod:`hand_msgs_py.params`); ``metadata`` gives the others.  The node declares them all
(:func:`node_params`, in this order) with those descriptions and ranges, and ``config/tracker.yaml`` is generated
from the same rows.  Constructing a config directly validates it against the same ranges and refuses a bad value
with a :class:`ConfigError` naming the parameter.  Process noise is per component and per second (see
:mod:`hand_ukf.process`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields
from typing import Any

from hand_msgs_py.contract import WORLD_FRAME
from hand_msgs_py.params import ParamError, ParamSpec, describe
from hand_msgs_py.voxels import WORKSPACE_MARGIN

from .errors import ConfigError
from .state import resolve_dof_set

NODE_NAME = "hand_ukf_tracker"
"""The tracker node's name (its section in ``config/tracker.yaml``)."""

OBSERVATIONS = ("silhouette", "ours", "thesis")
"""The named observations (compositions of terms in :mod:`hand_ukf.observation`)."""


_SPECS: dict[type, dict[str, ParamSpec]] = {}


def _specs(cls: type) -> dict[str, ParamSpec]:
    """The parameter rows of a config class by name (described once per class)."""
    if cls not in _SPECS:
        _SPECS[cls] = {s.name: s for s in describe(cls)}
    return _SPECS[cls]


def check_fields(config: Any) -> None:
    """Check every parameter field of a config dataclass against its declaration (type, range, choices) and
    normalize it (ints for integers, floats for reals, tuples of floats for arrays); ConfigError names the field.
    A field with a ``ros_type`` of its own (a union ROS cannot hold) is left to its owner's validation."""
    specs = _specs(type(config))
    for f in fields(config):
        spec = specs.get(f.name)
        if spec is None or "ros_type" in f.metadata:
            continue
        name, value = f.name, getattr(config, f.name)
        if spec.kind == "int":
            if isinstance(value, bool) or not isinstance(value, (int, float)) or int(value) != value:
                raise ConfigError(name, f"must be an integer in {spec.range_text()}, got {value!r}")
            value = int(value)
        elif spec.kind == "float":
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(float(value)):
                raise ConfigError(name, f"must be a finite number, got {value!r}")
            value = float(value)
        elif spec.kind == "float_array":
            try:
                value = tuple(float(v) for v in value)
            except (TypeError, ValueError):
                raise ConfigError(name, f"must be {len(spec.default)} numbers, got {value!r}") from None
            if len(value) != len(spec.default) or not all(math.isfinite(v) for v in value):
                raise ConfigError(name, f"must be {len(spec.default)} finite numbers, got {value!r}")
        elif spec.kind == "bool" and not isinstance(value, bool):
            raise ConfigError(name, f"must be true or false, got {value!r}")
        elif spec.kind == "string" and not isinstance(value, str):
            raise ConfigError(name, f"must be a string, got {value!r}")
        try:
            spec.check(value)
        except ParamError as exc:
            raise ConfigError(name, str(exc).removeprefix(f"parameter '{name}': ")) from None
        setattr(config, name, value)


@dataclass
class ObservationParams:
    """Which observation terms compare the model with a frame, their sizes and their noise."""

    observation: str = field(default="silhouette", metadata={"choices": OBSERVATIONS})
    """``silhouette`` (default: rationed model samples against the voxels + silhouette coverage in every camera;
    needs the camera rig), ``ours`` (rationed samples + the voxel -> model term: voxels only, no rig) or ``thesis``
    (the thesis's fixed surface sample, for the ablation)."""
    model_samples: int = 100
    """Model surface samples shared out over the links by area (the per-link floor, doubled fingertips and tip caps
    add to it: 310 samples with the defaults and the capsule model), [20, 5000]."""
    min_per_link: int = 10
    """Samples every link gets at least, [1, 100]."""
    voxel_samples: int = 160
    """Voxels drawn per frame for the voxel -> model term of ``ours`` (0 disables it; ``silhouette`` replaces this
    term by its coverage term), [0, 5000]."""
    k_links: int = 3
    """Candidate capsules per drawn voxel or silhouette coverage pixel (its nearest at the predicted mean), [1, 24]."""
    grid_cell: float = 0.004
    """m. Cell of the per-frame distance field (at least the voxel size), [0.001, 0.02]."""
    grid_margin: float = 0.012
    """m. Margin of the distance field around the cloud, [0, 0.2]."""
    max_distance: float = 0.02
    """m. Soft cap c of every model -> voxel distance (c tanh(d / c)), [0.002, 0.2]."""
    voxel_cap: float = 0.006
    """m. Soft cap of the voxel -> model distances (small: phantom hull volume must not pull), [0.001, 0.2]."""
    voxel_source: str = field(default="all", metadata={"choices": ("medial", "all")})
    """Where the voxel term draws its voxels: ``medial`` (ridge of the hull's inside distance) or ``all``."""
    surface: str = field(default="capsules", metadata={"choices": ("capsules", "profile")})
    """Model samples on ``capsules`` (from the profile's link lengths and girths) or on the profile's calibrated
    surface (``profile``, when it has one)."""
    sigma_model: float = 0.004
    """m. Measurement noise std of one model-sample distance, (0, 0.1]."""
    sigma_voxel: float = 0.004
    """m. Measurement noise std of one voxel distance, (0, 0.1]."""
    thesis_samples: int = 400
    """Samples of the thesis observation (400 with the calibrated model, thesis Sec. 4.5.2), [20, 5000]."""
    silhouette_width: int = 200
    """px. Width of the downsampled silhouette images of the ``silhouette`` observation, [16, 4096]."""
    silhouette_samples: int = 200
    """Model samples (an even subset of the model term's) projected into every camera (0 disables the
    model -> silhouette part), [0, 5000]."""
    silhouette_coverage: int = 250
    """Silhouette pixels per camera per frame that a projected capsule must cover (0 disables), [0, 1000]."""
    silhouette_cap: float = 100.0
    """px. Soft cap of the silhouette distances; large by default: a silhouette pixel far from every capsule is a
    finger the model has not followed, and a capped distance would have no gradient to pull it back, [0.5, 1000]."""
    sigma_silhouette: float = 0.5
    """px. Measurement noise std of one silhouette distance, (0, 100]."""
    silhouette_shrink: float = 1.0
    """Where the silhouette term's model samples sit between the capsule axis (0) and its surface (1): below 1 a
    calibrated girth that is too big does not push them outside the true silhouettes, [0, 1]."""
    silhouette_source: str = field(default="grid", metadata={"choices": ("voxels", "grid")})
    """What is projected to form the hull's silhouettes: the surface ``voxels`` of the cloud, or the surface cells of
    the distance field's ``grid`` (``grid_cell``: fewer points, silhouettes up to half a cell fatter)."""
    seed: int = 0
    """Seed of the per-frame voxel and pixel draws and of the initialization (deterministic replays),
    [0, 2147483647]."""

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Refuse out-of-range values (ConfigError names the parameter)."""
        check_fields(self)


@dataclass
class TrackerConfig(ObservationParams):
    """All tracker parameters: the observation's (inherited) and the filter's."""

    frequency: float = 30.0
    """Hz. Expected voxel rate: the dt of the very first prediction, (0, 1000]."""
    sensor_timeout: float = 0.5
    """s, on the node clock (wall time live, /clock with use_sim_time). Without voxels for this long the node
    publishes tracking_ok = false (its watchdog checks four times per sensor_timeout), (0, 60]."""
    max_dt: float = 0.5
    """s. A forward gap between stamps longer than this ends the motion model: a prediction over it is
    meaningless, so the filter restarts (see ``restart_gap``), (0, 10]."""
    restart_gap: float = field(default=3.0, metadata={"range": (0.0, 3600.0)})
    """s. A gap longer than ``max_dt`` but not longer than this restarts the filter at its last pose (rates zero,
    covariance P0; the loss test re-initializes if the hand is no longer there) instead of searching the cloud
    again: the gaps that a busy machine makes (frames dropped while an initialization ran) cost one update, not
    another initialization that makes the next gap.  A longer gap, or 0, re-initializes from the cloud."""
    jump_back: float = field(default=1.0, metadata={"range": (0.0, 3600.0)})
    """s. A stamp older than the last by more than this is a time jump (a bag looping): the filter resets.
    Older by less (or equal, a duplicate) is an out-of-order input: ignored and counted."""
    alpha: float = 0.1
    """Sigma-point spread, (0, 1]."""
    beta: float = 2.0
    """Prior-distribution parameter (2 for a Gaussian), [0, 10]."""
    kappa: float = 0.0
    """Secondary scaling (n + kappa must be > 0), [-1000, 1000]."""
    q_translation: tuple[float, float, float] = (1e-5, 1e-3, 0.2)
    """Process noise of the wrist position: (position m^2/s, velocity (m/s)^2/s, acceleration (m/s^2)^2/s), each
    in [0, 1e6]."""
    q_rotation: tuple[float, float, float] = (5e-4, 0.05, 5.0)
    """Process noise of roll, pitch, yaw: (rad^2/s, (rad/s)^2/s, (rad/s^2)^2/s), each in [0, 1e6]."""
    q_joints: tuple[float, float, float] = (1e-2, 0.3, 30.0)
    """Process noise of the joint angles: (rad^2/s, (rad/s)^2/s, (rad/s^2)^2/s), each in [0, 1e6]."""
    p0_translation: tuple[float, float, float] = (1e-4, 1e-3, 1e-2)
    """Initial variance of the wrist position, velocity, acceleration (m^2, (m/s)^2, (m/s^2)^2), each in
    (0, 1e6]."""
    p0_rotation: tuple[float, float, float] = (0.01, 0.05, 0.5)
    """Initial variance of roll, pitch, yaw and their rates (rad^2, ...), each in (0, 1e6]."""
    p0_joints: tuple[float, float, float] = (0.02, 0.1, 1.0)
    """Initial variance of the joint angles and their rates (rad^2, ...), each in (0, 1e6]."""
    jitter: float = 1e-12
    """Added to P's diagonal after every step (keeps it strictly PD), [0, 1e-6]."""
    dof_set: str | tuple[str, ...] = field(default="default", metadata={"ros_type": "string"})
    """``default`` (6 + 16), ``thesis`` (roll/pitch/yaw + 12), ``full`` (6 + 25) or a comma-separated list of
    names."""
    nis_window: int = 30
    """Frames in the NIS window of the divergence test, [1, 10000]."""
    nis_threshold: float = 8.0
    """Divergence when the window's mean NIS / m exceeds this, (0, 1e6]."""
    init_min_voxels: int = 200
    """Voxels a cloud needs to (re-)initialize from, [10, 1e7]."""
    init_closed: bool = True
    """The (re-)initialization also tries a closed fist (besides the open hand) and then, at the wrist found,
    every combination of open and closed digits, keeping the pose that fits the cloud best: a hand that comes into
    view in a fist or a counting gesture starts folded.  False: open hand only (and the last joints held when
    re-initializing)."""
    min_update_voxels: int = 50
    """Voxels a cloud needs to update the filter; a smaller (but non-empty) cloud cannot be a hand in view and is
    used for prediction only (not ok, counted as ``implausible_clouds``), [1, 1e7]."""
    max_cloud_volume: float = 0.004
    """m^3. A cloud carving more volume than this (a hand's hull is well under 1 litre, a forearm in view adds about
    0.6) is not a hand: prediction only, counted as ``implausible_clouds``, (0, 1]."""
    forearm_cut: float = 0.003
    """m. The forearm crop (:mod:`hand_ukf.forearm`): once a forearm is in view, voxels more than this behind the
    predicted wrist along the hand's proximal direction (the plane moved forward when the cloud reaches beyond the
    model distally) are dropped before the observation (voxel and silhouette terms) and the (re-)initialization:
    the hand model has no forearm.  Small: a longer stub of forearm pulls the wrist toward the arm (chosen on the
    population's tune split); 0 keeps every voxel, [0, 0.2]."""
    iterate_gate: float = 0.3
    """Post-fit residual (mean of residual^2 / R at the updated mean) above which a frame is updated again as an
    iterated update from the prediction, with the ``maneuver_rates`` covariance added: the first update's
    linearization at the prediction could not follow a fast motion, (0, 1e6]."""
    iterate_steps: int = 4
    """Steps of the iterated update (each uses R x steps, so together they weigh the frame once; the candidates are
    chosen again at each step's mean), [1, 20]."""
    maneuver_rates: tuple[float, float, float] = (0.3, 3.0, 3.0)
    """Unknown velocity change over one frame that the iterated update allows (std): wrist position m/s, wrist
    rotation rad/s, joints rad/s, each in [0, 1e3]."""
    loss_gate: float = 1.0
    """Post-fit residual above which the estimate does not explain its cloud: tracking_ok is false for that frame
    (status ``inconsistent``), [0.001, 1e6]."""
    loss_frames: int = 3
    """Consecutive inconsistent frames after which the filter re-initializes (reset reason ``inconsistent``),
    [1, 1000]."""
    sigma_scale: float = 3.0
    """Factor on the filter's joint std in the published std.  The filter weighs every residual as independent, but
    neighbouring samples and pixels see the same hull error, so the effective number of observations is far smaller
    and the posterior far too narrow (calibrated on a tune set of motions: see README), [1, 100]."""
    sigma_floor: float = 0.0873
    """rad. Floor added in quadrature to every published joint std (model error the filter cannot see: the hull's
    inflation, a calibrated profile off the true hand), [0, 1]."""
    wrist_workspace_margin: float = 0.064
    """m. A wrist estimate this far outside the workspace box (the contract's capture volume) is a lost track: the
    filter re-initializes (reset reason ``left_workspace``) instead of publishing it, [0, 1]."""

    def validate(self) -> None:
        """Refuse out-of-range values and an unknown DOF set (ConfigError names the parameter)."""
        if isinstance(self.dof_set, str) and "," in self.dof_set:
            self.dof_set = tuple(s.strip() for s in self.dof_set.split(",") if s.strip())
        elif isinstance(self.dof_set, (list, tuple)):
            self.dof_set = tuple(str(s) for s in self.dof_set)
        elif not isinstance(self.dof_set, str):
            raise ConfigError("dof_set", f"must be a preset name or a list of names, got {self.dof_set!r}")
        super().validate()
        g, j = resolve_dof_set(self.dof_set)
        if 3 * (len(g) + len(j)) + self.kappa <= 0:
            raise ConfigError("kappa", f"n + kappa must be > 0 (n = {3 * (len(g) + len(j))}), got {self.kappa}")

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> TrackerConfig:
        """Build from a mapping; unknown keys are refused with the list of known ones."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ConfigError(unknown[0], f"unknown parameter; known: {', '.join(sorted(known))}")
        return cls(**dict(data))

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of every parameter (reports)."""
        return asdict(self)


@dataclass
class TrackerNodeConfig:
    """The tracker node's own parameters (declared before :class:`TrackerConfig`'s)."""

    profile: str = ""
    """A profile YAML path or a built-in name (user1, user2, user3, child); empty: the latched /hand/user_model."""
    profile_timeout: float = 5.0
    """s. Without a profile from either source for this long the node fails at start, (0, 3600]."""
    frame_id: str = WORLD_FRAME
    """Frame of the published wrist pose and markers."""
    publish_markers: bool = True
    """Publish /hand/markers (skeleton LINE_LIST and keypoint SPHERE_LIST)."""
    rig_file: str = ""
    """A rig YAML (hand_msgs_py.camera.load_rig) for an observation that needs the cameras; empty: assemble the rig
    from /hand/cam{i}/camera_info and the latched /hand/cam{i}/pose."""
    num_cameras: int = 8
    """Cameras to assemble from the topics when rig_file is empty, [1, 64]."""
    workspace_margin: float = WORKSPACE_MARGIN
    """m. Voxels farther than this outside the contract's workspace box are dropped before the estimator (counted
    as points_outside_workspace), [0, 10]."""

    def __post_init__(self) -> None:
        check_fields(self)


def node_params() -> list[ParamSpec]:
    """Every parameter the tracker node declares, in declaration order (node's own, then the tracker's)."""
    return describe(TrackerNodeConfig) + describe(TrackerConfig)
