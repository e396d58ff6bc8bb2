"""``kill -9`` of ``recorder --all`` while 8 cameras publish 640x480 mono8 images at 30 Hz: how much is lost, and
are there gaps inside what was kept?

Each run starts the recorder in a fresh ROS domain (no dead participants of earlier kills), waits for it to
subscribe, publishes for ``seconds`` plus a run-dependent fraction of a second (so the kill lands at a different
phase of the recorder's 1 s split period), kills it, and reads the bag back.  *Loss* is the time from the last
kept frame of the worst camera to the kill; a *gap frame* is one missing between a camera's first and last kept
frame.

The publisher must keep its 30 Hz pace: run it in a process of its own (``python -m
hand_lab.reliability.recorder_kill OUTDIR RUNS SECONDS`` prints one JSON line per run), not after heavy work in the
same interpreter (a large heap's garbage-collection pauses make it publish in bursts, and a burst overruns the
reliable history of 10 before the recorder acknowledges it, which shows up as gaps that are the publisher's).
"""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

N_CAMERAS = 8
RATE_HZ = 30.0


@dataclass
class KillRun:
    """One recorder kill."""

    run: int
    frames_sent: int
    kept_max: int
    loss_s: float
    gap_frames: int


def kill_runs(workdir: Path, runs: int = 5, seconds: float = 6.0, cameras: int = N_CAMERAS,
              rate_hz: float = RATE_HZ, base_domain: int | None = None) -> list[KillRun]:
    """``runs`` recorder kills (see the module docstring); the recordings go under ``workdir``."""
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Image

    from hand_eval.launcher import apply_dds_profile
    from hand_msgs_py.bagio import BagReader
    from hand_msgs_py.errors import BagError

    apply_dds_profile()
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE)
    base = int(os.environ.get("ROS_DOMAIN_ID", "100")) if base_domain is None else base_domain
    templates = []
    for i in range(cameras):
        m = Image()
        m.header.frame_id = f"cam{i}_optical"
        m.height, m.width, m.encoding, m.step = 480, 640, "mono8", 640
        m.data = bytes([i * 20 % 256]) * (480 * 640)
        templates.append(bytearray(serialize_message(m)))
    results = []
    for run in range(runs):
        out = workdir / f"rec{run}"
        env = dict(os.environ)
        dom = (base + 7 * (run + 1)) % 200 + 20
        env["ROS_DOMAIN_ID"] = str(dom)
        ctx = Context()
        rclpy.init(context=ctx, domain_id=dom)
        node = Node("hand_killrec_pub", context=ctx)
        pubs = [node.create_publisher(Image, f"/hand/cam{i}/image_raw", qos) for i in range(cameras)]
        proc = subprocess.Popen([sys.executable, "-m", "hand_eval.recorder_node", "-o", str(out), "--all"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
        sent: list[tuple[int, int]] = []
        try:
            end = time.monotonic() + 30
            while min(p.get_subscription_count() for p in pubs) < 1:
                if time.monotonic() > end or proc.poll() is not None:
                    raise RuntimeError("the recorder did not subscribe within 30 s")
                time.sleep(0.05)
            time.sleep(0.5)
            t0 = time.monotonic()
            k = 0
            dur = seconds + (run * 0.37 + 0.15) % 1.0
            while time.monotonic() - t0 < dur:
                d = t0 + k / rate_hz - time.monotonic()
                if d > 0:
                    time.sleep(d)
                st = time.time_ns()
                for i, p in enumerate(pubs):
                    b = templates[i]
                    b[4:8] = (st // 10**9).to_bytes(4, "little")
                    b[8:12] = (st % 10**9).to_bytes(4, "little")
                    p.publish(bytes(b))
                sent.append((k, st))
                k += 1
            kill_ns = time.time_ns()
            proc.send_signal(signal.SIGKILL)
            proc.wait(timeout=30)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
            node.destroy_node()
            rclpy.try_shutdown(context=ctx)
        by_stamp = {st: k for k, st in sent}
        got: dict[str, list[int]] = {}
        try:
            with BagReader(out) as bag:
                for topic, _ty, _t, data in bag.raw_messages():
                    st = int.from_bytes(data[4:8], "little") * 10**9 + int.from_bytes(data[8:12], "little")
                    if st in by_stamp:
                        got.setdefault(topic, []).append(by_stamp[st])
        except BagError:
            got = {}
        loss, gaps = 0.0, 0
        for i in range(cameras):
            fr = sorted(set(got.get(f"/hand/cam{i}/image_raw", [])))
            if not fr:
                loss = max(loss, (kill_ns - sent[0][1]) / 1e9)
                continue
            loss = max(loss, (kill_ns - sent[fr[-1]][1]) / 1e9)
            gaps += (fr[-1] - fr[0] + 1) - len(fr)
        results.append(KillRun(run, len(sent), max((len(v) for v in got.values()), default=0), round(loss, 3),
                               gaps))
    return results


def main(argv: list[str] | None = None) -> int:
    """``python -m hand_lab.reliability.recorder_kill OUTDIR [RUNS [SECONDS]]``: one JSON line per kill."""
    args = sys.argv[1:] if argv is None else argv
    if not args:
        print("usage: python -m hand_lab.reliability.recorder_kill OUTDIR [RUNS [SECONDS]]", file=sys.stderr)
        return 2
    runs = int(args[1]) if len(args) > 1 else 5
    seconds = float(args[2]) if len(args) > 2 else 6.0
    for r in kill_runs(Path(args[0]), runs, seconds):
        print(json.dumps(dataclasses.asdict(r)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
