"""``hand-rig-calib``: calibrate a multi-camera rig from ChArUco board views and write the rig YAML.

Input is either image folders (``DIR/cam0/*.png``, ``DIR/cam1/*.png``, ...; files with the same stem in different
folders are one synchronized view) or a bag with ``/hand/cam{i}/image_raw`` (images with equal header stamps are
one view).  The board comes from ``--board board.yaml`` or from ``--squares/--square-length/--marker-length``.
The rig YAML (hand_msgs_py.camera schema; ``--devices`` adds the camera node's ``device`` keys) is written
atomically and never replaces an existing file unless ``--force``.  Exit status 0 on success, 2 on bad input.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # lsmr's BLAS-1 calls crawl with threads on a busy machine

import argparse
import json
import re
import sys
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from hand_msgs_py.atomic import atomic_write, atomic_write_text
from hand_msgs_py.camera import save_rig
from hand_msgs_py.errors import HandMsgsError

from .calibrate import LOSSES, CalibOptions, RigCalibration, calibrate_rig
from .charuco import BoardSpec, Detection, detect
from .errors import BoardSpecError, HandRigError, InputError

IMAGE_SUFFIXES = {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm"}
_CAM_DIR = re.compile(r"^cam(0|[1-9][0-9]*)$")


def read_image_folders(root: str | os.PathLike[str], spec: BoardSpec
                       ) -> tuple[list[str], list[tuple[int, int]], list[dict[int, Detection]], list[str]]:
    """Detect the board in ``root/cam{i}/*``: camera names, image sizes, views[v][cam], view names (file stems)."""
    base = Path(root)
    if not base.is_dir():
        raise InputError(f"image folder {base} does not exist")
    dirs = sorted((p for p in base.iterdir() if p.is_dir() and _CAM_DIR.match(p.name)),
                  key=lambda p: int(p.name[3:]))
    if not dirs:
        raise InputError(f"{base} has no camera folders named cam0, cam1, ...")
    names = [d.name for d in dirs]
    if names != [f"cam{i}" for i in range(len(names))]:
        raise InputError(f"{base}: camera folders must be cam0..cam{len(names) - 1} without gaps, got {names}")
    stems: dict[str, dict[int, Path]] = defaultdict(dict)
    for c, d in enumerate(dirs):
        for f in d.iterdir():
            if f.suffix.lower() in IMAGE_SUFFIXES:
                stems[f.stem][c] = f
    if not stems:
        raise InputError(f"{base}: the camera folders contain no images ({sorted(IMAGE_SUFFIXES)})")
    sizes: list[tuple[int, int] | None] = [None] * len(names)
    views: list[dict[int, Detection]] = []
    view_names = sorted(stems)
    for stem in view_names:
        dets: dict[int, Detection] = {}
        for c, f in sorted(stems[stem].items()):
            img = cv2.imread(str(f), cv2.IMREAD_GRAYSCALE)
            if img is None:
                raise InputError(f"cannot read image {f}")
            _check_size(sizes, c, names[c], (img.shape[1], img.shape[0]), str(f))
            det = detect(spec, img)
            if len(det):
                dets[c] = det
        views.append(dets)
    missing = [names[c] for c, s in enumerate(sizes) if s is None]
    if missing:
        raise InputError(f"{base}: camera folder(s) {missing} contain no images")
    return names, [s for s in sizes if s is not None], views, view_names


def _check_size(sizes: list[tuple[int, int] | None], c: int, name: str, size: tuple[int, int], where: str) -> None:
    known = sizes[c]
    if known is None:
        sizes[c] = size
    elif known != size:
        raise InputError(f"{where}: {name} image is {size[0]}x{size[1]} but its earlier images are "
                         f"{known[0]}x{known[1]}")


def read_bag(path: str | os.PathLike[str], spec: BoardSpec, namespace: str = "/hand"
             ) -> tuple[list[str], list[tuple[int, int]], list[dict[int, Detection]], list[str]]:
    """Detect the board in a bag's ``{namespace}/cam{i}/image_raw`` images, grouped into views by header stamp."""
    from hand_msgs_py.bagio import BagReader
    from hand_msgs_py.convert import image_to_numpy, stamp_to_ns

    pattern = re.compile(re.escape(namespace) + r"/cam(0|[1-9][0-9]*)/image_raw$")
    by_stamp: dict[int, dict[int, Detection]] = defaultdict(dict)
    with BagReader(path) as bag:
        topics = {t: int(m.group(1)) for t in bag.topics if (m := pattern.match(t))}
        if not topics:
            raise InputError(f"bag {path} has no {namespace}/cam<i>/image_raw topics")
        n = max(topics.values()) + 1
        if sorted(topics.values()) != list(range(n)):
            raise InputError(f"bag {path}: image topics must cover cam0..cam{n - 1}, got "
                             f"{sorted(topics.values())}")
        sizes: list[tuple[int, int] | None] = [None] * n
        for topic, _, _, msg in bag.messages(topics=list(topics)):
            c = topics[topic]
            try:
                img = image_to_numpy(msg)
            except HandMsgsError as exc:
                raise InputError(f"bag {path}, {topic}: {exc}") from exc
            if img.dtype != np.uint8:
                img = (img >> 8).astype(np.uint8)
            if img.ndim == 3:
                img = np.asarray(cv2.cvtColor(img, cv2.COLOR_RGB2GRAY if msg.encoding == "rgb8"
                                              else cv2.COLOR_BGR2GRAY), dtype=np.uint8)
            _check_size(sizes, c, f"cam{c}", (img.shape[1], img.shape[0]), f"bag {path}, {topic}")
            stamp = stamp_to_ns(msg.header.stamp)
            d = detect(spec, img)
            if len(d):
                by_stamp[stamp][c] = d
            else:
                by_stamp.setdefault(stamp, {})
    stamps = sorted(by_stamp)
    return ([f"cam{i}" for i in range(n)], [s if s is not None else (0, 0) for s in sizes],
            [by_stamp[s] for s in stamps], [str(s) for s in stamps])


def board_from_args(args: argparse.Namespace) -> BoardSpec:
    """The board spec from ``--board`` or from the individual options (not both)."""
    individual = [args.squares, args.square_length, args.marker_length]
    if args.board is not None:
        if any(v is not None for v in individual):
            raise BoardSpecError("give the board either as --board FILE or as --squares/--square-length/"
                                 "--marker-length, not both")
        return BoardSpec.load(args.board)
    if any(v is None for v in individual):
        raise BoardSpecError("the board spec needs --board FILE, or all of --squares WxH, --square-length M and "
                             "--marker-length M")
    m = re.fullmatch(r"(\d+)x(\d+)", args.squares)
    if m is None:
        raise BoardSpecError(f"--squares must look like 10x8 (squares along x and y), got {args.squares!r}")
    return BoardSpec(int(m.group(1)), int(m.group(2)), args.square_length, args.marker_length, args.dictionary,
                     args.legacy)


def parse_devices(text: str | None, n: int) -> list[dict[str, Any]] | None:
    """``--devices 0,1,/path/video.avi`` -> per-camera ``{"device": ...}`` extras for the camera node."""
    if text is None:
        return None
    items = [t.strip() for t in text.split(",")]
    if len(items) != n:
        raise InputError(f"--devices lists {len(items)} devices but the rig has {n} cameras")
    return [{"device": int(t) if t.isdigit() else t} for t in items]


def build_parser() -> argparse.ArgumentParser:
    """The command-line interface."""
    ap = argparse.ArgumentParser(prog="hand-rig-calib", description=__doc__.splitlines()[0])
    src = ap.add_mutually_exclusive_group(required=True)
    src.add_argument("--write-board", metavar="PNG", help="only write a printable image of the board (at "
                                                          "--board-dpi) and exit")
    src.add_argument("--images", help="folder with cam0/, cam1/, ... image sub-folders (same file stem = same view)")
    src.add_argument("--bag", help="rosbag2 directory with /hand/cam{i}/image_raw")
    ap.add_argument("--namespace", default="/hand", help="topic namespace in the bag (default /hand)")
    ap.add_argument("--out", help="rig YAML to write (required unless --write-board)")
    ap.add_argument("--board-dpi", type=float, default=300.0, help="print resolution for --write-board")
    ap.add_argument("--force", action="store_true", help="replace an existing rig YAML / report")
    ap.add_argument("--report", help="also write the calibration report as JSON here")
    ap.add_argument("--board", help="board spec YAML (squares_x, squares_y, square_length, marker_length, "
                                    "dictionary, legacy_pattern)")
    ap.add_argument("--squares", help="squares along x and y, e.g. 10x8")
    ap.add_argument("--square-length", type=float, help="square side in metres")
    ap.add_argument("--marker-length", type=float, help="marker side in metres")
    ap.add_argument("--dictionary", default="DICT_4X4_50", help="cv2.aruco dictionary (default DICT_4X4_50)")
    ap.add_argument("--legacy", action="store_true", help="board printed with the pre-4.6 OpenCV pattern")
    ap.add_argument("--world", default="board", help="'board' (board's first pose, z out of the printed face) "
                                                     "or a camera name such as cam0")
    ap.add_argument("--devices", help="comma list of camera-node devices, one per camera (ints or paths)")
    ap.add_argument("--min-corners", type=int, default=8)
    ap.add_argument("--min-views", type=int, default=4)
    ap.add_argument("--max-incidence", type=float, default=60.0, help="drop views seen more obliquely (deg)")
    ap.add_argument("--no-distortion", action="store_true", help="fix D = 0 (pinhole)")
    ap.add_argument("--k3", action="store_true", help="also estimate k3 (default: k3 = 0)")
    ap.add_argument("--fix-intrinsics-in-ba", action="store_true",
                    help="bundle-adjust extrinsics and board poses only")
    ap.add_argument("--loss", default="soft_l1", choices=LOSSES)
    ap.add_argument("--f-scale", type=float, default=1.0, help="robust loss scale in pixels")
    return ap


def run(args: argparse.Namespace) -> RigCalibration:
    """Detect, calibrate and write; raises the domain errors."""
    spec = board_from_args(args)
    if args.out is None:
        raise InputError("--out RIG.yaml is required")
    try:
        opt = CalibOptions(min_corners=args.min_corners, min_views=args.min_views,
                           estimate_distortion=not args.no_distortion, fix_k3=not args.k3,
                           refine_intrinsics=not args.fix_intrinsics_in_ba, max_incidence_deg=args.max_incidence,
                           loss=args.loss, f_scale_px=args.f_scale, world=args.world)
    except ValueError as exc:
        raise InputError(str(exc)) from exc
    out = Path(args.out)
    if out.exists() and not args.force:
        raise InputError(f"{out} already exists; pass --force to replace it")
    if args.images is not None:
        names, sizes, views, view_names = read_image_folders(args.images, spec)
    else:
        names, sizes, views, view_names = read_bag(args.bag, spec, args.namespace)
    extras = parse_devices(args.devices, len(names))
    if args.world != "board" and args.world not in names:
        raise InputError(f"--world must be 'board' or one of {names}, got {args.world!r}")
    cal = calibrate_rig(spec, names, sizes, views, opt)
    report = cal.report()
    report["board"] = spec.to_dict()
    report["first_view_name"] = view_names[report["first_view"]]
    if args.report:
        atomic_write_text(args.report, json.dumps(report, indent=2) + "\n", overwrite=args.force)
    save_rig(cal.rig, out, overwrite=args.force, extras=extras)
    return cal


def write_board(args: argparse.Namespace) -> Path:
    """Write the board as a PNG whose pixels are 1/dpi inch, with a one-square white margin (atomic)."""
    spec = board_from_args(args)
    if not args.board_dpi > 0:
        raise InputError(f"--board-dpi must be positive, got {args.board_dpi}")
    px = max(20, int(round(spec.square_length / 0.0254 * args.board_dpi)))
    img = spec.board_image(px, margin_px=px)
    ok, buf = cv2.imencode(".png", img)
    if not ok:
        raise InputError("PNG encoding of the board image failed")
    return atomic_write(args.write_board, lambda p: p.write_bytes(buf.tobytes()), overwrite=args.force)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; prints the per-camera table, or ``error: ...`` and exits 2."""
    args = build_parser().parse_args(argv)
    if args.write_board is not None:
        try:
            path = write_board(args)
        except (HandRigError, HandMsgsError, FileExistsError) as exc:
            print(f"hand-rig-calib: error: {exc}", file=sys.stderr)
            return 2
        print(f"wrote {path}: print it at {args.board_dpi:g} dpi without scaling, then check that a square "
              f"measures {board_from_args(args).square_length * 1000:g} mm")
        return 0
    try:
        cal = run(args)
    except (HandRigError, HandMsgsError, FileExistsError) as exc:
        print(f"hand-rig-calib: error: {exc}", file=sys.stderr)
        return 2
    print(cal.table())
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
