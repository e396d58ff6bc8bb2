"""Nothing listens off loopback: the graph's nodes started as hand-launch starts them (the single-host Fast DDS
profile), and every UDP socket and listening TCP socket of their processes read from ``/proc``
(:mod:`hand_eval.netcheck`)."""

from __future__ import annotations

import io
import time
from collections.abc import Sequence

from hand_eval.launcher import Launcher, child_env, graph_specs
from hand_eval.netcheck import Socket, off_loopback, process_sockets


def settled_sockets(pid: int, timeout: float = 30.0) -> list[Socket]:
    """The process's sockets once its DDS participant has opened its receivers and senders (two equal reads)."""
    end = time.monotonic() + timeout
    last: list[Socket] = []
    while time.monotonic() < end:
        now = process_sockets(pid)
        if len(now) >= 3 and now == last:
            return now
        last = now
        time.sleep(0.5)
    return last


def graph_sockets(nodes: Sequence[str] = ("carver", "tracker", "retargeter", "calibrator"),
                  timeout: float = 60.0) -> dict[str, dict[str, list[str]]]:
    """``{node: {"all": [...], "off_loopback": [...]}}`` for the named graph nodes started with the default
    (single-host) environment."""
    out = io.StringIO()
    la = Launcher(graph_specs(list(nodes), use_sim_time=True), env=child_env(), out=out)
    la.start()
    try:
        result = {}
        for name, pid in la.pids().items():
            socks = settled_sockets(pid, timeout)
            result[name] = {"all": [str(s) for s in socks], "off_loopback": [str(s) for s in off_loopback(pid)]}
        return result
    finally:
        la.shutdown()
