"""Prototype meshes whose BVH never loses a ray through a shared edge or vertex.

Warp's mesh BVH (1.19) tests its nodes with a plain float32 slab test and builds
them from the exact triangle bounds.  A shared edge or vertex of axis-aligned faces,
or of a triangle fan, lies exactly on the rim of leaf boxes; the slab test's
rounding can reject every box that holds it, and the ray passes through a closed
surface (tests/stability/test_watertight.py).  The triangle test itself (Woop et al.
2013) is watertight, so padded node bounds are all that is missing.

Warp builds the BVH from the points it is given and reads the points again at every
query.  So the mesh is built from one copy of the vertices per triangle (the index
buffer is 0, 1, 2, ...), each corner pushed outwards so that the triangle's box is
its true box grown by ``pad``, and the true vertices are then written over the same
buffer without a refit: the BVH keeps the padded boxes, the triangle test sees the
exact vertices, unchanged bit for bit (watertightness needs identical vertex values,
not shared indices).

The padding is conservative for ray origins within ~40 times ``max(diagonal, reach)``
of the prototype, in its own frame; ``reach`` is the scene's diagonal in that frame
(build.prototype_reach), capped at MESH_BVH_REACH_CAP diagonals; camera rays from afar
start just before the scene's box (``traverse.enter_scene``) and secondary rays start
inside it, so every ray qualifies unless a small object sits in a scene hundreds of
times its size (then rays from that far away are not guaranteed; more padding would cost
the BVH its culling).  The origin is moved once for the whole scene, never per object:
two instances meeting at a seam must see the same ray.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from .bounds import FLOAT32_MAX, round_up
from .constants import MESH_BVH_PAD_RELATIVE, MESH_BVH_PAD_ULPS, MESH_BVH_REACH_CAP


@dataclass(eq=False)
class PaddedMesh:
    mesh: wp.Mesh
    points: wp.array  # [3T] exact vertices, one per triangle corner (the mesh's point buffer)
    indices: wp.array  # [3T] 0, 1, 2, ...


def bvh_pad(points: np.ndarray, reach: float = 0.0) -> float:
    """How far every triangle box is grown: a fraction of the larger of the prototype's diagonal and
    ``reach`` (at most MESH_BVH_REACH_CAP diagonals), and at least a few ulps of its largest
    coordinate (a different float32 bound)."""
    p = np.asarray(points, np.float64)
    diag = float(np.linalg.norm(p.max(0) - p.min(0)))
    mag = float(np.abs(p).max())
    size = max(diag, min(reach, MESH_BVH_REACH_CAP * diag))
    return max(MESH_BVH_PAD_RELATIVE * size, MESH_BVH_PAD_ULPS * float(np.spacing(np.float32(mag))), 1e-30)


def padded_corners(points: np.ndarray, tris: np.ndarray, pad: float) -> tuple[np.ndarray, np.ndarray]:
    """(build, exact): [3T, 3] float32 corners per triangle; build's triangle boxes contain exact's grown by pad.

    Per axis the corner holding the maximum moves to max + pad and the one holding the minimum
    (a different corner when all three are equal) to min - pad, rounded outwards (float32
    arithmetic, then one more ulp: never short of the exact sum).
    """
    exact = np.asarray(points, np.float32)[tris]  # [T, 3 corners, 3 axes]
    build = np.empty_like(exact)
    corner = np.arange(3)[None, :]
    pad32 = round_up(np.array([pad]))[0]  # >= pad
    for axis in range(3):
        col = exact[:, :, axis]
        i_max = col.argmax(axis=1)[:, None]
        i_min = col.argmin(axis=1)[:, None]
        i_min = np.where(i_min == i_max, (i_max + 1) % 3, i_min)
        with np.errstate(over="ignore"):  # at the float32 limit the box stays finite (clipped)
            hi = np.minimum(np.nextafter(col.max(axis=1) + pad32, np.float32(np.inf)), FLOAT32_MAX)[:, None]
            lo = np.maximum(np.nextafter(col.min(axis=1) - pad32, np.float32(-np.inf)), -FLOAT32_MAX)[:, None]
        build[:, :, axis] = np.where(corner == i_max, hi, np.where(corner == i_min, lo, col))
    return build.reshape(-1, 3), exact.reshape(-1, 3)


def make_padded_mesh(points: np.ndarray, tris: np.ndarray, device: str, reach: float = 0.0) -> PaddedMesh:
    """A wp.Mesh of the triangles with padded BVH bounds (see the module docstring)."""
    tris = np.ascontiguousarray(tris, np.int32)
    pad = bvh_pad(points, reach)
    build, exact = padded_corners(points, tris, pad)
    pts = wp.array(build, dtype=wp.vec3, device=device)
    idx = wp.array(np.arange(3 * len(tris), dtype=np.int32), dtype=int, device=device)
    mesh = wp.Mesh(points=pts, indices=idx)
    pts.assign(exact)  # same buffer, no refit: the BVH keeps the padded boxes
    return PaddedMesh(mesh, pts, idx)
