"""ROS-free core of the recorder: a rosbag2 MCAP bag written as ~1 s segments, so a crash loses at most one segment.

Layout of a bag directory ``OUT/`` while and after recording::

    OUT/metadata.yaml        rewritten atomically after every closed segment; lists only closed segments
    OUT/OUT_0.mcap ...       closed, complete MCAP files (summary + index), fsynced before they are listed
    OUT/.partial/            the segment being written (deleted on a clean close)
    OUT/SHA256SUMS           written on a clean close only (rosbags writes no CRCs)

What survives ``kill -9`` or a power cut: every segment that was closed, i.e. everything older than ``split_s``
(default 1 s) before the crash, readable as a normal bag (``BagReader``/Foxglove/``ros2 bag``).  The open segment
is lost.  A bag without ``SHA256SUMS`` is a bag whose recorder did not shut down cleanly.
"""

from __future__ import annotations

import os
import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import yaml
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer, WriterError

from hand_msgs_py.bagio import write_checksums, typestore

from .errors import RecorderError

_ZERO = QosTime(0, 0)


def offered_qos(latched: bool, reliable: bool = True) -> Qos:
    """QoS recorded as offered for a topic (a player re-latches transient-local topics)."""
    return Qos(QosHistory.KEEP_LAST, 1 if latched else 10,
               QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
               QosDurability.TRANSIENT_LOCAL if latched else QosDurability.VOLATILE,
               _ZERO, _ZERO, QosLiveliness.AUTOMATIC, _ZERO, False)


@dataclass
class _Topic:
    msgtype: str
    latched: bool
    reliable: bool


class SegmentedBagWriter:
    """Write raw CDR messages into a segmented MCAP bag directory (see module doc)."""

    def __init__(self, path: str | os.PathLike[str], split_s: float = 1.0, compression: str | None = None,
                 overwrite: bool = False, now: Callable[[], float] = time.monotonic, fsync: bool = True) -> None:
        if not (split_s > 0):
            raise RecorderError(f"split period must be > 0 s, got {split_s}")
        if compression not in (None, "zstd"):
            raise RecorderError(f"compression must be 'zstd' or none, got {compression!r}")
        self.path = Path(path)
        if self.path.exists():
            if not overwrite:
                raise RecorderError(f"{self.path} already exists; choose another output or pass --overwrite")
            shutil.rmtree(self.path)
        self.split_s = split_s
        self.compression = compression
        self._now = now
        self._fsync = fsync
        self.path.mkdir(parents=True)
        self._partial = self.path / ".partial"
        self._partial.mkdir()
        self.topics: dict[str, _Topic] = {}
        self._writer: Writer | None = None
        self._conns: dict[str, Any] = {}
        self._seg_index = 0
        self._seg_opened = 0.0
        self._files: list[dict[str, Any]] = []
        self._topic_meta: dict[str, dict[str, Any]] = {}
        self._topic_counts: dict[str, int] = {}
        self.closed = False
        self.messages = 0

    def add_topic(self, topic: str, msgtype: str, latched: bool = False, reliable: bool = True) -> None:
        """Declare a topic before writing to it; the type must be in the Jazzy typestore."""
        if msgtype not in typestore().fielddefs:
            raise RecorderError(f"topic {topic}: unknown message type {msgtype}")
        known = self.topics.get(topic)
        if known is not None and known.msgtype != msgtype:
            raise RecorderError(f"topic {topic} already recorded as {known.msgtype}, not {msgtype}")
        self.topics[topic] = _Topic(msgtype, latched, reliable)

    def _open_segment(self) -> None:
        name = f"{self.path.name}_{self._seg_index}"
        writer = Writer(self._partial / name, version=Writer.VERSION_LATEST, storage_plugin=StoragePlugin.MCAP)
        if self.compression == "zstd":
            writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        try:
            writer.open()
        except WriterError as exc:
            raise RecorderError(f"cannot open segment {name}: {exc}") from exc
        self._writer = writer
        self._conns = {}
        self._seg_opened = self._now()

    def write(self, topic: str, data: bytes | memoryview, t_ns: int) -> None:
        """Append one CDR message of a declared topic at log time ``t_ns``; splits when the segment is old."""
        if self.closed:
            raise RecorderError(f"bag {self.path} is closed")
        info = self.topics.get(topic)
        if info is None:
            raise RecorderError(f"topic {topic} was not declared with add_topic")
        if self._writer is None:
            self._open_segment()
        assert self._writer is not None
        conn = self._conns.get(topic)
        if conn is None:
            conn = self._writer.add_connection(topic, info.msgtype, typestore=typestore(),
                                               offered_qos_profiles=[offered_qos(info.latched, info.reliable)])
            self._conns[topic] = conn
        self._writer.write(conn, int(t_ns), data)
        self.messages += 1
        self.maybe_split()

    def maybe_split(self) -> bool:
        """Close the open segment if it is older than ``split_s`` (call periodically too); True if it did."""
        if self._writer is not None and self._now() - self._seg_opened >= self.split_s:
            self._close_segment()
            return True
        return False

    def _close_segment(self) -> None:
        writer, self._writer = self._writer, None
        if writer is None:
            return
        seg_dir = Path(writer.path)
        writer.close()
        seg_meta = yaml.safe_load((seg_dir / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        src = seg_dir / seg_meta["relative_file_paths"][0]
        dst = self.path / src.name
        if self._fsync:
            with open(src, "rb") as fh:
                os.fsync(fh.fileno())
        os.replace(src, dst)
        shutil.rmtree(seg_dir, ignore_errors=True)
        self._seg_index += 1
        self._merge(seg_meta, dst.name)
        self._write_metadata()

    def _merge(self, seg: dict[str, Any], fname: str) -> None:
        self._files.extend({**f, "path": fname} for f in seg.get("files", []))
        for item in seg["topics_with_message_count"]:
            name = item["topic_metadata"]["name"]
            self._topic_meta.setdefault(name, item["topic_metadata"])
            self._topic_counts[name] = self._topic_counts.get(name, 0) + int(item["message_count"])
        self._template = seg

    def _write_metadata(self) -> None:
        seg = self._template
        starts = [f["starting_time"]["nanoseconds_since_epoch"] for f in self._files]
        ends = [f["starting_time"]["nanoseconds_since_epoch"] + f["duration"]["nanoseconds"] for f in self._files]
        info = dict(seg)
        info.update({
            "relative_file_paths": [f["path"] for f in self._files],
            "files": self._files,
            "starting_time": {"nanoseconds_since_epoch": min(starts)},
            "duration": {"nanoseconds": max(ends) - min(starts)},
            "message_count": sum(self._topic_counts.values()),
            "topics_with_message_count": [{"topic_metadata": m, "message_count": self._topic_counts[n]}
                                          for n, m in self._topic_meta.items()],
        })
        tmp = self.path / ".metadata.yaml.tmp"
        with open(tmp, "w", encoding="utf-8") as fh:
            yaml.safe_dump({"rosbag2_bagfile_information": info}, fh, sort_keys=False)
            fh.flush()
            if self._fsync:
                os.fsync(fh.fileno())
        os.replace(tmp, self.path / "metadata.yaml")

    def abort(self) -> None:
        """Give up before anything was kept: drop the open segment; remove the directory if no segment closed."""
        writer, self._writer = self._writer, None
        if writer is not None:
            try:
                writer.abort()
            except Exception:  # noqa: BLE001 - the partial segment is deleted below regardless
                pass
        self.closed = True
        shutil.rmtree(self._partial, ignore_errors=True)
        if not self._files:
            shutil.rmtree(self.path, ignore_errors=True)

    def close(self) -> Path:
        """Close the open segment, write ``SHA256SUMS``; returns the bag directory.  Idempotent."""
        if self.closed:
            return self.path
        self._close_segment()
        self.closed = True
        shutil.rmtree(self._partial, ignore_errors=True)
        if not self._files:
            raise RecorderError(f"nothing was recorded into {self.path}: no message arrived on "
                                f"{', '.join(sorted(self.topics)) or 'any topic'}")
        write_checksums(self.path)
        return self.path
