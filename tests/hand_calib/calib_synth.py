"""Synthetic calibration data for the hand_calib tests: the simulator's true volume per frame."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hand_msgs_py.profile import HandProfile, builtin_profile

H = 0.002


@dataclass
class Synth:
    """Voxel frames of a calibration motion for a known profile."""

    profile: HandProfile
    motion: object
    frames: list[np.ndarray]


def make_synth(user: str = "user2", fps: float = 6.0, noise: float = 0.0, seed: int = 0, drop: str | None = None
               ) -> Synth:
    """Voxelize the simulator's calibration motion (true volume), optionally with boundary noise.

    ``noise``: per frame, that fraction of the surface voxels is removed and as many empty cells next to the
    surface are filled (a ragged boundary, as silhouette noise gives a visual hull).
    ``drop``: a finger whose bend is removed from the motion (it stays open throughout).
    """
    from hand_msgs_py.skeleton import JOINT_INDEX
    from hand_sim.motions import calibration_motion
    from hand_sim.primitives import voxelize

    prof = builtin_profile(user)
    m = calibration_motion(fps=fps)
    if drop is not None:
        for j in ("mcp_flex", "pip", "dip"):
            m.q[:, JOINT_INDEX[f"{drop}_{j}"]] = 0.0
    rng = np.random.default_rng(seed)
    frames = []
    for q, w in zip(m.q, m.wrist):
        v = voxelize(prof, q, w, H).astype(np.float64)
        if noise > 0:
            v = _boundary_noise(v, noise, rng)
        frames.append(v)
    return Synth(prof, m, frames)


def _boundary_noise(v: np.ndarray, frac: float, rng: np.random.Generator) -> np.ndarray:
    from scipy import ndimage

    idx = np.floor(v / H).astype(np.int64)
    lo = idx.min(axis=0) - 2
    occ = np.zeros(tuple(idx.max(axis=0) - lo + 3), dtype=bool)
    occ[tuple((idx - lo).T)] = True
    shell = occ & ~ndimage.binary_erosion(occ)
    outer = ndimage.binary_dilation(occ) & ~occ
    s_idx, o_idx = np.argwhere(shell), np.argwhere(outer)
    n = int(frac * len(s_idx))
    occ[tuple(s_idx[rng.choice(len(s_idx), n, replace=False)].T)] = False
    occ[tuple(o_idx[rng.choice(len(o_idx), n, replace=False)].T)] = True
    return (np.argwhere(occ) + lo + 0.5) * H
