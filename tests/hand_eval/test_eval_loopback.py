"""Nothing listens off loopback: in the single-host configuration every socket of every graph process is bound to
127.0.0.1 (the Fast DDS profile's interface allowlist, loopback locators, no multicast), checked with /proc and
``ss``; such processes still discover each other and processes without the profile; ``--multi-host`` lifts it."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hand_eval.launcher import Launcher, child_env, graph_specs
from hand_eval.netcheck import Socket, off_loopback, process_sockets

NODE = r"""
import sys, time, rclpy
from std_msgs.msg import String
rclpy.init()
n = rclpy.create_node(sys.argv[1])
pub = n.create_publisher(String, "/loopback_test/" + sys.argv[1], 10)
sub = n.create_subscription(String, "/loopback_test/probe", lambda m: None, 10)
print("up", flush=True)
end = time.monotonic() + float(sys.argv[2])
while time.monotonic() < end:
    rclpy.spin_once(n, timeout_sec=0.1)
"""


def _start(name: str, env: dict[str, str], seconds: float = 30.0) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, "-c", NODE, name, str(seconds)], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    assert proc.stdout is not None and proc.stdout.readline().strip() == "up"
    return proc


def _sockets_settled(pid: int, timeout: float = 10.0) -> list[Socket]:
    """The process's sockets once the participant has opened its receivers and senders."""
    end = time.monotonic() + timeout
    last: list[Socket] = []
    while time.monotonic() < end:
        now = process_sockets(pid)
        if len(now) >= 3 and now == last:
            return now
        last = now
        time.sleep(0.5)
    return last


def _ss_off_loopback(pids: set[int]) -> list[str]:
    """Lines of ``ss -lunp``/``ss -ltnp`` for ``pids`` whose local address is not loopback (None if no ss)."""
    out = []
    for flags in ("-Hlunp", "-Hltnp"):
        res = subprocess.run(["ss", flags], capture_output=True, text=True, timeout=10)
        for line in res.stdout.splitlines():
            if not any(f"pid={p}," in line for p in pids):
                continue
            local = line.split()[3]
            host = local.rsplit(":", 1)[0].strip("[]")
            if not (host.startswith("127.") or host == "::1"):
                out.append(line)
    return out


def test_netcheck_reads_this_process() -> None:
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as a, socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as b:
        a.bind(("127.0.0.1", 0))
        b.bind(("0.0.0.0", 0))
        mine = process_sockets(os.getpid())
        assert Socket("udp", "127.0.0.1", a.getsockname()[1]) in mine
        assert Socket("udp", "0.0.0.0", b.getsockname()[1]) in off_loopback(os.getpid())


@pytest.mark.node
def test_a_node_with_the_project_profile_binds_loopback_only() -> None:
    env = child_env()                               # what hand-launch gives every node by default
    proc = _start("loopback_a", env)
    try:
        socks = _sockets_settled(proc.pid)
        assert socks, "the node opened no socket"
        assert [str(s) for s in socks if not s.loopback] == []
        if shutil.which("ss"):
            assert _ss_off_loopback({proc.pid}) == []
    finally:
        proc.kill()
        proc.wait()


@pytest.mark.node
def test_the_real_graph_binds_loopback_only(tmp_path: Path) -> None:
    """hand-launch's default graph (carver, tracker, retargeter): no socket of any of them off loopback."""
    import io

    out = io.StringIO()
    la = Launcher(graph_specs(use_sim_time=True), env=child_env(), out=out)
    la.start()
    try:
        pids = la.pids()
        assert len(pids) == 3
        bad = {}
        for name, pid in pids.items():
            socks = _sockets_settled(pid, 30.0)
            assert socks, f"{name} opened no socket: {out.getvalue()[-2000:]}"
            bad[name] = [str(s) for s in socks if not s.loopback]
        assert bad == {n: [] for n in pids}, bad
        if shutil.which("ss"):
            assert _ss_off_loopback(set(pids.values())) == []
    finally:
        la.shutdown()


@pytest.mark.node
def test_profiled_and_plain_processes_still_discover_each_other() -> None:
    """Processes with the loopback profile find each other and a plain LOCALHOST process (this test's)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node
    from rosutil import spin_until
    from std_msgs.msg import String

    env = child_env()
    procs = [_start(f"loopback_{k}", env) for k in range(5)]
    ctx = Context()
    rclpy.init(context=ctx)
    node = Node("loopback_probe", context=ctx)
    try:
        pub = node.create_publisher(String, "/loopback_test/probe", 10)
        subs = [node.create_subscription(String, f"/loopback_test/loopback_{k}", lambda m: None, 10)
                for k in range(5)]
        from rclpy.executors import SingleThreadedExecutor

        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        ok = spin_until(ex, lambda: pub.get_subscription_count() >= 5 and
                        all(s.get_publisher_count() >= 1 for s in subs), 30.0)
        assert ok, (pub.get_subscription_count(), [s.get_publisher_count() for s in subs])
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
        for p in procs:
            p.kill()
            p.wait()


@pytest.mark.node
def test_multi_host_lifts_the_restriction() -> None:
    env = child_env(multi_host=True)
    assert Path(env["FASTDDS_DEFAULT_PROFILES_FILE"]).name == "fastdds_multihost.xml"
    proc = _start("loopback_multi", env)
    try:
        socks = _sockets_settled(proc.pid)
        assert any(not s.loopback for s in socks), [str(s) for s in socks]
    finally:
        proc.kill()
        proc.wait()
