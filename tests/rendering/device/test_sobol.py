"""Owen-scrambled Sobol sampler: net properties, determinism, and lower integration error."""

from __future__ import annotations

import numpy as np
import warp as wp

from warp_rt.rendering.device.sobol import (
    REVERSED_DIRECTIONS,
    ld_sample,
    ld_sample4,
    pixel_seed,
    sobol_directions,
    sobol_u32,
)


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


# --- ld_sample against an independent transcription of its formula -------------------------------------------
# Burley 2020 as the original code wrote it: nested_uniform_scramble(sobol_u32(nested_uniform_scramble(i, gs), k),
# hash_combine(gs, k + 1)), with four bit reversals per value; warp_rt's ld_sample / ld_sample4 take shortcuts
# (two reversals, a group computed once) that must give the same bits.

_M32 = np.uint64(0xFFFFFFFF)


def _u32(x):
    return np.asarray(x, np.uint64) & _M32


def _np_reverse_bits(x):
    x = _u32(x)
    out = np.zeros_like(x)
    for b in range(32):
        out |= ((x >> np.uint64(b)) & np.uint64(1)) << np.uint64(31 - b)
    return out


def _np_hash_u32(x):
    x = _u32(x)
    x ^= x >> np.uint64(16)
    x = _u32(x * np.uint64(0x7FEB352D))
    x ^= x >> np.uint64(15)
    x = _u32(x * np.uint64(0x846CA68B))
    return x ^ (x >> np.uint64(16))


def _np_hash_combine(seed, v):
    seed, v = _u32(seed), _u32(v)
    return seed ^ _u32(v + np.uint64(0x9E3779B9) + _u32(seed << np.uint64(6)) + (seed >> np.uint64(2)))


def _np_scramble(x, seed):
    x = _np_reverse_bits(x)
    x ^= _u32(x * np.uint64(0x3D20ADEA))
    x = _u32(x + seed)
    x = _u32(x * ((seed >> np.uint64(16)) | np.uint64(1)))
    x ^= _u32(x * np.uint64(0x05526C56))
    x ^= _u32(x * np.uint64(0x53A22864))
    return _np_reverse_bits(x)


def _np_sobol(index, k):
    dirs = sobol_directions().astype(np.uint64)
    index = _u32(index)
    x = np.zeros_like(index)
    for b in range(32):
        x ^= np.where((index >> np.uint64(b)) & np.uint64(1), dirs[k][b], np.uint64(0))
    return x


def np_ld_sample(pix_seed, index, dim):
    """ld_sample's value in numpy (uint32 arithmetic in uint64, masked), elementwise over equal-shaped arrays."""
    dim = np.asarray(dim, np.int64)
    group = dim // 4
    k = dim - 4 * group
    gs = _np_hash_u32(_np_hash_combine(pix_seed, group))
    shuffled = _np_scramble(index, gs)
    x = np.zeros_like(shuffled)
    for kk in range(4):
        x = np.where(k == kk, _np_sobol(shuffled, kk), x)
    x = _np_scramble(x, _np_hash_combine(gs, k + 1))
    return ((x >> np.uint64(8)).astype(np.float64) * (1.0 / 16777216.0)).astype(np.float32)


@wp.kernel
def ld_values_kernel(seeds: wp.array(dtype=wp.uint32), index: wp.array(dtype=int), dims: int,
                     one: wp.array2d(dtype=float), four: wp.array2d(dtype=float)):
    i = wp.tid()
    for d in range(dims):
        one[i, d] = ld_sample(seeds[i], index[i], d)
    for g in range(dims // 4):
        v = ld_sample4(seeds[i], index[i], g)
        for j in range(4):
            four[i, 4 * g + j] = v[j]


def test_ld_sample_and_groups_of_four_match_the_formula_bit_for_bit():
    """Random pixel seeds, sample indices from 0 to 2^31 - 1 and 32 dimensions (8 groups): ld_sample and
    ld_sample4 give the numpy transcription's float32 exactly."""
    rng = np.random.default_rng(31)
    n, dims = 4096, 32
    seeds = rng.integers(0, 2**32, n, dtype=np.uint64).astype(np.uint32)
    index = np.concatenate([np.arange(64), rng.integers(0, 2**31, n - 65), [2**31 - 1]]).astype(np.int32)
    one = wp.zeros((n, dims), dtype=float, device="cpu")
    four = wp.zeros((n, dims), dtype=float, device="cpu")
    wp.launch(ld_values_kernel, dim=n, inputs=[wp.array(seeds, dtype=wp.uint32, device="cpu"),
                                               wp.array(index, dtype=int, device="cpu"), dims, one, four],
              device="cpu")
    d = np.broadcast_to(np.arange(dims), (n, dims))
    expected = np_ld_sample(seeds.astype(np.uint64)[:, None], index.astype(np.uint64)[:, None], d)
    np.testing.assert_array_equal(one.numpy(), expected)
    np.testing.assert_array_equal(four.numpy(), expected)


def test_reversed_directions_are_the_reversed_matrix():
    """Row k, entry c of REVERSED_DIRECTIONS is reverse_bits(D_k[31 - c]) (row 0, van der Corput: 1 << (31 - c)),
    and the XOR of row k's entries over the set bits of z is reverse_bits(sobol_u32(reverse_bits(z), k))."""
    rev = REVERSED_DIRECTIONS.astype(np.uint64)
    dirs = sobol_directions().astype(np.uint64)
    np.testing.assert_array_equal(rev, _np_reverse_bits(dirs[:, ::-1]))
    np.testing.assert_array_equal(rev[0], [1 << (31 - c) for c in range(32)])
    z = np.uint64(0xB5E3A1C7)
    for k in range(4):
        bits = [(int(z) >> c) & 1 for c in range(32)]
        acc = np.uint64(0)
        for c in range(32):
            if bits[c]:
                acc ^= rev[k][c]
        assert acc == _np_reverse_bits(_np_sobol(_np_reverse_bits(z), k))
