"""Compiled inner loop of the octree carver (numba, single-threaded, cached on disk after the first call).

:func:`leaf_votes` is the leaf level of :meth:`hand_carver.octree.Carver.carve` for the undistorted cameras: for
every (block, camera) pair left undecided by the octant tests, each leaf centre of the block is projected by its own
pixel and looked up in the camera's silhouette, and the block's per-leaf miss and view counts are updated.  The
projection's per-block and per-offset parts (``pb``, ``po``: the same float32 matrix products as the numpy path)
are computed by the caller; here every leaf's sum, quotient, bounds test and lookup is done once in registers with
the numpy path's float32 operations in its order, so both agree bit for bit (the tests check) at a fraction of the
time and memory (no (blocks, leaves) temporaries per camera).
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray


@njit(cache=True, fastmath=False, nogil=True)
def leaf_votes(pb: NDArray[np.float32], po: NDArray[np.float32], unc: NDArray[np.bool_], sure: NDArray[np.bool_],
               cam: NDArray[np.intp], cxh: NDArray[np.float32], cyh: NDArray[np.float32],
               w_img: NDArray[np.float32], h_img: NDArray[np.float32], wi: NDArray[np.int64],
               hi: NDArray[np.int64], sil: NDArray[np.bool_], hmax: int, wmax: int, near: np.float32,
               carve_rule: bool, misses: NDArray[np.int16], views: NDArray[np.int16]) -> int:
    """Add the leaf votes of cameras ``cam`` to ``misses`` / ``views`` (both (n_blocks, n_leaves), in place).

    ``pb`` (n_cam_sel, n_blocks, 3) and ``po`` (n_cam_sel, n_leaves, 3) are the rows a, b, w of the projection of
    the block origins and of the leaf offsets; ``unc`` / ``sure`` (n_blocks, n_cameras) select the undecided pairs
    and those proved inside the image; ``cam`` maps the selection to camera indices; ``cxh``, ``cyh`` = principal
    point + 0.5 (float32), ``w_img``/``h_img`` the image size (float32), ``wi``/``hi`` it as integers; ``sil`` the
    flat padded silhouette stack.  Returns the number of (leaf, camera) pairs projected.
    """
    one = np.float32(1.0)
    n_blocks = pb.shape[1]
    n_leaves = po.shape[1]
    pairs = 0
    for j in range(cam.shape[0]):
        c = cam[j]
        base = c * hmax
        for b in range(n_blocks):
            if not unc[b, c]:
                continue
            pa = pb[j, b, 0]
            pbb = pb[j, b, 1]
            pw = pb[j, b, 2]
            pairs += n_leaves
            if sure[b, c]:
                for o in range(n_leaves):
                    inv = one / (pw + po[j, o, 2])
                    u = (pa + po[j, o, 0]) * inv
                    u += cxh[j]
                    v = (pbb + po[j, o, 1]) * inv
                    v += cyh[j]
                    ui = min(max(int(np.int32(u)), 0), wi[j] - 1)
                    vi = min(max(int(np.int32(v)), 0), hi[j] - 1)
                    if not sil[(base + vi) * wmax + ui]:
                        misses[b, o] += 1
            else:
                for o in range(n_leaves):
                    w = pw + po[j, o, 2]
                    front = w > near
                    inv = one / (w if front else one)
                    u = (pa + po[j, o, 0]) * inv
                    u += cxh[j]
                    v = (pbb + po[j, o, 1]) * inv
                    v += cyh[j]
                    seen = front and u >= 0 and v >= 0 and u < w_img[j] and v < h_img[j]
                    hit = False
                    if seen:
                        views[b, o] += 1
                        hit = sil[(base + np.int32(v)) * wmax + np.int32(u)]
                    if not hit and (carve_rule or seen):
                        misses[b, o] += 1
    return pairs


def warm_up() -> None:
    """Compile (or load from the disk cache) :func:`leaf_votes` now, so the first set is not the one that pays."""
    f32 = np.float32
    leaf_votes(np.zeros((1, 1, 3), f32), np.ones((1, 1, 3), f32), np.ones((1, 1), np.bool_),
               np.zeros((1, 1), np.bool_), np.zeros(1, np.intp), np.zeros(1, f32), np.zeros(1, f32),
               np.ones(1, f32), np.ones(1, f32), np.ones(1, np.int64), np.ones(1, np.int64),
               np.zeros(1, np.bool_), 1, 1, f32(0.01), True, np.zeros((1, 1), np.int16), np.zeros((1, 1), np.int16))
