"""The voxel-cloud value carried on /hand/voxels: centres and one leaf size, validated once.

Carver, calibrator and tracker share this value instead of passing ``(centres, sizes)`` pairs that each cleans by
its own rule. A cloud has one leaf edge (``leaf_size``, metres): the carver emits its finest leaves only, and a cloud
whose ``size`` field mixes edges is refused rather than reduced to a median.  A leaf edge outside
``(0, MAX_LEAF_SIZE]`` is refused too: it is what a cloud read with the wrong byte order or a garbage ``size`` field
looks like, and a consumer would size its grids from it.  :meth:`VoxelCloud.within` drops the voxels outside a box
(:func:`workspace_bounds`: the contract's workspace plus a margin), so a stray voxel far away cannot size a grid
either.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .contract import WORKSPACE_CENTRE, WORKSPACE_SIZE
from .errors import ConversionError

F64 = NDArray[np.float64]

#: Relative tolerance within which float32 leaf edges count as one size.
SIZE_RTOL = 1e-5

#: The largest leaf edge a cloud may carry (m): the carver's own upper bound on ``leaf_size``.
MAX_LEAF_SIZE = 0.05

#: How far outside the contract's workspace box (m, on every side) a consumer still takes voxels.
WORKSPACE_MARGIN = 0.064


def workspace_bounds(margin: float = WORKSPACE_MARGIN) -> tuple[F64, F64]:
    """``(lo, hi)`` corners of the contract's workspace box (``WORKSPACE_CENTRE`` / ``WORKSPACE_SIZE``) grown by
    ``margin`` metres on every side: where a consumer of /hand/voxels takes voxels from."""
    if not (math.isfinite(margin) and margin >= 0):
        raise ValueError(f"workspace margin must be finite and >= 0 m, got {margin!r}")
    c = np.asarray(WORKSPACE_CENTRE, dtype=np.float64)
    h = 0.5 * np.asarray(WORKSPACE_SIZE, dtype=np.float64) + float(margin)
    return c - h, c + h


def _check_leaf(size: float) -> None:
    if not (math.isfinite(size) and 0.0 < size <= MAX_LEAF_SIZE):
        raise VoxelCloudError(f"leaf_size must be finite and in (0, {MAX_LEAF_SIZE}] m, got {size!r} (a wrong "
                              f"byte order or a garbage size field reads like this)")


class VoxelCloudError(ConversionError):
    """A voxel cloud that cannot be used: wrong shape, non-finite values, bad or mixed leaf sizes."""


@dataclass(frozen=True)
class VoxelCloud:
    """Voxel centres ``(N, 3)`` in metres (float64, finite) and their common leaf edge ``leaf_size`` (> 0 m)."""

    centres: F64
    leaf_size: float

    def __post_init__(self) -> None:
        c = np.asarray(self.centres, dtype=np.float64)
        if c.size == 0:
            c = c.reshape(0, 3)
        if c.ndim != 2 or c.shape[1] != 3:
            raise VoxelCloudError(f"voxel centres must have shape (N, 3), got {c.shape}")
        if not np.isfinite(c).all():
            raise VoxelCloudError(f"{int((~np.isfinite(c).all(axis=1)).sum())} of {len(c)} voxel centres are "
                                  f"not finite")
        s = float(self.leaf_size)
        if len(c):
            _check_leaf(s)
        c.setflags(write=False)
        object.__setattr__(self, "centres", c)
        object.__setattr__(self, "leaf_size", s)

    @classmethod
    def from_sizes(cls, centres: ArrayLike, sizes: ArrayLike | float) -> VoxelCloud:
        """Build from centres and per-voxel edges (a scalar or ``(N,)``); refuses mixed or invalid edges."""
        c = np.asarray(centres, dtype=np.float64)
        s = np.asarray(sizes, dtype=np.float64)
        n = len(c) if c.ndim >= 1 else 0
        if s.ndim == 0:
            return cls(c, float(s) if n else 0.0)
        if s.shape != (n,):
            raise VoxelCloudError(f"voxel sizes must be a scalar or shape ({n},), got {s.shape}")
        if n == 0:
            return cls(c.reshape(0, 3), 0.0)
        if not np.isfinite(s).all() or float(s.min()) <= 0:
            smallest = float(np.nanmin(s)) if np.isfinite(s).any() else s[0]
            raise VoxelCloudError(f"voxel sizes must be finite and > 0 m, got min {smallest!r}")
        lo, hi = float(s.min()), float(s.max())
        _check_leaf(hi)
        if hi - lo > SIZE_RTOL * hi:
            raise VoxelCloudError(f"voxel cloud mixes leaf sizes {lo:.6g} to {hi:.6g} m; one leaf size per cloud "
                                  f"is expected (the carver's finest leaves)")
        return cls(c, hi)

    @classmethod
    def cleaned(cls, centres: ArrayLike, sizes: ArrayLike | float) -> tuple[VoxelCloud, int]:
        """Like :meth:`from_sizes`, but voxels with a non-finite centre or a non-finite / non-positive edge are
        dropped instead of refusing the cloud; returns ``(cloud, dropped)``. Mixed edges are still refused."""
        c = np.asarray(centres, dtype=np.float64)
        if c.size == 0:
            return cls.empty(), 0
        if c.ndim != 2 or c.shape[1] != 3:
            raise VoxelCloudError(f"voxel centres must have shape (N, 3), got {c.shape}")
        s = np.broadcast_to(np.asarray(sizes, dtype=np.float64), (len(c),)) if np.ndim(sizes) == 0 else \
            np.asarray(sizes, dtype=np.float64)
        if s.shape != (len(c),):
            raise VoxelCloudError(f"voxel sizes must be a scalar or shape ({len(c)},), got {s.shape}")
        good = np.isfinite(c).all(axis=1) & np.isfinite(s) & (s > 0)
        dropped = int(len(c) - int(good.sum()))
        if dropped == len(c):
            return cls.empty(), dropped
        return cls.from_sizes(c[good] if dropped else c, s[good] if dropped else s), dropped

    @classmethod
    def empty(cls) -> VoxelCloud:
        """A cloud without voxels (a frame in which nothing was carved)."""
        return cls(np.zeros((0, 3)), 0.0)

    def within(self, lo: ArrayLike, hi: ArrayLike) -> tuple[VoxelCloud, int]:
        """The voxels whose centre lies in the box ``[lo, hi]`` (m, inclusive) and how many were outside.

        Consumers call it with :func:`workspace_bounds` before they size anything from the cloud's extent."""
        a = np.asarray(lo, dtype=np.float64).reshape(3)
        b = np.asarray(hi, dtype=np.float64).reshape(3)
        if not (np.isfinite(a).all() and np.isfinite(b).all() and np.all(a <= b)):
            raise VoxelCloudError(f"box corners must be finite with lo <= hi, got {a.tolist()} and {b.tolist()}")
        if not len(self):
            return self, 0
        inside = np.all((self.centres >= a) & (self.centres <= b), axis=1)
        outside = int(len(self) - int(inside.sum()))
        if outside == 0:
            return self, 0
        if outside == len(self):
            return VoxelCloud.empty(), outside
        return VoxelCloud(self.centres[inside], self.leaf_size), outside

    def __len__(self) -> int:
        return int(self.centres.shape[0])

    @property
    def sizes(self) -> F64:
        """Per-voxel edges ``(N,)`` (the PointCloud2 ``size`` field)."""
        return np.full(len(self), self.leaf_size)

    def bounds(self) -> tuple[F64, F64]:
        """``(lo, hi)`` corners of the voxels' outer box (leaf half-edges included); ValueError when empty."""
        if not len(self):
            raise ValueError("an empty voxel cloud has no bounds")
        h = 0.5 * self.leaf_size
        return self.centres.min(axis=0) - h, self.centres.max(axis=0) + h

    def volume(self) -> float:
        """Carved volume in m^3."""
        return len(self) * self.leaf_size ** 3
