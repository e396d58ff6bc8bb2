"""The ``calibrator`` node: a thin rclpy layer over :func:`hand_calib.calibrate.calibrate_frames`.

* subscribes ``/hand/voxels`` (PointCloud2 with the ``size`` field) and, during a session, keeps the clouds
  (thinned to ``rate_hz`` by their stamps), running the phase detection live;
* services (std_srvs/Trigger): ``~/start`` opens a session, ``~/finish`` calibrates from it, saves the profile
  (``profile_dir``/``profile_name``.yaml + surface npz, atomically; never over an existing file unless
  ``overwrite``) and publishes it; ``~/cancel`` drops the session;
* ``/diagnostics``: the session state, the motion phase, frames per digit and what is still missing;
* ``/hand/user_model``: the profile as YAML in a std_msgs/String, transient-local (late joiners get it).

A bad frame (empty, non-finite, outside the workspace) is dropped and reported in diagnostics; a failed finish
answers ``success=False`` with the reason and writes nothing.  The node keeps running either way.
"""

from __future__ import annotations

from dataclasses import fields
from typing import Any

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import String
from std_srvs.srv import Trigger

from hand_msgs_py.contract import DIAGNOSTICS_TOPIC, USER_MODEL_TOPIC, VOXELS_TOPIC
from hand_msgs_py.qos import latched_qos, reliable_qos
from hand_msgs_py.convert import pointcloud2_to_voxels, stamp_to_ns
from hand_msgs_py.errors import HandMsgsError
from hand_msgs_py.profile import check_name, profile_to_yaml, resolve_profile_path, save_profile

from .calibrate import calibrate_frames
from .config import CalibConfig
from .errors import CalibError
from .phases import PhaseTracker, check_frame

_CALIB_PARAMS = {f.name: f.default for f in fields(CalibConfig)}


class CalibratorNode(Node):
    """Calibration sessions over live voxel clouds (see the module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("calibrator", **kwargs)
        self.declare_parameter("voxels_topic", VOXELS_TOPIC)
        self.declare_parameter("user_model_topic", USER_MODEL_TOPIC)
        self.declare_parameter("profile_dir", "profiles")
        self.declare_parameter("profile_name", "user")
        self.declare_parameter("overwrite", False)
        self.declare_parameter("rate_hz", 15.0)
        self.declare_parameter("max_session_frames", 3000)
        self.declare_parameter("diagnostics_period_s", 1.0)
        for name, default in _CALIB_PARAMS.items():
            self.declare_parameter(name, list(default) if isinstance(default, tuple) else default)
        self.config = CalibConfig.from_mapping({n: self._param(n) for n in _CALIB_PARAMS})
        self.state = "idle"
        self.frames: list[np.ndarray] = []
        self.stamps: list[int] = []
        self.voxel_size = 0.0
        self.tracker: PhaseTracker | None = None
        self.dropped = 0
        self.last_error = ""
        self.last_profile = ""
        self.model_pub = self.create_publisher(String, str(self._param("user_model_topic")), latched_qos())
        self.diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, reliable_qos())
        self.sub = self.create_subscription(PointCloud2, str(self._param("voxels_topic")), self._on_cloud,
                                            reliable_qos(50))
        self.create_service(Trigger, "~/start", self._on_start)
        self.create_service(Trigger, "~/finish", self._on_finish)
        self.create_service(Trigger, "~/cancel", self._on_cancel)
        self.create_timer(float(self._param("diagnostics_period_s")), self.publish_diagnostics)
        self.get_logger().info(f"calibrator ready: {self._param('voxels_topic')} -> {self._param('user_model_topic')}"
                               f", profiles in {self._param('profile_dir')}")

    def _param(self, name: str) -> Any:
        v = self.get_parameter(name).value
        return tuple(v) if isinstance(v, (list, np.ndarray)) and not isinstance(v, str) else v

    # ------------------------------------------------------------------ sessions
    def _reset(self) -> None:
        self.frames, self.stamps, self.voxel_size, self.tracker, self.dropped = [], [], 0.0, None, 0

    def _on_start(self, _req: Trigger.Request, resp: Trigger.Response) -> Trigger.Response:
        if self.state == "recording":
            resp.success, resp.message = False, ("a session is already recording; call ~/finish or ~/cancel "
                                                 "first")
            return resp
        self._reset()
        self.state, self.last_error = "recording", ""
        resp.success, resp.message = True, ("recording: hold the open hand still, then bend each finger toward "
                                            "the palm in turn")
        self.publish_diagnostics()
        return resp

    def _on_cancel(self, _req: Trigger.Request, resp: Trigger.Response) -> Trigger.Response:
        was = self.state
        self._reset()
        self.state = "idle"
        resp.success, resp.message = True, f"session cancelled (was {was}); nothing written"
        self.publish_diagnostics()
        return resp

    def _on_finish(self, _req: Trigger.Request, resp: Trigger.Response) -> Trigger.Response:
        if self.state != "recording":
            resp.success, resp.message = False, f"no session is recording (state {self.state}); call ~/start first"
            return resp
        name = str(self._param("profile_name"))
        try:
            check_name(name)
            target = resolve_profile_path(str(self._param("profile_dir")), name)
            overwrite = bool(self._param("overwrite"))
            if target.exists() and not overwrite:
                raise CalibError(f"{target} already exists; set the 'overwrite' parameter to replace it")
            if not self.frames:
                raise CalibError("no voxel clouds arrived during the session; is the carver running on "
                                 f"{self._param('voxels_topic')}?")
            res = calibrate_frames(self.frames, self.voxel_size, name, self.config,
                                   source=f"live {self._param('voxels_topic')}", stamps_ns=self.stamps)
            path = save_profile(res.profile, target, overwrite=overwrite)
        except (CalibError, HandMsgsError, OSError) as exc:
            self.state, self.last_error = "failed", str(exc)
            self.get_logger().error(f"calibration failed: {exc}")
            resp.success, resp.message = False, str(exc)
            self.publish_diagnostics()
            return resp
        self.model_pub.publish(String(data=profile_to_yaml(res.profile)))
        self.state, self.last_profile = "done", str(path)
        fit = res.profile.fit
        resp.success = True
        resp.message = (f"saved {path}; {fit['frames']} frames, overlap mean {fit['overlap_mean']:.3f}, "
                        f"{fit['seconds']:.1f} s")
        self.get_logger().info(resp.message)
        self._reset()
        self.publish_diagnostics()
        return resp

    # ------------------------------------------------------------------ data
    def _on_cloud(self, msg: PointCloud2) -> None:
        if self.state != "recording":
            return
        st = stamp_to_ns(msg.header.stamp)
        rate = float(self._param("rate_hz"))
        if self.stamps and rate > 0 and st - self.stamps[-1] < 1e9 / rate - 1e6:
            return
        if len(self.frames) >= int(self._param("max_session_frames")):
            self.last_error = "session frame limit reached; call ~/finish"
            return
        try:
            pts, sizes = pointcloud2_to_voxels(msg)
            h = float(np.median(sizes)) if len(sizes) else self.voxel_size
            if self.voxel_size and abs(h - self.voxel_size) > 1e-6:
                raise CalibError(f"voxel size changed from {self.voxel_size} to {h} m within the session")
            pts = check_frame(pts, h, self.config, label=f"cloud at {st} ns")
        except (CalibError, HandMsgsError) as exc:
            self.dropped += 1
            self.last_error = str(exc)
            self.get_logger().warning(f"dropped a cloud: {exc}", throttle_duration_sec=5.0)
            return
        self.voxel_size = h
        if self.tracker is None:
            self.tracker = PhaseTracker(h, self.config)
        self.tracker.add(pts)
        self.frames.append(pts)
        self.stamps.append(st)

    def status(self) -> dict[str, str]:
        """Diagnostic key/values of the current session."""
        out = {"state": self.state, "profile_name": str(self._param("profile_name")),
               "dropped_clouds": str(self.dropped)}
        if self.tracker is not None:
            out.update(self.tracker.status())
        else:
            out.update({"phase": "idle" if self.state != "recording" else "waiting for clouds",
                        "missing": "open hold, index bend, middle bend, ring bend, pinky bend"
                        if self.state == "recording" else "nothing"})
        if self.last_error:
            out["last_error"] = self.last_error
        if self.last_profile:
            out["last_profile"] = self.last_profile
        return out

    def publish_diagnostics(self) -> None:
        """Publish the session status on /diagnostics."""
        st = self.status()
        level = DiagnosticStatus.ERROR if self.state == "failed" else (
            DiagnosticStatus.WARN if self.last_error else DiagnosticStatus.OK)
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        status = DiagnosticStatus(level=level, name=f"{self.get_name()}: calibration", hardware_id="hand_calib")
        status.message = f"{st['state']}: phase {st.get('phase')}; missing: {st.get('missing')}"
        status.values = [KeyValue(key=k, value=v) for k, v in st.items()]
        msg.status = [status]
        self.diag_pub.publish(msg)


def main(args: list[str] | None = None) -> None:
    """Console entry point ``calibrator``."""
    rclpy.init(args=args)
    node = CalibratorNode()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
