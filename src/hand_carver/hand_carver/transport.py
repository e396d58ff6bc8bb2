"""Compressed camera frames: ``sensor_msgs/CompressedImage`` on ``{ns}/cam{i}/image_raw/compressed``.

A silhouette (a mono8 mask, or any mono8 frame) is a few kilobytes compressed instead of 300 kB raw, and moving
raw frames between processes is a large share of the graph's CPU per set (see docs/live.md).  Both formats are
lossless, so the carver decodes the exact image a raw frame would have carried and extracts its silhouette as usual:

* ``png``: format ``"mono8; png compressed mono8"`` (the image_transport ``compressed`` plugin's string; any PNG
  decodes, and image_transport subscribers and viewers read it);
* ``rle``: format ``"mono8; rle"``, this project's run-length code, about ten times cheaper to decode than PNG:
  ``data`` = ``b"HRLE"``, then little-endian uint32 width, height and run count ``n``, then ``n`` uint8 values and
  ``n`` uint32 run lengths (row-major, runs may cross rows).

:func:`encode_frame` is the camera side (or a bag converter); :func:`decode_frame` the carver's.  Neither imports
rclpy message packages: messages are duck-typed (``format``, ``data``, ``header``).
"""

from __future__ import annotations

import struct
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from .errors import FrameError

COMPRESSED_SUFFIX = "/compressed"
PNG_FORMAT = "mono8; png compressed mono8"
RLE_FORMAT = "mono8; rle"
FORMATS = ("png", "rle")
_MAGIC = b"HRLE"
_HEAD = struct.Struct("<4sIII")


def encode_rle(image: NDArray[np.uint8]) -> bytes:
    """Run-length code of a (H, W) uint8 image (see the module docstring)."""
    a = np.ascontiguousarray(image, dtype=np.uint8)
    if a.ndim != 2:
        raise ValueError(f"run-length coding takes a (H, W) mono8 image, got shape {a.shape}")
    flat = a.reshape(-1)
    if flat.size == 0:
        return _HEAD.pack(_MAGIC, a.shape[1], a.shape[0], 0)
    starts = np.concatenate(([0], np.flatnonzero(flat[1:] != flat[:-1]) + 1))
    lengths = np.diff(np.append(starts, flat.size)).astype("<u4")
    return _HEAD.pack(_MAGIC, a.shape[1], a.shape[0], len(starts)) + flat[starts].tobytes() + lengths.tobytes()


def decode_rle(data: bytes | bytearray | memoryview) -> NDArray[np.uint8]:
    """The (H, W) uint8 image of :func:`encode_rle`'s code; ValueError when the code is malformed."""
    buf = memoryview(data)
    if len(buf) < _HEAD.size:
        raise ValueError(f"run-length data of {len(buf)} bytes is shorter than its {_HEAD.size}-byte header")
    magic, w, h, n = _HEAD.unpack_from(buf, 0)
    if magic != _MAGIC:
        raise ValueError(f"run-length data starts with {bytes(magic)!r}, not {_MAGIC!r}")
    if len(buf) != _HEAD.size + 5 * n:
        raise ValueError(f"run-length data of {len(buf)} bytes does not hold the {n} runs its header names")
    values = np.frombuffer(buf, np.uint8, n, _HEAD.size)
    lengths = np.frombuffer(buf, "<u4", n, _HEAD.size + n)
    if int(lengths.sum(dtype=np.int64)) != w * h:
        raise ValueError(f"runs cover {int(lengths.sum(dtype=np.int64))} pixels, the image {w}x{h} has {w * h}")
    return np.repeat(values, lengths).reshape(h, w)


def encode_frame(image: NDArray[np.generic], fmt: str = "png") -> tuple[str, bytes]:
    """``(format, data)`` of a CompressedImage carrying the (H, W) mono8 ``image`` in ``fmt`` (png or rle)."""
    a = np.ascontiguousarray(image)
    if a.dtype == np.bool_:
        a = a.astype(np.uint8) * np.uint8(255)
    if a.ndim != 2 or a.dtype != np.uint8:
        raise ValueError(f"a compressed frame carries a (H, W) mono8 image, got {a.dtype} {a.shape}")
    if fmt == "rle":
        return RLE_FORMAT, encode_rle(a)
    if fmt == "png":
        ok, buf = cv2.imencode(".png", a, [cv2.IMWRITE_PNG_COMPRESSION, 1])
        if not ok:
            raise ValueError("PNG encoding failed")
        return PNG_FORMAT, buf.tobytes()
    raise ValueError(f"compressed frame format must be one of {FORMATS}, got {fmt!r}")


def decode_frame(msg: Any, cam: int) -> NDArray[np.uint8]:
    """The mono8 image of a sensor_msgs/CompressedImage (``rle`` or any ``png``); FrameError says what is wrong."""
    fmt = str(msg.format)
    data = msg.data if isinstance(msg.data, (bytes, bytearray, memoryview)) else bytes(msg.data)
    kind = fmt.lower()
    try:
        if "rle" in kind.split(";")[-1]:
            return decode_rle(data)
        if "png" in kind:
            img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
            if img is None:
                raise ValueError("not a readable PNG")
            if img.ndim != 2 or img.dtype != np.uint8:
                raise ValueError(f"the PNG is {img.dtype} {img.shape}, not a mono8 image")
            return np.asarray(img)
    except ValueError as exc:
        raise FrameError("bad_compressed", f"cam{cam}: compressed frame ({fmt!r}): {exc}") from exc
    raise FrameError("bad_encoding", f"cam{cam}: unsupported compressed format {fmt!r}; supported: "
                                     f"{PNG_FORMAT!r}, {RLE_FORMAT!r}")
