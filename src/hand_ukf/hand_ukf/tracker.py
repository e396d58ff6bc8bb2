"""The UKF estimator: one voxel cloud per frame -> pose estimate, behind :class:`hand_ukf.estimator.Estimator`.

:class:`~hand_ukf.estimator.AdmittingEstimator` admits the frame (stamp rules, (re-)initialization); per admitted
frame the tracker predicts exactly with the linear constant-acceleration model, then (unless the cloud is empty:
predict only, flagged) prepares the observation on the cloud and runs the UKF update.  The NIS (normalized by m) is
watched over ``nis_window`` frames; a mean above ``nis_threshold`` re-initializes, as does a numerical failure.
Every estimate returned is finite.  The input arrives clean (:meth:`hand_msgs_py.voxels.VoxelCloud.cleaned` in the
node): the tracker never sees a non-finite point.
"""

from __future__ import annotations

import time
from collections import deque

import numpy as np
from numpy.typing import NDArray

from hand_msgs_py.camera import Rig
from hand_msgs_py.contract import WORKSPACE_CENTRE, WORKSPACE_SIZE
from hand_msgs_py.profile import HandProfile
from hand_msgs_py.voxels import VoxelCloud

from .config import TrackerConfig
from .errors import ConfigError, InitializationError, NumericalError
from .estimator import AdmissionRules, AdmittingEstimator, Estimate
from .init import initialize
from .kernels import warm_up
from .observation import build_observation, needs_rig
from .process import process_noise, transition_matrix
from .sigma import MerweSigmaPoints
from .state import StateLayout
from .ukf import UKF

F64 = NDArray[np.float64]


class Tracker(AdmittingEstimator):
    """The UKF tracker for one profile and configuration (``rig``: the cameras, for an observation that needs them)."""

    def __init__(self, profile: HandProfile, config: TrackerConfig | None = None, rig: Rig | None = None) -> None:
        self.cfg = config or TrackerConfig()
        super().__init__(AdmissionRules(self.cfg.max_dt, self.cfg.jump_back, self.cfg.init_min_voxels))
        self.profile = profile
        if needs_rig(self.cfg.observation) and (rig is None or len(rig) == 0):
            raise ConfigError("observation", f"'{self.cfg.observation}' needs the camera rig (Tracker(..., rig=...); "
                                             f"the node: parameter rig_file or the camera_info/pose topics)")
        warm_up()                                   # compiled kernels ready before the first frame
        self.layout = StateLayout.from_profile(self.cfg.dof_set, profile)
        self.obs = build_observation(profile, self.layout, self.cfg, rig)
        self.ukf = UKF(MerweSigmaPoints(self.layout.n, self.cfg.alpha, self.cfg.beta, self.cfg.kappa),
                       residual_x=self.layout.residual, x_mean_fn=self.layout.mean,
                       constrain=self.layout.constrain, jitter=self.cfg.jitter, repair=True,
                       obs_dims=self.layout.k, constrain_x=self.layout.stop_at_limits)
        self.P0 = self._diag3(self.cfg.p0_translation, self.cfg.p0_rotation, self.cfg.p0_joints)
        self._nis: deque[float] = deque(maxlen=self.cfg.nis_window)
        self.implausible_clouds = 0

    # ------------------------------------------------------------------ set-up helpers
    def _part_of(self, name: str, tr: tuple[float, ...], rot: tuple[float, ...],
                 jt: tuple[float, ...]) -> tuple[float, ...]:
        """The translation, rotation or joint triple that applies to tracked position ``name``."""
        if name in ("wrist_x", "wrist_y", "wrist_z"):
            return tr
        return rot if name.startswith("wrist_") else jt

    def _diag3(self, tr: tuple[float, ...], rot: tuple[float, ...], jt: tuple[float, ...]) -> F64:
        return np.diag([self._part_of(name, tr, rot, jt)[part] for part in range(3) for name in self.layout.names])

    def _noise(self, dt: float) -> tuple[F64, F64]:
        c = self.cfg
        per = [[self._part_of(name, c.q_translation, c.q_rotation, c.q_joints)[part] for name in self.layout.names]
               for part in range(3)]
        return transition_matrix(self.layout.k, dt), process_noise(per[0], per[1], per[2], dt)

    # ------------------------------------------------------------------ the estimator seam
    def describe(self) -> str:
        """What is estimated, with which sizes."""
        terms = ", ".join(f"{t.name} {t.m}" for t in self.obs.terms)
        return f"UKF, observation '{self.obs.name}' (n = {self.layout.n}, m = {self.obs.m}: {terms})"

    def diagnostics(self) -> dict[str, str]:
        """The UKF's covariance repairs (eigenvalue floors after a failed factorization)."""
        return {"covariance_repairs": str(self.ukf.repairs), "implausible_clouds": str(self.implausible_clouds)}

    def on_reset(self) -> None:
        """Forget the divergence window."""
        self._nis.clear()

    def initialize(self, cloud: VoxelCloud, stamp_ns: int) -> bool:
        """Start the filter at the wrist pose found in ``cloud`` (open fingers, zero rates, covariance P0)."""
        self._nis.clear()
        try:
            wrist, _ = initialize(self.obs, cloud, self.cfg.init_min_voxels, seed=self.cfg.seed,
                                  voxel_cap=self.cfg.voxel_cap)
        except InitializationError:
            return False
        self.obs.base_wrist = wrist.copy()
        x = np.zeros(self.layout.n)
        x[:len(self.layout.globals_)] = wrist[self.layout.g_idx]
        self.ukf.reset(x, self.P0.copy())
        return True

    def _estimate(self, stamp: int, ok: bool, status: str, nis: float, t0: float) -> Estimate:
        x = self.ukf.x
        q, w = self.layout.to_pose(x, self.obs.base_wrist)
        dq, dw = self.layout.velocities(x)
        kp = self.obs.model.kin.keypoints(q[None], w[None])[0]
        return Estimate(stamp, q, dq, w, dw, ok, status, float(nis) if np.isfinite(nis) else -1.0,
                        float(np.trace(self.ukf.P)), 1e3 * (time.perf_counter() - t0), self.counters.resets, kp)

    def snapshot(self) -> object:
        """The filter state a failed step is rolled back to (mean, covariance, base wrist, NIS window)."""
        return (self.ukf.x.copy(), self.ukf.P.copy(), self.obs.base_wrist.copy(), list(self._nis))

    def restore(self, state: object) -> None:
        """Roll back to a :meth:`snapshot`."""
        assert isinstance(state, tuple) and len(state) == 4
        x, P, base, nis = state
        self.ukf.x, self.ukf.P, self.obs.base_wrist = np.asarray(x), np.asarray(P), np.asarray(base)
        self._nis.clear()
        self._nis.extend(nis)

    def implausible(self, cloud: VoxelCloud) -> str:
        """Why ``cloud`` cannot be a hand in view ("" when it can): too few voxels, or far too much volume."""
        if len(cloud) < self.cfg.min_update_voxels:
            return f"{len(cloud)} voxels (< min_update_voxels = {self.cfg.min_update_voxels})"
        if cloud.volume() > self.cfg.max_cloud_volume:
            return (f"{cloud.volume() * 1e3:.2f} litres carved "
                    f"(> max_cloud_volume = {self.cfg.max_cloud_volume * 1e3:g})")
        return ""

    def in_workspace(self, wrist: F64) -> bool:
        """True when the wrist position is inside the contract's workspace box grown by ``wrist_workspace_margin``."""
        c = np.asarray(WORKSPACE_CENTRE, dtype=float)
        half = 0.5 * np.asarray(WORKSPACE_SIZE, dtype=float) + self.cfg.wrist_workspace_margin
        return bool(np.all(np.abs(np.asarray(wrist[:3], dtype=float) - c) <= half))

    def advance(self, cloud: VoxelCloud, stamp_ns: int, dt: float, t0: float) -> Estimate | None:
        """Predict ``dt`` s, then update on ``cloud``.

        An empty or implausible cloud (:meth:`implausible`) is used for prediction only; an estimate whose wrist has
        left the workspace re-initializes instead of being published.
        """
        try:
            if dt > 0:
                F, Q = self._noise(dt)
                self.ukf.predict_linear(F, Q)
            if len(cloud) == 0:
                self.counters.predict_only += 1
                return self._estimate(stamp_ns, False, "predict_only_empty_cloud", -1.0, t0)
            why = self.implausible(cloud)
            if why:
                self.counters.predict_only += 1
                self.implausible_clouds += 1
                return self._estimate(stamp_ns, False, f"predict_only_implausible_cloud: {why}", -1.0, t0)
            self.obs.prepare(cloud, self.ukf.x)
            res = self.ukf.update(self.obs.z, self.obs.R, self.obs.hx)
        except NumericalError:
            if not self.reinitialize(cloud, stamp_ns, "numerical"):
                return None
            return self._estimate(stamp_ns, False, "reinitialized_numerical", -1.0, t0)
        self.counters.updates += 1
        _, wrist = self.layout.to_pose(self.ukf.x, self.obs.base_wrist)
        if not self.in_workspace(wrist):
            if self.reinitialize(cloud, stamp_ns, "left_workspace"):
                return self._estimate(stamp_ns, False, "reinitialized_left_workspace", -1.0, t0)
            self.initialized = False
            return None
        nis = res.nis / res.m
        self._nis.append(nis)
        if len(self._nis) == self._nis.maxlen and float(np.mean(self._nis)) > self.cfg.nis_threshold:
            if self.reinitialize(cloud, stamp_ns, "divergence"):
                return self._estimate(stamp_ns, False, "reinitialized_divergence", nis, t0)
            return None
        return self._estimate(stamp_ns, True, "ok", nis, t0)
