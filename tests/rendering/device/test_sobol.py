"""Owen-scrambled Sobol sampler: net properties, determinism, and lower integration error."""

from __future__ import annotations

import numpy as np
import warp as wp

from warp_rt.rendering.device.sobol import ld_sample, pixel_seed, sobol_directions, sobol_u32


@wp.kernel
def ld_kernel(seed: int, n: int, dims: int, out: wp.array3d(dtype=float)):
    """Launch with dim=(pixels, n): out[pixel, i, d]."""
    p, i = wp.tid()
    s = pixel_seed(seed, p)
    for d in range(dims):
        out[p, i, d] = ld_sample(s, i, d)


@wp.kernel
def raw_kernel(n: int, out: wp.array2d(dtype=wp.uint32)):
    i = wp.tid()
    for d in range(4):
        out[i, d] = sobol_u32(wp.uint32(i), d)


@wp.kernel
def pcg_kernel(seed: int, n: int, dims: int, out: wp.array3d(dtype=float)):
    p, i = wp.tid()
    rng = wp.rand_init(seed, (p * n + i) * dims)
    for d in range(dims):
        out[p, i, d] = wp.randf(rng)


def ld_points(pixels: int, n: int, dims: int, seed: int = 3) -> np.ndarray:
    out = wp.zeros((pixels, n, dims), dtype=float, device="cpu")
    wp.launch(ld_kernel, dim=(pixels, n), inputs=[seed, n, dims, out], device="cpu")
    return out.numpy().astype(np.float64)


def test_unscrambled_sobol_matches_known_points():
    """The first 2D Sobol points in binary (not Gray-code) order, as Burley's code generates them."""
    out = wp.zeros((8, 4), dtype=wp.uint32, device="cpu")
    wp.launch(raw_kernel, dim=8, inputs=[8, out], device="cpu")
    pts = out.numpy().astype(np.float64) / 2**32
    np.testing.assert_allclose(pts[:5, 0], [0, 0.5, 0.25, 0.75, 0.125])
    np.testing.assert_allclose(pts[:5, 1], [0, 0.5, 0.75, 0.25, 0.625])
    assert sobol_directions().dtype == np.uint32


def test_every_dimension_is_stratified():
    """Each coordinate of the first 2^k samples puts exactly one sample in each 1/2^k interval."""
    n = 64
    pts = ld_points(4, n, 10)
    for p in range(4):
        for d in range(10):
            bins = np.floor(pts[p, :, d] * n).astype(int)
            assert sorted(bins) == list(range(n)), (p, d)


def test_pairs_form_nets():
    """(0, m, 2)-nets in dims (0,1) and their padded copy (4,5); dims (2,3) of Sobol are a (1, m, 2)-net.

    In a (t, m, 2)-net of 2^m points every 2^a x 2^b box with a + b = m - t holds exactly 2^t points;
    Owen scrambling preserves this.
    """
    m = 8
    n = 2**m
    pts = ld_points(2, n, 6)
    for (dx, dy), t in (((0, 1), 0), ((4, 5), 0), ((2, 3), 1)):
        for a in range(m - t + 1):
            b = m - t - a
            ix = np.floor(pts[0, :, dx] * 2**a).astype(int)
            iy = np.floor(pts[0, :, dy] * 2**b).astype(int)
            counts = np.bincount(ix * 2**b + iy, minlength=2 ** (m - t))
            assert np.all(counts == 2**t), (dx, dy, a)


def test_pixels_are_decorrelated_and_in_range():
    pts = ld_points(64, 16, 4)
    assert pts.min() >= 0.0 and pts.max() < 1.0
    firsts = pts[:, 0, 0]
    assert len(np.unique(firsts)) == 64  # each pixel gets its own scramble
    assert abs(np.corrcoef(pts[:, 0, 0], pts[:, 0, 1])[0, 1]) < 0.35


def test_lower_error_than_independent_samples():
    """Integrate a smooth 2D function: RMSE over pixels at 64 spp is far below independent sampling."""
    pixels, n = 256, 64
    def f(x, y):
        return np.exp(-((x - 0.3) ** 2 + (y - 0.6) ** 2) * 4.0)

    g = np.linspace(0.0, 1.0, 2001)  # reference by a fine trapezoid rule
    gx, gy = np.meshgrid(g, g)
    exact = np.trapezoid(np.trapezoid(f(gx, gy), g, axis=1), g)
    ld = ld_points(pixels, n, 2)
    out = wp.zeros((pixels, n, 2), dtype=float, device="cpu")
    wp.launch(pcg_kernel, dim=(pixels, n), inputs=[5, n, 2, out], device="cpu")
    iid = out.numpy().astype(np.float64)
    err_ld = np.sqrt(np.mean((f(ld[..., 0], ld[..., 1]).mean(1) - exact) ** 2))
    err_iid = np.sqrt(np.mean((f(iid[..., 0], iid[..., 1]).mean(1) - exact) ** 2))
    assert err_ld < err_iid / 5.0, (err_ld, err_iid)
