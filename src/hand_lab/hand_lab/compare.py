"""Thesis baselines side by side: calibrated vs generic (uncalibrated quadric) model, UKF vs virtual-force model
fitting, on the same bags.

    hand-lab-compare [BAG ...] [--calibrated PROFILE | --calibrate CALIB_BAG] [--frames N] [--sil-stride K]
                     [-o OUTDIR] [--json]
    python -m hand_lab.compare ...               (the same)

To be independent of the graph's processes, the comparison runs the ROS-free cores in-process, frame by frame:
every frame set of the bag is carved once by hand_carver's offline iterator (the carver node's default
configuration, the same code path as ``hand-carve``), and the same clouds go to each of the four combinations

* ``calibrated_ukf``   -- :class:`hand_ukf.tracker.Tracker` with the calibrated profile,
* ``generic_ukf``      -- the same UKF with :func:`hand_lab.baselines.generic.generic_profile` (the quadric model at
  average dimensions),
* ``calibrated_force`` -- :class:`hand_lab.baselines.force.ForceTracker` (thesis Sec. 3.2) with the calibrated
  profile,
* ``generic_force``    -- the virtual-force fitting with the generic model (the thesis's original system).

The calibrated profile is ``--calibrated`` (a hand-calib output YAML or a built-in name); without it, the bag's
ground-truth profile (``/hand/ground_truth/profile``), i.e. a perfect calibration -- the report says which.

Scores (hand_eval.metrics): per-joint MAE over the joints both estimators track (the UKF's default 16), wrist
errors, and thesis Eq. 3.4/3.5 silhouette AND and XOR/2 per camera, over every ``sil_stride``-th frame: the
estimate is rendered into every camera of the bag's rig and compared with the bag's input silhouette.  As in
Table 3.4 the columns are: the truth pose rendered with the calibrated shape ("Virtual", the ceiling of the
renderer), each calibrated estimate rendered with the calibrated shape, and each generic estimate rendered both
with its own quadrics ("Uncal-Q": the ellipsoids of :mod:`hand_lab.baselines.generic`) and with the calibrated shape
("Uncal-V").  Time per frame is the wall time of each estimator's ``step`` (the carve time is reported once).

Outputs in OUTDIR: ``compare.md`` (tables + plots), ``compare.json``, ``index_pip.png`` (thesis Fig. 4.12: Index
PIP, UKF vs force fitting vs truth), ``and_xor.png``; the tables are printed and the LAST stdout line is a JSON
object (keys ``and_pct_calibrated_ukf``, ``and_pct_generic_ukf``, ``joint_mae_deg_calibrated_ukf``,
``joint_mae_deg_calibrated_force``, ...).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from hand_calib.calibrate import calibrate_clouds
from hand_calib.errors import CalibError
from hand_carver.errors import CarverError
from hand_carver.offline import iter_carved
from hand_eval.collect import InputData, read_input, read_silhouettes
from hand_eval.errors import CorruptBagError, HandEvalError
from hand_eval.metrics import joint_errors, match_stamps, silhouette_and_xor, wrist_errors
from hand_msgs_py.atomic import atomic_write, atomic_write_text
from hand_msgs_py.camera import Rig
from hand_msgs_py.errors import BagError, HandMsgsError
from hand_msgs_py.kinematics import HandKinematics
from hand_msgs_py.profile import HandProfile, load_profile, profile_from_yaml, save_profile
from hand_msgs_py.skeleton import DEFAULT_TRACKED_JOINTS, JOINT_INDEX, LINK_INDEX, LINK_NAMES
from hand_msgs_py.transforms import matrix_to_pose6, pose6_to_matrix
from hand_msgs_py.voxels import VoxelCloud
from hand_sim.primitives import hand_primitives
from hand_sim.render import SilhouetteRenderer
from hand_ukf.config import TrackerConfig

from .baselines.config import generic_tracker_config
from .baselines.force import make_estimator
from .baselines.generic import ellipsoid_of_link, fibonacci_sphere, generic_profile
from .data import bags_dir
from .errors import CompareError

DEG = 180.0 / math.pi
COMBOS: tuple[tuple[str, str], ...] = (("calibrated", "ukf"), ("generic", "ukf"), ("calibrated", "force"),
                                       ("generic", "force"))
DEFAULT_BAGS = ("user1_motion_a", "user1_motion_b", "user1_motion_c")
F64 = NDArray[np.float64]


def combo_key(model: str, estimator: str) -> str:
    """``calibrated_ukf`` etc."""
    return f"{model}_{estimator}"


# --------------------------------------------------------------------------------------------------- inputs

@dataclass
class BagFrames:
    """One bag, carved once: stamps, clouds, input silhouettes, ground truth and rig."""

    name: str
    inp: InputData
    stamps: list[int]
    clouds: list[VoxelCloud]
    masks: dict[int, list[NDArray[np.bool_]]]
    carve_ms: list[float]


def carve_bag(bag: Path, max_frames: int | None = None) -> tuple[list[int], list[VoxelCloud], list[float]]:
    """The bag's capture sets carved by hand_carver's offline iterator (the carver node's path and defaults):
    (stamps, clouds, carve ms per set), the first ``max_frames`` sets only when given."""
    stamps: list[int] = []
    clouds: list[VoxelCloud] = []
    ms: list[float] = []
    try:
        for frame in iter_carved(bag):
            stamps.append(frame.stamp_ns)
            clouds.append(frame.cloud)
            ms.append(float(frame.result.stage_ms.get("carve_ms", float("nan"))))
            if max_frames is not None and len(stamps) >= max_frames:
                break
    except (CarverError, BagError) as exc:
        raise CompareError(f"cannot carve {bag}: {exc}") from None
    if not stamps:
        raise CompareError(f"no capture set of {bag} could be carved")
    return stamps, clouds, ms


def load_frames(bag: Path, max_frames: int | None = None) -> BagFrames:
    """Read the bag's inputs and ground truth, carve its capture sets, and keep those with input silhouettes."""
    inp = read_input(bag)
    if inp.rig is None:
        raise CompareError(f"bag {bag} has no complete camera_info + pose for every camera: cannot carve or render")
    stamps, clouds, ms = carve_bag(bag, max_frames)
    masks = read_silhouettes(bag, stamps, inp.n_cameras)
    keep = [k for k, s in enumerate(stamps) if s in masks]
    if not keep:
        raise CompareError(f"bag {bag} has no complete mono8 silhouette set")
    return BagFrames(bag.name, inp, [stamps[k] for k in keep], [clouds[k] for k in keep], masks,
                     [ms[k] for k in keep])


# --------------------------------------------------------------------------------------------------- estimators

@dataclass
class Run:
    """One combination's output on one bag."""

    key: str
    stamps: NDArray[np.int64]
    q: F64              # (N, 29)
    wrist: F64          # (N, 6)
    step_ms: list[float]
    statuses: dict[str, int] = field(default_factory=dict)
    iterations: list[int] = field(default_factory=list)     # force fitting: iterations per frame (all passes)


def tracker_config(model: str) -> TrackerConfig:
    """The tracker configuration of a model: the defaults, plus, for the generic model, samples on its own quadric
    surface (:func:`hand_lab.baselines.config.generic_tracker_config`)."""
    return generic_tracker_config(TrackerConfig()) if model == "generic" else TrackerConfig()


def run_estimator(profile: HandProfile, estimator: str, frames: BagFrames, key: str, model: str = "calibrated"
                  ) -> Run:
    """Feed every carved cloud to a fresh estimator core (``ukf`` or ``force``), frame by frame."""
    est = make_estimator(profile, tracker_config(model), estimator, rig=frames.inp.rig)
    st, qs, ws, ms = [], [], [], []
    statuses: dict[str, int] = {}
    iters: list[int] = []
    for s, cloud in zip(frames.stamps, frames.clouds):
        t0 = time.perf_counter()
        e = est.step(s, cloud)
        dt = 1e3 * (time.perf_counter() - t0)
        if e is None:
            statuses["no_estimate"] = statuses.get("no_estimate", 0) + 1
            continue
        ms.append(dt)
        if estimator == "force":
            iters.append(sum(p.iterations for p in est.last_fit))  # type: ignore[attr-defined]
        statuses[e.status] = statuses.get(e.status, 0) + 1
        st.append(e.stamp_ns)
        qs.append(e.q)
        ws.append(e.wrist)
    return Run(key, np.asarray(st, np.int64), np.asarray(qs, float).reshape(-1, len(JOINT_INDEX)),
               np.asarray(ws, float).reshape(-1, 6), ms, statuses, iters)


# --------------------------------------------------------------------------------------------------- rendering

class QuadricRenderer:
    """Silhouettes of the generic model's ellipsoids (one per link, thesis Fig. 3.4): each ellipsoid's outline is
    the convex hull of its densely sampled surface projected into the camera (the outline of a convex solid)."""

    def __init__(self, rig: Rig, profile: HandProfile, points: int = 400) -> None:
        self.rig = rig
        self.kin = HandKinematics(profile)
        unit = fibonacci_sphere(points)
        links, pts = [], []
        for name in LINK_NAMES:
            if name.endswith("_metacarpal") and not name.startswith("thumb"):
                continue
            centre, axes = ellipsoid_of_link(profile, name)
            links.append(LINK_INDEX[name])
            pts.append(centre + unit * axes)
        self.links = np.asarray(links, dtype=np.intp)
        self.local = np.stack(pts)                                        # (E, M, 3)

    def render(self, q: F64, wrist6: F64) -> list[NDArray[np.uint8]]:
        """mono8 (0/255) silhouettes for every camera at joint vector ``q`` and wrist [x y z r p y]."""
        fk = self.kin.fk(q[None], wrist6[None])
        e, m = self.local.shape[:2]
        ids = np.repeat(self.links, m)
        world = fk.points_on_links(ids, self.local.reshape(-1, 3))[0]
        out = []
        for cam in self.rig.cameras:
            h, w = cam.intrinsics.height, cam.intrinsics.width
            img = np.zeros((h, w), dtype=np.uint8)
            uv, depth = cam.project(world)
            uv = np.asarray(uv, dtype=float).reshape(e, m, 2)
            front = np.asarray(depth).reshape(e, m) > 1e-3
            for k in range(e):
                if not front[k].all():
                    continue
                pts = np.round(np.clip(uv[k], -1e5, 1e5) * 16).astype(np.int32)
                cv2.fillConvexPoly(img, cv2.convexHull(pts), 255, lineType=cv2.LINE_8, shift=4)
            out.append(img)
        return out


def _primitive_render(rig: Rig) -> Callable[[HandProfile, F64, F64], list[NDArray[np.uint8]]]:
    """The simulator's exact primitive renderer (the shape a profile describes), as f(profile, q, wrist6)."""
    r = SilhouetteRenderer(rig)
    return lambda prof, q, w: r.render(hand_primitives(prof, q, w))


def _and_xor(renders: list[NDArray[np.uint8]], masks: list[NDArray[np.bool_]]) -> tuple[list[float], list[float]]:
    ax = [silhouette_and_xor(e, i) for e, i in zip(renders, masks)]
    return [a for a, _ in ax], [x for _, x in ax]


# --------------------------------------------------------------------------------------------------- scoring

@dataclass
class BagResult:
    """Scores of every combination on one bag."""

    name: str
    frames: int
    joints: list[str]
    joint_mae_deg: dict[str, F64]                       # combo -> (J,)
    wrist_mm: dict[str, float]
    rpy_deg: dict[str, float]
    sil: dict[str, tuple[F64, F64]]                     # column -> (AND (C,), XOR/2 (C,)) in %
    ms: dict[str, list[float]]
    iterations: dict[str, list[int]]
    carve_ms: list[float]
    pip: dict[str, tuple[F64, F64]]                     # combo -> (t s, index pip deg); "truth" too
    statuses: dict[str, dict[str, int]]


def score_bag(frames: BagFrames, profiles: dict[str, HandProfile], runs: dict[str, Run], sil_stride: int = 4
              ) -> BagResult:
    """Joint / wrist errors, per-view AND / XOR/2 and the Index-PIP series of every run on one bag."""
    inp = frames.inp
    joints = list(DEFAULT_TRACKED_JOINTS)
    cols = [JOINT_INDEX[n] for n in joints]
    mae, wmm, rdeg, ms, pip, stat, its = {}, {}, {}, {}, {}, {}, {}
    t0 = frames.stamps[0]
    pip_i = JOINT_INDEX["index_pip"]
    for key, run in runs.items():
        if len(run.stamps) == 0:
            raise CompareError(f"{frames.name}: {key} produced no estimate")
        je = joint_errors(run.stamps, run.q[:, cols], inp.gt_stamps, inp.gt_q[:, cols], joints)
        mae[key] = je.mae * DEG
        we = wrist_errors(run.stamps, pose6_to_matrix(run.wrist), inp.gt_wrist_stamps, inp.gt_wrist_T)
        wmm[key] = float(np.mean(we.trans_err) * 1000.0)
        rdeg[key] = float(np.mean(we.rpy_mae) * DEG)
        ms[key] = run.step_ms
        its[key] = run.iterations
        pip[key] = ((run.stamps - t0) / 1e9, run.q[:, pip_i] * DEG)
        stat[key] = run.statuses
    gt_sel = np.isin(inp.gt_stamps, frames.stamps)
    pip["truth"] = ((inp.gt_stamps[gt_sel] - t0) / 1e9, inp.gt_q[gt_sel, pip_i] * DEG)

    rig = inp.rig
    assert rig is not None                                    # load_frames refuses a bag without one
    render = _primitive_render(rig)
    quad = QuadricRenderer(rig, profiles["generic"])
    cal = profiles["calibrated"]
    rows: dict[str, tuple[list[list[float]], list[list[float]]]] = {}

    def add(col: str, a: list[float], x: list[float]) -> None:
        rows.setdefault(col, ([], []))
        rows[col][0].append(a)
        rows[col][1].append(x)

    gi, gw = match_stamps(frames.stamps, inp.gt_wrist_stamps)
    gw_of = {frames.stamps[a]: inp.gt_wrist_T[b] for a, b in zip(gi, gw)}
    gq_of = {int(s): inp.gt_q[k] for k, s in enumerate(inp.gt_stamps)}
    pick = frames.stamps[::max(1, sil_stride)]
    idx = {key: {int(s): k for k, s in enumerate(run.stamps)} for key, run in runs.items()}
    for s in pick:
        masks = frames.masks[s]
        if s in gw_of and s in gq_of:
            add("virtual", *_and_xor(render(cal, gq_of[s], matrix_to_pose6(gw_of[s])), masks))
        for key, run in runs.items():
            k = idx[key].get(int(s))
            if k is None:
                continue
            q, w = run.q[k], run.wrist[k]
            if key.startswith("calibrated"):
                add(key, *_and_xor(render(cal, q, w), masks))
            else:
                add(f"{key}_quadric", *_and_xor(quad.render(q, w), masks))
                add(f"{key}_voxel", *_and_xor(render(cal, q, w), masks))
    sil = {c: (100 * np.nanmean(np.asarray(a), axis=0), 100 * np.nanmean(np.asarray(x), axis=0))
           for c, (a, x) in rows.items()}
    return BagResult(frames.name, len(frames.stamps), joints, mae, wmm, rdeg, sil, ms, its, frames.carve_ms, pip,
                     stat)


# --------------------------------------------------------------------------------------------------- report

SIL_COLUMNS = (("virtual", "Virtual (truth pose)"), ("calibrated_ukf", "Cal+UKF"),
               ("generic_ukf_voxel", "Uncal-V+UKF"), ("generic_ukf_quadric", "Uncal-Q+UKF"),
               ("calibrated_force", "Cal+force"), ("generic_force_voxel", "Uncal-V+force"),
               ("generic_force_quadric", "Uncal-Q+force"))


def _fmt(v: float, nd: int = 1) -> str:
    return "n/a" if not np.isfinite(v) else f"{v:.{nd}f}"


def _md(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return "\n".join(out + ["| " + " | ".join(r) + " |" for r in rows])


def aggregate(results: Sequence[BagResult]) -> dict[str, Any]:
    """Means over bags: per-view AND/XOR per column, per-joint MAE per combo, times per frame."""
    cols = sorted({c for r in results for c in r.sil})
    sil = {}
    for c in cols:
        a = np.nanmean([r.sil[c][0] for r in results if c in r.sil], axis=0)
        x = np.nanmean([r.sil[c][1] for r in results if c in r.sil], axis=0)
        sil[c] = (a, x)
    keys = [combo_key(m, e) for m, e in COMBOS]
    mae = {k: np.mean([r.joint_mae_deg[k] for r in results], axis=0) for k in keys}
    ms = {k: [v for r in results for v in r.ms[k]] for k in keys}
    its = {k: [v for r in results for v in r.iterations[k]] for k in keys}
    carve = [v for r in results for v in r.carve_ms]
    return {"sil": sil, "mae": mae, "ms": ms, "iterations": its, "carve_ms": carve,
            "wrist_mm": {k: float(np.mean([r.wrist_mm[k] for r in results])) for k in keys},
            "rpy_deg": {k: float(np.mean([r.rpy_deg[k] for r in results])) for k in keys}}


def tables(results: Sequence[BagResult], agg: dict[str, Any], calibrated_label: str) -> str:
    """The markdown report body: Table 3.4-shaped AND/XOR, per-joint MAE, wrist and time per frame."""
    keys = [combo_key(m, e) for m, e in COMBOS]
    sil = agg["sil"]
    present = [(c, label) for c, label in SIL_COLUMNS if c in sil]
    n_cams = len(next(iter(sil.values()))[0]) if sil else 0
    header = ["view"] + [f"{label} {w}" for _, label in present for w in ("AND", "XOR")]
    rows = []
    for v in range(n_cams):
        rows.append([f"View {v + 1} (cam{v})"] + [_fmt(sil[c][i][v], 0) for c, _ in present for i in (0, 1)])
    rows.append(["Ave"] + [_fmt(float(np.nanmean(sil[c][i])), 1) for c, _ in present for i in (0, 1)])
    out = [f"Calibrated model: {calibrated_label}. Bags: {', '.join(r.name for r in results)} "
           f"({sum(r.frames for r in results)} frames).", "",
           "### Silhouette comparison, % of the input silhouette area (thesis Table 3.4; XOR is XOR/2)", "",
           _md(header, rows), ""]
    jn = results[0].joints
    header = ["joint"] + keys
    rows = [[j] + [_fmt(agg["mae"][k][i], 2) for k in keys] for i, j in enumerate(jn)]
    rows.append(["**mean**"] + [f"**{_fmt(float(np.mean(agg['mae'][k])), 2)}**" for k in keys])
    out += ["### Per-joint mean absolute error (deg)", "", _md(header, rows), ""]
    rows = [[k, _fmt(agg["wrist_mm"][k], 1), _fmt(agg["rpy_deg"][k], 2),
             _fmt(float(np.median(agg["ms"][k])), 1), _fmt(float(np.mean(agg["ms"][k])), 1),
             _fmt(float(np.percentile(agg["ms"][k], 95)), 1),
             _fmt(float(np.mean(agg["iterations"][k])), 1) if agg["iterations"][k] else "(one update)"]
            for k in keys]
    rows.append(["carving (shared)", "", "", _fmt(float(np.median(agg["carve_ms"])), 1),
                 _fmt(float(np.mean(agg["carve_ms"])), 1), _fmt(float(np.percentile(agg["carve_ms"], 95)), 1), ""])
    out += ["### Wrist error and time per frame", "",
            _md(["combination", "wrist trans (mm)", "roll/pitch/yaw MAE (deg)", "median ms/frame", "mean ms/frame",
                 "p95 ms/frame", "iterations/frame"], rows), ""]
    header = ["bag"] + [f"{k} MAE" for k in keys] + ["Cal+UKF AND", "Uncal-Q+UKF AND"]
    rows = []
    for r in results:
        rows.append([r.name] + [_fmt(float(np.mean(r.joint_mae_deg[k])), 2) for k in keys]
                    + [_fmt(float(np.nanmean(r.sil[c][0])), 1) if c in r.sil else "n/a"
                       for c in ("calibrated_ukf", "generic_ukf_quadric")])
    out += ["### Per bag (mean joint MAE in deg, AND in %)", "", _md(header, rows), ""]
    return "\n".join(out)


def plot_index_pip(results: Sequence[BagResult]) -> bytes:
    """Thesis Fig. 4.12: Index PIP over time, UKF vs force fitting vs truth, one panel per bag."""
    import matplotlib

    matplotlib.use("Agg")
    import io

    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(results), 1, figsize=(9, 2.6 * len(results)), squeeze=False)
    style = {"truth": ("-", 1.6), "calibrated_ukf": ("-", 1.1), "calibrated_force": ("-", 1.1),
             "generic_ukf": ("--", 0.9), "generic_force": ("--", 0.9)}
    colours = {"truth": "k", "calibrated_ukf": "#4477aa", "calibrated_force": "#cc3311", "generic_ukf": "#66ccee",
               "generic_force": "#ee7733"}
    for ax, r in zip(axes[:, 0], results):
        for key in ("truth", "calibrated_ukf", "calibrated_force", "generic_ukf", "generic_force"):
            if key in r.pip:
                t, v = r.pip[key]
                ls, lw = style[key]
                ax.plot(t * 30.0, v, ls, color=colours[key], lw=lw, label=key)
        ax.set_title(f"Index PIP -- {r.name}", fontsize=9)
        ax.set_ylabel("angle (deg)", fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("frame (30 fps)")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", ncol=5, fontsize=8, bbox_to_anchor=(0.5, 1.0))
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=80, bbox_inches="tight")
    plt.close(fig)
    return buf.getvalue()


def plot_and_xor(agg: dict[str, Any]) -> bytes:
    """Mean AND and XOR/2 per column (bars), the averages of the Table 3.4-shaped table."""
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    present = [(c, label) for c, label in SIL_COLUMNS if c in agg["sil"]]
    fig, ax = plt.subplots(figsize=(8, 3))
    x = np.arange(len(present))
    ax.bar(x - 0.2, [np.nanmean(agg["sil"][c][0]) for c, _ in present], 0.4, label="AND", color="#4477aa")
    ax.bar(x + 0.2, [np.nanmean(agg["sil"][c][1]) for c, _ in present], 0.4, label="XOR/2", color="#ee6677")
    ax.set_xticks(x, [label for _, label in present], rotation=20, fontsize=8)
    ax.set_ylim(0, 100)
    ax.set_ylabel("% of input area")
    ax.legend(fontsize=8)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=80, bbox_inches="tight")
    plt.close(fig)
    return buf.getvalue()


def summary_json(agg: dict[str, Any], results: Sequence[BagResult], calibrated_label: str) -> dict[str, Any]:
    """The JSON summary (last stdout line)."""
    out: dict[str, Any] = {"bags": [r.name for r in results], "frames": int(sum(r.frames for r in results)),
                           "calibrated_profile": calibrated_label}
    for m, e in COMBOS:
        k = combo_key(m, e)
        col = k if m == "calibrated" else f"{k}_quadric"
        if col in agg["sil"]:
            out[f"and_pct_{k}"] = round(float(np.nanmean(agg["sil"][col][0])), 2)
            out[f"xor_pct_{k}"] = round(float(np.nanmean(agg["sil"][col][1])), 2)
        if m == "generic" and f"{k}_voxel" in agg["sil"]:
            out[f"and_pct_{k}_voxel"] = round(float(np.nanmean(agg["sil"][f"{k}_voxel"][0])), 2)
            out[f"xor_pct_{k}_voxel"] = round(float(np.nanmean(agg["sil"][f"{k}_voxel"][1])), 2)
        out[f"joint_mae_deg_{k}"] = round(float(np.mean(agg["mae"][k])), 3)
        out[f"wrist_mm_{k}"] = round(agg["wrist_mm"][k], 2)
        out[f"ms_per_frame_{k}"] = round(float(np.mean(agg["ms"][k])), 1)
    if "virtual" in agg["sil"]:
        out["and_pct_virtual"] = round(float(np.nanmean(agg["sil"]["virtual"][0])), 2)
        out["xor_pct_virtual"] = round(float(np.nanmean(agg["sil"]["virtual"][1])), 2)
    out["carve_ms_per_frame"] = round(float(np.mean(agg["carve_ms"])), 1)
    cu = out["joint_mae_deg_calibrated_ukf"]
    out["calibrated_ukf_best_joint_mae"] = bool(all(cu <= out[f"joint_mae_deg_{combo_key(m, e)}"]
                                                    for m, e in COMBOS))
    if "and_pct_calibrated_ukf" in out:
        out["calibrated_ukf_best_and"] = bool(all(out["and_pct_calibrated_ukf"] >= out.get(f"and_pct_{combo_key(m, e)}",
                                                                                         -1.0) for m, e in COMBOS))
    return out


# --------------------------------------------------------------------------------------------------- driver

def calibrated_profile(arg: str | None, inp: InputData) -> tuple[HandProfile, str]:
    """``--calibrated`` (path or built-in name), else the bag's ground-truth profile; with a label for the report."""
    try:
        if arg:
            return load_profile(arg), f"`{arg}`"
        if inp.gt_profile_yaml is None:
            raise CompareError("the bag has no ground-truth profile; pass --calibrated PROFILE")
        return (profile_from_yaml(inp.gt_profile_yaml, "/hand/ground_truth/profile"),
                "the bag's ground-truth profile (a perfect calibration; pass --calibrated for a hand-calib result)")
    except HandMsgsError as exc:
        raise CompareError(f"cannot load the calibrated profile: {exc}") from None


def calibrate_from_bag(calib_bag: Path, outdir: Path | None = None) -> tuple[HandProfile, str]:
    """Calibrate with hand_calib's core from a calibration bag (every set, carved like the motion bags); the
    profile is saved as ``outdir/calibrated.yaml`` (+ surface) so ``--calibrated`` can reuse it."""
    stamps, clouds, _ = carve_bag(calib_bag)
    try:
        res = calibrate_clouds(clouds, "calibrated", source=str(calib_bag), stamps_ns=stamps)
    except CalibError as exc:
        raise CompareError(f"hand_calib could not calibrate from {calib_bag}: {exc}") from None
    label = f"calibrated by hand_calib from `{calib_bag.name}`"
    if outdir is not None:
        outdir.mkdir(parents=True, exist_ok=True)
        path = save_profile(res.profile, outdir / "calibrated.yaml", overwrite=True)
        label += f" (saved as `{path}`)"
    return res.profile, label


def compare(bags: Sequence[Path], calibrated: str | None = None, max_frames: int | None = None,
            sil_stride: int = 4, log: Callable[[str], None] | None = None, calib_bag: Path | None = None,
            outdir: Path | None = None) -> tuple[list[BagResult], str]:
    """Run the four combinations on every bag; returns the per-bag results and the calibrated profile's label."""
    say = log or (lambda s: None)
    results = []
    label = ""
    generic = generic_profile()
    fixed: tuple[HandProfile, str] | None = None
    if calib_bag is not None:
        t0 = time.monotonic()
        fixed = calibrate_from_bag(calib_bag, outdir)
        say(f"[compare] calibrated from {calib_bag.name} in {time.monotonic() - t0:.1f} s")
    for bag in bags:
        t0 = time.monotonic()
        frames = load_frames(bag, max_frames)
        cal, label = fixed if fixed is not None else calibrated_profile(calibrated, frames.inp)
        profiles = {"calibrated": cal, "generic": generic}
        say(f"[compare] {bag.name}: {len(frames.stamps)} frames carved in {time.monotonic() - t0:.1f} s")
        runs = {}
        for model, estimator in COMBOS:
            t1 = time.monotonic()
            key = combo_key(model, estimator)
            runs[key] = run_estimator(profiles[model], estimator, frames, key, model)
            say(f"[compare] {bag.name}: {key} {time.monotonic() - t1:.1f} s")
        results.append(score_bag(frames, profiles, runs, sil_stride))
    return results, label


def write_outputs(outdir: Path, results: Sequence[BagResult], label: str) -> tuple[str, dict[str, Any]]:
    """compare.md, compare.json, index_pip.png and and_xor.png in ``outdir``; returns (tables, summary)."""
    agg = aggregate(results)
    text = tables(results, agg, label)
    summary = summary_json(agg, results, label)
    outdir.mkdir(parents=True, exist_ok=True)
    pngs = {"index_pip.png": plot_index_pip(results), "and_xor.png": plot_and_xor(agg)}
    for name, data in pngs.items():
        def write(path: Path, payload: bytes = data) -> None:
            path.write_bytes(payload)
        atomic_write(outdir / name, write, overwrite=True)
    md = ["# Thesis baselines side by side", "", text,
          "### Index PIP, UKF vs virtual-force fitting (thesis Fig. 4.12)", "", "![index pip](index_pip.png)", "",
          "![and xor](and_xor.png)", ""]
    atomic_write_text(outdir / "compare.md", "\n".join(md), overwrite=True)
    detail = {"summary": summary, "bags": [{
        "bag": r.name, "frames": r.frames, "joints": r.joints,
        "joint_mae_deg": {k: v.tolist() for k, v in r.joint_mae_deg.items()},
        "silhouette_pct": {c: {"and": a.tolist(), "xor": x.tolist()} for c, (a, x) in r.sil.items()},
        "wrist_mm": r.wrist_mm, "rpy_mae_deg": r.rpy_deg, "statuses": r.statuses,
        "ms_per_frame_mean": {k: float(np.mean(v)) for k, v in r.ms.items()}} for r in results]}
    atomic_write_text(outdir / "compare.json", json.dumps(detail, indent=2), overwrite=True)
    return text, summary


def default_bags() -> list[Path]:
    """The bundled motion bags that exist (bags/ in the current directory or in the repository)."""
    root = bags_dir()
    return [root / b for b in DEFAULT_BAGS if (root / b).is_dir()]


def build_parser() -> argparse.ArgumentParser:
    """Arguments of ``hand-lab-compare`` (``python -m hand_lab.compare``)."""
    p = argparse.ArgumentParser(prog="hand-lab-compare", description=__doc__.split("\n\n")[0])
    p.add_argument("bags", nargs="*", type=Path,
                   help=f"bags with ground truth (default: bags/{{{','.join(DEFAULT_BAGS)}}})")
    p.add_argument("--calibrated", default=None, metavar="PROFILE",
                   help="calibrated profile (hand-calib YAML or built-in name); default: the bag's true profile")
    p.add_argument("--calibrate", type=Path, default=None, metavar="CALIB_BAG",
                   help="calibrate with hand_calib from this bag first and use the result as the calibrated model")
    p.add_argument("--frames", type=int, default=None, help="use only the first N frame sets of each bag")
    p.add_argument("--sil-stride", type=int, default=4, help="render every K-th frame for AND/XOR (default 4)")
    p.add_argument("-o", "--outdir", type=Path, default=Path("out/compare"), help="output directory")
    p.add_argument("--json", action="store_true", help="(the JSON summary is always the last stdout line)")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point: exit 0 ok, 2 bad options, 4 unreadable bag, 5 cannot score."""
    args = build_parser().parse_args(argv)
    bags = list(args.bags) or default_bags()
    if not bags:
        print("hand-lab-compare: no bags given and none found under bags/", file=sys.stderr)
        return 2
    missing = [str(b) for b in bags if not b.exists()]
    if missing:
        print(f"hand-lab-compare: bag(s) do not exist: {', '.join(missing)}", file=sys.stderr)
        return 2
    if args.frames is not None and args.frames < 2:
        print("hand-lab-compare: --frames must be >= 2", file=sys.stderr)
        return 2
    if args.calibrate is not None and (args.calibrated or not args.calibrate.exists()):
        print("hand-lab-compare: --calibrate needs an existing bag and excludes --calibrated", file=sys.stderr)
        return 2
    if args.sil_stride < 1:
        print("hand-lab-compare: --sil-stride must be >= 1", file=sys.stderr)
        return 2
    log = None if args.quiet else (lambda s: print(s, file=sys.stderr, flush=True))
    try:
        results, label = compare(bags, args.calibrated, args.frames, args.sil_stride, log, args.calibrate,
                                 args.outdir)
        text, summary = write_outputs(args.outdir, results, label)
    except (HandEvalError, CompareError) as exc:
        print(f"hand-lab-compare: {exc}", file=sys.stderr)
        return 4 if isinstance(exc, CorruptBagError) else 5
    print(text)
    print(f"report: {args.outdir / 'compare.md'}")
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
