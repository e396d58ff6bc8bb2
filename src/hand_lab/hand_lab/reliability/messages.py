"""Hostile inputs for the graph's nodes, from a seeded RNG: voxel clouds, camera images, camera_info, camera poses and
joint states with random field layouts, sizes, magnitudes, byte orders, NaN/Inf and lying stamps.

Each generator draws a *kind* (a short name saying what is wrong with the message, ``valid`` when nothing is) and
builds the message around a plausible one (a simulated hand), so a fuzz run exercises both the input checks and the
cores behind them.  The same seed gives the same messages.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from sensor_msgs.msg import Image, JointState, PointCloud2, PointField

from hand_msgs_py import contract
from hand_msgs_py.camera import Rig
from hand_msgs_py.convert import (
    intrinsics_to_camera_info,
    matrix_to_transform_stamped,
    ns_to_stamp,
    numpy_to_image,
    vector_to_joint_state,
)
from hand_msgs_py.profile import HandProfile, builtin_profile
from hand_msgs_py.skeleton import JOINT_NAMES

F64 = NDArray[np.float64]
NS = 1_000_000_000

_PF = {np.dtype(np.int8): PointField.INT8, np.dtype(np.uint8): PointField.UINT8,
       np.dtype(np.int16): PointField.INT16, np.dtype(np.uint16): PointField.UINT16,
       np.dtype(np.int32): PointField.INT32, np.dtype(np.uint32): PointField.UINT32,
       np.dtype(np.float32): PointField.FLOAT32, np.dtype(np.float64): PointField.FLOAT64}
_FLOATS = ("float32", "float64")
_F32 = np.dtype(np.float32)


@dataclass
class Case:
    """One fuzz input: where it goes, the message, and what is wrong with it (``valid``: nothing)."""

    topic: str
    msg: object
    kind: str


def _bytes(a: NDArray) -> bytes:
    return np.ascontiguousarray(a).tobytes()


def cloud_message(columns: Sequence[tuple[str, NDArray, int]], stamp_ns: int, big_endian: bool = False,
                  pad: int = 0, order: Sequence[int] | None = None, frame_id: str = contract.WORLD_FRAME,
                  flag_big_endian: bool | None = None) -> PointCloud2:
    """A PointCloud2 from ``(name, values (N,) or (N, count), ...)`` columns laid out in ``order`` with ``pad``
    bytes after each field, encoded ``big_endian``; ``flag_big_endian`` (default: the same) is what the header says."""
    n = len(columns[0][1]) if columns else 0
    idx = list(order) if order is not None else list(range(len(columns)))
    fields, names, formats, offsets = [], [], [], []
    off = 0
    for k in idx:
        name, values, _ = columns[k]
        v = np.asarray(values)
        count = 1 if v.ndim == 1 else v.shape[1]
        dt = v.dtype.newbyteorder(">" if big_endian else "<")
        fields.append(PointField(name=name, offset=off, datatype=_PF[np.dtype(v.dtype.name)], count=count))
        names.append(name)
        formats.append((dt, (count,)) if count > 1 else dt)
        offsets.append(off)
        off += v.dtype.itemsize * count + pad
    recs = np.zeros(n, dtype=np.dtype({"names": names, "formats": formats, "offsets": offsets,
                                       "itemsize": max(off, 1)}))
    for k in idx:
        name, values, _ = columns[k]
        recs[name] = values
    msg = PointCloud2()
    msg.header.stamp = ns_to_stamp(stamp_ns)
    msg.header.frame_id = frame_id
    msg.height, msg.width = 1, n
    msg.fields = fields
    msg.is_bigendian = bool(big_endian if flag_big_endian is None else flag_big_endian)
    msg.point_step = max(off, 1)
    msg.row_step = msg.point_step * n
    msg.is_dense = False
    msg.data = _bytes(recs.view(np.uint8)) if n else b""
    return msg


class CloudFuzzer:
    """Voxel clouds for /hand/voxels: simulated hand clouds along a motion, mutated by kind (see :data:`KINDS`)."""

    KINDS = ("valid", "valid", "valid", "big_endian", "byte_order_lie", "outlier_far", "spread", "size_absurd",
             "size_mixed", "non_finite", "magnitude", "layout", "fields_broken", "steps_broken", "random_bytes",
             "empty", "single", "dense_box", "stamp_lie", "int_coords", "organized")

    def __init__(self, rng: np.random.Generator, clouds: Sequence[F64], leaf: float = 0.002,
                 topic: str = contract.VOXELS_TOPIC) -> None:
        self.rng = rng
        self.clouds = [np.asarray(c, dtype=np.float64) for c in clouds]
        self.leaf = leaf
        self.topic = topic
        self.k = 0
        self.stamp = time.time_ns()

    def _next_valid(self) -> F64:
        c = self.clouds[self.k % len(self.clouds)]
        self.k += 1
        return c

    def _stamp(self) -> int:
        self.stamp += NS // 30
        return self.stamp

    def _columns(self, xyz: F64, size: F64 | float, dt: np.dtype | str = _F32) -> list[tuple[str, NDArray, int]]:
        s = np.broadcast_to(np.asarray(size, dtype=float), (len(xyz),))
        with np.errstate(over="ignore", invalid="ignore"):
            return [("x", xyz[:, 0].astype(dt), 1), ("y", xyz[:, 1].astype(dt), 1), ("z", xyz[:, 2].astype(dt), 1),
                    (contract.VOXEL_SIZE_FIELD, s.astype(dt), 1)]

    def case(self) -> Case:
        """One cloud of a random kind."""
        kind = str(self.rng.choice(self.KINDS))
        return Case(self.topic, self.build(kind), kind)

    def build(self, kind: str) -> PointCloud2:
        """One cloud of ``kind``."""
        r = self.rng
        xyz = self._next_valid()
        size: F64 | float = self.leaf
        st = self._stamp()
        if kind == "valid":
            return cloud_message(self._columns(xyz, size), st)
        if kind == "big_endian":
            return cloud_message(self._columns(xyz, size, str(r.choice(_FLOATS))), st, big_endian=True)
        if kind == "byte_order_lie":
            big = bool(r.random() < 0.5)
            return cloud_message(self._columns(xyz, size), st, big_endian=big, flag_big_endian=not big)
        if kind == "outlier_far":
            far = np.array([[1000.0, 1000.0, 1000.0]]) if r.random() < 0.5 else r.uniform(-1e4, 1e4, (3, 3))
            return cloud_message(self._columns(np.vstack([xyz, far]), size), st)
        if kind == "spread":
            half = float(10 ** r.uniform(-2, 2))
            pts = r.uniform(-half, half, (int(r.integers(1, 800)), 3))
            return cloud_message(self._columns(pts, size), st)
        if kind == "size_absurd":
            size = float(r.choice([0.0, -0.002, 1e30, 1e-30, 0.5, 1.0, math.inf, -math.inf, math.nan, 3.4e38]))
            return cloud_message(self._columns(xyz, size), st)
        if kind == "size_mixed":
            s = np.full(len(xyz), self.leaf)
            s[r.integers(0, len(s), max(1, len(s) // 10))] = float(r.choice([0.004, 0.001, 0.0, -1.0, math.nan]))
            return cloud_message(self._columns(xyz, s), st)
        if kind == "non_finite":
            bad = xyz.copy()
            rows = r.integers(0, len(bad), int(r.integers(1, max(2, len(bad)))))
            bad[rows, r.integers(0, 3, len(rows))] = r.choice([math.nan, math.inf, -math.inf], len(rows))
            return cloud_message(self._columns(bad, size), st)
        if kind == "magnitude":
            scale = float(10 ** r.uniform(-6, 40))
            return cloud_message(self._columns(xyz * scale, size * (scale if r.random() < 0.5 else 1.0),
                                               str(r.choice(_FLOATS))), st)
        if kind == "layout":
            cols = self._columns(xyz, size, str(r.choice(_FLOATS)))
            cols.append(("intensity", r.integers(0, 255, len(xyz)).astype(np.uint8), 1))
            cols.append(("normal", r.normal(size=(len(xyz), 3)).astype(np.float32), 3))
            order = list(r.permutation(len(cols)))
            return cloud_message(cols, st, big_endian=bool(r.random() < 0.3), pad=int(r.integers(0, 9)), order=order)
        if kind == "fields_broken":
            msg = cloud_message(self._columns(xyz, size), st)
            return self._break_fields(msg)
        if kind == "steps_broken":
            msg = cloud_message(self._columns(xyz, size), st)
            return self._break_steps(msg)
        if kind == "random_bytes":
            msg = cloud_message(self._columns(xyz, size), st)
            msg.data = r.integers(0, 256, len(msg.data), dtype=np.uint8).tobytes()
            return msg
        if kind == "empty":
            return cloud_message(self._columns(np.zeros((0, 3)), size), st)
        if kind == "single":
            return cloud_message(self._columns(r.uniform(-0.2, 0.2, (1, 3)), size), st)
        if kind == "dense_box":
            lo, hi = np.asarray(contract.WORKSPACE_CENTRE) - 0.13, np.asarray(contract.WORKSPACE_CENTRE) + 0.13
            pts = r.uniform(lo, hi, (int(r.integers(1000, 30000)), 3))
            return cloud_message(self._columns(pts, size), st)
        if kind == "stamp_lie":
            lie = int(r.choice([0, 1, self.stamp - 10**12, (2**31 - 1) * NS, self.stamp - NS, self.stamp]))
            return cloud_message(self._columns(xyz, size), max(lie, 0))
        if kind == "int_coords":
            dt = np.dtype(str(r.choice(["int32", "int16", "uint8"])))
            with np.errstate(over="ignore", invalid="ignore"):
                cols = [(n, (xyz[:, i] * 1000).astype(dt), 1) for i, n in enumerate("xyz")]
            cols.append((contract.VOXEL_SIZE_FIELD, np.full(len(xyz), size, np.float32), 1))
            return cloud_message(cols, st)
        if kind == "organized":
            msg = cloud_message(self._columns(xyz[: (len(xyz) // 2) * 2], size), st)
            msg.height, msg.width = 2, msg.width // 2
            msg.row_step = msg.point_step * msg.width
            return msg
        raise ValueError(f"unknown cloud kind {kind!r}")

    def _break_fields(self, msg: PointCloud2) -> PointCloud2:
        r = self.rng
        fields = list(msg.fields)
        what = int(r.integers(0, 7))
        if what == 0:
            fields.pop(int(r.integers(0, len(fields))))                          # a field missing
        elif what == 1:
            fields.append(PointField(name=fields[0].name, offset=0, datatype=PointField.FLOAT32, count=1))
        elif what == 2:
            fields[int(r.integers(0, len(fields)))].offset = int(r.choice([1, 2, 3, msg.point_step, 2**31]))
        elif what == 3:
            fields[int(r.integers(0, len(fields)))].datatype = int(r.choice([0, 9, 42, 255]))
        elif what == 4:
            fields[int(r.integers(0, len(fields)))].count = int(r.choice([0, 2, 3, 1000, 2**31]))
        elif what == 5:
            fields[int(r.integers(0, len(fields)))].name = str(r.choice(["", "X", "size ", "\x00"]))
        else:
            fields = []
        msg.fields = fields
        return msg

    def _break_steps(self, msg: PointCloud2) -> PointCloud2:
        r = self.rng
        what = int(r.integers(0, 6))
        if what == 0:
            msg.point_step = int(r.choice([0, 1, 15, 17, 2**32 - 1]))
        elif what == 1:
            msg.row_step = int(r.choice([0, 1, msg.row_step - 1, msg.row_step + 1, 2**32 - 1]))
        elif what == 2:
            msg.width = int(r.choice([0, msg.width + 1, 2**32 - 1]))
        elif what == 3:
            msg.height = int(r.choice([0, 2, 2**32 - 1]))
        elif what == 4:
            msg.data = bytes(msg.data)[: int(r.integers(0, max(1, len(msg.data))))]
        else:
            msg.data = bytes(msg.data) + bytes(int(r.integers(1, 64)))
        return msg


class JointStateFuzzer:
    """Human joint states for the retargeter (/hand/joint_states): a smooth stream mutated by kind."""

    KINDS = ("valid", "valid", "valid", "valid", "shuffled", "subset", "unknown_names", "duplicates", "lengths",
             "non_finite", "absurd", "large", "velocity_bad", "stamp_future", "stamp_epoch0", "stamp_back",
             "stamp_same", "empty", "many_names")

    def __init__(self, rng: np.random.Generator, profile: HandProfile | None = None) -> None:
        self.rng = rng
        p = profile or builtin_profile("user1")
        lo = np.array([p.joint_limits[n][0] for n in JOINT_NAMES])
        hi = np.array([p.joint_limits[n][1] for n in JOINT_NAMES])
        self.lo, self.hi = lo, hi
        self.q = 0.5 * (lo + hi)
        self.topic = contract.JOINT_STATES_TOPIC

    def _step(self) -> F64:
        self.q = np.clip(self.q + self.rng.normal(0, 0.02, self.q.size), self.lo, self.hi)
        return self.q.copy()

    def case(self) -> Case:
        """One joint state of a random kind."""
        kind = str(self.rng.choice(self.KINDS))
        return Case(self.topic, self.build(kind), kind)

    def build(self, kind: str) -> JointState:
        """One joint state of ``kind``."""
        r = self.rng
        q = self._step()
        st = time.time_ns()                 # the retargeter judges staleness by its clock: stamps follow it
        names = list(JOINT_NAMES)
        if kind == "stamp_future":
            st += 100 * NS
        elif kind == "stamp_epoch0":
            st = 0
        elif kind == "stamp_back":
            st -= int(r.integers(1, 10)) * NS
        elif kind == "stamp_same":
            st -= NS // 30
        msg = vector_to_joint_state(names, q, np.zeros_like(q), stamp=max(st, 0))
        if kind == "shuffled":
            p = r.permutation(len(names))
            msg.name = [names[i] for i in p]
            msg.position = [float(q[i]) for i in p]
            msg.velocity = []
        elif kind == "subset":
            keep = sorted(r.choice(len(names), int(r.integers(0, len(names))), replace=False))
            msg.name = [names[i] for i in keep]
            msg.position = [float(q[i]) for i in keep]
            msg.velocity = []
        elif kind == "unknown_names":
            msg.name = [n if r.random() < 0.7 else f"bogus_{i}" for i, n in enumerate(names)]
        elif kind == "duplicates":
            msg.name = names[:-1] + [names[0]]
        elif kind == "lengths":
            cut = int(r.integers(0, 2 * len(names)))
            msg.position = (list(msg.position) * 2)[:cut]
        elif kind == "non_finite":
            pos = list(msg.position)
            for i in r.integers(0, len(pos), int(r.integers(1, 5))):
                pos[i] = float(r.choice([math.nan, math.inf, -math.inf]))
            msg.position = pos
        elif kind == "absurd":
            pos = list(msg.position)
            pos[int(r.integers(0, len(pos)))] = float(r.choice([1e308, -1e308, 1.7976931348623157e308, -5e300]))
            msg.position = pos
        elif kind == "large":
            msg.position = [float(v) for v in q * 10 ** r.uniform(1, 6)]
        elif kind == "velocity_bad":
            msg.velocity = [float(r.choice([math.nan, 1e308, -math.inf, 0.0])) for _ in names]
        elif kind == "empty":
            msg = JointState()
            msg.header.stamp = ns_to_stamp(st)
        elif kind == "many_names":
            n = int(r.integers(100, 5000))
            msg.name = [f"j{i}" for i in range(n)] + names
            msg.position = [0.0] * n + [float(v) for v in q]
            msg.velocity = []
        return msg


class CameraFuzzer:
    """Camera input for the carver: capture sets of simulated silhouettes with their camera_info and pose, and
    broken images, camera_info and poses mixed in (see the ``*_KINDS``)."""

    IMAGE_KINDS = ("valid", "valid", "valid", "valid", "encoding_unknown", "encoding_lie", "step_broken",
                   "size_mismatch", "dims_huge", "big_endian_16", "blank", "full", "noise", "stamp_lie", "color")
    INFO_KINDS = ("valid", "k_non_finite", "k_zero", "k_negative", "k_huge", "size_zero", "size_huge",
                  "distortion_unknown", "distortion_len", "binning", "roi", "frame_wrong")
    POSE_KINDS = ("valid", "quat_zero", "quat_scaled", "non_finite", "far", "frame_child", "frame_parent")

    def __init__(self, rng: np.random.Generator, rig: Rig, silhouettes: Sequence[Sequence[NDArray[np.bool_]]],
                 namespace: str = contract.NAMESPACE) -> None:
        self.rng = rng
        self.rig = rig
        self.sils = silhouettes
        self.ns = namespace
        self.k = 0
        self.stamp = time.time_ns()

    def calibration(self) -> list[Case]:
        """The valid camera_info and pose of every camera (what a fuzz run starts with)."""
        out = []
        for i, cam in enumerate(self.rig.cameras):
            out.append(Case(contract.camera_info_topic(i, self.ns),
                            intrinsics_to_camera_info(cam.intrinsics, contract.optical_frame(i), self.stamp), "valid"))
            out.append(Case(contract.camera_pose_topic(i, self.ns),
                            matrix_to_transform_stamped(cam.T_world_cam, contract.WORLD_FRAME,
                                                        contract.optical_frame(i), self.stamp), "valid"))
        return out

    def case_set(self) -> list[Case]:
        """One capture set (camera_info and an image per camera, one stamp) with at most one broken image, or one
        broken camera_info or pose (a broken pose is followed by the camera's valid one: poses are latched)."""
        r = self.rng
        what = r.random()
        if what < 0.12:
            return [self._info_case(str(r.choice(self.INFO_KINDS)))]
        if what < 0.22:
            bad = self._pose_case(str(r.choice(self.POSE_KINDS)))
            cam = contract.camera_index(bad.topic.split("/")[-2])
            return [bad, self.calibration()[2 * cam + 1]]
        self.stamp += NS // 30
        masks = self.sils[self.k % len(self.sils)]
        self.k += 1
        bad_cam = int(r.integers(0, len(masks)))
        kind = str(r.choice(self.IMAGE_KINDS))
        out = []
        for i, m in enumerate(masks):
            k = kind if i == bad_cam else "valid"
            camera = self.rig.cameras[i]
            out.append(Case(contract.camera_info_topic(i, self.ns),
                            intrinsics_to_camera_info(camera.intrinsics, contract.optical_frame(i), self.stamp),
                            "valid"))
            out.append(Case(contract.image_topic(i, self.ns), self._image(i, m, k), k))
        return out

    def _image(self, i: int, mask: NDArray[np.bool_], kind: str) -> Image:
        r = self.rng
        frame = contract.optical_frame(i)
        st = self.stamp
        if kind == "stamp_lie":
            st = int(r.choice([0, st - 5 * NS, st + 100 * NS]))
        if kind == "blank":
            return numpy_to_image(np.zeros(mask.shape, np.uint8), "mono8", st, frame)
        if kind == "full":
            return numpy_to_image(np.full(mask.shape, 255, np.uint8), "mono8", st, frame)
        if kind == "noise":
            return numpy_to_image(r.integers(0, 256, mask.shape, dtype=np.uint8), "mono8", st, frame)
        if kind == "color":
            rgb = np.repeat((mask.astype(np.uint8) * 255)[..., None], 3, axis=2)
            return numpy_to_image(rgb, str(r.choice(["rgb8", "bgr8"])), st, frame)
        if kind == "big_endian_16":
            img = numpy_to_image((mask.astype(np.uint16) * 65535), str(r.choice(["mono16", "16UC1"])), st, frame)
            img.is_bigendian = 1
            img.data = np.asarray(mask.astype(np.uint16) * 65535).astype(">u2").tobytes()
            return img
        if kind == "size_mismatch":
            h, w = mask.shape
            scale = float(r.choice([0.5, 2.0]))
            small = np.zeros((max(1, int(h * scale)), max(1, int(w * scale))), np.uint8)
            small[: small.shape[0] // 2, : small.shape[1] // 2] = 255
            return numpy_to_image(small, "mono8", st, frame)
        img = numpy_to_image(mask, "mono8", st, frame)
        if kind == "encoding_unknown":
            img.encoding = str(r.choice(["yuv422", "", "bayer_rggb8", "32FC1", "mono8 ", "jpeg", "\u00e9"]))
        elif kind == "encoding_lie":
            img.encoding = str(r.choice(["rgb8", "mono16", "bgr8", "16UC1"]))
        elif kind == "step_broken":
            what = int(r.integers(0, 4))
            if what == 0:
                img.step = int(r.choice([0, 1, img.step - 1, 2**32 - 1]))
            elif what == 1:
                img.data = bytes(img.data)[: int(r.integers(0, len(img.data)))]
            elif what == 2:
                img.height = int(r.choice([0, img.height + 1, 2**32 - 1]))
            else:
                img.width = int(r.choice([0, img.width + 1, 2**32 - 1]))
        elif kind == "dims_huge":
            img.width, img.height, img.step = 2**31, 2**31, 2**31
            img.data = b"\x00" * 64
        return img

    def _info_case(self, kind: str) -> Case:
        r = self.rng
        i = int(r.integers(0, len(self.rig)))
        cam = self.rig.cameras[i]
        msg = intrinsics_to_camera_info(cam.intrinsics, contract.optical_frame(i), self.stamp)
        k = np.asarray(msg.k, dtype=float).copy()
        if kind == "k_non_finite":
            k[int(r.choice([0, 2, 4, 5]))] = float(r.choice([math.nan, math.inf]))
        elif kind == "k_zero":
            k[:] = 0.0
        elif kind == "k_negative":
            k[0], k[4] = -abs(k[0]), -abs(k[4])
        elif kind == "k_huge":
            k[[0, 4]] *= 10 ** r.uniform(5, 300)
        elif kind == "size_zero":
            msg.width, msg.height = 0, int(r.choice([0, msg.height]))
        elif kind == "size_huge":
            msg.width, msg.height = 2**32 - 1, 2**31
        elif kind == "distortion_unknown":
            msg.distortion_model = str(r.choice(["equidistant", "rational_polynomial", "", "x"]))
            msg.d = [0.1] * int(r.integers(0, 9))
        elif kind == "distortion_len":
            msg.d = [float(v) for v in r.normal(0, 1, int(r.choice([1, 4, 8, 14])))]
        elif kind == "binning":
            msg.binning_x = int(r.integers(2, 9))
        elif kind == "roi":
            msg.roi.x_offset, msg.roi.width, msg.roi.height = 3, 10, 10
        elif kind == "frame_wrong":
            msg.header.frame_id = str(r.choice(["", "world", "cam99_optical"]))
        msg.k = k
        return Case(contract.camera_info_topic(i, self.ns), msg, f"info_{kind}")

    def _pose_case(self, kind: str) -> Case:
        r = self.rng
        i = int(r.integers(0, len(self.rig)))
        cam = self.rig.cameras[i]
        msg = matrix_to_transform_stamped(cam.T_world_cam, contract.WORLD_FRAME, contract.optical_frame(i),
                                          self.stamp)
        t, q = msg.transform.translation, msg.transform.rotation
        if kind == "quat_zero":
            q.x = q.y = q.z = q.w = 0.0
        elif kind == "quat_scaled":
            q.x, q.y, q.z, q.w = (v * float(r.choice([0.5, 2.0, 1e10])) for v in (q.x, q.y, q.z, q.w))
        elif kind == "non_finite":
            t.x = float(r.choice([math.nan, math.inf]))
        elif kind == "far":
            t.x, t.y, t.z = (float(v) for v in r.uniform(-1, 1, 3) * 10 ** r.uniform(3, 300))
        elif kind == "frame_child":
            msg.child_frame_id = str(r.choice(["", "cam7_optical", "world"]))
        elif kind == "frame_parent":
            msg.header.frame_id = str(r.choice(["", "map", "cam0_optical"]))
        return Case(contract.camera_pose_topic(i, self.ns), msg, f"pose_{kind}")


def hand_clouds(n: int = 30, leaf: float = 0.002, motion: str = "a") -> list[F64]:
    """``n`` voxel clouds of the simulated user1 hand along a built-in motion (30 Hz)."""
    from hand_sim.motions import motion_by_name
    from hand_sim.primitives import voxelize

    profile = builtin_profile("user1")
    m = motion_by_name(motion, fps=30.0)
    return [np.asarray(voxelize(profile, m.q[i], m.wrist[i], leaf), dtype=np.float64) for i in range(min(n, len(m)))]


def hand_silhouettes(rig: Rig, n: int = 10, motion: str = "a") -> list[list[NDArray[np.bool_]]]:
    """Silhouettes of the simulated user1 hand in every camera of ``rig`` for ``n`` frames of a motion."""
    from hand_msgs_py.transforms import pose6_to_matrix
    from hand_sim.motions import motion_by_name
    from hand_sim.primitives import hand_primitives
    from hand_sim.render import SilhouetteRenderer

    profile = builtin_profile("user1")
    m = motion_by_name(motion, fps=30.0)
    renderer = SilhouetteRenderer(rig)
    wrist = pose6_to_matrix(m.wrist)
    return [[np.asarray(s, dtype=bool) for s in renderer.render(hand_primitives(profile, m.q[i], wrist[i]))]
            for i in range(min(n, len(m)))]


def small_rig(n_cameras: int = 4, width: int = 128, height: int = 96) -> Rig:
    """The simulator's rig at a small image size (fast carving)."""
    from hand_sim.rig import default_rig

    return default_rig(n_cameras, width, height)

