"""hand-calib: calibrate a user's hand model offline from a calibration bag (same result as the calibrator node).

The bag's ``/hand/voxels`` are used when present; otherwise its camera images are carved with the carver node's own
core (``hand_carver.core.CarverCore`` behind ``hand_carver.sync.StampSynchronizer``), so offline and live
calibration see identical voxels.  Capture sets are thinned to ``--rate`` sets per second of stamp time.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any, Sequence

import numpy as np
from sensor_msgs.msg import Image
from tqdm import tqdm

from hand_msgs_py.bagio import BagReader
from hand_msgs_py.contract import VOXELS_TOPIC
from hand_msgs_py.convert import pointcloud2_to_voxels, stamp_to_ns
from hand_msgs_py.errors import BagError, HandMsgsError
from hand_msgs_py.profile import check_name, resolve_profile_path, save_profile

from .calibrate import CalibrationResult, calibrate_frames
from .config import CalibConfig
from .errors import BagInputError, CalibError

F32 = np.ndarray


def _keep(stamp_ns: int, last: list[int], rate_hz: float) -> bool:
    if rate_hz <= 0 or not last or stamp_ns - last[-1] >= 1e9 / rate_hz - 1e6:
        last.append(stamp_ns)
        return True
    return False


def load_frames(bag: str | Path, rate_hz: float = 15.0, carver_params: dict[str, Any] | None = None,
                progress: bool = True) -> tuple[list[F32], float, list[int], dict[str, Any]]:
    """Voxel frames of a calibration bag: (frames, voxel size, stamps in ns, info about where they came from)."""
    bag = Path(bag)
    t0 = time.perf_counter()
    with BagReader(bag) as reader:
        topics = reader.topics
        if VOXELS_TOPIC in topics:
            frames, stamps, sizes = [], [], []
            kept: list[int] = []
            msgs = reader.messages([VOXELS_TOPIC])
            for _, _, _, msg in tqdm(msgs, desc=f"reading {bag.name}", unit="cloud", disable=not progress,
                                     file=sys.stderr):
                st = stamp_to_ns(msg.header.stamp)
                if not _keep(st, kept, rate_hz):
                    continue
                c, s = pointcloud2_to_voxels(msg)
                frames.append(c)
                stamps.append(st)
                if len(s):
                    sizes.append(float(np.median(s)))
            if not frames:
                raise BagInputError(f"{bag}: {VOXELS_TOPIC} has no messages")
            return frames, (float(np.median(sizes)) if sizes else 0.0), stamps, {
                "input": VOXELS_TOPIC, "read_s": time.perf_counter() - t0}
        return _carve_bag(reader, bag, rate_hz, carver_params or {}, progress, t0)


def _carve_bag(reader: BagReader, bag: Path, rate_hz: float, params: dict[str, Any], progress: bool,
               t0: float) -> tuple[list[F32], float, list[int], dict[str, Any]]:
    from hand_carver.cli import camera_topics, route_camera_message
    from hand_carver.config import CarverConfig
    from hand_carver.core import CarverCore, SetResult
    from hand_carver.errors import CarverError, FrameError
    from hand_carver.sync import StampSynchronizer

    p = dict(params)
    ns = str(p.get("namespace", "/hand"))
    cams = camera_topics(reader.topics, ns)
    with_images = sorted(i for i, k in cams.items() if "image_raw" in k)
    if not with_images:
        raise BagInputError(f"{bag} has neither {VOXELS_TOPIC} nor {ns}/cam<i>/image_raw topics; topics: "
                            f"{sorted(reader.topics)}")
    p.setdefault("num_cameras", max(with_images) + 1)
    try:
        cfg = CarverConfig.from_flat(p)
    except CarverError as exc:
        raise BagInputError(f"carver parameters: {exc}") from exc
    core = CarverCore(cfg, None)
    route = {t: (kind, i) for i, kinds in cams.items() for kind, t in kinds.items() if i < cfg.num_cameras}
    frames: list[F32] = []
    stamps: list[int] = []
    sizes: list[float] = []
    kept: list[int] = []
    clock = {"t": 0.0}
    drops: dict[str, int] = {}

    def handle(outcomes: list[tuple[int, Any]]) -> None:
        for stamp, out in outcomes:
            if isinstance(out, FrameError):
                drops[out.reason] = drops.get(out.reason, 0) + 1
                continue
            assert isinstance(out, SetResult)
            frames.append(out.carve.centres)
            stamps.append(int(stamp))
            sizes.append(float(out.carve.voxel_size))

    def on_set(stamp_ns: int, images: list[Image]) -> None:
        if _keep(int(stamp_ns), kept, rate_hz):
            handle(core.submit(stamp_ns, images, clock["t"]))

    sync = StampSynchronizer(cfg.num_cameras, on_set, cfg.sync_mode, cfg.sync_slop, cfg.sync_timeout,
                             cfg.sync_queue_size, clock=lambda: clock["t"])
    total = sum(reader.message_counts.get(t, 0) for t in route)
    bar = tqdm(total=total, unit="msg", desc=f"carving {bag.name}", disable=not progress, file=sys.stderr)
    for topic, _, t_ns, data in reader.raw_messages(list(route)):
        bar.update(1)
        clock["t"] = t_ns * 1e-9
        kind, i = route[topic]
        try:
            route_camera_message(core, sync, kind, i, data, clock["t"], handle)
        except FrameError as exc:
            drops[exc.reason] = drops.get(exc.reason, 0) + 1
    sync.flush()
    handle(core.expire(float("inf")))
    bar.close()
    if not frames:
        raise BagInputError(f"{bag}: no capture set could be carved (drops: {drops or 'none'}); check camera_info "
                            "and pose topics and the silhouettes")
    order = np.argsort(stamps, kind="stable")
    return ([frames[i] for i in order], float(np.median(sizes)), [stamps[i] for i in order],
            {"input": "carved camera images", "carve_drops": drops, "carve_s": time.perf_counter() - t0})


def calibrate_bag(bag: str | Path, name: str, config: CalibConfig | None = None, rate_hz: float = 15.0,
                  carver_params: dict[str, Any] | None = None, progress: bool = True) -> tuple[CalibrationResult,
                                                                                            dict[str, Any]]:
    """Load (or carve) a bag's frames and calibrate; returns the result and the loading info."""
    check_name(name)
    frames, h, stamps, info = load_frames(bag, rate_hz, carver_params, progress)
    bar = tqdm(total=100, desc="calibrating", unit="%", disable=not progress, file=sys.stderr)
    weights = {"phases": 40.0, "fit": 60.0}
    done = {"phases": 0.0, "fit": 0.0}

    def prog(stage: str, frac: float) -> None:
        done[stage] = weights[stage] * frac
        bar.n = int(sum(done.values()))
        bar.refresh()

    try:
        res = calibrate_frames(frames, h, name, config, source=str(Path(bag).resolve()), stamps_ns=stamps,
                               progress=prog)
    finally:
        bar.close()
    res.profile.provenance["input"] = info["input"]
    return res, info


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``hand-calib``."""
    ap = argparse.ArgumentParser(prog="hand-calib", description=__doc__.split("\n\n")[0])
    ap.add_argument("calib_bag", help="calibration rosbag2 directory (/hand/voxels, or camera images to carve)")
    ap.add_argument("--name", required=True, help="profile name ([A-Za-z0-9_-]+)")
    ap.add_argument("--out-dir", default="profiles", help="profile directory (default: profiles)")
    ap.add_argument("--force", action="store_true", help="overwrite an existing profile of that name")
    ap.add_argument("--rate", type=float, default=15.0, help="capture sets per second used (0 = all; default 15)")
    ap.add_argument("--quiet", action="store_true", help="no progress bars")
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    """Console entry point: prints a summary and a JSON line; exit code 0 on success, 2 on bad input."""
    args = build_parser().parse_args(argv)
    try:
        target = resolve_profile_path(args.out_dir, args.name)
        if target.exists() and not args.force:
            raise BagInputError(f"{target} already exists; pass --force to replace it")
        t0 = time.perf_counter()
        res, info = calibrate_bag(args.calib_bag, args.name, rate_hz=args.rate, progress=not args.quiet)
        path = save_profile(res.profile, target, overwrite=args.force)
    except (CalibError, BagError, HandMsgsError, OSError) as exc:
        print(f"hand-calib: error: {exc}", file=sys.stderr)
        return 2
    p = res.profile
    print(f"wrote {path} (surface {p.surface_file}, {len(p.surface.points)} voxels)")
    print(f"{'finger':8s} {'CM-MCP':>7s} {'MCP-PIP':>8s} {'PIP-DIP':>8s} {'DIP-tip':>8s} {'overlap':>8s}  (mm)")
    for f, ls in p.links.items():
        ov = p.fit.get("fingers", {}).get(f, {}).get("overlap_mean")
        print(f"{f:8s} " + " ".join(f"{v * 1000:8.1f}" for v in ls) + (f" {ov:8.3f}" if ov is not None else ""))
    summary = {"profile": str(path), "frames": p.fit["frames"], "overlap_mean": p.fit["overlap_mean"],
               "seconds": time.perf_counter() - t0, **{k: v for k, v in info.items() if k != "input"},
               "input": info["input"]}
    print(json.dumps(summary, sort_keys=True, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
