"""The voxel-cloud value carried on /hand/voxels: centres and one leaf size, validated once.

Carver, calibrator and tracker share this value instead of passing ``(centres, sizes)`` pairs that each cleans by
its own rule. A cloud has one leaf edge (``leaf_size``, metres): the carver emits its finest leaves only, and a cloud
whose ``size`` field mixes edges is refused rather than reduced to a median.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import ConversionError

F64 = NDArray[np.float64]

#: Relative tolerance within which float32 leaf edges count as one size.
SIZE_RTOL = 1e-5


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
        if len(c) and not (math.isfinite(s) and s > 0):
            raise VoxelCloudError(f"leaf_size must be finite and > 0 m, got {self.leaf_size!r}")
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
