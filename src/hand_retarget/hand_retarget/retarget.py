"""The ROS-free retargeting pipeline: named human joints -> solver -> safety filter -> robot command.

The node and the benchmark both drive this class; tests drive it with a simulated clock.  Joints are matched by
name, never by order: an input that lacks a joint the solver needs, or carries a non-finite value for one, is
invalid and holds the last command.
"""

from __future__ import annotations

from typing import Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hand_msgs_py.profile import HandProfile
from hand_msgs_py.skeleton import JOINT_INDEX, N_JOINTS

from .config import RobotHandConfig
from .errors import RetargetError
from .safety import SafetyFilter
from .solvers import JointMapSolver, VectorSolver, make_solver, required_human_joints

F64 = NDArray[np.float64]


class Retargeter:
    """Solver plus safety filter for one robot hand and one mode."""

    def __init__(self, cfg: RobotHandConfig, clock: Callable[[], float], mode: str | None = None,
                 profile: HandProfile | None = None, backend: str = "lm") -> None:
        self.cfg = cfg
        self.mode = mode or cfg.mode
        if self.mode == "vector" and profile is None:
            raise RetargetError("vector mode needs a human profile")
        self.solver: JointMapSolver | VectorSolver = make_solver(cfg, profile, self.mode, backend)
        self.required = tuple(required_human_joints(self.solver))
        self._req_idx = np.array([JOINT_INDEX[n] for n in self.required], dtype=np.intp)
        self.filter = SafetyFilter.from_config(cfg, clock)
        self.joints = cfg.joints
        self.last_error = ""
        self.last_target: F64 | None = None

    def set_profile(self, profile: HandProfile) -> None:
        """Replace the human profile (vector mode); joint_map mode ignores it."""
        if isinstance(self.solver, VectorSolver):
            self.solver.set_profile(profile)

    def human_vector(self, names: Sequence[str], positions: ArrayLike) -> F64 | None:
        """Named positions -> a (29,) human joint vector, or None when a required joint is missing/non-finite."""
        pos = np.asarray(positions, dtype=float).ravel()
        names = list(names)
        if pos.size != len(names):
            self.last_error = f"{len(names)} names but {pos.size} positions"
            return None
        q = np.zeros(N_JOINTS)
        have = np.zeros(N_JOINTS, dtype=bool)
        for n, v in zip(names, pos):
            i = JOINT_INDEX.get(n)
            if i is not None:
                if have[i]:
                    self.last_error = f"joint '{n}' appears twice"
                    return None
                q[i] = v
                have[i] = True
        missing = [self.required[k] for k in np.flatnonzero(~have[self._req_idx])]
        if missing:
            self.last_error = f"input lacks joints {missing[:5]}{'...' if len(missing) > 5 else ''}"
            return None
        if not np.all(np.isfinite(q[self._req_idx])):
            self.last_error = "input has non-finite joint positions"
            return None
        out = np.zeros(N_JOINTS)
        out[self._req_idx] = q[self._req_idx]     # joints the solver does not read cannot leak NaN into it
        return out

    def robot_vector(self, names: Sequence[str], positions: ArrayLike) -> F64 | None:
        """Named robot joint positions -> (n,) in URDF actuated order, or None if any is missing/non-finite."""
        pos = np.asarray(positions, dtype=float).ravel()
        if pos.size != len(names):
            return None
        idx = {n: i for i, n in enumerate(names)}
        if any(n not in idx for n in self.joints):
            return None
        q = pos[[idx[n] for n in self.joints]]
        return q if np.all(np.isfinite(q)) else None

    def target(self, q_human: F64) -> F64 | None:
        """Run the solver; None (and ``last_error``) if it fails or returns non-finite values."""
        try:
            q = self.solver.solve(q_human)
        except (RetargetError, ValueError, np.linalg.LinAlgError) as exc:
            self.last_error = f"solver failed: {exc}"
            return None
        if not np.all(np.isfinite(q)):
            self.last_error = "solver returned non-finite joints"
            if isinstance(self.solver, VectorSolver):
                self.solver.reset()
            return None
        return q

    def process(self, names: Sequence[str], positions: ArrayLike, stamp: float | None) -> F64 | None:
        """One human JointState (names, positions, header stamp in s) -> the command to send, or None."""
        qh = self.human_vector(names, positions)
        tgt = None if qh is None else self.target(qh)
        self.last_target = tgt
        return self.filter.update(tgt, stamp)

    def set_measured(self, names: Sequence[str], positions: ArrayLike) -> bool:
        """The robot's measured state (first command starts there); False if it lacks a joint or is non-finite."""
        q = self.robot_vector(names, positions)
        return False if q is None else self.filter.set_measured(q)

    def tick(self) -> F64 | None:
        """Watchdog: hold/ramp command while the input is stale or lost, else None."""
        return self.filter.tick()
