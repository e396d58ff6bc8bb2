"""Typed numpy <-> ROS 2 message conversions (in the style of sensor_msgs_py.point_cloud2).

Every function validates its input once and raises a :mod:`hand_msgs_py.errors` error whose message gives the
numbers that did not fit.  Large byte buffers are handed to rclpy as ``array.array('B')``, its fast path (a
``bytes`` value would be checked element by element).
"""

from __future__ import annotations

import array
import math
from collections.abc import Mapping, Sequence
from typing import Literal, TypeAlias

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Pose, PoseStamped, Transform, TransformStamped
from numpy.typing import ArrayLike, NDArray
from sensor_msgs.msg import CameraInfo, Image, JointState, PointCloud2, PointField

from .camera import Intrinsics
from .contract import VOXEL_SIZE_FIELD
from .errors import ConversionError, EncodingError, IntrinsicsError
from .transforms import make_transform, matrix_to_quat, quat_to_matrix

F64 = NDArray[np.float64]
F32 = NDArray[np.float32]
Stamp: TypeAlias = Time | int | None

#: encoding -> (numpy dtype of one channel, channels); 8UC1/16UC1 are the OpenCV aliases of mono8/mono16.
IMAGE_ENCODINGS: dict[str, tuple[np.dtype, int]] = {
    "mono8": (np.dtype(np.uint8), 1),
    "8UC1": (np.dtype(np.uint8), 1),
    "mono16": (np.dtype(np.uint16), 1),
    "16UC1": (np.dtype(np.uint16), 1),
    "rgb8": (np.dtype(np.uint8), 3),
    "bgr8": (np.dtype(np.uint8), 3),
}


_PF_TO_DTYPE: dict[int, np.dtype] = {
    PointField.INT8: np.dtype(np.int8), PointField.UINT8: np.dtype(np.uint8),
    PointField.INT16: np.dtype(np.int16), PointField.UINT16: np.dtype(np.uint16),
    PointField.INT32: np.dtype(np.int32), PointField.UINT32: np.dtype(np.uint32),
    PointField.FLOAT32: np.dtype(np.float32), PointField.FLOAT64: np.dtype(np.float64),
}
_DTYPE_TO_PF: dict[np.dtype, int] = {v: k for k, v in _PF_TO_DTYPE.items()}
_NS = 1_000_000_000


# ----------------------------------------------------------------------------------------------- stamps

def stamp_to_ns(stamp: Time) -> int:
    """builtin_interfaces/Time -> integer nanoseconds."""
    return int(stamp.sec) * _NS + int(stamp.nanosec)


def ns_to_stamp(ns: int) -> Time:
    """Integer nanoseconds (>= 0, fits int32 seconds) -> builtin_interfaces/Time."""
    ns = int(ns)
    sec, nsec = divmod(ns, _NS)
    if ns < 0 or sec > 2**31 - 1:
        raise ConversionError(f"stamp {ns} ns is outside builtin_interfaces/Time's range [0, {(2**31 - 1) * _NS}]")
    return Time(sec=sec, nanosec=nsec)


def _as_stamp(stamp: Stamp) -> Time:
    """Accept a Time, integer nanoseconds or None (zero)."""
    if stamp is None:
        return Time()
    if isinstance(stamp, Time):
        return Time(sec=stamp.sec, nanosec=stamp.nanosec)
    if isinstance(stamp, (int, np.integer)):
        return ns_to_stamp(int(stamp))
    raise ConversionError(f"stamp must be builtin_interfaces/Time, int nanoseconds or None, got {type(stamp).__name__}")


def _bytes_field(buf: bytes | memoryview) -> array.array:
    out = array.array("B")
    out.frombytes(buf)
    return out


# ----------------------------------------------------------------------------------------------- images

def _encoding(encoding: str) -> tuple[np.dtype, int]:
    try:
        return IMAGE_ENCODINGS[encoding]
    except KeyError:
        raise EncodingError(f"unsupported image encoding {encoding!r}; supported: {sorted(IMAGE_ENCODINGS)}") from None


def image_to_numpy(msg: Image) -> NDArray[np.uint8] | NDArray[np.uint16]:
    """sensor_msgs/Image -> (H, W) or (H, W, 3) array in the message's channel order, row padding removed.

    Honours ``step`` (padded rows) and ``is_bigendian`` for 16-bit encodings; the result is a native-endian copy.
    """
    dtype, channels = _encoding(msg.encoding)
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    row = w * channels * dtype.itemsize
    nbytes = len(msg.data)
    if step < row:
        raise ConversionError(f"image step {step} is smaller than width*bytes_per_pixel = "
                              f"{w}*{channels * dtype.itemsize} = {row} ({msg.encoding})")
    if step * h != nbytes:
        raise ConversionError(f"image data has {nbytes} bytes but step*height = {step}*{h} = {step * h}")
    src = dtype.newbyteorder(">" if msg.is_bigendian else "<") if dtype.itemsize > 1 else dtype
    rows = np.frombuffer(msg.data, dtype=np.uint8).reshape(h, step)[:, :row].copy()
    pixels = rows.view(src)
    if src != dtype:
        pixels = pixels.astype(dtype)
    return pixels.reshape((h, w) if channels == 1 else (h, w, channels))


def numpy_to_image(arr: ArrayLike, encoding: str, stamp: Stamp = None, frame_id: str = "",
                   step: int | None = None) -> Image:
    """(H, W) / (H, W, 1) / (H, W, 3) array -> sensor_msgs/Image with rows of ``step`` bytes (zero padded).

    The dtype must match the encoding (uint8 for 8-bit, uint16 for 16-bit); a bool mask is accepted for mono8/8UC1
    and written as 0/255.
    """
    dtype, channels = _encoding(encoding)
    a = np.asarray(arr)
    if a.dtype == np.bool_ and dtype == np.uint8 and channels == 1:
        a = a.astype(np.uint8) * np.uint8(255)
    if a.ndim == 3 and a.shape[2] == 1 and channels == 1:
        a = a[:, :, 0]
    want = "(H, W)" if channels == 1 else "(H, W, 3)"
    if (channels == 1 and a.ndim != 2) or (channels == 3 and (a.ndim != 3 or a.shape[2] != 3)):
        raise ConversionError(f"encoding {encoding} needs an array of shape {want}, got {a.shape}")
    if a.dtype != dtype:
        raise ConversionError(f"encoding {encoding} needs dtype {dtype.name}, got {a.dtype.name}")
    h, w = int(a.shape[0]), int(a.shape[1])
    row = w * channels * dtype.itemsize
    step = row if step is None else int(step)
    if step < row:
        raise ConversionError(f"step {step} is smaller than width*bytes_per_pixel = {w}*{channels * dtype.itemsize}"
                              f" = {row} ({encoding})")
    packed = np.ascontiguousarray(a, dtype=dtype.newbyteorder("<")).view(np.uint8).reshape(h, row)
    if step != row:
        padded = np.zeros((h, step), np.uint8)
        padded[:, :row] = packed
        packed = padded
    msg = Image()
    msg.header.stamp = _as_stamp(stamp)
    msg.header.frame_id = frame_id
    msg.height, msg.width, msg.encoding, msg.is_bigendian, msg.step = h, w, encoding, 0, step
    msg.data = _bytes_field(packed.tobytes())
    return msg


# ----------------------------------------------------------------------------------------------- point clouds

def _cloud_dtype(msg: PointCloud2) -> np.dtype:
    """A structured dtype (itemsize = point_step) describing the cloud's fields, validated against point_step.

    The byte order is the message's ``is_bigendian`` (the fields are read in that order whatever the host's); a
    field that overruns ``point_step``, overlaps another field, has no name or repeats a name is refused.
    """
    names, formats, offsets = [], [], []
    order: Literal["<", ">"] = ">" if msg.is_bigendian else "<"
    ps = int(msg.point_step)
    spans: list[tuple[int, int, str]] = []
    for f in msg.fields:
        base = _PF_TO_DTYPE.get(int(f.datatype))
        if base is None:
            raise ConversionError(f"field {f.name!r} has unknown PointField datatype {f.datatype}")
        if not f.name:
            raise ConversionError("a PointCloud2 field has an empty name")
        count = max(int(f.count), 1)
        size = base.itemsize * count
        if int(f.offset) + size > ps:
            raise ConversionError(f"field {f.name!r} at offset {f.offset} with {count}x{base.itemsize} bytes "
                                  f"overruns point_step {ps}")
        if f.name in names:
            raise ConversionError(f"field {f.name!r} appears twice")
        start = int(f.offset)
        for a, b, other in spans:
            if start < b and a < start + size:
                raise ConversionError(f"field {f.name!r} (bytes {start}..{start + size - 1}) overlaps field "
                                      f"{other!r} (bytes {a}..{b - 1})")
        spans.append((start, start + size, str(f.name)))
        names.append(f.name)
        formats.append((base.newbyteorder(order), (count,)) if count > 1 else base.newbyteorder(order))
        offsets.append(start)
    try:
        return np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": ps})
    except (ValueError, TypeError) as exc:                   # e.g. a point_step beyond a C int
        raise ConversionError(f"PointCloud2 field layout is not usable (point_step {ps}): {exc}") from None


def _cloud_records(msg: PointCloud2) -> np.ndarray:
    """The cloud as a (height*width,) structured array, honouring point_step, row_step and row padding."""
    h, w, ps, rs = int(msg.height), int(msg.width), int(msg.point_step), int(msg.row_step)
    nbytes = len(msg.data)
    if ps <= 0 and h * w > 0:
        raise ConversionError(f"point_step must be positive, got {ps}")
    dt = _cloud_dtype(msg)
    if rs < w * ps:
        raise ConversionError(f"row_step {rs} is smaller than width*point_step = {w}*{ps} = {w * ps}")
    if rs * h != nbytes:
        raise ConversionError(f"cloud data has {nbytes} bytes but row_step*height = {rs}*{h} = {rs * h}")
    if h * w == 0:
        return np.zeros(0, dtype=dt)
    buf = np.frombuffer(msg.data, dtype=np.uint8)
    recs = np.ndarray(shape=(h, w), dtype=dt, buffer=buf, strides=(rs, ps))
    return recs.reshape(-1) if rs == w * ps else np.ascontiguousarray(recs).reshape(-1)


def pointcloud2_to_fields(msg: PointCloud2) -> dict[str, np.ndarray]:
    """PointCloud2 -> {field name: (N,) native-endian array}, or (N, count) for fields with count > 1."""
    recs = _cloud_records(msg)
    out: dict[str, np.ndarray] = {}
    for name in recs.dtype.names or ():
        col = recs[name]
        out[name] = np.array(col, dtype=col.dtype.newbyteorder("="), copy=True)
    return out


def pointcloud2_to_xyz(msg: PointCloud2) -> F32:
    """PointCloud2 with x, y, z fields (any numeric type) -> (N, 3) float32."""
    recs = _cloud_records(msg)
    names = recs.dtype.names or ()
    missing = [n for n in "xyz" if n not in names]
    if missing:
        raise ConversionError(f"cloud lacks field(s) {missing}; it has {list(names)}")
    out = np.empty((recs.shape[0], 3), np.float32)
    for i, n in enumerate("xyz"):
        if recs.dtype[n].shape:
            raise ConversionError(f"field {n!r} has count > 1; expected a scalar coordinate")
        with np.errstate(over="ignore", invalid="ignore"):     # float64 beyond float32 becomes inf (refused later)
            out[:, i] = recs[n]
    return out


def points_to_pointcloud2(xyz: ArrayLike, frame_id: str, stamp: Stamp = None,
                          extra_fields: Mapping[str, ArrayLike] | None = None) -> PointCloud2:
    """(N, 3) points -> unorganized (height 1) packed PointCloud2: x, y, z float32 then each extra (N,) field.

    Extra fields keep their dtype when it is a PointField type (int8..float64); other dtypes raise.
    """
    p = np.asarray(xyz)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ConversionError(f"points must have shape (N, 3), got {p.shape}")
    n = p.shape[0]
    cols: list[tuple[str, np.ndarray]] = [(c, p[:, i].astype(np.float32)) for i, c in enumerate("xyz")]
    for name, values in (extra_fields or {}).items():
        v = np.asarray(values)
        if any(name == c for c, _ in cols):
            raise ConversionError(f"extra field {name!r} duplicates an existing field")
        if v.shape != (n,):
            raise ConversionError(f"extra field {name!r} must have shape ({n},), got {v.shape}")
        dt = v.dtype.newbyteorder("=") if v.dtype.byteorder != "|" else v.dtype
        if np.dtype(dt) not in _DTYPE_TO_PF:
            raise ConversionError(f"extra field {name!r} has dtype {v.dtype.name}, not a PointField type")
        cols.append((name, v.astype(dt)))
    fields, offset, formats = [], 0, []
    for name, col in cols:
        fields.append(PointField(name=name, offset=offset, datatype=_DTYPE_TO_PF[col.dtype], count=1))
        formats.append((name, col.dtype.newbyteorder("<")))
        offset += col.dtype.itemsize
    recs = np.empty(n, dtype=np.dtype(formats))
    for name, col in cols:
        recs[name] = col
    msg = PointCloud2()
    msg.header.stamp = _as_stamp(stamp)
    msg.header.frame_id = frame_id
    msg.height, msg.width = 1, n
    msg.fields = fields
    msg.is_bigendian = False
    msg.point_step = offset
    msg.row_step = offset * n
    msg.is_dense = bool(np.all(np.isfinite(p)))
    msg.data = _bytes_field(recs.tobytes())
    return msg


def voxels_to_pointcloud2(centres: ArrayLike, leaf_size: float | ArrayLike, frame_id: str,
                          stamp: Stamp = None) -> PointCloud2:
    """Voxel centres (N, 3) and leaf edge(s) (scalar or (N,), metres) -> cloud with x, y, z, size float32."""
    c = np.asarray(centres, dtype=float)
    if c.ndim != 2 or c.shape[1] != 3:
        raise ConversionError(f"voxel centres must have shape (N, 3), got {c.shape}")
    s = np.asarray(leaf_size, dtype=np.float32)
    if s.ndim == 0:
        s = np.full(c.shape[0], s, dtype=np.float32)
    if s.shape != (c.shape[0],):
        raise ConversionError(f"voxel sizes must be a scalar or shape ({c.shape[0]},), got {s.shape}")
    if s.size and not (np.all(np.isfinite(s)) and np.all(s > 0)):
        raise ConversionError(f"voxel sizes must be finite and > 0, got min {float(np.min(s))}")
    return points_to_pointcloud2(c, frame_id, stamp, {VOXEL_SIZE_FIELD: s})


def pointcloud2_to_voxels(msg: PointCloud2) -> tuple[F32, F32]:
    """A voxel cloud -> (centres (N, 3) float32, leaf edges (N,) float32 in metres).

    The ``size`` field must be one floating-point number per point; values are not range-checked here (see
    :class:`hand_msgs_py.voxels.VoxelCloud`).
    """
    fields = pointcloud2_to_fields(msg)
    if VOXEL_SIZE_FIELD not in fields:
        raise ConversionError(f"cloud has no {VOXEL_SIZE_FIELD!r} field (voxel clouds carry each leaf's edge "
                              f"length); fields: {sorted(fields)}")
    size = fields[VOXEL_SIZE_FIELD]
    if size.ndim != 1 or size.dtype.kind != "f":
        raise ConversionError(f"field {VOXEL_SIZE_FIELD!r} must be one float32/float64 per point, got "
                              f"{size.dtype.name} x {size.shape[1] if size.ndim > 1 else 1}")
    with np.errstate(over="ignore", invalid="ignore"):
        sizes = size.astype(np.float32, copy=False)
    return pointcloud2_to_xyz(msg), sizes


# ----------------------------------------------------------------------------------------------- camera info

def camera_info_to_intrinsics(msg: CameraInfo) -> Intrinsics:
    """sensor_msgs/CameraInfo -> :class:`Intrinsics` (plumb_bob, or no distortion model with D all zero)."""
    w, h = int(msg.width), int(msg.height)
    if w <= 0 or h <= 0:
        raise IntrinsicsError(f"camera_info image size must be positive, got {w}x{h}")
    k = np.asarray(msg.k, dtype=float)
    if k.size != 9 or not np.all(np.isfinite(k)):
        raise IntrinsicsError(f"camera_info K must be 9 finite numbers, got {k.tolist()}")
    k = k.reshape(3, 3)
    if not np.allclose(k[2], [0.0, 0.0, 1.0]) or k[1, 0] != 0.0:
        raise IntrinsicsError(f"camera_info K is not a pinhole camera matrix (rows 2 and 3 must be [0 fy cy], "
                              f"[0 0 1]), got {k.tolist()}")
    d = np.asarray(msg.d, dtype=float)
    model = str(msg.distortion_model)
    if model == "plumb_bob":
        if d.size not in (0, 5):
            raise IntrinsicsError(f"plumb_bob needs 5 distortion coefficients, got {d.size}")
    elif model == "" and not np.any(d):
        d = np.zeros(5)
    else:
        raise IntrinsicsError(f"unsupported distortion model {model!r} with {d.size} coefficients; "
                              "only plumb_bob is supported")
    if int(msg.binning_x) > 1 or int(msg.binning_y) > 1:
        raise IntrinsicsError(f"binned camera_info ({msg.binning_x}x{msg.binning_y}) is not supported")
    roi = msg.roi
    roi_box = (int(roi.x_offset), int(roi.y_offset), int(roi.width), int(roi.height))
    if any(roi_box) and roi_box != (0, 0, w, h):
        raise IntrinsicsError(f"camera_info ROI {roi.x_offset},{roi.y_offset} {roi.width}x{roi.height} "
                              f"is not supported (full {w}x{h} frames only)")
    return Intrinsics(w, h, k, d)


def intrinsics_to_camera_info(intr: Intrinsics, frame_id: str, stamp: Stamp = None) -> CameraInfo:
    """:class:`Intrinsics` -> sensor_msgs/CameraInfo (plumb_bob, R = I, P = [K | 0])."""
    msg = CameraInfo()
    msg.header.stamp = _as_stamp(stamp)
    msg.header.frame_id = frame_id
    msg.width, msg.height = intr.width, intr.height
    msg.distortion_model = "plumb_bob"
    msg.d = [float(v) for v in intr.D]
    msg.k = np.asarray(intr.K, dtype=float).ravel()
    msg.r = np.eye(3).ravel()
    p = np.zeros((3, 4))
    p[:, :3] = intr.K
    msg.p = p.ravel()
    return msg


# ----------------------------------------------------------------------------------------------- poses

def _check_rigid(mat: ArrayLike) -> F64:
    t = np.asarray(mat, dtype=float)
    if t.shape != (4, 4) or not np.all(np.isfinite(t)):
        raise ConversionError(f"transform must be a finite 4x4 matrix, got shape {t.shape}")
    r = t[:3, :3]
    err = float(np.max(np.abs(r @ r.T - np.eye(3))))
    if err > 1e-6 or np.linalg.det(r) < 0:
        raise ConversionError(f"transform rotation is not a proper rotation (|R R^T - I| = {err:.2e}, "
                              f"det = {np.linalg.det(r):.6f})")
    if not np.allclose(t[3], [0.0, 0.0, 0.0, 1.0]):
        raise ConversionError(f"transform last row must be [0 0 0 1], got {t[3].tolist()}")
    return t


def _quat_matrix(q: ArrayLike, what: str) -> F64:
    q = np.asarray(q, dtype=float)
    n = float(np.linalg.norm(q)) if np.all(np.isfinite(q)) else float("nan")
    if not math.isfinite(n) or abs(n - 1.0) > 1e-3:
        raise ConversionError(f"{what} quaternion (x, y, z, w) = {q.tolist()} is not a unit quaternion (norm {n})")
    return quat_to_matrix(q)


def transform_to_matrix(msg: TransformStamped | Transform) -> F64:
    """TransformStamped or Transform -> 4x4 ``T_parent_child`` (maps child coordinates into the parent frame)."""
    tr = msg.transform if isinstance(msg, TransformStamped) else msg
    p = np.array([tr.translation.x, tr.translation.y, tr.translation.z], dtype=float)
    if not np.all(np.isfinite(p)):
        raise ConversionError(f"transform translation is not finite: {p.tolist()}")
    q = [tr.rotation.x, tr.rotation.y, tr.rotation.z, tr.rotation.w]
    return make_transform(_quat_matrix(q, "transform"), p)


def matrix_to_transform_stamped(mat: ArrayLike, parent: str, child: str, stamp: Stamp = None) -> TransformStamped:
    """4x4 ``T_parent_child`` -> TransformStamped (``header.frame_id = parent``, ``child_frame_id = child``)."""
    t = _check_rigid(mat)
    q = matrix_to_quat(t[:3, :3])
    msg = TransformStamped()
    msg.header.stamp = _as_stamp(stamp)
    msg.header.frame_id, msg.child_frame_id = parent, child
    msg.transform.translation.x, msg.transform.translation.y, msg.transform.translation.z = (float(v) for v in t[:3, 3])
    r = msg.transform.rotation
    r.x, r.y, r.z, r.w = (float(v) for v in q)
    return msg


def pose_to_matrix(msg: PoseStamped | Pose) -> F64:
    """PoseStamped or Pose -> 4x4 pose of the body in the header frame."""
    pose = msg.pose if isinstance(msg, PoseStamped) else msg
    p = np.array([pose.position.x, pose.position.y, pose.position.z], dtype=float)
    if not np.all(np.isfinite(p)):
        raise ConversionError(f"pose position is not finite: {p.tolist()}")
    q = [pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w]
    return make_transform(_quat_matrix(q, "pose"), p)


def matrix_to_pose_stamped(mat: ArrayLike, frame_id: str, stamp: Stamp = None) -> PoseStamped:
    """4x4 pose in ``frame_id`` -> PoseStamped."""
    t = _check_rigid(mat)
    q = matrix_to_quat(t[:3, :3])
    msg = PoseStamped()
    msg.header.stamp = _as_stamp(stamp)
    msg.header.frame_id = frame_id
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = (float(v) for v in t[:3, 3])
    o = msg.pose.orientation
    o.x, o.y, o.z, o.w = (float(v) for v in q)
    return msg


# ----------------------------------------------------------------------------------------------- joint states

def _joint_arrays(msg: JointState) -> tuple[list[str], F64, F64, F64]:
    names = [str(n) for n in msg.name]
    n = len(names)
    if len(set(names)) != n:
        dup = sorted({x for x in names if names.count(x) > 1})
        raise ConversionError(f"joint state names repeat: {dup}")
    out = []
    for field in ("position", "velocity", "effort"):
        v = np.asarray(getattr(msg, field), dtype=float)
        if v.size == 0:
            v = np.full(n, np.nan)
        elif v.size != n:
            raise ConversionError(f"joint state has {n} names but {v.size} {field} values")
        out.append(v)
    return names, out[0], out[1], out[2]


def joint_state_to_dict(msg: JointState) -> dict[str, tuple[float, float]]:
    """JointState -> {name: (position, velocity)}; a missing velocity (or position) array gives NaN."""
    names, q, dq, _ = _joint_arrays(msg)
    return {name: (float(q[i]), float(dq[i])) for i, name in enumerate(names)}


def joint_state_to_vector(msg: JointState, names: Sequence[str], field: str = "position") -> F64:
    """JointState -> values of ``field`` (position, velocity or effort) ordered as ``names``.

    Raises :class:`ConversionError` naming the joints the message lacks, or when the field is empty.
    """
    if field not in ("position", "velocity", "effort"):
        raise ConversionError(f"field must be position, velocity or effort, got {field!r}")
    have, q, dq, eff = _joint_arrays(msg)
    values = {"position": q, "velocity": dq, "effort": eff}[field]
    if len(getattr(msg, field)) == 0 and names:
        raise ConversionError(f"joint state has no {field} values")
    index = {n: i for i, n in enumerate(have)}
    missing = [n for n in names if n not in index]
    if missing:
        raise ConversionError(f"joint state lacks joints {missing}")
    return values[np.array([index[n] for n in names], dtype=int)] if names else np.zeros(0)


def vector_to_joint_state(names: Sequence[str], q: ArrayLike, dq: ArrayLike | None = None,
                          stamp: Stamp = None, frame_id: str = "") -> JointState:
    """Named positions (and optional velocities) -> JointState."""
    names = [str(n) for n in names]
    qv = np.asarray(q, dtype=float).ravel()
    if qv.size != len(names):
        raise ConversionError(f"{len(names)} joint names but {qv.size} positions")
    if len(set(names)) != len(names):
        raise ConversionError(f"joint names repeat: {sorted({x for x in names if names.count(x) > 1})}")
    msg = JointState()
    msg.header.stamp = _as_stamp(stamp)
    msg.header.frame_id = frame_id
    msg.name = names
    msg.position = qv.tolist()
    if dq is not None:
        dv = np.asarray(dq, dtype=float).ravel()
        if dv.size != len(names):
            raise ConversionError(f"{len(names)} joint names but {dv.size} velocities")
        msg.velocity = dv.tolist()
    return msg
