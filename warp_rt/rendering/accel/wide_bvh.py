"""A 4-wide BVH over a mesh's triangles, child boxes side by side (issue 31, lever 1).

The binary tree is Warp's own: the SAH BVH of the padded ``wp.Mesh`` the renderer builds anyway
(accel.padded_mesh).  Warp 1.20.1 exposes neither ``wp.Mesh``'s BVH nor a ``wp.Bvh``'s nodes to Python
(``wp.Mesh`` has ``points``, ``velocities`` and ``refit``; ``wp.Bvh`` has ``rebuild`` and ``refit``), so
``tree_from_warp_mesh`` reads them from host memory (the native ``Mesh`` / ``BVH`` structs), trusting
them only when the fields Python knows agree.  Where that fails (another Warp layout) or Warp's tree
is deeper than the traversal stack, the tree is built here with numpy (``build_binary``): a binned SAH
(16 bins, the axis of the largest centroid extent, leaves of at most ``LEAF_SIZE`` triangles, as
Warp's CPU default), one vectorised pass per tree level; below ``SAH_MAX_DEPTH`` levels the split is
the object median, so no tree gets deeper than ~SAH_MAX_DEPTH + log2(T) levels whatever the
triangles (tests/rendering/accel/test_deep_bvh.py's nested fan) and the traversal's fixed stack always suffices.

The binary tree is collapsed into a 4-wide one (each wide node takes the grandchildren of its binary
node, a leaf child standing for itself), stored
as structure-of-arrays: per wide node 24 floats, ``lo_x[0..3], lo_y[0..3], lo_z[0..3], hi_x[0..3],
hi_y[0..3], hi_z[0..3]``, and 4 child references (>= 0: a wide node; < -1: a leaf ``-(2 + start * 8
+ count)`` of the leaf-ordered triangles; -1: an empty slot).  The triangle boxes are the padded
ones of accel.padded_mesh (the corners pushed outwards and rounded outwards, ``padded_corners``), so
rays through shared edges and vertices never slip between boxes, exactly as with the padded
``wp.Mesh``; a node's box is a min/max of those float32 values and so exact.  The triangles keep
their exact vertices (device.wide_bvh tests them with Warp's watertight test, written out), stored for the
4-lane test (docs/performance-levers.md section 5): every leaf starts at a multiple of 4 in the leaf order
(pad_leaves), and each block of 4 slots holds its triangles' vertices side by side, ``tri_soa``: 9 vec4 (a.x,
a.y, a.z, b.x, ..., c.z of the 4 slots), so a leaf's test loads 9 vectors instead of gathering 36 floats.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
import warp as wp

#: Triangles per leaf at most (Warp's CPU default for its SAH mesh BVH).
LEAF_SIZE = 4
#: SAH bins per split.
SAH_BINS = 16
#: Tree levels split by SAH; deeper ones split at the object median (bounds the depth, see the module docstring).
SAH_MAX_DEPTH = 40
#: Whether the upload builds a wide BVH for the single-mesh and flat-mesh fast paths (device.query); False:
#: ``wp.mesh_query_ray`` as before, images bit for bit.  See wide_allowed for which scenes get one.  The
#: environment variable WARP_RT_WIDE_BVH=0 turns it off at import (A/B runs of the benches).
WIDE_BVH = os.environ.get("WARP_RT_WIDE_BVH", "1") != "0"
#: Largest mesh given a wide BVH.  Collapsing Warp's own tree costs ~0.3 s per million triangles; the numpy
#: build (when Warp's tree cannot be read or is too deep) ~1.5 s per 100k on this project's 2-core machine
#: (tools/bench_wide_bvh.py), so it is used only up to WIDE_NUMPY_MAX_TRIANGLES.
WIDE_MAX_TRIANGLES = 4_000_000
WIDE_NUMPY_MAX_TRIANGLES = 400_000
#: A prototype mesh traced per object (the two-level traversal: live scenes, instancing) gets its own wide BVH
#: from this many triangles (smaller ones keep ``wp.mesh_query_ray``; WARP_RT_WIDE_OBJECT_MIN overrides it).
#: tools/bench_wide_objects.py: the wide BVH is 1.14-1.16x faster for a 12-triangle box (a live scene's moving
#: boxes), 1.21-1.24x at 24 triangles, 1.5x at 5,000; for a 2-triangle quad it is as fast (0.98-1.01x), so the
#: smallest mesh that gains sets the bound.
WIDE_OBJECT_MIN_TRIANGLES = int(os.environ.get("WARP_RT_WIDE_OBJECT_MIN", "12"))
#: Nodes of fewer triangles split at the object median of their longest centroid axis instead of by SAH
#: (the per-bin tables of the many small nodes are most of the build's time).
SAH_MIN_COUNT = int(os.environ.get("WARP_RT_WIDE_SAH_MIN", "0"))
#: Whether the ray-cast API's packets of four rays (accel.device.cast) traverse on sixteen lanes
#: (device.wide_packet.packet_traverse16: a node's boxes and a leaf's block of four triangles against the four rays
#: at once) rather than ray by ray on four; the same results.  WARP_RT_WIDE_P16=0 turns it off at import.
PACKET16 = os.environ.get("WARP_RT_WIDE_P16", "1") != "0"
#: Children per wide node.
WIDTH = 4
#: Entries of the traversal's stack (device.wide_bvh); the builder checks that the tree fits it.
STACK_SIZE = 192
#: Wide node slot sentinels.
EMPTY = -1
#: Most triangles one leaf reference can hold (3 bits of count).
MAX_LEAF_COUNT = 7


@dataclass(eq=False)
class BinaryTree:
    """Binary BVH in numpy: per node its box, children (-1: a leaf) and triangle range in ``order``."""

    lo: np.ndarray  # [N, 3] float32
    hi: np.ndarray  # [N, 3] float32
    left: np.ndarray  # [N] int64
    right: np.ndarray  # [N] int64
    start: np.ndarray  # [N] int64
    count: np.ndarray  # [N] int64
    order: np.ndarray  # [T] triangle indices in leaf order
    depth: int


def _half_area(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    e = np.maximum(hi - lo, 0.0)
    return e[..., 0] * e[..., 1] + e[..., 1] * e[..., 2] + e[..., 2] * e[..., 0]


def build_binary(lo: np.ndarray, hi: np.ndarray, leaf_size: int = LEAF_SIZE, bins: int = SAH_BINS,
                 sah_max_depth: int = SAH_MAX_DEPTH) -> BinaryTree:
    """Binned-SAH binary BVH over the boxes [T, 3] (float32), one vectorised pass per level."""
    lo = np.ascontiguousarray(lo, np.float32)
    hi = np.ascontiguousarray(hi, np.float32)
    n_tri = len(lo)
    cen = 0.5 * (lo.astype(np.float64) + hi.astype(np.float64))
    order = np.arange(n_tri, dtype=np.int64)
    cap = max(2 * n_tri, 1)
    starts = np.zeros(cap, np.int64)
    counts = np.zeros(cap, np.int64)
    lefts = np.full(cap, -1, np.int64)
    rights = np.full(cap, -1, np.int64)
    los = np.zeros((cap, 3), np.float32)
    his = np.zeros((cap, 3), np.float32)
    counts[0] = n_tri
    n_nodes = 1
    level = np.array([0], np.int64)  # nodes of the current level
    depth = 0
    while len(level):
        s0, c0 = starts[level], counts[level]
        offs = np.concatenate([[0], np.cumsum(c0)[:-1]])
        seg = np.repeat(np.arange(len(level)), c0)
        idx = np.arange(int(c0.sum())) - np.repeat(offs - s0, c0)
        el = order[idx]
        los[level] = np.minimum.reduceat(lo[el], offs)
        his[level] = np.maximum.reduceat(hi[el], offs)
        split = c0 > leaf_size
        if not split.any():
            break
        cc = cen[el]
        cmin = np.minimum.reduceat(cc, offs)
        cmax = np.maximum.reduceat(cc, offs)
        ext = cmax - cmin
        axis = np.argmax(ext, axis=1)
        ca = cc[np.arange(len(el)), axis[seg]]
        perm = np.lexsort((ca, seg))  # within each node, by centroid along its axis
        order[idx] = el[perm]
        el, ca = el[perm], ca[perm]
        e = ext[np.arange(len(level)), axis]
        n_left = c0 // 2  # object median
        sah = split & (e > 0) & (depth < sah_max_depth) & (c0 >= SAH_MIN_COUNT)
        if sah.any():
            amin = cmin[np.arange(len(level)), axis]
            scale = np.where(e > 0, bins / np.where(e > 0, e, 1.0), 0.0)
            b = np.clip(((ca - amin[seg]) * scale[seg]).astype(np.int64), 0, bins - 1)
            key = seg * bins + b  # non-decreasing: bins follow the centroid order
            first = np.flatnonzero(np.concatenate([[True], key[1:] != key[:-1]]))
            ukey = key[first]
            cnt = np.zeros(len(level) * bins, np.int64)
            cnt[ukey] = np.diff(np.concatenate([first, [len(key)]]))
            glo = np.full((len(level) * bins, 3), np.inf)
            ghi = np.full((len(level) * bins, 3), -np.inf)
            glo[ukey] = np.minimum.reduceat(lo[el], first)
            ghi[ukey] = np.maximum.reduceat(hi[el], first)
            cnt = cnt.reshape(-1, bins)
            glo, ghi = glo.reshape(-1, bins, 3), ghi.reshape(-1, bins, 3)
            lc = np.cumsum(cnt, 1)
            la = _half_area(np.minimum.accumulate(glo, 1), np.maximum.accumulate(ghi, 1))
            rc = np.cumsum(cnt[:, ::-1], 1)[:, ::-1]
            ra = _half_area(np.minimum.accumulate(glo[:, ::-1], 1)[:, ::-1],
                            np.maximum.accumulate(ghi[:, ::-1], 1)[:, ::-1])
            cost = la[:, :-1] * lc[:, :-1] + ra[:, 1:] * rc[:, 1:]
            cost = np.where((lc[:, :-1] > 0) & (rc[:, 1:] > 0), np.nan_to_num(cost, posinf=1e300), np.inf)
            best = np.argmin(cost, axis=1)
            ok = sah & np.isfinite(cost[np.arange(len(level)), best])
            n_left = np.where(ok, lc[np.arange(len(level)), best], n_left)
        parents = level[split]
        kids = n_nodes + np.arange(2 * len(parents))
        lefts[parents], rights[parents] = kids[0::2], kids[1::2]
        nl = n_left[split]
        starts[kids[0::2]], counts[kids[0::2]] = s0[split], nl
        starts[kids[1::2]], counts[kids[1::2]] = s0[split] + nl, c0[split] - nl
        n_nodes += len(kids)
        level = kids
        depth += 1
    n = n_nodes
    return BinaryTree(los[:n].copy(), his[:n].copy(), lefts[:n].copy(), rights[:n].copy(), starts[:n].copy(),
                      counts[:n].copy(), order, depth + 1)


@dataclass(eq=False)
class WideTree:
    """The 4-wide tree in numpy (see the module docstring for the layout)."""

    boxes: np.ndarray  # [W, 24] float32
    children: np.ndarray  # [W, 4] int32
    order: np.ndarray  # [T] leaf-ordered triangle indices
    depth: int  # wide levels
    root_leaf: bool  # the whole mesh is one leaf (the root wide node holds it in slot 0)


def collapse(tree: BinaryTree, root: int = 0) -> WideTree:
    """The binary tree collapsed into 4-wide nodes: a wide node holds its binary node's grandchildren
    (a leaf child stands for itself), one vectorised pass per wide level."""
    left, right = tree.left, tree.right
    parts = []  # per wide level: [n, 4] binary children (-1: empty)
    frontier = np.array([root], np.int64)
    first = 0
    wide_ids = {}
    depth = 0
    while len(frontier):
        depth += 1
        if left[frontier[0]] < 0 and depth == 1:  # the root is a leaf: one wide node holding it
            kid = np.array([[frontier[0], -1, -1, -1]], np.int64)
        else:
            ln, rn = left[frontier], right[frontier]
            lin, rin = left[ln] >= 0, left[rn] >= 0
            kid = np.stack([np.where(lin, left[ln], ln), np.where(lin, right[ln], -1),
                            np.where(rin, left[rn], rn), np.where(rin, right[rn], -1)], -1)
        parts.append(kid)
        wide_ids[depth] = (frontier, first)
        first += len(frontier)
        inner = (kid >= 0) & (left[np.maximum(kid, 0)] >= 0)
        frontier = kid[inner]
    kid = np.concatenate(parts)
    w = len(kid)
    # wide id of every binary node that heads a wide node: levels are consecutive id ranges
    head = np.full(len(left), -1, np.int64)
    for frontier_nodes, start in wide_ids.values():
        head[frontier_nodes] = start + np.arange(len(frontier_nodes))
    used = kid >= 0
    boxes = np.full((w, 6, WIDTH), np.inf, np.float32)  # an empty slot: lo = hi = +inf, missed by every ray
    ki = np.where(used, kid, 0)
    boxes[:, :3] = np.where(used[:, None], tree.lo[ki].transpose(0, 2, 1), np.float32(np.inf))
    boxes[:, 3:] = np.where(used[:, None], tree.hi[ki].transpose(0, 2, 1), np.float32(np.inf))
    is_leaf = used & (tree.left[ki] < 0)
    if (tree.count[ki][is_leaf] > MAX_LEAF_COUNT).any():
        raise ValueError("wide BVH leaf over MAX_LEAF_COUNT triangles")
    ch = np.full((w, WIDTH), EMPTY, np.int64)
    ch[is_leaf] = -(2 + tree.start[ki][is_leaf] * 8 + tree.count[ki][is_leaf])
    inner = used & ~is_leaf
    ch[inner] = head[kid[inner]]
    boxes = boxes.reshape(w, -1)

    if (WIDTH - 1) * depth + 1 > STACK_SIZE:
        raise ValueError(f"wide BVH of {depth} levels exceeds the traversal stack ({STACK_SIZE} entries)")
    return WideTree(boxes, ch.astype(np.int32), tree.order, depth, bool(tree.left[root] < 0))


@dataclass(eq=False)
class WideBvh:
    """Device arrays of a wide BVH over one mesh (device.wide_bvh.WideMesh holds the same arrays)."""

    boxes: wp.array  # [6 W] vec4: lo_x, lo_y, lo_z, hi_x, hi_y, hi_z of the 4 children
    children: wp.array  # [4 W] int
    tri_face: wp.array  # [T'] int: the mesh's triangle index of each leaf-ordered triangle (padding: -1)
    tri_soa: wp.array  # [9 T' / 4] vec4: the exact vertices, per block of 4 leaf slots a.x, a.y, a.z, b.x, ..., c.z
    depth: int
    nodes: int
    source: str = "numpy"  # "warp": collapsed from the padded wp.Mesh's own SAH tree; "numpy": build_binary


def wide_allowed(device: str, triangles: int) -> bool:
    """Whether a mesh of ``triangles`` on ``device`` is traced through a wide BVH: on the CPU only (its
    stack of STACK_SIZE entries per thread suits a CPU core, not a GPU thread; ``wp.mesh_query_ray``
    stays there), up to WIDE_MAX_TRIANGLES, while WIDE_BVH is on."""
    return WIDE_BVH and 0 < triangles <= WIDE_MAX_TRIANGLES and wp.get_device(device).is_cpu


def packet_host(data) -> bool:
    """The host side of accel.device.query.packet_scene, where packets pay, for a device scene's SceneData
    ``data``: one wide BVH (``geom.wide_on`` with the single-mesh or flat-mesh fast path), or a top level without
    cut-outs with at least one prototype traced through its own wide BVH (``geom.proto_wide_on``: warp_rt.live's
    envs).  The callers also ask for the CPU (integrators.shell.packet_tiles, sensors.lidar.kernels)."""
    g = data.geom
    if g.single_mesh != 0 or int(g.flat_mesh) != 0:
        return g.wide_on != 0
    if data.tex.alpha_cutouts != 0:
        return False
    on = g.proto_wide_on  # a few ints (the live envs share env 0's)
    return on is not None and on.shape[0] > 0 and bool(on.numpy().any())


def wide_struct(wide: WideBvh):
    """The device struct (device.types.WideMesh) of a built wide BVH."""
    from ..device.types import WideMesh

    m = WideMesh()
    m.boxes, m.children, m.tri_face, m.tri_soa = wide.boxes, wide.children, wide.tri_face, wide.tri_soa
    return m


def _mesh_struct():
    """ctypes view of the head of Warp 1.20's native ``Mesh`` (native/mesh.h) and its ``BVH`` (native/bvh.h)."""
    import ctypes

    from warp._src.types import array_t

    vp, i32 = ctypes.c_void_p, ctypes.c_int32

    class NativeMesh(ctypes.Structure):
        _fields_ = [("points", array_t), ("velocities", array_t), ("indices", array_t), ("lowers", vp),
                    ("uppers", vp), ("solid_angle_props", vp), ("num_points", i32), ("num_tris", i32),
                    ("node_lowers", vp), ("node_uppers", vp), ("node_parents", vp), ("node_counts", vp),
                    ("primitive_indices", vp), ("max_depth", i32), ("max_nodes", i32), ("num_nodes", i32),
                    ("num_leaf_nodes", i32), ("root", vp), ("item_lowers", vp), ("item_uppers", vp),
                    ("item_groups", vp), ("num_items", i32), ("leaf_size", i32)]

    return NativeMesh


def tree_from_warp_mesh(mesh: wp.Mesh, points: wp.array, n_tri: int) -> tuple[BinaryTree, int] | None:
    """(tree, root) of Warp's own SAH tree of a CPU ``wp.Mesh`` read from host memory (Warp 1.20 exposes no
    node arrays to Python), or None when the memory does not read as expected (another Warp layout, another device).

    The native struct is trusted only when the fields Python knows agree: the points pointer is
    ``points.ptr``, ``num_points`` is 3 ``n_tri`` (accel.padded_mesh's one vertex per corner),
    ``num_tris`` and the BVH's item count are ``n_tri``, node counts are in range.  Nodes are
    ``BVHPackedNodeHalf`` pairs (x, y, z float32, then 31 bits of child or primitive index and the leaf bit).
    """
    import ctypes

    if not wp.get_device(mesh.device).is_cpu or not wp.__version__.startswith("1.20.") or n_tri <= 0:
        return None
    nm = _mesh_struct().from_address(int(mesh.id))
    if (nm.points.data != points.ptr or nm.num_points != 3 * n_tri or nm.num_tris != n_tri
            or nm.num_items != n_tri or not 0 < nm.num_nodes <= nm.max_nodes <= 4 * n_tri + 8 or not nm.root):
        return None
    n = nm.num_nodes
    half = np.dtype([("p", np.float32, 3), ("i", np.uint32)])
    lower = np.frombuffer(ctypes.string_at(nm.node_lowers, 16 * n), half)
    upper = np.frombuffer(ctypes.string_at(nm.node_uppers, 16 * n), half)
    order = np.frombuffer(ctypes.string_at(nm.primitive_indices, 4 * n_tri), np.int32).astype(np.int64)
    root = int(np.frombuffer(ctypes.string_at(nm.root, 4), np.int32)[0])
    leaf = (lower["i"] >> 31) != 0
    a = (lower["i"] & 0x7FFFFFFF).astype(np.int64)
    b = (upper["i"] & 0x7FFFFFFF).astype(np.int64)
    if not 0 <= root < n or np.any(leaf & ((b < a) | (b > n_tri))) or np.any(~leaf & ((a >= n) | (b >= n))):
        return None
    if np.bincount(order, minlength=n_tri).max(initial=0) != 1 or order.min(initial=0) < 0:
        return None
    tree = BinaryTree(np.ascontiguousarray(lower["p"]), np.ascontiguousarray(upper["p"]), np.where(leaf, -1, a),
                      np.where(leaf, -1, b), np.where(leaf, a, 0), np.where(leaf, b - a, 0), order, 0)
    return tree, root


def build_wide_bvh(points: np.ndarray, tris: np.ndarray, device: str = "cpu", reach: float = 0.0,
                   padded=None) -> WideBvh | None:
    """Wide BVH over the triangles ``tris`` [T, 3] of ``points`` [V, 3], boxes padded as the renderer's
    meshes (accel.padded_mesh.bvh_pad with ``reach``).

    With ``padded`` (the accel.padded_mesh.PaddedMesh of the same triangles and reach) Warp's own SAH tree
    of it is collapsed (tree_from_warp_mesh: its boxes are those padded boxes); otherwise, or when its
    memory does not read as expected or its tree is too deep or has leaves over MAX_LEAF_COUNT, the
    numpy build here (build_binary), up to WIDE_NUMPY_MAX_TRIANGLES (None beyond: no wide BVH).
    ``WideBvh.source`` says which."""
    from .bounds import round_up
    from .padded_mesh import bvh_pad, padded_corners_host

    tris = np.ascontiguousarray(tris, np.int32)
    wide, source = None, "numpy"
    got = tree_from_warp_mesh(padded.mesh, padded.points, len(tris)) if padded is not None else None
    if got is not None and got[0].count.max(initial=0) <= MAX_LEAF_COUNT:
        try:
            wide, source = collapse(*got), "warp"
        except ValueError:  # deeper than the stack: the numpy build bounds the depth
            wide = None
    if wide is None and padded is not None and len(tris) > WIDE_NUMPY_MAX_TRIANGLES:
        return None
    if wide is None:
        pad32 = float(round_up(np.array([bvh_pad(points, reach)]))[0])
        build, exact = padded_corners_host(points, tris, pad32)
        corners = build.reshape(-1, 3, 3)
        wide = collapse(build_binary(corners.min(1), corners.max(1)))
    else:
        exact = padded.points.numpy()  # the padded mesh's exact corners, the vertices mesh_query_ray tests
    children, slots = pad_leaves(wide.children, wide.order)
    ex = exact.reshape(-1, 3, 3)[wide.order[np.maximum(slots, 0)]]  # [T', 3, 3]; padding repeats a triangle
    soa = ex.reshape(-1, 4, 3, 3).transpose(0, 2, 3, 1).reshape(-1, 4)  # per block: vertex, axis, lane
    return WideBvh(
        wp.array(wide.boxes.reshape(-1, 4), dtype=wp.vec4, device=device),
        wp.array(children.reshape(-1), dtype=int, device=device),
        wp.array(np.where(slots >= 0, wide.order[np.maximum(slots, 0)], -1).astype(np.int32), dtype=int,
                 device=device),
        wp.array(np.ascontiguousarray(soa), dtype=wp.vec4, device=device),
        wide.depth, len(wide.boxes), source,
    )


def pad_leaves(children: np.ndarray, order: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The leaves moved to start at multiples of 4 (so a leaf's triangles fill whole blocks of tri_soa), in
    the same order: (the children [W, 4] with the new leaf starts, per new slot [T'] its slot in ``order``,
    -1 for padding).  T' is the sum of the leaf counts rounded up to 4 (1.2-1.3 T for Warp's leaves of 1-4)."""
    ch = children.astype(np.int64)
    is_leaf = ch < EMPTY
    code = -2 - ch[is_leaf]
    start, count = code >> 3, code & 7
    by_start = np.argsort(start, kind="stable")
    size = (count[by_start] + 3) // 4 * 4
    new_start = np.empty_like(start)
    new_start[by_start] = np.concatenate([[0], np.cumsum(size)[:-1]])
    ch[is_leaf] = -(2 + new_start * 8 + count)
    total = int(size.sum()) or 4
    slots = np.full(total, -1, np.int64)
    rep = np.repeat(np.arange(len(start)), count)
    within = np.arange(len(rep)) - np.repeat(np.cumsum(count) - count, count)
    slots[new_start[rep] + within] = start[rep] + within
    return ch.astype(np.int32), slots
