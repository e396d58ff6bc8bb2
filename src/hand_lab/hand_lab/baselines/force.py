"""The thesis's baseline estimator: virtual-force model fitting (Ueda et al.; thesis Sec. 3.2, Fig. 3.5 / 3.6).

Per frame, starting from the previous estimate (thesis step 5 "update the hand pose"), step 4 of Sec. 3.2 runs:

a. **locate the exposed parts**: the model's surface samples (the calibrated :class:`SurfaceModel`, the generic
   model's quadric points, or the tracker's capsule model without a surface) are moved to the current pose and looked
   up in ONE distance field of the frame's voxels (:class:`hand_ukf.observation.DistanceField`, the UKF's own);
   a sample is exposed when it lies more than ``exposed_tolerance`` outside the voxels;
b. **generate the virtual force** on each exposed sample: ``f = -d grad(d) / |grad(d)|``, toward the nearest voxel,
   of magnitude the exposure ``d`` (central differences of the field);
c. **push the associated link in by Delta-alpha**: each sample belongs to one link; the link's own joint (the DIP
   follows its PIP when coupled; an untracked joint hands its link to the parent link's joint) receives the
   generalized force ``tau_j = sum f . dp/dtheta_j`` (the torque about the joint axis; ``dp/dtheta`` by a forward
   difference of the batched FK) and turns by exactly ``delta_alpha`` in the sign of ``tau_j``;
d. **repeat** until every sample is inside, or the fitting evaluation (the summed exposure) oscillates at a
   constant magnitude (no new minimum over a window while successive changes keep flipping sign), or
   ``max_iterations``.

As in the original, global and local parameters are never estimated at once: ``mode="alternate"`` (default) runs a
global pass (the wrist pose as one rigid body, pushed by the forces on the palm: translation by
``delta_translation`` per axis, rotation by ``delta_alpha`` per axis) and then a local pass (the joints) every frame;
``mode="global"`` or ``"local"`` runs one of them only.

:class:`ForceTracker` is an estimator behind hand_ukf's seam (:class:`hand_ukf.estimator.AdmittingEstimator`:
``step(stamp_ns, VoxelCloud) -> Estimate | None``, ``reset()``, ``counters``, ``last``): the same stamp rules and
automatic initialization (:func:`hand_ukf.init.initialize`) as the UKF, the same :class:`hand_ukf.estimator.Estimate`
output, so the tracker node (the lab's ``baseline_tracker``) or :mod:`hand_lab.compare` can swap the two
(:func:`make_estimator`).  There is no covariance: ``nis`` and ``trace_p`` are -1.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hand_msgs_py.camera import Rig
from hand_msgs_py.profile import HandProfile
from hand_msgs_py.skeleton import DIGITS, LINK_NAMES, THUMB
from hand_msgs_py.voxels import VoxelCloud
from hand_ukf.config import ObservationParams, TrackerConfig
from hand_ukf.errors import InitializationError
from hand_ukf.estimator import AdmissionRules, AdmittingEstimator, Estimate, Estimator
from hand_ukf.init import initialize
from hand_ukf.observation import CompositeObservation, DistanceField, ModelToVoxels, build_observation
from hand_ukf.state import StateLayout
from hand_ukf.tracker import Tracker

from ..errors import FitError, ForceConfigError

F64 = NDArray[np.float64]

FORCE_MODES = ("alternate", "global", "local")
ESTIMATORS = ("ukf", "force")
TRANSLATION_NAMES = ("wrist_x", "wrist_y", "wrist_z")

_LINK_JOINTS: dict[str, tuple[str, ...]] = {}
_LINK_PARENT: dict[str, str] = {}
for _d in DIGITS:
    _segs = ("metacarpal", "proximal", "distal") if _d == THUMB else ("metacarpal", "proximal", "middle", "distal")
    _own = {"metacarpal": ("cmc_flex", "cmc_abd"), "proximal": ("mcp_flex", "mcp_abd"), "middle": ("pip",),
            "distal": ("ip",) if _d == THUMB else ("dip",)}
    for _i, _s in enumerate(_segs):
        _LINK_JOINTS[f"{_d}_{_s}"] = tuple(f"{_d}_{j}" for j in _own[_s])
        _LINK_PARENT[f"{_d}_{_s}"] = "palm" if _i == 0 else f"{_d}_{_segs[_i - 1]}"


@dataclass
class ForceConfig:
    """Parameters of the virtual-force fitting (validated on construction; the error names the parameter).

    The ``baseline_tracker`` node declares them as ``force.<field>`` parameters.
    """

    mode: str = field(default="alternate", metadata={"choices": FORCE_MODES})
    """``alternate`` (a global pass, then a local pass, every frame), ``global`` or ``local``."""
    delta_alpha: float = math.radians(1.0)
    """rad. The fixed rotation step of a joint or a wrist angle per iteration (thesis Delta-alpha), (0, 0.2]."""
    delta_translation: float = 0.001
    """m. The fixed wrist translation step per axis per iteration (global pass), (0, 0.02]."""
    max_iterations: int = 60
    """Iterations per pass at most, [1, 10000]."""
    exposed_tolerance: float = 0.001
    """m. A sample farther than this outside the voxels is exposed, [0, 0.02]."""
    oscillation_window: int = 6
    """Iterations compared by the oscillation test, [3, 100]."""
    samples: int = 400
    """Model surface samples (rationed over the links), [20, 5000]."""
    global_links: str = field(default="palm", metadata={"choices": ("palm", "all")})
    """Which samples push the wrist in the global pass: ``palm`` (palm and metacarpals, the rigid part; falls back
    to all with fewer than 10) or ``all`` (exposed fingers then drag the wrist: worse on the sample bags)."""
    rounds: int = 2
    """``alternate`` mode: global-then-local rounds per frame, [1, 20]."""

    def __post_init__(self) -> None:
        if self.mode not in FORCE_MODES:
            raise ForceConfigError("force.mode", f"must be one of {FORCE_MODES}, got {self.mode!r}")
        if self.global_links not in ("palm", "all"):
            raise ForceConfigError("force.global_links", f"must be 'palm' or 'all', got {self.global_links!r}")
        for name, lo, hi in (("delta_alpha", 0.0, 0.2), ("delta_translation", 0.0, 0.02)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (lo < v <= hi):
                raise ForceConfigError(f"force.{name}", f"must be in ({lo}, {hi}], got {v!r}")
        v = self.exposed_tolerance
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (0.0 <= v <= 0.02):
            raise ForceConfigError("force.exposed_tolerance", f"must be in [0, 0.02] m, got {v!r}")
        for name, ilo, ihi in (("max_iterations", 1, 10000), ("oscillation_window", 3, 100),
                               ("samples", 20, 5000), ("rounds", 1, 20)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or int(v) != v or not ilo <= v <= ihi:
                raise ForceConfigError(f"force.{name}", f"must be an integer in [{ilo}, {ihi}], got {v!r}")
            setattr(self, name, int(v))


@dataclass
class PassInfo:
    """How one fitting pass ended: ``reason`` is inside | oscillating | max_iterations | no_force."""

    kind: str
    iterations: int
    reason: str
    exposed_start: int
    exposed_end: int
    evaluation: list[float] = field(default_factory=list, repr=False)


def oscillating(history: list[float], window: int) -> bool:
    """True when the evaluation oscillates at a constant magnitude: over the last ``window`` values no new minimum
    (within 1 %) below the previous window's, successive changes flip sign at least ``window // 2`` times, and the
    peak-to-peak amplitude stays within 50 % of the previous window's."""
    if len(history) < 2 * window:
        return False
    recent = np.asarray(history[-window:])
    before = np.asarray(history[-2 * window:-window])
    if recent.min() < before.min() * 0.99 - 1e-12:
        return False
    d = np.diff(recent)
    s = np.sign(d[d != 0])
    flips = int(np.count_nonzero(s[1:] != s[:-1])) if len(s) > 1 else 0
    amp_r, amp_b = float(np.ptp(recent)), float(np.ptp(before))
    return flips >= window // 2 and abs(amp_r - amp_b) <= 0.5 * max(amp_b, 1e-12)


class VirtualForceFitter:
    """Thesis Sec. 3.2 step 4 for one profile and one set of tracked parameters (a :class:`StateLayout`)."""

    def __init__(self, profile: HandProfile, layout: StateLayout, params: ForceConfig | None = None,
                 obs: CompositeObservation | None = None, grid_cell: float = 0.004, grid_margin: float = 0.03
                 ) -> None:
        self.p = params or ForceConfig()
        self.layout = layout
        self.profile = profile
        if obs is None:
            obs = build_observation(profile, layout, ObservationParams(observation="ours",
                                                                       model_samples=self.p.samples,
                                                                       voxel_samples=0))
        self.obs = obs
        self.kin = obs.model.kin
        samples = obs.term(ModelToVoxels.name).samples  # type: ignore[attr-defined]
        self.s_link = samples.link
        self.s_local = samples.local
        self.grid_cell = grid_cell
        self.grid_margin = grid_margin
        self.base_wrist = np.zeros(6)
        k = layout.k
        ng = len(layout.globals_)
        names = layout.names
        self.global_pos = np.arange(ng)
        self.joint_pos = np.arange(ng, k)
        self.is_translation = np.array([n in TRANSLATION_NAMES for n in names])
        # assoc[p, j]: sample p pushes tracked parameter j
        link_names = [LINK_NAMES[i] for i in self.s_link]
        self.assoc_local = np.zeros((len(link_names), k), dtype=bool)
        for pi, ln in enumerate(link_names):
            for j in self._joints_of(ln, names):
                self.assoc_local[pi, j] = True
        palmish = np.array([ln == "palm" or ln.endswith("_metacarpal") for ln in link_names])
        use = palmish if (self.p.global_links == "palm" and palmish.sum() >= 10) else np.ones(len(link_names), bool)
        self.assoc_global = np.zeros((len(link_names), k), dtype=bool)
        self.assoc_global[np.ix_(use, self.global_pos)] = True
        self.field: DistanceField | None = None

    @staticmethod
    def _joints_of(link: str, names: tuple[str, ...]) -> list[int]:
        """Tracked-parameter indices of the link's own joint; an untracked joint defers to the parent link."""
        while link != "palm":
            hit = [names.index(j) for j in _LINK_JOINTS[link] if j in names]
            if hit:
                return hit
            link = _LINK_PARENT[link]
        return []

    # ------------------------------------------------------------------ geometry
    def _state(self, pos: F64) -> F64:
        """(B, k) tracked positions -> (B, n) states with zero rates."""
        return np.concatenate([pos, np.zeros((len(pos), 2 * self.layout.k))], axis=1)

    def points(self, pos: F64) -> F64:
        """(B, k) tracked positions -> (B, P, 3) world sample points."""
        q, w = self.layout.to_pose(self._state(np.atleast_2d(pos)), self.base_wrist)
        return self.kin.fk(q, w).points_on_links(self.s_link, self.s_local)

    def set_frame(self, centres: ArrayLike, leaf_size: float) -> None:
        """Build the frame's distance field (one EDT)."""
        self.field = DistanceField(np.asarray(centres, dtype=float), leaf_size, max(self.grid_cell, leaf_size),
                                   self.grid_margin)
        self._h = 0.5 * self.field.cell

    def forces(self, pts: F64) -> tuple[F64, F64]:
        """(P, 3) points -> (exposure d (P,), virtual force f (P, 3) toward the nearest voxel, |f| = d)."""
        assert self.field is not None
        h = self._h
        offs = np.concatenate([np.eye(3), -np.eye(3)]) * h
        probe = np.concatenate([pts[None], pts[None] + offs[:, None, :]], axis=0)      # (7, P, 3)
        v = self.field.outside(probe)
        d = v[0]
        grad = (v[1:4] - v[4:7]).T / (2.0 * h)                                        # (P, 3)
        norm = np.linalg.norm(grad, axis=1)
        unit = np.where(norm[:, None] > 1e-9, grad / np.maximum(norm, 1e-12)[:, None], 0.0)
        return d, -d[:, None] * unit

    # ------------------------------------------------------------------ one pass
    def fit_pass(self, pos: ArrayLike, kind: str) -> tuple[F64, PassInfo]:
        """Run step 4a-4d on the global (``kind="global"``) or the local parameters; returns (positions, info)."""
        if self.field is None:
            raise FitError("set_frame must be called before fitting")
        pos = np.asarray(pos, dtype=float).copy()
        active = self.global_pos if kind == "global" else self.joint_pos
        assoc = (self.assoc_global if kind == "global" else self.assoc_local)[:, active]
        if len(active) == 0 or not assoc.any():
            d = self.field.outside(self.points(pos)[0])
            n = int(np.count_nonzero(d > self.p.exposed_tolerance))
            return pos, PassInfo(kind, 0, "no_force", n, n)
        step = np.where(self.is_translation[active], self.p.delta_translation, self.p.delta_alpha)
        eps = 1e-4
        hist: list[float] = []
        n0 = -1
        reason = "max_iterations"
        it = 0
        n_exp = 0
        for it in range(1, self.p.max_iterations + 1):
            batch = np.repeat(pos[None], len(active) + 1, axis=0)
            batch[np.arange(1, len(active) + 1), active] += eps
            pts = self.points(batch)                                                    # (J+1, P, 3)
            d, f = self.forces(pts[0])
            exposed = d > self.p.exposed_tolerance
            n_exp = int(np.count_nonzero(exposed))
            if n0 < 0:
                n0 = n_exp
            hist.append(float(np.sum(d[exposed])))
            if n_exp == 0:
                reason, it = "inside", it - 1
                break
            if oscillating(hist, self.p.oscillation_window):
                reason, it = "oscillating", it - 1
                break
            jac = (pts[1:] - pts[0][None]) / eps                                       # (J, P, 3)
            w = assoc & exposed[:, None]                                                 # (P, J)
            tau = np.einsum("jpc,pc,pj->j", jac, f, w.astype(float))
            move = np.abs(tau) > 1e-12
            if not move.any():
                reason, it = "no_force", it - 1
                break
            pos[active] += np.where(move, np.sign(tau) * step, 0.0)
            pos = self.layout.constrain(self._state(pos[None]))[0, :self.layout.k]
        return pos, PassInfo(kind, it, reason, max(n0, 0), n_exp, hist)

    def fit(self, pos: ArrayLike, mode: str | None = None) -> tuple[F64, list[PassInfo]]:
        """``rounds`` x (global pass, then local pass) (``alternate``), or one pass; never both groups at once."""
        mode = mode or self.p.mode
        kinds = {"alternate": ("global", "local") * self.p.rounds, "global": ("global",), "local": ("local",)}[mode]
        infos = []
        out = np.asarray(pos, dtype=float)
        for kind in kinds:
            out, info = self.fit_pass(out, kind)
            infos.append(info)
        return out, infos


class ForceTracker(AdmittingEstimator):
    """The virtual-force estimator behind the tracker's estimator seam (same inputs, same :class:`Estimate`)."""

    def __init__(self, profile: HandProfile, config: TrackerConfig | None = None,
                 force: ForceConfig | None = None) -> None:
        self.profile = profile
        self.cfg = config or TrackerConfig()
        super().__init__(AdmissionRules(self.cfg.max_dt, self.cfg.jump_back, self.cfg.init_min_voxels))
        self.force_cfg = force or ForceConfig()
        self.layout = StateLayout.from_profile(self.cfg.dof_set, profile)
        op = replace(self.cfg, observation="ours", model_samples=self.force_cfg.samples, voxel_samples=0)
        self.obs = build_observation(profile, self.layout, op)
        self.fitter = VirtualForceFitter(profile, self.layout, self.force_cfg, self.obs, self.cfg.grid_cell,
                                         self.cfg.grid_margin)
        self.last_fit: list[PassInfo] = []
        self.pos = np.zeros(self.layout.k)
        self._prev: tuple[F64, F64] | None = None

    @property
    def x(self) -> F64:
        """The current estimate as a (n,) state of the layout (zero rates)."""
        return self.fitter._state(self.pos[None])[0]

    def on_reset(self) -> None:
        """Forget the previous pose (the finite-difference rates start again)."""
        self._prev = None

    def initialize(self, cloud: VoxelCloud, stamp_ns: int) -> bool:
        """Place the open hand on the cloud (the UKF's automatic initialization); False when it finds no hand."""
        self._prev = None
        try:
            wrist, _ = initialize(self.obs, cloud, self.rules.init_min_voxels, seed=self.cfg.seed,
                                  voxel_cap=self.cfg.voxel_cap)
        except InitializationError:
            return False
        self.obs.base_wrist = wrist.copy()
        self.fitter.base_wrist = wrist.copy()
        self.pos = np.zeros(self.layout.k)
        self.pos[:len(self.layout.globals_)] = wrist[self.layout.g_idx]
        self.pos = self.layout.constrain(self.x[None])[0, :self.layout.k]
        return True

    def advance(self, cloud: VoxelCloud, stamp_ns: int, dt: float, t0: float) -> Estimate | None:
        """Fit the model to ``cloud`` from the previous pose (an empty cloud keeps the pose, flagged not ok)."""
        if len(cloud) == 0:
            self.counters.predict_only += 1
            return self._estimate(stamp_ns, False, "predict_only_empty_cloud", dt, t0)
        self.fitter.set_frame(cloud.centres, cloud.leaf_size)
        self.pos, self.last_fit = self.fitter.fit(self.pos)
        self.counters.updates += 1
        done = all(i.reason in ("inside", "oscillating", "no_force") for i in self.last_fit)
        return self._estimate(stamp_ns, True, "ok" if done else "ok_max_iterations", dt, t0)

    def _estimate(self, stamp: int, ok: bool, status: str, dt: float, t0: float) -> Estimate:
        q, w = self.layout.to_pose(self.x, self.fitter.base_wrist)
        if self._prev is not None and dt > 0:
            dq = (q - self._prev[0]) / dt
            dw = (w - self._prev[1]) / dt
            dw[3:] = ((w[3:] - self._prev[1][3:] + np.pi) % (2 * np.pi) - np.pi) / dt
        else:
            dq, dw = np.zeros_like(q), np.zeros(6)
        self._prev = (q.copy(), w.copy())
        ms = 1e3 * (time.perf_counter() - t0)
        return Estimate(stamp, q, dq, w, dw, ok, status, -1.0, -1.0, ms, self.counters.resets,
                        self.kin_keypoints(q, w))

    def kin_keypoints(self, q: F64, w: F64) -> F64:
        """(25, 3) keypoints of a pose."""
        return self.fitter.kin.keypoints(q[None], w[None])[0]

    def diagnostics(self) -> dict[str, str]:
        """Iterations and stop reasons of the last frame's passes."""
        return {"force_iterations": str(sum(i.iterations for i in self.last_fit)),
                "force_stops": ",".join(f"{i.kind}:{i.reason}" for i in self.last_fit)}

    def describe(self) -> str:
        """What is fitted, with which sizes."""
        return (f"virtual-force fitting ({self.force_cfg.mode}): k = {self.layout.k} parameters, "
                f"{len(self.fitter.s_link)} model samples")


def make_estimator(profile: HandProfile, config: TrackerConfig | None = None, estimator: str = "ukf",
                   force: ForceConfig | None = None, rig: Rig | None = None) -> Estimator:
    """The estimator named ``estimator``: ``ukf`` (hand_ukf's tracker, given the camera ``rig`` for its silhouette
    observation) or ``force`` (the virtual-force fitting, voxels only: the rig is not used)."""
    if estimator == "ukf":
        return Tracker(profile, config, rig)
    if estimator == "force":
        return ForceTracker(profile, config, force)
    raise ForceConfigError("estimator", f"must be one of {ESTIMATORS}, got {estimator!r}")
