"""Orthonormal shading frames from a unit normal.

A frame is a ``wp.mat33`` whose ROWS are the tangent ``t``, the bitangent ``b``
and the normal ``n`` (right-handed: t x b = n).  So ``frame * v`` gives the local
coordinates (x along t, y along b, z along n) of a world vector, and the
transpose maps local coordinates back to world space.

Reference:
    T. Duff, J. Burgess, P. Christensen, C. Hery, A. Kensler, M. Liani, R. Villemin,
    "Building an Orthonormal Basis, Revisited", JCGT 6(1), 2017 (Listing 3):
    branchless apart from the sign of n.z, continuous except across n.z = 0, and
    accurate to a few ulps for every unit n, including n = (0, 0, -1), where the
    classic Frisvad construction divides by zero.
"""

from __future__ import annotations

import warp as wp


@wp.func
def basis_from_normal(n: wp.vec3) -> wp.mat33:
    """Right-handed orthonormal frame with rows (t, b, n) for a unit normal ``n``."""
    sign = wp.where(n[2] >= 0.0, 1.0, -1.0)  # copysign(1, n.z) with +0 and -0 alike
    a = -1.0 / (sign + n[2])
    b = n[0] * n[1] * a
    t = wp.vec3(1.0 + sign * n[0] * n[0] * a, sign * b, -sign * n[0])
    bt = wp.vec3(b, sign + n[1] * n[1] * a, -n[1])
    return wp.matrix_from_rows(t, bt, n)


@wp.func
def to_local(frame: wp.mat33, v: wp.vec3) -> wp.vec3:
    """World vector -> frame coordinates (z along the normal)."""
    return frame * v


@wp.func
def to_world(frame: wp.mat33, v: wp.vec3) -> wp.vec3:
    """Frame coordinates -> world vector (inverse of ``to_local``: the frame is orthonormal)."""
    return wp.transpose(frame) * v
