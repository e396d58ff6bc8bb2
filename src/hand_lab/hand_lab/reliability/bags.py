"""Bad bags for the reliability benchmark and the tests: corrupt storage (truncated, flipped bytes with and without
checksums, leftover journals, missing metadata) and content-bad bags (no calibration topics, unknown encodings,
images the size of no camera_info, ...), and the four tools run over them.

:func:`run_tools` runs the player, ``hand-carve``, ``hand-calib`` and ``hand-eval`` on each bag: every run must exit
non-zero with an ``error:`` line and no traceback.  A run that exits 0 or says nothing is *silent*; one whose
stderr holds a Python traceback is a *traceback*.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from geometry_msgs.msg import TransformStamped
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import CameraInfo, Image, JointState

from hand_msgs_py import contract as C
from hand_msgs_py.bagio import CHECKSUM_FILE, BagReader, BagWriter
from hand_msgs_py.convert import matrix_to_transform_stamped, transform_to_matrix

#: corrupt-storage kinds -> what the error message says
CORRUPT_KINDS = {"truncated_mcap": "corrupt or truncated", "db3_with_wal": "leftover sqlite journal",
                 "checksum_mismatch": "checksum mismatch", "missing_metadata": "no metadata.yaml",
                 "flipped_plain_no_sums": "CRC mismatch", "flipped_zstd_no_sums": "corrupt or truncated"}
#: content-bad kinds (every one a valid bag): what is wrong with its camera input
CONTENT_KINDS = ("no_calibration", "no_camera_info", "unknown_encoding", "size_mismatch", "bad_camera_info",
                 "pose_not_rigid", "cameras_look_away", "missing_camera_images", "blank_images")


def _write_plain(path: Path, storage: str, compression: str | None = None) -> Path:
    """A small bag with images and (empty) ground-truth joint states."""
    with BagWriter(path, storage=storage, compression=compression) as w:
        for i in range(40):
            img = Image()
            img.header.stamp.sec = 100 + i
            img.height, img.width, img.encoding, img.step, img.data = 8, 8, "mono8", 8, bytes(range(64))
            w.write("/hand/cam0/image_raw", img, (100 + i) * 10**9)
            js = JointState()
            js.header.stamp.sec = 100 + i
            w.write("/hand/ground_truth/joint_states", js, (100 + i) * 10**9)
    return path


def _storage_file(bag: Path) -> Path:
    return next(p for p in bag.iterdir() if p.suffix in (".mcap", ".db3"))


def corrupt_bag(kind: str, root: Path) -> Path:
    """A bag under ``root`` with the storage damage ``kind`` (one of :data:`CORRUPT_KINDS`)."""
    if kind == "truncated_mcap":
        bag = _write_plain(root / kind, "mcap")
        (bag / CHECKSUM_FILE).unlink()          # the reader itself must catch it, not the sidecar
        f = _storage_file(bag)
        whole = f.read_bytes()
        f.write_bytes(whole[: len(whole) * 2 // 3])
    elif kind == "db3_with_wal":
        bag = _write_plain(root / kind, "sqlite3")
        db = _storage_file(bag)
        (db.parent / (db.name + "-wal")).write_bytes(b"\x37\x7f\x06\x82" + bytes(60))
    elif kind == "checksum_mismatch":
        bag = _write_plain(root / kind, "mcap")
        f = _storage_file(bag)
        data = bytearray(f.read_bytes())
        data[len(data) // 2] ^= 0xFF
        f.write_bytes(bytes(data))
    elif kind in ("flipped_plain_no_sums", "flipped_zstd_no_sums"):
        bag = _write_plain(root / kind, "mcap", None if "plain" in kind else "zstd")
        (bag / CHECKSUM_FILE).unlink()
        f = _storage_file(bag)
        data = bytearray(f.read_bytes())
        at = data.index(bytes(range(64))) if "plain" in kind else len(data) // 2
        for k in range(64):
            data[at + k] ^= 0xFF
        f.write_bytes(bytes(data))
    elif kind == "missing_metadata":
        bag = _write_plain(root / kind, "mcap")
        (bag / "metadata.yaml").unlink()
    else:
        raise ValueError(f"unknown corruption {kind!r}; expected one of {sorted(CORRUPT_KINDS)}")
    return bag


def random_flips(root: Path, n: int, seed: int = 5) -> list[tuple[str, Path]]:
    """``n`` bags without SHA256SUMS (plain and zstd chunks alternately) with 1 or 64 bytes flipped at a random
    place of the MCAP file."""
    rng = np.random.default_rng(seed)
    out = []
    for j in range(n):
        kind = ("flipped_plain_no_sums", "flipped_zstd_no_sums")[j % 2]
        bag = corrupt_bag(kind, root / f"rand{j}")
        f = _storage_file(bag)
        data = bytearray(f.read_bytes())
        pos = int(rng.integers(0, len(data) - 64))
        for i in range(int(rng.choice([1, 64]))):
            data[pos + i] ^= 0xFF
        f.write_bytes(bytes(data))
        out.append((f"random_{kind}_{pos}", bag))
    return out


def sim_bag(path: Path, cameras: int = 4, width: int = 96, height: int = 72, duration: float = 1.0) -> Path:
    """A small simulated bag (user1, motion A at 10 Hz) with images, camera_info, pose and ground truth."""
    from hand_msgs_py.profile import builtin_profile
    from hand_sim.bag import write_sim_bag
    from hand_sim.motions import motion_a
    from hand_sim.rig import default_rig

    write_sim_bag(path, builtin_profile("user1"), default_rig(cameras, width, height),
                  motion_a(fps=10, duration=duration))
    return path


Edit = Callable[[str, str, bytes], bytes | None]


def _rewrite(src: Path, dst: Path, edit: Edit) -> Path:
    """Copy ``src`` to ``dst`` message by message; ``edit(topic, msgtype, data)`` returns the bytes to write, or
    None to leave the message out."""
    with BagReader(src) as reader:
        latched = set(reader.latched_topics)
        with BagWriter(dst) as w:
            for topic, msgtype, t, data in reader.raw_messages():
                out = edit(topic, msgtype, bytes(data))
                if out is not None:
                    w.write_raw(topic, msgtype, out, t, latched=topic in latched)
    return dst


def _image_edit(fn: Callable[[Image], None], cams: tuple[int, ...] = (0,)) -> Edit:
    topics = {C.image_topic(i) for i in cams}

    def edit(topic: str, _ty: str, data: bytes) -> bytes | None:
        if topic not in topics:
            return data
        msg = deserialize_message(data, Image)
        fn(msg)
        return bytes(serialize_message(msg))
    return edit


def _info_edit(fn: Callable[[CameraInfo], None], cams: tuple[int, ...] = (1,)) -> Edit:
    topics = {C.camera_info_topic(i) for i in cams}

    def edit(topic: str, _ty: str, data: bytes) -> bytes | None:
        if topic not in topics:
            return data
        msg = deserialize_message(data, CameraInfo)
        fn(msg)
        return bytes(serialize_message(msg))
    return edit


def content_bad_bag(kind: str, good: Path, root: Path) -> Path:
    """A copy of the good bag ``good`` with the content fault ``kind`` (one of :data:`CONTENT_KINDS`)."""
    dst = root / kind

    def drop(pred: Callable[[str], bool]) -> Edit:
        return lambda topic, _ty, data: None if pred(topic) else data

    def half_size(m: Image) -> None:
        m.width, m.height = m.width // 2, m.height // 2
        m.step = m.width
        m.data = bytes(m.width * m.height)

    def bad_k(m: CameraInfo) -> None:
        k = list(m.k)
        k[0] = float("nan")
        m.k = k

    def blank(m: Image) -> None:
        m.data = bytes(len(m.data))

    edits: dict[str, Edit] = {
        "no_calibration": drop(lambda t: t.endswith(("/camera_info", "/pose"))),
        "no_camera_info": drop(lambda t: t == C.camera_info_topic(2)),
        "unknown_encoding": _image_edit(lambda m: setattr(m, "encoding", "yuv422"), (1,)),
        "size_mismatch": _image_edit(half_size, (0,)),
        "bad_camera_info": _info_edit(bad_k),
        "pose_not_rigid": _pose_edit(lambda t: setattr(t.transform.rotation, "w", 3.0)),
        "cameras_look_away": _pose_edit(_look_away, cams=(0, 1, 2, 3)),
        "missing_camera_images": drop(lambda t: t == C.image_topic(1)),
        "blank_images": _image_edit(blank, (0, 1, 2, 3)),
    }
    if kind not in edits:
        raise ValueError(f"unknown content fault {kind!r}; expected one of {CONTENT_KINDS}")
    return _rewrite(good, dst, edits[kind])


def _pose_edit(fn: Callable[[TransformStamped], None], cams: tuple[int, ...] = (0,)) -> Edit:
    topics = {C.camera_pose_topic(i) for i in cams}

    def edit(topic: str, _ty: str, data: bytes) -> bytes | None:
        if topic not in topics:
            return data
        msg = deserialize_message(data, TransformStamped)
        fn(msg)
        return bytes(serialize_message(msg))
    return edit


def _look_away(t: TransformStamped) -> None:
    """Turn a camera pose around (180 degrees about its optical x axis): it faces away from the workspace."""
    m = transform_to_matrix(t)
    flip = np.diag([1.0, -1.0, -1.0, 1.0])
    t.transform.rotation = matrix_to_transform_stamped(m @ flip, "world", "x").transform.rotation


# ----------------------------------------------------------------------------------------------- the tools

@dataclass
class ToolRun:
    """One tool on one bag."""

    tool: str
    bag: str
    returncode: int
    seconds: float
    last_line: str
    traceback: bool
    silent: bool


@dataclass
class ToolReport:
    """The runs of :func:`run_tools` and their counts."""

    runs: list[ToolRun] = field(default_factory=list)

    @property
    def cases(self) -> int:
        """Runs made."""
        return len(self.runs)

    @property
    def silent(self) -> int:
        """Runs that exited 0 or printed no ``error:`` line."""
        return sum(r.silent for r in self.runs)

    @property
    def tracebacks(self) -> int:
        """Runs whose stderr holds a Python traceback."""
        return sum(r.traceback for r in self.runs)

    @property
    def max_seconds(self) -> float:
        """The slowest run."""
        return max((r.seconds for r in self.runs), default=0.0)


def tool_commands(bag: Path, out: Path) -> dict[str, list[str]]:
    """The four tools' command lines on ``bag``, writing under ``out``."""
    py = sys.executable
    return {
        "player": [py, "-m", "hand_eval.player_node", str(bag), "--rate", "100", "--no-clock"],
        "hand-carve": [py, "-m", "hand_carver.cli", str(bag), "-o", str(out / "carved"), "--quiet"],
        "hand-calib": [py, "-m", "hand_calib.cli", str(bag), "--name", "t", "--out-dir", str(out), "--quiet"],
        "hand-eval": [py, "-m", "hand_eval.cli", str(bag), "-o", str(out / "ev"), "--no-progress",
                      "--startup-timeout", "30"],
    }


def run_tools(bags: list[tuple[str, Path]], tools: tuple[str, ...] | None = None, timeout_s: float = 180.0,
              expect_fail: bool = True) -> ToolReport:
    """Run each tool on each bag; with ``expect_fail`` a run that exits 0 counts as silent."""
    report = ToolReport()
    with tempfile.TemporaryDirectory(prefix="hand_tools.") as tmp:
        for kind, bag in bags:
            for tool, cmd in tool_commands(bag, Path(tmp)).items():
                if tools is not None and tool not in tools:
                    continue
                out = Path(tempfile.mkdtemp(dir=tmp))
                cmd = tool_commands(bag, out)[tool]
                t0 = time.monotonic()
                try:
                    res = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s)
                    code, err = res.returncode, res.stderr
                except subprocess.TimeoutExpired as exc:
                    code, err = -9, (exc.stderr.decode() if isinstance(exc.stderr, bytes) else exc.stderr or "")
                    err += f"\ntimed out after {timeout_s:.0f} s"
                dt = time.monotonic() - t0
                tb = "Traceback (most recent call last)" in err
                silent = (code == 0 if expect_fail else False) or (code != 0 and "error:" not in err)
                lines = err.strip().splitlines()
                report.runs.append(ToolRun(tool, kind, code, dt, lines[-1] if lines else "", tb, silent and not tb))
                shutil.rmtree(out, ignore_errors=True)
    return report
