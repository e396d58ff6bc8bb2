"""ROS-free per-frame tracking pipeline: (voxel centres, sizes, stamp) -> pose estimate.

Per frame: validate and clean the input (non-finite points and non-positive sizes dropped), check the stamp
(duplicate / slightly old -> ignored and counted; a jump back by more than ``jump_back`` -> reset; a forward gap over
``max_dt`` -> re-initialize), initialize automatically when needed, predict exactly with the linear
constant-acceleration model, then (unless the cloud is empty: predict only, flagged) build the frame's distance field
and run the UKF update.  The NIS (normalized by m) is watched over ``nis_window`` frames; a mean above
``nis_threshold`` re-initializes, as does a numerical failure.  Every estimate returned is finite.
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hand_msgs_py.camera import Rig
from hand_msgs_py.profile import HandProfile

from .config import TrackerConfig
from .errors import ConfigError, InitializationError, NumericalError, ObservationError
from .init import initialize
from .kernels import warm_up
from .observation import VoxelObservation
from .process import process_noise, transition_matrix
from .sigma import MerweSigmaPoints
from .state import StateLayout
from .ukf import UKF

F64 = NDArray[np.float64]


@dataclass
class Estimate:
    """One published estimate (all finite).  ``ok`` is false for predict-only or freshly reset output."""

    stamp_ns: int
    q: F64
    dq: F64
    wrist: F64
    wrist_rate: F64
    ok: bool
    status: str
    nis: float
    trace_p: float
    update_ms: float
    resets: int
    keypoints: F64 = field(repr=False, default_factory=lambda: np.zeros((25, 3)))


@dataclass
class Counters:
    """What the tracker has dropped, ignored and reset (for /diagnostics)."""

    frames: int = 0
    updates: int = 0
    predict_only: int = 0
    stale_stamps: int = 0
    points_dropped: int = 0
    bad_inputs: int = 0
    resets: int = 0
    reset_reasons: dict[str, int] = field(default_factory=dict)

    def reset(self, reason: str) -> None:
        self.resets += 1
        self.reset_reasons[reason] = self.reset_reasons.get(reason, 0) + 1


class Tracker:
    """The tracker for one profile and configuration (``rig``: the cameras, needed by ``observation: silhouette``)."""

    def __init__(self, profile: HandProfile, config: TrackerConfig | None = None, rig: Rig | None = None) -> None:
        self.profile = profile
        self.cfg = config or TrackerConfig()
        if self.cfg.observation == "silhouette" and (rig is None or len(rig) == 0):
            raise ConfigError("observation", "'silhouette' needs the camera rig (Tracker(..., rig=...); the node: "
                                             "parameter rig_file or the camera_info/pose topics)")
        warm_up()                                   # compiled kernels ready before the first frame
        self.layout = StateLayout.from_profile(self.cfg.dof_set, profile)
        self.obs = VoxelObservation(profile, self.layout, self.cfg.observation_params(), rig)
        self.ukf = UKF(MerweSigmaPoints(self.layout.n, self.cfg.alpha, self.cfg.beta, self.cfg.kappa),
                       residual_x=self.layout.residual, x_mean_fn=self.layout.mean,
                       constrain=self.layout.constrain, jitter=self.cfg.jitter, repair=True,
                       obs_dims=self.layout.k, constrain_x=self.layout.stop_at_limits)
        self.P0 = self._diag3(self.cfg.p0_translation, self.cfg.p0_rotation, self.cfg.p0_joints)
        self.counters = Counters()
        self.initialized = False
        self.last_stamp: int | None = None
        self._nis: deque[float] = deque(maxlen=self.cfg.nis_window)
        self.last: Estimate | None = None

    # ------------------------------------------------------------------ set-up helpers
    def _per_component(self, part: int) -> list[float]:
        """Noise of part (0 pos, 1 vel, 2 acc) for each tracked component."""
        out = []
        for name in self.layout.names:
            if name in ("wrist_x", "wrist_y", "wrist_z"):
                out.append(self.cfg.q_translation[part])
            elif name.startswith("wrist_"):
                out.append(self.cfg.q_rotation[part])
            else:
                out.append(self.cfg.q_joints[part])
        return out

    def _diag3(self, tr: tuple[float, ...], rot: tuple[float, ...], jt: tuple[float, ...]) -> F64:
        d = []
        for part in range(3):
            for name in self.layout.names:
                src = tr if name in ("wrist_x", "wrist_y", "wrist_z") else rot if name.startswith("wrist_") else jt
                d.append(src[part])
        return np.diag(d)

    def _noise(self, dt: float) -> tuple[F64, F64]:
        per = [self._per_component(i) for i in range(3)]
        return transition_matrix(self.layout.k, dt), process_noise(per[0], per[1], per[2], dt)

    # ------------------------------------------------------------------ input cleaning
    @staticmethod
    def clean(centres: ArrayLike, sizes: ArrayLike | float) -> tuple[F64, float, int]:
        """Drop non-finite points and non-positive/non-finite sizes -> (points, voxel size, dropped count)."""
        c = np.asarray(centres, dtype=float)
        if c.ndim != 2 or c.shape[1] != 3:
            if c.size == 0:
                return np.zeros((0, 3)), 0.0, 0
            raise ObservationError(f"voxel centres must be (N, 3), got {c.shape}")
        s = np.broadcast_to(np.asarray(sizes, dtype=float), (len(c),))
        if len(c) == 0:
            return np.zeros((0, 3)), 0.0, 0
        smin, smax = float(s.min()), float(s.max())
        if np.isfinite(c).all() and np.isfinite(smin) and np.isfinite(smax) and smin > 0:
            return c, (smin if smin == smax else float(np.median(s))), 0       # the common, clean case
        good = np.all(np.isfinite(c), axis=1) & np.isfinite(s) & (s > 0)
        dropped = int(len(c) - good.sum())
        c = c[good]
        size = float(np.median(s[good])) if good.any() else 0.0
        return c, size, dropped

    # ------------------------------------------------------------------ life cycle
    def _init_from(self, c: F64, size: float, stamp: int, reason: str | None) -> bool:
        """(Re-)initialize from a cloud; returns whether it succeeded."""
        if reason is not None:
            self.counters.reset(reason)
        self.initialized = False
        self._nis.clear()
        try:
            wrist, _ = initialize(self.obs, self.layout, c, size, self.cfg.init_min_voxels, seed=self.cfg.seed)
        except InitializationError:
            return False
        self.obs.base_wrist = wrist.copy()
        x = np.zeros(self.layout.n)
        x[:len(self.layout.globals_)] = wrist[self.layout.g_idx]
        self.ukf.reset(x, self.P0.copy())
        self.initialized = True
        self.last_stamp = stamp
        return True

    def reset(self) -> None:
        """Forget the estimate: the next usable cloud initializes again."""
        self.initialized = False
        self.last_stamp = None
        self._nis.clear()

    def _estimate(self, stamp: int, ok: bool, status: str, nis: float, ms: float) -> Estimate:
        x = self.ukf.x
        q, w = self.layout.to_pose(x, self.obs.base_wrist)
        dq, dw = self.layout.velocities(x)
        kp = self.obs.kin.keypoints(q[None], w[None])[0]
        est = Estimate(stamp, q, dq, w, dw, ok, status, float(nis) if np.isfinite(nis) else -1.0,
                       float(np.trace(self.ukf.P)), ms, self.counters.resets, kp)
        self.last = est
        return est

    def step(self, stamp_ns: int, centres: ArrayLike, sizes: ArrayLike | float) -> Estimate | None:
        """Process one voxel cloud; returns the estimate, or None when the input was ignored or no estimate exists
        yet (not initialized and the cloud cannot initialize)."""
        t0 = time.perf_counter()
        admitted = admit_cloud(self, stamp_ns, centres, sizes)
        if admitted is None:
            return None
        c, size, stamp, dt = admitted
        try:
            if dt > 0:
                F, Q = self._noise(dt)
                self.ukf.predict_linear(F, Q)
            if len(c) == 0:
                self.counters.predict_only += 1
                return self._estimate(stamp, False, "predict_only_empty_cloud", -1.0,
                                      1e3 * (time.perf_counter() - t0))
            self.obs.set_frame(c, size, self.ukf.x)
            res = self.ukf.update(self.obs.z, self.obs.R, self.obs.hx)
        except NumericalError:
            ok = self._init_from(c, size, stamp, "numerical")
            if not ok:
                return None
            return self._estimate(stamp, False, "reinitialized_numerical", -1.0, 1e3 * (time.perf_counter() - t0))
        self.counters.updates += 1
        nis = res.nis / res.m
        self._nis.append(nis)
        if len(self._nis) == self._nis.maxlen and float(np.mean(self._nis)) > self.cfg.nis_threshold:
            if self._init_from(c, size, stamp, "divergence"):
                return self._estimate(stamp, False, "reinitialized_divergence", nis,
                                      1e3 * (time.perf_counter() - t0))
            return None
        return self._estimate(stamp, True, "ok", nis, 1e3 * (time.perf_counter() - t0))


def admit_cloud(est: Any, stamp_ns: int, centres: ArrayLike, sizes: ArrayLike | float
                ) -> tuple[F64, float, int, float] | None:
    """Input rules shared by every estimator (``est`` has ``counters``, ``cfg``, ``last_stamp``, ``reset``,
    ``initialized`` and ``_init_from``): count the frame; clean the cloud (malformed: counted, None); ignore an old or
    duplicate stamp (counted, None), but reset on a jump back of more than ``jump_back`` (a looping bag); initialize
    from the first usable cloud and re-initialize after a gap longer than ``max_dt``.  Returns (points, voxel size,
    stamp, dt since the last frame; 0 right after an initialization), or None when there is no estimate to update."""
    est.counters.frames += 1
    try:
        c, size, dropped = Tracker.clean(centres, sizes)
    except ObservationError:
        est.counters.bad_inputs += 1
        return None
    est.counters.points_dropped += dropped
    stamp = int(stamp_ns)
    if est.last_stamp is not None and stamp <= est.last_stamp:
        if est.last_stamp - stamp > est.cfg.jump_back * 1e9:
            est.counters.reset("time_jump_back")
            est.reset()
        else:
            est.counters.stale_stamps += 1
            return None
    dt = 0.0
    if not est.initialized:
        if len(c) < est.cfg.init_min_voxels or not est._init_from(c, size, stamp, None):
            est.last_stamp = stamp if est.last_stamp is None else max(stamp, est.last_stamp)
            return None
    else:
        dt = (stamp - est.last_stamp) * 1e-9
        if dt > est.cfg.max_dt:
            if not est._init_from(c, size, stamp, "gap"):
                est.last_stamp = stamp
                return None
            dt = 0.0
    est.last_stamp = stamp
    return c, size, stamp, dt
