"""Recorder: segments and metadata (core), crash-loss bound under kill -9, clean stop with SHA-256 sidecar."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from hand_eval.errors import RecorderError
from hand_eval.recorder import SegmentedBagWriter
from hand_msgs_py.bagio import CHECKSUM_FILE, BagReader, verify_checksums


def js(i: int) -> JointState:
    m = JointState()
    m.header.stamp.sec = i
    m.name, m.position = ["j"], [float(i)]
    return m


def test_segments_are_readable_while_recording(tmp_path: Path) -> None:
    clock = [0.0]
    w = SegmentedBagWriter(tmp_path / "rec", split_s=1.0, now=lambda: clock[0], fsync=False)
    w.add_topic("/js", "sensor_msgs/msg/JointState")
    w.add_topic("/lat", "sensor_msgs/msg/JointState", latched=True)
    w.write("/lat", serialize_message(js(0)), 1)
    for i in range(30):
        w.write("/js", serialize_message(js(i)), 10 + i)
        clock[0] += 0.1
    with BagReader(tmp_path / "rec") as bag:  # mid-recording: closed segments only, a valid bag
        got = [int(m.position[0]) for _, _, _, m in bag.messages(["/js"])]
        assert got == list(range(len(got))) and 30 - 11 <= len(got) < 30  # at most split_s (+1 msg) open
        assert bag.latched_topics == {"/lat"}
    assert not (tmp_path / "rec" / CHECKSUM_FILE).exists()
    w.close()
    verify_checksums(tmp_path / "rec")
    with BagReader(tmp_path / "rec") as bag:
        assert bag.message_counts == {"/js": 30, "/lat": 1}
    assert not (tmp_path / "rec" / ".partial").exists()
    with pytest.raises(RecorderError, match="already exists"):
        SegmentedBagWriter(tmp_path / "rec")
    w2 = SegmentedBagWriter(tmp_path / "rec2")
    with pytest.raises(RecorderError, match="not declared"):
        w2.write("/nope", b"", 0)
    with pytest.raises(RecorderError, match="unknown message type"):
        w2.add_topic("/x", "nope_msgs/msg/Thing")
    with pytest.raises(RecorderError, match="nothing was recorded"):
        w2.close()


def _start_recorder(out: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "hand_eval.recorder_node", "-o", str(out), "--topics",
                             "/t_rec/js", "--split", "1.0"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)


def _publish_until(pub, ex, seconds: float, hz: float = 50.0) -> list[float]:
    sent: list[float] = []
    end = time.monotonic() + seconds
    i = 0
    while time.monotonic() < end:
        pub.publish(js(i))
        sent.append(time.monotonic())
        i += 1
        ex.spin_once(timeout_sec=0.0)
        time.sleep(1.0 / hz)
    return sent


@pytest.mark.node
@pytest.mark.parametrize("how", ["kill9", "sigint"])
def test_recorder_crash_loss_bound(rclpy_context, tmp_path: Path, how: str) -> None:
    """kill -9 mid-run loses at most ~1 s (one split period + a timer tick); SIGINT loses nothing and signs."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from rosutil import wait_matched

    out = tmp_path / "rec"
    proc = _start_recorder(out)
    node = Node("t_rec_pub", context=rclpy_context)
    pub = node.create_publisher(JointState, "/t_rec/js", 10)
    ex = SingleThreadedExecutor(context=rclpy_context)
    ex.add_node(node)
    try:
        wait_matched(ex, pub, 1, timeout=20.0)
        time.sleep(0.3)  # let the subscription's reader finish matching
        sent = _publish_until(pub, ex, 2.6)
        if how == "kill9":
            proc.send_signal(signal.SIGKILL)
            killed_at = time.monotonic()
        else:
            time.sleep(0.3)
            proc.send_signal(signal.SIGINT)
        text, _ = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
        node.destroy_node()
    with BagReader(out) as bag:
        got = [int(m.position[0]) for _, _, _, m in bag.messages(["/t_rec/js"])]
    assert got == list(range(len(got))), "recorded messages must be a gap-free prefix"
    if how == "kill9":
        assert proc.returncode == -signal.SIGKILL
        assert not (out / CHECKSUM_FILE).exists()
        promised = sum(1 for t in sent if t <= killed_at - 1.25)
        assert promised >= 30
        assert len(got) >= promised, f"lost more than ~1 s: kept {len(got)} of {len(sent)}, promised {promised}"
    else:
        assert proc.returncode == 0, text
        assert len(got) == len(sent)
        verify_checksums(out)
        assert "wrote" in text
