"""``python -m hand_lab.bench.retarget``: hand_retarget's per-frame cost, fingertip vector error and limit saturation.

Per shipped robot hand and mode, on the simulator's motions A, B and C (hand_sim.motions), the full core pipeline
(name matching -> solver -> safety filter, on a simulated clock = the motion's stamps) runs frame by frame:

* ``joint_map_ms`` / ``vector_ms``: median wall time per frame (ms); CPU time is reported too, because on a shared
  machine the wall time includes waiting for a core.  ``vector_scipy_ms`` is the same vector objective solved by
  ``scipy.optimize.least_squares`` (trf), for comparison with the default projected LM.
* ``fingertip_err_mm``: mean distance (mm) between each robot vector (task - origin link) of the solver's output and
  its scaled human target, over frames whose targets are *reachable*: every target of the frame lies within
  ``--reach-tol`` of the robot's sampled vector workspace (``--samples`` uniform configurations inside the URDF
  limits, one KD-tree per vector pair).  ``fingertip_err_all_mm`` is the same over all frames, and
  ``reachable_share`` says how many frames counted.
* ``at_limit_share``: the share of commanded joint values (after the safety filter) within 1e-6 rad of a position
  limit.

Real robot hands (``--real-hands``: the shipped configs whose models come from the pinned description packages,
requirements-assets.txt) run in vector mode:

* ``real_hands_loaded`` / ``real_hands_failed``: configs that loaded and retargeted every frame, and those that did
  not (their errors go to stderr); ``tip_err_mm_<hand>``: the mean fingertip-vector error (mm) over all frames, and
  ``real_hands_tip_err_mm_median`` its median over the real hands.
* ``limit_violations``: commanded values, and values of coupled (mimic) joints computed from them, outside their
  position limits by more than 1e-9, plus steps larger than ``v_max * dt``, over every hand and frame.
* ``accel_rad_s2_mean``: mean |joint acceleration| (second difference of the commands / dt^2, within each motion)
  with the default one-euro filter, averaged over the hands (per hand in ``accel_rad_s2``, without the filter in
  ``accel_rad_s2_unfiltered``).  ``accel_rad_s2_lagfree_2hz`` is the unfiltered commands smoothed by a zero-phase
  (forward-backward, so non-causal and lag-free) second-order Butterworth at 2 Hz: a reference for how much
  acceleration the retargeted motion itself carries, which no online filter within the latency budget removes.
* ``filter_latency_ms``: the largest, over the hands, of the latency the filter adds: the delay tau that best
  aligns the filtered commands with the unfiltered ones, y(t) ~ x(t - tau), searched in 0.25 ms steps (per hand in
  ``filter_latency_ms_per_hand``).

``--quick`` uses 20 000 workspace samples and skips the scipy comparison (the motions stay the same: shorter
motions would be faster ones, and the accelerations would not compare).

The table goes first; the JSON object is the last line.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy.signal import butter, filtfilt
from scipy.spatial import cKDTree

from hand_msgs_py.profile import HandProfile, load_profile
from hand_msgs_py.skeleton import JOINT_NAMES
from hand_retarget.config import RobotHandConfig, load_config
from hand_retarget.errors import RetargetError
from hand_retarget.retarget import Retargeter
from hand_retarget.solvers import VectorSolver
from hand_retarget.urdf import KinematicTree
from hand_sim.motions import Motion, motion_a, motion_b, motion_c

HANDS = ("allegro_like", "five_finger")
REAL_HANDS = ("shadow_hand", "adroit_hand", "f5d6_right", "f5d6_left", "allegro_hand", "leap_hand", "ability_hand",
              "inspire_hand", "schunk_svh_hand", "fourier_hand", "fourier_hand_6dof", "allegro_hand_left",
              "fourier_hand_left")
"""Shipped configs of real robot hands (models from the pinned description packages)."""
LAG_STEP_S = 0.00025
MAX_LAG_S = 0.1


def added_latency_ms(reference: np.ndarray, filtered: np.ndarray, dt: float, skip_s: float = 0.2) -> float:
    """Delay (ms) that best aligns ``filtered`` (F, n) with ``reference`` (F, n) sampled every ``dt``: the tau in
    [0, 100 ms] minimizing the mean squared difference between filtered(t) and reference(t - tau) (linear
    interpolation), ignoring the first ``skip_s`` seconds (the filter's start)."""
    x, y = np.asarray(reference, dtype=float), np.asarray(filtered, dtype=float)
    t = np.arange(len(x)) * dt
    keep = t >= skip_s
    best_tau, best_err = 0.0, float("inf")
    for tau in np.arange(0.0, MAX_LAG_S, LAG_STEP_S):
        shifted = np.stack([np.interp(t - tau, t, x[:, j]) for j in range(x.shape[1])], axis=1)
        err = float(np.mean((y[keep] - shifted[keep]) ** 2))
        if err < best_err:
            best_tau, best_err = float(tau), err
    return 1e3 * best_tau


def mean_abs_accel(commands: np.ndarray, dt: float) -> float:
    """Mean |second difference| / dt^2 of (F, n) commands sampled every ``dt`` (rad/s^2)."""
    c = np.asarray(commands, dtype=float)
    return float(np.mean(np.abs(np.diff(c, 2, axis=0)))) / dt ** 2 if len(c) > 2 else float("nan")


def limit_violations(cfg: RobotHandConfig, commands: np.ndarray, dt: float) -> int:
    """Commanded and coupled joint values outside their limits (> 1e-9), plus steps beyond ``v_max * dt``."""
    c = np.asarray(commands, dtype=float)
    tree = KinematicTree(cfg.model)
    moving = [i for i, n in enumerate(tree.joint_names) if cfg.model.joints[n].moving]
    full = tree.full_joints(c)[:, moving]
    lo = np.array([cfg.model.joints[tree.joint_names[i]].lower for i in moving])
    hi = np.array([cfg.model.joints[tree.joint_names[i]].upper for i in moving])
    pos = int(np.sum((full < lo - 1e-9) | (full > hi + 1e-9)))
    rate = int(np.sum(np.abs(np.diff(c, axis=0)) > cfg.v_max * dt + 1e-9)) if len(c) > 1 else 0
    return pos + rate


def _r(x: float, nd: int = 3) -> float | None:
    """Round for the JSON line; NaN (nothing to measure) becomes null, which JSON can carry."""
    x = float(x)
    return round(x, nd) if np.isfinite(x) else None


def _motions(fps: float, duration: float) -> list[Motion]:
    """The simulator's motions A, B and C."""
    return [motion_a(fps=fps, duration=duration), motion_b(fps=fps, duration=duration),
            motion_c(fps=fps, duration=duration)]


def reachable_mask(solver: VectorSolver, targets: np.ndarray, samples: int, tol: float, seed: int = 0) -> np.ndarray:
    """(F,) True where every (K, 3) target of a frame lies within ``tol`` m of the sampled robot vector workspace."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(solver.lower, solver.upper, size=(samples, len(solver.joints)))
    vecs = np.concatenate([solver.robot_vectors(chunk) for chunk in np.array_split(q, max(1, samples // 20000))])
    ok = np.ones(targets.shape[0], dtype=bool)
    for k in range(targets.shape[1]):
        d, _ = cKDTree(vecs[:, k]).query(targets[:, k], k=1)
        ok &= d <= tol
    return ok


def run_mode(cfg: RobotHandConfig, mode: str, motions: list[Any], profile: HandProfile, backend: str = "lm"
             ) -> dict[str, Any]:
    """Run one hand/mode over the motions; return timings, commands, solver outputs and targets."""
    t_now = [0.0]
    rt = Retargeter(cfg, lambda: t_now[0], mode, profile, backend)
    wall, cpu, cmds, sols, tgts = [], [], [], [], []
    names = list(JOINT_NAMES)
    for m in motions:
        if isinstance(rt.solver, VectorSolver):
            rt.solver.reset()
        for k in range(len(m.t)):
            t_now[0] += 1.0 / 30.0 if k == 0 else float(m.t[k] - m.t[k - 1])
            w0, c0 = time.perf_counter(), time.thread_time()
            cmd = rt.process(names, m.q[k], t_now[0])
            cpu.append(time.thread_time() - c0)
            wall.append(time.perf_counter() - w0)
            if cmd is not None:
                cmds.append(cmd)
            if rt.last_target is not None:
                sols.append(rt.last_target)
            if isinstance(rt.solver, VectorSolver):
                tgts.append(rt.solver.human_targets(m.q[k])[0])
    out: dict[str, Any] = {"wall_ms": 1e3 * float(np.median(wall)), "cpu_ms": 1e3 * float(np.median(cpu)),
           "p90_ms": 1e3 * float(np.percentile(wall, 90)), "frames": len(wall), "cmds": np.array(cmds)}
    c = out["cmds"]
    out["at_limit_share"] = float(np.mean((np.abs(c - cfg.lower) < 1e-6) | (np.abs(c - cfg.upper) < 1e-6)))
    out["sols"], out["targets"], out["solver"] = np.array(sols), np.array(tgts), rt.solver
    return out


def smoothness(cfg: RobotHandConfig, motions: list[Motion], profile: HandProfile, filtered: dict[str, Any]
               ) -> dict[str, float]:
    """Acceleration with and without the default filter, the latency it adds, and limit violations (vector mode)."""
    raw = run_mode(cfg.replace(safety={"filter_min_cutoff_hz": 0.0, "lowpass_cutoff_hz": 0.0}), "vector", motions,
                   profile)
    acc_f, acc_r, acc_z, lags, viol = [], [], [], [], 0
    start = 0
    for m in motions:
        n = len(m.t)
        dt = float(np.median(np.diff(m.t)))
        f_c, r_c = filtered["cmds"][start:start + n], raw["cmds"][start:start + n]
        acc_f.append(mean_abs_accel(f_c, dt))
        acc_r.append(mean_abs_accel(r_c, dt))
        b, a = butter(2, 2.0 * 2.0 * dt)                        # 2 Hz, as a fraction of the Nyquist rate
        acc_z.append(mean_abs_accel(filtfilt(b, a, r_c, axis=0), dt) if n > 9 else float("nan"))
        lags.append(added_latency_ms(r_c, f_c, dt))
        viol += limit_violations(cfg, f_c, dt)
        start += n
    return {"accel": float(np.mean(acc_f)), "accel_raw": float(np.mean(acc_r)), "accel_lagfree": float(np.mean(acc_z)),
            "lag_ms": float(np.mean(lags)), "violations": viol}


def main(argv: Sequence[str] | None = None) -> int:
    """Run the benchmark and print the table, then the JSON line."""
    ap = argparse.ArgumentParser(prog="python -m hand_lab.bench.retarget", description=__doc__.split("\n")[0])
    ap.add_argument("--hands", nargs="+", default=list(HANDS), help="robot configs (built-in names or YAML paths)")
    ap.add_argument("--profile", default="user1", help="human profile (built-in name or YAML)")
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--duration", type=float, default=4.0, help="seconds per motion")
    ap.add_argument("--samples", type=int, default=200000, help="workspace samples for the reachability test")
    ap.add_argument("--reach-tol", type=float, default=0.005, help="reachability tolerance (m)")
    ap.add_argument("--no-scipy", action="store_true", help="skip the scipy least_squares comparison")
    ap.add_argument("--real-hands", nargs="*", default=list(REAL_HANDS),
                    help="real robot hand configs (vector mode only); none: skip them")
    ap.add_argument("--quick", action="store_true", help="2 s per motion, 20000 samples, no scipy")
    args = ap.parse_args(argv)
    if args.quick:
        args.samples, args.no_scipy = min(args.samples, 20000), True
    motions = _motions(args.fps, args.duration)
    profile = load_profile(args.profile)
    res: dict[str, dict[str, float | None]] = {
        k: {} for k in ("joint_map_ms", "vector_ms", "fingertip_err_mm", "joint_map_cpu_ms", "vector_cpu_ms",
                        "vector_p90_ms", "vector_scipy_ms", "fingertip_err_scipy_mm", "fingertip_err_all_mm",
                        "fingertip_err_joint_map_mm", "fingertip_err_p95_mm", "reachable_share",
                        "at_limit_share_joint_map", "at_limit_share_vector", "accel_rad_s2",
                        "accel_rad_s2_unfiltered", "accel_rad_s2_lagfree_2hz", "filter_latency_ms_per_hand")}
    rows = []
    smooth: dict[str, dict[str, float]] = {}
    for hand in args.hands:
        cfg = load_config(hand)
        name = cfg.name
        jm = run_mode(cfg, "joint_map", motions, profile)
        vec = run_mode(cfg, "vector", motions, profile)
        smooth[name] = smoothness(cfg, motions, profile, vec)
        solver: VectorSolver = vec["solver"]
        err = solver.vector_errors(vec["sols"], vec["targets"])            # (F, K) metres
        mask = reachable_mask(solver, vec["targets"], args.samples, args.reach_tol)
        reach_err = err[mask] if mask.any() else np.full((1, err.shape[1]), np.nan)
        jm_err = solver.vector_errors(jm["sols"], vec["targets"])           # the joint map, same targets
        res["fingertip_err_joint_map_mm"][name] = _r(1e3 * float(np.mean(jm_err[mask])) if mask.any() else np.nan)
        res["joint_map_ms"][name] = _r(jm["wall_ms"], 4)
        res["joint_map_cpu_ms"][name] = _r(jm["cpu_ms"], 4)
        res["vector_ms"][name] = _r(vec["wall_ms"], 3)
        res["vector_cpu_ms"][name] = _r(vec["cpu_ms"], 3)
        res["vector_p90_ms"][name] = _r(vec["p90_ms"], 3)
        res["fingertip_err_mm"][name] = _r(1e3 * float(np.mean(reach_err)), 3)
        res["fingertip_err_all_mm"][name] = _r(1e3 * float(np.mean(err)), 3)
        res["fingertip_err_p95_mm"][name] = _r(1e3 * float(np.percentile(reach_err, 95)), 3)
        res["reachable_share"][name] = _r(float(mask.mean()), 3)
        res["at_limit_share_joint_map"][name] = _r(jm["at_limit_share"], 4)
        res["at_limit_share_vector"][name] = _r(vec["at_limit_share"], 4)
        sp_ms = sp_err = float("nan")
        if not args.no_scipy:
            sp = run_mode(cfg, "vector", motions, profile, backend="scipy")
            sp_err_all = sp["solver"].vector_errors(sp["sols"], sp["targets"])
            sp_ms = sp["wall_ms"]
            sp_err = 1e3 * float(np.mean(sp_err_all[mask])) if mask.any() else float("nan")
            res["vector_scipy_ms"][name] = _r(sp_ms, 3)
            res["fingertip_err_scipy_mm"][name] = _r(sp_err, 3)
        rows.append((name, jm, vec, err, reach_err, mask, sp_ms, sp_err, jm_err))
    real: dict[str, dict[str, Any]] = {}
    failed: list[str] = []
    for hand in args.real_hands:
        if hand == "none":
            continue
        try:
            cfg = load_config(hand)
            vec = run_mode(cfg, "vector", motions, profile)
            if len(vec["sols"]) != vec["frames"]:
                raise RetargetError(f"the solver answered {len(vec['sols'])} of {vec['frames']} frames")
        except RetargetError as exc:
            print(f"real hand {hand}: {exc}", file=sys.stderr)
            failed.append(hand)
            continue
        solver = vec["solver"]
        err = solver.vector_errors(vec["sols"], vec["targets"])
        mask = reachable_mask(solver, vec["targets"], args.samples, args.reach_tol)
        smooth[cfg.name] = smoothness(cfg, motions, profile, vec)
        real[cfg.name] = {"vec": vec, "err": err, "mask": mask, "joints": len(cfg.joints)}
        res["vector_ms"][cfg.name] = _r(vec["wall_ms"], 3)
        res["vector_cpu_ms"][cfg.name] = _r(vec["cpu_ms"], 3)
        res["vector_p90_ms"][cfg.name] = _r(vec["p90_ms"], 3)
        res["fingertip_err_all_mm"][cfg.name] = _r(1e3 * float(np.mean(err)), 3)
        res["fingertip_err_mm"][cfg.name] = _r(1e3 * float(np.mean(err[mask])) if mask.any() else np.nan, 3)
        res["reachable_share"][cfg.name] = _r(float(mask.mean()), 3)
        res["at_limit_share_vector"][cfg.name] = _r(vec["at_limit_share"], 4)
    for name, sm in smooth.items():
        res["accel_rad_s2"][name] = _r(sm["accel"], 3)
        res["accel_rad_s2_unfiltered"][name] = _r(sm["accel_raw"], 3)
        res["accel_rad_s2_lagfree_2hz"][name] = _r(sm["accel_lagfree"], 3)
        res["filter_latency_ms_per_hand"][name] = _r(sm["lag_ms"], 2)
    tip = {name: 1e3 * float(np.mean(r["err"])) for name, r in real.items()}
    flat: dict[str, Any] = {
        "real_hands_loaded": len(real), "real_hands_failed": len(failed),
        "real_hands_tip_err_mm_median": _r(float(np.median(list(tip.values()))) if tip else np.nan, 3),
        "limit_violations": int(sum(sm["violations"] for sm in smooth.values())),
        "accel_rad_s2_mean": _r(float(np.mean([sm["accel"] for sm in smooth.values()])) if smooth else np.nan, 3),
        "filter_latency_ms": _r(max((sm["lag_ms"] for sm in smooth.values()), default=np.nan), 2)}
    for name, v in tip.items():
        flat[f"tip_err_mm_{name}"] = _r(v, 3)
    print(f"hand_retarget benchmark: motions A, B, C at {args.fps:g} fps x {args.duration:g} s, profile "
          f"{profile.name}; reachable = all targets within {1e3 * args.reach_tol:g} mm of {args.samples} sampled "
          "robot configurations")
    hdr = (f"{'hand':<14}{'jm ms':>8}{'jm cpu':>8}{'vec ms':>8}{'vec cpu':>8}{'vec p90':>8}{'scipy ms':>9}"
           f"{'err mm':>8}{'err all':>8}{'err p95':>8}{'scipy err':>10}{'jm err':>8}{'reach':>7}{'lim jm':>8}"
           f"{'lim vec':>8}")
    print(hdr)
    print("-" * len(hdr))
    for name, jm, vec, err, reach_err, mask, sp_ms, sp_err, jm_err in rows:
        jm_r = 1e3 * float(np.mean(jm_err[mask])) if mask.any() else float("nan")
        print(f"{name:<14}{jm['wall_ms']:>8.3f}{jm['cpu_ms']:>8.3f}{vec['wall_ms']:>8.3f}{vec['cpu_ms']:>8.3f}"
              f"{vec['p90_ms']:>8.3f}{sp_ms:>9.3f}{1e3 * np.mean(reach_err):>8.2f}{1e3 * np.mean(err):>8.2f}"
              f"{1e3 * np.percentile(reach_err, 95):>8.2f}{sp_err:>10.2f}{jm_r:>8.2f}{mask.mean():>7.2f}"
              f"{jm['at_limit_share']:>8.3f}{vec['at_limit_share']:>8.3f}")
    if real or failed:
        print(f"\nreal robot hands (vector mode, default filter); failed: {', '.join(failed) or 'none'}")
        hdr = (f"{'hand':<14}{'joints':>7}{'vec ms':>8}{'vec cpu':>8}{'tip err':>8}{'reach':>7}{'err reach':>10}"
               f"{'accel':>8}{'raw acc':>8}{'2Hz acc':>8}{'lag ms':>8}")
        print(hdr)
        print("-" * len(hdr))
        for name, r in real.items():
            sm, mask, err = smooth[name], r["mask"], r["err"]
            er = 1e3 * float(np.mean(err[mask])) if mask.any() else float("nan")
            print(f"{name:<14}{r['joints']:>7}{r['vec']['wall_ms']:>8.3f}{r['vec']['cpu_ms']:>8.3f}"
                  f"{1e3 * np.mean(err):>8.2f}{mask.mean():>7.2f}{er:>10.2f}{sm['accel']:>8.2f}"
                  f"{sm['accel_raw']:>8.2f}{sm['accel_lagfree']:>8.2f}{sm['lag_ms']:>8.2f}")
    print(f"filter: limit violations {flat['limit_violations']}, mean |accel| {flat['accel_rad_s2_mean']} rad/s^2, "
          f"added latency <= {flat['filter_latency_ms']} ms")
    res.update(flat)
    print(json.dumps(res, sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
