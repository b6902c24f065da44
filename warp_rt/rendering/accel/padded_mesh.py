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
(upload.geometry.prototype_reach), capped at MESH_BVH_REACH_CAP diagonals; camera rays from afar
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

from ..device.constants import MESH_BVH_PAD_RELATIVE, MESH_BVH_PAD_ULPS, MESH_BVH_REACH_CAP
from .device.padded_mesh import pad_corners_kernel
from .bounds import FLOAT32_MAX, round_up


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


#: Up to this many triangles, a CPU build whose corner kernel is not compiled yet pads the corners with
#: numpy instead (same bits; ~3 s per million triangles on this project's 2-core machine, where compiling
#: the kernel module costs 4-18 s): a first render of a small scene does not wait for that compile.
HOST_PADDING_MAX_TRIANGLES = 1_000_000


def padded_corners_host(points: np.ndarray, tris: np.ndarray, pad32: float) -> tuple[np.ndarray, np.ndarray]:
    """numpy twin of ``device.padded_mesh.pad_corners_kernel``: (build, exact) [3T, 3] float32, bit for bit.

    ``pad32`` is the float32 pad (already rounded up).  Every operation is the kernel's, in float32 and
    in the same order (tests/rendering/accel/test_padded_mesh.py compares the two bitwise).
    """
    c = np.ascontiguousarray(points, np.float32)[np.ascontiguousarray(tris, np.int32)]  # [T, corner, axis]
    exact = c.reshape(-1, 3).copy()
    i_max = np.argmax(c, axis=1)  # first corner holding the maximum, per axis [T, 3]
    i_min = np.argmin(c, axis=1)
    i_min = np.where(i_min == i_max, (i_max + 1) % 3, i_min)
    pad_k = np.float32(pad32) * np.float32(1.0 + 9.5367431640625e-07)
    rel = np.float32(4.76837158203125e-07)
    lim = np.float32(FLOAT32_MAX)
    hi = c.max(axis=1)
    lo = c.min(axis=1)
    hi = np.clip(hi + (pad_k + np.abs(hi) * rel), -lim, lim)
    lo = np.clip(lo - (pad_k + np.abs(lo) * rel), -lim, lim)
    t = np.arange(len(c))[:, None]
    a = np.arange(3)[None, :]
    c[t, i_min, a] = lo
    c[t, i_max, a] = hi
    return c.reshape(-1, 3), exact


def padded_corners(points: np.ndarray, tris: np.ndarray, pad: float, device: str = "cpu") -> tuple[wp.array, wp.array]:
    """(build, exact) [3T] vec3 device arrays, one row per triangle corner: build's triangle boxes contain
    exact's grown by pad.

    Per axis the corner holding the maximum moves to max + pad and the one holding the minimum
    (a different corner when all three are equal) to min - pad, rounded outwards, clipped to the
    finite float32 range (``pad_corners_kernel``).
    """
    from ..compile_notice import kernels_ready, load_kernels

    tris = np.ascontiguousarray(tris, np.int32)
    n = 3 * len(tris)
    pad32 = float(round_up(np.array([pad]))[0])  # >= pad
    if (0 < len(tris) <= HOST_PADDING_MAX_TRIANGLES and wp.get_device(device).is_cpu
            and not kernels_ready([pad_corners_kernel], device)):
        build, exact = padded_corners_host(points, tris, pad32)
        return wp.array(build, dtype=wp.vec3, device=device), wp.array(exact, dtype=wp.vec3, device=device)
    src = wp.array(np.ascontiguousarray(points, np.float32), dtype=wp.vec3, device=device)
    build = wp.empty(n, dtype=wp.vec3, device=device)
    exact = wp.empty(n, dtype=wp.vec3, device=device)
    if len(tris):
        load_kernels([pad_corners_kernel], device, "the scene's meshes")
        wp.launch(pad_corners_kernel, dim=len(tris), device=device,
                  inputs=[src, wp.array(tris.reshape(-1), dtype=int, device=device), pad32, build, exact])
    return build, exact


#: BVH builder and leaf size of every mesh BVH the renderer builds (None: Warp's default for the device,
#: SAH with leaves of 4 triangles on the CPU).  ``python tools/bench_traversal_levers.py --only-bvh``
#: measures sah / median / cubql with leaves of 1-8 on 20k- and 300k-triangle meshes and the Cornell box:
#: the default is the fastest to trace or within noise of it (see docs/performance.md); cubql builds
#: 2-2.4x faster there but only 1.1x at 1M-3M triangles, where it traces 0.67-0.95x.
BVH_CONSTRUCTOR: str | None = None
BVH_LEAF_SIZE: int | None = None


def make_padded_mesh(points: np.ndarray, tris: np.ndarray, device: str, reach: float = 0.0) -> PaddedMesh:
    """A wp.Mesh of the triangles with padded BVH bounds (see the module docstring)."""
    build, exact = padded_corners(points, tris, bvh_pad(points, reach), device)
    idx = wp.array(np.arange(len(build), dtype=np.int32), dtype=int, device=device)
    mesh = wp.Mesh(points=build, indices=idx, bvh_constructor=BVH_CONSTRUCTOR, bvh_leaf_size=BVH_LEAF_SIZE)
    wp.copy(build, exact)  # same buffer, no refit: the BVH keeps the padded boxes
    return PaddedMesh(mesh, build, idx)
