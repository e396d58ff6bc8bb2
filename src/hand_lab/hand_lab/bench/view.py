"""``python -m hand_lab.bench.view``: what the live view costs the graph.

Plays the sample bag as live cameras would deliver it (the graph benchmark's ``rt_idle`` run: looped at 1x, every set
stamped with the wall clock, no sim time) through the graph for ``--duration`` seconds, twice: without the view, and
with ``hand-view`` plus a WebSocket client that subscribes to every channel the view serves (``--watch-cameras N``:
only the first N cameras', as the layout shows 4), so every conversion runs, images at ``--image-rate``.  Prints one
JSON line: per run the share of sets answered by a robot command, capture -> command latency (median, p95) and CPU
per process; ``view_cpu_ms_per_set`` (the view process's CPU, its WebSocket threads included, per published set),
``view_messages_received`` per channel, the latency change and the load averages (the machine may be shared).

``--synthetic`` measures the view alone instead: a publisher process sends 8 cameras of 640 x 480 mono8, 20 000-voxel
clouds and joint states at 30 Hz, and the view's CPU is read over ``--duration`` seconds with no client connected
(``synthetic_idle``) and with a client on every channel (``synthetic_watched``).
"""

from __future__ import annotations

import argparse
import json
import socket
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from hand_eval.collect import read_input
from hand_eval.errors import HandEvalError
from hand_eval.launcher import DEFAULT_GRAPH, Launcher, NodeSpec, apply_dds_profile, child_env, graph_specs
from hand_eval.player import PlayerConfig
from hand_eval.session import apply_overrides, cpu_seconds, replay_overrides

from ..data import sample_bag
from .graph import compressed_bag, load, run_once


def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Watcher(threading.Thread):
    """A Foxglove WebSocket client that subscribes to every advertised channel and counts what arrives."""

    def __init__(self, port: int, timeout_s: float, cameras: int | None = None) -> None:
        super().__init__(daemon=True)
        self.cameras = cameras
        self.url = f"ws://127.0.0.1:{port}"
        self.timeout_s = timeout_s
        self.stop = threading.Event()
        self.counts: dict[str, int] = {}
        self.bytes = 0
        self.error = ""

    def _wanted(self, topic: str) -> bool:
        """Every channel, but only the first ``cameras`` cameras' (None: all)."""
        parts = topic.split("/")
        if self.cameras is None or len(parts) < 3 or not parts[2].startswith("cam"):
            return True
        return int(parts[2][3:]) < self.cameras

    def run(self) -> None:
        from websockets.sync.client import connect
        from websockets.typing import Subprotocol

        end = time.monotonic() + self.timeout_s
        ws = None
        while ws is None and not self.stop.is_set() and time.monotonic() < end:
            try:
                ws = connect(self.url, subprotocols=[Subprotocol("foxglove.sdk.v1")], open_timeout=2,
                             max_size=None)
            except OSError:
                time.sleep(0.5)
        if ws is None:
            self.error = f"no view on {self.url}"
            return
        topics: dict[int, str] = {}
        with ws:
            while not self.stop.is_set():
                try:
                    frame = ws.recv(timeout=0.2)
                except TimeoutError:
                    continue
                except Exception as exc:  # noqa: BLE001 - the connection ends with the graph
                    self.error = self.error or str(exc)
                    return
                if isinstance(frame, str):
                    msg = json.loads(frame)
                    if msg.get("op") == "advertise":
                        chans = [c for c in msg["channels"] if self._wanted(c["topic"])]
                        subs = [{"id": len(topics) + k + 1, "channelId": c["id"]} for k, c in enumerate(chans)]
                        for s, c in zip(subs, chans):
                            topics[s["id"]] = c["topic"]
                        ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                elif frame[:1] == b"\x01":
                    sid = int.from_bytes(frame[1:5], "little")
                    topic = topics.get(sid, str(sid))
                    self.counts[topic] = self.counts.get(topic, 0) + 1
                    self.bytes += len(frame)


def publish_synthetic(seconds: float, cameras: int = 8, rate_hz: float = 30.0) -> int:
    """The synthetic stream of ``--synthetic`` (run as its own process): images, voxels and joint states."""
    import numpy as np
    import rclpy
    from sensor_msgs.msg import Image, JointState, PointCloud2

    from hand_msgs_py import contract as C
    from hand_msgs_py.convert import numpy_to_image, vector_to_joint_state, voxels_to_pointcloud2
    from hand_msgs_py.qos import reliable_qos
    from hand_msgs_py.skeleton import JOINT_NAMES

    rclpy.init()
    node = rclpy.create_node("bench_view_publisher")
    images = [node.create_publisher(Image, C.image_topic(i), reliable_qos()) for i in range(cameras)]
    voxels = node.create_publisher(PointCloud2, C.VOXELS_TOPIC, reliable_qos())
    joints = node.create_publisher(JointState, C.JOINT_STATES_TOPIC, reliable_qos())
    mask = np.zeros((480, 640), np.uint8)
    mask[100:300, 200:400] = 255
    cloud = np.random.default_rng(0).uniform(-0.1, 0.1, (20000, 3))
    t0 = time.monotonic()
    k = 0
    while time.monotonic() - t0 < seconds:
        stamp = node.get_clock().now().to_msg()
        for i, pub in enumerate(images):
            pub.publish(numpy_to_image(mask, "mono8", stamp, C.optical_frame(i)))
        voxels.publish(voxels_to_pointcloud2(cloud, 0.002, C.WORLD_FRAME, stamp))
        joints.publish(vector_to_joint_state(JOINT_NAMES, np.zeros(len(JOINT_NAMES)), stamp=stamp))
        k += 1
        time.sleep(max(0.0, t0 + k / rate_hz - time.monotonic()))
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def synthetic(duration: float, image_rate: float, cameras: int | None = None, startup_s: float = 8.0
              ) -> dict[str, Any]:
    """The view's CPU on the synthetic stream, idle and watched (see the module docstring)."""
    out: dict[str, Any] = {}
    for run in ("synthetic_idle", "synthetic_watched"):
        port = free_port()
        view = graph_specs(["view"])[0]
        view.argv += ["-p", f"port:={port}", "-p", f"image_rate_hz:={image_rate}"]
        pub = NodeSpec("publisher", [sys.executable, "-m", "hand_lab.bench.view", "--publish",
                                     str(duration + startup_s + 5.0)])
        watcher = Watcher(port, startup_s + 5.0, cameras) if run == "synthetic_watched" else None
        with Launcher([pub, view], child_env(), out=open("/dev/null", "w")) as launcher:
            if watcher is not None:
                watcher.start()
            time.sleep(startup_s)
            pid = launcher.pids()["view"]
            before, c0, t0 = load(), cpu_seconds(pid), time.monotonic()
            time.sleep(duration)
            cpu, wall = cpu_seconds(pid) - c0, time.monotonic() - t0
            if watcher is not None:
                watcher.stop.set()
                watcher.join(5)
        out[run] = {"view_cpu_percent": round(100.0 * cpu / wall, 1), "load_before": before, "load_after": load(),
                    "view_bytes_per_s": round(watcher.bytes / wall) if watcher is not None else 0}
    return out


def main(argv: list[str] | None = None) -> int:
    """Run the two replays and print the JSON line."""
    p = argparse.ArgumentParser(prog="python -m hand_lab.bench.view", description=__doc__.split("\n\n")[0])
    p.add_argument("--bag", type=Path, default=sample_bag("user1_motion_a"))
    p.add_argument("--profile", default="user1")
    p.add_argument("--image-rate", type=float, default=5.0, help="the view's image_rate_hz (default 5)")
    p.add_argument("--startup-timeout", type=float, default=90.0)
    p.add_argument("--duration", type=float, default=20.0, help="seconds of each run (default 20)")
    p.add_argument("--runs", default="without,with", help="comma-separated subset of: without, with")
    p.add_argument("--synthetic", action="store_true", help="the view alone on a synthetic stream (see above)")
    p.add_argument("--publish", type=float, default=None, help=argparse.SUPPRESS)
    p.add_argument("--transport", choices=("raw", "png", "rle"), default="rle",
                   help="camera frames as the bag's raw images or compressed (as in the graph benchmark's real-rate "
                        "runs: a copy of the bag with lossless PNG or run-length CompressedImage frames)")
    p.add_argument("--watch-cameras", type=int, default=None,
                   help="the client watches only cam0 .. cam{N-1} (default: every camera; the layout shows 4)")
    args = p.parse_args(argv)
    apply_dds_profile()
    if args.publish is not None:
        return publish_synthetic(args.publish)
    if args.synthetic:
        res = synthetic(args.duration, args.image_rate, args.watch_cameras)
        res.update({"image_rate_hz": args.image_rate, "duration_s": args.duration, "watch_cameras": args.watch_cameras})
        print(json.dumps(res, sort_keys=True))
        return 0
    out: dict[str, Any] = {"bag": args.bag.name, "image_rate_hz": args.image_rate, "load_start": load(),
                           "watch_cameras": args.watch_cameras, "transport": args.transport}
    try:
        inp = read_input(args.bag)
        rig_dir = tempfile.TemporaryDirectory(prefix="hand_lab_bench_view_")
        bag = args.bag
        if args.transport != "raw":
            bag = compressed_bag(args.bag, Path(rig_dir.name) / "compressed_bag", args.transport)
        for run in [r.strip() for r in args.runs.split(",") if r.strip()]:
            nodes = DEFAULT_GRAPH + (("view",) if run == "with" else ())
            specs = graph_specs(nodes, use_sim_time=False)
            sets = replay_overrides(DEFAULT_GRAPH, inp.n_cameras, inp.rig, Path(rig_dir.name), watchdog_off=False)
            sets += [f"{node}.profile={args.profile}" for node in ("tracker", "retargeter")]
            if args.transport != "raw":
                sets.append("carver.image_transport=compressed")
            watcher = None
            if run == "with":
                port = free_port()
                sets += [f"view.port={port}", f"view.image_rate_hz={args.image_rate}",
                         f"view.cameras={inp.n_cameras}", f"view.profile={args.profile}"]
                watcher = Watcher(port, args.startup_timeout, args.watch_cameras)
                watcher.start()
            apply_overrides(specs, sets)
            print(f"[bench] real rate {run} the view ...", file=sys.stderr, flush=True)
            try:
                res = run_once(bag, [NodeSpec(s.name, list(s.argv), s.on_exit) for s in specs],
                               PlayerConfig(rate=1.0, loop=True, live_stamps=True, clock=False), args.startup_timeout,
                               stop_after_s=args.duration)
            finally:
                if watcher is not None:
                    watcher.stop.set()
                    watcher.join(5)
            out[run] = {k: v for k, v in res.items() if k != "stages"}
            if watcher is not None:
                out[run]["view_messages_received"] = dict(sorted(watcher.counts.items()))
                out[run]["view_bytes_received"] = watcher.bytes
                out[run]["watcher_error"] = watcher.error
                cpu = res["cpu_percent"].get("view")
                if cpu is not None and res["sets"]:
                    out["view_cpu_ms_per_set"] = round(cpu / 100.0 * res["wall_s"] / res["sets"] * 1000.0, 3)
                    out["view_cpu_percent"] = round(cpu, 1)
    except HandEvalError as exc:
        print(f"bench: error: {exc}", file=sys.stderr)
        return exc.exit_code
    if "with" in out and "without" in out:
        out["latency_ms_median_change"] = round(out["with"]["latency_ms"]["median"]
                                                - out["without"]["latency_ms"]["median"], 2)
        out["dropped_change"] = out["with"]["dropped"] - out["without"]["dropped"]
    out["load_end"] = load()
    print(json.dumps(out, sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
