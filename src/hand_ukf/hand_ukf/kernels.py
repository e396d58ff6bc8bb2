"""Compiled inner loops of the observation (numba, single-threaded, cached on disk after the first call).

The observation's cost is a min over a few candidate capsules of a point-to-tapered-segment distance, for every
sigma point x every drawn pixel or voxel.  In numpy that is a chain of (N, M, k, 3)-sized temporaries; here each
distance is computed once in registers.  Both kernels agree with the numpy expressions they replace
(:meth:`hand_ukf.silhouette_obs.SilhouetteObservation._seg2d`, :meth:`hand_ukf.observation.VoxelObservation._seg_dist`)
to float rounding, which the tests check.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

F64 = NDArray[np.float64]


@njit(cache=True, fastmath=False)
def coverage_distances(pix: F64, caps: F64, cand: NDArray[np.intp]) -> F64:
    """2D distance of every coverage pixel to the nearest of its candidate capsules minus the projected radius,
    0 inside.

    pix (C, K, 2) pixels per camera; caps (C, N, S, 6) projected capsules per camera and sigma point
    [u_a, v_a, u_b, v_b, r_a, r_b]; cand (C, K, k) capsule indices per pixel -> (N, C * K), camera-major per row.
    """
    n_cam, n_pix = pix.shape[0], pix.shape[1]
    n_sig = caps.shape[1]
    k = cand.shape[2]
    out = np.empty((n_sig, n_cam * n_pix))
    for c in range(n_cam):
        for s in range(n_sig):
            for p in range(n_pix):
                px, py = pix[c, p, 0], pix[c, p, 1]
                best = 1e30
                for j in range(k):
                    g = caps[c, s, cand[c, p, j]]
                    abx, aby = g[2] - g[0], g[3] - g[1]
                    wx, wy = px - g[0], py - g[1]
                    den = abx * abx + aby * aby
                    t = (wx * abx + wy * aby) / max(den, 1e-9)
                    t = min(max(t, 0.0), 1.0)
                    dx, dy = wx - t * abx, wy - t * aby
                    d = np.sqrt(dx * dx + dy * dy) - (g[4] + t * (g[5] - g[4]))
                    if d < best:
                        best = d
                out[s, c * n_pix + p] = max(best, 0.0)
    return out


@njit(cache=True, fastmath=False)
def capsule_distances(vox: F64, a: F64, b: F64, ra: F64, rb: F64, cand: NDArray[np.intp]) -> F64:
    """3D distance of every drawn voxel to the nearest of its candidate capsules minus the tapered radius, 0 inside.

    vox (M, 3); a, b (N, S, 3) capsule ends per sigma point; ra, rb (S,) radii; cand (M, k) -> (N, M).
    """
    n_sig, n_vox, k = a.shape[0], vox.shape[0], cand.shape[1]
    out = np.empty((n_sig, n_vox))
    for s in range(n_sig):
        for m in range(n_vox):
            vx, vy, vz = vox[m, 0], vox[m, 1], vox[m, 2]
            best = 1e30
            for j in range(k):
                i = cand[m, j]
                ax, ay, az = a[s, i, 0], a[s, i, 1], a[s, i, 2]
                abx, aby, abz = b[s, i, 0] - ax, b[s, i, 1] - ay, b[s, i, 2] - az
                wx, wy, wz = vx - ax, vy - ay, vz - az
                den = abx * abx + aby * aby + abz * abz
                t = (wx * abx + wy * aby + wz * abz) / max(den, 1e-12)
                t = min(max(t, 0.0), 1.0)
                dx, dy, dz = wx - t * abx, wy - t * aby, wz - t * abz
                d = np.sqrt(dx * dx + dy * dy + dz * dz) - (ra[i] + t * (rb[i] - ra[i]))
                if d < best:
                    best = d
            out[s, m] = max(best, 0.0)
    return out


_FAR = 1e20


@njit(cache=True)
def _edt_line(f: F64, d: F64, v: NDArray[np.intp], z: F64) -> None:
    """1D squared distance transform of the sampled function ``f`` into ``d`` (Felzenszwalb & Huttenlocher 2012:
    the lower envelope of the parabolas rooted at every sample)."""
    n = f.shape[0]
    k = 0
    v[0] = 0
    z[0] = -_FAR
    z[1] = _FAR
    for q in range(1, n):
        p = v[k]
        s = ((f[q] + q * q) - (f[p] + p * p)) / (2.0 * (q - p))
        while s <= z[k]:                         # z[0] = -_FAR: f holds 0 or _FAR, so s > -_FAR / 2 always
            k -= 1
            p = v[k]
            s = ((f[q] + q * q) - (f[p] + p * p)) / (2.0 * (q - p))
        k += 1
        v[k] = q
        z[k] = s
        z[k + 1] = _FAR
    k = 0
    for q in range(n):
        while z[k + 1] < q:
            k += 1
        p = v[k]
        d[q] = (q - p) * (q - p) + f[p]


@njit(cache=True)
def edt(empty: NDArray[np.bool_], cell: float) -> F64:
    """Euclidean distance (cubic cells of ``cell``) from every cell to the nearest non-``empty`` cell, 0 on those:
    scipy.ndimage.distance_transform_edt(empty, sampling=cell) in three separable passes, linear in the cells."""
    nx, ny, nz = empty.shape
    g = np.empty((nx, ny, nz))
    for i in range(nx):
        for j in range(ny):
            for k in range(nz):
                g[i, j, k] = _FAR if empty[i, j, k] else 0.0
    m = max(nx, ny, nz)
    f = np.empty(m)
    d = np.empty(m)
    v = np.empty(m, dtype=np.intp)
    z = np.empty(m + 1)
    for i in range(nx):
        for j in range(ny):
            for k in range(nz):
                f[k] = g[i, j, k]
            _edt_line(f[:nz], d[:nz], v, z)
            for k in range(nz):
                g[i, j, k] = d[k]
    for i in range(nx):
        for k in range(nz):
            for j in range(ny):
                f[j] = g[i, j, k]
            _edt_line(f[:ny], d[:ny], v, z)
            for j in range(ny):
                g[i, j, k] = d[j]
    for j in range(ny):
        for k in range(nz):
            for i in range(nx):
                f[i] = g[i, j, k]
            _edt_line(f[:nx], d[:nx], v, z)
            for i in range(nx):
                g[i, j, k] = d[i]
    for i in range(nx):
        for j in range(ny):
            for k in range(nz):
                g[i, j, k] = np.sqrt(g[i, j, k]) * cell if g[i, j, k] < 0.5 * _FAR else _FAR
    return g


@njit(cache=True)
def rasterize(centres: F64, lo: F64, cell: float, shape: NDArray[np.int64]) -> NDArray[np.int64]:
    """Points (N, 3) per cubic cell of a grid (origin ``lo``, edge ``cell``, ``shape`` cells), flattened C-order:
    ``floor((p - lo) / cell + 1e-6)`` per axis (so a point on a cell boundary of the voxel lattice counts once);
    points outside the grid are skipped."""
    nx, ny, nz = shape[0], shape[1], shape[2]
    inv = 1.0 / cell
    counts = np.zeros(nx * ny * nz, dtype=np.int64)
    for n in range(centres.shape[0]):
        i = int(np.floor((centres[n, 0] - lo[0]) * inv + 1e-6))
        j = int(np.floor((centres[n, 1] - lo[1]) * inv + 1e-6))
        k = int(np.floor((centres[n, 2] - lo[2]) * inv + 1e-6))
        if 0 <= i < nx and 0 <= j < ny and 0 <= k < nz:
            counts[(i * ny + j) * nz + k] += 1
    return counts


@njit(cache=True)
def trilinear(field: F64, coords: F64) -> F64:
    """Trilinear interpolation of a 3D grid at (M, 3) fractional cell indices, coordinates clamped to the grid (the
    values of scipy.ndimage.map_coordinates(field, coords.T, order=1, mode="nearest"))."""
    nx, ny, nz = field.shape
    out = np.empty(coords.shape[0])
    for m in range(coords.shape[0]):
        x = min(max(coords[m, 0], 0.0), nx - 1.0)
        y = min(max(coords[m, 1], 0.0), ny - 1.0)
        z = min(max(coords[m, 2], 0.0), nz - 1.0)
        i, j, k = min(int(x), max(nx - 2, 0)), min(int(y), max(ny - 2, 0)), min(int(z), max(nz - 2, 0))
        fx, fy, fz = x - i, y - j, z - k
        i1, j1, k1 = min(i + 1, nx - 1), min(j + 1, ny - 1), min(k + 1, nz - 1)
        c00 = field[i, j, k] * (1 - fx) + field[i1, j, k] * fx
        c01 = field[i, j, k1] * (1 - fx) + field[i1, j, k1] * fx
        c10 = field[i, j1, k] * (1 - fx) + field[i1, j1, k] * fx
        c11 = field[i, j1, k1] * (1 - fx) + field[i1, j1, k1] * fx
        out[m] = (c00 * (1 - fy) + c10 * fy) * (1 - fz) + (c01 * (1 - fy) + c11 * fy) * fz
    return out


def warm_up() -> None:
    """Call every kernel once on tiny inputs of the dtypes the tracker uses, so that compiling (first run) or loading
    the cached machine code (later runs, ~0.1-0.3 s together) happens at start-up and not on the first frame."""
    f64, ip = np.float64, np.intp
    coverage_distances(np.zeros((1, 1, 2), f64), np.ones((1, 1, 1, 6), f64), np.zeros((1, 1, 1), ip))
    capsule_distances(np.zeros((1, 3), f64), np.zeros((1, 1, 3), f64), np.ones((1, 1, 3), f64), np.ones(1, f64),
                      np.ones(1, f64), np.zeros((1, 1), ip))
    edt(np.ones((2, 2, 2), dtype=np.bool_), 1.0)
    frozen = np.zeros((1, 3), f64)
    frozen.setflags(write=False)                       # a VoxelCloud's centres are read-only: their own variant
    for pts in (np.zeros((1, 3), f64), frozen):
        rasterize(pts, np.zeros(3, f64), 1.0, np.ones(3, dtype=np.int64))
    trilinear(np.zeros((2, 2, 2), f64), np.zeros((1, 3), f64))
