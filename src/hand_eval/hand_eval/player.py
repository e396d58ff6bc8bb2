"""ROS-free timing core of the bag player: frame grouping, real-time/rate schedule, lock-step gate, loop, offset.

The core publishes through callables, so a test can drive it with a fake clock and record what it would publish.
Messages stay CDR bytes end to end (rclpy publishes raw bytes), so replay does not pay for deserialization.

Timing modes:

* rate ``r``: a message logged ``dt`` after the first played one goes out ``dt / r`` wall seconds after the start.
* lock-step: a *set* (every trigger message -- by default every image -- with one capture stamp) is sent only
  when the graph acknowledged the previous set (an output message whose header stamp equals that set's stamp),
  or after ``lockstep_timeout_s``; timeouts are counted.  Non-trigger messages go out as soon as they are reached.
  ``lockstep_window`` > 1 allows that many unanswered sets in flight (pipelining across the graph's processes).

``/clock`` carries the log time of the message being published (and, with a rate, ticks at ``clock_hz`` while
waiting), so nodes with ``use_sim_time`` follow the bag; within one pass it never goes back.  Looping replays the
bag again with its own stamps (the clock jumps back, as with ``ros2 bag play --loop``), or, with ``restamp_loops``,
with every later pass shifted forward by the passes before it (log times, /clock and the header stamps of
:data:`HEADER_TYPES`), so a long real-rate run sees time go forward and every set keeps a stamp of its own.  A start
offset skips the first seconds, but the last message of each latched topic before the offset is still published,
so late joiners get camera info and static transforms.  A duration stops each pass that many bag seconds after its
first played message.

Live stamps (``live_stamps``): every frame's header stamps become the wall clock at the moment it is sent (one
stamp for all images of a set), as a live camera stamps its frames, so a graph without ``use_sim_time`` runs on
the bag exactly as on cameras (no /clock needed); every pass of a loop gets new stamps.

A stall (``pause_at_s``, ``pause_s``): at that bag time of the first pass the player stops publishing for
``pause_s`` wall seconds (``/clock`` keeps ticking), then sends everything that became due at once -- a burst of
sets with old stamps, as from a camera driver that hung -- and goes on at its rate.
"""

from __future__ import annotations

import struct
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field

from .errors import PlayerError

IMAGE_MSGTYPE = "sensor_msgs/msg/Image"
NS = 1_000_000_000
#: message types whose first field is a std_msgs/Header (their stamps move with ``restamp_loops``/``live_stamps``)
HEADER_TYPES = frozenset({IMAGE_MSGTYPE, "sensor_msgs/msg/CameraInfo", "sensor_msgs/msg/JointState",
                          "sensor_msgs/msg/PointCloud2", "sensor_msgs/msg/CompressedImage",
                          "geometry_msgs/msg/TransformStamped", "geometry_msgs/msg/PoseStamped"})


def header_stamp_ns(data: bytes | memoryview) -> int | None:
    """Header stamp (ns) of a CDR-serialized message whose first field is ``std_msgs/Header``; None if too short.

    CDR: 4-byte encapsulation (byte 1 = 1 for little endian), then ``int32 sec``, ``uint32 nanosec``.
    """
    if len(data) < 12:
        return None
    fmt = "<iI" if data[1] == 1 else ">iI"
    sec, nsec = struct.unpack_from(fmt, data, 4)
    return int(sec) * NS + int(nsec)


def restamp(data: bytes, offset_ns: int) -> bytes:
    """A copy of a CDR-serialized message with a leading ``std_msgs/Header`` whose stamp is ``offset_ns`` later."""
    stamp = header_stamp_ns(data)
    if stamp is None or offset_ns == 0:
        return data
    out = bytearray(data)
    sec, nsec = divmod(stamp + int(offset_ns), NS)
    struct.pack_into("<iI" if out[1] == 1 else ">iI", out, 4, sec, nsec)
    return bytes(out)


@dataclass(frozen=True)
class PlayerConfig:
    """Validated player options (see module doc for their meaning)."""

    rate: float = 1.0
    lockstep: bool = False
    loop: bool = False
    start_offset_s: float = 0.0
    clock: bool = True
    clock_hz: float = 100.0
    lockstep_timeout_s: float = 2.0
    lockstep_warmup_s: float = 15.0
    max_loops: int | None = None
    duration_s: float | None = None
    lockstep_window: int = 1
    restamp_loops: bool = False
    live_stamps: bool = False
    pause_at_s: float | None = None
    pause_s: float = 0.0

    def __post_init__(self) -> None:
        if not (self.rate > 0.0) or self.rate != self.rate or self.rate == float("inf"):
            raise PlayerError(f"rate must be a finite number > 0, got {self.rate}")
        if self.start_offset_s < 0:
            raise PlayerError(f"start offset must be >= 0 s, got {self.start_offset_s}")
        if not (self.clock_hz > 0):
            raise PlayerError(f"clock rate must be > 0 Hz, got {self.clock_hz}")
        if not (self.lockstep_timeout_s > 0):
            raise PlayerError(f"lock-step timeout must be > 0 s, got {self.lockstep_timeout_s}")
        if not (self.lockstep_warmup_s >= 0):
            raise PlayerError(f"lock-step warm-up must be >= 0 s, got {self.lockstep_warmup_s}")
        if self.lockstep_window < 1:
            raise PlayerError(f"lock-step window must be >= 1 set, got {self.lockstep_window}")
        if self.duration_s is not None and not (self.duration_s > 0):
            raise PlayerError(f"duration must be > 0 s, got {self.duration_s}")
        if self.max_loops is not None and self.max_loops < 1:
            raise PlayerError(f"max_loops must be >= 1, got {self.max_loops}")
        if self.pause_at_s is not None and not (self.pause_at_s >= 0):
            raise PlayerError(f"pause time must be >= 0 s, got {self.pause_at_s}")
        if not (self.pause_s >= 0):
            raise PlayerError(f"pause length must be >= 0 s, got {self.pause_s}")
        if self.live_stamps and self.lockstep:
            raise PlayerError("live stamps (wall-clock header stamps) are for a replay at a rate, not lock-step")


@dataclass
class Frame:
    """Messages that go out together: one log time, or one capture stamp of the trigger topics."""

    t_ns: int
    items: list[tuple[str, str, bytes]]
    stamp_ns: int | None = None  # capture stamp when the frame is a trigger set

    @property
    def is_set(self) -> bool:
        """True when the frame holds trigger messages (lock-step waits on it)."""
        return self.stamp_ns is not None


def group_frames(messages: Iterable[tuple[str, str, int, bytes]],
                 is_trigger: Callable[[str, str], bool]) -> Iterator[Frame]:
    """Group ``(topic, msgtype, t_ns, data)`` in log-time order into frames.

    Consecutive messages with one log time form a frame; a trigger message whose header stamp differs from the
    current set's stamp starts a new set (so 8 camera images with one stamp form one set even if their log times
    differ), and a non-trigger message with a new log time closes the current frame.
    """
    cur: Frame | None = None
    last_t = 0
    for topic, msgtype, t, data in messages:
        trig = is_trigger(topic, msgtype)
        stamp = (header_stamp_ns(data) or t) if trig else None
        if cur is not None:
            if trig and cur.is_set:
                same = stamp == cur.stamp_ns
            else:
                same = t == last_t
                if same and trig:
                    cur.stamp_ns = stamp
            if same:
                cur.items.append((topic, msgtype, data))
                last_t = t
                continue
            yield cur
        cur = Frame(t, [(topic, msgtype, data)], stamp)
        last_t = t
    if cur is not None:
        yield cur


class LockstepGate:
    """Lets a set go out only while fewer than ``window`` sent sets are unanswered.

    A set is answered by an output with exactly its stamp from every one of ``sources`` (e.g. the tracker's joint
    states and the retargeter's command); one unanswered for ``timeout_s`` is dropped from the window and counted
    as a timeout.  Until the first set is answered the graph is still warming up (the tracker initializes on its
    first cloud), so sets sent before then get ``max(timeout_s, warmup_s)``.  ``window=1`` is strict lock-step;
    a larger window lets the graph's stages work on consecutive sets at once (pipelining) while still never running
    ahead of it by more than ``window`` sets.
    """

    def __init__(self, timeout_s: float, now: Callable[[], float] = time.monotonic,
                 sources: Sequence[str] = ("ack",), window: int = 1, warmup_s: float = 0.0) -> None:
        if window < 1:
            raise PlayerError(f"lock-step window must be >= 1, got {window}")
        self.timeout_s = timeout_s
        self.warmup_s = warmup_s
        self.window = int(window)
        self._now = now
        self._cond = threading.Condition()
        self.sources = frozenset(sources)
        self._pending: dict[int, tuple[float, set[str]]] = {}
        self.acked = 0
        self.timeouts = 0
        self.timed_out_stamps: list[int] = []
        self.ack_latency_s: list[float] = []

    def sent(self, stamp_ns: int) -> None:
        """Record that the set with ``stamp_ns`` went out."""
        with self._cond:
            self._pending[stamp_ns] = (self._now(), set())

    def ack(self, stamp_ns: int, source: str = "ack") -> None:
        """An output with header stamp ``stamp_ns`` arrived from ``source`` (called from a subscription callback)."""
        with self._cond:
            hit = self._pending.get(stamp_ns)
            if hit is None:
                return
            hit[1].add(source)
            if self.sources <= hit[1]:
                del self._pending[stamp_ns]
                self.acked += 1
                self.ack_latency_s.append(self._now() - hit[0])
                self._cond.notify_all()

    def _limit(self) -> float:
        return self.timeout_s if self.acked else max(self.timeout_s, self.warmup_s)

    def _expire(self) -> bool:
        now = self._now()
        old = sorted(s for s, (t, _) in self._pending.items() if now - t >= self._limit())
        for s in old:
            del self._pending[s]
            self.timeouts += 1
            self.timed_out_stamps.append(s)
        return bool(old)

    def wait(self, stop: threading.Event | None = None, poll_s: float = 0.05, drain: bool = False,
             tick: Callable[[], None] | None = None) -> bool:
        """Block until there is room for one more set (``drain``: until none is pending) or ``stop`` is set.

        ``tick`` is called every ``poll_s`` while waiting (the player re-publishes /clock, so a node that joined
        late still gets the current time).  Returns False when a pending set timed out meanwhile (counted), else True.
        """
        limit = 1 if drain else self.window
        ok = True
        with self._cond:
            while len(self._pending) >= limit:
                if self._expire():
                    ok = False
                    continue
                if stop is not None and stop.is_set():
                    return ok
                oldest = min(t for t, _ in self._pending.values())
                self._cond.wait(max(0.0, min(oldest + self._limit() - self._now(), poll_s)))
                if tick is not None:
                    tick()
            return ok


@dataclass
class PlayStats:
    """What a run published."""

    frames: int = 0
    messages: int = 0
    sets: int = 0
    loops: int = 0
    acked: int = 0
    timeouts: int = 0
    wall_s: float = 0.0
    sent_wall: dict[int, float] = field(default_factory=dict)  # set stamp -> wall time it went out (last loop)

    @property
    def sets_per_s(self) -> float:
        """Sets sent per wall second."""
        return self.sets / self.wall_s if self.wall_s > 0 else 0.0


class PlayerCore:
    """Plays frames from ``source()`` (called once per loop) through ``publish(topic, data)`` and ``clock(t_ns)``."""

    def __init__(self, source: Callable[[], Iterable[Frame]], cfg: PlayerConfig,
                 publish: Callable[[str, bytes], None], clock: Callable[[int], None] | None = None,
                 latched: Sequence[str] = (), now: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] | None = None,
                 progress: Callable[[Frame], None] | None = None, ack_sources: Sequence[str] = ("ack",)) -> None:
        self.source = source
        self.cfg = cfg
        self.publish = publish
        self.clock = clock if cfg.clock else None
        self.latched = frozenset(latched)
        self.now = now
        self._sleep = sleep
        self.progress = progress
        self.gate = LockstepGate(cfg.lockstep_timeout_s, now, ack_sources, cfg.lockstep_window, cfg.lockstep_warmup_s)
        self.stats = PlayStats()
        self._clock_ns: int | None = None
        self._offset_ns = 0                 # restamp_loops: shift of the current pass
        self._paused = False
        self._last_live: int | None = None

    def _wait_until(self, wall_t: float, stop: threading.Event, bag_t0: int, wall0: float) -> None:
        """Sleep until ``wall_t``, ticking /clock at clock_hz with the bag time that corresponds to now."""
        period = 1.0 / self.cfg.clock_hz
        while True:
            left = wall_t - self.now()
            if left <= 0 or stop.is_set():
                return
            step = min(left, period)
            if self._sleep is not None:
                self._sleep(step)
            else:
                stop.wait(step)
            if self.clock is not None and self.now() < wall_t:
                self._publish_clock(bag_t0 + int((self.now() - wall0) * self.cfg.rate * NS))

    def _publish_clock(self, t_ns: int) -> None:
        """Publish ``t_ns`` (bag time of this pass, before the loop shift) on /clock; never back within a pass."""
        t = t_ns + self._offset_ns
        if self._clock_ns is not None and t < self._clock_ns:
            t = self._clock_ns
        self._clock_ns = t
        if self.clock is not None:
            self.clock(t)

    def _tick_clock(self) -> None:
        """Re-publish the current bag time on /clock (lock-step waits do not advance it)."""
        if self.clock is not None and self._clock_ns is not None:
            self.clock(self._clock_ns)

    def _emit(self, frame: Frame) -> None:
        self._publish_clock(frame.t_ns)
        off = self._offset_ns
        if self.cfg.live_stamps:
            off = time.time_ns() - frame.t_ns
            if self._last_live is not None and frame.t_ns + off <= self._last_live:
                off = self._last_live + 1 - frame.t_ns          # never the same stamp twice
            self._last_live = frame.t_ns + off
        for topic, msgtype, data in frame.items:
            self.publish(topic, restamp(data, off) if off and msgtype in HEADER_TYPES else data)
        self.stats.frames += 1
        self.stats.messages += len(frame.items)
        if frame.is_set and frame.stamp_ns is not None:
            self.stats.sets += 1
            self.stats.sent_wall[frame.stamp_ns + off] = time.time()
        if self.progress is not None:
            self.progress(frame)

    def run(self, stop: threading.Event | None = None) -> PlayStats:
        """Play until the bag ends (or forever with ``loop``, up to ``max_loops``) or ``stop`` is set."""
        stop = stop or threading.Event()
        start_wall = self.now()
        loops = 0
        while not stop.is_set():
            span = self._play_once(stop)
            loops += 1
            if self.cfg.restamp_loops:
                self._offset_ns += span
            else:
                self._clock_ns = None                 # the next pass starts the bag's time again
            self.stats.loops = loops
            if not self.cfg.loop or (self.cfg.max_loops is not None and loops >= self.cfg.max_loops):
                break
        if self.cfg.lockstep:
            self.gate.wait(stop, drain=True, tick=self._tick_clock)
        self.stats.acked = self.gate.acked
        self.stats.timeouts = self.gate.timeouts
        self.stats.wall_s = self.now() - start_wall
        return self.stats

    def _play_once(self, stop: threading.Event) -> int:
        """One pass over the bag; returns its span in ns (first to last played frame, plus one set period)."""
        offset_ns = int(round(self.cfg.start_offset_s * NS))
        first_t: int | None = None
        held: dict[str, Frame] = {}  # latched messages before the offset
        bag_t0: int | None = None
        wall0 = 0.0
        any_played = False
        last_t = 0
        set_stamps: list[int] = []
        for frame in self.source():
            if stop.is_set():
                break
            if first_t is None:
                first_t = frame.t_ns
            if frame.t_ns < first_t + offset_ns:
                for topic, msgtype, data in frame.items:
                    if topic in self.latched:
                        held[topic] = Frame(frame.t_ns, [(topic, msgtype, data)])
                continue
            if bag_t0 is None:
                bag_t0, wall0 = frame.t_ns, self.now()
                for f in held.values():
                    self._emit(f)
            if self.cfg.duration_s is not None and frame.t_ns - bag_t0 > self.cfg.duration_s * NS:
                break
            any_played = True
            if (self.cfg.pause_at_s is not None and not self._paused
                    and frame.t_ns - bag_t0 >= self.cfg.pause_at_s * NS):
                self._paused = True                  # a stall: what falls due meanwhile goes out at once after it
                self._wait_until(self.now() + self.cfg.pause_s, stop, bag_t0, wall0)
            if self.cfg.lockstep:
                if frame.is_set:
                    self.gate.wait(stop, tick=self._tick_clock)
            else:
                self._wait_until(wall0 + (frame.t_ns - bag_t0) / NS / self.cfg.rate, stop, bag_t0, wall0)
                if stop.is_set():
                    break
            if self.cfg.lockstep and frame.is_set and frame.stamp_ns is not None:
                self.gate.sent(frame.stamp_ns + self._offset_ns)
            self._emit(frame)
            last_t = frame.t_ns
            if frame.is_set and frame.stamp_ns is not None:
                set_stamps.append(frame.stamp_ns)
        if first_t is not None and not any_played and not stop.is_set():
            raise PlayerError(f"start offset {self.cfg.start_offset_s} s is beyond the end of the bag")
        period = (set_stamps[-1] - set_stamps[0]) // (len(set_stamps) - 1) if len(set_stamps) > 1 else NS // 30
        return (last_t - bag_t0 + period) if bag_t0 is not None else 0
