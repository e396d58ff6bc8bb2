"""``python -m hand_lab.bench.graph``: the full graph as separate processes on the 8-camera sample stream.

Runs, each on a fresh graph (carver -> tracker -> retargeter, ``use_sim_time``):

1. ``transport``: the same bag into a sink process that only waits for all images of a set and answers, in
   lock-step -- the ceiling that moving raw images between processes puts on any graph here;
2. ``flat_out``: lock-step, the next set as soon as the robot command for the last one arrived (sustained
   end-to-end sets/s with one set in flight); ``flat_out_pipelined``: the same with ``--window`` sets in flight,
   so carver and tracker work on consecutive sets at once (``e2e_sets_per_s`` is the better of the two);
3. ``real_rate``: the bag at its own 30 Hz; capture -> command latency (median, p95) and sets with no command.

With ``--realtime`` two more runs follow: ``rt_idle`` plays the bag at 1x, looped, as live cameras would deliver it
(every set stamped with the wall clock when it is sent; the graph runs without ``use_sim_time`` and without /clock,
with its input watchdog on; the images stay reliable: best effort loses most 300 kB frames here) through the real
graph for ``--duration`` seconds, and ``rt_loaded`` does the same next to a busy loop that keeps one core busy (a
separate process the benchmark starts, that stops itself after a bound and is stopped with the run).  From each:
the share of published sets answered by a robot command, capture -> command latency (median, p95, p99) and its
slope over the run (a queue growing shows as a positive slope), commands per tracked set (a command carries the stamp
of the estimate it answers; the tracked sets the retargeter held for a documented safety reason, counted per reason
in its ``held.<reason>`` diagnostics, are left out of the denominator and reported as ``held_by_reason``; tracked
sets neither commanded nor held are ``held_unexplained``; ``answers_not_observed`` is the retargeter's count of
commands that answered an estimate less those the benchmark received), CPU milliseconds per published set of
every process, and the tracker's own ``update_ms`` and each stage's ``stale_dropped`` from /diagnostics.
``--transport png|rle`` plays a copy of the bag whose frames are lossless compressed CompressedImages (as a
camera-side silhouette extractor would send them) into ``carver image_transport:=compressed``.

Every run is one :class:`hand_eval.session.ReplaySession` (the same replay as ``hand-eval``: the bag's rig as the
tracker's ``rig_file``, the graph waited for, then played).  CPU per node is read from /proc (utime + stime) over
each run.  Load averages are recorded before and after every run (the machine may be shared).  Prints a table, then
one JSON line with ``e2e_sets_per_s``, ``latency_ms_median``, ``latency_ms_p95``, ``dropped_at_30hz``, with
``--realtime`` the ``rt_*``, ``cpu_ms_per_set_<process>`` and ``tracker_ms_median`` figures, and the details.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from hand_eval.collect import read_input
from hand_eval.errors import HandEvalError, LaunchError
from hand_eval.launcher import DEFAULT_GRAPH, NodeSpec, apply_dds_profile, graph_specs
from hand_eval.metrics import held_by_reason, percentile_stats, stamp_chain
from hand_eval.player import PlayerConfig
from hand_eval.session import STAGES, ReplayResult, ReplaySession, apply_overrides, replay_overrides
from hand_msgs_py import contract as C
from hand_msgs_py.qos import reliable_qos
from hand_retarget.safety import HOLD_REASONS

from ..data import sample_bag

RUNS = ("transport", "flat_out", "flat_out_pipelined", "real_rate")
RT_RUNS = ("rt_idle", "rt_loaded")
#: the graph's processes whose CPU per set is reported (``cpu_ms_per_set_<name>``)
PROCESSES = ("carver", "tracker", "retargeter", "player")
#: the retargeter's /diagnostics status: its ``held.<reason>`` counts say why a tracked set got no command
RETARGETER_STATUS = "hand_retarget: retargeter"
#: the retargeter's safety holds (docs/live.md, "Every tracked frame commanded") that ``commands_per_tracked``
#: leaves out of its denominator: every reason it counts
DOCUMENTED_HOLDS = HOLD_REASONS
#: a busy loop on one core that stops itself after argv[1] seconds (the loaded real-rate run)
HOG = "import sys, time\nend = time.monotonic() + float(sys.argv[1])\nwhile time.monotonic() < end:\n    pass\n"


def _sink_main(n_cams: int) -> None:
    """A transport-only stand-in: acks a set on the robot-commands topic once all its images (raw or compressed)
    arrived."""
    from rclpy.node import Node
    from sensor_msgs.msg import CompressedImage, Image, JointState

    from hand_msgs_py.rosnode import run_node

    def make() -> Node:
        node = Node("bench_sink")
        pub = node.create_publisher(JointState, C.ROBOT_COMMANDS_TOPIC, reliable_qos())
        seen: dict[int, int] = {}

        def cb(msg: Image | CompressedImage) -> None:
            s = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            seen[s] = seen.get(s, 0) + 1
            if seen[s] == n_cams:
                del seen[s]
                out = JointState()
                out.header = msg.header
                pub.publish(out)

        for i in range(n_cams):
            node.create_subscription(Image, C.image_topic(i), cb, reliable_qos(50))
            node.create_subscription(CompressedImage, C.image_topic(i) + "/compressed", cb, reliable_qos(50))
        return node

    raise SystemExit(run_node(make, "bench_sink", []))


def load() -> list[float]:
    """The 1, 5 and 15 minute load averages (rounded)."""
    return [round(v, 2) for v in os.getloadavg()]


def run_once(bag: Path, specs: list[NodeSpec], cfg: PlayerConfig, startup_timeout: float,
             dds_profile: bool = True, stop_after_s: float | None = None) -> dict[str, Any]:
    """Replay ``bag`` through ``specs`` with ``cfg``; return throughput, latency, drops and CPU per node.

    A set counts as answered when a command with its estimate's stamp arrived (``stamp_chain`` of joint states and
    commands; the carve stage's arrivals are counted on their own, since the probe may miss a cloud under load).  With
    ``stop_after_s`` (a looping real-rate run) the real-rate figures of :func:`realtime_figures` are added.
    """
    log = io.StringIO()
    graph_run = any(s.name == "tracker" for s in specs)
    session = ReplaySession(bag, specs, cfg, log, where=lambda: "output:\n" + log.getvalue()[-2000:],
                            startup_timeout=startup_timeout, shutdown_timeout=3.0, dds_profile=dds_profile,
                            node_name="bench_player", settle_s=0.5, drain_s=1.0, measure_cpu=True,
                            ack_joint_states=graph_run, diagnostics=stop_after_s is not None,
                            final_diagnostics=(RETARGETER_STATUS,), stop_after_s=stop_after_s)
    before = load()
    res: ReplayResult = session.run()
    stats = res.stats
    used = STAGES if graph_run else STAGES[-1:]
    if graph_run:           # the 900 kB clouds reach the probe best effort: a missed one must not unanswer a set
        carve, track, command = (res.arrivals[t] for _, t in STAGES)
        chain = [stamp_chain([carve])[0], *stamp_chain([track, command])]
    else:
        chain = stamp_chain([res.arrivals[t] for _, t in used])
    final = chain[-1]
    lat = [final[s] - t for s, t in stats.sent_wall.items() if s in final]
    answered = sum(1 for s in stats.sent_wall if s in final)
    stages = {}
    for (name, _topic), got in zip(used, chain):
        stages[name] = {"answered": sum(1 for s in stats.sent_wall if s in got),
                        "latency_ms_median": percentile_stats(
                            [got[s] - t for s, t in stats.sent_wall.items() if s in got])["median"]}
    out = {"sets": stats.sets, "answered": answered, "dropped": stats.sets - answered, "wall_s": stats.wall_s,
           "sets_per_s": answered / stats.wall_s if stats.wall_s > 0 else 0.0,
           "lockstep_timeouts": stats.timeouts, "latency_ms": percentile_stats(lat), "cpu_percent": res.cpu_percent,
           "stages": stages, "load_before": before, "load_after": load()}
    if stop_after_s is not None and graph_run:
        out.update(realtime_figures(res, chain))
    return out


def realtime_figures(res: ReplayResult, chain: list[dict[int, float]]) -> dict[str, Any]:
    """The real-rate figures of one looping run (see the module docstring); latencies in ms, wall-clock."""
    sent = res.stats.sent_wall
    tracked, final = chain[1], chain[-1]
    stamps = sorted(sent, key=lambda s: sent[s])
    t0 = sent[stamps[0]] if stamps else 0.0
    t = np.array([sent[s] - t0 for s in stamps if s in final])
    lat = np.array([1e3 * (final[s] - sent[s]) for s in stamps if s in final])

    def pct(q: float) -> float:
        return float(np.percentile(lat, q)) if len(lat) else float("nan")

    slope = float(np.polyfit(t, lat, 1)[0]) if len(lat) > 10 and np.ptp(t) > 0 else float("nan")
    n = max(1, len(sent))
    n_tracked = sum(1 for s in sent if s in tracked)
    n_commanded = sum(1 for s in sent if s in final)
    diag = res.diagnostics
    update = [float(v["update_ms"]) for _, v in diag.get("hand_ukf: tracker", []) if v.get("update_ms")]
    stale = {}
    for name, key in (("carver", "hand_carver: carver"), ("tracker", "hand_ukf: tracker"),
                      ("retargeter", "hand_retarget: retargeter")):
        rows = diag.get(key, [])
        if rows:
            stale[name] = int(rows[-1][1].get("stale_dropped", "0") or 0)
    rt_rows = diag.get(RETARGETER_STATUS, [])
    held = held_by_reason(rt_rows[-1][1]) if rt_rows else {}
    excused = sum(v for k, v in held.items() if k in DOCUMENTED_HOLDS)
    answers = int(rt_rows[-1][1].get("valid", "0") or 0) if rt_rows else 0
    return {"answered_pct": 100.0 * len(lat) / n,
            "latency_ms_median": pct(50), "latency_ms_p95": pct(95), "latency_ms_p99": pct(99),
            "latency_slope_ms_per_s": slope,
            "tracked": n_tracked, "commanded": n_commanded, "held_by_reason": held,
            "tracked_not_commanded": n_tracked - n_commanded,
            "held_unexplained": n_tracked - n_commanded - excused,
            "answers_not_observed": answers - n_commanded,
            "commands_per_tracked": n_commanded / max(1, n_tracked - excused),
            "cpu_ms_per_set": {p: 1e3 * res.cpu_s[p] / n for p in PROCESSES if p in res.cpu_s},
            "tracker_ms_median": float(np.median(update)) if update else float("nan"),
            "stale_dropped": stale,
            "last_diagnostics": {name: rows[-1][1] for name, rows in diag.items() if rows}}


def compressed_bag(bag: Path, out: Path, fmt: str) -> Path:
    """A copy of ``bag`` whose camera images travel compressed (``fmt``: png or rle, :mod:`hand_carver.transport`)
    on ``.../image_raw/compressed``, as a camera-side silhouette extractor would send them; the rest as is."""
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import CompressedImage, Image

    from hand_carver.transport import COMPRESSED_SUFFIX, encode_frame
    from hand_msgs_py.bagio import BagReader, BagWriter
    from hand_msgs_py.convert import image_to_numpy

    with BagReader(bag) as reader, BagWriter(out) as writer:
        latched = reader.latched_topics
        for topic, msgtype, t, data in reader.raw_messages():
            if msgtype == "sensor_msgs/msg/Image":
                img = deserialize_message(bytes(data), Image)
                msg = CompressedImage()
                msg.header = img.header
                msg.format, code = encode_frame(image_to_numpy(img), fmt)
                msg.data = code
                writer.write_raw(topic + COMPRESSED_SUFFIX, "sensor_msgs/msg/CompressedImage",
                                 serialize_message(msg), t)
            else:
                writer.write_raw(topic, msgtype, data, t, topic in latched)
    return out


def start_hog(seconds: float) -> subprocess.Popen[bytes]:
    """A busy loop on one core in its own process that stops itself after ``seconds`` (and when stopped)."""
    return subprocess.Popen([sys.executable, "-c", HOG, f"{seconds:.1f}"], stdin=subprocess.DEVNULL)


def stop_hog(proc: subprocess.Popen[bytes]) -> None:
    """Stop the busy loop (it would stop itself at its bound anyway)."""
    proc.terminate()
    try:
        proc.wait(timeout=5.0)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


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
    p.add_argument("--realtime", action="store_true",
                   help="also the real-rate runs: the bag at 1x, looped, for --duration s, idle and next to a busy "
                        "loop on one core")
    p.add_argument("--duration", type=float, default=60.0, help="seconds of each real-rate run (default 60)")
    p.add_argument("--transport", choices=("raw", "png", "rle"), default="raw",
                   help="camera frames as raw images (the bag's) or compressed (a copy of the bag with lossless "
                        "PNG or run-length CompressedImage frames; carver image_transport:=compressed)")
    p.add_argument("--sink", type=int, default=None, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if not args.duration > 0:
        p.error("--duration must be > 0")
    if not args.no_dds_profile:
        apply_dds_profile()
    if args.sink is not None:
        _sink_main(args.sink)
        return 0
    try:
        inp = read_input(args.bag)
        n = inp.n_cameras
        rig_dir = tempfile.TemporaryDirectory(prefix="hand_lab_bench_graph_")
        bag = args.bag
        if args.transport != "raw":
            bag = compressed_bag(args.bag, Path(rig_dir.name) / "compressed_bag", args.transport)

        def graph(lockstep: bool, live: bool = False) -> list[NodeSpec]:
            specs = graph_specs(DEFAULT_GRAPH, args.params_file, use_sim_time=not live)
            sets = replay_overrides(DEFAULT_GRAPH, n, inp.rig, Path(rig_dir.name), watchdog_off=lockstep)
            sets += [f"{node}.profile={args.profile}" for node in ("tracker", "retargeter")]
            if args.transport != "raw":
                sets.append("carver.image_transport=compressed")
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
        looped = PlayerConfig(rate=1.0, loop=True, live_stamps=True, clock=False)
        rt_plan = {"rt_idle": (graph(False, live=True), looped), "rt_loaded": (graph(False, live=True), looped)}
        runs = [r.strip() for r in args.runs.split(",") if r.strip()]
        bad = [r for r in runs if r not in plan]
        if bad:
            raise LaunchError(f"unknown run(s) {bad}; choose from {list(plan)}")
        res: dict[str, Any] = {}
        for r in runs:
            specs, cfg = plan[r]
            print(f"[bench] {r} ...", file=sys.stderr, flush=True)
            res[r] = run_once(bag, [NodeSpec(s.name, list(s.argv), s.on_exit) for s in specs], cfg,
                              args.startup_timeout, not args.no_dds_profile)
        for r in RT_RUNS if args.realtime else ():
            specs, cfg = rt_plan[r]
            print(f"[bench] {r} ({args.duration:g} s) ...", file=sys.stderr, flush=True)
            hog = start_hog(args.startup_timeout + args.duration + 30.0) if r == "rt_loaded" else None
            try:
                res[r] = run_once(bag, [NodeSpec(s.name, list(s.argv), s.on_exit) for s in specs], cfg,
                                  args.startup_timeout, not args.no_dds_profile, stop_after_s=args.duration)
            finally:
                if hog is not None:
                    stop_hog(hog)
    except HandEvalError as exc:
        print(f"bench: error: {exc}", file=sys.stderr)
        return exc.exit_code
    rows = []
    for r, v in res.items():
        cpu = ", ".join(f"{k} {c:.0f}%" for k, c in sorted(v["cpu_percent"].items()))
        st = " ".join(f"{k} {x['answered']}@{x['latency_ms_median']:.0f}ms" for k, x in v["stages"].items()
                      if x["answered"])
        rows.append((r, v["sets"], v["answered"], f"{v['sets_per_s']:.1f}", f"{v['latency_ms']['median']:.1f}",
                     f"{v['latency_ms']['p95']:.1f}", v["dropped"], st or "-", cpu,
                     "/".join(f"{x:.1f}" for x in v["load_before"])))
    head = ("run", "sets", "answered", "sets/s", "lat med ms", "lat p95 ms", "dropped", "per stage (answered@median)",
            "CPU per process", "load before")
    widths = [max(len(str(x)) for x in col) for col in zip(head, *rows)]
    print(f"bag {args.bag} ({n} cameras), {os.cpu_count()} CPUs, load {os.getloadavg()[0]:.1f} (shared machine), "
          f"DDS profile: {'Fast DDS defaults' if args.no_dds_profile else 'config/fastdds.xml'}")
    for row in (head, *rows):
        print("  ".join(str(c).ljust(w) for c, w in zip(row, widths)))
    for r in RT_RUNS:
        if r in res and "answered_pct" in res[r]:
            v = res[r]
            ms = ", ".join(f"{k} {x:.1f}" for k, x in v["cpu_ms_per_set"].items())
            print(f"{r}: {v['answered_pct']:.1f} % answered, latency median/p95/p99 {v['latency_ms_median']:.0f}/"
                  f"{v['latency_ms_p95']:.0f}/{v['latency_ms_p99']:.0f} ms, slope {v['latency_slope_ms_per_s']:+.2f} "
                  f"ms/s, commands per tracked {v['commands_per_tracked']:.3f} (held {v['held_by_reason']}, "
                  f"unexplained {v['held_unexplained']}), tracker update_ms median "
                  f"{v['tracker_ms_median']:.1f}, stale dropped {v['stale_dropped']}; CPU ms per set: {ms}")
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
    if args.realtime:
        summary.update(realtime_summary(res))
        summary["rt_transport"] = args.transport
    print(json.dumps(summary, default=lambda o: o.item() if isinstance(o, np.generic) else str(o)))
    return 0


def realtime_summary(res: dict[str, Any]) -> dict[str, Any]:
    """The ``rt_*``, ``cpu_ms_per_set_<process>`` and ``tracker_ms_median`` keys of the JSON line."""
    idle, loaded = res.get("rt_idle", {}), res.get("rt_loaded", {})
    nan = float("nan")
    out: dict[str, Any] = {
        "rt_answered_pct": idle.get("answered_pct", nan),
        "rt_latency_ms_median": idle.get("latency_ms_median", nan),
        "rt_latency_ms_p95": idle.get("latency_ms_p95", nan),
        "rt_latency_ms_p99": idle.get("latency_ms_p99", nan),
        "rt_latency_slope_ms_per_s": idle.get("latency_slope_ms_per_s", nan),
        "rt_commands_per_tracked": idle.get("commands_per_tracked", nan),
        "rt_held_by_reason": idle.get("held_by_reason"),
        "rt_held_unexplained": idle.get("held_unexplained"),
        "rt_loaded_commands_per_tracked": loaded.get("commands_per_tracked", nan),
        "rt_loaded_held_by_reason": loaded.get("held_by_reason"),
        "rt_loaded_answered_pct": loaded.get("answered_pct", nan),
        "rt_loaded_latency_ms_p95": loaded.get("latency_ms_p95", nan),
        "rt_loaded_latency_slope_ms_per_s": loaded.get("latency_slope_ms_per_s", nan),
        "tracker_ms_median": idle.get("tracker_ms_median", nan),
        "rt_load_before": idle.get("load_before"),
        "rt_loaded_load_before": loaded.get("load_before"),
    }
    for p in PROCESSES:
        out[f"cpu_ms_per_set_{p}"] = idle.get("cpu_ms_per_set", {}).get(p, nan)
    return out


if __name__ == "__main__":
    sys.exit(main())
