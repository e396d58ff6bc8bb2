"""Validated tracker parameters (robot_localization naming where it has one), built once from ROS parameters or a dict.

Every field documents its unit and default; :meth:`TrackerConfig.validate` refuses out-of-range values with a
:class:`ConfigError` naming the parameter.  Process noise is per component and per second (see :mod:`process`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields
from typing import Any, Mapping

from .errors import ConfigError
from .observation import ObservationParams
from .state import resolve_dof_set

OBSERVATION_KINDS = ("ours", "thesis", "silhouette")


@dataclass
class TrackerConfig:
    """All tracker parameters with their defaults."""

    frequency: float = 30.0
    """Hz. Expected voxel rate: the dt of the very first prediction and the node's watchdog timer rate."""
    sensor_timeout: float = 0.5
    """s (wall clock, live input only). Without voxels for this long the node publishes tracking_ok = false."""
    max_dt: float = 0.5
    """s. A forward gap between stamps longer than this re-initializes (a prediction over it is meaningless)."""
    jump_back: float = 1.0
    """s. A stamp older than the last by more than this is a time jump (a bag looping): the filter resets.
    Older by less (or equal, a duplicate) is an out-of-order input: ignored and counted."""
    alpha: float = 0.1
    """Sigma-point spread (0, 1]."""
    beta: float = 2.0
    """Prior-distribution parameter (2 for a Gaussian), >= 0."""
    kappa: float = 0.0
    """Secondary scaling, n + kappa > 0."""
    q_translation: tuple[float, float, float] = (1e-5, 1e-3, 0.2)
    """Process noise of the wrist position: (position m^2/s, velocity (m/s)^2/s, acceleration (m/s^2)^2/s)."""
    q_rotation: tuple[float, float, float] = (5e-4, 0.05, 5.0)
    """Process noise of roll, pitch, yaw: (rad^2/s, (rad/s)^2/s, (rad/s^2)^2/s)."""
    q_joints: tuple[float, float, float] = (1e-2, 0.3, 30.0)
    """Process noise of the joint angles: (rad^2/s, (rad/s)^2/s, (rad/s^2)^2/s)."""
    p0_translation: tuple[float, float, float] = (1e-4, 1e-3, 1e-2)
    """Initial variance of the wrist position, velocity, acceleration (m^2, (m/s)^2, (m/s^2)^2)."""
    p0_rotation: tuple[float, float, float] = (0.01, 0.05, 0.5)
    """Initial variance of roll, pitch, yaw and their rates (rad^2, ...)."""
    p0_joints: tuple[float, float, float] = (0.02, 0.1, 1.0)
    """Initial variance of the joint angles and their rates (rad^2, ...)."""
    jitter: float = 1e-12
    """Added to P's diagonal after every step (keeps it strictly PD), [0, 1e-6]."""
    dof_set: str | tuple[str, ...] = "default"
    """``default`` (6 + 16), ``thesis`` (roll/pitch/yaw + 12), ``full`` (6 + 25) or a list of names."""
    observation: str = "silhouette"
    """``silhouette`` (default: rationed model samples against the voxels + silhouette coverage in every camera;
    needs the camera rig), ``ours`` (rationed samples + the voxel -> model term: voxels only, no rig) or ``thesis``
    (the thesis's fixed surface sample, for the ablation)."""
    model_samples: int = 100
    """Model surface samples shared out over the links by area, [20, 5000] (the per-link floor, doubled fingertips
    and tip caps add to it: 310 samples with the defaults and the capsule model)."""
    min_per_link: int = 10
    """Samples every link gets at least, [1, 100]."""
    voxel_samples: int = 160
    """Voxels drawn per frame for the voxel -> model term of ``ours``, [0, 5000] (0 disables it; ``silhouette``
    replaces this term by its coverage term)."""
    k_links: int = 3
    """Candidate capsules per drawn voxel or silhouette coverage pixel (its nearest at the predicted mean), [1, 24]."""
    grid_cell: float = 0.004
    """m. Cell of the per-frame distance field (at least the voxel size), [0.001, 0.02]."""
    grid_margin: float = 0.012
    """m. Margin of the distance field around the cloud, [0, 0.2]."""
    max_distance: float = 0.02
    """m. Soft cap c of every distance (c tanh(d / c)), [0.002, 0.2]."""
    voxel_cap: float = 0.006
    """m. Soft cap of the voxel -> model distances (small: phantom hull volume must not pull), [0.001, 0.2]."""
    voxel_source: str = "all"
    """Where the voxel term draws its voxels: ``medial`` (ridge of the hull's inside distance) or ``all``."""
    surface: str = "capsules"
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
    """Model samples (an even subset of the model term's) projected into every camera, [0, 5000] (0 disables
    the model -> silhouette part)."""
    silhouette_coverage: int = 250
    """Silhouette pixels per camera per frame that a projected capsule must cover, [0, 1000] (0 disables)."""
    silhouette_cap: float = 100.0
    """px. Soft cap of the silhouette distances, [0.5, 1000].  Large by default: a silhouette pixel far from every
    capsule is a finger the model has not followed, and a capped distance would have no gradient to pull it back."""
    sigma_silhouette: float = 0.5
    """px. Measurement noise std of one silhouette distance, (0, 100]."""
    silhouette_shrink: float = 1.0
    """Where the silhouette term's model samples sit between the capsule axis (0) and its surface (1), [0, 1]:
    below 1 a calibrated girth that is too big does not push them outside the true silhouettes."""
    silhouette_source: str = "grid"
    """What is projected to form the hull's silhouettes: the surface ``voxels`` of the cloud, or the surface cells of
    the distance field's ``grid`` (``grid_cell``: fewer points, silhouettes up to half a cell fatter)."""
    nis_window: int = 30
    """Frames in the NIS window of the divergence test, [1, 10000]."""
    nis_threshold: float = 8.0
    """Divergence when the window's mean NIS / m exceeds this, (0, 1e6]."""
    init_min_voxels: int = 200
    """Voxels a cloud needs to (re-)initialize from, [10, 1e7]."""
    seed: int = 0
    """Seed of the per-frame voxel subsample (deterministic replays)."""
    extra: dict[str, Any] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        self.validate()

    # ------------------------------------------------------------------ validation
    def validate(self) -> None:
        """Refuse out-of-range values (ConfigError names the parameter)."""
        def rng(name: str, lo: float, hi: float, lo_open: bool = False) -> None:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
                raise ConfigError(name, f"must be a finite number, got {v!r}")
            if (v <= lo if lo_open else v < lo) or v > hi:
                raise ConfigError(name, f"must be in {'(' if lo_open else '['}{lo}, {hi}], got {v!r}")

        def integer(name: str, lo: int, hi: int) -> None:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or int(v) != v or not lo <= v <= hi:
                raise ConfigError(name, f"must be an integer in [{lo}, {hi}], got {v!r}")
            setattr(self, name, int(v))

        def triple(name: str, hi: float, strictly: bool) -> None:
            v = getattr(self, name)
            try:
                t = tuple(float(x) for x in v)
            except (TypeError, ValueError):
                raise ConfigError(name, f"must be 3 numbers (position, velocity, acceleration), got {v!r}") from None
            if len(t) != 3 or not all(math.isfinite(x) and (x > 0 if strictly else x >= 0) and x <= hi for x in t):
                raise ConfigError(name, f"must be 3 {'positive' if strictly else 'non-negative'} finite values "
                                        f"<= {hi}, got {v!r}")
            setattr(self, name, t)

        rng("frequency", 0.0, 1000.0, lo_open=True)
        rng("sensor_timeout", 0.0, 60.0, lo_open=True)
        rng("max_dt", 0.0, 10.0, lo_open=True)
        rng("jump_back", 0.0, 3600.0)
        rng("alpha", 0.0, 1.0, lo_open=True)
        rng("beta", 0.0, 10.0)
        rng("kappa", -1e3, 1e3)
        for n in ("q_translation", "q_rotation", "q_joints"):
            triple(n, 1e6, strictly=False)
        for n in ("p0_translation", "p0_rotation", "p0_joints"):
            triple(n, 1e6, strictly=True)
        rng("jitter", 0.0, 1e-6)
        if isinstance(self.dof_set, (list, tuple)):
            self.dof_set = tuple(str(s) for s in self.dof_set)
        elif not isinstance(self.dof_set, str):
            raise ConfigError("dof_set", f"must be a preset name or a list of names, got {self.dof_set!r}")
        g, j = resolve_dof_set(self.dof_set)
        if 3 * (len(g) + len(j)) + self.kappa <= 0:
            raise ConfigError("kappa", f"n + kappa must be > 0 (n = {3 * (len(g) + len(j))}), got {self.kappa}")
        if self.observation not in OBSERVATION_KINDS:
            raise ConfigError("observation", f"must be one of {OBSERVATION_KINDS}, got {self.observation!r}")
        integer("model_samples", 20, 5000)
        integer("min_per_link", 1, 100)
        integer("voxel_samples", 0, 5000)
        integer("k_links", 1, 24)
        rng("grid_cell", 0.001, 0.02)
        rng("grid_margin", 0.0, 0.2)
        rng("max_distance", 0.002, 0.2)
        rng("voxel_cap", 0.001, 0.2)
        if self.voxel_source not in ("medial", "all"):
            raise ConfigError("voxel_source", f"must be 'medial' or 'all', got {self.voxel_source!r}")
        if self.surface not in ("capsules", "profile"):
            raise ConfigError("surface", f"must be 'capsules' or 'profile', got {self.surface!r}")
        rng("sigma_model", 0.0, 0.1, lo_open=True)
        rng("sigma_voxel", 0.0, 0.1, lo_open=True)
        integer("thesis_samples", 20, 5000)
        integer("silhouette_width", 16, 4096)
        integer("silhouette_samples", 0, 5000)
        integer("silhouette_coverage", 0, 1000)
        rng("silhouette_cap", 0.5, 1000.0)
        rng("sigma_silhouette", 0.0, 100.0, lo_open=True)
        rng("silhouette_shrink", 0.0, 1.0)
        if self.silhouette_source not in ("voxels", "grid"):
            raise ConfigError("silhouette_source", f"must be 'voxels' or 'grid', got {self.silhouette_source!r}")
        integer("nis_window", 1, 10000)
        rng("nis_threshold", 0.0, 1e6, lo_open=True)
        integer("init_min_voxels", 10, 10_000_000)
        integer("seed", 0, 2 ** 31 - 1)

    # ------------------------------------------------------------------ views
    def observation_params(self) -> ObservationParams:
        """The observation's share of the parameters."""
        shared = {f.name: getattr(self, f.name) for f in fields(ObservationParams) if f.name != "kind"}
        return ObservationParams(kind=self.observation, **shared)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "TrackerConfig":
        """Build from a mapping; unknown keys are refused with the list of known ones."""
        known = {f.name for f in fields(cls)} - {"extra"}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ConfigError(unknown[0], f"unknown parameter; known: {', '.join(sorted(known))}")
        return cls(**dict(data))

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of every parameter (ROS parameter declaration, reports)."""
        d = asdict(self)
        d.pop("extra", None)
        return d


PARAMETER_DOCS: dict[str, str] = {}
"""Parameter name -> its one-line documentation (filled below from the field docstrings in this module)."""


def _collect_docs() -> None:
    import ast
    import inspect
    src = inspect.getsource(TrackerConfig)
    tree = ast.parse(src)
    body = tree.body[0].body  # type: ignore[attr-defined]
    for prev, node in zip(body, body[1:]):
        if isinstance(prev, ast.AnnAssign) and isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant):
            PARAMETER_DOCS[prev.target.id] = " ".join(str(node.value.value).split())  # type: ignore[attr-defined]


_collect_docs()
