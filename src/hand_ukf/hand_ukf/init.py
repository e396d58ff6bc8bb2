"""Automatic initialization from one voxel cloud: wrist position and palm orientation with the fingers open (or
held at given joint angles: re-initializing, the tracker also tries its last consistent joints).

1. PCA of the cloud: for an open hand the major axis runs wrist -> fingertips (wrist +x), the minor axis is the
   palm normal (wrist z), the middle one the palm's breadth (wrist y).
2. The signs are ambiguous: the 4 right-handed sign combinations of (x, y), each also turned about the palm normal by
   -20, 0, +20 deg, give 12 candidate orientations; each is placed so that the model's centroid (open hand) lands on
   the cloud's centroid.
3. Every candidate is scored in both directions: by the observation's own terms
   (:meth:`~hand_ukf.observation.CompositeObservation.fit_cost`: model samples -> distance field, and the
   silhouettes against every capsule when the observation has them) and by a voxel subsample -> nearest capsule,
   all capsules considered; the best one is then refined by a few rounds of a cross-entropy search over the 6 wrist
   parameters (all candidates scored in one batch per round).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from hand_msgs_py.skeleton import N_JOINTS
from hand_msgs_py.transforms import matrix_to_rpy, rot_z
from hand_msgs_py.voxels import VoxelCloud

from .errors import InitializationError
from .model import HandModel, soft_cap
from .observation import CompositeObservation
from .state import StateLayout

F64 = NDArray[np.float64]


CLOSED_DEG = {"mcp_flex": 80.0, "pip": 95.0, "dip": 60.0,
              "thumb_cmc_flex": 30.0, "thumb_mcp_flex": 40.0, "thumb_ip": 30.0}
"""A power-grip fist (degrees; range-of-motion studies of the fist and grips, e.g. Hume et al. 1990, Bain et al.
2015: MCP 80-90, PIP 95-105, DIP 60-70 deg; the thumb folded over the fingers): the closed posture of each digit
that the initialization tries besides the open hand (clipped into the layout's limits)."""


def closed_joints(layout: StateLayout, digits: tuple[str, ...]) -> F64:
    """(len(layout.joints),) joints with the named digits closed as in :data:`CLOSED_DEG` and the others open."""
    out = np.zeros(len(layout.joints))
    for i, name in enumerate(layout.joints):
        digit, _, part = name.partition("_")
        if digit not in digits:
            continue
        deg = CLOSED_DEG.get(name if digit == "thumb" else part, 0.0)
        out[i] = np.clip(np.deg2rad(deg), layout.lower[i], layout.upper[i])
    return out


def pose_costs(obs: CompositeObservation, cloud: VoxelCloud, q: F64, wrists: F64, voxel_cap: float = 0.006,
               seed: int = 0) -> F64:
    """(B,) initialization costs of B full poses (q (B, 29), wrists (B, 6)) on ``cloud``: the observation's own
    fit cost plus the mean squared capped voxel -> nearest capsule distance of a 300-voxel subsample; the
    observation is prepared at the first pose."""
    c = cloud.centres
    rng = np.random.default_rng(seed)
    vox = c[rng.choice(len(c), min(len(c), 300), replace=False)]
    obs.prepare_at(cloud, q[:1], wrists[:1])
    to_caps = obs.model.nearest_capsule_distance(vox, obs.model.poses(q, wrists))
    return np.asarray(obs.fit_cost(q, wrists) + np.mean(soft_cap(to_caps, voxel_cap) ** 2, axis=1), dtype=float)


def _model_centroid(model: HandModel, q: F64 | None = None) -> F64:
    """Volume-weighted centroid of the capsule model in the wrist frame, open (or at the (29,) joints ``q``)."""
    caps = model.caps
    fk = model.kin.fk((np.zeros(N_JOINTS) if q is None else np.asarray(q, dtype=float))[None])
    r, p = fk.link_R[0, caps.link], fk.link_p[0, caps.link]
    mid = np.einsum("sij,sj->si", r, 0.5 * (caps.a + caps.b)) + p
    vol = np.pi * (0.5 * (caps.ra + caps.rb)) ** 2 * np.linalg.norm(caps.b - caps.a, axis=1)
    return (vol[:, None] * mid).sum(0) / vol.sum()


def _poses(layout: StateLayout, wrists: F64, joints: F64 | None = None) -> tuple[F64, F64]:
    """(B, 6) wrist poses with open fingers (or the tracked ``joints`` held) -> ((B, 29) joints, (B, 6) wrists)
    within the layout's limits."""
    s = np.zeros((len(wrists), layout.n))
    s[:, :len(layout.globals_)] = wrists[:, layout.g_idx]
    if joints is not None:
        s[:, len(layout.globals_):layout.k] = joints
    return layout.to_pose(layout.constrain(s))


def initialize(obs: CompositeObservation, cloud: VoxelCloud, min_voxels: int = 200, rounds: int = 4,
               population: int = 48, seed: int = 0, voxel_cap: float = 0.006, joints: F64 | None = None,
               extra: F64 | None = None) -> tuple[F64, float]:
    """Best (6,) wrist pose [x y z roll pitch yaw] for the cloud, with its cost; the filter starts from it.

    The observation is prepared on ``cloud`` (at the first candidate); ``voxel_cap`` is the soft cap of the voxel
    -> capsule distances.  ``joints``: the (len(layout.joints),) tracked joint angles every candidate holds (default:
    the open hand); ``extra``: (E, 6) further wrist candidates (a re-initialization adds the last estimate's)."""
    c = cloud.centres
    if len(c) < min_voxels:
        raise InitializationError(f"cloud has {len(c)} voxels, initialization needs at least {min_voxels}")
    centroid = c.mean(axis=0)
    _, evecs = np.linalg.eigh(np.cov((c - centroid).T))
    e_major, e_mid = evecs[:, 2], evecs[:, 1]
    layout = obs.layout
    full = StateLayout(("wrist_x", "wrist_y", "wrist_z", "wrist_roll", "wrist_pitch", "wrist_yaw"), layout.joints)
    full.set_limits(layout.lower, layout.upper)
    m_c = _model_centroid(obs.model, None if joints is None else _poses(full, np.zeros((1, 6)), joints)[0][0])
    cands = []
    for sx in (1.0, -1.0):
        for sy in (1.0, -1.0):
            x, y = sx * e_major, sy * e_mid
            base = np.stack([x, y, np.cross(x, y)], axis=1)
            for turn in (-20.0, 0.0, 20.0):
                r = base @ rot_z(np.deg2rad(turn))
                cands.append(np.concatenate([centroid - r @ m_c, matrix_to_rpy(r)]))
    wr = np.asarray(cands if extra is None else cands + list(np.atleast_2d(np.asarray(extra, dtype=float))))
    rng = np.random.default_rng(seed)
    vox = c[rng.choice(len(c), min(len(c), 300), replace=False)]

    def cost_of(wrists: F64) -> F64:
        q, w = _poses(full, wrists, joints)
        to_caps = obs.model.nearest_capsule_distance(vox, obs.model.poses(q, w))
        return obs.fit_cost(q, w) + np.mean(soft_cap(to_caps, voxel_cap) ** 2, axis=1)

    obs.prepare_at(cloud, *_poses(full, wr[:1], joints))
    cost = cost_of(wr)
    best = wr[int(np.argmin(cost))]
    best_cost = float(np.min(cost))
    sd = np.array([0.01, 0.01, 0.01, 0.15, 0.15, 0.15])
    for _ in range(rounds):
        pop = best + rng.normal(0.0, 1.0, (population, 6)) * sd
        pop[0] = best
        cost = cost_of(pop)
        elite = pop[np.argsort(cost)[: max(4, population // 8)]]
        if float(np.min(cost)) <= best_cost:
            best, best_cost = pop[int(np.argmin(cost))], float(np.min(cost))
        sd = np.maximum(0.5 * sd + 0.5 * elite.std(axis=0), [0.001] * 3 + [0.01] * 3)
    return best, best_cost
