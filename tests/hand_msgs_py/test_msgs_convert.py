"""numpy <-> message conversions: round trips for every encoding and layout, and every validation error."""

from __future__ import annotations

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Pose, PoseStamped, Transform, TransformStamped
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import CameraInfo, Image, JointState, PointCloud2, PointField

from hand_msgs_py import convert as cv
from hand_msgs_py.camera import Intrinsics
from hand_msgs_py.errors import ConversionError, EncodingError, IntrinsicsError
from hand_msgs_py.transforms import make_transform, rpy_to_matrix

RNG = np.random.default_rng(7)


def _cdr(msg):
    """Serialize and deserialize, as a bag or DDS would."""
    return deserialize_message(serialize_message(msg), type(msg))


# ----------------------------------------------------------------------------------------------- images

def _random_image(encoding: str, h: int = 5, w: int = 7) -> np.ndarray:
    dtype, ch = cv.IMAGE_ENCODINGS[encoding]
    shape = (h, w) if ch == 1 else (h, w, ch)
    return RNG.integers(0, np.iinfo(dtype).max, shape, endpoint=True).astype(dtype)


@pytest.mark.parametrize("encoding", sorted(cv.IMAGE_ENCODINGS))
@pytest.mark.parametrize("pad", [None, 0, 3, 64])
def test_image_round_trip(encoding: str, pad: int | None) -> None:
    img = _random_image(encoding)
    dtype, ch = cv.IMAGE_ENCODINGS[encoding]
    row = img.shape[1] * ch * dtype.itemsize
    step = None if pad is None else row + pad
    msg = cv.numpy_to_image(img, encoding, stamp=1_500_000_123, frame_id="cam3_optical", step=step)
    assert msg.step == (row if step is None else step)
    assert len(msg.data) == msg.step * msg.height
    assert (msg.height, msg.width, msg.encoding, msg.header.frame_id) == (5, 7, encoding, "cam3_optical")
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (1, 500_000_123)
    back = cv.image_to_numpy(_cdr(msg))
    assert back.dtype == dtype and back.shape == img.shape
    np.testing.assert_array_equal(back, img)
    back[0, 0] = 0  # the result owns writable memory
    if pad:
        rows = np.frombuffer(msg.data, np.uint8).reshape(msg.height, msg.step)
        assert not rows[:, row:].any()


def test_image_reads_foreign_padding_and_channel_order() -> None:
    msg = Image(height=2, width=2, encoding="bgr8", step=8)
    msg.data = bytes([1, 2, 3, 4, 5, 6, 0xEE, 0xEE, 7, 8, 9, 10, 11, 12, 0xEE, 0xEE])
    out = cv.image_to_numpy(msg)
    np.testing.assert_array_equal(out, [[[1, 2, 3], [4, 5, 6]], [[7, 8, 9], [10, 11, 12]]])


def test_big_endian_mono16() -> None:
    vals = np.array([[1, 256, 65535], [4660, 0, 2]], dtype=np.uint16)
    msg = Image(height=2, width=3, encoding="mono16", step=8, is_bigendian=1)
    rows = np.zeros((2, 8), np.uint8)
    rows[:, :6] = vals.astype(">u2").view(np.uint8).reshape(2, 6)
    msg.data = rows.tobytes()
    out = cv.image_to_numpy(msg)
    assert out.dtype == np.uint16 and out.dtype.isnative
    np.testing.assert_array_equal(out, vals)


def test_bool_mask_and_single_channel_axis() -> None:
    mask = np.zeros((3, 4), bool)
    mask[1, 2] = True
    out = cv.image_to_numpy(cv.numpy_to_image(mask, "mono8"))
    assert out[1, 2] == 255 and out.sum() == 255
    np.testing.assert_array_equal(cv.image_to_numpy(cv.numpy_to_image(out[:, :, None], "8UC1")), out)


def test_image_errors() -> None:
    with pytest.raises(EncodingError, match="'yuv422'"):
        cv.numpy_to_image(np.zeros((2, 2), np.uint8), "yuv422")
    with pytest.raises(EncodingError, match="32FC1"):
        cv.image_to_numpy(Image(height=1, width=1, encoding="32FC1", step=4, data=bytes(4)))
    with pytest.raises(ConversionError, match=r"has 11 bytes but step\*height = 4\*3 = 12"):
        cv.image_to_numpy(Image(height=3, width=4, encoding="mono8", step=4, data=bytes(11)))
    with pytest.raises(ConversionError, match=r"step 10 is smaller than width\*bytes_per_pixel = 4\*3 = 12"):
        cv.image_to_numpy(Image(height=1, width=4, encoding="rgb8", step=10, data=bytes(10)))
    with pytest.raises(ConversionError, match=r"step 7 is smaller than .* = 8"):
        cv.numpy_to_image(np.zeros((2, 4), np.uint16), "mono16", step=7)
    with pytest.raises(ConversionError, match=r"rgb8 needs an array of shape \(H, W, 3\), got \(2, 2\)"):
        cv.numpy_to_image(np.zeros((2, 2), np.uint8), "rgb8")
    with pytest.raises(ConversionError, match=r"mono8 needs an array of shape \(H, W\), got \(2, 2, 3\)"):
        cv.numpy_to_image(np.zeros((2, 2, 3), np.uint8), "mono8")
    with pytest.raises(ConversionError, match="needs dtype uint16, got uint8"):
        cv.numpy_to_image(np.zeros((2, 2), np.uint8), "mono16")


# ----------------------------------------------------------------------------------------------- clouds

def test_pointcloud_round_trip_with_extra_fields() -> None:
    xyz = RNG.normal(size=(50, 3))
    extra = {"intensity": RNG.random(50).astype(np.float32), "label": RNG.integers(0, 9, 50).astype(np.uint8),
             "weight": RNG.random(50), "ring": RNG.integers(-300, 300, 50).astype(np.int16)}
    msg = _cdr(cv.points_to_pointcloud2(xyz, "world", 42, extra))
    assert (msg.height, msg.width, msg.point_step, msg.row_step) == (1, 50, 12 + 4 + 1 + 8 + 2, 27 * 50)
    assert [f.name for f in msg.fields] == ["x", "y", "z", "intensity", "label", "weight", "ring"]
    assert msg.is_dense and cv.stamp_to_ns(msg.header.stamp) == 42
    np.testing.assert_array_equal(cv.pointcloud2_to_xyz(msg), xyz.astype(np.float32))
    fields = cv.pointcloud2_to_fields(msg)
    for name, values in extra.items():
        assert fields[name].dtype == values.dtype
        np.testing.assert_array_equal(fields[name], values)
    assert cv.pointcloud2_to_xyz(cv.points_to_pointcloud2(np.zeros((0, 3)), "world")).shape == (0, 3)


def _padded_cloud(bigendian: bool) -> tuple[PointCloud2, np.ndarray, np.ndarray]:
    """A 2x3 organized cloud: x,y,z float32 at 0/4/8, 4 pad bytes, rgb uint8[3] at 16, point_step 20, row pad 8."""
    h, w, ps, rs = 2, 3, 20, 3 * 20 + 8
    xyz = RNG.normal(size=(h * w, 3)).astype(np.float32)
    rgb = RNG.integers(0, 256, (h * w, 3)).astype(np.uint8)
    buf = np.full((h, rs), 0xAB, np.uint8)
    fdt = ">f4" if bigendian else "<f4"
    for k in range(h * w):
        r, c = divmod(k, w)
        buf[r, c * ps: c * ps + 12] = xyz[k].astype(fdt).view(np.uint8)
        buf[r, c * ps + 16: c * ps + 19] = rgb[k]
    msg = PointCloud2(height=h, width=w, point_step=ps, row_step=rs, is_bigendian=bigendian)
    msg.fields = [PointField(name=n, offset=4 * i, datatype=PointField.FLOAT32, count=1) for i, n in enumerate("xyz")]
    msg.fields.append(PointField(name="rgb", offset=16, datatype=PointField.UINT8, count=3))
    msg.data = buf.tobytes()
    return msg, xyz, rgb


@pytest.mark.parametrize("bigendian", [False, True])
def test_pointcloud_honours_steps_padding_and_endianness(bigendian: bool) -> None:
    msg, xyz, rgb = _padded_cloud(bigendian)
    np.testing.assert_array_equal(cv.pointcloud2_to_xyz(msg), xyz)
    fields = cv.pointcloud2_to_fields(msg)
    assert fields["x"].dtype.isnative
    np.testing.assert_array_equal(fields["rgb"], rgb)


def test_pointcloud_errors() -> None:
    msg, _, _ = _padded_cloud(False)
    short = PointCloud2(height=msg.height, width=msg.width, point_step=msg.point_step, row_step=msg.row_step,
                        fields=msg.fields, data=bytes(msg.data)[:-1])
    with pytest.raises(ConversionError, match=r"135 bytes but row_step\*height = 68\*2 = 136"):
        cv.pointcloud2_to_xyz(short)
    narrow = PointCloud2(height=2, width=3, point_step=20, row_step=50, fields=msg.fields, data=bytes(100))
    with pytest.raises(ConversionError, match=r"row_step 50 is smaller than width\*point_step = 3\*20 = 60"):
        cv.pointcloud2_to_xyz(narrow)
    over = PointCloud2(height=1, width=1, point_step=8, row_step=8, data=bytes(8),
                       fields=[PointField(name="x", offset=0, datatype=PointField.FLOAT64, count=2)])
    with pytest.raises(ConversionError, match="overruns point_step 8"):
        cv.pointcloud2_to_fields(over)
    bad = PointCloud2(height=1, width=1, point_step=4, row_step=4, data=bytes(4),
                      fields=[PointField(name="x", offset=0, datatype=99, count=1)])
    with pytest.raises(ConversionError, match="unknown PointField datatype 99"):
        cv.pointcloud2_to_fields(bad)
    only_x = cv.points_to_pointcloud2(np.zeros((2, 3)), "world")
    only_x.fields = only_x.fields[:1]
    with pytest.raises(ConversionError, match=r"lacks field\(s\) \['y', 'z'\]"):
        cv.pointcloud2_to_xyz(only_x)
    with pytest.raises(ConversionError, match=r"shape \(N, 3\), got \(4, 2\)"):
        cv.points_to_pointcloud2(np.zeros((4, 2)), "world")
    with pytest.raises(ConversionError, match=r"'i' must have shape \(4,\), got \(3,\)"):
        cv.points_to_pointcloud2(np.zeros((4, 3)), "world", extra_fields={"i": np.zeros(3)})
    with pytest.raises(ConversionError, match="duplicates"):
        cv.points_to_pointcloud2(np.zeros((4, 3)), "world", extra_fields={"x": np.zeros(4)})
    with pytest.raises(ConversionError, match="not a PointField type"):
        cv.points_to_pointcloud2(np.zeros((4, 3)), "world", extra_fields={"b": np.zeros(4, bool)})


def test_voxels_round_trip() -> None:
    centres = RNG.uniform(-0.2, 0.2, (30, 3))
    msg = _cdr(cv.voxels_to_pointcloud2(centres, 0.005, "world", 99))
    assert [f.name for f in msg.fields] == ["x", "y", "z", cv.VOXEL_SIZE_FIELD]
    c, s = cv.pointcloud2_to_voxels(msg)
    np.testing.assert_array_equal(c, centres.astype(np.float32))
    np.testing.assert_array_equal(s, np.full(30, 0.005, np.float32))
    sizes = np.where(np.arange(30) % 2 == 0, 0.004, 0.008)
    _, s2 = cv.pointcloud2_to_voxels(cv.voxels_to_pointcloud2(centres, sizes, "world"))
    np.testing.assert_array_equal(s2, sizes.astype(np.float32))
    with pytest.raises(ConversionError, match="no 'size' field"):
        cv.pointcloud2_to_voxels(cv.points_to_pointcloud2(centres, "world"))
    with pytest.raises(ConversionError, match="finite and > 0"):
        cv.voxels_to_pointcloud2(centres, 0.0, "world")
    with pytest.raises(ConversionError, match=r"shape \(30,\), got \(29,\)"):
        cv.voxels_to_pointcloud2(centres, np.ones(29), "world")


# ----------------------------------------------------------------------------------------------- camera info

def test_camera_info_round_trip() -> None:
    k = np.array([[610.0, 0.0, 321.5], [0.0, 612.0, 238.0], [0.0, 0.0, 1.0]])
    intr = Intrinsics(640, 480, k, np.array([0.1, -0.05, 0.001, 0.002, 0.01]))
    msg = _cdr(cv.intrinsics_to_camera_info(intr, "cam2_optical", 7))
    assert msg.distortion_model == "plumb_bob" and msg.header.frame_id == "cam2_optical"
    np.testing.assert_array_equal(np.asarray(msg.p).reshape(3, 4)[:, :3], k)
    back = cv.camera_info_to_intrinsics(msg)
    assert (back.width, back.height) == (640, 480)
    np.testing.assert_array_equal(back.K, intr.K)
    np.testing.assert_array_equal(back.D, intr.D)
    bare = CameraInfo(width=640, height=480, k=k.ravel())
    np.testing.assert_array_equal(cv.camera_info_to_intrinsics(bare).D, np.zeros(5))


def test_camera_info_errors() -> None:
    good = cv.intrinsics_to_camera_info(Intrinsics.from_fov(640, 480, 1.0), "cam0_optical")

    def variant(**kw: object) -> CameraInfo:
        m = _cdr(good)
        for key, val in kw.items():
            setattr(m, key, val)
        return m

    k = np.asarray(good.k).copy()
    k[0] = np.nan
    with pytest.raises(IntrinsicsError, match="9 finite numbers"):
        cv.camera_info_to_intrinsics(variant(k=k))
    with pytest.raises(IntrinsicsError, match="positive, got 0x480"):
        cv.camera_info_to_intrinsics(variant(width=0))
    with pytest.raises(IntrinsicsError, match="unsupported distortion model 'equidistant'"):
        cv.camera_info_to_intrinsics(variant(distortion_model="equidistant", d=[0.1, 0.0, 0.0, 0.0]))
    with pytest.raises(IntrinsicsError, match="unsupported distortion model 'rational_polynomial'"):
        cv.camera_info_to_intrinsics(variant(distortion_model="rational_polynomial", d=[0.0] * 8))
    with pytest.raises(IntrinsicsError, match="5 distortion coefficients, got 4"):
        cv.camera_info_to_intrinsics(variant(d=[0.0] * 4))
    k2 = np.asarray(good.k).copy()
    k2[8] = 2.0
    with pytest.raises(IntrinsicsError, match="not a pinhole camera matrix"):
        cv.camera_info_to_intrinsics(variant(k=k2))
    k3 = np.asarray(good.k).copy()
    k3[0] = -5.0
    with pytest.raises(IntrinsicsError, match="focal lengths must be positive"):
        cv.camera_info_to_intrinsics(variant(k=k3))
    with pytest.raises(IntrinsicsError, match="binned"):
        cv.camera_info_to_intrinsics(variant(binning_x=2))


# ----------------------------------------------------------------------------------------------- poses

def _random_rigid() -> np.ndarray:
    return make_transform(rpy_to_matrix(RNG.uniform(-3, 3, 3)), RNG.normal(size=3))


def test_transform_and_pose_round_trips() -> None:
    for _ in range(20):
        t = _random_rigid()
        ts = _cdr(cv.matrix_to_transform_stamped(t, "world", "cam1_optical", 5))
        assert (ts.header.frame_id, ts.child_frame_id, cv.stamp_to_ns(ts.header.stamp)) == ("world", "cam1_optical", 5)
        np.testing.assert_allclose(cv.transform_to_matrix(ts), t, atol=1e-12)
        np.testing.assert_allclose(cv.transform_to_matrix(ts.transform), t, atol=1e-12)
        ps = _cdr(cv.matrix_to_pose_stamped(t, "world", 6))
        assert ps.header.frame_id == "world"
        np.testing.assert_allclose(cv.pose_to_matrix(ps), t, atol=1e-12)
        np.testing.assert_allclose(cv.pose_to_matrix(ps.pose), t, atol=1e-12)


def test_known_quaternion() -> None:
    tr = Transform()
    tr.translation.x, tr.translation.y, tr.translation.z = 1.0, 2.0, 3.0
    tr.rotation.z, tr.rotation.w = np.sin(np.pi / 4), np.cos(np.pi / 4)  # +90 deg about z
    t = cv.transform_to_matrix(tr)
    np.testing.assert_allclose(t @ [1.0, 0.0, 0.0, 1.0], [1.0, 3.0, 3.0, 1.0], atol=1e-12)


def test_pose_errors() -> None:
    zero = TransformStamped()
    zero.transform.rotation.w = 0.0
    with pytest.raises(ConversionError, match="not a unit quaternion"):
        cv.transform_to_matrix(zero)
    p = Pose()
    p.orientation.w = 2.0
    with pytest.raises(ConversionError, match=r"not a unit quaternion \(norm 2.0\)"):
        cv.pose_to_matrix(PoseStamped(pose=p))
    p.orientation.w, p.position.x = 1.0, float("inf")
    with pytest.raises(ConversionError, match="position is not finite"):
        cv.pose_to_matrix(p)
    shear = np.eye(4)
    shear[0, 1] = 0.3
    with pytest.raises(ConversionError, match="not a proper rotation"):
        cv.matrix_to_transform_stamped(shear, "world", "x")
    mirror = np.diag([1.0, 1.0, -1.0, 1.0])
    with pytest.raises(ConversionError, match="det = -1"):
        cv.matrix_to_pose_stamped(mirror, "world")
    with pytest.raises(ConversionError, match=r"4x4 matrix, got shape \(3, 3\)"):
        cv.matrix_to_pose_stamped(np.eye(3), "world")


# ----------------------------------------------------------------------------------------------- joints, stamps

def test_joint_state_round_trip() -> None:
    names = ["index_mcp_flex", "index_pip", "thumb_ip"]
    msg = _cdr(cv.vector_to_joint_state(names, [0.1, 0.2, 0.3], [1.0, 2.0, 3.0], stamp=11))
    assert cv.joint_state_to_dict(msg) == {"index_mcp_flex": (0.1, 1.0), "index_pip": (0.2, 2.0),
                                           "thumb_ip": (0.3, 3.0)}
    np.testing.assert_array_equal(cv.joint_state_to_vector(msg, ["thumb_ip", "index_mcp_flex"]), [0.3, 0.1])
    np.testing.assert_array_equal(cv.joint_state_to_vector(msg, ["index_pip"], field="velocity"), [2.0])
    no_vel = cv.vector_to_joint_state(names, [0.1, 0.2, 0.3])
    pos, vel = cv.joint_state_to_dict(no_vel)["index_pip"]
    assert pos == 0.2 and np.isnan(vel)


def test_joint_state_errors() -> None:
    msg = cv.vector_to_joint_state(["a", "b"], [1.0, 2.0])
    with pytest.raises(ConversionError, match=r"lacks joints \['c', 'd'\]"):
        cv.joint_state_to_vector(msg, ["a", "c", "d"])
    with pytest.raises(ConversionError, match="no velocity values"):
        cv.joint_state_to_vector(msg, ["a"], field="velocity")
    with pytest.raises(ConversionError, match="2 names but 3 position values"):
        cv.joint_state_to_dict(JointState(name=["a", "b"], position=[1.0, 2.0, 3.0]))
    with pytest.raises(ConversionError, match=r"repeat: \['a'\]"):
        cv.joint_state_to_dict(JointState(name=["a", "a"], position=[1.0, 2.0]))
    with pytest.raises(ConversionError, match="3 joint names but 2 positions"):
        cv.vector_to_joint_state(["a", "b", "c"], [1.0, 2.0])
    with pytest.raises(ConversionError, match="2 joint names but 1 velocities"):
        cv.vector_to_joint_state(["a", "b"], [1.0, 2.0], dq=[0.0])
    with pytest.raises(ConversionError, match="field must be"):
        cv.joint_state_to_vector(msg, ["a"], field="torque")


def test_stamps() -> None:
    for ns in (0, 1, 999_999_999, 1_000_000_000, 1_734_000_000_123_456_789):
        assert cv.stamp_to_ns(cv.ns_to_stamp(ns)) == ns
    assert cv.ns_to_stamp(2_500_000_001) == Time(sec=2, nanosec=500_000_001)
    with pytest.raises(ConversionError, match="outside"):
        cv.ns_to_stamp(-1)
    with pytest.raises(ConversionError, match="stamp must be"):
        cv.numpy_to_image(np.zeros((1, 1), np.uint8), "mono8", stamp=1.5)  # type: ignore[arg-type]
