"""``hand-sim``: render frames, write simulated bags, regenerate the sample bags and summarize a capture."""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from tqdm import tqdm

from hand_msgs_py import contract
from hand_msgs_py.atomic import atomic_write
from hand_msgs_py.bagio import BagReader
from hand_msgs_py.camera import load_rig
from hand_msgs_py.convert import image_to_numpy, stamp_to_ns
from hand_msgs_py.errors import HandMsgsError
from hand_msgs_py.profile import load_profile
from hand_msgs_py.transforms import pose6_to_matrix

from .bag import IMAGE_MODES, write_sim_bag
from .errors import RenderError, SimError
from .motions import MOTIONS, Motion, motion_by_name, motion_from_csv
from .primitives import hand_primitives
from .render import SilhouetteNoise, SilhouetteRenderer
from .rig import default_rig
from .samples import SAMPLE_BAGS, make_sample


def _motion(args: argparse.Namespace, limits: Any) -> Motion:
    src = str(args.motion)
    if src.endswith(".csv") or Path(src).is_file():
        m = motion_from_csv(src, limits)
        return m.resample(args.fps) if args.fps else m
    return motion_by_name(src, fps=args.fps or 30.0, duration=args.duration, seed=args.seed, limits=limits)


def _rig(args: argparse.Namespace) -> Any:
    return load_rig(args.rig) if args.rig else default_rig(args.cameras, args.width, args.height)


def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--profile", default="user1", help="built-in profile name (user1, user2, user3, child) or YAML")
    p.add_argument("--motion", default="motion_a",
                   help=f"built-in motion ({', '.join(MOTIONS)}) or a motion CSV file")
    p.add_argument("--fps", type=float, default=None, help="frame rate (Hz); default 30, a CSV is resampled")
    p.add_argument("--duration", type=float, default=None, help="motion duration (s); default per motion")
    p.add_argument("--seed", type=int, default=0, help="seed of the random motion and all noise")
    p.add_argument("--cameras", type=int, default=8, help="cameras of the default rig (8 or 4, others allowed)")
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--height", type=int, default=480)
    p.add_argument("--rig", default=None, help="rig YAML instead of the default rig")
    p.add_argument("--noise", default="none", help="silhouette noise preset: none, mild, strong")


def _bytes_writer(data: bytes) -> Callable[[Path], object]:
    """A writer for :func:`atomic_write` that puts ``data`` into the temporary file."""
    return lambda p: p.write_bytes(data)


def cmd_render(args: argparse.Namespace) -> int:
    """Render one frame of a motion to PNGs and print per-camera pixel counts."""
    profile = load_profile(args.profile)
    motion = _motion(args, profile.joint_limits)
    k = int(np.argmin(np.abs(motion.t - args.time)))
    rig = _rig(args)
    renderer = SilhouetteRenderer(rig, background_seed=args.seed)
    prims = hand_primitives(profile, motion.q[k], pose6_to_matrix(motion.wrist[k]))
    rng = np.random.default_rng([args.seed, k])
    noise = SilhouetteNoise.preset(args.noise)
    masks = renderer.render(prims, noise if noise.active else None, rng)
    imgs = masks if args.images == "silhouette" else renderer.render_images(prims, args.images, rng, masks)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for i, (cam, img) in enumerate(zip(rig.cameras, imgs)):
        path = out / f"{cam.name}.png"
        ok, png = cv2.imencode(".png", cv2.cvtColor(img, cv2.COLOR_RGB2BGR) if img.ndim == 3 else img)
        if not ok:
            raise RenderError(f"PNG encoding of the {cam.name} frame failed")
        atomic_write(path, _bytes_writer(png.tobytes()), overwrite=True)
        ys, xs = np.nonzero(masks[i])
        bbox = [int(xs.min()), int(ys.min()), int(xs.max()), int(ys.max())] if len(xs) else None
        rows.append({"camera": cam.name, "png": str(path), "silhouette_px": int(len(xs)), "bbox_xyxy": bbox})
    print(f"{'camera':8s} {'pixels':>8s}  bbox (x0 y0 x1 y1)")
    for r in rows:
        print(f"{r['camera']:8s} {r['silhouette_px']:8d}  {r['bbox_xyxy']}")
    print(json.dumps({"frame": k, "t": float(motion.t[k]), "motion": motion.name, "cameras": rows}))
    return 0


def cmd_bag(args: argparse.Namespace) -> int:
    """Write one simulated bag."""
    profile = load_profile(args.profile)
    motion = _motion(args, profile.joint_limits)
    rig = _rig(args)
    with tqdm(total=len(motion), desc=Path(args.out).name, unit="frame", disable=args.quiet) as bar:
        summary = write_sim_bag(
            args.out, profile, rig, motion, images=args.images, noise=SilhouetteNoise.preset(args.noise),
            drop_camera=args.drop_camera, drop_prob=args.drop_prob, late_camera=args.late_camera, late_s=args.late_s,
            perturb=tuple(args.perturb) if args.perturb else None, background_frames=args.background_frames,
            seed=args.seed, storage=args.storage, overwrite=args.force, progress=lambda n: bar.update(1))
    print(json.dumps(summary.as_dict()))
    return 0


def cmd_make_bags(args: argparse.Namespace) -> int:
    """Regenerate every sample bag (bit-identically), and the long variants with --long."""
    out = Path(args.out)
    total = 0
    for sample in SAMPLE_BAGS:
        if args.only and sample.name not in args.only:
            continue
        for long in ((False, True) if args.long else (False,)):
            n = len(sample.make_motion(long))
            name = f"{sample.name}_long" if long else sample.name
            with tqdm(total=n, desc=name, unit="frame", disable=args.quiet) as bar:
                s = make_sample(sample, out, long=long, progress=lambda _n: bar.update(1))
            total += s.bytes
            print(f"{name:22s} {s.frames:5d} frames {s.duration_s:6.2f} s {s.bytes / 1e6:7.2f} MB", flush=True)
    print(f"total {total / 1e6:.2f} MB in {out}")
    return 0


def summarize_bag(path: str | Path) -> dict[str, Any]:
    """Cameras, frame counts, stamps and silhouette pixel statistics of a bag (reads every image once)."""
    stats: dict[str, dict[str, Any]] = {}
    gt_frames = 0
    with BagReader(path) as bag:
        topics = bag.topics
        cams = sorted({contract.camera_index(t.split("/")[2]) for t in topics
                       if t.endswith("/image_raw") and t.split("/")[2].startswith("cam")})
        image_topics = [contract.image_topic(i) for i in cams]
        for topic, _, _, msg in bag.messages(image_topics):
            img = image_to_numpy(msg)
            st = stats.setdefault(topic, {"frames": 0, "px": [], "stamps": set(), "encoding": msg.encoding})
            st["frames"] += 1
            st["px"].append(int(np.count_nonzero(img)) if msg.encoding == "mono8" else int(img.size))
            st["stamps"].add(stamp_to_ns(msg.header.stamp))
        counts = bag.message_counts
        gt_frames = counts.get(contract.GT_JOINT_STATES_TOPIC, 0)
        duration = bag.duration_ns / 1e9
    all_stamps = set().union(*(s["stamps"] for s in stats.values())) if stats else set()
    cameras = []
    for i in cams:
        s = stats.get(contract.image_topic(i), {"frames": 0, "px": [0], "stamps": set(), "encoding": "-"})
        px = np.asarray(s["px"] or [0])
        cameras.append({"camera": f"cam{i}", "frames": s["frames"], "encoding": s["encoding"],
                        "silhouette_px_mean": float(px.mean()), "silhouette_px_min": int(px.min()),
                        "silhouette_px_max": int(px.max())})
    return {"bag": str(path), "cameras": cameras, "frame_sets": len(all_stamps), "ground_truth_frames": gt_frames,
            "duration_s": duration, "topics": len(topics)}


def cmd_summary(args: argparse.Namespace) -> int:
    """Summarize a bag; without one, render the sample capture (user1, motion A, 8 cameras) first."""
    paths = list(args.bags)
    tmp = None
    if not paths:
        tmp = tempfile.TemporaryDirectory(prefix="hand_sim_")
        sample = SAMPLE_BAGS[1]
        with tqdm(total=len(sample.make_motion()), desc=f"rendering {sample.name}", unit="frame",
                  disable=args.quiet) as bar:
            make_sample(sample, tmp.name, progress=lambda _n: bar.update(1))
        paths = [str(Path(tmp.name) / sample.name)]
    try:
        for p in paths:
            s = summarize_bag(p)
            print(f"bag {s['bag']}: {len(s['cameras'])} cameras, {s['frame_sets']} frame sets, "
                  f"{s['ground_truth_frames']} ground-truth frames, {s['duration_s']:.2f} s")
            print(f"  {'camera':8s} {'frames':>6s} {'enc':>6s} {'px mean':>9s} {'px min':>7s} {'px max':>7s}")
            for c in s["cameras"]:
                print(f"  {c['camera']:8s} {c['frames']:6d} {c['encoding']:>6s} {c['silhouette_px_mean']:9.0f} "
                      f"{c['silhouette_px_min']:7d} {c['silhouette_px_max']:7d}")
            print(json.dumps(s))
    finally:
        if tmp is not None:
            tmp.cleanup()
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``hand-sim``."""
    ap = argparse.ArgumentParser(prog="hand-sim", description=__doc__)
    ap.add_argument("-q", "--quiet", action="store_true", help="no progress bars")
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("render", help="render one frame of a motion to PNGs (cam0.png ...) and print a summary")
    _add_common(p)
    p.add_argument("--time", type=float, default=0.0, help="motion time of the frame (s)")
    p.add_argument("--images", choices=IMAGE_MODES, default="silhouette")
    p.add_argument("--out", default="sim_render", help="output directory for the PNGs")
    p.set_defaults(func=cmd_render)
    p = sub.add_parser("bag", help="write one simulated rosbag2 bag (MCAP + zstd)")
    _add_common(p)
    p.add_argument("out", help="bag directory to create")
    p.add_argument("--images", choices=IMAGE_MODES, default="silhouette")
    p.add_argument("--drop-camera", type=int, default=None, help="camera index whose frames are dropped")
    p.add_argument("--drop-prob", type=float, default=1.0, help="probability a frame of --drop-camera is dropped")
    p.add_argument("--late-camera", type=int, default=None, help="camera index whose messages are logged late")
    p.add_argument("--late-s", type=float, default=0.05, help="lateness of --late-camera (s)")
    p.add_argument("--perturb", type=float, nargs=3, metavar=("TRANS_M", "ROT_RAD", "FOCAL_REL"), default=None,
                   help="render with a perturbed rig (sigmas), publish the true calibration")
    p.add_argument("--background-frames", type=int, default=0, help="hand-free leading frames (gray/color)")
    p.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap")
    p.add_argument("--force", action="store_true", help="replace an existing bag")
    p.set_defaults(func=cmd_bag)
    p = sub.add_parser("make-bags", help="regenerate all sample bags bit-identically")
    p.add_argument("--out", default="bags")
    p.add_argument("--long", action="store_true", help=f"also write <name>_long variants (x{5} duration)")
    p.add_argument("--only", nargs="*", default=None, help="sample names to regenerate (default: all)")
    p.set_defaults(func=cmd_make_bags)
    p = sub.add_parser("summary", help="summarize bags (default: render and summarize the sample capture)")
    p.add_argument("bags", nargs="*", help="bag directories")
    p.set_defaults(func=cmd_summary)
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``hand-sim`` console script."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except (SimError, HandMsgsError, KeyError) as exc:
        print(f"hand-sim: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
