"""Pre-flight checks of ``hand-eval``: the input bags and the output directory, in seconds, before any process
starts.

* :func:`check_input_bag`: the bag opens (a corrupt one: :class:`~hand_eval.errors.CorruptBagError`, exit 4); it has
  ground truth to score against (else :class:`~hand_eval.errors.MetricsError`, exit 5, as documented); and, when
  the graph has a carver, its camera input passes the carver's check
  (:func:`hand_carver.preflight.check_camera_input`: topics, camera_info and pose per camera, encodings, image
  sizes against camera_info, a calibration that sees the workspace) -- else :class:`PreflightError`, exit 2.
* :func:`check_calibration_bag`: the ``--calibrate`` bag passes hand-calib's own pre-flight check
  (:func:`hand_calib.cli.check_calibration_input`).
* :func:`check_output_dir`: ``-o`` can be written, and every file hand-eval would replace in it is recognisably
  hand-eval's own (its metrics.json, reports, plots, logs, the replay bag of this project); anything else there
  (:class:`OutputError`, exit 2) is left alone.  Nothing is created by the check.

``python -m hand_eval.preflight BAG [BAG ...] [--calibration]`` runs the bag checks alone and prints what it found.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from hand_calib.cli import check_calibration_input
from hand_calib.errors import CalibError
from hand_carver.errors import CarverError
from hand_carver.preflight import CameraInputReport, check_camera_input
from hand_msgs_py import contract as C
from hand_msgs_py.bagio import BagReader, project_bag_problem
from hand_msgs_py.camera import load_rig
from hand_msgs_py.errors import BagError, HandMsgsError
from hand_msgs_py.outputs import OutputPathError, check_writable_dir, existing_ancestor

from .errors import CorruptBagError, HandEvalError, MetricsError


class PreflightError(HandEvalError):
    """An input bag cannot be replayed through the graph: its camera input or calibration is unusable."""

    exit_code = 2


class OutputError(HandEvalError):
    """The output directory cannot be written, or holds files hand-eval would replace that are not its own."""

    exit_code = 2


def check_input_bag(bag: Path, carver: bool = True) -> CameraInputReport | None:
    """Check one input bag (see the module docstring); returns the camera-input report when ``carver``."""
    try:
        with BagReader(bag) as reader:
            counts = reader.message_counts
    except BagError as exc:
        raise CorruptBagError(str(exc)) from None
    if counts.get(C.GT_JOINT_STATES_TOPIC, 0) == 0:
        raise MetricsError(f"bag {bag} has no ground truth ({C.GT_JOINT_STATES_TOPIC}); cannot score it")
    if not carver:
        return None
    try:
        return check_camera_input(bag)
    except BagError as exc:
        raise CorruptBagError(str(exc)) from None
    except (CarverError, HandMsgsError) as exc:
        raise PreflightError(str(exc)) from None


def check_calibration_bag(bag: Path) -> str:
    """Check the ``--calibrate`` bag with hand-calib's pre-flight check; returns the input it will use."""
    try:
        return check_calibration_input(bag)
    except BagError as exc:
        raise CorruptBagError(str(exc)) from None
    except (CalibError, CarverError, HandMsgsError) as exc:
        raise PreflightError(f"calibration bag: {exc}") from None


# --------------------------------------------------------------------------------------------------- output

#: per-bag outputs -> how to recognise hand-eval's own
_OWN_FILES = ("metrics.json", "report.md", "report.html", "graph.log", "rig.yaml")
_OWN_DIRS = ("plots", "replay")
#: outputs in the top directory of a multi-bag run (and of --calibrate)
_TOP_FILES = ("summary.md", "calibration.log")
_TOP_DIRS = ("profiles",)


def _text_head(path: Path, n: int = 4096) -> str | None:
    try:
        with open(path, "rb") as fh:
            return fh.read(n).decode("utf-8")
    except (OSError, UnicodeDecodeError):
        return None


def _file_problem(path: Path) -> str | None:
    """None when ``path`` is a file hand-eval wrote (by name and content), else why not."""
    if path.is_symlink():
        return "it is a symbolic link"
    if not path.is_file():
        return "it is not a regular file"
    name = path.name
    head = _text_head(path)
    if head is None:
        return "it is not a text file"
    if name == "metrics.json":
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            return f"it is not JSON ({exc})"
        return None if isinstance(data, dict) and "sets_sent" in data and "bag" in data else \
            "it is not a hand-eval metrics file"
    if name == "report.md":
        return None if head.startswith("# hand-eval report") else "it is not a hand-eval report"
    if name == "report.html":
        return None if "<title>hand-eval report" in head else "it is not a hand-eval report"
    if name == "summary.md":
        return None if head.startswith("# hand-eval summary") else "it is not a hand-eval summary"
    if name == "rig.yaml":
        try:
            load_rig(path)
        except (HandMsgsError, OSError) as exc:
            return f"it is not a rig file ({str(exc)[:120]})"
        return None
    if name in ("graph.log", "calibration.log"):
        lines = [ln for ln in head.splitlines()[:-1] if ln.strip()]
        ok = all(ln.startswith("[") for ln in lines) if name == "graph.log" else True
        return None if ok else "it is not a graph log"
    return "hand-eval does not write it"


def _dir_problem(path: Path) -> str | None:
    """None when the directory ``path`` is hand-eval's (a project bag for replay/, PNGs for plots/, profiles)."""
    if path.is_symlink():
        return "it is a symbolic link"
    if not path.is_dir():
        return "it is not a directory"
    if path.name == "replay":
        return project_bag_problem(path)
    if path.name == "plots":
        foreign = [p.name for p in path.iterdir() if not (p.is_file() and p.suffix == ".png")]
        return f"it holds files that are not plots: {foreign[:3]}" if foreign else None
    if path.name == "profiles":
        foreign = [p.name for p in path.iterdir() if not (p.is_file() and p.suffix in (".yaml", ".npz"))]
        return f"it holds files that are not profiles: {foreign[:3]}" if foreign else None
    return "hand-eval does not write it"


def check_output_dir(outdir: Path, bags: Sequence[Path], calibrate: bool = False) -> None:
    """OutputError unless hand-eval can write its results for ``bags`` into ``outdir`` (see the module docstring)."""
    if outdir.is_symlink() and not outdir.is_dir():
        raise OutputError(f"-o {outdir}: it is a dangling symbolic link")
    if outdir.exists() and not outdir.is_dir():
        raise OutputError(f"-o {outdir}: it exists and is not a directory")
    try:
        check_writable_dir(outdir if outdir.exists() else existing_ancestor(outdir), outdir)
    except OutputPathError as exc:
        raise OutputError(f"-o {outdir}: {exc}") from None
    dirs = [outdir] if len(bags) == 1 else [outdir / b.name for b in bags]
    checks: list[tuple[Path, bool]] = [(d / n, False) for d in dirs for n in _OWN_FILES]
    checks += [(d / n, True) for d in dirs for n in _OWN_DIRS]
    if len(bags) > 1 or calibrate:
        checks += [(outdir / n, False) for n in _TOP_FILES] + [(outdir / n, True) for n in _TOP_DIRS]
    for d in dirs:
        if d.exists() and not d.is_dir():
            raise OutputError(f"-o {outdir}: {d} exists and is not a directory")
    for path, is_dir in checks:
        if not (path.exists() or path.is_symlink()):
            continue
        why = _dir_problem(path) if is_dir else _file_problem(path)
        if why is not None:
            raise OutputError(f"-o {outdir}: refusing to replace {path}: {why}; choose another output directory")


# --------------------------------------------------------------------------------------------------- CLI

def main(argv: Sequence[str] | None = None) -> int:
    """``python -m hand_eval.preflight``: check bags; exit 0, or the error's exit code with one line."""
    ap = argparse.ArgumentParser(prog="hand-eval-preflight", description=__doc__.split("\n\n")[0])
    ap.add_argument("bags", nargs="+", type=Path, help="bag directories")
    ap.add_argument("--calibration", action="store_true", help="check them as calibration bags (hand-calib input)")
    ap.add_argument("--no-carver", action="store_true", help="the graph has no carver: skip the camera-input check")
    args = ap.parse_args(argv)
    try:
        for bag in args.bags:
            if args.calibration:
                print(f"{bag}: ok, calibration input: {check_calibration_bag(bag)}")
                continue
            rep = check_input_bag(bag, carver=not args.no_carver)
            if rep is None:
                print(f"{bag}: ok")
                continue
            print(f"{bag}: ok, {rep.cameras} cameras ({rep.calibration}), encodings "
                  f"{sorted(set(rep.encodings.values()))}, images {min(rep.images.values())}.."
                  f"{max(rep.images.values())} per camera, checked in {rep.seconds:.2f} s")
            for w in rep.warnings:
                print(f"  warning: {w}")
    except HandEvalError as exc:
        print(f"hand-eval-preflight: error: {exc}", file=sys.stderr)
        return exc.exit_code
    return 0


if __name__ == "__main__":
    sys.exit(main())
