"""Owen-scrambled Sobol points (Burley 2020) and the per-pixel random stream.

Brent Burley, "Practical Hash-based Owen Scrambling", JCGT 9(4), 2020: the first
four Sobol dimensions, a nested uniform (Owen) scramble by a hash
(Laine-Karras style), and "padding": every group of four dimensions is a fresh,
independently scrambled and shuffled copy of the 4D sequence.  Owen-scrambled
Sobol has a proven variance of O(N^-3/2) for smooth integrands (Owen 1997),
against O(N^-1) for independent samples.

``ld_sample(pixel_seed, index, dim)`` returns the ``dim``-th coordinate of sample
``index`` of a pixel: a pure function of its arguments, so images do not depend
on the thread count or on how samples are split into passes.
"""

from __future__ import annotations

import numpy as np
import warp as wp


def sobol_directions() -> np.ndarray:
    """[4, 32] uint32 direction numbers of the first four Sobol dimensions (Joe & Kuo 2008)."""
    dirs = np.zeros((4, 32), np.uint64)
    dirs[0] = [1 << (31 - i) for i in range(32)]  # van der Corput
    # dims 1..3: primitive polynomials of degree s with coefficients a and initial m (new-joe-kuo-6.21201)
    params = [(1, 0, [1]), (2, 1, [1, 3]), (3, 1, [1, 3, 1])]
    for d, (s, a, m_init) in enumerate(params, start=1):
        m = list(m_init)
        for k in range(s, 32):
            value = m[k - s] ^ (m[k - s] << s)
            for j in range(1, s):
                value ^= ((a >> (s - 1 - j)) & 1) * (m[k - j] << j)
            m.append(value)
        dirs[d] = [m[k] << (31 - k) for k in range(32)]
    return (dirs & 0xFFFFFFFF).astype(np.uint32)


_K00FF00FF = wp.constant(wp.uint32(0x00FF00FF))
_K05526C56 = wp.constant(wp.uint32(0x05526C56))
_K0F0F0F0F = wp.constant(wp.uint32(0x0F0F0F0F))
_K33333333 = wp.constant(wp.uint32(0x33333333))
_K3D20ADEA = wp.constant(wp.uint32(0x3D20ADEA))
_K53A22864 = wp.constant(wp.uint32(0x53A22864))
_K55555555 = wp.constant(wp.uint32(0x55555555))
_K7FEB352D = wp.constant(wp.uint32(0x7FEB352D))
_K846CA68B = wp.constant(wp.uint32(0x846CA68B))
_K9E3779B9 = wp.constant(wp.uint32(0x9E3779B9))

_DIRS = sobol_directions()
_D0 = wp.constant(wp.types.vector(length=32, dtype=wp.uint32)(*[int(x) for x in _DIRS[0]]))
_D1 = wp.constant(wp.types.vector(length=32, dtype=wp.uint32)(*[int(x) for x in _DIRS[1]]))
_D2 = wp.constant(wp.types.vector(length=32, dtype=wp.uint32)(*[int(x) for x in _DIRS[2]]))
_D3 = wp.constant(wp.types.vector(length=32, dtype=wp.uint32)(*[int(x) for x in _DIRS[3]]))


@wp.func
def reverse_bits(x: wp.uint32) -> wp.uint32:
    x = ((x >> wp.uint32(1)) & _K55555555) | ((x & _K55555555) << wp.uint32(1))
    x = ((x >> wp.uint32(2)) & _K33333333) | ((x & _K33333333) << wp.uint32(2))
    x = ((x >> wp.uint32(4)) & _K0F0F0F0F) | ((x & _K0F0F0F0F) << wp.uint32(4))
    x = ((x >> wp.uint32(8)) & _K00FF00FF) | ((x & _K00FF00FF) << wp.uint32(8))
    return (x >> wp.uint32(16)) | (x << wp.uint32(16))


@wp.func
def hash_u32(x: wp.uint32) -> wp.uint32:
    """A 32-bit integer hash (the 'lowbias32' finaliser of C. Wellons' hash prospector)."""
    x = x ^ (x >> wp.uint32(16))
    x = x * _K7FEB352D
    x = x ^ (x >> wp.uint32(15))
    x = x * _K846CA68B
    x = x ^ (x >> wp.uint32(16))
    return x


@wp.func
def hash_combine(seed: wp.uint32, v: wp.uint32) -> wp.uint32:
    return seed ^ (v + _K9E3779B9 + (seed << wp.uint32(6)) + (seed >> wp.uint32(2)))


@wp.func
def owen_hash(x: wp.uint32, seed: wp.uint32) -> wp.uint32:
    """The hash inside :func:`nested_uniform_scramble` (on bit-reversed coordinates)."""
    x = x ^ (x * _K3D20ADEA)
    x = x + seed
    x = x * ((seed >> wp.uint32(16)) | wp.uint32(1))
    x = x ^ (x * _K05526C56)
    return x ^ (x * _K53A22864)


@wp.func
def nested_uniform_scramble(x: wp.uint32, seed: wp.uint32) -> wp.uint32:
    """Owen scramble of a 32-bit fixed-point coordinate (Burley 2020, improved hash of its errata)."""
    return reverse_bits(owen_hash(reverse_bits(x), seed))


@wp.func
def sobol_u32(index: wp.uint32, dim: int) -> wp.uint32:
    """Coordinate ``dim`` (0..3) of Sobol point ``index`` as 32-bit fixed point."""
    x = wp.uint32(0)
    for bit in range(32):
        if ((index >> wp.uint32(bit)) & wp.uint32(1)) != wp.uint32(0):
            if dim == 0:
                x = x ^ _D0[bit]
            elif dim == 1:
                x = x ^ _D1[bit]
            elif dim == 2:
                x = x ^ _D2[bit]
            else:
                x = x ^ _D3[bit]
    return x


@wp.func
def pixel_seed(seed: int, pixel: int) -> wp.uint32:
    """A well-mixed 32-bit seed per (render seed, pixel)."""
    return hash_u32(hash_combine(hash_u32(wp.uint32(seed)), wp.uint32(pixel)))


#: [4, 32] uint32: row k, entry c is ``reverse_bits(D_k[31 - c])`` (``D``: :func:`sobol_directions`), so that
#: ``reverse_bits(sobol_u32(reverse_bits(z), k))`` is the XOR of the entries c whose bit c of z is set: the
#: scrambles around the Sobol matrix then need no bit reversal between them (:func:`ld_sample`).
REVERSED_DIRECTIONS = np.array([[int(f"{int(v):032b}"[::-1], 2) for v in row] for row in _DIRS],
                               np.uint64)[:, ::-1].astype(np.uint32)
_REV = REVERSED_DIRECTIONS
_R1 = wp.constant(wp.types.vector(length=32, dtype=wp.uint32)(*[int(x) for x in _REV[1]]))
_R2 = wp.constant(wp.types.vector(length=32, dtype=wp.uint32)(*[int(x) for x in _REV[2]]))
_R3 = wp.constant(wp.types.vector(length=32, dtype=wp.uint32)(*[int(x) for x in _REV[3]]))
_ZERO = wp.constant(wp.uint32(0))
_ONE = wp.constant(wp.uint32(1))


@wp.func
def sobol_reversed(z: wp.uint32, k: int) -> wp.uint32:
    """``reverse_bits(sobol_u32(reverse_bits(z), k))`` for k in 0..3: branch-free over the 32 bits of z."""
    if k == 0:  # van der Corput: sobol_u32(i, 0) is reverse_bits(i)
        return reverse_bits(z)
    x = wp.uint32(0)
    if k == 1:
        for c in range(32):
            x = x ^ (_R1[c] & (_ZERO - ((z >> wp.uint32(c)) & _ONE)))
    elif k == 2:
        for c in range(32):
            x = x ^ (_R2[c] & (_ZERO - ((z >> wp.uint32(c)) & _ONE)))
    else:
        for c in range(32):
            x = x ^ (_R3[c] & (_ZERO - ((z >> wp.uint32(c)) & _ONE)))
    return x


@wp.func
def _ld_unit(z: wp.uint32, group_seed: wp.uint32, k: int) -> float:
    """Coordinate k (0..3) of the group whose shuffled index is ``reverse_bits(z)``, as a float in [0, 1)."""
    x = reverse_bits(owen_hash(sobol_reversed(z, k), hash_combine(group_seed, wp.uint32(k + 1))))
    # top 24 bits -> a float in [0, 1) exactly representable (never rounds up to 1.0)
    return float(x >> wp.uint32(8)) * (1.0 / 16777216.0)


@wp.func
def ld_sample(pix_seed: wp.uint32, index: int, dim: int) -> float:
    """Dimension ``dim`` of sample ``index``: Owen-scrambled, shuffled 4D Sobol padded by groups of four.

    The value is ``nested_uniform_scramble(sobol_u32(nested_uniform_scramble(index, gs), k), hash_combine(gs, k + 1))``
    (``gs``: the group's seed, k = dim mod 4) to the bit, computed with two bit reversals instead of four
    (tests/rendering/device/test_sobol.py checks it against a numpy transcription of that formula)."""
    group = dim // 4
    group_seed = hash_u32(hash_combine(pix_seed, wp.uint32(group)))
    z = owen_hash(reverse_bits(wp.uint32(index)), group_seed)  # reverse_bits of the shuffled index
    return _ld_unit(z, group_seed, dim - 4 * group)


@wp.func
def ld_sample4(pix_seed: wp.uint32, index: int, group: int) -> wp.vec4:
    """Dimensions ``4 group`` .. ``4 group + 3`` of sample ``index`` (each :func:`ld_sample`'s to the bit), the
    group's seed and shuffled index computed once."""
    group_seed = hash_u32(hash_combine(pix_seed, wp.uint32(group)))
    z = owen_hash(reverse_bits(wp.uint32(index)), group_seed)
    return wp.vec4(_ld_unit(z, group_seed, 0), _ld_unit(z, group_seed, 1), _ld_unit(z, group_seed, 2),
                   _ld_unit(z, group_seed, 3))
