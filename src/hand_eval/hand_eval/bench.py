"""python -m hand_eval.bench: the full graph as separate processes on the 8-camera sample stream.

Runs, each on a fresh graph (carver -> tracker -> retargeter, ``use_sim_time``):

1. ``transport``: the same bag into a sink process that only waits for all images of a set and answers, in
   lock-step -- the ceiling that moving raw images between processes puts on any graph here;
2. ``flat_out``: lock-step, the next set as soon as the robot command for the last one arrived (sustained
   end-to-end sets/s with one set in flight); ``flat_out_pipelined``: the same with ``--window`` sets in flight,
   so carver and tracker work on consecutive sets at once (``e2e_sets_per_s`` is the better of the two);
3. ``real_rate``: the bag at its own 30 Hz; capture -> command latency (median, p95) and sets with no command.

CPU per node is read from /proc (utime + stime) over each run.  Prints a table, then one JSON line with
``e2e_sets_per_s``, ``latency_ms_median``, ``latency_ms_p95``, ``dropped_at_30hz`` and the details.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from hand_msgs_py import contract as C
from hand_msgs_py.camera import save_rig

from .collect import read_input
from .errors import HandEvalError, LaunchError
from .launcher import apply_dds_profile, DEFAULT_GRAPH, Launcher, NodeSpec, child_env, graph_specs
from .metrics import causal_chain, percentile_stats
from .player import PlayerConfig

CLK_TCK = os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid: int) -> float:
    """utime + stime of a process and its reaped children, in seconds (0 if it is gone)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def _sink_main(n_cams: int) -> None:
    """A transport-only stand-in: acks a set on the robot-commands topic once all its images arrived."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.node import Node
    from sensor_msgs.msg import Image, JointState

    rclpy.init()
    node = Node("bench_sink")
    pub = node.create_publisher(JointState, C.ROBOT_COMMANDS_TOPIC, C.reliable_qos())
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
        node.create_subscription(Image, C.image_topic(i), cb, C.reliable_qos(50))
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def run_once(bag: Path, specs: list[NodeSpec], cfg: PlayerConfig, min_image_subs: int,
             startup_timeout: float, dds_profile: bool = True) -> dict[str, Any]:
    """Start ``specs``, play ``bag`` with ``cfg``, return throughput, latency, drops and CPU per node.

    A set counts as answered when a command caused by its estimate arrived (``causal_chain``).
    """
    import rclpy
    from rclpy.context import Context

    from .player_node import BagPlayer

    log = io.StringIO()
    launcher = Launcher(specs, child_env(dds_profile=dds_profile), sigint_timeout=3.0, sigterm_timeout=2.0, out=log)
    ctx = Context()
    rclpy.init(context=ctx)
    player = None
    try:
        launcher.start()
        graph_run = any(s.name == "tracker" for s in specs)
        player = BagPlayer(bag, cfg, exclude=[C.TF_STATIC_TOPIC], ack_topic=C.ROBOT_COMMANDS_TOPIC,
                           extra_acks=[(C.JOINT_STATES_TOPIC, C.JOINT_STATE_MSGTYPE)] if graph_run else [],
                           ack_type=C.JOINT_STATE_MSGTYPE, context=ctx, node_name="bench_player",
                           probes=[(C.VOXELS_TOPIC, C.POINTCLOUD_MSGTYPE), (C.JOINT_STATES_TOPIC, C.JOINT_STATE_MSGTYPE),
                                   (C.ROBOT_COMMANDS_TOPIC, C.JOINT_STATE_MSGTYPE)], log=lambda s: None)

        def alive() -> bool:
            launcher.poll()
            if launcher.failed is not None:
                raise LaunchError(f"{launcher.failed.name} died during start-up:\n{log.getvalue()[-2000:]}")
            return True

        player.wait_for_graph(min_image_subs, 1, startup_timeout, extra=alive)
        time.sleep(0.5)
        pids = launcher.pids()
        cpu0 = {n: cpu_seconds(p) for n, p in pids.items()}
        me0 = time.process_time()
        stats = player.play(threading.Event())
        t_end = time.monotonic() + 1.0
        cmds = player.arrivals[C.ROBOT_COMMANDS_TOPIC]
        last = max(stats.sent_wall, default=None)
        while last is not None and last not in cmds and time.monotonic() < t_end:
            time.sleep(0.01)
        cpu = {n: (cpu_seconds(p) - cpu0[n]) / stats.wall_s * 100.0 for n, p in pids.items()}
        cpu["player"] = (time.process_time() - me0) / stats.wall_s * 100.0
        launcher.poll()
        if launcher.failed is not None:
            raise LaunchError(f"{launcher.failed.name} died during the run:\n{log.getvalue()[-2000:]}")
        names = (("carve", C.VOXELS_TOPIC), ("track", C.JOINT_STATES_TOPIC), ("retarget", C.ROBOT_COMMANDS_TOPIC))
        used = names if graph_run else names[-1:]
        chain = causal_chain([player.arrivals[t] for _, t in used])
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
                "lockstep_timeouts": stats.timeouts, "latency_ms": percentile_stats(lat), "cpu_percent": cpu,
                "stages": stages}
    finally:
        launcher.shutdown()
        if player is not None:
            player.close()
        rclpy.try_shutdown(context=ctx)


def _n_cams(bag: Path) -> int:
    from hand_msgs_py.bagio import BagReader

    with BagReader(bag) as r:
        return sum(1 for t in r.topics if t.startswith(C.NAMESPACE + "/cam") and t.endswith("/image_raw"))


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``python -m hand_eval.bench``."""
    p = argparse.ArgumentParser(prog="python -m hand_eval.bench", description=__doc__.split("\n\n")[0])
    p.add_argument("--bag", type=Path, default=Path("bags/user1_motion_a"))
    p.add_argument("--profile", default="user1")
    p.add_argument("--params-file", type=Path, default=None)
    p.add_argument("--runs", default="transport,flat_out,flat_out_pipelined,real_rate",
                   help="comma-separated subset of the runs")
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
        n = _n_cams(args.bag)
        rig = read_input(args.bag).rig
        rig_dir = tempfile.TemporaryDirectory(prefix="hand_eval_bench_")
        rig_file = Path(rig_dir.name) / "rig.yaml"
        if rig is not None:                       # as hand-eval: the tracker's rig ready before the first set
            save_rig(rig, rig_file)

        def graph(lockstep: bool) -> list[NodeSpec]:
            specs = graph_specs(DEFAULT_GRAPH, args.params_file, use_sim_time=True)
            for s in specs:
                if s.name == "carver":
                    s.argv += ["-p", "image_qos:=reliable"]
                if s.name in ("tracker", "retargeter"):
                    s.argv += ["-p", f"profile:={args.profile}"]
                if s.name == "tracker" and lockstep:  # as hand-eval: the player, not a camera, sets the gaps
                    s.argv += ["-p", "sensor_timeout:=30.0"]
                if s.name == "tracker" and rig is not None:
                    s.argv += ["-p", f"rig_file:={rig_file}", "-p", f"num_cameras:={n}"]
            return specs

        sink = [NodeSpec("sink", [sys.executable, "-m", "hand_eval.bench", "--sink", str(n)])]
        plan = {"transport": (sink, PlayerConfig(lockstep=True, lockstep_timeout_s=args.lockstep_timeout)),
                "flat_out": (graph(True), PlayerConfig(lockstep=True, lockstep_timeout_s=args.lockstep_timeout)),
                "flat_out_pipelined": (graph(True), PlayerConfig(lockstep=True, lockstep_timeout_s=args.lockstep_timeout,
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
            res[r] = run_once(args.bag, [NodeSpec(s.name, list(s.argv), s.on_exit) for s in specs], cfg, 1,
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
