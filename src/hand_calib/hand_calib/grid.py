"""Voxel lattices: integer indices, occupancy grids and signed distance fields sampled with trilinear interpolation.

Voxel centres from the carver and from the simulator lie on the world lattice ``(i + 0.5) * leaf_size``; this module
maps them to integer indices, builds dense occupancy blocks over a common box, and turns each block into a signed
distance field (negative inside, zero on the voxel faces) that can be sampled at arbitrary points.  The distance field
is what makes the overlap objective of thesis Eq. 3.1 differentiable (see :mod:`hand_calib.fit`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage

F64 = NDArray[np.float64]
I64 = NDArray[np.int64]


def lattice_indices(points: ArrayLike, leaf_size: float) -> I64:
    """(N, 3) integer lattice indices of voxel centres (``floor(p / h)``; centres sit at ``(i + 0.5) h``)."""
    return np.floor(np.asarray(points, dtype=np.float64) / leaf_size).astype(np.int64)


def index_keys(idx: I64) -> NDArray[np.int64]:
    """One int64 key per lattice index (for set operations between frames); indices must be within +-2**20."""
    o = idx + (1 << 20)
    return (o[:, 0] << 42) | (o[:, 1] << 21) | o[:, 2]


def keys_to_indices(keys: NDArray[np.int64]) -> I64:
    """Inverse of :func:`index_keys`."""
    m = (1 << 21) - 1
    return np.stack([(keys >> 42) & m, (keys >> 21) & m, keys & m], axis=1) - (1 << 20)


@dataclass(frozen=True)
class Box:
    """A block of the lattice: ``lo`` (3,) first index and ``shape`` (3,) cells, edge ``h``."""

    lo: I64
    shape: tuple[int, int, int]
    h: float

    @staticmethod
    def around(idx: I64, h: float, pad: int = 4) -> Box:
        """The smallest block holding ``idx`` (N, 3), grown by ``pad`` cells on each side."""
        lo = idx.min(axis=0) - pad
        hi = idx.max(axis=0) + pad
        nx, ny, nz = (int(v) for v in hi - lo + 1)
        return Box(lo.astype(np.int64), (nx, ny, nz), float(h))

    def occupancy(self, idx: I64) -> NDArray[np.bool_]:
        """Dense boolean block with the cells of ``idx`` set (indices outside the block are dropped)."""
        occ = np.zeros(self.shape, dtype=bool)
        rel = idx - self.lo
        ok = np.all((rel >= 0) & (rel < np.asarray(self.shape)), axis=1)
        rel = rel[ok]
        occ[rel[:, 0], rel[:, 1], rel[:, 2]] = True
        return occ

    def to_grid(self, pts: ArrayLike) -> F64:
        """Continuous grid coordinates (cell centre = integer) of world points (..., 3)."""
        return np.asarray(pts, dtype=np.float64) / self.h - 0.5 - self.lo

    def centres(self, idx: I64) -> F64:
        """World centres of lattice indices."""
        return np.asarray((idx + 0.5) * self.h, dtype=np.float64)


def signed_distance(occ: NDArray[np.bool_], h: float) -> NDArray[np.float32]:
    """Signed distance (m) of every cell centre to the occupied set's faces: < 0 inside, > 0 outside.

    Inside cells get ``-(d_empty - h/2)`` and outside cells ``d_occupied - h/2`` (``d_*``: Euclidean distance to the
    nearest cell centre of the other kind), so a boundary cell and its empty neighbour sit at -h/2 and +h/2 and the
    trilinear interpolant crosses zero on the face between them.
    """
    if not occ.any():
        return np.full(occ.shape, 1.0, dtype=np.float32)
    d_out = ndimage.distance_transform_edt(~occ, sampling=h)
    d_in = ndimage.distance_transform_edt(occ, sampling=h)
    return np.where(occ, -(d_in - 0.5 * h), d_out - 0.5 * h).astype(np.float32)


def sample(fields: NDArray[np.float32], frame: ArrayLike, grid_pts: ArrayLike, outside: float = 0.02) -> F64:
    """Trilinear samples of stacked fields (K, X, Y, Z) at frame indices (M,) and grid coordinates (M, 3)."""
    g = np.asarray(grid_pts, dtype=np.float64)
    k = np.asarray(frame, dtype=np.float64)
    coords = np.vstack([k[None], g.T])
    return ndimage.map_coordinates(fields, coords, order=1, mode="constant", cval=outside, prefilter=False)
