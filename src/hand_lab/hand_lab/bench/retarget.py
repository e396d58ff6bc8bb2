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
from scipy.spatial import cKDTree

from hand_msgs_py.profile import HandProfile, load_profile
from hand_msgs_py.skeleton import JOINT_NAMES
from hand_retarget.config import RobotHandConfig, load_config
from hand_retarget.retarget import Retargeter
from hand_retarget.solvers import VectorSolver
from hand_sim.motions import Motion, motion_a, motion_b, motion_c

HANDS = ("allegro_like", "five_finger")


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
    args = ap.parse_args(argv)
    motions = _motions(args.fps, args.duration)
    profile = load_profile(args.profile)
    res: dict[str, dict[str, float | None]] = {
        k: {} for k in ("joint_map_ms", "vector_ms", "fingertip_err_mm", "joint_map_cpu_ms", "vector_cpu_ms",
                        "vector_p90_ms", "vector_scipy_ms", "fingertip_err_scipy_mm", "fingertip_err_all_mm",
                        "fingertip_err_joint_map_mm", "fingertip_err_p95_mm", "reachable_share",
                        "at_limit_share_joint_map", "at_limit_share_vector")}
    rows = []
    for hand in args.hands:
        cfg = load_config(hand)
        name = cfg.name
        jm = run_mode(cfg, "joint_map", motions, profile)
        vec = run_mode(cfg, "vector", motions, profile)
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
    print(json.dumps(res, sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
