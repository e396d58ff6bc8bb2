"""State layout: tracked global and local pose parameters, each with velocity and acceleration (thesis Eq. 4.5-4.7).

The state is ``[p, p', p'']`` with ``p`` the k tracked positions (global wrist parameters first, then joint angles),
so the constant-acceleration matrix of Eq. 4.4 is ``[[I, dt I, dt^2/2 I], [0, I, dt I], [0, 0, I]]``.

DOF sets (``dof_set``):

* ``default``: x y z roll pitch yaw + :data:`skeleton.DEFAULT_TRACKED_JOINTS` (16) -> 22 positions, n = 66;
* ``thesis``: roll pitch yaw + :data:`skeleton.THESIS_TRACKED_JOINTS` (12) = the thesis's 15 parameters (n = 45); the
  wrist position is held at its initialized value;
* ``full``: x y z roll pitch yaw + :data:`skeleton.INDEPENDENT_JOINTS` (25) = the 31-DOF model (n = 93).

Untracked joints stay at 0 (open hand); DIPs follow ``dip_coupling`` x PIP of the profile.

Limits: joint angles are clipped to the profile's joint limits on every sigma point and on the estimate.  On a sigma
point only the angle is clipped.  On the estimate (:meth:`StateLayout.stop_at_limits`) a joint at a bound also loses
the velocity and acceleration that point into it (an inelastic stop), while rates pointing away are kept, so it can
leave the bound again.  Without the stop, a joint pegged at a bound builds up an ever larger rate into it (measured:
over 1000 deg/s after 2 s), and the prediction drives it back to the bound every frame: it never reopens.  Roll,
pitch and yaw are wrapped to [-pi, pi) and averaged on the circle.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hand_msgs_py.profile import HandProfile
from hand_msgs_py.skeleton import (
    DEFAULT_TRACKED_JOINTS,
    GLOBAL_NAMES,
    INDEPENDENT_JOINTS,
    JOINT_NAMES,
    THESIS_TRACKED_JOINTS,
    apply_dip_coupling,
    joint_indices,
    limits_arrays,
)

from .errors import DofSetError

F64 = NDArray[np.float64]

DOF_SETS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "default": (GLOBAL_NAMES, DEFAULT_TRACKED_JOINTS),
    "thesis": (GLOBAL_NAMES[3:], THESIS_TRACKED_JOINTS),
    "full": (GLOBAL_NAMES, INDEPENDENT_JOINTS),
}
ROTATION_NAMES = GLOBAL_NAMES[3:]


def resolve_dof_set(spec: str | Sequence[str]) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """A preset name, or a list of global/joint names -> (tracked globals, tracked joints) in canonical order."""
    if isinstance(spec, str):
        if spec not in DOF_SETS:
            raise DofSetError("dof_set", f"unknown DOF set '{spec}'; presets: {', '.join(DOF_SETS)} "
                                         f"(or a list of names)")
        return DOF_SETS[spec]
    names = list(spec)
    unknown = [s for s in names if s not in GLOBAL_NAMES and s not in INDEPENDENT_JOINTS]
    if unknown:
        raise DofSetError("dof_set", f"unknown or coupled names {unknown}; allowed: {', '.join(GLOBAL_NAMES)} and "
                                     f"the independent joints {', '.join(INDEPENDENT_JOINTS)}")
    if not any(s in ROTATION_NAMES for s in names) and not any(s in INDEPENDENT_JOINTS for s in names):
        raise DofSetError("dof_set", "the DOF set must contain at least one rotation or joint")
    return (tuple(g for g in GLOBAL_NAMES if g in names), tuple(j for j in INDEPENDENT_JOINTS if j in names))


@dataclass
class StateLayout:
    """Index bookkeeping between the filter state and (29 joints, 6 wrist) poses."""

    globals_: tuple[str, ...]
    joints: tuple[str, ...]
    lower: F64 = field(init=False)
    upper: F64 = field(init=False)
    dip_coupling: float | None = 2.0 / 3.0

    @classmethod
    def from_profile(cls, spec: str | Sequence[str], profile: HandProfile) -> StateLayout:
        """Layout for a DOF set with the profile's joint limits and DIP coupling."""
        g, j = resolve_dof_set(spec)
        lay = cls(g, j, dip_coupling=profile.dip_coupling)
        lay.set_limits(*limits_arrays(profile.joint_limits, j))
        return lay

    def __post_init__(self) -> None:
        self.k = len(self.globals_) + len(self.joints)
        self.n = 3 * self.k
        self.g_idx = np.array([GLOBAL_NAMES.index(g) for g in self.globals_], dtype=np.intp)
        self.j_idx = joint_indices(self.joints)
        rot = np.array([g in ROTATION_NAMES for g in self.globals_] + [False] * len(self.joints))
        self.wrap_pos = np.flatnonzero(rot)                      # state indices of wrapped angles
        self.wrap_mask = np.zeros(self.n, dtype=bool)
        self.wrap_mask[self.wrap_pos] = True
        self.joint_pos = np.arange(len(self.globals_), self.k)  # state indices of joint angles
        self.set_limits(np.full(len(self.joints), -np.pi), np.full(len(self.joints), np.pi))

    def set_limits(self, lower: ArrayLike, upper: ArrayLike) -> None:
        """Joint limits (radians) for the tracked joints."""
        self.lower = np.asarray(lower, dtype=float)
        self.upper = np.asarray(upper, dtype=float)

    @property
    def names(self) -> tuple[str, ...]:
        """Names of the k tracked positions."""
        return self.globals_ + self.joints

    def constrain(self, s: F64) -> F64:
        """Clip joint angles to their limits and wrap rotations, for (..., n) states (returns a new array)."""
        out = np.array(s, dtype=float, copy=True)
        out[..., self.wrap_pos] = (out[..., self.wrap_pos] + np.pi) % (2.0 * np.pi) - np.pi
        out[..., self.joint_pos] = np.clip(out[..., self.joint_pos], self.lower, self.upper)
        return out

    def stop_at_limits(self, s: F64) -> F64:
        """:meth:`constrain`, then zero the velocity and acceleration of every joint at a bound that point into
        that bound (for estimates, (..., n))."""
        out = self.constrain(s)
        if self.n < 3 * self.k or len(self.joint_pos) == 0:
            return out
        pos = out[..., self.joint_pos]
        at_lo, at_hi = pos <= self.lower, pos >= self.upper
        for part in (1, 2):
            idx = self.joint_pos + part * self.k
            rate = out[..., idx]
            out[..., idx] = np.where((at_lo & (rate < 0)) | (at_hi & (rate > 0)), 0.0, rate)
        return out

    def residual(self, a: F64, b: F64) -> F64:
        """a - b with rotation differences wrapped to [-pi, pi)."""
        d = np.subtract(a, b)
        d[..., self.wrap_pos] = (d[..., self.wrap_pos] + np.pi) % (2.0 * np.pi) - np.pi
        return d

    def mean(self, sigmas: F64, wm: F64) -> F64:
        """Weighted mean with the rotations averaged on the circle (atan2 of weighted sin, cos)."""
        x = wm @ sigmas
        a = sigmas[:, self.wrap_pos]
        x[self.wrap_pos] = np.arctan2(wm @ np.sin(a), wm @ np.cos(a))
        return x

    def to_pose(self, s: ArrayLike, base_wrist: ArrayLike | None = None) -> tuple[F64, F64]:
        """(..., n) states -> ((..., 29) joints with coupled DIPs, (..., 6) wrist [x y z roll pitch yaw])."""
        s = np.asarray(s, dtype=float)
        lead = s.shape[:-1]
        q = np.zeros(lead + (len(JOINT_NAMES),))
        q[..., self.j_idx] = s[..., len(self.globals_):self.k]
        q = apply_dip_coupling(q, self.dip_coupling)
        w = np.zeros(lead + (6,)) if base_wrist is None else np.broadcast_to(
            np.asarray(base_wrist, dtype=float), lead + (6,)).copy()
        w[..., self.g_idx] = s[..., :len(self.globals_)]
        return q, w

    def velocities(self, s: ArrayLike) -> tuple[F64, F64]:
        """(n,) state -> ((29,) joint velocities with coupled DIP rates, (6,) wrist rates; untracked = 0)."""
        s = np.asarray(s, dtype=float)
        return self.to_pose(np.concatenate([s[self.k:2 * self.k], np.zeros(2 * self.k)]), np.zeros(6))

    def from_pose(self, q: ArrayLike, wrist: ArrayLike) -> F64:
        """(29,) joints and (6,) wrist -> (n,) state with zero velocity and acceleration."""
        s = np.zeros(self.n)
        s[:len(self.globals_)] = np.asarray(wrist, dtype=float)[self.g_idx]
        s[len(self.globals_):self.k] = np.asarray(q, dtype=float)[self.j_idx]
        return self.constrain(s)
