"""Silhouette extractors: mask, background (learned and from file), colour, clean-up, config validation."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from hand_carver.errors import ConfigError, SilhouetteError
from hand_carver.silhouette import SilhouetteConfig, SilhouetteExtractor


def _disc(h=60, w=80, c=(40, 30), r=12):
    yy, xx = np.mgrid[:h, :w]
    return (xx - c[0]) ** 2 + (yy - c[1]) ** 2 <= r * r


def test_mask_threshold_gray_and_colour():
    disc = _disc()
    img = (disc * 200).astype(np.uint8)
    ex = SilhouetteExtractor(SilhouetteConfig(method="mask", threshold=100))
    assert np.array_equal(ex.extract(img, "mono8"), disc)
    rgb = np.repeat(img[..., None], 3, axis=2)
    assert np.array_equal(ex.extract(rgb, "rgb8"), disc)


def test_background_learned_from_first_frames():
    rng = np.random.default_rng(1)
    bg = rng.integers(40, 200, size=(60, 80, 3)).astype(np.uint8)
    ex = SilhouetteExtractor(SilhouetteConfig(method="background", bg_frames=4, bg_k=3.0, bg_threshold=20.0))
    for _ in range(4):
        noisy = np.clip(bg.astype(int) + rng.integers(-3, 4, size=bg.shape), 0, 255).astype(np.uint8)
        assert ex.extract(noisy, "rgb8") is None
    assert ex.ready
    frame = bg.copy()
    disc = _disc()
    frame[disc] = (bg[disc].astype(int) + 80) % 256
    assert np.array_equal(ex.extract(frame, "rgb8"), disc)
    # The same frame as bgr8 is understood in its own channel order.
    assert np.array_equal(ex.extract(frame[..., ::-1].copy(), "bgr8"), disc)


def test_background_from_file(tmp_path):
    bg = np.full((60, 80), 50, np.uint8)
    path = tmp_path / "bg.png"
    cv2.imwrite(str(path), bg)
    ex = SilhouetteExtractor(SilhouetteConfig(method="background", bg_file=str(path), bg_mode="absdiff",
                                              bg_threshold=30))
    assert ex.ready
    frame = bg.copy()
    frame[_disc()] = 200
    assert np.array_equal(ex.extract(frame, "mono8"), _disc())


def test_color_range_hsv_with_hue_wrap_and_ycrcb():
    img = np.zeros((60, 80, 3), np.uint8)
    img[:] = (0, 0, 255)                                  # blue background (rgb)
    disc = _disc()
    img[disc] = (220, 30, 40)                             # red: hue near 0/179
    hsv = SilhouetteExtractor(SilhouetteConfig(method="color", color_space="hsv", lower=(170, 100, 100),
                                               upper=(10, 255, 255)))
    assert np.array_equal(hsv.extract(img, "rgb8"), disc)
    ycc = SilhouetteExtractor(SilhouetteConfig(method="color", color_space="ycrcb", lower=(0, 170, 0),
                                               upper=(255, 255, 140)))
    assert np.array_equal(ycc.extract(img, "rgb8"), disc)
    with pytest.raises(SilhouetteError, match="rgb8"):
        hsv.extract(img[..., 0], "mono8")


def test_cleanup_roi_morphology_and_blobs():
    disc = _disc(r=15)
    noisy = disc.copy()
    noisy[5, 5] = noisy[50, 70] = True                    # speckle
    noisy[30, 40] = False                                 # a hole
    ex = SilhouetteExtractor(SilhouetteConfig(method="mask", threshold=0, open_ksize=3, close_ksize=3,
                                              min_blob_area=20))
    out = ex.extract(noisy.astype(np.uint8) * 255, "mono8")
    assert not out[5, 5] and not out[50, 70] and out[30, 40]
    assert abs(int(out.sum()) - int(disc.sum())) < 0.05 * disc.sum()
    roi = SilhouetteExtractor(SilhouetteConfig(method="mask", roi=(0, 0, 40, 60)))
    assert not roi.extract(disc.astype(np.uint8) * 255, "mono8")[:, 40:].any()


def test_config_validation():
    with pytest.raises(ConfigError, match="method"):
        SilhouetteConfig(method="magic")
    with pytest.raises(ConfigError, match="roi"):
        SilhouetteConfig(roi=(0, 0, -1, 5))
    with pytest.raises(ConfigError, match="lower"):
        SilhouetteConfig(lower=(0, 0, 300))
    with pytest.raises(ConfigError, match="bg_file"):
        SilhouetteConfig(method="background", bg_file="/nonexistent/bg.png")
    with pytest.raises(ConfigError, match="unknown key"):
        SilhouetteConfig.from_dict({"methd": "mask"})
