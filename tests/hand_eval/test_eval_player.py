"""Player timing core (fake clock): rate factor, lock-step gate, loop, start offset, latched; and a real DDS replay."""

from __future__ import annotations

import itertools
import threading
import time
from pathlib import Path

import pytest
from rclpy.serialization import serialize_message
from sensor_msgs.msg import Image, JointState

from hand_eval.errors import PlayerError
from hand_eval.player import IMAGE_MSGTYPE, NS, LockstepGate, PlayerConfig, PlayerCore, group_frames, header_stamp_ns

IMG = IMAGE_MSGTYPE
JS = "sensor_msgs/msg/JointState"


def image(stamp_ns: int) -> bytes:
    m = Image()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(stamp_ns, NS)
    m.height, m.width, m.encoding, m.step, m.data = 2, 2, "mono8", 2, bytes(4)
    return serialize_message(m)


def joints(stamp_ns: int, value: float = 0.0) -> bytes:
    m = JointState()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(stamp_ns, NS)
    m.name, m.position = ["j"], [value]
    return serialize_message(m)


def stream(n: int, hz: float = 10.0, cams: int = 2, t0: int = 5 * NS, skew_ns: int = 0):
    """n sets: cams images (log times skewed per camera) + one ground-truth JointState, plus a latched msg first."""
    msgs = [("/info", JS, t0 - NS, joints(t0 - NS))]
    for i in range(n):
        t = t0 + int(i * NS / hz)
        for c in range(cams):
            msgs.append((f"/cam{c}/image_raw", IMG, t + c * skew_ns, image(t)))
        msgs.append(("/gt", JS, t + cams * skew_ns, joints(t, i)))
    return msgs


class FakeTime:
    def __init__(self) -> None:
        self.t = 100.0

    def now(self) -> float:
        return self.t

    def sleep(self, dt: float) -> None:
        self.t += dt


def is_img(_topic: str, ty: str) -> bool:
    return ty == IMG


def test_header_stamp_and_grouping_with_skewed_log_times() -> None:
    assert header_stamp_ns(image(3 * NS + 7)) == 3 * NS + 7
    assert header_stamp_ns(b"\x00\x01") is None
    frames = list(group_frames(stream(3, cams=8, skew_ns=1000), is_img))
    sets = [f for f in frames if f.is_set]
    assert len(sets) == 3
    assert all(sum(ty == IMG for _, ty, _ in f.items) == 8 for f in sets)
    assert [f.stamp_ns for f in sets] == [5 * NS, 5 * NS + NS // 10, 5 * NS + 2 * NS // 10]


def play(cfg: PlayerConfig, msgs, latched=("/info",), clock=True):
    ft = FakeTime()
    sent: list[tuple[float, str]] = []
    clocks: list[int] = []
    core = PlayerCore(lambda: group_frames(msgs, is_img), cfg, lambda topic, _d: sent.append((ft.now(), topic)),
                      clocks.append if clock else None, latched=latched, now=ft.now, sleep=ft.sleep)
    stats = core.run()
    return stats, sent, clocks, ft


@pytest.mark.parametrize("rate", [1.0, 2.0, 0.5])
def test_rate_factor_reproduces_bag_timing(rate: float) -> None:
    stats, sent, clocks, _ = play(PlayerConfig(rate=rate), stream(20, hz=10.0))
    cam0 = [t for t, topic in sent if topic == "/cam0/image_raw"]
    gaps = [b - a for a, b in itertools.pairwise(cam0)]
    assert gaps == pytest.approx([0.1 / rate] * 19, abs=0.011 / rate)
    # first image comes 1 s (bag) after the latched message
    first = next(t for t, topic in sent if topic == "/info")
    assert cam0[0] - first == pytest.approx(1.0 / rate, abs=0.011)
    assert stats.sets == 20 and stats.messages == 1 + 20 * 3
    assert clocks == sorted(clocks) and clocks[-1] == 5 * NS + 19 * NS // 10
    assert len(clocks) > 20  # ticks while waiting, not only per message


def test_start_offset_skips_but_keeps_latched() -> None:
    stats, sent, _, _ = play(PlayerConfig(rate=1.0, start_offset_s=1.5), stream(20, hz=10.0))
    topics = [topic for _, topic in sent]
    assert topics[0] == "/info"  # latched message from before the offset is still published first
    assert stats.sets == 15  # bag starts at t0-1 s; offset 1.5 s skips the first 5 sets
    with pytest.raises(PlayerError, match="beyond the end"):
        play(PlayerConfig(start_offset_s=60.0), stream(5))
    with pytest.raises(PlayerError):
        PlayerConfig(rate=0.0)
    with pytest.raises(PlayerError):
        PlayerConfig(start_offset_s=-1.0)


def test_loop_repeats_bag() -> None:
    stats, sent, _, _ = play(PlayerConfig(rate=4.0, loop=True, max_loops=3), stream(5))
    assert stats.loops == 3 and stats.sets == 15
    assert sum(topic == "/info" for _, topic in sent) == 3


def test_lockstep_waits_for_ack_and_counts_timeouts() -> None:
    """A fake graph acks each set after 30 ms except set 2, which it drops: the player must wait, then time out."""
    msgs = stream(5, hz=10.0)
    cfg = PlayerConfig(lockstep=True, lockstep_timeout_s=0.3)
    sent: list[tuple[float, int]] = []
    core: PlayerCore | None = None

    def publish(topic: str, data: bytes) -> None:
        if topic == "/cam1/image_raw":
            stamp = header_stamp_ns(data)
            sent.append((time.monotonic(), stamp))
            idx = len(sent) - 1
            if idx != 2:
                threading.Timer(0.03, core.gate.ack, args=(stamp,)).start()

    core = PlayerCore(lambda: group_frames(msgs, is_img), cfg, publish, None)
    t0 = time.monotonic()
    stats = core.run()
    took = time.monotonic() - t0
    assert stats.sets == 5 and stats.acked == 4 and stats.timeouts == 1
    gaps = [b[0] - a[0] for a, b in itertools.pairwise(sent)]
    assert all(g >= 0.025 for g in gaps)  # never sent before the previous set's ack
    assert gaps[2] >= 0.29  # the dropped set cost one timeout
    assert took < 1.5  # lock-step ignores the bag's 10 Hz when the graph is faster (0.4 s of bag)
    assert core.gate.timed_out_stamps == [sent[2][1]]


def test_gate_gives_the_first_set_the_warmup() -> None:
    """Before the graph's first answer a set may take the warm-up time; afterwards the normal timeout applies."""
    ft = FakeTime()
    g = LockstepGate(1.0, now=ft.now, warmup_s=10.0)
    g.sent(10)
    ft.t += 5.0
    assert g._expire() is False and g.timeouts == 0
    g.ack(10)
    g.sent(20)
    ft.t += 1.5
    assert g.wait() is False and g.timeouts == 1 and g.timed_out_stamps == [20]


def test_gate_ignores_stale_acks() -> None:
    ft = FakeTime()
    g = LockstepGate(1.0, now=ft.now)
    g.sent(10)
    g.ack(9)  # output of an older set
    ft.t += 2.0
    assert g.wait() is False and g.timeouts == 1
    g.sent(20)
    g.ack(20)
    assert g.wait() is True and g.acked == 1


@pytest.mark.node
def test_player_node_lockstep_over_dds(rclpy_context, tmp_path: Path) -> None:
    """Real DDS: a BagPlayer in lock-step against an echo 'graph' that answers each image set with its stamp."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    from hand_eval.player_node import BagPlayer
    from hand_msgs_py.bagio import BagWriter

    bag = tmp_path / "in"
    with BagWriter(bag, compression=None) as w:
        from rclpy.serialization import deserialize_message
        for topic, ty, t, data in stream(8, hz=5.0):  # 5 Hz: 1.4 s at real rate, far faster in lock-step
            w.write(topic, deserialize_message(data, JointState if ty == JS else Image), t, latched=topic == "/info")
    ctx = rclpy_context
    echo = Node("echo_graph", context=ctx)
    out = echo.create_publisher(JointState, "/t_ack/commands", 10)
    seen: list[int] = []
    clocks: list[int] = []
    latched: list[JointState] = []

    def on_img(msg: Image) -> None:
        st = msg.header.stamp.sec * NS + msg.header.stamp.nanosec
        seen.append(st)
        r = JointState()
        r.header = msg.header
        out.publish(r)

    echo.create_subscription(Image, "/cam1/image_raw", on_img, 10)
    echo.create_subscription(Image, "/cam0/image_raw", lambda m: None, 10)
    echo.create_subscription(Clock, "/clock", lambda m: clocks.append(m.clock.sec * NS + m.clock.nanosec), 10)
    echo.create_subscription(JointState, "/info", latched.append,
                             QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                                        reliability=ReliabilityPolicy.RELIABLE))
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(echo)
    spin = threading.Thread(target=lambda: ex.spin(), daemon=True)
    spin.start()
    player = BagPlayer(bag, PlayerConfig(lockstep=True, lockstep_timeout_s=2.0), ack_topic="/t_ack/commands",
                       ack_type=JS, context=ctx)
    try:
        assert player.latched == {"/info"}
        player.wait_for_graph(min_trigger_subs=1, ack_publishers=1, timeout_s=10.0)
        t0 = time.monotonic()
        stats = player.play()
        took = time.monotonic() - t0
    finally:
        player.close()
        ex.shutdown(timeout_sec=1.0)
        echo.destroy_node()
    assert stats.sets == 8 and stats.acked == 8 and stats.timeouts == 0
    assert seen == sorted(seen) and len(seen) == 8
    assert took < 1.4  # faster than the bag's own 1.4 s of images
    assert latched and clocks and max(clocks) == 5 * NS + 7 * NS // 5


def test_gate_needs_every_source() -> None:
    """With two sources (tracker estimate and robot command) one answer alone does not release the set."""
    ft = FakeTime()
    g = LockstepGate(1.0, now=ft.now, sources=("/js", "/cmd"))
    g.sent(10)
    g.ack(10, "/cmd")  # e.g. a retargeter watchdog command stamped with the sim-time now
    ft.t += 2.0
    assert g.wait() is False and g.timeouts == 1
    g.sent(20)
    g.ack(20, "/cmd")
    g.ack(20, "/js")
    assert g.wait() is True and g.acked == 1


def test_gate_window_pipelines_and_drains() -> None:
    """window=2: two sets may be unanswered; a third waits until one is answered or times out; drain waits for all."""
    ft = FakeTime()
    g = LockstepGate(1.0, now=ft.now, window=2)
    g.sent(1)
    assert g.wait() is True  # one in flight, room for another
    g.sent(2)
    g.ack(2)  # answers may come out of order
    assert g.wait() is True
    ft.t += 0.6
    g.sent(3)
    ft.t += 0.6  # set 1 (1.2 s old) never answered: it times out while the window is full; set 3 (0.6 s) not
    assert g.wait() is False and g.timed_out_stamps == [1]
    g.ack(3)
    assert g.wait(drain=True) is True and g.acked == 2 and g.timeouts == 1
    with pytest.raises(PlayerError):
        LockstepGate(1.0, window=0)
    with pytest.raises(PlayerError):
        PlayerConfig(lockstep_window=0)


def test_restamped_loops_keep_time_going_forward() -> None:
    """--loop --restamp-loops: each pass shifted by the passes before it (span + one set period): /clock never goes
    back, and every set, header stamp included, has a stamp of its own."""
    ft = FakeTime()
    sent: list[tuple[str, bytes]] = []
    clocks: list[int] = []
    cfg = PlayerConfig(rate=4.0, loop=True, max_loops=3, restamp_loops=True)
    core = PlayerCore(lambda: group_frames(stream(5), is_img), cfg, lambda topic, d: sent.append((topic, d)),
                      clocks.append, latched=("/info",), now=ft.now, sleep=ft.sleep)
    stats = core.run()
    assert stats.loops == 3 and stats.sets == 15
    assert clocks == sorted(clocks)
    cam0 = [header_stamp_ns(d) for topic, d in sent if topic == "/cam0/image_raw"]
    period = NS // 10
    span = (5 * NS + 4 * period) - (4 * NS) + period                  # first message (latched /info) .. last, + 1
    assert cam0 == [5 * NS + p * span + k * period for p in range(3) for k in range(5)]
    assert sorted(stats.sent_wall) == cam0
    gt = [header_stamp_ns(d) for topic, d in sent if topic == "/gt"]
    assert gt == cam0
    plain = PlayerCore(lambda: group_frames(stream(5), is_img), PlayerConfig(rate=4.0, loop=True, max_loops=2),
                       lambda topic, d: sent.append((topic, d)), None, now=ft.now, sleep=ft.sleep)
    sent.clear()
    plain.run()
    assert [header_stamp_ns(d) for topic, d in sent if topic == "/cam0/image_raw"] == \
        [5 * NS + k * period for k in range(5)] * 2


def test_pause_then_burst() -> None:
    """A stall at bag time 1.2 s for 2 s: nothing goes out meanwhile (/clock still ticks), then every set that fell
    due goes out at once, and the rest keep the bag's rate."""
    stats, sent, clocks, _ = play(PlayerConfig(rate=1.0, pause_at_s=1.2, pause_s=2.0), stream(40, hz=10.0))
    cam0 = [t for t, topic in sent if topic == "/cam0/image_raw"]
    gaps = [b - a for a, b in itertools.pairwise(cam0)]
    big = [i for i, g in enumerate(gaps) if g > 0.5]
    assert len(big) == 1 and gaps[big[0]] == pytest.approx(2.0, abs=0.15)
    burst = [g for g in gaps[big[0] + 1:] if g < 0.001]
    assert len(burst) >= 18                                           # ~2 s of 10 Hz sets at once
    assert gaps[-1] == pytest.approx(0.1, abs=0.011)
    assert stats.sets == 40 and clocks == sorted(clocks)
    with pytest.raises(PlayerError):
        PlayerConfig(pause_s=-1.0)


def test_live_stamps_follow_the_wall_clock() -> None:
    """--live-stamps: each set's images share one stamp, the wall clock when the set went out, new on every pass."""
    sent: list[tuple[str, bytes, int]] = []
    cfg = PlayerConfig(rate=10.0, loop=True, max_loops=2, live_stamps=True, clock=False)
    core = PlayerCore(lambda: group_frames(stream(5, cams=3), is_img), cfg,
                      lambda topic, d: sent.append((topic, d, time.time_ns())))
    stats = core.run()
    imgs = [(topic, header_stamp_ns(d), t) for topic, d, t in sent if topic.endswith("image_raw")]
    stamps = [s for _, s, _ in imgs]
    assert len(set(stamps)) == 10 and stats.sets == 10
    assert all(stamps[k] == stamps[k + 1] == stamps[k + 2] for k in range(0, 30, 3))
    assert stamps == sorted(stamps) and sorted(stats.sent_wall) == sorted(set(stamps))
    assert all(abs(t - s) < 50_000_000 for _, s, t in imgs)
    with pytest.raises(PlayerError, match="lock-step"):
        PlayerConfig(lockstep=True, live_stamps=True)
