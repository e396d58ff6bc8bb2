"""Help for writing a robot hand config: the human-to-robot rotation and the scale that best match an open human hand
to the robot's fingertips at one robot pose (joint zero by default).

The rotation R and scale s minimise sum_k || r_k - s R h_k ||^2 over the fingertip vectors h_k (human wrist ->
fingertip, wrist frame, profile forward kinematics at the zero pose) and r_k (robot origin link -> task link, root
frame); the optimal R comes from an SVD (Kabsch), the scale in closed form.  Use the result as ``human_to_robot_rpy``
and the pairs' ``scale``, then check the residual: a large one means the pose or the pairing does not match.  Where
the fit lies within a degree or so of an axis permutation, round it and pass it back as ``rpy`` to fit the scale
alone for it.  ``reach_scale`` bounds the scale from above by the robot's reach: for a robot whose fingers are of
equal length, the least-squares scale puts the human's longer middle fingertip beyond the robot's straight finger.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hand_msgs_py.kinematics import HandKinematics
from hand_msgs_py.profile import HandProfile
from hand_msgs_py.skeleton import KEYPOINT_INDEX, N_JOINTS
from hand_msgs_py.transforms import matrix_to_rpy, rpy_to_matrix

from .errors import ConfigError
from .urdf import KinematicTree, RobotModel

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class FrameFit:
    """The fitted ``human_to_robot_rpy`` (rad), ``scale``, the residual per fingertip (m) and ``reach_scale``."""

    rpy: tuple[float, float, float]
    scale: float
    residual: dict[str, float]
    reach_scale: float = float("inf")
    """The largest scale at which no open-hand human fingertip lies farther from the wrist than the robot's at the
    fitted pose (min over fingertips of robot distance / human distance): above it, an open hand asks for more than
    the robot's straight fingers reach."""


def fit_frame(model: RobotModel, origin: str, tips: Mapping[str, str], profile: HandProfile,
              mirror: bool = False, q_robot: ArrayLike | None = None, rpy: Sequence[float] | None = None
              ) -> FrameFit:
    """Fit rotation and scale from human fingertips (``tips``: human keypoint -> robot link) to the robot's.

    ``origin`` is the robot link matched to the human wrist; ``mirror`` reflects the human hand first (a left robot
    hand); ``q_robot`` is the robot pose that resembles an open hand (default: 0 clamped into the limits); ``rpy``
    fixes the rotation (for example the axis permutation a first fit rounds to), so that only the scale is fitted.
    """
    if len(tips) < 3:
        raise ConfigError("tips", "need at least three fingertips to fix a rotation")
    for k in tips:
        if k not in KEYPOINT_INDEX:
            raise ConfigError("tips", f"'{k}' is not a human keypoint")
    tree = KinematicTree(model)
    q = np.clip(np.zeros(len(tree.actuated)) if q_robot is None else np.asarray(q_robot, dtype=float),
                tree.lower, tree.upper)
    _, pos = tree.fk(q)
    o = pos[0, tree.link_ids([origin])[0]]
    robot = np.array([pos[0, i] - o for i in tree.link_ids(list(tips.values()))])
    kp = HandKinematics(profile).fk(np.zeros((1, N_JOINTS)), None).keypoints[0]
    m = np.diag([1.0, -1.0, 1.0]) if mirror else np.eye(3)
    human = np.array([(kp[KEYPOINT_INDEX[k]] - kp[KEYPOINT_INDEX["wrist"]]) @ m.T for k in tips])
    if rpy is None:
        u, _, vt = np.linalg.svd(human.T @ robot)
        d = float(np.sign(np.linalg.det(vt.T @ u.T)))
        rot = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
        angles = matrix_to_rpy(rot)
    else:
        if len(rpy) != 3 or not np.all(np.isfinite(rpy)):
            raise ConfigError("rpy", f"must be three finite angles, got {rpy!r}")
        angles = np.asarray(rpy, dtype=float)
    rot_back = rpy_to_matrix(angles)
    rotated = human @ rot_back.T
    scale = float(np.sum(robot * rotated) / np.sum(human ** 2))   # least squares for this rotation
    res = robot - scale * rotated
    reach = float(np.min(np.linalg.norm(robot, axis=1) / np.linalg.norm(human, axis=1)))
    return FrameFit((float(angles[0]), float(angles[1]), float(angles[2])), scale,
                    {k: float(np.linalg.norm(r)) for k, r in zip(tips, res)}, reach)
