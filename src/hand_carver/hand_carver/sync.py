"""Stamp synchronizer: groups one frame per camera into capture sets by header stamp (no DDS, no message_filters).

Modes:

* ``exact``: frames join the set with exactly their stamp.
* ``approximate``: a frame joins the pending set that lacks its camera and whose stamps, with the new one, span at
  most ``slop`` seconds (a spread of exactly ``slop`` still joins); the nearest such set wins.  A set's stamp is its
  oldest member's stamp.

Rules (each counted in :attr:`StampSynchronizer.counts`):

* ``duplicate``: a second frame from one camera with a stamp already pending for it is rejected, never merged;
* ``late``: a frame not newer than the last emitted set is dropped (out-of-order arrivals that are still newer
  join their set normally);
* ``superseded``: emitting a set drops every older pending set (the output's stamps never go backwards);
* ``timeout``: a set still incomplete ``timeout`` seconds (by ``clock``) after its first frame is dropped;
* ``overflow``: more than ``queue_size`` pending sets drops the oldest;
* ``callback_error``: an exception in the per-set callback is caught and counted; later sets still run.

A frame more than ``reset_after`` seconds older than the last emitted set means time jumped back (a bag restarted
or looped): the pending sets are discarded and synchronization starts afresh (counted as ``time_reset``, not as a
drop of that frame).

The clock is injectable so tests (and bag replays, which pass bag time) are deterministic.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from .errors import SyncError, check_config

SYNC_MODES = ("exact", "approximate")
DROP_REASONS = ("duplicate", "late", "superseded", "timeout", "overflow", "callback_error")


@dataclass(frozen=True)
class SyncConfig:
    """How camera frames are grouped into capture sets (the carver's ``sync.*`` parameters)."""

    mode: str = field(default="exact", metadata={"choices": SYNC_MODES})
    """``exact``: frames join a set with exactly their stamp; ``approximate``: within ``slop`` of each other."""
    slop: float = 0.005
    """s. Approximate mode: the largest spread of one set's stamps (a spread of exactly ``slop`` still joins; the
    set's stamp is its oldest frame's). [0, 1]"""
    timeout: float = 1.0
    """s. An incomplete set is dropped this long after its first frame (wall clock live, bag time offline).
    (0, 60]"""
    queue_size: int = 30
    """Most incomplete sets pending at once; the oldest is dropped beyond. [1, 1000]"""

    def __post_init__(self) -> None:
        check_config(self, "sync.")


@dataclass
class _Pending:
    """One capture set being assembled."""

    frames: dict[int, tuple[int, Any]] = field(default_factory=dict)   # camera -> (stamp_ns, item)
    first_arrival: float = 0.0

    @property
    def lo(self) -> int:
        """Earliest stamp (ns) in the set."""
        return min(s for s, _ in self.frames.values())

    @property
    def hi(self) -> int:
        """Latest stamp (ns) in the set."""
        return max(s for s, _ in self.frames.values())


class StampSynchronizer:
    """Assemble capture sets of ``n`` cameras and call ``callback(stamp_ns, items)`` (items in camera order)."""

    def __init__(self, n: int, callback: Callable[[int, list[Any]], None], mode: str = "exact", slop: float = 0.0,
                 timeout: float = 1.0, queue_size: int = 30, clock: Callable[[], float] = time.monotonic,
                 on_drop: Callable[[str, str], None] | None = None, reset_after: float = 1.0) -> None:
        if int(n) != n or n < 1:
            raise SyncError(f"number of cameras must be a positive integer, got {n!r}")
        if mode not in SYNC_MODES:
            raise SyncError(f"sync mode must be one of {SYNC_MODES}, got {mode!r}")
        if not (math.isfinite(slop) and slop >= 0):
            raise SyncError(f"slop must be >= 0 seconds, got {slop!r}")
        if not (math.isfinite(timeout) and timeout > 0):
            raise SyncError(f"timeout must be > 0 seconds, got {timeout!r}")
        if not (math.isfinite(reset_after) and reset_after > 0):
            raise SyncError(f"reset_after must be > 0 seconds, got {reset_after!r}")
        if int(queue_size) != queue_size or queue_size < 1:
            raise SyncError(f"queue_size must be a positive integer, got {queue_size!r}")
        self.n = int(n)
        self.callback = callback
        self.mode = mode
        self.slop_ns = int(round(slop * 1e9)) if mode == "approximate" else 0
        self.timeout = float(timeout)
        self.queue_size = int(queue_size)
        self.clock = clock
        self.on_drop = on_drop
        self.counts: dict[str, int] = dict.fromkeys(DROP_REASONS, 0)
        self.counts.update(frames_in=0, sets_out=0, time_reset=0)
        self.reset_after_ns = int(round(reset_after * 1e9))
        self.last_error: str = ""
        self._pending: list[_Pending] = []
        self._last_emitted: int | None = None

    @classmethod
    def from_config(cls, n: int, callback: Callable[[int, list[Any]], None], config: SyncConfig,
                    clock: Callable[[], float] = time.monotonic,
                    on_drop: Callable[[str, str], None] | None = None) -> StampSynchronizer:
        """A synchronizer of ``n`` cameras with the mode, slop, timeout and queue size of ``config``."""
        return cls(n, callback, config.mode, config.slop, config.timeout, config.queue_size, clock, on_drop)

    @property
    def pending(self) -> int:
        """Number of incomplete sets waiting."""
        return len(self._pending)

    def _drop(self, reason: str, detail: str) -> None:
        self.counts[reason] += 1
        if self.on_drop is not None:
            self.on_drop(reason, detail)

    def add(self, camera: int, stamp_ns: int, item: Any) -> None:
        """Offer one frame of ``camera`` stamped ``stamp_ns``; emits the set it completes, if any."""
        if int(camera) != camera or not 0 <= camera < self.n:
            raise SyncError(f"camera index {camera!r} is outside 0..{self.n - 1}")
        camera, stamp_ns = int(camera), int(stamp_ns)
        self.counts["frames_in"] += 1
        self.poll()
        if self._last_emitted is not None and stamp_ns < self._last_emitted - self.reset_after_ns:
            self.counts["time_reset"] += 1
            if self.on_drop is not None:
                self.on_drop("time_reset", f"cam{camera} stamp {stamp_ns} ns is more than {self.reset_after_ns} ns "
                                           f"before the last set ({self._last_emitted} ns): time jumped back, "
                                           f"discarding {len(self._pending)} pending sets")
            self._pending.clear()
            self._last_emitted = None
        if self._last_emitted is not None and stamp_ns <= self._last_emitted:
            self._drop("late", f"cam{camera} frame at {stamp_ns} ns is not newer than the last set "
                               f"({self._last_emitted} ns)")
            return
        for p in self._pending:
            if camera in p.frames and p.frames[camera][0] == stamp_ns:
                self._drop("duplicate", f"cam{camera} sent a second frame stamped {stamp_ns} ns; kept the first")
                return
        target = self._find_set(camera, stamp_ns)
        if target is None:
            target = _Pending(first_arrival=self.clock())
            self._pending.append(target)
        target.frames[camera] = (stamp_ns, item)
        if len(target.frames) == self.n:
            self._emit(target)
        elif len(self._pending) > self.queue_size:
            oldest = min(self._pending, key=lambda p: p.lo)
            self._pending.remove(oldest)
            self._drop("overflow", f"more than {self.queue_size} pending sets; dropped the set at {oldest.lo} ns")

    def _find_set(self, camera: int, stamp_ns: int) -> _Pending | None:
        """The pending set this frame belongs to, or None for a new one."""
        best, best_d = None, None
        for p in self._pending:
            if self.mode == "exact":
                if p.lo == stamp_ns and camera not in p.frames:
                    return p
                continue
            if camera in p.frames:
                continue
            if max(p.hi, stamp_ns) - min(p.lo, stamp_ns) <= self.slop_ns:
                d = abs(stamp_ns - (p.lo + p.hi) / 2)
                if best_d is None or d < best_d:
                    best, best_d = p, d
        return best

    def _emit(self, done: _Pending) -> None:
        self._pending.remove(done)
        stamp = done.lo
        for p in [p for p in self._pending if p.hi < stamp]:
            self._pending.remove(p)
            self._drop("superseded", f"incomplete set at {p.lo} ns ({len(p.frames)}/{self.n} cameras) is older "
                                     f"than the emitted set at {stamp} ns")
        self._last_emitted = done.hi
        items = [done.frames[c][1] for c in range(self.n)]
        self.counts["sets_out"] += 1
        try:
            self.callback(stamp, items)
        except Exception as exc:  # noqa: BLE001 - one bad set must not stop the stream
            self.last_error = f"{type(exc).__name__}: {exc}"
            self._drop("callback_error", f"processing the set at {stamp} ns failed: {self.last_error}")

    def poll(self) -> None:
        """Drop incomplete sets older than ``timeout`` (call from a timer as well as on every frame)."""
        now = self.clock()
        for p in [p for p in self._pending if now - p.first_arrival > self.timeout]:
            self._pending.remove(p)
            missing = sorted(set(range(self.n)) - set(p.frames))
            self._drop("timeout", f"set at {p.lo} ns still lacks cameras {missing} after {self.timeout} s")

    def flush(self) -> None:
        """Drop every pending set as timed out (end of a bag)."""
        for p in list(self._pending):
            self._pending.remove(p)
            missing = sorted(set(range(self.n)) - set(p.frames))
            self._drop("timeout", f"set at {p.lo} ns incomplete at end of input (lacks cameras {missing})")
