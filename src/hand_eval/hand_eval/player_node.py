"""``player``: publish a rosbag2 bag's topics over DDS (original timing, rate factor, or lock-step), with /clock.

    player BAG [--rate R | --lockstep [--ack-topic T]] [--loop [--restamp-loops]] [--start-offset S]
               [--topics T ...] [--exclude T ...] [--no-clock] [--wait-subscribers N] [--skip-corrupt]
               [--pause-at S --pause S] [--ros-args ...]

Topics whose type has no rclpy package here (``tf2_msgs/msg/TFMessage``: no tf2 wheels) are skipped with a
warning.  Latched topics (transient-local in the bag's offered QoS, or ``--latched``) are published
transient-local.  Everything else is reliable, keep-last 10, which matches reliable and best-effort subscribers.

A corrupt bag (checksum or CRC mismatch, truncated file) is refused with one ``player: error:`` line and exit 4.
``--skip-corrupt`` plays what is intact instead: each corrupt MCAP chunk is left out and named (file, chunk,
log-time range) on stderr, and the summary counts them.  Damage that cannot be located to a chunk is still refused.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

import rclpy
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription

from hand_msgs_py.bagio import BagReader, rclpy_class
from hand_msgs_py.errors import BagError

from .errors import CorruptBagError, HandEvalError, PlayerError
from .launcher import apply_dds_profile
from .player import IMAGE_MSGTYPE, NS, Frame, PlayerConfig, PlayerCore, PlayStats, group_frames, header_stamp_ns

LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
STREAM_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
#: lock-step acks and latency probes: reliable, so a loaded machine cannot lose an answer (a lost ack timed a set out
#: in lock-step although the graph had answered it)
ACK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)
CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE)


def open_bag(path: str | Path, skip_corrupt: bool = False,
             log: Callable[[str], None] | None = None) -> BagReader:
    """Open and validate a bag; every corruption becomes :class:`CorruptBagError` with BagReader's message.

    With ``skip_corrupt`` corrupt chunks are left out instead, each reported through ``log`` as it is found.
    """
    say = log or (lambda m: None)
    reader = BagReader(path, skip_corrupt=skip_corrupt,
                       on_skip=lambda prob: say(f"skipping corrupt data: {prob}"))
    try:
        reader.open()
    except BagError as exc:
        raise CorruptBagError(str(exc)) from None
    return reader


class BagPlayer:
    """A player node over one bag: publishers per topic, /clock, an ack subscription for lock-step."""

    def __init__(self, bag: str | Path, cfg: PlayerConfig, topics: Sequence[str] | None = None,
                 exclude: Sequence[str] = (), trigger_types: Sequence[str] = (IMAGE_MSGTYPE,),
                 ack_topic: str | None = None, ack_type: str | None = None, latched: Sequence[str] = (),
                 extra_acks: Sequence[tuple[str, str]] = (),
                 probes: Sequence[tuple[str, str]] = (), node_name: str = "player", context: Context | None = None,
                 progress: Callable[[Frame], None] | None = None, log: Callable[[str], None] | None = None,
                 skip_corrupt: bool = False) -> None:
        self.cfg = cfg
        self.bag_path = Path(bag)
        self._log = log or (lambda m: print(f"[player] {m}", file=sys.stderr, flush=True))
        self.reader = open_bag(bag, skip_corrupt, self._log)
        bag_topics = self.reader.topics
        wanted = list(bag_topics) if topics is None else list(topics)
        missing = [t for t in wanted if t not in bag_topics]
        if missing:
            self.reader.close()
            raise PlayerError(f"bag {bag} has no topic(s) {missing}; it has {sorted(bag_topics)}")
        wanted = [t for t in wanted if t not in set(exclude)]
        self.skipped = {t: bag_topics[t] for t in wanted if rclpy_class(bag_topics[t]) is None}
        for t, ty in self.skipped.items():
            self._log(f"skipping {t}: no rclpy message package for {ty} in this environment")
        self.topics = {t: bag_topics[t] for t in wanted if t not in self.skipped}
        if not self.topics:
            self.reader.close()
            raise PlayerError(f"nothing to publish from {bag}")
        self.latched = set(latched) | (set(self.reader.latched_topics) & set(self.topics))
        self.trigger_types = frozenset(trigger_types)
        self.triggers = [t for t, ty in self.topics.items() if ty in self.trigger_types]
        if cfg.lockstep and not self.triggers:
            self.reader.close()
            raise PlayerError(f"lock-step needs trigger topics of type {sorted(self.trigger_types)}; bag has none")
        counts = self.reader.message_counts
        self.total_sets = counts[self.triggers[0]] if self.triggers else 0
        self.node = Node(node_name, context=context)
        self.pubs = {t: self.node.create_publisher(rclpy_class(ty), t,
                                                   LATCHED_QOS if t in self.latched else STREAM_QOS)
                     for t, ty in self.topics.items()}
        from rosgraph_msgs.msg import Clock

        self._clock_cls = Clock
        self.clock_pub = self.node.create_publisher(Clock, "/clock", CLOCK_QOS) if cfg.clock else None
        acks: list[tuple[str, str]] = []
        if ack_topic:
            acks.append((ack_topic, ack_type or ""))
        acks += list(extra_acks)
        self.core = PlayerCore(self._frames, cfg, self._publish, self._clock if cfg.clock else None,
                               latched=sorted(self.latched), progress=progress,
                               ack_sources=[t for t, _ in acks] or ("ack",))
        self.ack_sub = None
        self.ack_subs = []
        if cfg.lockstep:
            if not acks or not all(ty for _, ty in acks):
                raise PlayerError("lock-step needs --ack-topic and its type (an output with the input's stamp)")
            for topic, ty in acks:
                cls = rclpy_class(ty)
                if cls is None:
                    raise PlayerError(f"ack type {ty} has no rclpy message package")
                self.ack_subs.append(self.node.create_subscription(cls, topic, self._on_ack(topic), ACK_QOS,
                                                                   raw=True))
            self.ack_sub = self.ack_subs[0]
        #: topic -> capture stamp -> wall times (s) of every output with that stamp (latency probes)
        self.arrivals: dict[str, dict[int, list[float]]] = {}
        #: topic -> the probe's subscription (its matched publishers tell when the graph's output can be observed)
        self.probe_subs: dict[str, Subscription] = {}
        for topic, ty in probes:
            cls = rclpy_class(ty)
            if cls is None:
                raise PlayerError(f"probe type {ty} has no rclpy message package")
            self.arrivals[topic] = {}
            self.probe_subs[topic] = self.node.create_subscription(cls, topic, self._probe(topic), ACK_QOS, raw=True)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self._spin_thread = threading.Thread(target=self._spin, daemon=True)
        self._spin_thread.start()

    def _spin(self) -> None:
        try:
            self.executor.spin()
        except (ExternalShutdownException, rclpy.executors.ShutdownException):
            pass
        except Exception:  # noqa: BLE001 - executor torn down under us at shutdown
            pass

    def _frames(self) -> Iterable[Frame]:
        trig = self.trigger_types
        try:
            yield from group_frames(self.reader.raw_messages(list(self.topics)), lambda _t, ty: ty in trig)
        except BagError as exc:
            raise CorruptBagError(str(exc)) from None

    def _publish(self, topic: str, data: bytes) -> None:
        self.pubs[topic].publish(data)

    def _clock(self, t_ns: int) -> None:
        msg = self._clock_cls()
        msg.clock.sec, msg.clock.nanosec = divmod(int(t_ns), NS)
        assert self.clock_pub is not None
        self.clock_pub.publish(msg)

    def _probe(self, topic: str) -> Callable[[bytes], None]:
        seen = self.arrivals[topic]

        def cb(data: bytes) -> None:
            now = time.time()
            stamp = header_stamp_ns(data)
            if stamp is not None:
                seen.setdefault(stamp, []).append(now)
        return cb

    def _on_ack(self, topic: str) -> Callable[[bytes], None]:
        def cb(data: bytes) -> None:
            stamp = header_stamp_ns(data)
            if stamp is not None:
                self.core.gate.ack(stamp, topic)
        return cb

    def wait_for_graph(self, min_trigger_subs: int = 1, ack_publishers: int = 1, timeout_s: float = 30.0,
                       extra: Callable[[], bool] | None = None) -> None:
        """Block until each trigger topic has ``min_trigger_subs`` subscribers (and the ack topic a publisher)."""
        end = time.monotonic() + timeout_s
        while True:
            subs = {t: self.pubs[t].get_subscription_count() for t in self.triggers}
            ok = all(n >= min_trigger_subs for n in subs.values())
            acks = min((a.get_publisher_count() for a in self.ack_subs), default=ack_publishers)
            ok = ok and acks >= ack_publishers and (extra is None or extra())
            if ok:
                return
            if time.monotonic() > end:
                raise PlayerError(f"graph not ready after {timeout_s:.0f} s: subscribers per trigger topic {subs} "
                                  f"(need {min_trigger_subs}), ack publishers {acks} (need {ack_publishers})")
            time.sleep(0.05)

    def play(self, stop: threading.Event | None = None) -> PlayStats:
        """Run the core until the bag (or loop count) ends or ``stop`` is set."""
        return self.core.run(stop)

    def close(self) -> None:
        """Stop spinning, destroy the node, close the bag."""
        self.executor.shutdown(timeout_sec=1.0)
        self._spin_thread.join(timeout=2.0)
        self.node.destroy_node()
        self.reader.close()


def build_parser() -> argparse.ArgumentParser:
    """Arguments of the ``player`` console script."""
    p = argparse.ArgumentParser(prog="player", description=__doc__.split("\n\n")[0])
    p.add_argument("bag", type=Path)
    p.add_argument("--rate", type=float, default=1.0, help="rate factor (2 = twice as fast; default 1)")
    p.add_argument("--lockstep", action="store_true", help="send the next set when the graph answered the last one")
    p.add_argument("--ack-topic", default="/robot_hand/joint_commands",
                   help="lock-step: output topic whose header stamp acknowledges a set")
    p.add_argument("--ack-type", default="sensor_msgs/msg/JointState", help="lock-step: type of --ack-topic")
    p.add_argument("--also-ack", nargs="+", default=[], metavar="TOPIC:TYPE",
                   help="lock-step: these outputs must answer the set too (e.g. /hand/joint_states:"
                        "sensor_msgs/msg/JointState)")
    p.add_argument("--lockstep-timeout", type=float, default=2.0, help="lock-step: seconds before a set counts lost")
    p.add_argument("--lockstep-warmup", type=float, default=15.0,
                   help="lock-step: seconds sets may take until the graph first answers (tracker initialization)")
    p.add_argument("--lockstep-window", type=int, default=1,
                   help="lock-step: sets allowed in flight unanswered (1 = strict; more pipelines the graph)")
    p.add_argument("--loop", action="store_true", help="replay forever (or --max-loops times)")
    p.add_argument("--restamp-loops", action="store_true",
                   help="with --loop: shift each later pass's times and header stamps forward, so time never jumps "
                        "back and every set keeps a stamp of its own")
    p.add_argument("--live-stamps", action="store_true",
                   help="stamp every frame with the wall clock when it is sent (no /clock needed): the graph runs on "
                        "the bag as on live cameras")
    p.add_argument("--pause-at", type=float, default=None, metavar="S",
                   help="a stall: at bag time S stop publishing for --pause seconds, then send what fell due at once")
    p.add_argument("--pause", type=float, default=0.0, metavar="S", help="length of the --pause-at stall")
    p.add_argument("--max-loops", type=int, default=None)
    p.add_argument("--start-offset", type=float, default=0.0, help="skip the first S seconds of the bag")
    p.add_argument("--duration", type=float, default=None, help="play only S seconds (from the offset)")
    p.add_argument("--topics", nargs="+", default=None, help="only these topics")
    p.add_argument("--exclude", nargs="+", default=[], help="not these topics")
    p.add_argument("--latched", nargs="+", default=[], help="also publish these topics transient-local")
    p.add_argument("--no-clock", action="store_true", help="do not publish /clock")
    p.add_argument("--clock-hz", type=float, default=100.0)
    p.add_argument("--wait-subscribers", type=int, default=0,
                   help="wait until every image topic has N subscribers before playing (default: do not wait)")
    p.add_argument("--wait-timeout", type=float, default=30.0)
    p.add_argument("--skip-corrupt", action="store_true",
                   help="leave out corrupt MCAP chunks (each named on stderr) instead of refusing the bag")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``player``."""
    args_all = list(sys.argv if argv is None else ["player", *argv])
    args = build_parser().parse_args(rclpy.utilities.remove_ros_args(args_all)[1:])
    try:
        cfg = PlayerConfig(rate=args.rate, lockstep=args.lockstep, loop=args.loop, start_offset_s=args.start_offset,
                           clock=not args.no_clock, clock_hz=args.clock_hz, lockstep_timeout_s=args.lockstep_timeout,
                           lockstep_warmup_s=args.lockstep_warmup, max_loops=args.max_loops, duration_s=args.duration,
                           lockstep_window=args.lockstep_window, restamp_loops=args.restamp_loops,
                           live_stamps=args.live_stamps, pause_at_s=args.pause_at, pause_s=args.pause)
    except HandEvalError as exc:
        print(f"player: error: {exc}", file=sys.stderr)
        return exc.exit_code
    apply_dds_profile()   # before rclpy.init: rcl reads the discovery range there
    rclpy.init(args=args_all)
    player = None
    code = 0
    try:
        extra = []
        for item in args.also_ack:
            topic, sep, ty = item.rpartition(":")
            if not sep or not topic:
                raise PlayerError(f"--also-ack expects TOPIC:TYPE, got '{item}'")
            extra.append((topic, ty))
        player = BagPlayer(args.bag, cfg, args.topics, args.exclude, ack_topic=args.ack_topic,
                           ack_type=args.ack_type, latched=args.latched, extra_acks=extra,
                           skip_corrupt=args.skip_corrupt)
        if args.wait_subscribers > 0:
            player.wait_for_graph(args.wait_subscribers, 1 if cfg.lockstep else 0, args.wait_timeout)
        stats = player.play()
        skipped = player.reader.skipped
        print(f"[player] published {stats.messages} messages ({stats.sets} sets, {stats.loops} loop(s)) in "
              f"{stats.wall_s:.2f} s; lock-step acked {stats.acked}, timed out {stats.timeouts}"
              + (f"; skipped {len(skipped)} corrupt chunk(s)" if skipped else ""), file=sys.stderr)
    except HandEvalError as exc:
        print(f"player: error: {exc}", file=sys.stderr)
        code = exc.exit_code
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if rclpy.ok():
            raise  # a real bug, not a publish racing the Ctrl-C shutdown of the context
    finally:
        if player is not None:
            player.close()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
