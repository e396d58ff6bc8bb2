"""``hand-carve IN_BAG -o OUT_BAG``: the carver's code path over a bag, offline, with a progress bar.

The bag is carved by :mod:`hand_carver.offline` (the node's synchronizer and core; bag log time drives the timeout
clock, so a run is deterministic) and the clouds are written as ``/hand/voxels`` (log time = the log time of the
frame that completed the set, header stamp = the set's stamp).  Every other topic is passed through byte for byte;
the image topics are left out unless ``--keep-images``.  The output bag is written atomically (temp directory +
rename).

Before anything is read the output is checked (:func:`hand_msgs_py.outputs.check_output`: writable, not there
unless ``--force``, and ``--force`` replaces only a bag of this project) and the input bag's camera input is
pre-flighted (:func:`hand_carver.preflight.check_camera_input`); a bag of which no set can be carved writes nothing.
Exit status 0 when at least one set was carved, 2 otherwise (bad input, bad output path, nothing carved).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml

from hand_msgs_py.bagio import BagWriter, project_bag_problem
from hand_msgs_py.convert import ns_to_stamp, voxels_to_pointcloud2
from hand_msgs_py.errors import BagError, HandMsgsError
from hand_msgs_py.outputs import check_output

from .config import CarverConfig, flatten_params
from .errors import BagCarveError, CarverError
from .offline import BagCarver, CarvedFrame, bag_cameras
from .preflight import check_camera_input


def _parse_value(text: str) -> Any:
    """``--set key=value`` values are YAML scalars or lists (``0.004``, ``[0, 0, 0.1]``, ``color``)."""
    return yaml.safe_load(text)


def carve_bag(in_bag: str | Path, out_bag: str | Path, params: dict[str, Any] | None = None, overwrite: bool = False,
              keep_images: bool = False, progress: bool = True) -> dict[str, Any]:
    """Carve ``in_bag`` into ``out_bag`` (flat carver ``params``; ``num_cameras`` defaults to the bag's); returns a
    summary (sets carved, drops by reason, voxel counts, the first warnings).

    The output path and the input's camera input are checked first; BagCarveError when no set could be carved
    (then nothing is written)."""
    p = dict(params or {})
    in_bag, out_bag = Path(in_bag), Path(out_bag)
    check_output(out_bag, overwrite, "--force", project_bag_problem)
    if "num_cameras" not in p:
        p["num_cameras"] = bag_cameras(in_bag, str(p.get("namespace", CarverConfig().namespace)))
    cfg = CarverConfig.from_flat(p)
    report = check_camera_input(in_bag, cfg)
    summary: dict[str, Any] = {"sets_carved": 0, "voxels_min": None, "voxels_max": 0,
                               "preflight_warnings": report.warnings}
    image_topics = {f"{cfg.namespace}/cam{i}/image_raw" for i in range(cfg.num_cameras)}
    with BagWriter(out_bag, overwrite=overwrite) as writer:
        def copy(topic: str, msgtype: str, t_ns: int, data: bytes) -> None:
            """Pass every message but the carved images through (latched topics stay latched)."""
            if keep_images or topic not in image_topics:
                writer.write_raw(topic, msgtype, data, t_ns, latched=topic in carver.latched_topics)

        carver = BagCarver(in_bag, cfg, progress=progress, on_message=copy)
        for frame in carver:
            _write_voxels(writer, frame, cfg.publish_surface, cfg.namespace, carver.frame_id)
            v = len(frame.cloud)
            summary["sets_carved"] += 1
            summary["voxels_min"] = v if summary["voxels_min"] is None else min(summary["voxels_min"], v)
            summary["voxels_max"] = max(summary["voxels_max"], v)
        if not summary["sets_carved"]:
            drops = ", ".join(f"{k} {v}" for k, v in sorted({**carver.drops, **carver.sync_drops}.items()))
            first = f"; first: {carver.warnings[0]}" if carver.warnings else ""
            raise BagCarveError(f"no set of {in_bag} could be carved ({carver.core.frames_in} frames; dropped: "
                                f"{drops or 'none'}){first}; {out_bag} not written")
    summary.update(frames_in=carver.core.frames_in, dropped=carver.drops, sync=carver.sync_drops,
                   warnings=carver.warnings)
    return summary


def _write_voxels(writer: BagWriter, frame: CarvedFrame, surface: bool, ns: str, frame_id: str) -> None:
    stamp = ns_to_stamp(frame.stamp_ns)
    res = frame.result
    writer.write(f"{ns}/voxels", voxels_to_pointcloud2(res.carve.centres, res.carve.leaf_size, frame_id, stamp),
                 frame.log_ns)
    if surface and res.surface is not None:
        writer.write(f"{ns}/voxels_surface", voxels_to_pointcloud2(res.surface, res.carve.leaf_size, frame_id, stamp),
                     frame.log_ns)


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
    for w in summary.pop("preflight_warnings") + summary.pop("warnings"):
        print(f"warning: {w}", file=sys.stderr)
    print(f"carved {summary['sets_carved']} sets from {summary['frames_in']} frames into {args.output}")
    print(json.dumps(summary, sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
