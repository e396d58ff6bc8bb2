"""``python -m hand_lab.bench.dex_retargeting``: the project's vector retargeter and dex-retargeting 0.5.0 side by
side, on identical input.

dex-retargeting (PyPI ``dex-retargeting``; pinocchio, nlopt and torch) is not a dependency of the project: it lives
in a separate venv that ``scripts/compare_env.sh`` builds (default ``/opt/dexvenv``, with the project's packages
installed editable next to it), and this module runs there::

    bash scripts/compare_env.sh
    /opt/dexvenv/bin/python -m hand_lab.bench.dex_retargeting [--hands NAME ...] [--duration S]

Per robot config (default: the real hands of :data:`hand_lab.bench.retarget.REAL_HANDS` plus ``allegro_like`` and
``five_finger``), both retargeters get the same task:

* the same model: dex-retargeting loads the config's URDF itself (``RetargetingConfig.build``: yourdfpy, then
  pinocchio; ``<mimic>`` joints through its kinematic adaptor).  It reads URDF only, so for an MJCF hand it gets
  :func:`model_to_urdf` of the project's parse of the MJCF (kinematics only: links, joint frames, axes, limits,
  couplings as ``<mimic>``; a continuous joint becomes revolute within the bounds the project uses for it), and a
  URDF hand whose config adds ``points`` (fixed frames used as links) gets its file with those points appended;
  ``dex_model_<hand>`` says which (``urdf``, ``urdf_with_points``, ``urdf_from_mjcf``).  Before any frame, the
  robot vectors of both kinematics are compared at random configurations (``dex_fk_mismatch_mm_<hand>``; a hand
  whose kinematics differ by more than 0.01 mm is not compared);
* the same vector pairs (origin and task links, in config order), the same scale (dex-retargeting's one
  ``scaling_factor`` when the pairs share one scale, else the targets pre-scaled), the same joints
  (``target_joint_names`` = the config's commanded joints) and the same start (mid-range);
* the same input: the simulator's motions A, B and C (hand_sim.motions) at ``--fps`` for ``--duration`` s each, and
  per frame exactly the target vectors the project's solver gets (``VectorSolver.human_targets``: the profile's
  forward kinematics, scaled and rotated into the robot root frame), rotated into dex-retargeting's world frame
  (pinocchio's root; the identity when the URDF is rooted at the config's root link).  Each motion starts afresh
  (dex-retargeting's ``reset`` and its filter's).

dex-retargeting's low-pass filter (``low_pass_alpha`` 0.1, on by default) acts after the optimizer, which warm-starts
from its unfiltered solution; one run therefore gives both outputs: ``dex_*`` keys without ``_filtered`` are the
optimizer's solution (as the project's ``tip_err_mm_<hand>`` is its solver's), ``_filtered`` the default output.

Per hand (JSON keys with the hand's name appended):

* ``tip_err_mm`` / ``dex_tip_err_mm``: the mean fingertip-vector error (mm) of the solvers' solutions over all frames,
  the benchmark's formula (``VectorSolver.vector_errors``: |robot vector at q - target| per pair, evaluated with the
  project's kinematics for both); ``tip_err_mm_filtered`` / ``dex_tip_err_mm_filtered``: the same for what each sends
  by default (the project's command after its safety filter, dex-retargeting's low-passed output), which lags the
  target; ``tip_err_reach_mm`` / ``dex_tip_err_reach_mm``: over the frames whose targets are reachable (the
  benchmark's test, ``--samples``, ``--reach-tol``), ``reachable_share`` how many;
* ``vector_ms`` / ``dex_vector_ms``: median wall time per frame (ms; the project's includes its safety filter,
  dex-retargeting's its low-pass filter), with the CPU time in ``vector_cpu_ms`` / ``dex_vector_cpu_ms``;
* ``accel_rad_s2`` / ``accel_rad_s2_unfiltered`` (the project's command with and without its default filter) and
  ``dex_accel_rad_s2`` / ``dex_accel_rad_s2_filtered``: mean |joint acceleration|, the benchmark's
  ``mean_abs_accel`` within each motion, averaged over the motions;
* ``limit_violations``: the benchmark's count for the project's command (positions outside the limits by more than
  1e-9, coupled joints included, plus steps beyond ``v_max * dt``); ``dex_limit_violations``: position values of the
  dex-retargeting solution (coupled joints included) outside the limits by more than 1e-9 (its bounds are the
  limits widened by 1e-3; a coupled joint follows its leader wherever the leader's bounds allow), of them
  ``dex_limit_violations_coupled`` on coupled joints, with ``dex_outside_share`` (of all values) and
  ``dex_limit_excess_max_rad``; ``dex_rate_violations``: steps of its default (filtered) output beyond
  ``v_max * dt`` (it has no rate limit).

What stays different is each retargeter's own method: dex-retargeting minimises the mean Huber loss (delta 2 cm) of
the unweighted vector distances plus ``4e-3 |q - q_last|^2`` with nlopt's SLSQP (float32 in and out), the project the
weighted squared distances (``weight`` per pair) plus its smoothness term with a projected Levenberg-Marquardt.  On
targets the robot cannot reach, the mean distance that ``tip_err_mm`` reports favours the former's near-L1 loss and
equal weights.

Over the hands: ``dex_hands_compared``, ``dex_hands_skipped`` (each with one line on stderr saying why),
``tip_err_le_dex`` (hands where the project's error is at most dex-retargeting's),
``real_hands_tip_err_mm_median`` / ``dex_real_hands_tip_err_mm_median`` (the real hands compared),
``dex_retargeting_version``, and ``loadavg_1min`` / ``loadavg_1min_end`` (the machine's load before and after: the
times are wall and CPU times on a possibly shared machine).  The table goes first; the JSON object is the last line.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

import numpy as np
from numpy.typing import NDArray

from hand_msgs_py.profile import HandProfile, load_profile
from hand_msgs_py.transforms import matrix_to_rpy
from hand_retarget.config import RobotHandConfig, load_config
from hand_retarget.errors import RetargetError
from hand_retarget.models import is_urdf
from hand_retarget.solvers import VectorSolver
from hand_retarget.urdf import KinematicTree, RobotModel
from hand_sim.motions import Motion

from ..errors import BenchError
from .retarget import HANDS, REAL_HANDS, _motions, _r, mean_abs_accel, reachable_mask, run_mode, smoothness

F64 = NDArray[np.float64]
DEX_VERSION = "0.5.0"
"""The dex-retargeting release compared against (scripts/compare_env.sh installs it)."""
LOW_PASS_ALPHA = 0.1
"""dex-retargeting's default ``low_pass_alpha``."""
FK_TOL_M = 1e-5
"""Largest robot-vector disagreement (m) between the two kinematics for a hand to be compared."""
LIMIT_TOL = 1e-9
"""A joint value beyond a limit by more than this counts as a violation (the benchmark's tolerance)."""
DEX_ERRORS = (ValueError, RuntimeError, NotImplementedError, KeyError, IndexError, OSError, AttributeError)
"""What dex-retargeting, yourdfpy and pinocchio raise on a model they cannot take."""


class DexUnavailableError(BenchError):
    """dex-retargeting cannot be imported in this interpreter (it lives in its own venv)."""


class DexHandError(BenchError):
    """dex-retargeting cannot take this hand (unreadable model, kinematics that disagree, unsupported joints)."""


def _f(x: float) -> str:
    """A float as URDF text, exactly (17 significant digits)."""
    return f"{float(x):.17g}"


def model_to_urdf(model: RobotModel) -> str:
    """A kinematics-only URDF of a parsed model: every link, every joint's frame, axis and limits, couplings as
    ``<mimic>`` (a velocity or effort the model lacks is written as 0, "not given").  It lets a URDF-only tool load an
    MJCF hand with the kinematics the project uses; a continuous joint is written as revolute within the project's
    bounds for it (one position coordinate, as the project)."""
    lines = [f"<robot name={quoteattr(model.name)}>"]
    lines += [f"  <link name={quoteattr(link)}/>" for link in model.links]
    for j in model.joints.values():
        jtype = "revolute" if j.type == "continuous" else j.type
        rpy = matrix_to_rpy(j.origin_rotation)
        lines.append(f"  <joint name={quoteattr(j.name)} type={quoteattr(jtype)}>")
        lines.append(f"    <parent link={quoteattr(j.parent)}/>")
        lines.append(f"    <child link={quoteattr(j.child)}/>")
        lines.append(f"    <origin xyz=\"{' '.join(map(_f, j.xyz))}\" rpy=\"{' '.join(map(_f, rpy))}\"/>")
        if jtype != "fixed":
            lines.append(f"    <axis xyz=\"{' '.join(map(_f, j.axis))}\"/>")
            vel = _f(j.velocity) if j.velocity is not None else "0"          # 0: not given (urdfdom wants one)
            eff = _f(j.effort) if j.effort is not None else "0"
            lines.append(f"    <limit lower=\"{_f(j.lower)}\" upper=\"{_f(j.upper)}\" effort=\"{eff}\" "
                         f"velocity=\"{vel}\"/>")
        if j.mimic is not None:
            lines.append(f"    <mimic joint={quoteattr(j.mimic.joint)} multiplier=\"{_f(j.mimic.multiplier)}\" "
                         f"offset=\"{_f(j.mimic.offset)}\"/>")
        lines.append("  </joint>")
    lines.append("</robot>")
    return "\n".join(lines) + "\n"


def urdf_with_points(urdf_text: str, model: RobotModel) -> str | None:
    """The URDF text with the links of ``model`` that it lacks (a config's ``points``: fixed frames on its links)
    appended with their fixed joints, so a URDF-only tool sees them; None when nothing is missing.  Raises
    :class:`DexHandError` when a missing link is not fixed to the model."""
    root = ET.fromstring(urdf_text)
    have = {el.get("name") for el in root.findall("link")}
    missing = [ln for ln in model.links if ln not in have]
    if not missing:
        return None
    extra = ET.fromstring(model_to_urdf(model))
    joints: dict[str, ET.Element] = {}
    for el in extra.findall("joint"):
        child = el.find("child")
        if child is not None:
            joints[child.get("link", "")] = el
    for ln in missing:
        j = joints.get(ln)
        if j is None or j.get("type") != "fixed":
            raise DexHandError(f"link {ln} of the config is not in the URDF and not a fixed point on it")
        root.append(ET.Element("link", {"name": ln}))
        root.append(j)
    return ET.tostring(root, encoding="unicode")


def common_scale(cfg: RobotHandConfig) -> float | None:
    """The scale every vector pair shares (dex-retargeting's single ``scaling_factor``), or None if they differ."""
    scales = {float(p.scale) for p in cfg.pairs}
    return scales.pop() if len(scales) == 1 else None


def position_violations(cfg: RobotHandConfig, commands: F64) -> dict[str, float]:
    """Commanded and coupled (mimic) joint values of (F, n) commands in config joint order outside their position
    limits by more than :data:`LIMIT_TOL`: ``count``, ``coupled`` (how many of them are coupled joints), ``share``
    (of all values) and ``excess`` (the largest, rad)."""
    tree = KinematicTree(cfg.model)
    moving = [i for i, n in enumerate(tree.joint_names) if cfg.model.joints[n].moving]
    full = tree.full_joints(np.asarray(commands, dtype=float))[:, moving]
    joints = [cfg.model.joints[tree.joint_names[i]] for i in moving]
    lo, hi = np.array([j.lower for j in joints]), np.array([j.upper for j in joints])
    coupled = np.array([j.mimic is not None for j in joints], dtype=bool)
    excess = np.maximum(lo - full, full - hi)
    bad = excess > LIMIT_TOL
    return {"count": int(bad.sum()), "coupled": int(bad[:, coupled].sum()),
            "share": float(bad.mean()) if bad.size else 0.0, "excess": float(max(0.0, excess.max(initial=0.0)))}


def rate_violations(cfg: RobotHandConfig, commands: F64, dt: float) -> int:
    """Steps of (F, n) commands larger than ``v_max * dt`` (the project's velocity bound)."""
    c = np.asarray(commands, dtype=float)
    return int(np.sum(np.abs(np.diff(c, axis=0)) > cfg.v_max * dt + LIMIT_TOL)) if len(c) > 1 else 0


@dataclass
class DexHand:
    """dex-retargeting's vector retargeting built for one robot config, mapped onto the config's joints and frame."""

    retargeting: Any
    """dex_retargeting.seq_retarget.SeqRetargeting (with its default low-pass filter)."""
    model_kind: str
    """``urdf`` (the config's own file), ``urdf_with_points`` (that file plus the config's ``points``,
    :func:`urdf_with_points`) or ``urdf_from_mjcf`` (:func:`model_to_urdf` of the project's parse)."""
    index: NDArray[np.intp]
    """Config joint i is dex-retargeting's (pinocchio) joint index[i]."""
    fixed: F64
    """Values of the pinocchio joints that are neither commanded nor coupled (above the config's root)."""
    r_world_root: F64
    """Rotation of the config's root link in dex-retargeting's world frame."""
    scaling: float
    """dex-retargeting's ``scaling_factor``; targets are divided by it before they go in."""
    fk_mismatch_m: float = 0.0

    def step(self, target_root: F64) -> tuple[F64, F64]:
        """One frame: (K, 3) project targets (root frame) -> (optimizer solution, filtered output) in config order."""
        ref = (np.asarray(target_root, dtype=float) @ self.r_world_root.T) / self.scaling
        out = self.retargeting.retarget(ref, fixed_qpos=self.fixed)
        raw = np.asarray(self.retargeting.last_qpos, dtype=float)
        return raw, np.asarray(out, dtype=float)[self.index]

    def reset(self) -> None:
        """Start afresh (mid-range warm start, empty filter), as at the start of each motion."""
        self.retargeting.reset()
        if self.retargeting.filter is not None:
            self.retargeting.filter.reset()


def dex_version() -> str:
    """The installed dex-retargeting version; :class:`DexUnavailableError` when it cannot be imported."""
    try:
        import dex_retargeting  # type: ignore[import-not-found]
    except ImportError as exc:
        raise DexUnavailableError(
            f"dex-retargeting is not importable in {sys.executable} ({exc}); build its venv with "
            "scripts/compare_env.sh and run /opt/dexvenv/bin/python -m hand_lab.bench.dex_retargeting") from exc
    from importlib.metadata import version
    return str(getattr(dex_retargeting, "__version__", None) or version("dex_retargeting"))


def build_dex(cfg: RobotHandConfig, workdir: Path, alpha: float = LOW_PASS_ALPHA, fk_samples: int = 8) -> DexHand:
    """dex-retargeting's SeqRetargeting (vector type) for ``cfg``: same model, pairs, joints and scale; raises
    :class:`DexHandError` (one line) when it cannot take the hand or its kinematics disagree with the project's."""
    dex_version()
    from dex_retargeting.retargeting_config import RetargetingConfig  # type: ignore[import-not-found]

    path = Path(cfg.urdf_path)
    kind = "urdf"
    if not is_urdf(path):
        kind = "urdf_from_mjcf"
        path = workdir / f"{cfg.name}.urdf"
        path.write_text(model_to_urdf(cfg.model), encoding="utf-8")
    else:
        try:
            text = urdf_with_points(path.read_text(encoding="utf-8"), cfg.model)
        except ET.ParseError as exc:
            raise DexHandError(f"{cfg.name}: {path} is not XML ({exc})") from exc
        if text is not None:
            kind = "urdf_with_points"
            path = workdir / f"{cfg.name}.urdf"
            path.write_text(text, encoding="utf-8")
    scale = common_scale(cfg)
    k = len(cfg.pairs)
    spec = {"type": "vector", "urdf_path": str(path), "target_joint_names": list(cfg.joints),
            "target_origin_link_names": [p.origin for p in cfg.pairs],
            "target_task_link_names": [p.task for p in cfg.pairs],
            # the human keypoint indices are dex-retargeting's own convention for its keypoint input; the vectors
            # go in directly here, so they only need the right shape
            "target_link_human_indices": np.zeros((2, k), dtype=int),
            "scaling_factor": 1.0 if scale is None else scale, "low_pass_alpha": alpha}
    saved_tmp = tempfile.tempdir
    try:
        tempfile.tempdir = str(workdir)         # build() writes its processed URDF to a mkdtemp() it never removes
        try:
            rt = RetargetingConfig.from_dict(spec).build()
        finally:
            tempfile.tempdir = saved_tmp
        robot = rt.optimizer.robot
        names = list(robot.dof_joint_names)
        index = np.array([names.index(n) for n in cfg.joints], dtype=np.intp)
        lim = np.asarray(robot.joint_limits, dtype=float)
        fixed_idx = np.asarray(rt.optimizer.idx_pin2fixed, dtype=np.intp)
        fixed = np.clip(np.zeros(len(fixed_idx)), lim[fixed_idx, 0], lim[fixed_idx, 1])
        origin = [robot.get_link_index(p.origin) for p in cfg.pairs]
        task = [robot.get_link_index(p.task) for p in cfg.pairs]
        root = robot.get_link_index(cfg.model.root)

        def vectors(q: F64) -> tuple[F64, F64]:
            full = np.zeros(robot.dof)
            full[fixed_idx] = fixed
            full[index] = q
            if rt.optimizer.adaptor is not None:
                full = rt.optimizer.adaptor.forward_qpos(full)
            robot.compute_forward_kinematics(full)
            o = np.array([robot.get_link_pose(i)[:3, 3] for i in origin])
            t = np.array([robot.get_link_pose(i)[:3, 3] for i in task])
            return t - o, np.asarray(robot.get_link_pose(root)[:3, :3], dtype=float)

        rng = np.random.default_rng(0)
        tree = KinematicTree(cfg.model)
        o_ids, t_ids = tree.link_ids([p.origin for p in cfg.pairs]), tree.link_ids([p.task for p in cfg.pairs])
        worst, r_root = 0.0, np.eye(3)
        for q in rng.uniform(cfg.lower, cfg.upper, size=(fk_samples, len(cfg.joints))):
            v_dex, r_root = vectors(q)
            _, p_ours = tree.fk(q)
            v_ours = p_ours[0, t_ids] - p_ours[0, o_ids]
            worst = max(worst, float(np.max(np.abs(v_dex @ r_root - v_ours))))
    except DEX_ERRORS as exc:
        raise DexHandError(f"dex-retargeting cannot take {cfg.name} ({kind}): {type(exc).__name__}: "
                           f"{str(exc).splitlines()[0] if str(exc) else ''}") from exc
    if worst > FK_TOL_M:
        raise DexHandError(f"{cfg.name}: dex-retargeting's kinematics (pinocchio, {kind}) differ from the project's "
                           f"by {1e3 * worst:.3f} mm in the robot vectors; not compared")
    hand = DexHand(rt, kind, index, fixed, r_root, 1.0 if scale is None else scale, worst)
    hand.reset()
    return hand


def run_dex(hand: DexHand, targets: list[F64]) -> dict[str, Any]:
    """dex-retargeting over the motions' (F, K, 3) targets: solutions, filtered outputs and per-frame times."""
    raw, filt, wall, cpu = [], [], [], []
    for tg in targets:
        hand.reset()
        for t in tg:
            w0, c0 = time.perf_counter(), time.thread_time()
            q, y = hand.step(t)
            cpu.append(time.thread_time() - c0)
            wall.append(time.perf_counter() - w0)
            raw.append(q)
            filt.append(y)
    return {"raw": np.array(raw), "filtered": np.array(filt), "wall_ms": 1e3 * float(np.median(wall)),
            "cpu_ms": 1e3 * float(np.median(cpu))}


def _per_motion_accel(commands: F64, motions: list[Motion]) -> float:
    """The benchmark's mean |acceleration| within each motion, averaged over the motions."""
    out, start = [], 0
    for m in motions:
        n = len(m.t)
        out.append(mean_abs_accel(commands[start:start + n], float(np.median(np.diff(m.t)))))
        start += n
    return float(np.mean(out))


def compare_hand(cfg: RobotHandConfig, motions: list[Motion], profile: HandProfile, workdir: Path, samples: int,
                 reach_tol: float) -> dict[str, Any]:
    """Both retargeters on one hand: the per-hand figures (unrounded), keyed without the hand's name."""
    dex = build_dex(cfg, workdir)
    vec = run_mode(cfg, "vector", motions, profile)
    if len(vec["sols"]) != vec["frames"]:
        raise RetargetError(f"the project's solver answered {len(vec['sols'])} of {vec['frames']} frames")
    sm = smoothness(cfg, motions, profile, vec)
    solver: VectorSolver = vec["solver"]
    targets = [solver.human_targets(m.q) for m in motions]
    if not np.allclose(np.concatenate(targets), vec["targets"], atol=1e-12):
        raise BenchError(f"{cfg.name}: the targets differ from the ones the project's solver got")
    d = run_dex(dex, targets)
    tg = vec["targets"]
    err = solver.vector_errors(vec["sols"], tg)
    cmds = vec["cmds"]
    err_cmd = solver.vector_errors(cmds, tg) if len(cmds) == len(tg) else np.full_like(err, np.nan)
    err_dex = solver.vector_errors(d["raw"], tg)
    err_dex_f = solver.vector_errors(d["filtered"], tg)
    mask = reachable_mask(solver, tg, samples, reach_tol)
    pv = position_violations(cfg, d["raw"])
    rate, start = 0, 0
    for m in motions:
        n = len(m.t)
        rate += rate_violations(cfg, d["filtered"][start:start + n], float(np.median(np.diff(m.t))))
        start += n

    def reach(e: F64) -> float:
        return 1e3 * float(np.mean(e[mask])) if mask.any() else float("nan")

    return {"joints": len(cfg.joints), "dex_model": dex.model_kind, "dex_fk_mismatch_mm": 1e3 * dex.fk_mismatch_m,
            "tip_err_mm": 1e3 * float(np.mean(err)), "tip_err_mm_filtered": 1e3 * float(np.mean(err_cmd)),
            "dex_tip_err_mm": 1e3 * float(np.mean(err_dex)),
            "dex_tip_err_mm_filtered": 1e3 * float(np.mean(err_dex_f)),
            "tip_err_reach_mm": reach(err), "dex_tip_err_reach_mm": reach(err_dex),
            "reachable_share": float(mask.mean()),
            "vector_ms": vec["wall_ms"], "vector_cpu_ms": vec["cpu_ms"],
            "dex_vector_ms": d["wall_ms"], "dex_vector_cpu_ms": d["cpu_ms"],
            "accel_rad_s2": sm["accel"], "accel_rad_s2_unfiltered": sm["accel_raw"],
            "dex_accel_rad_s2": _per_motion_accel(d["raw"], motions),
            "dex_accel_rad_s2_filtered": _per_motion_accel(d["filtered"], motions),
            "limit_violations": sm["violations"], "dex_limit_violations": pv["count"],
            "dex_limit_violations_coupled": pv["coupled"], "dex_outside_share": pv["share"],
            "dex_limit_excess_max_rad": pv["excess"], "dex_rate_violations": rate}


ROUND: dict[str, int | None] = {
    "dex_model": None, "joints": None, "limit_violations": None, "dex_limit_violations": None,
    "dex_limit_violations_coupled": None, "dex_rate_violations": None, "dex_fk_mismatch_mm": 6, "vector_ms": 3,
    "vector_cpu_ms": 3, "dex_vector_ms": 3, "dex_vector_cpu_ms": 3, "dex_outside_share": 4,
    "dex_limit_excess_max_rad": 6, "reachable_share": 3}
"""Digits per figure in the JSON line (None: kept as is); the others get 3."""


def _loadavg() -> float:
    """The 1-minute load average (NaN where /proc/loadavg is not readable)."""
    try:
        return float(Path("/proc/loadavg").read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return float("nan")


def main(argv: Sequence[str] | None = None) -> int:
    """Run the comparison and print the table, then the JSON line."""
    ap = argparse.ArgumentParser(prog="python -m hand_lab.bench.dex_retargeting", description=__doc__.split("\n")[0])
    ap.add_argument("--hands", nargs="+", default=[*REAL_HANDS, *HANDS],
                    help="robot configs (built-in names or YAML paths); default: the real hands, then "
                         f"{', '.join(HANDS)}")
    ap.add_argument("--profile", default="user1", help="human profile (built-in name or YAML)")
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--duration", type=float, default=4.0, help="seconds per motion")
    ap.add_argument("--samples", type=int, default=20000, help="workspace samples for the reachability test")
    ap.add_argument("--reach-tol", type=float, default=0.005, help="reachability tolerance (m)")
    args = ap.parse_args(argv)
    try:
        version = dex_version()
    except DexUnavailableError as exc:
        print(f"dex_retargeting: {exc}", file=sys.stderr)
        return exc.exit_code
    if version != DEX_VERSION:
        print(f"dex_retargeting: dex-retargeting {version} is installed; the documented figures are for "
              f"{DEX_VERSION}", file=sys.stderr)
    load0 = _loadavg()
    motions = _motions(args.fps, args.duration)
    profile = load_profile(args.profile)
    real = set(REAL_HANDS)
    rows: dict[str, dict[str, Any]] = {}
    skipped: list[str] = []
    with tempfile.TemporaryDirectory(prefix="hand_lab-dex-") as tmp:
        for hand in args.hands:
            try:
                cfg = load_config(hand)
                rows[cfg.name] = compare_hand(cfg, motions, profile, Path(tmp), args.samples, args.reach_tol)
            except (RetargetError, BenchError) as exc:
                print(f"hand {hand}: {exc}", file=sys.stderr)
                skipped.append(hand)
    print(f"dex-retargeting {version} vs hand_retarget (vector mode): motions A, B, C at {args.fps:g} fps x "
          f"{args.duration:g} s, profile {profile.name}; identical targets; load {load0:g} "
          f"({os.cpu_count()} CPUs)")
    hdr = (f"{'hand':<16}{'model':>15}{'tip mm':>8}{'dex tip':>8}{'cmd tip':>8}{'dex out':>8}{'reach':>7}"
           f"{'tip rch':>8}{'dex rch':>8}"
           f"{'ms':>7}{'dex ms':>8}{'cpu':>6}{'dex cpu':>8}{'accel':>7}{'raw acc':>8}{'dex acc':>8}{'dex flt':>8}"
           f"{'viol':>6}{'dex >lim':>9}{'dex exc':>9}")
    print(hdr)
    print("-" * len(hdr))
    for name, r in rows.items():
        print(f"{name:<16}{r['dex_model']:>15}{r['tip_err_mm']:>8.2f}{r['dex_tip_err_mm']:>8.2f}"
              f"{r['tip_err_mm_filtered']:>8.2f}{r['dex_tip_err_mm_filtered']:>8.2f}{r['reachable_share']:>7.2f}{r['tip_err_reach_mm']:>8.2f}{r['dex_tip_err_reach_mm']:>8.2f}"
              f"{r['vector_ms']:>7.2f}{r['dex_vector_ms']:>8.2f}{r['vector_cpu_ms']:>6.2f}"
              f"{r['dex_vector_cpu_ms']:>8.2f}{r['accel_rad_s2']:>7.2f}"
              f"{r['accel_rad_s2_unfiltered']:>8.2f}{r['dex_accel_rad_s2']:>8.2f}"
              f"{r['dex_accel_rad_s2_filtered']:>8.2f}{r['limit_violations']:>6d}{r['dex_outside_share']:>9.3f}"
              f"{r['dex_limit_excess_max_rad']:>9.1e}")
    print("tip/dex tip: solutions; cmd tip/dex out: what each sends by default (filtered); rch: reachable frames; "
          "ms/cpu: median wall/CPU time per frame; "
          "accel/raw acc: project with/without its filter; dex acc/dex flt: dex-retargeting without/with its filter; "
          "viol: project limit violations; dex >lim: share of dex values outside the limits, dex exc: by at most (rad)")
    print(f"skipped: {', '.join(skipped) or 'none'}")
    out: dict[str, Any] = {}
    for name, r in rows.items():
        for key, v in r.items():
            nd = ROUND.get(key, 3)
            out[f"{key}_{name}"] = v if key in ROUND and nd is None else _r(v, nd if nd is not None else 3)
    tip_real = [r["tip_err_mm"] for n, r in rows.items() if n in real]
    dex_real = [r["dex_tip_err_mm"] for n, r in rows.items() if n in real]
    out.update({
        "dex_retargeting_version": version, "dex_hands_compared": len(rows), "dex_hands_skipped": skipped,
        "tip_err_le_dex": sum(r["tip_err_mm"] <= r["dex_tip_err_mm"] for r in rows.values()),
        "real_hands_tip_err_mm_median": _r(float(np.median(tip_real)) if tip_real else np.nan),
        "dex_real_hands_tip_err_mm_median": _r(float(np.median(dex_real)) if dex_real else np.nan),
        "loadavg_1min": _r(load0, 2), "loadavg_1min_end": _r(_loadavg(), 2)})
    print(json.dumps(out, sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
