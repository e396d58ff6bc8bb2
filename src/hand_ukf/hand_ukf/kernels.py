"""Compiled inner loops of the tracker (numba, single-threaded, cached on disk after the first call).

Per frame the observation is a few passes over all sigma points x all samples, pixels or voxels; in numpy each is a
chain of (N, M, ...)-sized temporaries, here every value is computed once in registers and written once:

* :func:`field_residuals` (model -> voxels: samples moved by their links, trilinear distance field, soft cap) and
  :func:`silhouette_values` (model -> silhouette: samples projected into every camera and looked up in the distance
  transforms; coverage pixels against their candidate capsules), camera by camera so that one distance image stays
  in cache;
* :func:`capsule_distances` (voxels -> model: a min over a few candidate capsules of a point-to-tapered-segment
  distance);
* per frame: :func:`bounds`, :func:`rasterize` and :func:`edt` (the distance field), :func:`surface_cells`,
  :func:`splat_points`, :func:`pixels_and_box` and :func:`nearest_capsules_2d` (the silhouettes, their windows and
  the coverage pixels' candidates);
* in the UKF update, :func:`whitened_deviations` (the weighted mean and the scaled deviations of the measurements).

Each agrees with the numpy / scipy expression it replaces to float rounding, which the tests check.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

F64 = NDArray[np.float64]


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
    the lower envelope of the parabolas rooted at the samples).  Only finite samples (below ``_FAR``) root a
    parabola -- an infinite one is never the lowest while a finite one exists -- so an empty line costs one pass;
    a line without any finite sample stays ``_FAR``."""
    n = f.shape[0]
    k = -1
    for q in range(n):
        if f[q] >= _FAR:
            continue
        if k < 0:
            k = 0
            v[0] = q
            z[0] = -_FAR
            z[1] = _FAR
            continue
        p = v[k]
        s = ((f[q] + q * q) - (f[p] + p * p)) / (2.0 * (q - p))
        while s <= z[k]:                         # z[0] = -_FAR and s is finite: stops at k = 0
            k -= 1
            p = v[k]
            s = ((f[q] + q * q) - (f[p] + p * p)) / (2.0 * (q - p))
        k += 1
        v[k] = q
        z[k] = s
        z[k + 1] = _FAR
    if k < 0:
        for q in range(n):
            d[q] = _FAR
        return
    k = 0
    for q in range(n):
        while z[k + 1] < q:
            k += 1
        p = v[k]
        d[q] = (q - p) * (q - p) + f[p]


@njit(cache=True)
def edt(empty: NDArray[np.bool_], cell: float, shift: float = 0.0) -> F64:
    """Euclidean distance (cubic cells of ``cell``) from every cell to the nearest non-``empty`` cell, 0 on those,
    minus ``shift``: scipy.ndimage.distance_transform_edt(empty, sampling=cell) - shift in three separable passes,
    linear in the cells.

    The first pass (along the first axis, squared distance to the nearest filled cell of each line) is a forward
    and a backward scan over whole planes; the second runs the parabola envelope along the second axis, the third
    along the contiguous last axis in place, taking the square root on the way out."""
    nx, ny, nz = empty.shape
    g = np.empty((nx, ny, nz))
    last = np.full((ny, nz), -1, dtype=np.int64)
    for i in range(nx):
        for j in range(ny):
            for k in range(nz):
                if not empty[i, j, k]:
                    last[j, k] = i
                li = last[j, k]
                g[i, j, k] = _FAR if li < 0 else float((i - li) * (i - li))
    last[:, :] = -1
    for i in range(nx - 1, -1, -1):
        for j in range(ny):
            for k in range(nz):
                if not empty[i, j, k]:
                    last[j, k] = i
                li = last[j, k]
                if li >= 0:
                    dd = float((li - i) * (li - i))
                    if dd < g[i, j, k]:
                        g[i, j, k] = dd
    m = max(nx, ny, nz)
    f = np.empty(m)
    d = np.empty(m)
    v = np.empty(m, dtype=np.intp)
    z = np.empty(m + 1)
    for i in range(nx):
        for k in range(nz):
            for j in range(ny):
                f[j] = g[i, j, k]
            _edt_line(f[:ny], d[:ny], v, z)
            for j in range(ny):
                g[i, j, k] = d[j]
    for i in range(nx):
        for j in range(ny):
            row = g[i, j]
            _edt_line(row, d[:nz], v, z)
            for k in range(nz):
                row[k] = (np.sqrt(d[k]) * cell if d[k] < 0.5 * _FAR else _FAR) - shift
    return g


@njit(cache=True)
def bounds(points: F64) -> tuple[F64, F64]:
    """Per-axis minimum and maximum (3,) of (N, 3) points, in one pass."""
    lo = points[0].copy()
    hi = points[0].copy()
    for n in range(1, points.shape[0]):
        for a in range(3):
            x = points[n, a]
            if x < lo[a]:
                lo[a] = x
            elif x > hi[a]:
                hi[a] = x
    return lo, hi


@njit(cache=True)
def rasterize(centres: F64, lo: F64, cell: float, shape: NDArray[np.int64]) -> NDArray[np.int32]:
    """Points (N, 3) per cubic cell of a grid (origin ``lo``, edge ``cell``, ``shape`` cells), flattened C-order:
    ``floor((p - lo) / cell + 1e-6)`` per axis (so a point on a cell boundary of the voxel lattice counts once);
    points outside the grid are skipped."""
    nx, ny, nz = shape[0], shape[1], shape[2]
    inv = 1.0 / cell
    l0, l1, l2 = lo[0], lo[1], lo[2]
    counts = np.zeros(nx * ny * nz, dtype=np.int32)
    for n in range(centres.shape[0]):
        x = (centres[n, 0] - l0) * inv + 1e-6
        y = (centres[n, 1] - l1) * inv + 1e-6
        z = (centres[n, 2] - l2) * inv + 1e-6
        if x >= 0.0 and y >= 0.0 and z >= 0.0:           # then int() is floor
            i, j, k = int(x), int(y), int(z)
            if i < nx and j < ny and k < nz:
                counts[(i * ny + j) * nz + k] += 1
    return counts


@njit(cache=True, inline="always")
def _trilinear_at(field: F64, x: float, y: float, z: float) -> float:
    """Trilinear value of a 3D grid at one fractional cell index, clamped to the grid."""
    nx, ny, nz = field.shape
    x = min(max(x, 0.0), nx - 1.0)
    y = min(max(y, 0.0), ny - 1.0)
    z = min(max(z, 0.0), nz - 1.0)
    i, j, k = min(int(x), max(nx - 2, 0)), min(int(y), max(ny - 2, 0)), min(int(z), max(nz - 2, 0))
    fx, fy, fz = x - i, y - j, z - k
    i1, j1, k1 = min(i + 1, nx - 1), min(j + 1, ny - 1), min(k + 1, nz - 1)
    c00 = field[i, j, k] * (1 - fx) + field[i1, j, k] * fx
    c01 = field[i, j, k1] * (1 - fx) + field[i1, j, k1] * fx
    c10 = field[i, j1, k] * (1 - fx) + field[i1, j1, k] * fx
    c11 = field[i, j1, k1] * (1 - fx) + field[i1, j1, k1] * fx
    return (c00 * (1 - fy) + c10 * fy) * (1 - fz) + (c01 * (1 - fy) + c11 * fy) * fz


@njit(cache=True)
def trilinear(field: F64, coords: F64) -> F64:
    """Trilinear interpolation of a 3D grid at (M, 3) fractional cell indices, coordinates clamped to the grid (the
    values of scipy.ndimage.map_coordinates(field, coords.T, order=1, mode="nearest"))."""
    out = np.empty(coords.shape[0])
    for m in range(coords.shape[0]):
        out[m] = _trilinear_at(field, coords[m, 0], coords[m, 1], coords[m, 2])
    return out


@njit(cache=True)
def field_residuals(link_R: F64, link_p: F64, link: NDArray[np.intp], local: F64, field: F64, lo: F64, hi: F64,
                    cell: float, cap: float) -> F64:
    """Capped outside distances (N, P) of fixed link-frame samples at N poses, in one pass: each sample moved by
    its link's frame (link_R (N, L, 3, 3), link_p (N, L, 3); ``link`` (P,), ``local`` (P, 3)), looked up
    trilinearly in a distance field (cell centres at ``lo + (i + 0.5) cell``), the distance to the grid box
    ``[lo, hi]`` added beyond it, clipped at 0 and passed through ``cap tanh(d / cap)`` -- the values of
    ``soft_cap(DistanceField.outside(SurfaceSamples.world(poses)), cap)`` without their temporaries."""
    n, n_pts = link_R.shape[0], link.shape[0]
    out = np.empty((n, n_pts))
    for s in range(n):
        for q in range(n_pts):
            li = link[q]
            lx, ly, lz = local[q, 0], local[q, 1], local[q, 2]
            px = link_R[s, li, 0, 0] * lx + link_R[s, li, 0, 1] * ly + link_R[s, li, 0, 2] * lz + link_p[s, li, 0]
            py = link_R[s, li, 1, 0] * lx + link_R[s, li, 1, 1] * ly + link_R[s, li, 1, 2] * lz + link_p[s, li, 1]
            pz = link_R[s, li, 2, 0] * lx + link_R[s, li, 2, 1] * ly + link_R[s, li, 2, 2] * lz + link_p[s, li, 2]
            v = _trilinear_at(field, (px - lo[0]) / cell - 0.5, (py - lo[1]) / cell - 0.5, (pz - lo[2]) / cell - 0.5)
            ox = max(lo[0] - px, 0.0) + max(px - hi[0], 0.0)
            oy = max(lo[1] - py, 0.0) + max(py - hi[1], 0.0)
            oz = max(lo[2] - pz, 0.0) + max(pz - hi[2], 0.0)
            d = v + np.sqrt(ox * ox + oy * oy + oz * oz)
            out[s, q] = cap * np.tanh(d / cap) if d > 0.0 else 0.0
    return out


@njit(cache=True, inline="always")
def _project(P: F64, distorted: bool, x: float, y: float, z: float) -> tuple[float, float, float]:
    """One world point -> (u, v, depth) in a camera given as its packed row ``P`` (22,): the world -> optical
    rotation (row-major, 0..8), translation (9..11), fx, skew, cx, fy, cy (12..16); then plumb_bob k1 k2 p1 p2 k3
    (17..21) when ``distorted`` -- the arithmetic of :func:`hand_msgs_py.camera.project_camera_points`."""
    cx = P[0] * x + P[1] * y + P[2] * z + P[9]
    cy = P[3] * x + P[4] * y + P[5] * z + P[10]
    cz = P[6] * x + P[7] * y + P[8] * z + P[11]
    zs = 1e-12 if abs(cz) < 1e-12 else cz
    xn, yn = cx / zs, cy / zs
    if distorted:
        k1, k2, p1, p2, k3 = P[17], P[18], P[19], P[20], P[21]
        r2 = xn * xn + yn * yn
        radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
        xd = xn * radial + 2 * p1 * xn * yn + p2 * (r2 + 2 * xn * xn)
        yd = yn * radial + p1 * (r2 + 2 * yn * yn) + 2 * p2 * xn * yn
        xn, yn = xd, yd
    return P[12] * xn + P[13] * yn + P[14], P[15] * yn + P[16], cz


@njit(cache=True)
def silhouette_values(link_R: F64, link_p: F64, link: NDArray[np.intp], local: F64, a: F64, b: F64, ra: F64,
                      rb: F64, cams: F64, distorted: NDArray[np.bool_], dist: NDArray[np.float32],
                      roi: NDArray[np.int64], pix: F64, cand: NDArray[np.intp], cap: float) -> F64:
    """The silhouette term's capped values (N, C * P + C * K) for N poses, camera by camera (its distance image
    stays in cache).

    Model samples (``link`` (P,), ``local`` (P, 3), moved by link_R (N, L, 3, 3) / link_p (N, L, 3)) are projected
    into every camera (``cams`` (C, 22) as :func:`_project` reads them, ``distorted`` (C,)), clamped to the camera's
    distance-transform window ``roi`` [u0, v0, width, height] (C, 4), whose values are ``dist[c, :height, :width]``,
    and looked up bilinearly, the clamped length (L1) added; the capsule ends a, b (N, S, 3) with radii ra, rb (S,)
    are projected (radius * fx / depth) and every coverage pixel ``pix`` (C, K, 2) takes its distance to the nearest
    of its candidates ``cand`` (C, K, k) minus the projected radius, 0 inside.  Columns: per camera the P samples,
    then per camera the K pixels; values ``cap tanh(d / cap)``.
    """
    n, n_cam, n_pts = link_R.shape[0], cams.shape[0], link.shape[0]
    n_pix, n_caps = pix.shape[1], a.shape[1]
    k = cand.shape[2]
    out = np.empty((n, n_cam * (n_pts + n_pix)))
    world = np.empty((n, n_pts, 3))
    for s in range(n):
        for q in range(n_pts):
            li = link[q]
            lx, ly, lz = local[q, 0], local[q, 1], local[q, 2]
            for r in range(3):
                world[s, q, r] = (link_R[s, li, r, 0] * lx + link_R[s, li, r, 1] * ly + link_R[s, li, r, 2] * lz
                                  + link_p[s, li, r])
    ends = np.empty((n_caps, 7))                 # per capsule: a, b - a, 1 / |b - a|^2, r_a, r_b - r_a (px)
    for c in range(n_cam):
        P = cams[c]
        dc = distorted[c]
        img = dist[c]
        u0, v0, width, height = float(roi[c, 0]), float(roi[c, 1]), roi[c, 2], roi[c, 3]
        umax, vmax = u0 + width - 1.0, v0 + height - 1.0
        i_max, j_max = max(width - 2, 0), max(height - 2, 0)
        for s in range(n):
            for q in range(n_pts):
                u, v, _ = _project(P, dc, world[s, q, 0], world[s, q, 1], world[s, q, 2])
                uc = min(max(u, u0), umax)
                vc = min(max(v, v0), vmax)
                x, y = uc - u0, vc - v0
                i, j = min(int(x), i_max), min(int(y), j_max)
                fu, fv = x - i, y - j
                i1, j1 = min(i + 1, width - 1), min(j + 1, height - 1)
                val = ((img[j, i] * (1 - fu) + img[j, i1] * fu) * (1 - fv)
                       + (img[j1, i] * (1 - fu) + img[j1, i1] * fu) * fv)
                val += abs(u - uc) + abs(v - vc)
                out[s, c * n_pts + q] = cap * np.tanh(val / cap) if val > 0.0 else 0.0
        if n_pix == 0:
            continue
        f = P[12]
        base = n_cam * n_pts + c * n_pix
        for s in range(n):
            for j in range(n_caps):
                ua, va, za = _project(P, dc, a[s, j, 0], a[s, j, 1], a[s, j, 2])
                ub, vb, zb = _project(P, dc, b[s, j, 0], b[s, j, 1], b[s, j, 2])
                abx, aby = ub - ua, vb - va
                r0 = ra[j] * f / max(za, 1e-3)
                ends[j, 0], ends[j, 1], ends[j, 2], ends[j, 3] = ua, va, abx, aby
                ends[j, 4] = 1.0 / max(abx * abx + aby * aby, 1e-9)
                ends[j, 5], ends[j, 6] = r0, rb[j] * f / max(zb, 1e-3) - r0
            for p in range(n_pix):
                px, py = pix[c, p, 0], pix[c, p, 1]
                best = 1e30
                for jj in range(k):
                    g = ends[cand[c, p, jj]]
                    wx, wy = px - g[0], py - g[1]
                    t = min(max((wx * g[2] + wy * g[3]) * g[4], 0.0), 1.0)
                    dx, dy = wx - t * g[2], wy - t * g[3]
                    d = np.sqrt(dx * dx + dy * dy) - (g[5] + t * g[6])
                    if d < best:
                        best = d
                        if best <= 0.0:                  # covered: the value is 0 whatever the other candidates
                            break
                out[s, base + p] = cap * np.tanh(best / cap) if best > 0.0 else 0.0
    return out


@njit(cache=True)
def nearest_capsules_2d(pix: F64, caps: F64, k: int) -> NDArray[np.intp]:
    """The ``k`` projected capsules ``caps`` (C, S, 6) [u_a, v_a, u_b, v_b, r_a, r_b] nearest to every pixel ``pix``
    (C, K, 2) (2D distance minus the radius, 0 inside; ties to the lower index), (C, K, k) nearest first: the
    coverage pixels' candidates of a frame."""
    n_cam, n_pix, n_caps = pix.shape[0], pix.shape[1], caps.shape[1]
    out = np.empty((n_cam, n_pix, k), dtype=np.intp)
    d = np.empty(n_caps)
    seg = np.empty((n_caps, 7))                  # per capsule: a, b - a, 1 / |b - a|^2, r_a, r_b - r_a
    for c in range(n_cam):
        for j in range(n_caps):
            g = caps[c, j]
            abx, aby = g[2] - g[0], g[3] - g[1]
            seg[j, 0], seg[j, 1], seg[j, 2], seg[j, 3] = g[0], g[1], abx, aby
            seg[j, 4] = 1.0 / max(abx * abx + aby * aby, 1e-9)
            seg[j, 5], seg[j, 6] = g[4], g[5] - g[4]
        for p in range(n_pix):
            px, py = pix[c, p, 0], pix[c, p, 1]
            for j in range(n_caps):
                wx, wy = px - seg[j, 0], py - seg[j, 1]
                t = min(max((wx * seg[j, 2] + wy * seg[j, 3]) * seg[j, 4], 0.0), 1.0)
                dx, dy = wx - t * seg[j, 2], wy - t * seg[j, 3]
                d[j] = max(np.sqrt(dx * dx + dy * dy) - (seg[j, 5] + t * seg[j, 6]), 0.0)
            for i in range(k):
                best = 0
                for j in range(1, n_caps):
                    if d[j] < d[best]:
                        best = j
                out[c, p, i] = best
                d[best] = np.inf
    return out


@njit(cache=True)
def pixels_and_box(img: NDArray[np.uint8]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Flat (row-major) indices of the non-zero pixels of an image, and their bounding box [u0, v0, u1, v1]
    (inclusive; [0, 0, -1, -1] when there are none), in one pass."""
    h, w = img.shape
    idx = np.empty(h * w, dtype=np.int64)
    box = np.array([w, h, -1, -1], dtype=np.int64)
    n = 0
    for v in range(h):
        for u in range(w):
            if img[v, u] != 0:
                idx[n] = v * w + u
                n += 1
                if u < box[0]:
                    box[0] = u
                if u > box[2]:
                    box[2] = u
                if v < box[1]:
                    box[1] = v
                box[3] = v
    if n == 0:
        box[0], box[1] = 0, 0
    return idx[:n].copy(), box


@njit(cache=True)
def splat_points(centres: F64, cams: F64, distorted: NDArray[np.bool_], heights: NDArray[np.int64],
                 widths: NDArray[np.int64]) -> tuple[NDArray[np.uint8], F64]:
    """Every point (M, 3) in front of a camera (depth > 1 mm) set at its rounded pixel in that camera's image
    (``cams`` (C, 22) as :func:`_project` reads them): images (C, max height, max width) uint8 0/1 (camera c uses
    [:heights[c], :widths[c]]) and the nearest depth in front per camera (inf when none)."""
    n_cam = cams.shape[0]
    img = np.zeros((n_cam, heights.max(), widths.max()), dtype=np.uint8)
    zmin = np.full(n_cam, np.inf)
    for c in range(n_cam):
        P = cams[c]
        dc = distorted[c]
        h, w = heights[c], widths[c]
        for m in range(centres.shape[0]):
            u, v, z = _project(P, dc, centres[m, 0], centres[m, 1], centres[m, 2])
            if not z > 1e-3:
                continue
            if z < zmin[c]:
                zmin[c] = z
            ur, vr = np.rint(u), np.rint(v)
            if 0 <= ur < w and 0 <= vr < h:
                img[c, int(vr), int(ur)] = 1
    return img, zmin


@njit(cache=True)
def surface_cells(occ: NDArray[np.bool_]) -> NDArray[np.intp]:
    """(K, 3) indices, in C order, of the occupied cells of a boolean grid that miss at least one of their 6 face
    neighbours (beyond the grid counts as empty)."""
    nx, ny, nz = occ.shape
    keep = np.zeros(occ.shape, dtype=np.bool_)
    count = 0
    for i in range(nx):
        for j in range(ny):
            for k in range(nz):
                if not occ[i, j, k]:
                    continue
                inner = (0 < i < nx - 1 and 0 < j < ny - 1 and 0 < k < nz - 1 and occ[i - 1, j, k]
                         and occ[i + 1, j, k] and occ[i, j - 1, k] and occ[i, j + 1, k] and occ[i, j, k - 1]
                         and occ[i, j, k + 1])
                if not inner:
                    keep[i, j, k] = True
                    count += 1
    out = np.empty((count, 3), dtype=np.intp)
    m = 0
    for i in range(nx):
        for j in range(ny):
            for k in range(nz):
                if keep[i, j, k]:
                    out[m, 0], out[m, 1], out[m, 2] = i, j, k
                    m += 1
    return out


@njit(cache=True)
def whitened_deviations(y: F64, w: F64, sr: F64) -> tuple[F64, F64]:
    """The weighted mean ``zp = w @ y`` (m,) of measurement rows y (D, m) and their deviations scaled per column,
    ``(y - zp) * sr`` (D, m), in two passes over y (the UKF update's whitened innovations)."""
    rows, m = y.shape
    zp = np.zeros(m)
    for r in range(rows):
        wr = w[r]
        for j in range(m):
            zp[j] += wr * y[r, j]
    dh = np.empty((rows, m))
    for r in range(rows):
        for j in range(m):
            dh[r, j] = (y[r, j] - zp[j]) * sr[j]
    return zp, dh


def warm_up() -> None:
    """Call every kernel of the tracker's per-frame path once on tiny inputs of the dtypes it passes, so that
    compiling (first run after a change, a few seconds) or loading the cached machine code (later runs, well under a
    second) happens at start-up and not on the first frame."""
    f64, ip = np.float64, np.intp
    frozen = np.zeros((1, 3), f64)
    frozen.setflags(write=False)                       # a VoxelCloud's centres are read-only: their own variant
    for pts in (np.zeros((1, 3), f64), frozen):
        bounds(pts)
        rasterize(pts, np.zeros(3, f64), 1.0, np.ones(3, dtype=np.int64))
    edt(np.ones((2, 2, 2), dtype=np.bool_), 1.0, 0.5)
    surface_cells(np.ones((2, 2, 2), np.bool_))
    splat_points(np.zeros((1, 3), f64), np.zeros((1, 22), f64), np.zeros(1, np.bool_), np.ones(1, np.int64),
                 np.ones(1, np.int64))
    pixels_and_box(np.ones((2, 2), np.uint8))
    nearest_capsules_2d(np.zeros((1, 1, 2), f64), np.ones((1, 1, 6), f64), 1)
    frames_R, frames_p = np.zeros((1, 1, 3, 3), f64), np.zeros((1, 1, 3), f64)
    field_residuals(frames_R, frames_p, np.zeros(1, ip), np.zeros((1, 3), f64), np.zeros((2, 2, 2), f64),
                    np.zeros(3, f64), np.ones(3, f64), 1.0, 1.0)
    silhouette_values(frames_R, frames_p, np.zeros(1, ip), np.zeros((1, 3), f64), np.zeros((1, 1, 3), f64),
                      np.ones((1, 1, 3), f64), np.ones(1, f64), np.ones(1, f64), np.zeros((1, 22), f64),
                      np.zeros(1, np.bool_), np.zeros((1, 2, 2), np.float32), np.array([[0, 0, 2, 2]], np.int64),
                      np.zeros((1, 1, 2), f64), np.zeros((1, 1, 1), ip), 1.0)
    capsule_distances(np.zeros((1, 3), f64), np.zeros((1, 1, 3), f64), np.ones((1, 1, 3), f64), np.ones(1, f64),
                      np.ones(1, f64), np.zeros((1, 1), ip))
    whitened_deviations(np.zeros((1, 2), f64), np.ones(1, f64), np.ones(2, f64))
