"""``python -m hand_lab.bench.graph``: the full graph as separate processes on the 8-camera sample stream.

Runs, each on a fresh graph (carver -> tracker -> retargeter, ``use_sim_time``):

1. ``transport``: the same bag into a sink process that only waits for all images of a set and answers, in
   lock-step -- the ceiling that moving raw images between processes puts on any graph here;
2. ``flat_out``: lock-step, the next set as soon as the robot command for the last one arrived (sustained
   end-to-end sets/s with one set in flight); ``flat_out_pipelined``: the same with ``--window`` sets in flight,
   so carver and tracker work on consecutive sets at once (``e2e_sets_per_s`` is the better of the two);
3. ``real_rate``: the bag at its own 30 Hz; capture -> command latency (median, p95) and sets with no command.

Every run is one :class:`hand_eval.session.ReplaySession` (the same replay as ``hand-eval``: the bag's rig as the
tracker's ``rig_file``, the graph waited for, then played).  CPU per node is read from /proc (utime + stime) over
each run.  Prints a table, then one JSON line with
``e2e_sets_per_s``, ``latency_ms_median``, ``latency_ms_p95``, ``dropped_at_30hz`` and the details.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from hand_eval.collect import read_input
from hand_eval.errors import HandEvalError, LaunchError
from hand_eval.launcher import DEFAULT_GRAPH, NodeSpec, apply_dds_profile, graph_specs
from hand_eval.metrics import causal_chain, percentile_stats
from hand_eval.player import PlayerConfig
from hand_eval.session import STAGES, ReplayResult, ReplaySession, apply_overrides, replay_overrides
from hand_msgs_py import contract as C
from hand_msgs_py.qos import reliable_qos

from ..data import sample_bag

RUNS = ("transport", "flat_out", "flat_out_pipelined", "real_rate")


def _sink_main(n_cams: int) -> None:
    """A transport-only stand-in: acks a set on the robot-commands topic once all its images arrived."""
    from rclpy.node import Node
    from sensor_msgs.msg import Image, JointState

    from hand_msgs_py.rosnode import run_node

    def make() -> Node:
        node = Node("bench_sink")
        pub = node.create_publisher(JointState, C.ROBOT_COMMANDS_TOPIC, reliable_qos())
        seen: dict[int, int] = {}

        def cb(msg: Image) -> None:
            s = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            seen[s] = seen.get(s, 0) + 1
            if seen[s] == n_cams:
                del seen[s]
                out = JointState()
                out.header = msg.header
                pub.publish(out)

        for i in range(n_cams):
            node.create_subscription(Image, C.image_topic(i), cb, reliable_qos(50))
        return node

    raise SystemExit(run_node(make, "bench_sink", []))


def run_once(bag: Path, specs: list[NodeSpec], cfg: PlayerConfig, startup_timeout: float,
             dds_profile: bool = True) -> dict[str, Any]:
    """Replay ``bag`` through ``specs`` with ``cfg``; return throughput, latency, drops and CPU per node.

    A set counts as answered when a command caused by its estimate arrived (``causal_chain``).
    """
    log = io.StringIO()
    graph_run = any(s.name == "tracker" for s in specs)
    session = ReplaySession(bag, specs, cfg, log, where=lambda: "output:\n" + log.getvalue()[-2000:],
                            startup_timeout=startup_timeout, shutdown_timeout=3.0, dds_profile=dds_profile,
                            node_name="bench_player", settle_s=0.5, drain_s=1.0, measure_cpu=True,
                            ack_joint_states=graph_run)
    res: ReplayResult = session.run()
    stats = res.stats
    used = STAGES if graph_run else STAGES[-1:]
    chain = causal_chain([res.arrivals[t] for _, t in used])
    final = chain[-1]
    lat = [final[s] - t for s, t in stats.sent_wall.items() if s in final]
    answered = sum(1 for s in stats.sent_wall if s in final)
    stages = {}
    for (name, _topic), got in zip(used, chain):
        stages[name] = {"answered": sum(1 for s in stats.sent_wall if s in got),
                        "latency_ms_median": percentile_stats(
                            [got[s] - t for s, t in stats.sent_wall.items() if s in got])["median"]}
    return {"sets": stats.sets, "answered": answered, "dropped": stats.sets - answered, "wall_s": stats.wall_s,
            "sets_per_s": answered / stats.wall_s if stats.wall_s > 0 else 0.0,
            "lockstep_timeouts": stats.timeouts, "latency_ms": percentile_stats(lat), "cpu_percent": res.cpu_percent,
            "stages": stages}


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``python -m hand_lab.bench.graph``."""
    p = argparse.ArgumentParser(prog="python -m hand_lab.bench.graph", description=__doc__.split("\n\n")[0])
    p.add_argument("--bag", type=Path, default=sample_bag("user1_motion_a"))
    p.add_argument("--profile", default="user1")
    p.add_argument("--params-file", type=Path, default=None)
    p.add_argument("--runs", default=",".join(RUNS), help="comma-separated subset of the runs")
    p.add_argument("--window", type=int, default=3, help="sets in flight for flat_out_pipelined (default 3)")
    p.add_argument("--startup-timeout", type=float, default=90.0)
    p.add_argument("--lockstep-timeout", type=float, default=2.0)
    p.add_argument("--no-dds-profile", action="store_true",
                   help="baseline: Fast DDS defaults instead of config/fastdds.xml (512 kB shared memory segments)")
    p.add_argument("--sink", type=int, default=None, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if not args.no_dds_profile:
        apply_dds_profile()
    if args.sink is not None:
        _sink_main(args.sink)
        return 0
    try:
        inp = read_input(args.bag)
        n = inp.n_cameras
        rig_dir = tempfile.TemporaryDirectory(prefix="hand_lab_bench_graph_")

        def graph(lockstep: bool) -> list[NodeSpec]:
            specs = graph_specs(DEFAULT_GRAPH, args.params_file, use_sim_time=True)
            sets = replay_overrides(DEFAULT_GRAPH, n, inp.rig, Path(rig_dir.name), watchdog_off=lockstep)
            sets += [f"{node}.profile={args.profile}" for node in ("tracker", "retargeter")]
            apply_overrides(specs, sets)
            return specs

        sink = [NodeSpec("sink", [sys.executable, "-m", "hand_lab.bench.graph", "--sink", str(n)])]
        lock = PlayerConfig(lockstep=True, lockstep_timeout_s=args.lockstep_timeout)
        plan = {"transport": (sink, lock),
                "flat_out": (graph(True), lock),
                "flat_out_pipelined": (graph(True), PlayerConfig(lockstep=True,
                                                                 lockstep_timeout_s=args.lockstep_timeout,
                                                                 lockstep_window=args.window)),
                "real_rate": (graph(False), PlayerConfig(rate=1.0))}
        runs = [r.strip() for r in args.runs.split(",") if r.strip()]
        bad = [r for r in runs if r not in plan]
        if bad:
            raise LaunchError(f"unknown run(s) {bad}; choose from {list(plan)}")
        res: dict[str, Any] = {}
        for r in runs:
            specs, cfg = plan[r]
            print(f"[bench] {r} ...", file=sys.stderr, flush=True)
            res[r] = run_once(args.bag, [NodeSpec(s.name, list(s.argv), s.on_exit) for s in specs], cfg,
                              args.startup_timeout, not args.no_dds_profile)
    except HandEvalError as exc:
        print(f"bench: error: {exc}", file=sys.stderr)
        return exc.exit_code
    rows = []
    for r, v in res.items():
        cpu = ", ".join(f"{k} {c:.0f}%" for k, c in sorted(v["cpu_percent"].items()))
        st = " ".join(f"{k} {x['answered']}@{x['latency_ms_median']:.0f}ms" for k, x in v["stages"].items()
                      if x["answered"])
        rows.append((r, v["sets"], v["answered"], f"{v['sets_per_s']:.1f}", f"{v['latency_ms']['median']:.1f}",
                     f"{v['latency_ms']['p95']:.1f}", v["dropped"], st or "-", cpu))
    head = ("run", "sets", "answered", "sets/s", "lat med ms", "lat p95 ms", "dropped", "per stage (answered@median)",
            "CPU per process")
    widths = [max(len(str(x)) for x in col) for col in zip(head, *rows)]
    print(f"bag {args.bag} ({n} cameras), {os.cpu_count()} CPUs, load {os.getloadavg()[0]:.1f} (shared machine), "
          f"DDS profile: {'Fast DDS defaults' if args.no_dds_profile else 'config/fastdds.xml'}")
    for row in (head, *rows):
        print("  ".join(str(c).ljust(w) for c, w in zip(row, widths)))
    summary = {
        "dds_profile": "default" if args.no_dds_profile else "config/fastdds.xml",
        "e2e_sets_per_s": max((res[r]["sets_per_s"] for r in ("flat_out", "flat_out_pipelined") if r in res),
                              default=float("nan")),
        "e2e_sets_per_s_strict_lockstep": res.get("flat_out", {}).get("sets_per_s", float("nan")),
        "latency_ms_median": res.get("real_rate", {}).get("latency_ms", {}).get("median", float("nan")),
        "latency_ms_p95": res.get("real_rate", {}).get("latency_ms", {}).get("p95", float("nan")),
        "dropped_at_30hz": res.get("real_rate", {}).get("dropped", None),
        "transport_sets_per_s": res.get("transport", {}).get("sets_per_s", float("nan")),
        "runs": res,
    }
    print(json.dumps(summary, default=lambda o: o.item() if isinstance(o, np.generic) else str(o)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
