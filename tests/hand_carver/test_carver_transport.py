"""Compressed camera frames (hand_carver.transport): lossless PNG and run-length codes, refused when malformed."""

from __future__ import annotations

import numpy as np
import pytest
from sensor_msgs.msg import CompressedImage

from hand_carver.core import CarverCore, decode_image
from hand_carver.errors import FrameError
from hand_carver.transport import PNG_FORMAT, RLE_FORMAT, decode_frame, decode_rle, encode_frame, encode_rle


def _mask(seed: int = 0, h: int = 48, w: int = 64) -> np.ndarray:
    rng = np.random.default_rng(seed)
    img = np.zeros((h, w), np.uint8)
    for _ in range(4):
        y, x = rng.integers(0, h - 8), rng.integers(0, w - 8)
        img[y:y + 8, x:x + int(rng.integers(2, 8))] = 255
    img[0, 0] = 7                                            # not only 0/255: the codes are lossless for mono8
    return img


def _msg(fmt: str, data: bytes) -> CompressedImage:
    m = CompressedImage()
    m.format, m.data = fmt, data
    return m


@pytest.mark.parametrize("fmt", ["png", "rle"])
def test_codes_are_lossless_and_small(fmt: str) -> None:
    img = _mask()
    form, data = encode_frame(img, fmt)
    assert form == {"png": PNG_FORMAT, "rle": RLE_FORMAT}[fmt]
    assert len(data) < img.nbytes / 4
    np.testing.assert_array_equal(decode_frame(_msg(form, data), 0), img)
    big = np.zeros((480, 640), np.uint8)
    big[100:300, 200:260] = 255
    assert len(encode_frame(big, fmt)[1]) < 3000                  # a silhouette: kilobytes, not 300 kB
    np.testing.assert_array_equal(decode_frame(_msg(*encode_frame(big, fmt)), 0), big)
    np.testing.assert_array_equal(decode_frame(_msg(*encode_frame(big > 0, fmt)), 0), big)   # bool -> 0/255


def test_malformed_frames_are_frame_errors() -> None:
    code = encode_rle(_mask())
    for bad in (code[:10], b"XRLE" + code[4:], code[:-1], code[:16] + bytes(len(code) - 16)):
        with pytest.raises(FrameError) as e:
            decode_frame(_msg(RLE_FORMAT, bad), 3)
        assert e.value.reason == "bad_compressed" and "cam3" in str(e.value)
    with pytest.raises(FrameError, match=r"bad_compressed|PNG"):
        decode_frame(_msg(PNG_FORMAT, b"\x89PNG garbage"), 0)
    with pytest.raises(FrameError) as e:
        decode_frame(_msg("rgb8; jpeg compressed bgr8", b"x"), 1)
    assert e.value.reason == "bad_encoding"
    with pytest.raises(ValueError):
        decode_rle(b"")
    with pytest.raises(ValueError):
        encode_frame(np.zeros((4, 4, 3), np.uint8))


def test_core_checks_the_decoded_size_against_the_camera() -> None:
    from carver_testutil import small_rig

    cam = small_rig()[0]
    img = np.zeros((cam.intrinsics.height, cam.intrinsics.width), np.uint8)
    assert decode_image(_msg(*encode_frame(img, "rle")), cam.intrinsics, 0).shape == img.shape
    with pytest.raises(FrameError) as e:
        decode_image(_msg(*encode_frame(img[:-1], "rle")), cam.intrinsics, 0)
    assert e.value.reason == "size_mismatch"
    assert "bad_compressed" in CarverCore.__init__.__globals__["DROP_REASONS"]
