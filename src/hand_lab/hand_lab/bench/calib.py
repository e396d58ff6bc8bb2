"""Benchmark: ``python -m hand_lab.bench.calib`` -- hand_calib on simulated users' calibration bags.

For user1, user2, user3 and child (true profiles: ``hand_msgs_py.profile.builtin_profile``) the calibration bag
(bags/<user>_calib, or generated into a temp dir with hand_sim when bags/ lacks it) goes through the same path as
``hand-calib``: carving its camera images with the carver's core, then calibration.  Reported:

* per link and user, the absolute link-length error (mm), in the thesis's Table 3.2 bands (< 5, 5-10, > 10 mm);
* finger links (MCP-PIP, PIP-DIP, DIP-tip) mean and max, CM-MCP mean;
* the silhouette agreement of the calibrated model at the true poses with the input silhouettes, thesis Eq. 3.4
  (AND = |model ∧ input| / |input|) and Eq. 3.5 halved (XOR = |model ⊕ input| / |input| / 2), over frames spread
  across the motion and all cameras.  The model is rendered by projecting its surface voxels (moved by FK of the
  calibrated profile at the true joint angles and wrist pose) into each camera and splatting each as a square of
  its projected voxel size; the input silhouettes are rendered by hand_sim's renderer at the same poses (the bag's
  images are made by the same renderer);
* the girth radii of the 12 measured finger phalanges against the truth (``girth_mae_mm``, ``girth_max_mm``);
* wall time per user, carving included.

The last line is a JSON object (finger_link_mae_mm, finger_link_max_mm, metacarpal_mae_mm, and_pct, xor_pct,
girth_mae_mm, seconds_per_user, plus details).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from hand_calib.cli import calibrate_bag
from hand_calib.config import CalibConfig
from hand_calib.surface import surface_points
from hand_msgs_py.camera import Camera, Rig
from hand_msgs_py.profile import HandProfile, builtin_profile
from hand_msgs_py.skeleton import FINGERS
from hand_sim.bag import write_sim_bag
from hand_sim.motions import Motion, calibration_motion
from hand_sim.primitives import hand_primitives
from hand_sim.render import SilhouetteRenderer
from hand_sim.rig import default_rig
from hand_sim.samples import SampleBag, sample_bag

from ..data import bags_dir
from ..errors import BenchError

USERS = ("user1", "user2", "user3", "child")
SEGMENTS = ("CM-MCP", "MCP-PIP", "PIP-DIP", "DIP-tip")


def splat(cam: Camera, pts: np.ndarray, leaf_size: float) -> np.ndarray:
    """Binary image of points projected into ``cam``, each a square of its projected voxel size."""
    w, h = cam.intrinsics.width, cam.intrinsics.height
    uv, depth = cam.project(pts)
    ok = depth > 1e-3
    uv, depth = uv[ok], depth[ok]
    f = float(cam.intrinsics.K[0, 0])
    half = 0.5 * f * leaf_size / depth
    img = np.zeros((h, w), dtype=bool)
    r = int(math.ceil(half.max())) if len(half) else 0
    for dx in range(-r, r + 1):
        for dy in range(-r, r + 1):
            m = (abs(dx) <= half + 0.5) & (abs(dy) <= half + 0.5)
            c = np.floor(uv[m, 0] + 0.5).astype(int) + dx
            rr = np.floor(uv[m, 1] + 0.5).astype(int) + dy
            inside = (c >= 0) & (c < w) & (rr >= 0) & (rr < h)
            img[rr[inside], c[inside]] = True
    return img


def silhouette_scores(profile: HandProfile, true_profile: HandProfile, motion: Motion, rig: Rig,
                      n_frames: int = 16) -> tuple[float, float]:
    """Mean AND and halved XOR (percent of the input silhouette area) over frames and cameras."""
    surface = profile.surface
    if surface is None:
        raise BenchError(f"the calibrated profile {profile.name!r} has no surface to render")
    ren = SilhouetteRenderer(rig)
    idx = np.unique(np.linspace(0, len(motion.t) - 1, n_frames).round().astype(int))
    pts_all = surface_points(surface, profile, motion.q[idx], motion.wrist[idx])
    ands, xors = [], []
    for j, k in enumerate(idx):
        sils = ren.render(hand_primitives(true_profile, motion.q[k], motion.wrist[k]))
        for cam, sil in zip(rig.cameras, sils):
            actual = sil > 0
            model = splat(cam, pts_all[j], surface.leaf_size)
            area = max(int(actual.sum()), 1)
            ands.append(100.0 * np.count_nonzero(model & actual) / area)
            xors.append(50.0 * np.count_nonzero(model ^ actual) / area)
    return float(np.mean(ands)), float(np.mean(xors))


def ensure_bag(user: str, tmp: Path) -> tuple[Path, Motion]:
    """The user's calibration bag (bags/ or generated) and its motion."""
    name = f"{user}_calib"
    try:
        sample = sample_bag(name)
    except KeyError:
        # The same motion as the committed calibration samples: 1 s open hold, 2 s per digit.
        sample = SampleBag(name, user, "calibration",
                           lambda fps, k: calibration_motion(fps, hold=1.0 * k, per_finger=2.0 * k),
                           seed=11 + USERS.index(user))
    path = bags_dir() / name
    if not (path / "metadata.yaml").exists():
        path = tmp / name
        print(f"generating {path} with hand_sim ...", file=sys.stderr)
        write_sim_bag(path, builtin_profile(user), default_rig(sample.n_cameras), sample.make_motion(),
                      seed=sample.seed, overwrite=True)
    return path, sample.make_motion()


def bands(errors_mm: np.ndarray) -> tuple[float, float, float]:
    """Percent of links with |error| < 5, 5..10, > 10 mm (thesis Table 3.2)."""
    a = np.abs(errors_mm)
    n = max(a.size, 1)
    return 100.0 * np.sum(a < 5) / n, 100.0 * np.sum((a >= 5) & (a <= 10)) / n, 100.0 * np.sum(a > 10) / n


def main(argv: Sequence[str] | None = None) -> int:
    """Run the benchmark and print the table and the JSON line."""
    ap = argparse.ArgumentParser(prog="python -m hand_lab.bench.calib", description=__doc__.split("\n\n")[0])
    ap.add_argument("--users", nargs="+", default=list(USERS), choices=USERS)
    ap.add_argument("--rate", type=float, default=15.0, help="capture sets per second used (default 15)")
    ap.add_argument("--score-frames", type=int, default=16, help="frames for the AND/XOR scores")
    ap.add_argument("--model", default="auto", choices=("auto", "hull", "core"), help="fit model (see fit.py)")
    args = ap.parse_args(argv)
    rig = default_rig(8)
    rows: list[tuple[str, np.ndarray]] = []
    per_user: dict[str, dict[str, Any]] = {}
    fin_err, meta_err, ands, xors, secs, girths = [], [], [], [], [], []
    with tempfile.TemporaryDirectory(prefix="hand_calib_bench_") as td:
        for user in args.users:
            bag, motion = ensure_bag(user, Path(td))
            t0 = time.perf_counter()
            res, info = calibrate_bag(bag, f"bench_{user}", CalibConfig(model=args.model), rate_hz=args.rate,
                                      progress=False)
            dt = time.perf_counter() - t0
            truth = builtin_profile(user)
            err = np.array([[1000.0 * (res.profile.links[f][s] - truth.links[f][s]) for s in range(4)]
                            for f in FINGERS])
            a, x = silhouette_scores(res.profile, truth, motion, rig, args.score_frames)
            girth = np.array([[1000.0 * (res.profile.radii[f][s] - truth.radii[f][s]) for s in range(1, 4)]
                              for f in FINGERS])                  # the measured phalanx girths (mm)
            per_user[user] = {"finger_link_mae_mm": float(np.abs(err[:, 1:]).mean()),
                              "finger_link_max_mm": float(np.abs(err[:, 1:]).max()),
                              "metacarpal_mae_mm": float(np.abs(err[:, 0]).mean()),
                              "girth_mae_mm": float(np.abs(girth).mean()), "girth_max_mm": float(np.abs(girth).max()),
                              "bands_pct": bands(err), "and_pct": a, "xor_pct": x, "seconds": dt,
                              "carve_s": info.get("carve_s", 0.0), "frames": res.profile.fit["frames"]}
            rows.append((user, err))
            fin_err.append(err[:, 1:].ravel())
            meta_err.append(err[:, 0])
            girths.append(girth.ravel())
            ands.append(a)
            xors.append(x)
            secs.append(dt)
    print(f"{'user':7s} {'finger':7s} " + " ".join(f"{s:>8s}" for s in SEGMENTS) + "   (signed error, mm)")
    for user, err in rows:
        for f, e in zip(FINGERS, err):
            print(f"{user:7s} {f:7s} " + " ".join(f"{v:8.2f}" for v in e))
    print()
    print(f"{'user':7s} {'fingerMAE':>9s} {'fingerMax':>9s} {'metaMAE':>8s} {'<5mm%':>6s} {'5-10%':>6s} "
          f"{'>10%':>6s} {'AND%':>6s} {'XOR%':>6s} {'girthMAE':>8s} {'sec':>6s} {'carve_s':>7s}")
    for user, d in per_user.items():
        b = d["bands_pct"]
        print(f"{user:7s} {d['finger_link_mae_mm']:9.2f} {d['finger_link_max_mm']:9.2f} "
              f"{d['metacarpal_mae_mm']:8.2f} {b[0]:6.1f} {b[1]:6.1f} {b[2]:6.1f} {d['and_pct']:6.1f} "
              f"{d['xor_pct']:6.1f} {d['girth_mae_mm']:8.2f} {d['seconds']:6.1f} {d['carve_s']:7.1f}")
    all_err = np.concatenate([np.concatenate(fin_err), np.concatenate(meta_err)])
    b = bands(all_err)
    print(f"all links: <5 mm {b[0]:.1f}%, 5-10 mm {b[1]:.1f}%, >10 mm {b[2]:.1f}% "
          "(thesis Table 3.2: 68.8 / 12.5 / 18.7)")
    out = {"finger_link_mae_mm": float(np.abs(np.concatenate(fin_err)).mean()),
           "finger_link_max_mm": float(np.abs(np.concatenate(fin_err)).max()),
           "metacarpal_mae_mm": float(np.abs(np.concatenate(meta_err)).mean()),
           "and_pct": float(np.mean(ands)), "xor_pct": float(np.mean(xors)),
           "girth_mae_mm": float(np.abs(np.concatenate(girths)).mean()),
           "girth_max_mm": float(np.abs(np.concatenate(girths)).max()),
           "seconds_per_user": float(np.mean(secs)), "bands_pct": b, "model": args.model, "rate_hz": args.rate,
           "per_user": per_user}
    print(json.dumps(out, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
