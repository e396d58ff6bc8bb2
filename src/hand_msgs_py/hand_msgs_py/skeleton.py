r"""The hand skeleton: joint names, DOF layout, sign conventions and anatomical joint limits, defined once.

Wrist frame ``hand_wrist`` (right hand, REP 103 body convention)::

                 +x (toward the fingertips)
                  ^
       thumb  \   |   index middle ring pinky
               \  |     |     |     |    |
        +y <----- o (wrist)                 +z points out of the back of the hand (dorsal);
                                            the palm faces -z.

Zero pose: palm flat, fingers extended along +x, thumb in the palm plane pointing forward-left.

Each finger (index, middle, ring, pinky) is the chain of thesis Table 3.1 with the second CMC axis the thesis's text
counts::

    CMC: cmc_abd (about the dorsal z axis, zero-length; the extra axis, sitting at the CMC origin before theta1)
         cmc_flex (theta1, about the local y axis)  -- metacarpal, length l1 (CM-MCP)
    MCP: mcp_abd (theta2, about local z)  mcp_flex (theta3, about local y)  -- proximal phalanx, l2 (MCP-PIP)
    PIP: pip (theta4, about y)  -- middle phalanx, l3 (PIP-DIP)
    DIP: dip (theta5, about y)  -- distal phalanx, l4 (DIP-tip)

The thumb: cmc_abd, cmc_flex -- metacarpal; mcp_abd, mcp_flex -- proximal; ip -- distal.

Signs: flexion toward the palm is positive (a positive rotation about the link's +y axis turns +x toward -z);
abduction toward the thumb side (+y) is positive.  The DIP is coupled, theta_DIP = 2/3 theta_PIP, unless uncoupled.

Limits follow Lin, Wu & Huang, "Modeling the constraints of human hand motion" (HUMO 2000): MCP flexion 0..90 deg,
PIP 0..110 deg, DIP 0..90 deg, MCP abduction -15..15 deg; MCP hyperextension to -20 deg (Kapandji, The Physiology of the
Joints, vol. 1) so the open hand is not pinned at a bound; CMC ranges of the four fingers after Kapandji (index/middle
nearly rigid, ring and pinky up to 10 and 20 deg); thumb ranges after Cobos et al. (2008) and Kapandji.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

FINGERS: tuple[str, ...] = ("index", "middle", "ring", "pinky")
THUMB = "thumb"
DIGITS: tuple[str, ...] = FINGERS + (THUMB,)

FINGER_JOINTS: tuple[str, ...] = ("cmc_flex", "cmc_abd", "mcp_flex", "mcp_abd", "pip", "dip")
THUMB_JOINTS: tuple[str, ...] = ("cmc_flex", "cmc_abd", "mcp_flex", "mcp_abd", "ip")

JOINT_NAMES: tuple[str, ...] = tuple(f"{f}_{j}" for f in FINGERS for j in FINGER_JOINTS) + tuple(
    f"{THUMB}_{j}" for j in THUMB_JOINTS)
"""The 29 named local joints, in the order of every joint vector in this project."""

JOINT_INDEX: dict[str, int] = {n: i for i, n in enumerate(JOINT_NAMES)}
N_JOINTS = len(JOINT_NAMES)

DIP_JOINTS: tuple[str, ...] = tuple(f"{f}_dip" for f in FINGERS)
PIP_OF_DIP: dict[str, str] = {f"{f}_dip": f"{f}_pip" for f in FINGERS}
DIP_COUPLING = 2.0 / 3.0

INDEPENDENT_JOINTS: tuple[str, ...] = tuple(n for n in JOINT_NAMES if n not in DIP_JOINTS)
"""The 25 local DOF of the 31-DOF model (the DIPs follow their PIPs)."""

GLOBAL_NAMES: tuple[str, ...] = ("wrist_x", "wrist_y", "wrist_z", "wrist_roll", "wrist_pitch", "wrist_yaw")

DEFAULT_TRACKED_JOINTS: tuple[str, ...] = tuple(
    f"{f}_{j}" for f in FINGERS for j in ("mcp_flex", "mcp_abd", "pip")) + (
    "thumb_cmc_flex", "thumb_cmc_abd", "thumb_mcp_flex", "thumb_ip")
"""The tracker's default 16 local angles."""

THESIS_TRACKED_JOINTS: tuple[str, ...] = tuple(f"{f}_{j}" for f in FINGERS for j in ("mcp_flex", "mcp_abd", "pip"))
"""The thesis's 12 local angles (with roll, pitch, yaw: its 15 parameters)."""

LINK_NAMES: tuple[str, ...] = ("palm",) + tuple(
    f"{f}_{seg}" for f in FINGERS for seg in ("metacarpal", "proximal", "middle", "distal")) + tuple(
    f"{THUMB}_{seg}" for seg in ("metacarpal", "proximal", "distal"))
"""20 rigid links.  A link frame has its origin at the link's proximal joint and +x along the bone."""

LINK_INDEX: dict[str, int] = {n: i for i, n in enumerate(LINK_NAMES)}

FINGER_SEGMENTS: tuple[str, ...] = ("metacarpal", "proximal", "middle", "distal")
THUMB_SEGMENTS: tuple[str, ...] = ("metacarpal", "proximal", "distal")

KEYPOINT_NAMES: tuple[str, ...] = ("wrist",) + tuple(
    f"{f}_{k}" for f in FINGERS for k in ("cmc", "mcp", "pip", "dip", "tip")) + tuple(
    f"{THUMB}_{k}" for k in ("cmc", "mcp", "ip", "tip"))
"""25 keypoints: the wrist, every joint centre and every fingertip."""

KEYPOINT_INDEX: dict[str, int] = {n: i for i, n in enumerate(KEYPOINT_NAMES)}
FINGERTIPS: tuple[str, ...] = tuple(f"{d}_tip" for d in DIGITS)

_DEG = np.pi / 180.0
_FINGER_LIMITS_DEG: dict[str, tuple[float, float]] = {
    "mcp_flex": (-20.0, 90.0),
    "mcp_abd": (-15.0, 15.0),
    "pip": (0.0, 110.0),
    "dip": (0.0, 90.0),
}
_CMC_LIMITS_DEG: dict[str, dict[str, tuple[float, float]]] = {
    "index": {"cmc_flex": (0.0, 5.0), "cmc_abd": (-3.0, 3.0)},
    "middle": {"cmc_flex": (0.0, 5.0), "cmc_abd": (-3.0, 3.0)},
    "ring": {"cmc_flex": (0.0, 10.0), "cmc_abd": (-5.0, 5.0)},
    "pinky": {"cmc_flex": (0.0, 20.0), "cmc_abd": (-8.0, 8.0)},
}
_THUMB_LIMITS_DEG: dict[str, tuple[float, float]] = {
    "cmc_flex": (-20.0, 55.0),
    "cmc_abd": (-20.0, 45.0),
    "mcp_flex": (-10.0, 60.0),
    "mcp_abd": (-10.0, 10.0),
    "ip": (-15.0, 80.0),
}


def default_joint_limits() -> dict[str, tuple[float, float]]:
    """Anatomical limits (radians) for every named joint, from the references in the module docstring."""
    out: dict[str, tuple[float, float]] = {}
    for f in FINGERS:
        for j in FINGER_JOINTS:
            lo, hi = _CMC_LIMITS_DEG[f][j] if j.startswith("cmc") else _FINGER_LIMITS_DEG[j]
            out[f"{f}_{j}"] = (lo * _DEG, hi * _DEG)
    for j in THUMB_JOINTS:
        lo, hi = _THUMB_LIMITS_DEG[j]
        out[f"{THUMB}_{j}"] = (lo * _DEG, hi * _DEG)
    return out


def limits_arrays(limits: Mapping[str, tuple[float, float]], names: Sequence[str] = JOINT_NAMES
                  ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(lower, upper) arrays for ``names`` from a limits mapping."""
    lo = np.array([limits[n][0] for n in names], dtype=float)
    hi = np.array([limits[n][1] for n in names], dtype=float)
    return lo, hi


def joint_indices(names: Iterable[str]) -> NDArray[np.intp]:
    """Indices of ``names`` in :data:`JOINT_NAMES`; ``KeyError`` names an unknown joint."""
    out = []
    for n in names:
        if n not in JOINT_INDEX:
            raise KeyError(f"unknown joint '{n}'; known joints: {', '.join(JOINT_NAMES)}")
        out.append(JOINT_INDEX[n])
    return np.asarray(out, dtype=np.intp)


_DIP_IDX = joint_indices(DIP_JOINTS)
_PIP_IDX = joint_indices([PIP_OF_DIP[d] for d in DIP_JOINTS])


def apply_dip_coupling(q: ArrayLike, ratio: float | None = DIP_COUPLING) -> NDArray[np.float64]:
    """Return (..., 29) joint vectors with every DIP set to ``ratio`` x its PIP (``ratio=None`` leaves them)."""
    out = np.array(q, dtype=float, copy=True)
    if ratio is not None:
        out[..., _DIP_IDX] = ratio * out[..., _PIP_IDX]
    return out


def expand_joints(values: ArrayLike, names: Sequence[str], base: ArrayLike | None = None,
                  dip_ratio: float | None = DIP_COUPLING) -> NDArray[np.float64]:
    """Scatter (..., k) values for joints ``names`` into full (..., 29) vectors (others from ``base`` or 0).

    Unless ``names`` include a DIP joint, each DIP then follows its PIP by ``dip_ratio`` (None: no coupling).
    """
    v = np.asarray(values, dtype=float)
    full = np.zeros(v.shape[:-1] + (N_JOINTS,)) if base is None else np.broadcast_to(
        np.asarray(base, dtype=float), v.shape[:-1] + (N_JOINTS,)).copy()
    full[..., joint_indices(names)] = v
    uncoupled_dips = [d for d in DIP_JOINTS if d in names]
    if dip_ratio is not None and not uncoupled_dips:
        full = apply_dip_coupling(full, dip_ratio)
    return full
