"""The ROS-free core: every bad-input case gives a specific counted reason; good sets carve."""

from __future__ import annotations

import copy

import numpy as np
import pytest
from carver_testutil import N_CAM, PARAMS, image_msgs, info_msgs, pose_msgs, silhouettes, small_rig

from hand_carver.config import CarverConfig
from hand_carver.core import CarverCore, decode_image
from hand_carver.errors import ConfigError, FrameError
from hand_carver.octree import carve
from hand_msgs_py.convert import numpy_to_image


@pytest.fixture()
def core():
    cams = small_rig()
    c = CarverCore(CarverConfig.from_flat(PARAMS))
    for i, (info, pose) in enumerate(zip(info_msgs(cams), pose_msgs(cams))):
        c.set_camera_info(i, info)
        c.set_pose(i, pose)
    return c, cams


def _reason(fn) -> str:
    with pytest.raises(FrameError) as ei:
        fn()
    return ei.value.reason


def test_good_set_carves_like_the_core(core):
    c, cams = core
    res = c.process(123, image_msgs(cams, 123))
    ref = carve(silhouettes(cams), cams, c.config.carve)
    assert len(res.carve.centres) == len(ref.centres) > 100
    assert res.stamp_ns == 123 and set(res.stage_ms) == {"decode_ms", "silhouette_ms", "carve_ms"}


def test_image_size_differs_from_camera_info(core):
    c, cams = core
    imgs = image_msgs(cams, 1)
    imgs[2] = numpy_to_image(np.zeros((60, 80), np.uint8), "mono8", 1)
    assert _reason(lambda: c.process(1, imgs)) == "size_mismatch"


def test_step_inconsistent_with_data(core):
    c, cams = core
    imgs = image_msgs(cams, 1)
    bad = copy.deepcopy(imgs[1])
    bad.step = bad.step + 4                      # step * height != len(data)
    imgs[1] = bad
    assert _reason(lambda: c.process(1, imgs)) == "bad_step"
    short = copy.deepcopy(imgs[0])
    short.step = short.width - 1                 # step < width * bytes per pixel
    imgs[1] = short
    assert _reason(lambda: c.process(1, imgs)) == "bad_step"


def test_unknown_encoding(core):
    c, cams = core
    imgs = image_msgs(cams, 1)
    imgs[0].encoding = "yuv422_weird"
    assert _reason(lambda: c.process(1, imgs)) == "bad_encoding"


def test_non_finite_k_is_reported_and_blocks_the_camera(core):
    c, cams = core
    info = info_msgs(cams)[3]
    k = list(info.k)
    k[0] = float("nan")
    info.k = k
    assert _reason(lambda: c.set_camera_info(3, info)) == "bad_camera_info"
    assert _reason(lambda: c.process(1, image_msgs(cams, 1))) == "bad_camera_info"
    c.set_camera_info(3, info_msgs(cams)[3])     # a good CameraInfo heals it
    assert len(c.process(2, image_msgs(cams, 2)).carve.centres) > 0


def test_camera_that_never_sends_its_pose():
    cams = small_rig()
    c = CarverCore(CarverConfig.from_flat(PARAMS))
    for i, (info, pose) in enumerate(zip(info_msgs(cams), pose_msgs(cams))):
        c.set_camera_info(i, info)
        if i != 2:
            c.set_pose(i, pose)
    with pytest.raises(FrameError, match="cam2: no pose") as ei:
        c.process(1, image_msgs(cams, 1))
    assert ei.value.reason == "no_pose"


def test_pose_in_wrong_frame(core):
    c, cams = core
    pose = pose_msgs(cams)[0]
    pose.header.frame_id = "map"
    assert _reason(lambda: c.set_pose(0, pose)) == "bad_pose"


def test_empty_and_full_silhouettes(core):
    c, cams = core
    imgs = image_msgs(cams, 1)
    imgs[1] = numpy_to_image(np.zeros((120, 160), np.uint8), "mono8", 1)
    assert _reason(lambda: c.process(1, imgs)) == "empty_silhouette"
    imgs[1] = numpy_to_image(np.full((120, 160), 255, np.uint8), "mono8", 1)
    assert _reason(lambda: c.process(1, imgs)) == "full_silhouette"


def test_decode_image_honours_row_padding():
    img = (np.arange(12 * 10) % 256).astype(np.uint8).reshape(12, 10)
    msg = numpy_to_image(img, "mono8", 0, "", step=16)
    assert np.array_equal(decode_image(msg, None, 0), img)


def test_flat_config_validation(tmp_path):
    with pytest.raises(ConfigError, match="leaf_siz"):
        CarverConfig.from_flat({"leaf_siz": 0.1})
    with pytest.raises(ConfigError, match=r"silhouette\.methods"):
        CarverConfig.from_flat({"num_cameras": 3, "silhouette.methods": ["mask", "color"]})
    cfg_file = tmp_path / "carver.yaml"
    cfg_file.write_text("silhouettes:\n  cam1: {method: color, color_space: ycrcb}\n")
    cfg = CarverConfig.from_flat({"num_cameras": 2, "config_file": str(cfg_file)})
    assert [s.method for s in cfg.silhouettes] == ["mask", "color"]
    assert cfg.silhouettes[1].color_space == "ycrcb"
    cfg_file.write_text("silhouettes:\n  cam5: {method: color}\n")
    with pytest.raises(ConfigError, match="cam5"):
        CarverConfig.from_flat({"num_cameras": 2, "config_file": str(cfg_file)})
    with pytest.raises(ConfigError, match="image_qos"):
        CarverConfig.from_flat({"image_qos": "fast"})


def test_sets_that_beat_their_camera_info_are_held_then_carved_or_expired():
    cams = small_rig()
    c = CarverCore(CarverConfig.from_flat({**PARAMS, "sync.timeout": 0.5}))
    for i, pose in enumerate(pose_msgs(cams)):
        c.set_pose(i, pose)
    assert c.submit(1, image_msgs(cams, 1), now=0.0) == []          # no CameraInfo yet: held
    for i, info in enumerate(info_msgs(cams)[:-1]):
        c.set_camera_info(i, info)
    assert c.retry(0.1) == []
    c.set_camera_info(N_CAM - 1, info_msgs(cams)[-1])
    out = c.retry(0.2)
    assert [s for s, _ in out] == [1] and len(out[0][1].carve.centres) > 100
    c2 = CarverCore(CarverConfig.from_flat({**PARAMS, "sync.timeout": 0.5}))
    assert c2.submit(7, image_msgs(cams, 7), now=0.0) == []
    assert c2.expire(0.3) == []
    (stamp, err), = c2.expire(0.6)
    assert stamp == 7 and isinstance(err, FrameError) and err.reason == "no_camera_info"
    assert c2.drops["no_camera_info"] == 1


def test_shipped_params_file_is_valid(repo_root):
    import yaml

    from hand_carver.config import flatten_params

    data = yaml.safe_load((repo_root / "src/hand_carver/config/carver.yaml").read_text())
    flat = flatten_params(data)
    assert flat["sync.mode"] == "exact" and flat["silhouette.method"] == "mask"
    cfg = CarverConfig.from_flat(flat)
    assert cfg.carve.leaf_size == 0.002 and cfg.num_cameras == 8
    assert flatten_params({"sync": {"slop": 0.01}}) == {"sync.slop": 0.01}


def test_background_method_learns_then_carves():
    cams = small_rig()
    c = CarverCore(CarverConfig.from_flat({**PARAMS, "silhouette.method": "background", "silhouette.bg_frames": 2,
                                           "silhouette.bg_mode": "absdiff", "silhouette.bg_threshold": 50.0}))
    for i, (info, pose) in enumerate(zip(info_msgs(cams), pose_msgs(cams))):
        c.set_camera_info(i, info)
        c.set_pose(i, pose)
    blank = [numpy_to_image(np.full((120, 160), 30, np.uint8), "mono8", 1) for _ in cams]
    for stamp in (1, 2):
        (_, out), = c.submit(stamp, blank, now=0.0)
        assert isinstance(out, FrameError) and out.reason == "background_learning"
    imgs = image_msgs(cams, 3)
    (_, res), = c.submit(3, imgs, now=0.0)
    ref = carve(silhouettes(cams), cams, c.config.carve)
    assert len(res.carve.centres) == len(ref.centres)
    assert c.drops["background_learning"] == 2
