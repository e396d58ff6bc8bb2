"""``ros2 run hand_carver carver``: camera topics -> stamp sync -> silhouettes -> octree carving -> /hand/voxels.

A thin rclpy layer over :class:`hand_carver.core.CarverCore` and :class:`hand_carver.sync.StampSynchronizer`.
Every bad input becomes a throttled warning and a counted drop in ``/diagnostics``; the node keeps running.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import TransformStamped
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import CameraInfo, Image, PointCloud2

from hand_msgs_py.camera import load_rig
from hand_msgs_py.contract import DIAGNOSTICS_TOPIC, WORLD_FRAME, camera_info_topic, camera_pose_topic, image_topic
from hand_msgs_py.convert import ns_to_stamp, stamp_to_ns, voxels_to_pointcloud2
from hand_msgs_py.errors import HandMsgsError
from hand_msgs_py.qos import latched_qos, reliable_qos, sensor_qos
from hand_msgs_py.rosnode import declare_specs, main_of

from .config import NODE_NAME, CarverConfig, node_params
from .core import CarverCore, SetResult
from .errors import CarverError, FrameError
from .sync import StampSynchronizer

SURFACE_SUFFIX = "_surface"


class CarverNode(Node):
    """The carver node: parameters from :mod:`hand_carver.config`; topics and diagnostics keys in the README."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        values = declare_specs(self, node_params())
        try:
            self.cfg = CarverConfig.from_flat(values)
            rig = load_rig(self.cfg.rig_file) if self.cfg.rig_file else None
            self.core = CarverCore(self.cfg, rig)
        except (CarverError, HandMsgsError) as exc:
            self.get_logger().fatal(f"invalid configuration: {exc}")
            raise
        cfg = self.cfg
        n = cfg.num_cameras
        self._last_warn: dict[str, float] = {}
        self._drops_at_last_diag = 0
        self.sync = StampSynchronizer.from_config(n, self._on_set, cfg.sync, clock=time.monotonic,
                                                  on_drop=self._on_sync_drop)
        depth = cfg.image_queue_depth
        img_qos = sensor_qos(depth) if cfg.image_qos == "sensor" else reliable_qos(depth)
        ns = cfg.namespace
        self.voxel_pub = self.create_publisher(PointCloud2, f"{ns}/voxels", reliable_qos())
        self.surface_pub = (self.create_publisher(PointCloud2, f"{ns}/voxels{SURFACE_SUFFIX}", reliable_qos())
                            if cfg.publish_surface else None)
        self.diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, reliable_qos())
        self._subs = []
        for i in range(n):
            self._subs.append(self.create_subscription(Image, image_topic(i, ns), self._image_cb(i), img_qos))
            if rig is None:
                self._subs.append(self.create_subscription(CameraInfo, camera_info_topic(i, ns),
                                                           self._calib_cb(i, self.core.set_camera_info), img_qos))
                self._subs.append(self.create_subscription(TransformStamped, camera_pose_topic(i, ns),
                                                           self._calib_cb(i, self.core.set_pose), latched_qos()))
        self.create_timer(0.1, self._poll)
        self.create_timer(cfg.diagnostics_period_s, self.publish_diagnostics)
        src = f"rig file {cfg.rig_file}" if rig is not None else "camera_info/pose topics"
        self.get_logger().info(f"carving {n} cameras ({src}), leaf {cfg.carve.leaf_size * 1e3:.1f} mm, "
                               f"sync {cfg.sync.mode}, images {cfg.image_qos} QoS")

    # ------------------------------------------------------------------------------------------------ inputs

    def _image_cb(self, i: int):
        def cb(msg: Image) -> None:
            self.core.frames_in += 1
            self.sync.add(i, stamp_to_ns(msg.header.stamp), msg)
        return cb

    def _calib_cb(self, i: int, setter: Callable[[int, Any], None]):
        """Callback for camera ``i``'s CameraInfo or pose: store it, then retry sets held back for calibration."""
        def cb(msg: CameraInfo | TransformStamped) -> None:
            try:
                setter(i, msg)
            except FrameError as exc:
                self._warn(exc.reason, str(exc))
            self._handle(self.core.retry(time.monotonic()))
        return cb

    # ------------------------------------------------------------------------------------------------ processing

    def _on_set(self, stamp_ns: int, images: list[Image]) -> None:
        self._handle(self.core.submit(stamp_ns, images, time.monotonic()))

    def _poll(self) -> None:
        self.sync.poll()
        self._handle(self.core.expire(time.monotonic()))

    def _handle(self, outcomes: list[tuple[int, SetResult | FrameError]]) -> None:
        """Publish carved sets; warn (throttled) about dropped ones (already counted by the core)."""
        for stamp_ns, out in outcomes:
            if isinstance(out, FrameError):
                if out.reason != "background_learning":
                    self._warn(out.reason, f"dropped the set at {stamp_ns} ns: {out}")
            else:
                self._publish(out, ns_to_stamp(stamp_ns))

    def _publish(self, res: SetResult, stamp: Any) -> None:
        frame = WORLD_FRAME if self.core.rig is None else self.core.rig.frame_id
        self.voxel_pub.publish(voxels_to_pointcloud2(res.carve.centres, res.carve.leaf_size, frame, stamp))
        if self.surface_pub is not None and res.surface is not None:
            self.surface_pub.publish(voxels_to_pointcloud2(res.surface, res.carve.leaf_size, frame, stamp))

    def _on_sync_drop(self, reason: str, detail: str) -> None:
        self._warn(f"sync.{reason}", detail)

    def _warn(self, key: str, text: str) -> None:
        """One warning per key per ``warn_throttle_s`` (the counts are in /diagnostics)."""
        now = time.monotonic()
        if now - self._last_warn.get(key, -1e9) >= self.cfg.warn_throttle_s:
            self._last_warn[key] = now
            self.get_logger().warning(text)

    def publish_diagnostics(self) -> None:
        """Publish one DiagnosticArray with the counters (WARN when anything was dropped since the last one)."""
        values = self.core.diagnostics(self.sync.counts)
        drops = sum(self.core.drops.values()) + sum(v for k, v in self.sync.counts.items()
                                                    if k not in ("frames_in", "sets_out"))
        st = DiagnosticStatus()
        st.name = "hand_carver: carver"
        st.hardware_id = "hand_carver"
        st.level = DiagnosticStatus.WARN if drops > self._drops_at_last_diag else DiagnosticStatus.OK
        st.message = "dropping input" if st.level == DiagnosticStatus.WARN else "ok"
        st.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        self._drops_at_last_diag = drops
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        arr.status = [st]
        self.diag_pub.publish(arr)


def make_node(overrides: dict[str, Any] | None = None, **kwargs: Any) -> CarverNode:
    """A node with parameter overrides (the flat names of :func:`hand_carver.config.node_params`)."""
    params = [Parameter(k, value=v) for k, v in (overrides or {}).items()]
    return CarverNode(parameter_overrides=params, **kwargs)


main = main_of(CarverNode, "carver", fatal=(CarverError, HandMsgsError))


if __name__ == "__main__":
    main(None)
