"""``hand-carve IN_BAG -o OUT_BAG``: the carver's code path over a bag, offline, with a progress bar.

Camera images are synchronized by stamp exactly as in the node (bag log time drives the timeout clock, so a run is
deterministic), carved and written as ``/hand/voxels`` (log time = the log time of the frame that completed the set,
header stamp = the set's stamp).  Every other topic is passed through byte for byte; the image topics are left out
unless ``--keep-images``.  The output bag is written atomically (temp directory + rename).
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path
from typing import Any, Callable, Sequence

import yaml
from rclpy.serialization import deserialize_message
from geometry_msgs.msg import TransformStamped
from sensor_msgs.msg import CameraInfo, Image
from tqdm import tqdm

from hand_msgs_py.bagio import BagReader, BagWriter
from hand_msgs_py.camera import load_rig
from hand_msgs_py.contract import WORLD_FRAME
from hand_msgs_py.convert import ns_to_stamp, stamp_to_ns, voxels_to_pointcloud2
from hand_msgs_py.errors import BagError, HandMsgsError

from .config import CarverConfig, flatten_params
from .core import CarverCore, SetResult
from .errors import BagCarveError, CarverError, FrameError
from .sync import StampSynchronizer

_TOPIC_RE = re.compile(r"^(?P<ns>/.*)/cam(?P<i>0|[1-9][0-9]*)/(?P<kind>image_raw|camera_info|pose)$")


def _parse_value(text: str) -> Any:
    """``--set key=value`` values are YAML scalars or lists (``0.004``, ``[0, 0, 0.1]``, ``color``)."""
    return yaml.safe_load(text)


def camera_topics(topics: dict[str, str], namespace: str) -> dict[int, dict[str, str]]:
    """Camera index -> {kind: topic} for the bag's ``{ns}/cam{i}/...`` topics."""
    out: dict[int, dict[str, str]] = {}
    for t in topics:
        m = _TOPIC_RE.match(t)
        if m and m.group("ns") == namespace:
            out.setdefault(int(m.group("i")), {})[m.group("kind")] = t
    return out


def carve_bag(in_bag: str | Path, out_bag: str | Path, params: dict[str, Any] | None = None, overwrite: bool = False,
              keep_images: bool = False, progress: bool = True) -> dict[str, Any]:
    """Carve ``in_bag`` into ``out_bag``; returns a summary (sets carved, drops by reason, voxel counts)."""
    p = dict(params or {})
    in_bag, out_bag = Path(in_bag), Path(out_bag)
    if out_bag.exists() and not overwrite:
        raise BagCarveError(f"{out_bag} already exists; pass --force to replace it")
    with BagReader(in_bag) as reader:
        topics = reader.topics
        ns = str(p.get("namespace", "/hand"))
        cams = camera_topics(topics, ns)
        with_images = sorted(i for i, k in cams.items() if "image_raw" in k)
        if not with_images:
            raise BagCarveError(f"{in_bag} has no {ns}/cam<i>/image_raw topics; topics: {sorted(topics)}")
        n = int(p.get("num_cameras", max(with_images) + 1))
        p["num_cameras"] = n
        missing = [i for i in range(n) if i not in with_images]
        if missing:
            raise BagCarveError(f"{in_bag} has no image topic for cameras {missing} of {n}")
        cfg = CarverConfig.from_flat(p)
        rig = load_rig(cfg.rig_file) if cfg.rig_file else None
        core = CarverCore(cfg, rig)
        route: dict[str, tuple[str, int]] = {}
        for i, kinds in cams.items():
            if i < n:
                for kind, t in kinds.items():
                    route[t] = (kind, i)
        latched = reader.latched_topics
        total = sum(reader.message_counts.values())
        clock = {"t": 0.0}
        summary: dict[str, Any] = {"sets_carved": 0, "voxels_min": None, "voxels_max": 0, "warnings": []}
        with BagWriter(out_bag, overwrite=overwrite) as writer:
            pending_log_ns = {"t": 0}

            def handle(outcomes: list[tuple[int, SetResult | FrameError]]) -> None:
                for _, out in outcomes:
                    if isinstance(out, FrameError):
                        if len(summary["warnings"]) < 20 and out.reason != "background_learning":
                            summary["warnings"].append(f"{out.reason}: {out}")
                        continue
                    _write_voxels(writer, out, pending_log_ns["t"], cfg.publish_surface, ns,
                                  WORLD_FRAME if rig is None else rig.frame_id)
                    summary["sets_carved"] += 1
                    v = len(out.carve.centres)
                    summary["voxels_min"] = v if summary["voxels_min"] is None else min(summary["voxels_min"], v)
                    summary["voxels_max"] = max(summary["voxels_max"], v)

            def on_set(stamp_ns: int, images: list[Image]) -> None:
                handle(core.submit(stamp_ns, images, clock["t"]))

            sync = StampSynchronizer(n, on_set, cfg.sync_mode, cfg.sync_slop, cfg.sync_timeout, cfg.sync_queue_size,
                                     clock=lambda: clock["t"])
            bar = tqdm(total=total, unit="msg", desc=f"carving {in_bag.name}", disable=not progress, file=sys.stderr)
            for topic, msgtype, t_ns, data in reader.raw_messages():
                bar.update(1)
                clock["t"] = t_ns * 1e-9
                kind, i = route.get(topic, ("", -1))
                if kind != "image_raw" or keep_images:
                    writer.write_raw(topic, msgtype, data, t_ns, latched=topic in latched)
                if kind == "image_raw":
                    core.frames_in += 1
                    pending_log_ns["t"] = t_ns
                try:
                    route_camera_message(core, sync, kind, i, data, clock["t"], handle)
                except FrameError as exc:
                    core.drops[exc.reason] += 1
                    if len(summary["warnings"]) < 20:
                        summary["warnings"].append(f"{exc.reason}: {exc}")
            sync.flush()
            handle(core.expire(float("inf")))
            bar.close()
    summary["frames_in"] = core.frames_in
    summary["dropped"] = {k: v for k, v in core.drops.items() if v}
    summary["sync"] = {k: v for k, v in sync.counts.items() if v}
    return summary


def route_camera_message(core: CarverCore, sync: StampSynchronizer, kind: str, index: int, data: bytes, t_s: float,
                         handle: Callable[[list[tuple[int, SetResult | FrameError]]], None]) -> None:
    """Feed one raw bag message of camera ``index`` to the carver: calibration updates retry held sets, images go
    to the synchronizer (the carver node's path); raises :class:`FrameError` on bad calibration input."""
    if kind == "camera_info":
        core.set_camera_info(index, deserialize_message(data, CameraInfo))
        handle(core.retry(t_s))
    elif kind == "pose":
        core.set_pose(index, deserialize_message(data, TransformStamped))
        handle(core.retry(t_s))
    elif kind == "image_raw":
        msg = deserialize_message(data, Image)
        sync.add(index, stamp_to_ns(msg.header.stamp), msg)


def _write_voxels(writer: BagWriter, res: SetResult, log_ns: int, surface: bool, ns: str, frame: str) -> None:
    stamp = ns_to_stamp(res.stamp_ns)
    writer.write(f"{ns}/voxels", voxels_to_pointcloud2(res.carve.centres, res.carve.voxel_size, frame, stamp), log_ns)
    if surface and res.surface is not None:
        writer.write(f"{ns}/voxels_surface", voxels_to_pointcloud2(res.surface, res.carve.voxel_size, frame, stamp),
                     log_ns)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``hand-carve``."""
    ap = argparse.ArgumentParser(prog="hand-carve", description=__doc__.split("\n\n")[0])
    ap.add_argument("in_bag", help="input rosbag2 directory with /hand/cam<i>/image_raw, camera_info, pose")
    ap.add_argument("-o", "--output", required=True, help="output bag directory (must not exist unless --force)")
    ap.add_argument("--params", help="YAML file of carver parameters: flat names, nested sections or a ROS 2 "
                                     "params file (config/carver.yaml)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="override one parameter, e.g. --set leaf_size=0.004 (repeatable)")
    ap.add_argument("--rig", help="rig YAML to use instead of the bag's camera_info/pose topics")
    ap.add_argument("--keep-images", action="store_true", help="copy the image topics into the output too")
    ap.add_argument("--force", action="store_true", help="replace OUT_BAG if it exists")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    """Console entry point; prints a summary and a JSON line; exit code 0 on success, 2 on bad input."""
    args = build_parser().parse_args(argv)
    params: dict[str, Any] = {}
    try:
        if args.params:
            data = yaml.safe_load(Path(args.params).read_text(encoding="utf-8")) or {}
            if not isinstance(data, dict):
                raise BagCarveError(f"{args.params}: parameters must be a YAML mapping")
            params.update(flatten_params(data))
        for item in args.set:
            key, sep, value = item.partition("=")
            if not sep:
                raise BagCarveError(f"--set needs KEY=VALUE, got {item!r}")
            params[key.strip()] = _parse_value(value)
        if args.rig:
            params["rig_file"] = args.rig
        summary = carve_bag(args.in_bag, args.output, params, overwrite=args.force, keep_images=args.keep_images,
                            progress=not args.quiet)
    except (CarverError, BagError, HandMsgsError, OSError, yaml.YAMLError) as exc:
        print(f"hand-carve: error: {exc}", file=sys.stderr)
        return 2
    for w in summary.pop("warnings"):
        print(f"warning: {w}", file=sys.stderr)
    print(f"carved {summary['sets_carved']} sets from {summary['frames_in']} frames into {args.output}")
    print(json.dumps(summary, sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
