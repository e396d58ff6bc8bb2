"""The safety filter between the solver and the robot: every command it emits is finite, inside the position limits
and within ``v_max * dt`` of the previous command, whatever the input.

States::

    WAITING  -- no valid input yet: emits nothing.
    TRACKING -- fresh valid targets: smoothing (the one-euro filter by default, or a first-order low-pass), clip to
                limits, rate-limit.  The filter acts before the limits, so the command stays inside both.
    HOLDING  -- invalid input (non-finite/incomplete, or a stamp more than ``input_timeout`` in the future) holds
                the last command; stale input (stamp older than
                ``input_timeout``) or tracking lost holds it too ...
    RAMPING  -- ... until stale/lost for ``safe_pose_after``, then the command ramps to the safe pose at
                ``ramp_speed * v_max``.

The first command starts from the robot's measured state when one was given (:meth:`SafetyFilter.set_measured`),
otherwise from the configured safe pose, and moves toward the first target within the rate bound.  Time comes from an
injected clock (seconds), so tests drive it with a simulated one; ``dt`` is the clock time since the previous command,
capped at ``max_dt`` so a pause never licenses a jump, and zero if the clock went backwards (a bag loop); the first
command uses ``first_dt`` (the watchdog period, 1 / ``rate_hz``).

:class:`CommandStamper` gives every command its header stamp: a command answering a fresh valid input carries that
input's stamp (which the filter has checked lies within ``input_timeout`` of the node clock, so frames can be matched
to the commands they produced); a hold, ramp or reject command carries the oldest stamp a fresh input may still have
(node clock - ``input_timeout``, or just after the previous command's stamp when that is later).  Stamps are strictly
increasing within one time base, and no answer is ever renumbered: a hold stamped with the plain clock would be
later than the next answers' capture stamps (they lag the clock by the graph's latency) and push them off their
frames.  An input older than the newest one already taken (out of order) is dropped and counted (``stale_dropped``).
A hold, ramp or reject stamp is never the stamp of an input that was refused, so a command carries an input's stamp
if and only if it answers that input.

Every input that does not get a command with its own stamp is counted once in :attr:`SafetyFilter.held` under the
reason it was held (:data:`HOLD_REASONS`); :attr:`SafetyFilter.last_hold` names the reason for the latest input.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from enum import Enum

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .config import RobotHandConfig
from .errors import ConfigError
from .smoothing import DEFAULT_D_CUTOFF_HZ, OneEuroFilter

F64 = NDArray[np.float64]

#: why an input got no command with its own stamp (:attr:`SafetyFilter.held`): ``late`` -- older than
#: ``input_timeout`` by the clock when it arrived; ``tracking_lost`` -- the tracker reported tracking_ok false;
#: ``invalid`` -- incomplete, non-finite, outside the hand model's limits, unreadable, or the solver failed;
#: ``stamp_ahead`` -- stamped more than ``input_timeout`` after the clock (a clock mismatch); ``out_of_order`` -- older
#: than the newest input already taken (``stale_dropped``)
HOLD_REASONS = ("late", "tracking_lost", "invalid", "stamp_ahead", "out_of_order")


class State(str, Enum):
    """Filter state (see the module docstring)."""

    WAITING = "waiting"
    TRACKING = "tracking"
    HOLDING = "holding"
    RAMPING = "ramping"


class SafetyFilter:
    """Limits, rate bound, low-pass, hold and ramp-to-safe-pose for one robot hand; ``clock()`` returns seconds."""

    def __init__(self, lower: ArrayLike, upper: ArrayLike, v_max: ArrayLike, safe_pose: ArrayLike,
                 clock: Callable[[], float], input_timeout: float = 0.25, safe_pose_after: float = 1.0,
                 lowpass_cutoff_hz: float = 0.0, ramp_speed: float = 0.25, max_dt: float = 0.1,
                 first_dt: float = 0.02, filter_min_cutoff_hz: float = 0.0, filter_beta: float = 0.0,
                 filter_d_cutoff_hz: float = DEFAULT_D_CUTOFF_HZ) -> None:
        self.lower = np.asarray(lower, dtype=float).copy()
        self.upper = np.asarray(upper, dtype=float).copy()
        self.v_max = np.asarray(v_max, dtype=float).copy()
        n = self.lower.size
        for name, arr in (("upper", self.upper), ("v_max", self.v_max)):
            if arr.shape != (n,):
                raise ConfigError(name, f"expected {n} values, got shape {arr.shape}")
        finite = np.all(np.isfinite(self.lower)) and np.all(np.isfinite(self.upper))
        if not (finite and np.all(self.lower <= self.upper)):
            raise ConfigError("limits", "position limits must be finite with lower <= upper")
        if not (np.all(np.isfinite(self.v_max)) and np.all(self.v_max > 0)):
            raise ConfigError("v_max", f"velocity limits must be finite and > 0, got {self.v_max}")
        safe = np.asarray(safe_pose, dtype=float)
        if safe.shape != (n,) or not np.all(np.isfinite(safe)):
            raise ConfigError("safe_pose", f"expected {n} finite values, got {safe}")
        self.safe_pose = np.clip(safe, self.lower, self.upper)
        for name, v in (("input_timeout", input_timeout), ("max_dt", max_dt), ("first_dt", first_dt)):
            if not (math.isfinite(v) and v > 0):
                raise ConfigError(name, f"must be > 0, got {v}")
        if not (math.isfinite(safe_pose_after) and safe_pose_after >= 0):
            raise ConfigError("safe_pose_after", f"must be >= 0, got {safe_pose_after}")
        if not (math.isfinite(lowpass_cutoff_hz) and lowpass_cutoff_hz >= 0):
            raise ConfigError("lowpass_cutoff_hz", f"must be >= 0, got {lowpass_cutoff_hz}")
        if not (0 < ramp_speed <= 1):
            raise ConfigError("ramp_speed", f"must be in (0, 1], got {ramp_speed}")
        self.clock = clock
        self.input_timeout = float(input_timeout)
        self.safe_pose_after = float(safe_pose_after)
        self.cutoff = float(lowpass_cutoff_hz)
        #: the one-euro filter on the targets (None when off, or when the low-pass replaces it)
        self.euro: OneEuroFilter | None = None
        if filter_min_cutoff_hz > 0 and self.cutoff <= 0:
            self.euro = OneEuroFilter(filter_min_cutoff_hz, filter_beta, filter_d_cutoff_hz)
        self.ramp_speed = float(ramp_speed)
        self.max_dt = float(max_dt)
        self.first_dt = min(float(first_dt), self.max_dt)
        self.state = State.WAITING
        self.last: F64 | None = None
        self.t_last = 0.0
        self.measured: F64 | None = None
        self._lp: F64 | None = None
        self._euro_on = False
        self._last_stamp: float | None = None
        self._tracking_ok = True
        self._lost_since: float | None = None
        self.counts = {"valid": 0, "invalid": 0, "stale": 0, "stale_dropped": 0, "commands": 0}
        #: inputs held (given no command with their own stamp), per reason in :data:`HOLD_REASONS`
        self.held = dict.fromkeys(HOLD_REASONS, 0)
        #: the reason the latest input was held, or None when it was answered
        self.last_hold: str | None = None

    @classmethod
    def from_config(cls, cfg: RobotHandConfig, clock: Callable[[], float]) -> SafetyFilter:
        """A filter with the limits, velocity bounds, safe pose and timing of a robot config."""
        s = cfg.safety
        return cls(cfg.lower, cfg.upper, cfg.v_max, cfg.safe_pose, clock, s.input_timeout, s.safe_pose_after,
                   s.lowpass_cutoff_hz, s.ramp_speed, s.max_dt, 1.0 / s.rate_hz, s.filter_min_cutoff_hz,
                   s.filter_beta, s.filter_d_cutoff_hz)

    # -- inputs --------------------------------------------------------------------------------------------
    def set_measured(self, q: ArrayLike) -> bool:
        """Record the robot's measured joint state (used only for the first command); False if unusable."""
        m = np.asarray(q, dtype=float)
        if m.shape != self.lower.shape or not np.all(np.isfinite(m)):
            return False
        self.measured = np.clip(m, self.lower, self.upper)
        return True

    @property
    def tracking_ok(self) -> bool:
        """The tracker's last reported status (True until it reports otherwise)."""
        return self._tracking_ok

    def set_tracking_ok(self, ok: bool) -> None:
        """The tracker's own status: False (lost) makes every input stale until it reports True again."""
        ok = bool(ok)
        if not ok and self._tracking_ok:
            self._lost_since = self.clock()
        if ok:
            self._lost_since = None
        self._tracking_ok = ok

    def _stale_since(self, now: float) -> float | None:
        """Clock time from which the input counts as stale/lost (None while it is fresh)."""
        since = []
        if self._last_stamp is not None and now - self._last_stamp > self.input_timeout:
            since.append(self._last_stamp + self.input_timeout)
        if not self._tracking_ok and self._lost_since is not None:
            since.append(self._lost_since)
        return min(since) if since else None

    # -- core ----------------------------------------------------------------------------------------------
    def _dt(self, now: float) -> float:
        if self.last is None:
            return self.first_dt
        dt = now - self.t_last
        return 0.0 if dt < 0 or not math.isfinite(dt) else min(dt, self.max_dt)

    def _move(self, goal: F64, now: float, speed: float = 1.0) -> F64:
        """One rate-limited, limit-clipped step from the last command (or the start pose) toward ``goal``."""
        dt = self._dt(now)
        start = self.last if self.last is not None else (self.measured if self.measured is not None
                                                         else self.safe_pose)
        bound = speed * self.v_max * dt
        cmd = np.clip(start + np.clip(np.clip(goal, self.lower, self.upper) - start, -bound, bound),
                      self.lower, self.upper)
        self.last = cmd
        self.t_last = now
        self.counts["commands"] += 1
        return cmd.copy()

    def _hold_or_ramp(self, now: float, since: float) -> F64:
        assert self.last is not None
        self._lp = None
        self._euro_on = False
        if now - since >= self.safe_pose_after:
            self.state = State.RAMPING
            return self._move(self.safe_pose, now, self.ramp_speed)
        self.state = State.HOLDING
        return self._move(self.last, now)

    def update(self, target: ArrayLike | None, stamp: float | None = None) -> F64 | None:
        """One input: a target joint vector (None/non-finite/wrong size = invalid) with its header stamp (s).

        Returns the command to send, or None before the first valid input and for an input older than the newest
        one taken (out of order, by less than ``input_timeout``: counted in ``stale_dropped``, never commanded).
        """
        now = self.clock()
        tgt = None if target is None else np.asarray(target, dtype=float)
        valid = tgt is not None and tgt.shape == self.lower.shape and bool(np.all(np.isfinite(tgt)))
        # a stamp further in the future than input_timeout is a clock mismatch: trusting it would never go stale
        stamp_ok = stamp is not None and math.isfinite(stamp) and stamp - now <= self.input_timeout
        self.last_hold = None
        if not valid or not stamp_ok:
            self.counts["invalid"] += 1
            self._hold("invalid" if not valid or stamp is None or not math.isfinite(stamp) else "stamp_ahead")
            if self.last is None:
                return None
            since = self._stale_since(now)
            if since is not None:
                return self._hold_or_ramp(now, since)
            self.state = State.HOLDING
            return self._move(self.last, now)
        assert tgt is not None and stamp is not None
        if self._last_stamp is not None and self._last_stamp - self.input_timeout <= stamp < self._last_stamp:
            self.counts["stale_dropped"] += 1      # an older frame after a newer one: commanding it would step back
            self._hold("out_of_order")
            return None
        self._last_stamp = float(stamp)            # newest stamp; a step back beyond input_timeout is a bag loop
        late = now - stamp > self.input_timeout
        if late or not self._tracking_ok:
            self.counts["stale"] += 1
            self._hold("late" if late else "tracking_lost")
            if self.last is None:
                return None
            since = self._stale_since(now)
            return self._hold_or_ramp(now, since if since is not None else now)
        self.counts["valid"] += 1
        goal = np.clip(tgt, self.lower, self.upper)
        if self.cutoff > 0:
            dt = self._dt(now)
            if self._lp is None:
                self._lp = self.last.copy() if self.last is not None else (
                    self.measured.copy() if self.measured is not None else self.safe_pose.copy())
            alpha = 1.0 - math.exp(-2.0 * math.pi * self.cutoff * dt)
            self._lp = self._lp + alpha * (goal - self._lp)
            goal = self._lp
        elif self.euro is not None:
            dt = self._dt(now)
            if not self._euro_on:
                start = self.last if self.last is not None else (
                    self.measured if self.measured is not None else self.safe_pose)
                self.euro.reset(start)
                self._euro_on = True
            goal = self.euro.step(goal, dt)
        self.state = State.TRACKING
        return self._move(goal, now)

    def _hold(self, reason: str) -> None:
        """Count the current input as held for ``reason`` (one of :data:`HOLD_REASONS`)."""
        self.held[reason] += 1
        self.last_hold = reason

    def tick(self) -> F64 | None:
        """Watchdog call (at ``rate_hz``): while input is stale or lost, return the hold/ramp command; else None."""
        if self.last is None:
            return None
        now = self.clock()
        since = self._stale_since(now)
        if since is None:
            return None
        self.counts["stale"] += 1
        return self._hold_or_ramp(now, since)


class CommandStamper:
    """Header stamps (ns) for commands: strictly increasing, within ``tolerance_ns`` of the node clock, never a
    rejected input's stamp.

    :meth:`stamp` takes the node clock ``now_ns`` and, for a command that answers a fresh valid input, that input's
    stamp ``answered_ns``; it echoes the input stamp when it lies within ``tolerance_ns`` of the clock.  Any other
    command (hold, ramp, reject, or an answer whose stamp is too far off) is stamped ``now_ns - tolerance_ns``, the
    oldest stamp a fresh input may still carry, so a later answer is never earlier than it.  A stamp not after the
    previous one becomes previous + 1 ns (an answer renumbered so is counted in ``bumped``; with inputs in order
    that does not happen).  A clock that goes backwards by more than ``tolerance_ns`` (a bag loop or restarted
    simulation under ``use_sim_time``) starts a new time base (counted in ``resets``) instead of stamping from the
    old one forever.  A stamp passed to :meth:`refuse` (an input that was held) is never given to a command that does
    not answer it: with a sim clock ticking at 100 Hz and inputs at 30 Hz, ``now_ns - tolerance_ns`` can equal a
    held input's stamp exactly, and that hold would then look like the input's answer.
    """

    #: how many refused stamps are remembered (the newest; older ones lie before every later command's stamp)
    MAX_REFUSED = 256

    def __init__(self, tolerance_ns: int) -> None:
        if tolerance_ns < 0:
            raise ConfigError("tolerance_ns", f"must be >= 0, got {tolerance_ns}")
        self.tolerance_ns = int(tolerance_ns)
        self.last_ns: int | None = None
        self._last_now: int | None = None
        self.bumped = 0
        self.resets = 0
        self._refused: set[int] = set()

    def refuse(self, input_ns: int) -> None:
        """An input with stamp ``input_ns`` got no command of its own: no later command carries that stamp."""
        self._refused.add(int(input_ns))
        if len(self._refused) > self.MAX_REFUSED:
            self._refused.discard(min(self._refused))

    def stamp(self, now_ns: int, answered_ns: int | None = None) -> int:
        """The stamp for a command sent now (see the class docstring)."""
        now_ns = int(now_ns)
        if self._last_now is not None and now_ns < self._last_now - self.tolerance_ns:
            self.last_ns = None
            self.resets += 1
        self._last_now = now_ns
        answer = answered_ns is not None and abs(int(answered_ns) - now_ns) <= self.tolerance_ns
        out = int(answered_ns) if answer and answered_ns is not None else now_ns - self.tolerance_ns
        if self.last_ns is not None and out <= self.last_ns:
            out = self.last_ns + 1
            self.bumped += int(answer)
        if not answer:
            while out in self._refused:
                out += 1
        self._refused = {r for r in self._refused if r > out} if self._refused else self._refused
        self.last_ns = out
        return out
