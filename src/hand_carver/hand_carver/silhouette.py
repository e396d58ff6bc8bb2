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

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import cv2
import numpy as np
from numpy.typing import NDArray

from .errors import ConfigError, SilhouetteError

METHODS = ("mask", "background", "color")
COLOR_SPACES = ("hsv", "ycrcb")
BG_MODES = ("std", "absdiff")


@dataclass(frozen=True)
class SilhouetteConfig:
    """Validated silhouette parameters of one camera."""

    method: str = "mask"
    threshold: float = 127.0
    bg_frames: int = 10
    bg_file: str = ""
    bg_mode: str = "std"
    bg_k: float = 3.0
    bg_threshold: float = 25.0
    color_space: str = "hsv"
    lower: tuple[int, int, int] = (0, 40, 60)
    upper: tuple[int, int, int] = (25, 255, 255)
    open_ksize: int = 0
    close_ksize: int = 0
    min_blob_area: int = 0
    roi: tuple[int, int, int, int] | None = None

    def __post_init__(self) -> None:
        f = "silhouette"
        if self.method not in METHODS:
            raise ConfigError(f"{f}.method", f"must be one of {METHODS}, got {self.method!r}")
        if not math.isfinite(self.threshold):
            raise ConfigError(f"{f}.threshold", f"must be finite, got {self.threshold!r}")
        if int(self.bg_frames) != self.bg_frames or self.bg_frames < 1:
            raise ConfigError(f"{f}.bg_frames", f"must be an integer >= 1, got {self.bg_frames!r}")
        if self.bg_mode not in BG_MODES:
            raise ConfigError(f"{f}.bg_mode", f"must be one of {BG_MODES}, got {self.bg_mode!r}")
        if not (math.isfinite(self.bg_k) and self.bg_k > 0):
            raise ConfigError(f"{f}.bg_k", f"must be > 0, got {self.bg_k!r}")
        if not (math.isfinite(self.bg_threshold) and self.bg_threshold >= 0):
            raise ConfigError(f"{f}.bg_threshold", f"must be >= 0, got {self.bg_threshold!r}")
        if self.color_space not in COLOR_SPACES:
            raise ConfigError(f"{f}.color_space", f"must be one of {COLOR_SPACES}, got {self.color_space!r}")
        for name in ("lower", "upper"):
            v = tuple(getattr(self, name))
            if len(v) != 3 or any(int(x) != x or not 0 <= x <= 255 for x in v):
                raise ConfigError(f"{f}.{name}", f"must be 3 integers in 0..255, got {v!r}")
            object.__setattr__(self, name, tuple(int(x) for x in v))
        for name in ("open_ksize", "close_ksize", "min_blob_area"):
            v = getattr(self, name)
            if int(v) != v or v < 0:
                raise ConfigError(f"{f}.{name}", f"must be a non-negative integer, got {v!r}")
            object.__setattr__(self, name, int(v))
        if self.roi is not None and len(self.roi) == 0:
            object.__setattr__(self, "roi", None)
        if self.roi is not None:
            r = tuple(self.roi)
            if len(r) != 4 or any(int(x) != x for x in r) or r[0] < 0 or r[1] < 0 or r[2] <= 0 or r[3] <= 0:
                raise ConfigError(f"{f}.roi", f"must be [x, y, width, height] with width, height > 0, got {r!r}")
            object.__setattr__(self, "roi", tuple(int(x) for x in r))
        if self.method == "background" and self.bg_file and not Path(self.bg_file).is_file():
            raise ConfigError(f"{f}.bg_file", f"background image {self.bg_file} does not exist")
        object.__setattr__(self, "bg_frames", int(self.bg_frames))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "SilhouetteConfig":
        """Build from a mapping (YAML section); unknown keys are an error, not ignored."""
        known = set(cls.__dataclass_fields__)
        unknown = sorted(set(data) - known)
        if unknown:
            raise ConfigError(f"silhouette.{unknown[0]}", f"unknown key; known keys: {sorted(known)}")
        kw = dict(data)
        for key in ("lower", "upper", "roi"):
            if key in kw and kw[key] is not None:
                kw[key] = tuple(kw[key])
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
        if self._sum is None:
            self._sum = np.zeros_like(x)
            self._sq = np.zeros_like(x)
        elif self._sum.shape != x.shape:
            raise SilhouetteError(f"{self.name}: background frame shape {x.shape} differs from {self._sum.shape}")
        self._sum += x
        self._sq += x * x
        self._seen += 1
        if self._seen >= self.config.bg_frames:
            mean = self._sum / self._seen
            std = np.sqrt(np.maximum(self._sq / self._seen - mean * mean, 0.0))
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
        if c.method == "mask":
            sil = _gray(img, encoding) > c.threshold
        elif c.method == "background":
            rgb = img[..., ::-1] if (img.ndim == 3 and encoding == "bgr8") else img
            if self._mean is None:
                self._learn(rgb)
                return None
            if self._mean.shape != rgb.shape:
                raise SilhouetteError(f"{self.name}: image shape {rgb.shape} differs from the background "
                                      f"{self._mean.shape}")
            diff = cv2.absdiff(rgb.astype(np.float32), self._mean) > self._tol
            sil = diff if diff.ndim == 2 else diff.any(axis=2)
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
                sil = (a | b) > 0
            else:
                sil = cv2.inRange(conv, lo, hi) > 0
        return self.clean(sil)

    def clean(self, sil: NDArray[np.bool_]) -> NDArray[np.bool_]:
        """ROI, opening, closing and minimum blob area applied to a bool mask."""
        c = self.config
        out = sil
        if c.roi is not None:
            x, y, w, h = c.roi
            keep = np.zeros_like(out)
            keep[y:y + h, x:x + w] = out[y:y + h, x:x + w]
            out = keep
        if self._open is None and self._close is None and not c.min_blob_area:
            return np.ascontiguousarray(out)
        u8 = out.astype(np.uint8)
        if self._open is not None:
            u8 = cv2.morphologyEx(u8, cv2.MORPH_OPEN, self._open)
        if self._close is not None:
            u8 = cv2.morphologyEx(u8, cv2.MORPH_CLOSE, self._close)
        if c.min_blob_area:
            n, labels, stats, _ = cv2.connectedComponentsWithStats(u8, connectivity=8)
            big = np.zeros(n, dtype=bool)
            big[1:] = stats[1:, cv2.CC_STAT_AREA] >= c.min_blob_area
            return big[labels]
        return u8.astype(bool)
