"""Bag -> carved frames: the carver node's code path over a recorded bag, offline and deterministic.

``iter_carved(bag)`` yields one :class:`CarvedFrame` per carved capture set, in the order the node would publish
them.  The bag's ``{ns}/cam{i}/image_raw`` frames go through the same :class:`~hand_carver.sync.StampSynchronizer`
and :class:`~hand_carver.core.CarverCore` as in the node; its ``camera_info`` and ``pose`` messages calibrate the
cameras (unless a rig is given).  Bag log time drives the synchronizer's timeout clock, so a run is reproducible.
Sets that cannot be carved are counted, not yielded: :class:`BagCarver` keeps the counts (``drops``,
``diagnostics()``) and the first warnings.  ``hand-carve``, ``hand-calib`` and the lab all read bags through here.
"""

from __future__ import annotations

import re
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

from geometry_msgs.msg import TransformStamped
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import CameraInfo, Image
from tqdm import tqdm

from hand_msgs_py.bagio import BagReader
from hand_msgs_py.camera import Rig, load_rig
from hand_msgs_py.contract import WORLD_FRAME
from hand_msgs_py.convert import stamp_to_ns
from hand_msgs_py.voxels import VoxelCloud

from .config import CarverConfig
from .core import CarverCore, SetResult
from .errors import BagCarveError, FrameError
from .sync import StampSynchronizer

_TOPIC_RE = re.compile(r"^(?P<ns>/.*)/cam(?P<i>0|[1-9][0-9]*)/(?P<kind>image_raw|camera_info|pose)$")

#: How many drop messages a :class:`BagCarver` keeps (the counts are complete).
MAX_WARNINGS = 20

#: ``on_message(topic, msgtype, log_ns, raw_bytes)``: called for every message read, before it is carved.
MessageHook = Callable[[str, str, int, bytes], None]


@dataclass(frozen=True)
class CarvedFrame:
    """One carved capture set of a bag."""

    stamp_ns: int
    """The set's stamp (its oldest frame's header stamp): the stamp the node gives its cloud."""
    cloud: VoxelCloud
    """The carved voxels (one leaf size)."""
    result: SetResult
    """The core's result: carve statistics, the surface voxels (``publish_surface``) and stage timings."""
    log_ns: int
    """Bag log time of the image that completed the set (when the node would have published it)."""


def camera_topics(topics: dict[str, str] | list[str], namespace: str) -> dict[int, dict[str, str]]:
    """Camera index -> {kind: topic} for the bag's ``{namespace}/cam{i}/image_raw|camera_info|pose`` topics."""
    out: dict[int, dict[str, str]] = {}
    for t in topics:
        m = _TOPIC_RE.match(t)
        if m and m.group("ns") == namespace:
            out.setdefault(int(m.group("i")), {})[m.group("kind")] = t
    return out


def bag_cameras(bag: str | Path, namespace: str = "/hand") -> int:
    """The number of cameras of a bag: one more than the highest ``{namespace}/cam{i}/image_raw`` index."""
    with BagReader(bag) as reader:
        cams = camera_topics(reader.topics, namespace)
    with_images = [i for i, kinds in cams.items() if "image_raw" in kinds]
    if not with_images:
        raise BagCarveError(f"{bag} has no {namespace}/cam<i>/image_raw topics")
    return max(with_images) + 1


def route_camera_message(core: CarverCore, sync: StampSynchronizer, kind: str, index: int, data: bytes,
                         t_s: float) -> list[tuple[int, SetResult | FrameError]]:
    """Feed one raw bag message of camera ``index`` to the carver (the node's path): calibration updates retry held
    sets, images go to the synchronizer; returns the outcomes of held sets released now.  Bad calibration input
    raises :class:`FrameError`."""
    if kind == "camera_info":
        core.set_camera_info(index, deserialize_message(data, CameraInfo))
        return core.retry(t_s)
    if kind == "pose":
        core.set_pose(index, deserialize_message(data, TransformStamped))
        return core.retry(t_s)
    if kind == "image_raw":
        msg = deserialize_message(data, Image)
        core.frames_in += 1
        sync.add(index, stamp_to_ns(msg.header.stamp), msg)
    return []


class BagCarver:
    """Carves the camera images of one bag set by set; iterate it for the :class:`CarvedFrame` s.

    ``config=None`` means the carver's defaults with ``num_cameras`` taken from the bag.  ``rig`` (or the config's
    ``rig_file``) replaces the bag's camera_info/pose topics.  ``rate_hz > 0`` thins the sets before carving:
    a set closer than ``1 / rate_hz`` (less 1 ms) to the last kept one is skipped.  ``on_message`` sees every
    message of the bag in log-time order (then all topics are read, not only the camera topics), e.g. to copy
    them into an output bag.  Iterating a second time reads the bag again with fresh counters.
    """

    def __init__(self, bag: str | Path, config: CarverConfig | None = None, rig: Rig | None = None,
                 progress: bool = False, rate_hz: float = 0.0, on_message: MessageHook | None = None) -> None:
        self.bag = Path(bag)
        ns = config.namespace if config is not None else CarverConfig().namespace
        with BagReader(self.bag) as reader:
            self._cams = camera_topics(reader.topics, ns)
            self._counts = reader.message_counts
            self.latched_topics = set(reader.latched_topics)
            """The bag's transient-local topics (what an output bag should keep latched)."""
        with_images = sorted(i for i, kinds in self._cams.items() if "image_raw" in kinds)
        if not with_images:
            raise BagCarveError(f"{self.bag} has no {ns}/cam<i>/image_raw topics; topics: {sorted(self._counts)}")
        self.config = config if config is not None else CarverConfig(num_cameras=max(with_images) + 1)
        n = self.config.num_cameras
        missing = [i for i in range(n) if i not in with_images]
        if missing:
            raise BagCarveError(f"{self.bag} has no image topic for cameras {missing} of {n}")
        self.rig = rig if rig is not None else (load_rig(self.config.rig_file) if self.config.rig_file else None)
        self.frame_id = WORLD_FRAME if self.rig is None else self.rig.frame_id
        """The frame the carved voxels are in (``world``, or the rig's frame)."""
        self.progress = progress
        self.rate_hz = float(rate_hz)
        self.on_message = on_message
        self._route = {t: (kind, i) for i, kinds in self._cams.items() if i < n for kind, t in kinds.items()}
        self._reset()

    def _reset(self) -> None:
        self.core = CarverCore(self.config, self.rig)
        self.sync = StampSynchronizer.from_config(self.config.num_cameras, self._on_set, self.config.sync,
                                                  clock=lambda: self._t)
        self.warnings: list[str] = []
        """The first :data:`MAX_WARNINGS` drop messages (background learning is not a warning)."""
        self.skipped = 0
        """Sets left out by ``rate_hz`` thinning."""
        self._t = 0.0
        self._kept_ns: int | None = None
        self._outcomes: list[tuple[int, SetResult | FrameError]] = []

    @property
    def drops(self) -> dict[str, int]:
        """Sets (or calibration messages) dropped by the core, by reason (non-zero counts only)."""
        return {k: v for k, v in self.core.drops.items() if v}

    @property
    def sync_drops(self) -> dict[str, int]:
        """The synchronizer's counters that are non-zero (``timeout``, ``late``, ...)."""
        return {k: v for k, v in self.sync.counts.items() if v and k not in ("frames_in", "sets_out")}

    def diagnostics(self) -> dict[str, str]:
        """The carver node's diagnostics key/values for this run so far."""
        return self.core.diagnostics(self.sync.counts)

    def _on_set(self, stamp_ns: int, images: list[Image]) -> None:
        if self.rate_hz > 0 and self._kept_ns is not None and stamp_ns - self._kept_ns < 1e9 / self.rate_hz - 1e6:
            self.skipped += 1
            return
        self._kept_ns = int(stamp_ns)
        self._outcomes.extend(self.core.submit(stamp_ns, images, self._t))

    def _warn(self, err: FrameError) -> None:
        if err.reason != "background_learning" and len(self.warnings) < MAX_WARNINGS:
            self.warnings.append(f"{err.reason}: {err}")

    def _drain(self, log_ns: int) -> Iterator[CarvedFrame]:
        outcomes, self._outcomes = self._outcomes, []
        for stamp_ns, out in outcomes:
            if isinstance(out, FrameError):
                self._warn(out)
            else:
                yield CarvedFrame(int(stamp_ns), out.cloud, out, log_ns)

    def __iter__(self) -> Iterator[CarvedFrame]:
        self._reset()
        topics = None if self.on_message is not None else list(self._route)
        total = sum(self._counts.get(t, 0) for t in (topics if topics is not None else self._counts))
        bar = tqdm(total=total, unit="msg", desc=f"carving {self.bag.name}", disable=not self.progress,
                   file=sys.stderr)
        log_ns = 0
        try:
            with BagReader(self.bag) as reader:
                for topic, msgtype, t_ns, data in reader.raw_messages(topics):
                    bar.update(1)
                    if self.on_message is not None:
                        self.on_message(topic, msgtype, t_ns, data)
                    route = self._route.get(topic)
                    if route is None:
                        continue
                    kind, i = route
                    self._t = t_ns * 1e-9
                    if kind == "image_raw":
                        log_ns = t_ns
                    try:
                        self._outcomes.extend(route_camera_message(self.core, self.sync, kind, i, data, self._t))
                    except FrameError as exc:
                        self.core.drops[exc.reason] += 1
                        self._warn(exc)
                    yield from self._drain(log_ns)
            self.sync.flush()
            self._outcomes.extend(self.core.expire(float("inf")))
            yield from self._drain(log_ns)
        finally:
            bar.close()


def iter_carved(bag: str | Path, config: CarverConfig | None = None, rig: Rig | None = None,
                progress: bool = False, rate_hz: float = 0.0) -> Iterator[CarvedFrame]:
    """Carve a bag's capture sets one by one (see :class:`BagCarver` for the arguments).

    ``config`` defaults to the carver's defaults with ``num_cameras`` from the bag; ``progress`` shows a tqdm bar
    on stderr; ``rate_hz`` thins the sets before carving.  Raises :class:`~hand_carver.errors.BagCarveError` when
    the bag has no usable camera topics and :class:`~hand_msgs_py.errors.BagError` when it cannot be read.
    """
    return iter(BagCarver(bag, config, rig, progress, rate_hz))

