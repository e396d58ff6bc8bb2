"""The UKF estimator: one voxel cloud per frame -> pose estimate, behind :class:`hand_ukf.estimator.Estimator`.

:class:`~hand_ukf.estimator.AdmittingEstimator` admits the frame (stamp rules, (re-)initialization); per admitted
frame the tracker predicts exactly with the linear constant-acceleration model, then (unless the cloud is empty:
predict only, flagged) prepares the observation on the cloud and runs the UKF update.  The observation sees the
cloud without the forearm (:mod:`hand_ukf.forearm`: the voxels more than ``forearm_cut`` behind the predicted
wrist); the (re-)initialization crops it at the wrist it finds and searches again on what is left.

Fast motion: the update linearizes the observation at the prediction, within the sigma points' spread (a degree or
two).  A wrist turning at 400 deg/s moves 13 deg per frame: the single update then follows a fraction of it, the
velocity lags, and the track is lost within a few frames.  So every update is checked by its **post-fit residual**
(the mean of residual^2 / R at the updated mean, :attr:`Estimate.fit`); above ``iterate_gate`` the frame is
updated again from the prediction as an iterated update: the covariance of an unknown velocity change over the frame
(``maneuver_rates``, correlated position and velocity, so the measured displacement also corrects the rate) is
added, and ``iterate_steps`` updates with R x steps follow each other, the candidates chosen again at each step's
mean (Zanetti's recursive update: together they weigh the frame once, but each re-linearizes).  The result with the
smaller post-fit residual is kept.

Loss: an estimate whose post-fit residual exceeds ``loss_gate`` does not explain its cloud: it is published with
``ok`` false (status ``inconsistent``; the retargeter holds), and ``loss_frames`` such frames in a row re-initialize
(reset reason ``inconsistent``).  The NIS (normalized by m) is still watched over ``nis_window`` frames; a mean above
``nis_threshold`` re-initializes, as does a numerical failure.  Every estimate returned is finite.  The input
arrives clean (:meth:`hand_msgs_py.voxels.VoxelCloud.cleaned` in the node): the tracker never sees a non-finite
point.
"""

from __future__ import annotations

import time
from collections import deque

import numpy as np
from numpy.typing import NDArray

from hand_msgs_py.camera import Rig
from hand_msgs_py.contract import WORKSPACE_CENTRE, WORKSPACE_SIZE
from hand_msgs_py.profile import HandProfile
from hand_msgs_py.skeleton import FINGERS, N_JOINTS, THUMB
from hand_msgs_py.voxels import VoxelCloud

from .config import TrackerConfig
from .errors import ConfigError, InitializationError, NumericalError
from .estimator import AdmissionRules, AdmittingEstimator, Estimate
from .forearm import crop_forearm, distal_shift, forearm_in_view
from .init import closed_joints, initialize, pose_costs
from .kernels import warm_up
from .observation import build_observation, needs_rig
from .process import process_noise, transition_matrix
from .sigma import MerweSigmaPoints
from .state import StateLayout
from .ukf import UKF

F64 = NDArray[np.float64]

DIGITS = (*FINGERS, THUMB)
"""The digits whose open / closed posture the initialization chooses."""


def calibration_warning(profile: HandProfile) -> str:
    """Why ``profile`` should not be trusted ("" when it can): its calibration was accepted as poor (the profile's
    ``calibration_quality``), with the reasons it stores."""
    if getattr(profile, "calibration_quality", "unknown") != "poor":
        return ""
    reasons = "; ".join(str(r) for r in getattr(profile, "quality_reasons", []) or [])
    return f"profile '{profile.name}' has a poor calibration" + (f": {reasons}" if reasons else "")


class Tracker(AdmittingEstimator):
    """The UKF tracker for one profile and configuration (``rig``: the cameras, for an observation that needs them)."""

    forearm_passes = 2
    """Initializations on the forearm-cropped cloud after the first on the whole cloud (:meth:`_initial_pose`)."""

    def __init__(self, profile: HandProfile, config: TrackerConfig | None = None, rig: Rig | None = None) -> None:
        self.cfg = config or TrackerConfig()
        super().__init__(AdmissionRules(self.cfg.max_dt, self.cfg.jump_back, self.cfg.init_min_voxels,
                                        self.cfg.restart_gap))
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
        self.iterated_updates = 0
        self.inconsistent_frames = 0
        self.cropped_voxels = 0
        self.forearm_seen = False
        self._bad_run = 0
        self._fit = -1.0
        self._good: tuple[F64, F64] | None = None

    # ------------------------------------------------------------------ set-up helpers
    def _part_of(self, name: str, tr: tuple[float, ...], rot: tuple[float, ...],
                 jt: tuple[float, ...]) -> tuple[float, ...]:
        """The translation, rotation or joint triple that applies to tracked position ``name``."""
        if name in ("wrist_x", "wrist_y", "wrist_z"):
            return tr
        return rot if name.startswith("wrist_") else jt

    def _diag3(self, tr: tuple[float, ...], rot: tuple[float, ...], jt: tuple[float, ...]) -> F64:
        return np.diag([self._part_of(name, tr, rot, jt)[part] for part in range(3) for name in self.layout.names])

    def _maneuver(self, dt: float) -> F64:
        """Covariance of an unknown velocity change (std ``maneuver_rates``) over the last ``dt`` s: the position moves
        by dv dt, the velocity by dv (fully correlated per component)."""
        tr, rot, jt = self.cfg.maneuver_rates
        s = np.array([self._part_of(name, (tr,), (rot,), (jt,))[0] for name in self.layout.names])
        k = self.layout.k
        i = np.arange(k)
        M = np.zeros((self.layout.n, self.layout.n))
        M[i, i] = (s * dt) ** 2
        M[i, k + i] = M[k + i, i] = s * s * dt
        M[k + i, k + i] = s * s
        return M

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
        return {"covariance_repairs": str(self.ukf.repairs), "implausible_clouds": str(self.implausible_clouds),
                "iterated_updates": str(self.iterated_updates), "inconsistent_frames": str(self.inconsistent_frames),
                "forearm_voxels_cropped": str(self.cropped_voxels), "fit": f"{self._fit:.4f}"}

    def on_reset(self) -> None:
        """Forget the divergence window, the run of inconsistent frames and the last consistent estimate."""
        self._nis.clear()
        self._bad_run = 0
        self._good = None

    def restart(self, cloud: VoxelCloud, stamp_ns: int) -> bool:
        """Restart the filter after a gap at its last pose: rates zero, covariance P0, the divergence window
        cleared.  The frame's update then fits the pose locally; if the hand has moved away the loss test
        re-initializes after ``loss_frames`` inconsistent frames."""
        x = np.asarray(self.ukf.x, dtype=float).copy()
        if not np.all(np.isfinite(x)):
            return False
        x[self.layout.k:] = 0.0
        self._nis.clear()
        self._bad_run = 0
        self.ukf.reset(x, self.P0.copy())
        return True

    def initialize(self, cloud: VoxelCloud, stamp_ns: int) -> bool:
        """Start the filter at the wrist pose found in ``cloud`` (zero rates, covariance P0).

        Hypotheses: the open hand, a closed fist (``init_closed``) and, re-initializing, the joints of the last
        consistent estimate held (with its wrist pose as one more candidate), so a track lost by its wrist alone is
        re-acquired with the fingers where they were; the one that fits the cloud best is kept, and at its wrist
        every open / closed combination of the digits is tried (:meth:`_digit_search`, ``init_closed``)."""
        self._nis.clear()
        self._bad_run = 0
        lay = self.layout
        ng = len(lay.globals_)
        hypotheses: list[tuple[F64 | None, F64 | None]] = [(None, None)]
        if self.cfg.init_closed:
            hypotheses.append((closed_joints(lay, DIGITS), None))
        if self._good is not None:
            hypotheses.append((self._good[0].copy(), self._good[1][None]))
        best: tuple[float, F64, F64 | None] | None = None
        for held, extra in hypotheses:
            try:
                found, cost = self._initial_pose(cloud, held, extra)
            except InitializationError:
                return False
            if best is None or cost < best[0]:
                best = (cost, found, held)
        assert best is not None
        _, wrist, joints = best
        if self.cfg.init_closed:
            joints = self._digit_search(cloud, wrist, joints)
        self.obs.base_wrist = wrist.copy()
        x = np.zeros(lay.n)
        x[:ng] = wrist[lay.g_idx]
        if joints is not None:
            x[ng:lay.k] = joints
        self.ukf.reset(x, self.P0.copy())
        return True

    def _digit_search(self, cloud: VoxelCloud, wrist: F64, joints: F64 | None) -> F64 | None:
        """At the wrist found, every combination of open and closed digits (:func:`hand_ukf.init.closed_joints`,
        2^5 poses in one batch) against the hypothesis found: the joints with the lowest initialization cost (on the
        cloud cropped at that wrist), so a hand that comes into view with some fingers folded (counting, a fist)
        starts with them folded."""
        lay = self.layout
        ng = len(lay.globals_)
        current = np.zeros(len(lay.joints)) if joints is None else joints
        cands = [current] + [closed_joints(lay, tuple(d for i, d in enumerate(DIGITS) if m >> i & 1))
                             for m in range(2 ** len(DIGITS))]
        s = np.zeros((len(cands), lay.n))
        s[:, :ng] = wrist[lay.g_idx]
        s[:, ng:lay.k] = np.asarray(cands)
        q, w = lay.to_pose(lay.constrain(s))
        cropped = self.crop(cloud, q[0], w[0])
        if len(cropped) < self.cfg.init_min_voxels:
            cropped = cloud
        cost = pose_costs(self.obs, cropped, q, w, self.cfg.voxel_cap, self.cfg.seed)
        k = int(np.argmin(cost))
        return joints if k == 0 else np.asarray(cands[k], dtype=float)

    def _initial_pose(self, cloud: VoxelCloud, held: F64 | None, extra: F64 | None) -> tuple[F64, float]:
        """The initialization's wrist pose and cost on ``cloud`` with the forearm cropped: found on the whole cloud
        first (a forearm biases it toward the arm), then again on the cloud cropped at the wrist found, with that
        wrist as one more candidate, until the crop drops nothing more (at most ``forearm_passes``)."""
        c = self.cfg
        found, cost = initialize(self.obs, cloud, c.init_min_voxels, seed=c.seed, voxel_cap=c.voxel_cap,
                                 joints=held, extra=extra)
        last = 0
        q = np.zeros(N_JOINTS)
        if held is not None:
            q = self.layout.to_pose(np.concatenate([np.zeros(len(self.layout.globals_)), held,
                                                    np.zeros(2 * self.layout.k)]))[0]
        for _ in range(self.forearm_passes if c.forearm_cut > 0 else 0):
            cropped = self.crop(cloud, q, found)
            dropped = len(cloud) - len(cropped)
            if dropped == last or len(cropped) < c.init_min_voxels:
                break
            last = dropped
            cands = found[None] if extra is None else np.vstack([np.atleast_2d(extra), found[None]])
            found, cost = initialize(self.obs, cropped, c.init_min_voxels, seed=c.seed, voxel_cap=c.voxel_cap,
                                     joints=held, extra=cands)
        return found, cost

    def crop(self, cloud: VoxelCloud, q: F64, wrist: F64) -> VoxelCloud:
        """``cloud`` without the forearm behind the pose (joints ``q`` (29,), ``wrist`` (6,)): the plane
        ``forearm_cut`` behind the wrist, moved forward by :func:`hand_ukf.forearm.distal_shift` (the cloud's
        distal end ahead of the model's at that pose); the whole cloud when the crop would leave fewer than
        ``min_update_voxels`` (a wrist that far off is a lost track, which the loss test finds on the whole
        cloud).  Only once a forearm has been in view (:func:`hand_ukf.forearm.forearm_in_view`; ``forearm_seen``,
        kept for the tracker's life: an arm in a capture stays in it); before, the cloud is left whole."""
        if self.cfg.forearm_cut <= 0 or len(cloud) == 0:
            return cloud
        self.forearm_seen = self.forearm_seen or forearm_in_view(cloud)
        if not self.forearm_seen:
            return cloud
        pose = self.obs.model.poses(q[None], wrist[None])
        caps = self.obs.model.caps
        shift = distal_shift(cloud.centres, wrist, pose.a[0], pose.b[0], caps.ra, caps.rb)
        cropped, dropped = crop_forearm(cloud, wrist, self.cfg.forearm_cut, shift)
        if dropped == 0 or len(cropped) < self.cfg.min_update_voxels:
            return cloud
        self.cropped_voxels = dropped
        return cropped

    def sigmas(self) -> tuple[F64, F64]:
        """Published std of the (29,) joints (coupled DIPs follow their PIP; untracked joints 0) and of the (6,)
        wrist (untracked wrist parameters 0): the filter's marginal std, the joints' scaled by ``sigma_scale`` with
        ``sigma_floor`` added in quadrature."""
        lay = self.layout
        var = np.maximum(np.diag(self.ukf.P)[:lay.k], 0.0)
        ng = len(lay.globals_)
        var[ng:] = self.cfg.sigma_scale ** 2 * var[ng:] + self.cfg.sigma_floor ** 2
        q, w = lay.to_pose(np.concatenate([np.sqrt(var), np.zeros(2 * lay.k)]), np.zeros(6))
        return np.abs(q), np.abs(w)

    def _estimate(self, stamp: int, ok: bool, status: str, nis: float, t0: float, fit: float = -1.0) -> Estimate:
        x = self.ukf.x
        q, w = self.layout.to_pose(x, self.obs.base_wrist)
        dq, dw = self.layout.velocities(x)
        kp = self.obs.model.kin.keypoints(q[None], w[None])[0]
        qs, ws = self.sigmas()
        self._fit = fit
        return Estimate(stamp, q, dq, w, dw, ok, status, float(nis) if np.isfinite(nis) else -1.0,
                        float(np.trace(self.ukf.P)), 1e3 * (time.perf_counter() - t0), self.counters.resets, kp,
                        qs, ws, float(fit))

    def post_fit(self) -> float:
        """Mean of residual^2 / R at the current mean on the prepared frame: how well the estimate explains it."""
        r = self.obs.hx(self.ukf.x[None])[0]
        return float(np.mean(r * r / self.obs.R))

    def _update(self, cloud: VoxelCloud, dt: float) -> tuple[float, float]:
        """The update of one frame (the prediction done): a single update, iterated when its post-fit residual
        exceeds ``iterate_gate`` (module docstring).  Returns (NIS / m of the first update, post-fit residual)."""
        x_pred, P_pred = self.ukf.x.copy(), self.ukf.P.copy()
        self.cropped_voxels = 0
        self.obs.prepare(self.crop(cloud, *self.layout.to_pose(x_pred, self.obs.base_wrist)), x_pred)
        res = self.ukf.update(self.obs.z, self.obs.R, self.obs.hx)
        fit = self.post_fit()
        if fit <= self.cfg.iterate_gate:
            return res.nis / res.m, fit
        first = (self.ukf.x.copy(), self.ukf.P.copy(), self.obs.frame)
        steps = self.cfg.iterate_steps
        self.ukf.x, self.ukf.P = x_pred, P_pred + self._maneuver(dt if dt > 0 else 1.0 / self.cfg.frequency)
        for k in range(steps):
            if k:
                self.obs.recentre(self.ukf.x)
            self.ukf.update(self.obs.z, self.obs.R * steps, self.obs.hx)
        self.obs.recentre(self.ukf.x)
        fit_it = self.post_fit()
        if fit_it < fit:
            self.iterated_updates += 1
            return res.nis / res.m, fit_it
        self.ukf.x, self.ukf.P, self.obs.frame = first
        self.obs.recentre(self.ukf.x)
        return res.nis / res.m, fit

    def snapshot(self) -> object:
        """The filter state a failed step is rolled back to (mean, covariance, base wrist, NIS window, the run of
        inconsistent frames)."""
        return (self.ukf.x.copy(), self.ukf.P.copy(), self.obs.base_wrist.copy(), list(self._nis), self._bad_run)

    def restore(self, state: object) -> None:
        """Roll back to a :meth:`snapshot`."""
        assert isinstance(state, tuple) and len(state) == 5
        x, P, base, nis, bad = state
        self.ukf.x, self.ukf.P, self.obs.base_wrist = np.asarray(x), np.asarray(P), np.asarray(base)
        self._nis.clear()
        self._nis.extend(nis)
        self._bad_run = int(bad)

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
            nis, fit = self._update(cloud, dt)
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
        self._nis.append(nis)
        if len(self._nis) == self._nis.maxlen and float(np.mean(self._nis)) > self.cfg.nis_threshold:
            if self.reinitialize(cloud, stamp_ns, "divergence"):
                return self._estimate(stamp_ns, False, "reinitialized_divergence", nis, t0)
            return None
        if fit > self.cfg.loss_gate:
            self.inconsistent_frames += 1
            self._bad_run += 1
            if self._bad_run >= self.cfg.loss_frames:
                if self.reinitialize(cloud, stamp_ns, "inconsistent"):
                    return self._estimate(stamp_ns, False, "reinitialized_inconsistent", nis, t0)
                return None
            return self._estimate(stamp_ns, False, f"inconsistent: post-fit residual {fit:.3g} > loss_gate "
                                                   f"{self.cfg.loss_gate:g}", nis, t0, fit)
        self._bad_run = 0
        est = self._estimate(stamp_ns, True, "ok", nis, t0, fit)
        self._good = (self.ukf.x[len(self.layout.globals_):self.layout.k].copy(), est.wrist.copy())
        return est
