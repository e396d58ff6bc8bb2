"""Rig-calibration benchmark: simulator-rendered ChArUco views of the 8-camera rig, 0.5 px corner noise.

``python -m hand_lab.bench.rig`` renders the board in every camera for random board poses (hand_rig.render), detects
the corners with cv2.aruco, adds Gaussian corner noise of 0.5 px RMS, calibrates the rig (intrinsics, extrinsics,
bundle adjustment) and compares it with the simulator's ground truth expressed in the calibration's world (the
board's first pose).  ``seconds`` is detection + calibration (what ``hand-rig-calib`` does on image folders);
rendering is timed separately.  Prints a table, then a JSON object as the last line.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # lsmr's BLAS-1 calls crawl with threads on a busy machine

import argparse
import json
import time

import numpy as np

from hand_msgs_py.camera import Camera, Intrinsics, Rig
from hand_rig.calibrate import CalibOptions, calibrate_rig, world_from_board_pose
from hand_rig.charuco import BoardSpec, detect_views
from hand_rig.render import BoardRenderer, add_corner_noise, render_views, rig_errors, simulate_views
from hand_sim.rig import default_rig

BENCH_BOARD = BoardSpec(10, 8, 0.03, 0.018, "DICT_4X4_50")
TARGETS = {"reproj_rms_px": 0.5, "cam_pos_err_mm": 2.0, "cam_rot_err_deg": 0.2, "focal_err_pct": 0.5,
           "seconds": 60.0}


def simulator_rig(n: int, distortion: list[float] | None) -> tuple[Rig, str]:
    """The simulator's default rig (hand_sim.rig.default_rig) with optional lens distortion."""
    rig, source = default_rig(n), "hand_sim.rig.default_rig"
    if distortion is not None:
        rig = Rig(tuple(Camera(c.name, Intrinsics(c.intrinsics.width, c.intrinsics.height, c.intrinsics.K,
                                                  np.asarray(distortion, dtype=float)), c.T_world_cam)
                        for c in rig.cameras))
    return rig, source


def main(argv: list[str] | None = None) -> None:
    """Run the benchmark once and print the table and the JSON line."""
    ap = argparse.ArgumentParser(prog="python -m hand_lab.bench.rig", description=__doc__.splitlines()[0])
    ap.add_argument("--cameras", type=int, default=8)
    ap.add_argument("--views", type=int, default=200)
    ap.add_argument("--noise-px", type=float, default=0.5, help="corner noise, 2-D RMS in pixels")
    ap.add_argument("--distortion", type=str, default="-0.12,0.06,0.001,-0.0008,0",
                    help="plumb_bob k1,k2,p1,p2,k3 of every simulated camera ('none' for a pinhole rig)")
    ap.add_argument("--seed", type=int, default=7)
    args = ap.parse_args(argv)

    dist = None if args.distortion == "none" else [float(v) for v in args.distortion.split(",")]
    rig, source = simulator_rig(args.cameras, dist)
    spec = BENCH_BOARD
    rng = np.random.default_rng(args.seed)
    sim = simulate_views(rig, spec, args.views, rng)

    t0 = time.perf_counter()
    images = render_views(sim, BoardRenderer(spec))
    t_render = time.perf_counter() - t0

    t0 = time.perf_counter()
    detections = detect_views(spec, images)
    t_detect = time.perf_counter() - t0
    views = [{c: add_corner_noise(d, args.noise_px, rng) for c, d in obs.items()} for obs in detections]
    cal = calibrate_rig(spec, [c.name for c in rig.cameras],
                        [(c.intrinsics.width, c.intrinsics.height) for c in rig.cameras], views, CalibOptions())
    seconds = t_detect + cal.seconds

    first = next(v for v, p in enumerate(cal.board_poses) if p is not None)
    err = rig_errors(cal.rig, rig, world_from_board_pose(sim.poses[first]))
    s = err.summary()
    result = {"reproj_rms_px": round(cal.rms_px, 4), "cam_pos_err_mm": round(s["pos_mm_mean"], 4),
              "cam_rot_err_deg": round(s["rot_deg_mean"], 4), "focal_err_pct": round(s["focal_pct_mean"], 4),
              "seconds": round(seconds, 2)}

    print(f"rig: {args.cameras} cameras from {source}, distortion {dist}; board {spec.squares_x}x{spec.squares_y} "
          f"{spec.square_length * 1000:.0f} mm squares; {args.views} board poses, noise {args.noise_px} px RMS")
    print(f"render {t_render:.1f} s ({sum(len(r) for r in images)} images), detect {t_detect:.1f} s, "
          f"calibrate {cal.seconds:.1f} s (BA {cal.ba_nfev} evaluations)")
    print(cal.table())
    print(f"{'camera':<10}{'pos mm':>9}{'rot deg':>9}{'focal %':>9}{'pp px':>8}")
    for c, p, r, f, q in zip(cal.rig.cameras, err.pos_mm, err.rot_deg, err.focal_pct, err.pp_px):
        print(f"{c.name:<10}{p:>9.3f}{r:>9.3f}{f:>9.3f}{q:>8.2f}")
    print(f"{'metric':<18}{'mean':>9}{'max':>9}{'target':>9}")
    for key, name in (("pos_mm", "cam_pos_err_mm"), ("rot_deg", "cam_rot_err_deg"), ("focal_pct", "focal_err_pct")):
        print(f"{name:<18}{s[key + '_mean']:>9.3f}{s[key + '_max']:>9.3f}{TARGETS[name]:>9.3f}")
    print(f"{'reproj_rms_px':<18}{cal.rms_px:>9.3f}{'':>9}{TARGETS['reproj_rms_px']:>9.3f}")
    print(f"{'seconds':<18}{seconds:>9.2f}{'':>9}{TARGETS['seconds']:>9.1f}")
    result.update({"cam_pos_err_mm_max": round(s["pos_mm_max"], 4), "cam_rot_err_deg_max": round(s["rot_deg_max"], 4),
                   "focal_err_pct_max": round(s["focal_pct_max"], 4), "render_seconds": round(t_render, 2),
                   "cameras": args.cameras, "views": args.views})
    print(json.dumps(result))


if __name__ == "__main__":
    main()
