"""Dense reference carver: every leaf centre of the workspace grid projected into every view (chunked).

Slow but obviously right; the tests and ``python -m hand_lab.bench.carver`` compare hand_carver's octree carver against
it leaf for leaf.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from hand_carver.octree import CarveConfig, CarveResult, _check_inputs, _stack_silhouettes, _ViewSet, leaf_centres_local
from hand_msgs_py.camera import Camera


def dense_carve(silhouettes: Sequence[NDArray], cameras: Sequence[Camera], config: CarveConfig | None = None,
                chunk: int = 262144) -> CarveResult:
    """Occupancy of every leaf of ``config``'s grid under the same miss/view rule as the octree carver."""
    cfg = config or CarveConfig()
    sils = _check_inputs(silhouettes, cameras)
    vs = _ViewSet(cameras, cfg.grid_origin, cfg.leaf_size, 0)
    sil_flat = _stack_silhouettes(sils, vs).reshape(-1).view(np.bool_)
    nx, ny, nz = cfg.grid_shape
    total = nx * ny * nz
    origin = cfg.grid_origin
    keep_parts = []
    for start in range(0, total, chunk):
        lin = np.arange(start, min(total, start + chunk), dtype=np.int64)
        idx = np.stack(np.unravel_index(lin, (nx, ny, nz)), axis=1)
        xt = leaf_centres_local(np.ascontiguousarray(idx.T), cfg.leaf_size)
        misses = np.zeros(len(idx), dtype=np.int64)
        views = np.zeros(len(idx), dtype=np.int64)
        for c in range(len(sils)):
            seen, hit = vs.camera_votes(xt, c, sil_flat, cfg.near)
            views += seen
            misses += (~hit) if cfg.out_of_view == "carve" else (seen & ~hit)
        keep_parts.append(idx[(misses <= cfg.max_misses) & (views >= cfg.min_views)])
    indices = np.concatenate(keep_parts).astype(np.int32)
    centres = (origin + (indices + 0.5) * cfg.leaf_size).astype(np.float32)
    return CarveResult(centres, cfg.leaf_size, indices, {"voxels": float(len(indices))})


def voxel_iou(a: NDArray[np.integer], b: NDArray[np.integer]) -> float:
    """Intersection over union of two sets of integer voxel indices (N, 3); 1.0 when both are empty."""
    a = np.asarray(a, dtype=np.int64)
    b = np.asarray(b, dtype=np.int64)
    if len(a) == 0 and len(b) == 0:
        return 1.0
    ka, kb = np.unique(voxel_keys(a)), np.unique(voxel_keys(b))
    inter = np.intersect1d(ka, kb, assume_unique=True).size
    return float(inter) / float(ka.size + kb.size - inter)


def voxel_keys(idx: NDArray[np.integer]) -> NDArray[np.int64]:
    """One int64 per non-negative voxel index triple (each component below 2**21), for set operations."""
    i = np.asarray(idx, dtype=np.int64)
    return (i[:, 0] << 42) | (i[:, 1] << 21) | i[:, 2]
