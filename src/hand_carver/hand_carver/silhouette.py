"""Silhouette extraction per camera: ``mask``, ``background`` or ``color``, then ROI, morphology and blob filtering.

* ``mask``: the image already is a silhouette (or a gray image to threshold): pixel > ``threshold`` is hand.
  Colour images are converted to gray first.
* ``background``: subtraction against a background learned from the first ``bg_frames`` frames (the hand must be
  absent then) or loaded from an image file.  ``bg_mode="std"`` marks pixels whose difference from the per-pixel
  mean exceeds ``max(bg_k * std, bg_threshold)`` in any channel; ``bg_mode="absdiff"`` uses ``bg_threshold`` alone.
* ``color``: a skin or chroma range ``lower..upper`` (inclusive, per channel) in HSV (OpenCV ranges: H 0-179) or
  YCrCb.  In HSV a lower hue above the upper hue wraps around red.

Clean-up, in this order: pixels outside ``roi`` (x, y, width, height) are cleared; morphological opening with an
elliptical ``open_ksize`` kernel, then closing with ``close_ksize`` (0 = off); connected blobs smaller than
``min_blob_area`` pixels are removed.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from .errors import ConfigError, SilhouetteError, check_config

METHODS = ("mask", "background", "color")
COLOR_SPACES = ("hsv", "ycrcb")
BG_MODES = ("std", "absdiff")


@dataclass(frozen=True)
class SilhouetteConfig:
    """Validated silhouette parameters of one camera."""

    method: str = field(default="mask", metadata={"choices": METHODS})
    """``mask``: the image is a silhouette (gray > ``threshold``); ``background``: subtraction against a learned or
    loaded background; ``color``: a skin or chroma range."""
    threshold: float = 127.0
    """``mask``: a gray value above this is hand. [0, 65535]"""
    bg_frames: int = 10
    """``background``: frames to learn the background from (the hand must be absent). [1, 10000]"""
    bg_file: str = ""
    """``background``: a background image file instead of learning one; empty: learn."""
    bg_mode: str = field(default="std", metadata={"choices": BG_MODES})
    """``std``: hand where ``|x - mean| > max(bg_k * std, bg_threshold)`` in any channel; ``absdiff``: where it
    exceeds ``bg_threshold``."""
    bg_k: float = 3.0
    """``background``, ``std`` mode: multiple of the per-pixel standard deviation. (0, 100]"""
    bg_threshold: float = 25.0
    """``background``: smallest difference from the background that counts as hand. [0, 65535]"""
    color_space: str = field(default="hsv", metadata={"choices": COLOR_SPACES})
    """``color``: ``hsv`` (OpenCV ranges, H 0-179; a lower H above the upper H wraps around red) or ``ycrcb``."""
    lower: tuple[int, int, int] = (0, 40, 60)
    """``color``: inclusive lower bound per channel. [0, 255]"""
    upper: tuple[int, int, int] = (25, 255, 255)
    """``color``: inclusive upper bound per channel. [0, 255]"""
    open_ksize: int = 0
    """px. Elliptical morphological opening kernel (0 = off). [0, 101]"""
    close_ksize: int = 0
    """px. Elliptical morphological closing kernel, after the opening (0 = off). [0, 101]"""
    min_blob_area: int = 0
    """px. 8-connected blobs smaller than this are removed (0 = keep all). [0, 10000000]"""
    roi: tuple[int, ...] = ()
    """px. ``[x, y, width, height]``: pixels outside are cleared; empty: the whole image."""

    def __post_init__(self) -> None:
        f = "silhouette"
        for name in ("lower", "upper"):
            v = tuple(getattr(self, name))
            if len(v) != 3 or any(isinstance(x, bool) or int(x) != x for x in v):
                raise ConfigError(f"{f}.{name}", f"must be 3 integers in 0..255, got {v!r}")
            object.__setattr__(self, name, tuple(int(x) for x in v))
        for name in ("bg_frames", "open_ksize", "close_ksize", "min_blob_area"):
            v = getattr(self, name)
            if isinstance(v, bool) or int(v) != v:
                raise ConfigError(f"{f}.{name}", f"must be an integer, got {v!r}")
            object.__setattr__(self, name, int(v))
        r = tuple(self.roi or ())
        if r and (len(r) != 4 or any(int(x) != x for x in r) or r[0] < 0 or r[1] < 0 or r[2] <= 0 or r[3] <= 0):
            raise ConfigError(f"{f}.roi", f"must be [x, y, width, height] with width, height > 0, got {r!r}")
        object.__setattr__(self, "roi", tuple(int(x) for x in r))
        check_config(self, f"{f}.")
        if self.method == "background" and self.bg_file and not Path(self.bg_file).is_file():
            raise ConfigError(f"{f}.bg_file", f"background image {self.bg_file} does not exist")

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> SilhouetteConfig:
        """Build from a mapping (YAML section); unknown keys are an error, not ignored."""
        known = set(cls.__dataclass_fields__)
        unknown = sorted(set(data) - known)
        if unknown:
            raise ConfigError(f"silhouette.{unknown[0]}", f"unknown key; known keys: {sorted(known)}")
        kw = dict(data)
        for key in ("lower", "upper", "roi"):
            if key in kw:
                kw[key] = tuple(kw[key] or ())
        return cls(**kw)


def _gray(img: NDArray, encoding: str) -> NDArray:
    """Single-channel view of an image: gray as is, rgb8/bgr8 converted with the right channel order."""
    if img.ndim == 2:
        return img
    return cv2.cvtColor(img, cv2.COLOR_RGB2GRAY if encoding == "rgb8" else cv2.COLOR_BGR2GRAY)


class SilhouetteExtractor:
    """Turn one camera's images into bool silhouettes; the ``background`` method learns its model first."""

    def __init__(self, config: SilhouetteConfig, name: str = "cam") -> None:
        self.config = config
        self.name = name
        self._sum: NDArray[np.float64] | None = None
        self._sq: NDArray[np.float64] | None = None
        self._seen = 0
        self._mean: NDArray[np.float32] | None = None
        self._tol: NDArray[np.float32] | None = None
        c = config
        self._open = (cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (c.open_ksize, c.open_ksize))
                      if c.open_ksize else None)
        self._close = (cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (c.close_ksize, c.close_ksize))
                       if c.close_ksize else None)
        if c.method == "background" and c.bg_file:
            bg = cv2.imread(c.bg_file, cv2.IMREAD_UNCHANGED)
            if bg is None:
                raise SilhouetteError(f"{name}: cannot read background image {c.bg_file}")
            self.set_background(bg[..., ::-1] if bg.ndim == 3 else bg, bgr=False)

    @property
    def ready(self) -> bool:
        """False while the background method is still learning."""
        return self.config.method != "background" or self._mean is not None

    def set_background(self, image: NDArray, bgr: bool = False) -> None:
        """Use ``image`` (H, W) or (H, W, 3), RGB order unless ``bgr``, as a fixed background (std = 0)."""
        img = np.asarray(image)
        if img.ndim == 3 and bgr:
            img = img[..., ::-1]
        self._mean = img.astype(np.float32)
        self._tol = np.full(img.shape, self.config.bg_threshold, dtype=np.float32)

    def _learn(self, img: NDArray) -> None:
        x = img.astype(np.float64)
        total, sq = self._sum, self._sq
        if total is None or sq is None:
            total, sq = np.zeros_like(x), np.zeros_like(x)
        elif total.shape != x.shape:
            raise SilhouetteError(f"{self.name}: background frame shape {x.shape} differs from {total.shape}")
        total += x
        sq += x * x
        self._sum, self._sq = total, sq
        self._seen += 1
        if self._seen >= self.config.bg_frames:
            mean = total / self._seen
            std = np.sqrt(np.maximum(sq / self._seen - mean * mean, 0.0))
            c = self.config
            tol = np.maximum(c.bg_k * std, c.bg_threshold) if c.bg_mode == "std" else np.full_like(mean, c.bg_threshold)
            self._mean, self._tol = mean.astype(np.float32), tol.astype(np.float32)
            self._sum = self._sq = None

    def extract(self, image: NDArray, encoding: str) -> NDArray[np.bool_] | None:
        """Silhouette of ``image`` (as decoded from its message, in its channel order); None while learning."""
        c = self.config
        img = np.asarray(image)
        if img.ndim not in (2, 3) or (img.ndim == 3 and img.shape[2] != 3):
            raise SilhouetteError(f"{self.name}: image must be (H, W) or (H, W, 3), got {img.shape}")
        sil: NDArray[np.bool_]
        if c.method == "mask":
            sil = np.asarray(_gray(img, encoding) > c.threshold)
        elif c.method == "background":
            rgb = img[..., ::-1] if (img.ndim == 3 and encoding == "bgr8") else img
            mean, tol = self._mean, self._tol
            if mean is None or tol is None:
                self._learn(rgb)
                return None
            if mean.shape != rgb.shape:
                raise SilhouetteError(f"{self.name}: image shape {rgb.shape} differs from the background "
                                      f"{mean.shape}")
            diff = np.asarray(cv2.absdiff(rgb.astype(np.float32), mean)) > tol
            sil = diff if diff.ndim == 2 else np.asarray(diff.any(axis=2))
        else:
            if img.ndim != 3:
                raise SilhouetteError(f"{self.name}: the color method needs an rgb8/bgr8 image, got {encoding}")
            code = {("hsv", "rgb8"): cv2.COLOR_RGB2HSV, ("hsv", "bgr8"): cv2.COLOR_BGR2HSV,
                    ("ycrcb", "rgb8"): cv2.COLOR_RGB2YCrCb, ("ycrcb", "bgr8"): cv2.COLOR_BGR2YCrCb}.get(
                        (c.color_space, encoding))
            if code is None:
                raise SilhouetteError(f"{self.name}: the color method needs rgb8 or bgr8, got {encoding}")
            conv = cv2.cvtColor(np.ascontiguousarray(img, dtype=np.uint8), code)
            lo, hi = np.array(c.lower, np.uint8), np.array(c.upper, np.uint8)
            if c.color_space == "hsv" and lo[0] > hi[0]:
                a = cv2.inRange(conv, lo, np.array([179, hi[1], hi[2]], np.uint8))
                b = cv2.inRange(conv, np.array([0, lo[1], lo[2]], np.uint8), hi)
                sil = (np.asarray(a) | np.asarray(b)) > 0
            else:
                sil = np.asarray(cv2.inRange(conv, lo, hi)) > 0
        return self.clean(sil)

    def clean(self, sil: NDArray[np.bool_]) -> NDArray[np.bool_]:
        """ROI, opening, closing and minimum blob area applied to a bool mask."""
        c = self.config
        out = sil
        if c.roi:
            x, y, w, h = c.roi
            keep = np.zeros_like(out)
            keep[y:y + h, x:x + w] = out[y:y + h, x:x + w]
            out = keep
        if self._open is None and self._close is None and not c.min_blob_area:
            return np.ascontiguousarray(out)
        u8 = out.astype(np.uint8)
        if self._open is not None:
            u8 = np.asarray(cv2.morphologyEx(u8, cv2.MORPH_OPEN, self._open), dtype=np.uint8)
        if self._close is not None:
            u8 = np.asarray(cv2.morphologyEx(u8, cv2.MORPH_CLOSE, self._close), dtype=np.uint8)
        if c.min_blob_area:
            n, labels, stats, _ = cv2.connectedComponentsWithStats(u8, connectivity=8)
            big = np.zeros(n, dtype=bool)
            big[1:] = stats[1:, cv2.CC_STAT_AREA] >= c.min_blob_area
            return big[labels]
        return u8.astype(bool)
