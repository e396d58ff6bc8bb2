"""The estimator seam: what the tracker node drives, whatever estimates the hand.

An :class:`Estimator` takes one :class:`~hand_msgs_py.voxels.VoxelCloud` per frame and returns an
:class:`Estimate` (or None when the input was ignored or nothing can be estimated yet).  :class:`AdmittingEstimator`
owns the rules every estimator shares, so none writes them again: counting frames, ignoring old or duplicate stamps,
resetting on a jump back (a looping bag), initializing from the first usable cloud and re-initializing after a gap
longer than ``max_dt``.  A subclass supplies only :meth:`AdmittingEstimator.initialize` and
:meth:`AdmittingEstimator.advance`.  The UKF (:class:`hand_ukf.tracker.Tracker`) is the production estimator; the
lab's baselines implement the same protocol.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from hand_msgs_py.voxels import VoxelCloud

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
    q_sigma: F64 = field(repr=False, default_factory=lambda: np.zeros(0))
    """(29,) published std of every joint (rad; 0 for untracked joints); empty when the estimator has none."""
    wrist_sigma: F64 = field(repr=False, default_factory=lambda: np.zeros(0))
    """(6,) published std of the wrist [x y z roll pitch yaw] (m, rad); empty when the estimator has none."""
    fit: float = -1.0
    """Post-fit residual of the estimate against its frame (mean residual^2 / R; -1: none)."""


@dataclass
class Counters:
    """What an estimator has dropped, ignored and reset (for /diagnostics)."""

    frames: int = 0
    updates: int = 0
    predict_only: int = 0
    stale_stamps: int = 0
    points_dropped: int = 0
    bad_inputs: int = 0
    resets: int = 0
    reset_reasons: dict[str, int] = field(default_factory=dict)
    gap_restarts: int = 0
    """Gaps that restarted the filter at its last pose (:meth:`AdmittingEstimator.restart`), not counted as resets."""

    def reset(self, reason: str) -> None:
        """Count one reset for ``reason``."""
        self.resets += 1
        self.reset_reasons[reason] = self.reset_reasons.get(reason, 0) + 1


@dataclass(frozen=True)
class AdmissionRules:
    """The stamp and initialization rules of :class:`AdmittingEstimator` (from the tracker's config)."""

    max_dt: float = 0.5
    """s. A forward gap longer than this restarts (up to ``restart_gap``) or re-initializes the estimate."""
    jump_back: float = 1.0
    """s. A stamp older than the last by more than this resets (a bag looping); older by less is ignored."""
    init_min_voxels: int = 50
    """Voxels a cloud needs to initialize from."""
    restart_gap: float = 0.0
    """s. A gap longer than ``max_dt`` up to this long calls :meth:`AdmittingEstimator.restart` first (0: never)."""


@runtime_checkable
class Estimator(Protocol):
    """What the tracker node needs of an estimator."""

    counters: Counters
    last: Estimate | None

    def step(self, stamp_ns: int, cloud: VoxelCloud) -> Estimate | None:
        """Process one frame; the estimate, or None when the input was ignored or no estimate exists yet."""
        ...

    def reset(self) -> None:
        """Forget the estimate: the next usable cloud initializes again."""
        ...

    def diagnostics(self) -> dict[str, str]:
        """Estimator-specific key/values for /diagnostics (beyond :class:`Counters`)."""
        ...

    def describe(self) -> str:
        """One line for the log: what is estimated, with which sizes."""
        ...


class AdmittingEstimator(ABC):
    """Base of every estimator: input admission and (re)initialization written once."""

    def __init__(self, rules: AdmissionRules) -> None:
        self.rules = rules
        self.counters = Counters()
        self.initialized = False
        self.last_stamp: int | None = None
        self.last: Estimate | None = None

    @abstractmethod
    def initialize(self, cloud: VoxelCloud, stamp_ns: int) -> bool:
        """(Re)initialize the estimate from ``cloud``; False when the cloud cannot initialize."""

    @abstractmethod
    def advance(self, cloud: VoxelCloud, stamp_ns: int, dt: float, t0: float) -> Estimate | None:
        """Move the estimate ``dt`` s forward (0 right after an initialization) and take ``cloud`` into account."""

    def initialized_estimate(self, stamp_ns: int, status: str, t0: float) -> Estimate | None:
        """The estimate to return right after a re-initialization inside :meth:`advance` (None: none)."""
        return None

    def on_reset(self) -> None:  # noqa: B027 - an optional hook, empty by default
        """Hook: forget estimator-specific history (e.g. a divergence window) on :meth:`reset`."""

    def snapshot(self) -> object:
        """Hook: the estimator state that :meth:`restore` rolls back to when a step raises (None: nothing)."""
        return None

    def restore(self, state: object) -> None:  # noqa: B027 - an optional hook, empty by default
        """Hook: roll back to a :meth:`snapshot`."""

    def reset(self) -> None:
        """Forget the estimate: the next usable cloud initializes again."""
        self.initialized = False
        self.last_stamp = None
        self.on_reset()

    def restart(self, cloud: VoxelCloud, stamp_ns: int) -> bool:
        """Hook: restart the estimate at its last state after a gap, without searching ``cloud`` (False: cannot,
        re-initialize instead)."""
        return False

    def reinitialize(self, cloud: VoxelCloud, stamp_ns: int, reason: str) -> bool:
        """Count a reset for ``reason`` and initialize again from ``cloud``."""
        self.counters.reset(reason)
        ok = self.initialize(cloud, stamp_ns)
        self.initialized = ok
        return ok

    def diagnostics(self) -> dict[str, str]:
        """No estimator-specific diagnostics by default."""
        return {}

    def describe(self) -> str:
        """The estimator's class name."""
        return type(self).__name__

    def step(self, stamp_ns: int, cloud: VoxelCloud) -> Estimate | None:
        """Admit one frame by the shared rules, then :meth:`advance` the estimate.

        A step is all or nothing: if anything raises, the admission state and the estimator's own state
        (:meth:`snapshot`) are rolled back before the exception propagates, so a caller that survives the error
        keeps an uncorrupted filter.
        """
        saved = (self.last_stamp, self.initialized, self.snapshot() if self.initialized else None)
        try:
            return self._step(stamp_ns, cloud)
        except BaseException:
            self.last_stamp, self.initialized, state = saved
            if state is not None:
                self.restore(state)
            raise

    def _step(self, stamp_ns: int, cloud: VoxelCloud) -> Estimate | None:
        t0 = time.perf_counter()
        self.counters.frames += 1
        stamp = int(stamp_ns)
        if self.last_stamp is not None and stamp <= self.last_stamp:
            if self.last_stamp - stamp > self.rules.jump_back * 1e9:
                self.counters.reset("time_jump_back")
                self.reset()
            else:
                self.counters.stale_stamps += 1
                return None
        dt = 0.0
        if not self.initialized:
            if len(cloud) < self.rules.init_min_voxels or not self.initialize(cloud, stamp):
                self.last_stamp = stamp if self.last_stamp is None else max(stamp, self.last_stamp)
                return None
            self.initialized = True
        else:
            assert self.last_stamp is not None
            dt = (stamp - self.last_stamp) * 1e-9
            if dt > self.rules.max_dt:
                if dt <= self.rules.restart_gap and self.restart(cloud, stamp):
                    self.counters.gap_restarts += 1
                elif not self.reinitialize(cloud, stamp, "gap"):
                    self.last_stamp = stamp
                    return None
                dt = 0.0
        self.last_stamp = stamp
        est = self.advance(cloud, stamp, dt, t0)
        if est is not None:
            self.last = est
        return est
