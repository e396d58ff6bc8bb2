"""``recorder``: record chosen topics into a segmented MCAP bag (a crash loses at most ~1 s; see recorder.py).

    recorder -o OUT (--topics T [T ...] | --all) [--exclude T ...] [--split S] [--compression zstd]
             [--tf-static-from BAG] [--overwrite] [--ros-args ...]

A topic is subscribed once a publisher for it appears, with QoS matched to the publishers (reliable if all of them
are, transient-local if all of them are, so latched topics are caught).  Messages stay CDR bytes; the log time is
the wall-clock receive time (ns since the epoch), which the evaluator uses for latency.  ``/tf_static`` cannot go
over DDS here (no tf2_msgs wheels), so ``--tf-static-from`` copies it from the input bag into the recording.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Sequence

import rclpy
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from hand_msgs_py.bagio import BagReader, rclpy_class
from hand_msgs_py.errors import BagError

from .launcher import apply_dds_profile
from .errors import CorruptBagError, HandEvalError, RecorderError
from .recorder import SegmentedBagWriter

DEFAULT_EXCLUDE = ("/rosout", "/parameter_events")


class RecorderNode(Node):
    """Subscribes raw to the chosen topics as their publishers appear and feeds a :class:`SegmentedBagWriter`."""

    def __init__(self, out: str | Path, topics: Sequence[str] | None = None, exclude: Sequence[str] = (),
                 split_s: float = 1.0, compression: str | None = None, overwrite: bool = False,
                 tf_static_from: str | Path | None = None, node_name: str = "recorder",
                 context: Context | None = None, depth: int = 100) -> None:
        super().__init__(node_name, context=context)
        self.wanted = None if topics is None else list(dict.fromkeys(topics))
        self.exclude = set(exclude) | set(DEFAULT_EXCLUDE)
        self.depth = depth
        self.writer = SegmentedBagWriter(out, split_s=split_s, compression=compression, overwrite=overwrite)
        self.subs: dict[str, object] = {}
        self.counts: dict[str, int] = {}
        if tf_static_from is not None:
            try:
                self._copy_tf_static(Path(tf_static_from))
            except HandEvalError:
                self.writer.abort()  # leave no half-made output directory behind
                raise
        self._discover()
        self.create_timer(0.2, self._tick)

    def _copy_tf_static(self, bag: Path) -> None:
        try:
            with BagReader(bag) as reader:
                if "/tf_static" not in reader.topics:
                    self.get_logger().warning(f"{bag} has no /tf_static to copy")
                    return
                self.writer.add_topic("/tf_static", reader.topics["/tf_static"], latched=True)
                for topic, _ty, _t, data in reader.raw_messages(["/tf_static"]):
                    self.writer.write(topic, data, time.time_ns())
                    self.counts[topic] = self.counts.get(topic, 0) + 1
        except BagError as exc:
            raise CorruptBagError(str(exc)) from None

    def _tick(self) -> None:
        self._discover()
        self.writer.maybe_split()

    def _discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic in self.subs or topic in self.exclude:
                continue
            if self.wanted is not None and topic not in self.wanted:
                continue
            pubs = self.get_publishers_info_by_topic(topic)
            pubs = [p for p in pubs if p.node_name != self.get_name()]
            if not pubs:
                continue
            msgtype = types[0]
            cls = rclpy_class(msgtype)
            if cls is None:
                self.get_logger().warning(f"not recording {topic}: no rclpy package for {msgtype}")
                self.subs[topic] = None
                continue
            reliable = all(p.qos_profile.reliability == ReliabilityPolicy.RELIABLE for p in pubs)
            latched = all(p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in pubs)
            qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=self.depth,
                             reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
            try:
                self.writer.add_topic(topic, msgtype, latched=latched, reliable=reliable)
            except RecorderError as exc:
                self.get_logger().warning(f"not recording {topic}: {exc}")
                self.subs[topic] = None
                continue
            self.subs[topic] = self.create_subscription(cls, topic, self._callback(topic), qos, raw=True)
            self.get_logger().info(f"recording {topic} ({msgtype}, {'reliable' if reliable else 'best effort'}"
                                   f"{', latched' if latched else ''})")

    def _callback(self, topic: str):
        def cb(data: bytes) -> None:
            self.writer.write(topic, data, time.time_ns())
            self.counts[topic] = self.counts.get(topic, 0) + 1
        return cb

    @property
    def missing(self) -> list[str]:
        """Requested topics not subscribed yet."""
        return [] if self.wanted is None else [t for t in self.wanted if t not in self.subs]

    def close(self) -> Path:
        """Close the bag (last segment, metadata, SHA256SUMS)."""
        return self.writer.close()


def build_parser() -> argparse.ArgumentParser:
    """Arguments of the ``recorder`` console script."""
    p = argparse.ArgumentParser(prog="recorder", description=__doc__.split("\n\n")[0])
    p.add_argument("-o", "--output", required=True, type=Path, help="bag directory to create")
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--topics", nargs="+", help="topics to record")
    g.add_argument("--all", action="store_true", help="every topic that appears")
    p.add_argument("--exclude", nargs="+", default=[], help="topics not to record (with --all)")
    p.add_argument("--split", type=float, default=1.0, help="segment length in seconds = crash-loss bound (default 1)")
    p.add_argument("--compression", choices=("none", "zstd"), default="none", help="MCAP chunk compression")
    p.add_argument("--tf-static-from", type=Path, default=None, help="copy /tf_static from this bag")
    p.add_argument("--overwrite", action="store_true", help="replace an existing output directory")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``recorder``."""
    args_all = list(sys.argv if argv is None else ["recorder", *argv])
    args = build_parser().parse_args(rclpy.utilities.remove_ros_args(args_all)[1:])
    rclpy.init(args=args_all)
    apply_dds_profile()
    node = None
    code = 0
    try:
        node = RecorderNode(args.output, None if args.all else args.topics, args.exclude, args.split,
                            None if args.compression == "none" else args.compression, args.overwrite,
                            args.tf_static_from)
        rclpy.spin(node)
    except HandEvalError as exc:
        print(f"recorder: error: {exc}", file=sys.stderr)
        code = exc.exit_code
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            try:
                path = node.close()
                print(f"[recorder] wrote {sum(node.counts.values())} messages on {len(node.counts)} topics to {path}",
                      file=sys.stderr, flush=True)
            except HandEvalError as exc:
                print(f"recorder: error: {exc}", file=sys.stderr)
                code = exc.exit_code
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
