"""``python -m hand_lab.bench.carver``: hand_carver's throughput, memory and agreement (dense reference, open3d).

Setup: 8 cameras at 640x480 (hand_sim's default rig), silhouettes of the simulated hand (hand_sim, profile user1,
frames of motion A), the 256 mm workspace cube, 2 mm leaves.

Measured in one run, so the ratios are comparable on a shared machine:

* carve-only sets/s (integral images + octree, silhouettes given), wall clock and process CPU time;
* pipeline sets/s: silhouette extraction from mono8 messages (decode, threshold, 3x3 opening and closing) + carve;
* peak traced memory of one carve (tracemalloc) and the process's peak RSS;
* IoU of the octree against the dense reference (every leaf centre projected into every view);
* IoU against open3d's ``VoxelGrid.carve_silhouette`` on the same grid, silhouettes and cameras, and the speed ratio
  ours/open3d.  open3d keeps a voxel when any of its 8 corners lands on the silhouette (ours: its centre), so
  its hull is a dilated one and the IoU is below 1 by construction.

Prints a table, then a JSON object as the last line.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import json
import resource
import sys
import time
import tracemalloc
from collections.abc import Callable
from typing import Any

import cv2
import numpy as np

from hand_carver.core import decode_image
from hand_carver.octree import CarveConfig, Carver
from hand_carver.silhouette import SilhouetteConfig, SilhouetteExtractor
from hand_msgs_py.camera import Camera
from hand_msgs_py.contract import WORKSPACE_SIZE
from hand_msgs_py.convert import numpy_to_image
from hand_msgs_py.profile import builtin_profile
from hand_msgs_py.transforms import pose6_to_matrix
from hand_sim.motions import motion_a
from hand_sim.primitives import hand_primitives
from hand_sim.render import SilhouetteRenderer
from hand_sim.rig import default_rig

from ..oracles.dense import dense_carve, voxel_iou, voxel_keys


def simulated_sets(n_sets: int, width: int, height: int) -> tuple[list[Camera], list[list[np.ndarray]], str]:
    """(cameras, per set a list of uint8 0/255 silhouettes, source description)."""
    rig = default_rig(8, width, height)
    profile = builtin_profile("user1")
    motion = motion_a(fps=30.0, duration=max(1.0, n_sets / 30.0))
    renderer = SilhouetteRenderer(rig)
    wrists = pose6_to_matrix(motion.wrist)
    idx = np.linspace(0, len(motion) - 1, n_sets).round().astype(int)
    sets = [renderer.render(hand_primitives(profile, motion.q[k], wrists[k])) for k in idx]
    return list(rig.cameras), sets, "hand_sim user1, motion A, default 8-camera rig"


def _rate(fn: Callable[[int], Any], n: int, min_time: float) -> tuple[float, float]:
    """(sets/s by wall clock, sets/s by process CPU time) over at least ``min_time`` s, cycling ``n`` inputs."""
    fn(0)
    count, w0, c0 = 0, time.perf_counter(), time.process_time()
    while True:
        fn(count % n)
        count += 1
        wall = time.perf_counter() - w0
        if wall >= min_time and count >= n:
            break
    return count / wall, count / max(time.process_time() - c0, 1e-9)


def open3d_carve(sils: list[np.ndarray], cams: list[Camera], cfg: CarveConfig) -> tuple[np.ndarray, float]:
    """Our grid carved by open3d (dense grid + carve_silhouette per view): (grid indices (N, 3), seconds)."""
    import open3d as o3d
    origin = cfg.grid_origin
    nx, ny, nz = cfg.grid_shape
    params = []
    for cam in cams:
        p = o3d.camera.PinholeCameraParameters()
        k = cam.intrinsics.K
        p.intrinsic = o3d.camera.PinholeCameraIntrinsic(cam.intrinsics.width, cam.intrinsics.height,
                                                        k[0, 0], k[1, 1], k[0, 2], k[1, 2])
        p.extrinsic = cam.T_cam_world
        params.append(p)
    # carve_silhouette reads the mask as float32 (a uint8 image is misread and carves everything).
    masks = [o3d.geometry.Image(np.ascontiguousarray(s > 0, dtype=np.float32))  # type: ignore[call-overload]
             for s in sils]
    t0 = time.perf_counter()
    vg = o3d.geometry.VoxelGrid.create_dense(origin, np.zeros(3), cfg.leaf_size, nx * cfg.leaf_size,
                                             ny * cfg.leaf_size, nz * cfg.leaf_size)
    for m, p in zip(masks, params):
        vg.carve_silhouette(m, p, keep_voxels_outside_image=False)
    dt = time.perf_counter() - t0
    centres = np.asarray([vg.get_voxel_center_coordinate(v.grid_index) for v in vg.get_voxels()])
    idx = np.round((centres - origin) / cfg.leaf_size - 0.5).astype(np.int64) if len(centres) else np.zeros((0, 3))
    return idx, dt


def _overlap(a: np.ndarray, b: np.ndarray) -> int:
    """Number of voxel indices present in both (N, 3) arrays."""
    ka, kb = np.unique(voxel_keys(a)), np.unique(voxel_keys(b))
    return int(np.intersect1d(ka, kb, assume_unique=True).size)


def run(n_sets: int, min_time: float, width: int, height: int, with_open3d: bool) -> dict[str, Any]:
    """Run every measurement once and return the results (the JSON keys plus details)."""
    cams, sets, source = simulated_sets(n_sets, width, height)
    cfg = CarveConfig(workspace_size=WORKSPACE_SIZE, leaf_size=0.002, max_misses=0, min_views=2, out_of_view="carve")
    carver = Carver(cfg)
    bool_sets = [[s > 0 for s in ss] for ss in sets]
    carve_wall, carve_cpu = _rate(lambda i: carver.carve(bool_sets[i], cams), n_sets, min_time)

    msgs = [[numpy_to_image(s, "mono8", 0, f"{c.name}_optical") for s, c in zip(ss, cams)] for ss in sets]
    extractors = [SilhouetteExtractor(SilhouetteConfig(method="mask", threshold=127, open_ksize=3, close_ksize=3))
                  for _ in cams]

    def pipeline(i: int) -> None:
        sils = [ex.extract(decode_image(m, c.intrinsics, k), m.encoding)
                for k, (ex, m, c) in enumerate(zip(extractors, msgs[i], cams))]
        carver.carve([s for s in sils if s is not None], cams)          # the mask method never learns

    pipe_wall, pipe_cpu = _rate(pipeline, n_sets, min_time)

    tracemalloc.start()
    res = carver.carve(bool_sets[0], cams)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    stats = dict(res.stats)

    ious, dense_s = [], 0.0
    for ss in bool_sets[: min(3, n_sets)]:
        t0 = time.perf_counter()
        ref = dense_carve(ss, cams, cfg)
        dense_s += time.perf_counter() - t0
        ious.append(voxel_iou(carver.carve(ss, cams).indices, ref.indices))
    dense_s /= len(ious)

    out: dict[str, Any] = {
        "source": source, "cameras": len(cams), "image": f"{width}x{height}", "leaf_mm": cfg.leaf_size * 1e3,
        "grid": list(cfg.grid_shape), "voxels": int(stats["voxels"]), "octants_tested": int(stats["octants_tested"]),
        "carve_sets_per_s": round(carve_wall, 1), "carve_sets_per_cpu_s": round(carve_cpu, 1),
        "pipeline_sets_per_s": round(pipe_wall, 1), "pipeline_sets_per_cpu_s": round(pipe_cpu, 1),
        "carve_peak_traced_mib": round(peak / 2**20, 1),
        "peak_rss_mib": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
        "iou_vs_dense": round(min(ious), 5), "dense_s_per_set": round(dense_s, 3),
        "loadavg_1min": round(os.getloadavg()[0], 2), "cpus": os.cpu_count(),
    }
    if with_open3d:
        o3d_ious, o3d_times, our_times, contained = [], [], [], []
        for ss, raw in zip(bool_sets[: min(3, n_sets)], sets):
            idx, dt = open3d_carve(raw, cams, cfg)
            t0 = time.perf_counter()
            ours = carver.carve(ss, cams)
            our_times.append(time.perf_counter() - t0)
            o3d_times.append(dt)
            o3d_ious.append(voxel_iou(ours.indices, idx))
            contained.append(_overlap(ours.indices, idx) / max(len(ours.indices), 1))
        out["iou_vs_open3d"] = round(min(o3d_ious), 4)
        out["ours_inside_open3d"] = round(min(contained), 4)
        out["open3d_s_per_set"] = round(float(np.mean(o3d_times)), 3)
        out["speedup_vs_open3d"] = round(float(np.mean(o3d_times)) / float(np.mean(our_times)), 1)
    else:
        out["iou_vs_open3d"] = None
        out["speedup_vs_open3d"] = None
    return out


def main(argv: list[str] | None = None) -> int:
    """Entry point: table, then the JSON line."""
    ap = argparse.ArgumentParser(prog="python -m hand_lab.bench.carver", description=__doc__.split("\n\n")[0])
    ap.add_argument("--sets", type=int, default=10, help="distinct capture sets to cycle through")
    ap.add_argument("--min-time", type=float, default=3.0, help="seconds per throughput measurement")
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    ap.add_argument("--no-open3d", action="store_true", help="skip the open3d comparison")
    args = ap.parse_args(argv)
    cv2.setNumThreads(1)     # one thread per process: the machine is shared, and threads only add contention here
    out = run(args.sets, args.min_time, args.width, args.height, not args.no_open3d)
    rows = [
        ("input", out["source"]),
        ("cameras x image", f"{out['cameras']} x {out['image']}"),
        ("grid / leaf", f"{out['grid']} / {out['leaf_mm']:.1f} mm"),
        ("voxels (first set)", out["voxels"]),
        ("carve only [sets/s wall | per CPU s]", f"{out['carve_sets_per_s']} | {out['carve_sets_per_cpu_s']}"),
        ("extract+carve [sets/s wall | per CPU s]",
         f"{out['pipeline_sets_per_s']} | {out['pipeline_sets_per_cpu_s']}"),
        ("target carve", ">= 60 sets/s"),
        ("memory: carve peak traced / process RSS", f"{out['carve_peak_traced_mib']} MiB / {out['peak_rss_mib']} MiB"),
        ("IoU vs dense reference", out["iou_vs_dense"]),
        ("IoU vs open3d carve_silhouette", out["iou_vs_open3d"]),
        ("share of our voxels also kept by open3d", out.get("ours_inside_open3d")),
        ("open3d s/set, speed ratio ours/open3d", f"{out.get('open3d_s_per_set')}, {out['speedup_vs_open3d']}x"),
        ("load average (1 min) / CPUs", f"{out['loadavg_1min']} / {out['cpus']}"),
    ]
    width = max(len(r[0]) for r in rows)
    for name, value in rows:
        print(f"{name:<{width}}  {value}")
    sys.stdout.flush()
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
