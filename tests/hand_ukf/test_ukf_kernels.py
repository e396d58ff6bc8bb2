"""The compiled kernels against the numpy/scipy expressions they replace (seeded random inputs)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from hand_msgs_py.camera import Intrinsics, project_camera_points
from hand_ukf.kernels import (
    bounds,
    capsule_distances,
    edt,
    field_residuals,
    nearest_capsules_2d,
    pixels_and_box,
    rasterize,
    silhouette_values,
    splat_points,
    surface_cells,
    trilinear,
    whitened_deviations,
)
from hand_ukf.model import seg_dist, soft_cap
from hand_ukf.silhouette_obs import camera_arrays, interior


def _seg2d(p: np.ndarray, a: np.ndarray, b: np.ndarray, ra: np.ndarray, rb: np.ndarray) -> np.ndarray:
    """2D distance from points p to tapered segments (a, b, ra, rb) minus the radius, 0 inside; broadcasting."""
    abx, aby = b[..., 0] - a[..., 0], b[..., 1] - a[..., 1]
    wx, wy = p[..., 0] - a[..., 0], p[..., 1] - a[..., 1]
    t = np.clip((wx * abx + wy * aby) / np.maximum(abx * abx + aby * aby, 1e-9), 0.0, 1.0)
    dx, dy = wx - t * abx, wy - t * aby
    return np.maximum(np.sqrt(dx * dx + dy * dy) - (ra + t * (rb - ra)), 0.0)


def _frames(rng: np.random.Generator, n: int, links: int) -> tuple[np.ndarray, np.ndarray]:
    """Random rigid link frames (n, links, 3, 3) and origins (n, links, 3)."""
    q, _ = np.linalg.qr(rng.normal(size=(n * links, 3, 3)))
    return q.reshape(n, links, 3, 3), rng.uniform(-0.05, 0.05, (n, links, 3))


def _cameras(rng: np.random.Generator, n: int) -> tuple[list[Intrinsics], np.ndarray, np.ndarray]:
    """n cameras 0.5 m from the origin looking at it, 64 x 48 px; the last one with plumb_bob distortion."""
    intr, rots, ts = [], [], []
    for c in range(n):
        z = -rng.normal(size=3)
        z /= np.linalg.norm(z)
        x = np.cross(z, [0.0, 0.0, 1.0])
        x /= np.linalg.norm(x)
        r = np.stack([x, np.cross(z, x), z])                     # rows: the optical axes in the world
        rots.append(r)
        ts.append(-r @ (-0.5 * z))
        d = [0.1, -0.05, 0.001, -0.002, 0.01] if c == n - 1 else [0.0] * 5
        intr.append(Intrinsics(64, 48, np.array([[60.0, 0.2, 31.5], [0.0, 61.0, 23.5], [0.0, 0.0, 1.0]]), d))
    return intr, np.stack(rots), np.stack(ts)


@pytest.mark.parametrize("shape,p", [((30, 25, 40), 0.02), ((5, 1, 7), 0.3), ((40, 30, 50), 0.001), ((3, 1, 1), 0.5)])
def test_ukf_kernel_edt_equals_scipy(shape: tuple[int, int, int], p: float) -> None:
    occ = np.random.default_rng(0).uniform(size=shape) < p
    occ.flat[0] = True
    ref = ndimage.distance_transform_edt(~occ, sampling=0.004)
    np.testing.assert_allclose(edt(~occ, 0.004), ref, atol=1e-15)
    np.testing.assert_allclose(edt(~occ, 0.004, 0.002), ref - 0.002, atol=1e-15)


def test_ukf_kernel_capsule_distances_equal_numpy() -> None:
    rng = np.random.default_rng(2)
    N, S, M, k = 4, 9, 13, 3
    vox = rng.uniform(0, 0.1, (M, 3))
    a, b = rng.uniform(0, 0.1, (N, S, 3)), rng.uniform(0, 0.1, (N, S, 3))
    ra, rb = rng.uniform(0.005, 0.02, S), rng.uniform(0.005, 0.02, S)
    cand = rng.integers(0, S, (M, k))
    ref = seg_dist(vox[None, :, None, :], a[:, cand], b[:, cand], ra[cand][None], rb[cand][None]).min(axis=2)
    np.testing.assert_allclose(capsule_distances(vox, a, b, ra, rb, cand), ref, atol=1e-12)


def test_ukf_model_nearest_capsule_distance_equals_numpy_over_every_capsule() -> None:
    """The initialization's voxel -> model term (compiled, every capsule a candidate) against the broadcast numpy
    expression it replaces, on a real profile's capsules at random wrist poses, voxels read-only as in a cloud."""
    from hand_msgs_py.profile import builtin_profile
    from hand_ukf.model import HandModel

    model = HandModel(builtin_profile("user1"))
    rng = np.random.default_rng(4)
    wrist = np.concatenate([rng.normal(0.0, 0.01, (16, 3)), rng.normal(0.0, 0.4, (16, 3))], axis=1)
    poses = model.poses(rng.uniform(0.0, 0.5, (16, 29)), wrist)
    pts = rng.normal(0.0, 0.05, (200, 3))
    pts.setflags(write=False)
    c = model.caps
    ref = seg_dist(pts[None, :, None, :], poses.a[:, None], poses.b[:, None], c.ra[None, None],
                   c.rb[None, None]).min(axis=2)
    got = model.nearest_capsule_distance(pts, poses)
    assert got.shape == (16, 200) and (got == 0.0).any() and (got > 0.0).any()
    np.testing.assert_allclose(got, ref, atol=1e-12)


def test_ukf_kernel_rasterize_counts_like_bincount() -> None:
    rng = np.random.default_rng(3)
    pts = (rng.integers(0, 20, (500, 3)) + 0.5) * 0.002                    # a 2 mm lattice
    lo, cell = np.zeros(3), 0.004
    shape = np.array([10, 10, 10], dtype=np.int64)
    idx = np.floor(pts / cell + 1e-6).astype(np.int64)
    ref = np.bincount((idx[:, 0] * 10 + idx[:, 1]) * 10 + idx[:, 2], minlength=1000)
    np.testing.assert_array_equal(rasterize(pts, lo, cell, shape), ref)
    assert rasterize(pts, lo, cell, np.array([5, 5, 5], dtype=np.int64)).sum() < len(pts)   # outside: skipped
    lo_k, hi_k = bounds(pts)
    np.testing.assert_array_equal(lo_k, pts.min(axis=0))
    np.testing.assert_array_equal(hi_k, pts.max(axis=0))


@pytest.mark.parametrize("shape", [(43, 44, 31), (1, 5, 3), (2, 2, 2)])
def test_ukf_kernel_trilinear_equals_map_coordinates(shape: tuple[int, int, int]) -> None:
    rng = np.random.default_rng(4)
    field = rng.normal(size=shape)
    coords = rng.uniform(-2.0, max(shape) + 2.0, (3000, 3))               # inside and beyond every face
    np.testing.assert_allclose(trilinear(field, coords),
                               ndimage.map_coordinates(field, coords.T, order=1, mode="nearest"), atol=1e-12)


def test_ukf_kernel_field_residuals_equal_numpy() -> None:
    """Samples moved by their links, looked up in a distance field (the grid box distance added beyond it),
    clipped at 0 and soft-capped."""
    rng = np.random.default_rng(5)
    N, L, P = 3, 4, 50
    link_R, link_p = _frames(rng, N, L)
    link = np.sort(rng.integers(0, L, P))
    local = rng.uniform(-0.03, 0.03, (P, 3))
    field = rng.normal(0.0, 0.01, (9, 8, 7))
    lo, cell = np.array([-0.02, -0.02, -0.02]), 0.005
    hi = lo + np.array(field.shape) * cell
    world = np.einsum("npij,pj->npi", link_R[:, link], local) + link_p[:, link]
    p = world.reshape(-1, 3)
    v = ndimage.map_coordinates(field, ((p - lo) / cell - 0.5).T, order=1, mode="nearest")
    out = np.maximum(lo - p, 0.0) + np.maximum(p - hi, 0.0)
    ref = soft_cap(np.maximum(v + np.linalg.norm(out, axis=1), 0.0), 0.02).reshape(N, P)
    assert (np.linalg.norm(out, axis=1) > 0).any() and (ref == 0).any()   # beyond the box and inside, both seen
    np.testing.assert_allclose(field_residuals(link_R, link_p, link, local, field, lo, hi, cell, 0.02), ref,
                               atol=1e-12)


def test_ukf_kernel_silhouette_values_equal_numpy() -> None:
    """Samples projected into every camera (one distorted), looked up bilinearly in each camera's distance window
    (the L1 distance to the window added beyond it); coverage pixels against the nearest of their candidate
    capsules; both soft-capped, camera-major columns."""
    rng = np.random.default_rng(6)
    N, L, P, S, C, K, k = 3, 4, 20, 5, 3, 30, 2
    intr, rot, t = _cameras(rng, C)
    cams = camera_arrays(intr, rot, t)
    link_R, link_p = _frames(rng, N, L)
    link = np.sort(rng.integers(0, L, P))
    local = rng.uniform(-0.06, 0.06, (P, 3))
    a, b = rng.uniform(-0.05, 0.05, (N, S, 3)), rng.uniform(-0.05, 0.05, (N, S, 3))
    ra, rb = rng.uniform(0.005, 0.01, S), rng.uniform(0.005, 0.01, S)
    roi = np.array([[0, 0, 64, 48], [10, 5, 30, 20], [3, 7, 50, 33]], dtype=np.int64)   # whole image and windows
    dist = np.zeros((C, 48, 64), np.float32)
    for c in range(C):
        w, h = roi[c, 2:]
        dist[c, :h, :w] = np.maximum(rng.normal(1.0, 2.0, (h, w)), 0.0)
    pix = rng.uniform(0, 60, (C, K, 2))
    cand = rng.integers(0, S, (C, K, k))
    for c in range(C):                                  # half of the pixels on an end of a candidate of pose 0
        ends = project_camera_points(intr[c], a[0] @ rot[c].T + t[c])
        pix[c, :K // 2] = ends[cand[c, :K // 2, 0]]
    got = silhouette_values(link_R, link_p, link, local, a, b, ra, rb, cams.packed, cams.distorted, dist, roi, pix,
                            cand, 5.0)

    world = np.einsum("npij,pj->npi", link_R[:, link], local) + link_p[:, link]
    ref = np.zeros((N, C * (P + K)))
    for c in range(C):
        uv = project_camera_points(intr[c], world @ rot[c].T + t[c])             # (N, P, 2)
        u0, v0, w, h = roi[c]
        uc, vc = np.clip(uv[..., 0], u0, u0 + w - 1), np.clip(uv[..., 1], v0, v0 + h - 1)
        look = ndimage.map_coordinates(dist[c, :h, :w].astype(float), [(vc - v0).ravel(), (uc - u0).ravel()],
                                       order=1, mode="nearest").reshape(N, P)
        ref[:, c * P:(c + 1) * P] = look + np.abs(uv[..., 0] - uc) + np.abs(uv[..., 1] - vc)
        pc_a, pc_b = a @ rot[c].T + t[c], b @ rot[c].T + t[c]
        ua, ub = project_camera_points(intr[c], pc_a), project_camera_points(intr[c], pc_b)
        f = intr[c].K[0, 0]
        pra, prb = ra * f / np.maximum(pc_a[..., 2], 1e-3), rb * f / np.maximum(pc_b[..., 2], 1e-3)
        sel = cand[c]                                                          # (K, k)
        d = _seg2d(pix[c][None, :, None, :], ua[:, sel], ub[:, sel], pra[:, sel], prb[:, sel]).min(axis=2)
        ref[:, C * P + c * K:C * P + (c + 1) * K] = d
    assert (ref[:, :C * P] > 0).any() and (ref[:, C * P:] == 0).any() and (ref[:, C * P:] > 0).any()
    np.testing.assert_allclose(got, soft_cap(ref, 5.0), atol=1e-9)


def test_ukf_kernel_nearest_capsules_2d_are_the_k_nearest() -> None:
    rng = np.random.default_rng(8)
    C, K, S, k = 2, 40, 9, 3
    pix = rng.uniform(0, 50, (C, K, 2))
    caps = np.concatenate([rng.uniform(0, 50, (C, S, 4)), rng.uniform(1, 8, (C, S, 2))], axis=2)
    caps[0, 0, 2:4] = caps[0, 0, 0:2]                                     # a degenerate (point) capsule
    d = _seg2d(pix[:, :, None, :], caps[:, None, :, 0:2], caps[:, None, :, 2:4], caps[:, None, :, 4],
               caps[:, None, :, 5])                                        # (C, K, S)
    got = nearest_capsules_2d(pix, caps, k)
    assert got.shape == (C, K, k)
    chosen = np.sort(np.take_along_axis(d, got, axis=2), axis=2)
    np.testing.assert_allclose(chosen, np.sort(d, axis=2)[:, :, :k], atol=1e-12)
    assert all(len(set(row)) == k for row in got.reshape(-1, k))          # k distinct capsules


def test_ukf_kernel_pixels_boxes_surfaces_and_splats() -> None:
    rng = np.random.default_rng(9)
    img = (rng.uniform(size=(30, 40)) < 0.05).astype(np.uint8)
    idx, box = pixels_and_box(img)
    np.testing.assert_array_equal(idx, np.flatnonzero(img))
    ys, xs = np.nonzero(img)
    np.testing.assert_array_equal(box, [xs.min(), ys.min(), xs.max(), ys.max()])
    assert pixels_and_box(np.zeros((3, 4), np.uint8))[0].size == 0
    occ = rng.uniform(size=(12, 10, 9)) < 0.6
    np.testing.assert_array_equal(surface_cells(occ), np.argwhere(occ & ~interior(occ)))
    intr, rot, t = _cameras(rng, 3)
    cams = camera_arrays(intr, rot, t)
    pts = rng.uniform(-0.08, 0.08, (400, 3))
    imgs, zmin = splat_points(pts, cams.packed, cams.distorted, cams.heights, cams.widths)
    for c in range(3):
        pc = pts @ rot[c].T + t[c]
        front = pc[:, 2] > 1e-3
        uv = np.rint(project_camera_points(intr[c], pc[front])).astype(np.int64)
        ok = (uv[:, 0] >= 0) & (uv[:, 0] < 64) & (uv[:, 1] >= 0) & (uv[:, 1] < 48)
        ref = np.zeros((48, 64), np.uint8)
        ref[uv[ok, 1], uv[ok, 0]] = 1
        np.testing.assert_array_equal(imgs[c], ref)
        assert zmin[c] == pytest.approx(pc[front, 2].min())


def test_ukf_kernel_whitened_deviations_equal_numpy() -> None:
    rng = np.random.default_rng(10)
    y, w, sr = rng.normal(size=(7, 50)), rng.normal(size=7), rng.uniform(1, 3, 50)
    zp, dh = whitened_deviations(y, w, sr)
    np.testing.assert_allclose(zp, w @ y, atol=1e-12)
    np.testing.assert_allclose(dh, (y - w @ y) * sr, atol=1e-12)
