"""The compiled kernels against the numpy/scipy expressions they replace (seeded random inputs)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from hand_ukf.kernels import capsule_distances, coverage_distances, edt, rasterize, trilinear
from hand_ukf.model import seg_dist
from hand_ukf.silhouette_obs import SilhouetteTerm


@pytest.mark.parametrize("shape,p", [((30, 25, 40), 0.02), ((5, 1, 7), 0.3), ((40, 30, 50), 0.001), ((3, 1, 1), 0.5)])
def test_ukf_kernel_edt_equals_scipy(shape: tuple[int, int, int], p: float) -> None:
    occ = np.random.default_rng(0).uniform(size=shape) < p
    occ.flat[0] = True
    np.testing.assert_allclose(edt(~occ, 0.004), ndimage.distance_transform_edt(~occ, sampling=0.004), atol=1e-15)


def test_ukf_kernel_coverage_distances_equal_numpy() -> None:
    rng = np.random.default_rng(1)
    C, N, S, K, k = 3, 5, 7, 11, 3
    pix = rng.uniform(0, 50, (C, K, 2))
    caps = np.concatenate([rng.uniform(0, 50, (C, N, S, 4)), rng.uniform(1, 5, (C, N, S, 2))], axis=3)
    caps[0, 0, 0, 2:4] = caps[0, 0, 0, 0:2]                                 # a degenerate (point) capsule
    cand = rng.integers(0, S, (C, K, k))
    g = caps[np.arange(C)[:, None, None, None], np.arange(N)[None, :, None, None], cand[:, None]]
    ref = SilhouetteTerm._seg2d(pix[:, :, None, :][:, None], g[..., 0:2], g[..., 2:4], g[..., 4],
                                g[..., 5]).min(axis=3)
    np.testing.assert_allclose(coverage_distances(pix, caps, cand), ref.transpose(1, 0, 2).reshape(N, -1),
                               atol=1e-12)


def test_ukf_kernel_capsule_distances_equal_numpy() -> None:
    rng = np.random.default_rng(2)
    N, S, M, k = 4, 9, 13, 3
    vox = rng.uniform(0, 0.1, (M, 3))
    a, b = rng.uniform(0, 0.1, (N, S, 3)), rng.uniform(0, 0.1, (N, S, 3))
    ra, rb = rng.uniform(0.005, 0.02, S), rng.uniform(0.005, 0.02, S)
    cand = rng.integers(0, S, (M, k))
    ref = seg_dist(vox[None, :, None, :], a[:, cand], b[:, cand], ra[cand][None], rb[cand][None]).min(axis=2)
    np.testing.assert_allclose(capsule_distances(vox, a, b, ra, rb, cand), ref, atol=1e-12)


def test_ukf_kernel_rasterize_counts_like_bincount() -> None:
    rng = np.random.default_rng(3)
    pts = (rng.integers(0, 20, (500, 3)) + 0.5) * 0.002                    # a 2 mm lattice
    lo, cell = np.zeros(3), 0.004
    shape = np.array([10, 10, 10], dtype=np.int64)
    idx = np.floor(pts / cell + 1e-6).astype(np.int64)
    ref = np.bincount((idx[:, 0] * 10 + idx[:, 1]) * 10 + idx[:, 2], minlength=1000)
    np.testing.assert_array_equal(rasterize(pts, lo, cell, shape), ref)
    assert rasterize(pts, lo, cell, np.array([5, 5, 5], dtype=np.int64)).sum() < len(pts)   # outside: skipped


@pytest.mark.parametrize("shape", [(43, 44, 31), (1, 5, 3), (2, 2, 2)])
def test_ukf_kernel_trilinear_equals_map_coordinates(shape: tuple[int, int, int]) -> None:
    rng = np.random.default_rng(4)
    field = rng.normal(size=shape)
    coords = rng.uniform(-2.0, max(shape) + 2.0, (3000, 3))               # inside and beyond every face
    np.testing.assert_allclose(trilinear(field, coords),
                               ndimage.map_coordinates(field, coords.T, order=1, mode="nearest"), atol=1e-12)
