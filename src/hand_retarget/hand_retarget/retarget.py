"""The ROS-free retargeting pipeline: named human joints -> solver -> safety filter -> robot command.

The node and the benchmark both drive this class; tests drive it with a simulated clock.  Joints are matched by
name, never by order: an input that lacks a joint the solver needs, carries a non-finite value for one, or a value
outside the hand model's joint limits by more than :data:`INPUT_MARGIN_RAD` (a finite but absurd angle such as
1e308 is a broken sender, not a pose), is invalid and holds the last command.

Every command gets a header stamp from :class:`~hand_retarget.safety.CommandStamper` (:attr:`Retargeter.stamp_ns`):
the node clock, or the answered input's stamp when the command answers a fresh valid input; strictly increasing.  A
held input's stamp is handed to the stamper as refused, so no hold is ever stamped like the input it held; the
reason an input was held is counted in ``filter.held`` (:data:`~hand_retarget.safety.HOLD_REASONS`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hand_msgs_py.profile import HandProfile
from hand_msgs_py.skeleton import JOINT_INDEX, JOINT_NAMES, N_JOINTS, default_joint_limits, limits_arrays

from .config import RobotHandConfig
from .errors import RetargetError
from .safety import CommandStamper, SafetyFilter
from .solvers import JointMapSolver, VectorSolver, make_solver, required_human_joints

F64 = NDArray[np.float64]

#: how far (rad) a human joint angle may lie outside the hand model's limits before the input is refused
INPUT_MARGIN_RAD = 0.5


def human_limits(profile: HandProfile | None = None) -> tuple[F64, F64]:
    """(lower, upper) over every skeleton joint: the anatomical defaults, widened to the profile's limits if given."""
    lo, hi = limits_arrays(default_joint_limits(), JOINT_NAMES)
    if profile is not None:
        plo, phi = limits_arrays(profile.joint_limits, JOINT_NAMES)
        lo, hi = np.minimum(lo, plo), np.maximum(hi, phi)
    return lo, hi


class Retargeter:
    """Solver plus safety filter for one robot hand and one mode."""

    def __init__(self, cfg: RobotHandConfig, clock: Callable[[], float], mode: str | None = None,
                 profile: HandProfile | None = None, backend: str = "lm",
                 clock_ns: Callable[[], int] | None = None) -> None:
        self.cfg = cfg
        self.mode = mode or cfg.mode
        if self.mode == "vector" and profile is None:
            raise RetargetError("vector mode needs a human profile")
        self.solver: JointMapSolver | VectorSolver = make_solver(cfg, profile, self.mode, backend)
        self.required = tuple(required_human_joints(self.solver))
        self._req_idx = np.array([JOINT_INDEX[n] for n in self.required], dtype=np.intp)
        self.filter = SafetyFilter.from_config(cfg, clock)
        self._clock_ns = clock_ns if clock_ns is not None else (lambda: int(round(clock() * 1e9)))
        self.stamper = CommandStamper(int(round(cfg.safety.input_timeout * 1e9)))
        #: header stamp (ns) of the last command returned by process/reject/tick
        self.stamp_ns: int | None = None
        self.joints = cfg.joints
        self.last_error = ""
        self.last_target: F64 | None = None
        self._lo, self._hi = human_limits(profile)

    def set_profile(self, profile: HandProfile) -> None:
        """Replace the human profile (vector mode); joint_map mode ignores it."""
        if isinstance(self.solver, VectorSolver):
            self.solver.set_profile(profile)
            self._lo, self._hi = human_limits(profile)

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
        r = self._req_idx
        out_of = np.flatnonzero((q[r] < self._lo[r] - INPUT_MARGIN_RAD) | (q[r] > self._hi[r] + INPUT_MARGIN_RAD))
        if out_of.size:
            i = int(r[out_of[0]])
            self.last_error = (f"input joint {JOINT_NAMES[i]} = {q[i]:.3g} rad is outside the hand model's limits "
                               f"[{self._lo[i]:.2f}, {self._hi[i]:.2f}] by more than {INPUT_MARGIN_RAD} rad"
                               + (f" ({out_of.size} joints)" if out_of.size > 1 else ""))
            return None
        out = np.zeros(N_JOINTS)
        out[self._req_idx] = q[self._req_idx]     # joints the solver does not read cannot leak NaN into it
        return out

    def robot_vector(self, names: Sequence[str], positions: ArrayLike) -> F64 | None:
        """Named robot joint positions -> (n,) in the model's actuated order, or None if any is missing/non-finite."""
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

    def _stamped(self, cmd: F64 | None, answered_ns: int | None = None) -> F64 | None:
        """Give ``cmd`` its header stamp (:attr:`stamp_ns`); None passes through."""
        if cmd is not None:
            self.stamp_ns = self.stamper.stamp(self._clock_ns(), answered_ns)
        return cmd

    def process(self, names: Sequence[str], positions: ArrayLike, stamp: float | None,
                stamp_ns: int | None = None) -> F64 | None:
        """One human JointState (names, positions, header stamp in s; exact ns if known) -> the command, or None.

        The command's header stamp is then :attr:`stamp_ns`: the input's stamp when the input was accepted (fresh
        and valid), else the node clock; a rejected input's stamp is never echoed.
        """
        try:
            qh = self.human_vector(names, positions)
        except (TypeError, ValueError) as exc:
            self.last_error = f"input rejected: {exc}"
            qh = None
        tgt = None if qh is None else self.target(qh)
        self.last_target = tgt
        cmd = self.filter.update(tgt, stamp)
        own = self._input_ns(stamp, stamp_ns)
        answered = None
        if self.filter.last_hold is None:
            answered = own
        elif own is not None:
            self.stamper.refuse(own)
        return self._stamped(cmd, answered)

    def reject(self, stamp: float | None = None, stamp_ns: int | None = None) -> F64 | None:
        """An input that could not even be read: the hold command (stamped from the node clock), or None."""
        self.last_target = None
        cmd = self.filter.update(None, stamp)
        own = self._input_ns(stamp, stamp_ns)
        if own is not None:
            self.stamper.refuse(own)
        return self._stamped(cmd)

    @staticmethod
    def _input_ns(stamp: float | None, stamp_ns: int | None) -> int | None:
        """An input's stamp in ns (exact when known), or None when it has no usable one."""
        if stamp_ns is not None:
            return int(stamp_ns)
        return int(round(stamp * 1e9)) if stamp is not None and np.isfinite(stamp) else None

    def set_measured(self, names: Sequence[str], positions: ArrayLike) -> bool:
        """The robot's measured state (first command starts there); False if it lacks a joint or is non-finite."""
        q = self.robot_vector(names, positions)
        return False if q is None else self.filter.set_measured(q)

    def tick(self) -> F64 | None:
        """Watchdog: hold/ramp command (stamped from the node clock) while the input is stale or lost, else None."""
        return self._stamped(self.filter.tick())
