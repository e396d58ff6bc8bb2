"""hand-eval: replay bags through the real graph (separate processes, real DDS topics), record, score, report.

    hand-eval BAG [BAG ...] [--profile P | --calibrate CALIB_BAG [--name user1]] [-o OUTDIR]
              [--check THRESHOLDS.yaml] [--rate R | --lockstep] [--params-file graph.yaml] [--set NODE.PARAM=V]

For each bag: start carver -> tracker -> retargeter (hand-launch's code, ``use_sim_time``) and a recorder process,
play the bag in lock-step (default: the next image set goes out when the robot command for the previous one
arrived, or after ``--lockstep-timeout``) or at ``--rate``, stop everything, then score the recording against the
bag's ground truth.  Writes ``OUTDIR/<bag>/{report.html, report.md, metrics.json, replay/}`` (one bag: directly
into OUTDIR) and prints a summary table.  ``--check`` exits 6 naming every missed threshold.

Exit codes: 0 ok, 2 bad options, bad input or bad output directory, 3 a graph process died, 4 corrupt bag,
5 cannot score (no ground truth, or the graph answered nothing: a lock-step replay gives up after ``--give-up``
seconds without an answer), 6 check failed.  Before any process starts, every bag and the output directory are
checked (:mod:`hand_eval.preflight`): a bag whose camera input the carver cannot use, or an ``-o`` that is not
writable or holds files that are not hand-eval's own, fails in seconds and nothing is written.
The replay itself (graph start, waiting for the subscriptions, the bag's rig as the tracker's ``rig_file``, play,
drain, stop) is :class:`hand_eval.session.ReplaySession`, shared with the lab's graph benchmark.
"""

from __future__ import annotations

import argparse
import math
import shlex
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from hand_msgs_py import contract as C
from hand_msgs_py.atomic import atomic_write_text
from hand_msgs_py.errors import HandMsgsError
from hand_msgs_py.profile import DIGITS, HandProfile, load_profile, profile_from_yaml, segments_of
from hand_msgs_py.skeleton import DEFAULT_TRACKED_JOINTS, JOINT_NAMES, expand_joints

from .collect import InputData, OutputData, diagnostic_counter, read_input, read_output, read_silhouettes
from .errors import (
    CheckFailedError,
    HandEvalError,
    LaunchError,
    MetricsError,
    NodeDiedError,
    PlayerError,
    ThresholdsError,
)
from .launcher import DEFAULT_GRAPH, NodeSpec, apply_dds_profile, describe_exit, graph_specs
from .metrics import (
    dropped_sets,
    held_by_reason,
    joint_errors,
    link_errors,
    match_stamps,
    silhouette_and_xor,
    stage_latencies,
    stamp_chain,
    wrist_errors,
)
from .player import Frame, PlayerConfig
from .preflight import check_calibration_bag, check_input_bag, check_output_dir
from .report import (
    SUMMARY_COLUMNS,
    md_table,
    plot_joints,
    plot_key_joints,
    plot_latency,
    plot_mae,
    plot_overlay,
    plot_silhouettes,
    plot_wrist,
    summary_rows,
    summary_text,
    write_report,
)
from .session import STAGES, ReplaySession, apply_overrides, replay_overrides

DEG = 180.0 / math.pi
#: the retargeter's /diagnostics status name (its ``held.<reason>`` counts explain held sets)
RETARGETER_STATUS = "hand_retarget: retargeter"
#: node parameters that select the hand profile (a built-in name or a YAML path); --profile sets them
PROFILE_PARAMS = (("tracker", "profile"), ("retargeter", "profile"))
#: recorder segment length for evaluations: one MCAP file per replay of up to a minute, so Foxglove opens it as
#: one file (the recorder's 1 s default bounds crash loss for live recording; a crashed evaluation is rerun anyway)
RECORD_SPLIT_S = 60.0
OUTPUT_TOPICS = (C.VOXELS_TOPIC, C.JOINT_STATES_TOPIC, C.WRIST_POSE_TOPIC, C.MARKERS_TOPIC, C.ROBOT_COMMANDS_TOPIC,
                 C.USER_MODEL_TOPIC, C.DIAGNOSTICS_TOPIC)


# --------------------------------------------------------------------------------------------------- thresholds

def load_thresholds(path: str | Path) -> dict[str, tuple[str, float]]:
    """``{metric: {max: x} | {min: x}}`` YAML -> ``{metric: ("max"|"min", x)}``; dotted names reach nested values."""
    p = Path(path)
    try:
        data = yaml.safe_load(p.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as exc:
        raise ThresholdsError(f"cannot read thresholds {p}: {exc}") from None
    if not isinstance(data, dict) or not data:
        raise ThresholdsError(f"{p}: expected a mapping of metric -> {{max: x}} or {{min: x}}")
    out: dict[str, tuple[str, float]] = {}
    for name, rule in data.items():
        if not isinstance(rule, dict) or len(rule) != 1 or next(iter(rule)) not in ("max", "min"):
            raise ThresholdsError(f"{p}: metric '{name}' needs exactly one of max: or min:, got {rule!r}")
        op, lim = next(iter(rule.items()))
        try:
            out[str(name)] = (op, float(lim))
        except (TypeError, ValueError):
            raise ThresholdsError(f"{p}: metric '{name}' {op}: {lim!r} is not a number") from None
    return out


def lookup(m: dict[str, Any], dotted: str) -> Any:
    """``m['a']['b']`` for ``'a.b'``; None when absent."""
    cur: Any = m
    for part in dotted.split("."):
        if not isinstance(cur, dict) or part not in cur:
            return None
        cur = cur[part]
    return cur


def check_metrics(m: dict[str, Any], thresholds: dict[str, tuple[str, float]]) -> list[str]:
    """Failure lines (empty when every threshold holds); a missing or non-finite metric fails too."""
    fails = []
    for name, (op, lim) in thresholds.items():
        v = lookup(m, name)
        if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(float(v)):
            fails.append(f"{name}: not available (got {v!r}), threshold {op} {lim:g}")
        elif (op == "max" and v > lim) or (op == "min" and v < lim):
            fails.append(f"{name} = {float(v):.4g} misses {op} {lim:g}")
    return fails


# --------------------------------------------------------------------------------------------------- scoring

def _profile_links(p: HandProfile) -> dict[str, float]:
    return {f"{d}_{s}": p.link_length(f"{d}_{s}") for d in DIGITS for s in segments_of(d)}


def score(inp: InputData, out: OutputData, sent_wall: dict[int, float], profile: HandProfile | None,
          bag: Path, sil_frames: int = 12, arrivals: dict[str, dict[int, list[float]]] | None = None,
          joints: Sequence[str] | None = None,
          retargeter_status: dict[str, str] | None = None) -> tuple[dict[str, Any], dict[str, bytes]]:
    """Metrics dict and plots of one replay.

    ``joints`` limits the MAE table to those names (None: every published joint).  Latency uses ``arrivals``
    (topic -> stamp -> wall time seen by the evaluator's own subscriptions, the same process and clock that sent the
    set) when given, else the recorder's receive times.  ``retargeter_status`` is the retargeter's last /diagnostics
    status (key -> value) after the replay, whose ``held.<reason>`` counts explain the held sets; without it the
    recording's last retargeter status is used.
    """
    m: dict[str, Any] = {"sets_in_bag": len(inp.set_stamps), "sets_sent": len(sent_wall)}
    plots: dict[str, bytes] = {}
    if not out.js_names or len(out.js_stamps) == 0:
        raise MetricsError(f"the recording has no {C.JOINT_STATES_TOPIC}: the tracker produced nothing")
    names = [n for n in out.js_names if joints is None or n in joints]
    if not names:
        raise MetricsError(f"none of the scored joints {list(joints or [])} is in {C.JOINT_STATES_TOPIC}")
    est_cols = [out.js_names.index(n) for n in names]
    gt_cols = [JOINT_NAMES.index(n) for n in names]
    je = joint_errors(out.js_stamps, out.js_q[:, est_cols], inp.gt_stamps, inp.gt_q[:, gt_cols], names)
    m["joint_mae_deg"] = {n: float(v * DEG) for n, v in zip(je.names, je.mae)}
    m["joint_mae_deg_mean"] = je.mean_mae * DEG
    m["joint_mae_deg_max"] = je.max_mae * DEG
    m["frames_scored"] = int(len(je.stamps))
    curves = plot_key_joints(je)
    if curves is not None:
        plots["joint_curves"] = curves
    plots["joint_mae"] = plot_mae(je)
    plots["joints_vs_truth"] = plot_joints(je)
    we = None
    if len(out.wrist_stamps) and len(inp.gt_wrist_stamps):
        we = wrist_errors(out.wrist_stamps, out.wrist_T, inp.gt_wrist_stamps, inp.gt_wrist_T)
        m["rpy_mae_deg"] = {k: float(v * DEG) for k, v in zip(("roll", "pitch", "yaw"), we.rpy_mae)}
        m["wrist_trans_err_mm_mean"] = float(np.mean(we.trans_err) * 1000)
        m["wrist_trans_err_mm_median"] = float(np.median(we.trans_err) * 1000)
        m["wrist_trans_err_mm_max"] = float(np.max(we.trans_err) * 1000)
        plots["wrist_rpy_translation"] = plot_wrist(we)
    if profile is not None and inp.rig is not None and we is not None:
        overlay: list[tuple[str, list[tuple[int, Any, Any]]]] = []
        sil = silhouettes(inp, out, je, profile, bag, sil_frames, overlay)
        if overlay:
            plots["silhouette_overlay"] = plot_overlay(overlay)
        if sil:
            m["silhouette"] = sil
            m["silhouette_and_mean"] = float(np.mean([v["and"] for k, v in sil.items() if k.startswith("cam")]))
            m["silhouette_xor_mean"] = float(np.mean([v["xor"] for k, v in sil.items() if k.startswith("cam")]))
            plots["silhouette_and_xor"] = plot_silhouettes(sil)
    if arrivals is not None:
        chain = stamp_chain([arrivals.get(topic, {}) for _, topic in STAGES])
    else:
        chain = stamp_chain([{k: [v] for k, v in out.recv.get(topic, {}).items()} for _, topic in STAGES])
    stage_times = {name: chain[k] for k, (name, _) in enumerate(STAGES)}
    times = {topic: chain[k] for k, (_, topic) in enumerate(STAGES)}
    lat = stage_latencies(sent_wall, stage_times, [n for n, _ in STAGES])
    m["latency_ms"] = lat
    m["latency_ms_median"] = lat["end_to_end"]["median"]
    m["latency_ms_p95"] = lat["end_to_end"]["p95"]
    final = STAGES[-1][1]
    samples: dict[str, Sequence[float]] = {
        "end_to_end": [times[final][s] - sent_wall[s] for s in times.get(final, {}) if s in sent_wall]}
    plots["latency"] = plot_latency(samples)
    # Outputs are linked to sets by stamp (stamp_chain).  dropped: neither an estimate nor a command with the set's
    # stamp came.
    # held: the estimate came but no command carries its stamp -- the retargeter held it, for the reasons it counts
    # (held.<reason> on /diagnostics); held sets it does not account for were lost between tracker and retargeter.
    raw = {t: set(out.recv.get(t, {})) | set((arrivals or {}).get(t, {})) for _, t in STAGES}
    tracked = {s for s in sent_wall if s in raw[C.JOINT_STATES_TOPIC]}
    commanded = {s for s in sent_wall if s in raw[C.ROBOT_COMMANDS_TOPIC]}
    dropped = dropped_sets(sorted(sent_wall), sorted(tracked | commanded))
    m["frames_commanded"] = len(commanded)
    m["frames_held"] = len(tracked - commanded)
    status = retargeter_status if retargeter_status is not None else last_status(out.diagnostics, RETARGETER_STATUS)
    reasons = held_by_reason(status or {})
    m["frames_held_by_reason"] = reasons
    m["frames_held_unexplained"] = (max(0, m["frames_held"] - sum(reasons.values())) if status
                                    else m["frames_held"])
    m["frames_dropped"] = len(dropped)
    t0 = min(sent_wall) if sent_wall else 0
    m["frames_dropped_at_s"] = [round((s - t0) / 1e9, 4) for s in dropped]
    m["frames_dropped_by_stage"] = {name: len(dropped_sets(sorted(sent_wall), list(raw[topic])))
                                    for name, topic in STAGES}
    m["resets"] = diagnostic_counter(out.diagnostics, "reset")
    m["diagnostics_dropped"] = diagnostic_counter(out.diagnostics, "drop")
    return m, plots


def last_status(diags: Sequence[tuple[int, dict[str, str]]], name: str) -> dict[str, str] | None:
    """The last recorded /diagnostics status called ``name`` (key -> value), or None."""
    rows = [kv for _t, kv in diags if kv.get("name") == name]
    return rows[-1] if rows else None


def silhouettes(inp: InputData, out: OutputData, je: Any, profile: HandProfile, bag: Path, n_frames: int,
                overlay: list[tuple[str, list[tuple[int, Any, Any]]]] | None = None,
                overlay_frames: int = 4, overlay_cameras: int = 2) -> dict[str, Any]:
    """Thesis Eq. 3.4/3.5 per camera over up to ``n_frames`` evenly spaced scored frames.

    ``overlay`` (a list) receives, for ``overlay_frames`` of those frames spread over the run, ``(label, [(camera,
    input mask, model mask), ...])`` for ``overlay_cameras`` cameras spread over the rig (:func:`plot_overlay`).
    """
    from hand_sim.primitives import hand_primitives
    from hand_sim.render import SilhouetteRenderer

    stamps = je.stamps
    if len(stamps) == 0:
        return {}
    pick = np.unique(np.linspace(0, len(stamps) - 1, min(n_frames, len(stamps))).round().astype(int))
    want = [int(stamps[i]) for i in pick]
    masks = read_silhouettes(bag, want, inp.n_cameras)
    if not masks or inp.rig is None:
        return {}
    renderer = SilhouetteRenderer(inp.rig)
    iw, jw = match_stamps(want, out.wrist_stamps)
    wrist_of = {want[a]: out.wrist_T[b] for a, b in zip(iw, jw)}
    names = out.js_names
    js_index = {int(st): i for i, st in enumerate(out.js_stamps)}
    rows_a, rows_x = [], []
    usable = [s for s in want if s in masks and s in wrist_of and s in js_index]
    shown = {usable[int(k)] for k in np.unique(np.linspace(0, len(usable) - 1, min(overlay_frames, len(usable)))
                                                .round())} if usable and overlay is not None else set()
    cams = sorted({int(c) for c in np.linspace(0, inp.n_cameras, max(1, overlay_cameras), endpoint=False)})
    for s in usable:
        q = expand_joints(out.js_q[js_index[s]], names, dip_ratio=profile.dip_coupling)
        est = renderer.render(hand_primitives(profile, q, wrist_of[s]))
        ax = [silhouette_and_xor(e, i) for e, i in zip(est, masks[s])]
        rows_a.append([a for a, _ in ax])
        rows_x.append([x for _, x in ax])
        if s in shown and overlay is not None:
            overlay.append((f"t = {(s - int(stamps[0])) / 1e9:.2f} s", [(c, masks[s][c], est[c]) for c in cams]))
    if not rows_a:
        return {}
    ands, xors = np.array(rows_a), np.array(rows_x)
    res: dict[str, Any] = {f"cam{i}": {"and": float(np.nanmean(ands[:, i])), "xor": float(np.nanmean(xors[:, i]))}
                           for i in range(inp.n_cameras)}
    res["frames"] = int(len(rows_a))
    return res


# --------------------------------------------------------------------------------------------------- replay

class SilenceWatch:
    """Gives up a lock-step replay that the graph does not answer, from the times the player releases sets.

    The lock-step gate releases set ``k`` once one of the ``window`` sets before it is answered, or once the oldest
    of them timed out (``lockstep_timeout``, or the warm-up before the first answer).  A release clearly sooner
    than ``timeout_s`` (by 10 %, at least 50 ms: the hook sees a set after it was published) after set
    ``k - window`` went out therefore proves an answer; when ``give_up_s`` pass without such proof,
    :attr:`gave_up` is set and so is ``stop`` (the player then stops sending).
    """

    def __init__(self, give_up_s: float, timeout_s: float, window: int, stop: threading.Event,
                 now: Callable[[], float] = time.monotonic) -> None:
        self.give_up_s = give_up_s
        self.proof_s = timeout_s - max(0.05, 0.1 * timeout_s)
        self.window = max(1, int(window))
        self.stop = stop
        self.now = now
        self.sent: list[float] = []
        self.answered_at: float | None = None
        self.gave_up = False

    def __call__(self, frame: Frame) -> None:
        """The player's progress hook: note each set as it goes out."""
        if not frame.is_set:
            return
        t = self.now()
        self.sent.append(t)
        k = len(self.sent) - 1
        if self.answered_at is None or (k >= self.window and t - self.sent[k - self.window] < self.proof_s):
            self.answered_at = t
        if t - self.answered_at >= self.give_up_s and not self.gave_up:
            self.gave_up = True
            self.stop.set()


def _recorder_spec(rec_dir: Path, bag: Path, n_cams: int) -> NodeSpec:
    topics = [t for i in range(n_cams) for t in (C.image_topic(i), C.camera_info_topic(i), C.camera_pose_topic(i))]
    topics += list(OUTPUT_TOPICS)
    return NodeSpec("recorder", [sys.executable, "-m", "hand_eval.recorder_node", "-o", str(rec_dir), "--overwrite",
                                 "--compression", "zstd", "--split", str(RECORD_SPLIT_S), "--tf-static-from", str(bag),
                                 "--topics", *topics])


def replay(bag: Path, outdir: Path, args: argparse.Namespace,
           profile_arg: str | None) -> tuple[InputData, dict[int, float], dict[str, Any]]:
    """Run the graph + recorder, play ``bag`` through it, stop; returns inputs, send times and play stats."""
    inp = read_input(bag)
    rec_dir = outdir / "replay"
    nodes = [n.strip() for n in args.nodes.split(",") if n.strip()]
    specs = graph_specs(nodes, args.params_file, use_sim_time=True) if nodes else []
    for item in args.execs:
        name, sep, cmd = item.partition("=")
        if not sep:
            raise LaunchError(f"--exec expects NAME=COMMAND, got '{item}'")
        specs.append(NodeSpec(name, shlex.split(cmd)))
    names = [s.name for s in specs]                  # an --exec named like a graph node takes its overrides too
    sets = replay_overrides(names, inp.n_cameras, inp.rig, outdir)
    if profile_arg is not None:
        sets += [f"{node}.{param}={profile_arg}" for node, param in PROFILE_PARAMS if node in names]
    apply_overrides(specs, sets + list(args.set))
    specs.append(_recorder_spec(rec_dir, bag, inp.n_cameras))
    outdir.mkdir(parents=True, exist_ok=True)
    cfg = PlayerConfig(rate=args.rate, lockstep=not args.realtime, lockstep_timeout_s=args.lockstep_timeout,
                       lockstep_warmup_s=args.lockstep_warmup, start_offset_s=args.start_offset,
                       duration_s=args.duration, lockstep_window=args.lockstep_window)
    bar = _progress(inp.set_stamps, bag.name, args.no_progress)
    stop = threading.Event()
    give_up = max(args.give_up, args.lockstep_warmup + args.lockstep_timeout)
    watch = SilenceWatch(give_up, args.lockstep_timeout, args.lockstep_window, stop)

    def progress(frame: Frame) -> None:
        if frame.is_set:
            bar.update(1)
            if not args.realtime:
                watch(frame)

    with open(outdir / "graph.log", "w", encoding="utf-8") as graph_log:
        session = ReplaySession(bag, specs, cfg, graph_log, where=lambda: f"see {outdir / 'graph.log'}",
                                startup_timeout=args.startup_timeout, shutdown_timeout=args.shutdown_timeout,
                                drain_s=args.drain_s, progress=progress, diagnostics=True,
                                final_diagnostics=(RETARGETER_STATUS,))
        try:
            res = session.run(stop)
        finally:
            bar.close()
    if watch.gave_up:
        raise MetricsError(f"the graph answered none of the {len(watch.sent)} sets sent in the last "
                           f"{give_up:.0f} s of {bag}; gave up (--give-up); see {outdir / 'graph.log'}")
    if res.exit_codes.get("recorder", 0) != 0:
        raise NodeDiedError(f"the recorder exited with {_exit(res.exit_codes['recorder'])}; "
                            f"see {outdir / 'graph.log'}")
    stats = res.stats
    last = res.diagnostics.get(RETARGETER_STATUS, [])
    info = {"acked": stats.acked, "lockstep_timeouts": stats.timeouts, "wall_s": stats.wall_s,
            "sets_per_s": stats.sets_per_s, "arrivals": res.arrivals,
            "retargeter_status": last[-1][1] if last else None}
    return inp, dict(stats.sent_wall), info


def _exit(code: int) -> str:
    return describe_exit(code)


def _progress(stamps: Sequence[int], name: str, disable: bool) -> Any:
    from tqdm import tqdm

    return tqdm(total=len(stamps), desc=f"replay {name}", unit="set", disable=disable, file=sys.stderr,
                leave=False)


def run_calibration(calib_bag: Path, name: str, outdir: Path, timeout_s: float = 240.0) -> Path:
    """``hand-calib CALIB_BAG --name NAME --out-dir DIR``; returns the profile YAML it wrote."""
    pdir = outdir / "profiles"
    pdir.mkdir(parents=True, exist_ok=True)
    cmd = [sys.executable, "-m", "hand_calib.cli", str(calib_bag), "--name", name, "--out-dir", str(pdir), "--force",
           "--quiet"]
    try:
        res = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s)
    except subprocess.TimeoutExpired:
        raise LaunchError(f"calibration of {calib_bag} took more than {timeout_s:.0f} s") from None
    (outdir / "calibration.log").write_text(res.stdout + res.stderr, encoding="utf-8")
    if res.returncode != 0:
        tail = (res.stderr or res.stdout).strip().splitlines()[-1:] or [""]
        raise LaunchError(f"hand-calib failed ({_exit(res.returncode)}): {tail[0]}")
    prof = pdir / f"{name}.yaml"
    if not prof.is_file():
        raise LaunchError(f"hand-calib finished but wrote no {prof}")
    return prof


def calibration_errors(calib_prof: HandProfile, calib_bag: Path) -> dict[str, float]:
    """|estimated - true| link lengths (mm) against the calibration bag's ground-truth profile."""
    inp_yaml = read_input(calib_bag).gt_profile_yaml
    if inp_yaml is None:
        raise MetricsError(f"{calib_bag} has no {C.GT_PROFILE_TOPIC}; cannot score the calibration")
    truth = profile_from_yaml(inp_yaml, f"{calib_bag}:{C.GT_PROFILE_TOPIC}")
    errs = link_errors(_profile_links(calib_prof), _profile_links(truth))
    out = {k: v * 1000.0 for k, v in errs.items()}
    vals = list(out.values())
    out["mean"] = float(np.mean(vals))
    out["max"] = float(np.max(vals))
    return out


def evaluate_bag(bag: Path, outdir: Path, args: argparse.Namespace, profile_arg: str | None,
                 calib: dict[str, float] | None, thresholds: dict[str, tuple[str, float]] | None) -> dict[str, Any]:
    """Replay, score and report one bag; returns its metrics (with ``check`` failures listed)."""
    inp, sent, info = replay(bag, outdir, args, profile_arg)
    out = read_output(outdir / "replay")
    profile = _render_profile(profile_arg, inp)
    arrivals = info.pop("arrivals")
    status = info.pop("retargeter_status")
    m, plots = score(inp, out, sent, profile, bag, args.silhouette_frames, arrivals, _joint_selection(args.joints),
                     status)
    if inp.set_stamps:
        lo = inp.set_stamps[0] + int(args.start_offset * 1e9)
        hi = lo + int(args.duration * 1e9) if args.duration is not None else None
        m["sets_in_window"] = sum(1 for st in inp.set_stamps if st >= lo and (hi is None or st <= hi))
    m.update({"bag": bag.name, "mode": "lock-step" if not args.realtime else f"rate {args.rate:g}",
              "profile": profile_arg or "node default", **info})
    m["lockstep_timeouts"] = info["lockstep_timeouts"]
    m["joint_states_malformed"] = out.malformed
    if out.malformed:
        print(f"[hand-eval] warning: {out.malformed} joint-state message(s) skipped: they name joints outside the "
              "hand's set (another graph on the same ROS_DOMAIN_ID?)", file=sys.stderr)
    if calib is not None:
        m["calibration_link_err_mm"] = calib
    if thresholds:
        m["check"] = check_metrics(m, thresholds)
    write_report(outdir, m, plots)
    return m


def _joint_selection(spec: str) -> list[str] | None:
    """--joints: 'tracked' -> the tracker's default DOF, 'all' -> None, else a validated comma list."""
    if spec == "all":
        return None
    if spec == "tracked":
        return list(DEFAULT_TRACKED_JOINTS)
    names = [n.strip() for n in spec.split(",") if n.strip()]
    bad = [n for n in names if n not in JOINT_NAMES]
    if bad or not names:
        raise MetricsError(f"--joints: unknown joint(s) {bad or spec!r}; use 'tracked', 'all' or names from "
                           "hand_msgs_py.skeleton.JOINT_NAMES")
    return names


def _render_profile(profile_arg: str | None, inp: InputData) -> HandProfile | None:
    """The hand the tracker used, for rendering its estimate (falls back to the bag's true profile)."""
    try:
        if profile_arg is not None:
            return load_profile(profile_arg)
        if inp.gt_profile_yaml is not None:
            return profile_from_yaml(inp.gt_profile_yaml, C.GT_PROFILE_TOPIC)
    except HandMsgsError as exc:
        raise MetricsError(f"cannot load profile {profile_arg!r} to render the estimate: {exc}") from None
    return None


def build_parser() -> argparse.ArgumentParser:
    """Arguments of ``hand-eval``."""
    p = argparse.ArgumentParser(prog="hand-eval", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog=__doc__.split("\n\n", 1)[1])
    p.add_argument("bags", nargs="+", type=Path, help="rosbag2 bag directories with ground truth")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--profile", default=None, help="tracker profile: built-in name or a YAML path")
    g.add_argument("--calibrate", type=Path, default=None, metavar="CALIB_BAG",
                   help="calibrate from this bag first (hand-calib) and track with the result")
    p.add_argument("--name", default="user1", help="profile name for --calibrate (default user1)")
    p.add_argument("-o", "--outdir", type=Path, default=Path("out"), help="output directory (default out/)")
    p.add_argument("--check", type=Path, default=None, metavar="THRESHOLDS.yaml",
                   help="exit 6 naming each metric that misses its threshold")
    m = p.add_mutually_exclusive_group()
    m.add_argument("--lockstep", action="store_true", help="lock-step replay (the default)")
    m.add_argument("--rate", type=float, default=None, help="replay at this rate factor of real time instead")
    p.add_argument("--lockstep-timeout", type=float, default=2.0, help="seconds before a set counts as dropped")
    p.add_argument("--lockstep-warmup", type=float, default=15.0,
                   help="seconds the sets sent before the graph's first answer may take (tracker initialization)")
    p.add_argument("--give-up", type=float, default=60.0, metavar="S",
                   help="lock-step: stop a replay after S seconds in which the graph answered no set, exit 5 "
                        "(at least --lockstep-warmup + --lockstep-timeout; default 60)")
    p.add_argument("--lockstep-window", type=int, default=1,
                   help="sets in flight unanswered (default 1: strict lock-step; more pipelines the graph)")
    p.add_argument("--start-offset", type=float, default=0.0, help="skip the first S seconds of each bag")
    p.add_argument("--duration", type=float, default=None, help="replay only S seconds of each bag")
    p.add_argument("--joints", default="tracked",
                   help="joints scored: 'tracked' (the tracker's default 16 DOF), 'all' (29) or a comma list")
    p.add_argument("--params-file", type=Path, default=None, help="graph params YAML (default config/graph.yaml)")
    p.add_argument("--nodes", default=",".join(DEFAULT_GRAPH), help="graph nodes to start")
    p.add_argument("--set", action="append", default=[], metavar="NODE.PARAM=VALUE", help="parameter override")
    p.add_argument("--exec", dest="execs", action="append", default=[], metavar="NAME=COMMAND",
                   help="an extra graph process (as hand-launch --exec)")
    p.add_argument("--silhouette-frames", type=int, default=12, help="frames rendered for AND/XOR (default 12)")
    p.add_argument("--startup-timeout", type=float, default=90.0, help="seconds for the graph to come up")
    p.add_argument("--shutdown-timeout", type=float, default=5.0, help="SIGINT grace per process at the end")
    p.add_argument("--drain", dest="drain_s", type=float, default=0.5, help="seconds to wait for late outputs")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``hand-eval``."""
    args = build_parser().parse_args(argv)
    apply_dds_profile()
    args.realtime = args.rate is not None
    args.rate = args.rate if args.rate is not None else 1.0
    try:
        if args.rate <= 0:
            raise PlayerError(f"--rate must be > 0, got {args.rate}")
        thresholds = load_thresholds(args.check) if args.check else None
        if args.give_up <= 0:
            raise PlayerError(f"--give-up must be > 0 s, got {args.give_up}")
        carver = "carver" in [n.strip() for n in args.nodes.split(",")]
        for b in args.bags:
            if not b.exists():
                raise PlayerError(f"bag {b} does not exist")
            check_input_bag(b, carver)
        if args.calibrate is not None:
            check_calibration_bag(args.calibrate)
        check_output_dir(args.outdir, args.bags, args.calibrate is not None)
        args.outdir.mkdir(parents=True, exist_ok=True)
        profile_arg = args.profile
        calib = None
        if args.calibrate is not None:
            print(f"[hand-eval] calibrating {args.name} from {args.calibrate}", file=sys.stderr, flush=True)
            prof_path = run_calibration(args.calibrate, args.name, args.outdir)
            profile_arg = str(prof_path)
            calib = calibration_errors(load_profile(prof_path), args.calibrate)
        results = []
        for bag in args.bags:
            out = args.outdir if len(args.bags) == 1 else args.outdir / bag.name
            t0 = time.monotonic()
            m = evaluate_bag(bag, out, args, profile_arg, calib, thresholds)
            print(f"[hand-eval] {bag.name}: {m['sets_sent']} sets in {time.monotonic() - t0:.1f} s -> "
                  f"{out / 'report.html'}", file=sys.stderr, flush=True)
            results.append(m)
        print(summary_text(results))
        if len(results) > 1:
            table = md_table([h for h, _ in SUMMARY_COLUMNS], summary_rows(results))
            links = "\n".join(f"- [{m['bag']}]({m['bag']}/report.html)" for m in results)
            atomic_write_text(args.outdir / "summary.md", f"# hand-eval summary\n\n{table}\n\n{links}\n",
                              overwrite=True)
        fails = [f"{m['bag']}: {line}" for m in results for line in m.get("check", [])]
        if fails:
            raise CheckFailedError("check failed:\n  " + "\n  ".join(fails))
        return 0
    except HandEvalError as exc:
        print(f"hand-eval: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("hand-eval: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
