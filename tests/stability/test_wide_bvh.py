"""The 4-wide BVH (warp_rt.rendering.accel.wide_bvh) answers hit for hit as ``wp.mesh_query_ray``.

The same triangles, the same padded boxes, the same watertight triangle test: on every hard case
(rays aimed at the vertices and edges of closed meshes from inside and from 3, 1e3 and 1e5 sizes
away, at the origin and 1e5 from it; a deliberately deep tree; grazing rays in a mesh's plane;
triangle soups at tiny and huge scales) the closest triangle is the same and t is the same bits,
through the renderer's ray cast (scene entry, then the single-mesh fast path with ``geom.wide_on``
1 or 0).  Shadow rays (any hit) agree too.  The traversal the scene query uses is native code
(device.wide_bvh.make_native_query); the same traversal in Warp's language (make_wide_query) and the
packet traversal (device.wide_packet, four rays at a time) give every ray the same t, u, v and triangle
bit for bit (assert_traversals_agree).
"""

from __future__ import annotations

import numpy as np
import pytest
import warp as wp
from tests.rendering.accel.test_deep_bvh import brute_force, deep_mesh

from warp_rt.rendering.accel import wide_bvh
from warp_rt.rendering.accel.device.cast import cast_kernel, packet_normals
from warp_rt.rendering.accel.device.traverse import normal_to_world
from warp_rt.rendering.accel.device.wide_bvh import (make_wide_query, soa_normal, wide_any_hit,
                                                     wide_closest_hit)
from warp_rt.rendering.accel.device import wide_packet
from warp_rt.rendering.accel.device.wide_packet import packet_traverse, packet_traverse16
from warp_rt.rendering.accel.padded_mesh import make_padded_mesh
from warp_rt.rendering.accel.device.query import LANE_OFF, STATIC_QUERY, packet_closest
from warp_rt.rendering.device.types import Hit, SceneData, WideMesh
from warp_rt.rendering.raycast_api import build_mesh, cast_rays_prebuilt

from .test_watertight import CLOSED_MESHES, aimed_rays


def _cast(handle, o, d, wide: int):
    n = len(o)
    handle.data.geom.wide_on = wide
    t, prim, nrm = wp.zeros(n, dtype=float), wp.zeros(n, dtype=int), wp.zeros(n, dtype=wp.vec3)
    wp.launch(cast_kernel, dim=n, inputs=[handle.data_array(), 0, wp.array(o, dtype=wp.vec3),
                                          wp.array(d, dtype=wp.vec3), t, prim, nrm])
    return t.numpy(), prim.numpy(), nrm.numpy()


def assert_same_hits(points, tris, o, d, shared: bool | None = True) -> np.ndarray:
    """Cast through the wide BVH and through wp.mesh_query_ray: same hits, same triangles, same t.
    Returns t."""
    handle = build_mesh(points, tris, "cpu")
    assert handle.data.geom.single_mesh == 1
    faces = handle.data.geom.wide.tri_face.numpy()  # the upload built it (accel.wide_bvh.wide_allowed)
    assert sorted(faces[faces >= 0].tolist()) == list(range(len(tris)))  # each triangle once, -1 pads
    o = np.ascontiguousarray(o, np.float32)
    d = np.ascontiguousarray(d, np.float32)
    ref = _cast(handle, o, d, 0)
    wide = _cast(handle, o, d, 1)
    hit = np.isfinite(ref[0])
    np.testing.assert_array_equal(np.isfinite(wide[0]), hit)
    np.testing.assert_array_equal(wide[0][hit], ref[0][hit])  # bit for bit (the issue asks for 1e-6 relative)
    same = hit & (wide[1] == ref[1])
    assert_ties(points, tris, ref[1][hit & ~same], wide[1][hit & ~same], shared)
    np.testing.assert_array_equal(wide[2][same], ref[2][same])  # world normals
    # cast_rays traces four consecutive rays a packet (raycast_api.PACKETS): the single-ray wide cast's answers
    packed = cast_rays_prebuilt(handle, o, d)
    np.testing.assert_array_equal(packed["t"], wide[0])
    alike = packed["prim"] == wide[1]
    np.testing.assert_array_equal(packed["normal"][alike & hit], wide[2][alike & hit])
    a, b = wide[1][~alike], packed["prim"][~alike]
    if shared is not None and len(a):
        assert_ties(points, tris, np.maximum(a, b), np.minimum(a, b), shared)
    return ref[0]


def assert_ties(points, tris, a: np.ndarray, b: np.ndarray, shared: bool | None = True) -> None:
    """Another triangle than wp.mesh_query_ray's only in a tie: met at the same t (checked by the caller;
    the wide BVH then names the lowest index) and, with ``shared``, sharing a vertex position with the
    reference's (the ray went through their shared edge or vertex; False: soups, whose triangles cross
    and, 1e6 from the origin, round onto each other).  Triangle soups at 1e-18 meet unrelated
    triangles at the same t too (``shared`` None: t alone is checked): their edge functions'
    products (~1e-36) are subnormal, t comes out coarsely rounded, and Warp's fmaf and the float64
    emulation of it (device.wide_bvh._edge) part ways on which of those triangles count as hit."""
    if shared is None:
        return
    assert (b < a).all()
    if not shared:
        return
    p = np.asarray(points, np.float32)[np.asarray(tris)]
    shared = (p[a][:, :, None, :] == p[b][:, None, :, :]).all(-1).any((1, 2))
    assert shared.all(), f"{(~shared).sum()} rays hit another triangle that shares no vertex"


@wp.kernel(enable_backward=False)
def _direct(m: WideMesh, mesh: wp.uint64, o: wp.array(dtype=wp.vec3), d: wp.array(dtype=wp.vec3),
            t_max: wp.array(dtype=float), out: wp.array(dtype=wp.vec4)):
    """(wide t, wide face, reference t, reference face) and any-hit flags packed in out[2 i + 1]."""
    i = wp.tid()
    h = wide_closest_hit(m, o[i], d[i], t_max[i])
    q = wp.mesh_query_ray(mesh, o[i], d[i], t_max[i])
    out[2 * i] = wp.vec4(wp.where(h.result, h.t, -1.0), float(wp.where(h.result, h.face, -1)),
                         wp.where(q.result, q.t, -1.0), float(wp.where(q.result, q.face, -1)))
    a = wide_any_hit(m, o[i], d[i], t_max[i]).result
    b = wp.mesh_query_ray_anyhit(mesh, o[i], d[i], t_max[i])
    out[2 * i + 1] = wp.vec4(wp.where(a, 1.0, 0.0), wp.where(b, 1.0, 0.0), 0.0, 0.0)


_warp_closest = make_wide_query(False, False)  # the traversal in Warp's language (its boxes by Warp's code too)
_warp_any = make_wide_query(True, False)
_nslab_closest = make_wide_query(False, True)  # the Warp-language query, its boxes by native slab4


@wp.kernel(enable_backward=False)
def _variants(m: WideMesh, o: wp.array(dtype=wp.vec3), d: wp.array(dtype=wp.vec3), t_max: wp.array(dtype=float),
              out: wp.array(dtype=wp.vec4)):
    """Per ray: the native query's (t, u, v, face), the Warp-language query's, (native, Warp-language) any hit,
    the Warp-language query's with its boxes tested by the native slab4."""
    i = wp.tid()
    h = wide_closest_hit(m, o[i], d[i], t_max[i])
    w = _warp_closest(m, o[i], d[i], t_max[i])
    g = _nslab_closest(m, o[i], d[i], t_max[i])
    out[4 * i] = wp.vec4(wp.where(h.result, h.t, -1.0), h.u, h.v, float(h.face))
    out[4 * i + 1] = wp.vec4(wp.where(w.result, w.t, -1.0), w.u, w.v, float(w.face))
    out[4 * i + 3] = wp.vec4(wp.where(g.result, g.t, -1.0), g.u, g.v, float(g.face))
    out[4 * i + 2] = wp.vec4(wp.where(wide_any_hit(m, o[i], d[i], t_max[i]).result, 1.0, 0.0),
                             wp.where(_warp_any(m, o[i], d[i], t_max[i]).result, 1.0, 0.0), 0.0, 0.0)


@wp.kernel(enable_backward=False)
def _packets(m: WideMesh, o: wp.array(dtype=wp.vec3), d: wp.array(dtype=wp.vec3), t_max: wp.array(dtype=float),
             lanes16: int, out: wp.array(dtype=wp.vec4)):
    """Rays 4p .. 4p + 3 as one packet (the last ones repeated to fill it): (t, u, v, face) of each, through
    packet_traverse16 (``lanes16``) or packet_traverse."""
    p = wp.tid()
    n = o.shape[0]
    i0 = wp.min(4 * p, n - 1)
    i1 = wp.min(4 * p + 1, n - 1)
    i2 = wp.min(4 * p + 2, n - 1)
    i3 = wp.min(4 * p + 3, n - 1)
    tm = wp.vec4(t_max[i0], t_max[i1], t_max[i2], t_max[i3])
    r = wp.mat44()
    if lanes16 != 0:
        r = packet_traverse16(m.boxes, m.children, m.tri_face, m.tri_soa, o[i0], d[i0], o[i1], d[i1],
                              o[i2], d[i2], o[i3], d[i3], tm)
    else:
        r = packet_traverse(m.boxes, m.children, m.tri_face, m.tri_soa, o[i0], d[i0], o[i1], d[i1], o[i2], d[i2],
                            o[i3], d[i3], tm)
    for k in range(4):
        if 4 * p + k < n:
            j = int(r[k, 3])
            face = -1
            t = -1.0
            if j >= 0:
                face = m.tri_face[j]
                t = r[k, 0]
            out[4 * p + k] = wp.vec4(t, r[k, 1], r[k, 2], float(face))


def assert_traversals_agree(wide, o, d, t_max, points, tris, shared: bool | None = True) -> None:
    """The native traversal (what the scene query uses) and the same traversal in Warp's language give each
    ray the same t, u, v and triangle, bit for bit, and the same any hit; the packet traversal (4 rays at a
    time) the same t, and the same triangle but in a tie (see assert_ties)."""
    n = len(o)
    m = wide_bvh.wide_struct(wide)
    oa, da, ta = wp.array(o, dtype=wp.vec3), wp.array(d, dtype=wp.vec3), wp.array(t_max, dtype=float)
    out = wp.zeros(4 * n, dtype=wp.vec4)
    wp.launch(_variants, dim=n, inputs=[m, oa, da, ta, out])
    packets = []
    for lanes16 in (0, 1):
        pk = wp.zeros(n, dtype=wp.vec4)
        wp.launch(_packets, dim=(n + 3) // 4, inputs=[m, oa, da, ta, lanes16, pk])
        packets.append(pk.numpy())
    # sixteen lanes (a node's boxes, a leaf's block of four triangles against the four rays at once): the same
    # operations as four, so the same t, u, v and triangle on every ray, ties included (the same visiting order)
    np.testing.assert_array_equal(packets[1].view(np.uint32), packets[0].view(np.uint32))
    r = out.numpy().reshape(-1, 4, 4)
    native, warp_lang = r[:, 0], r[:, 1]
    np.testing.assert_array_equal(r[:, 3].view(np.uint32), warp_lang.view(np.uint32))  # slab4 or _slab4
    hit = native[:, 0] >= 0
    np.testing.assert_array_equal(native[:, 0].view(np.uint32), warp_lang[:, 0].view(np.uint32))
    np.testing.assert_array_equal(native[:, 3], warp_lang[:, 3])
    np.testing.assert_array_equal(native[hit, 1:3].view(np.uint32), warp_lang[hit, 1:3].view(np.uint32))
    np.testing.assert_array_equal(r[:, 2, 0], r[:, 2, 1])  # any hit
    packet = packets[0]
    same = packet[:, 3] == native[:, 3]
    np.testing.assert_array_equal(packet[same, 0].view(np.uint32), native[same, 0].view(np.uint32))
    np.testing.assert_array_equal(packet[:, 0], native[:, 0])  # a tie's t: the same value (0.0 ties -0.0)
    np.testing.assert_array_equal(packet[hit & same, 1:3].view(np.uint32), native[hit & same, 1:3].view(np.uint32))
    # another triangle only in a tie at a shared edge or vertex (t is the same, checked above): there a leaf's
    # entry distance can round past the tie's t, so which tied triangle is met first decides, and the packet
    # visits in its own order
    a, b = native[~same, 3].astype(np.int64), packet[~same, 3].astype(np.int64)
    assert (a >= 0).all() and (b >= 0).all()
    if shared is not None and len(a):
        assert_ties(points, tris, np.maximum(a, b), np.minimum(a, b), shared)


def direct_compare(points, tris, o, d, t_max, shared: bool | None = True) -> np.ndarray:
    """wide_closest_hit / wide_any_hit against mesh_query_ray(_anyhit) on the same padded mesh, any t_max."""
    pm = make_padded_mesh(points, tris, "cpu")
    wide = wide_bvh.build_wide_bvh(points, tris, "cpu")
    out = wp.zeros(2 * len(o), dtype=wp.vec4)
    wp.launch(_direct, dim=len(o), inputs=[wide_bvh.wide_struct(wide), pm.mesh.id, wp.array(o, dtype=wp.vec3),
                                           wp.array(d, dtype=wp.vec3), wp.array(t_max, dtype=float), out])
    assert_traversals_agree(wide, o, d, t_max, points, tris, shared)
    r = out.numpy().reshape(-1, 2, 4)
    np.testing.assert_array_equal(r[:, 0, 0], r[:, 0, 2])  # t (-1: miss)
    differ = r[:, 0, 1] != r[:, 0, 3]  # face: the same, or a tie at a shared edge or vertex
    assert_ties(points, tris, r[differ, 0, 3].astype(np.int64), r[differ, 0, 1].astype(np.int64), shared)
    np.testing.assert_array_equal(r[:, 1, 0], r[:, 1, 1])  # any hit
    return r[:, 0, 2]


@pytest.mark.parametrize("name", sorted(CLOSED_MESHES))
@pytest.mark.parametrize("offset", [0.0, 1e5])
@pytest.mark.parametrize("distance", [3.0, 1e3, 1e5])
def test_wide_bvh_hits_as_mesh_query_ray_at_edges_and_vertices(name, offset, distance):
    pts, tris, o, d, tol = aimed_rays(name, offset, distance)
    t = assert_same_hits(pts, tris, o, d)
    assert np.isfinite(t).all()  # watertight: the padded boxes let no aimed ray slip between them
    assert np.all(t <= 1.0 + tol)
    o32, d32 = np.ascontiguousarray(o, np.float32), np.ascontiguousarray(d, np.float32)
    assert_traversals_agree(wide_bvh.build_wide_bvh(pts, tris, "cpu"), o32, d32, np.full(len(o), 1e30, np.float32),
                            pts, tris)


def test_deep_tree_fits_the_stack_and_loses_no_hit():
    points, tris = deep_mesh()
    corners = points[tris].astype(np.float32)
    tree = wide_bvh.build_binary(corners.min(1), corners.max(1))
    # the object median below SAH_MAX_DEPTH levels bounds the depth whatever the triangles
    assert tree.depth <= wide_bvh.SAH_MAX_DEPTH + int(np.ceil(np.log2(len(tris)))) + 1
    wide = wide_bvh.collapse(tree)
    assert (wide_bvh.WIDTH - 1) * wide.depth + 1 <= wide_bvh.STACK_SIZE
    assert sorted(wide.order.tolist()) == list(range(len(tris)))  # every triangle in exactly one leaf
    n = 48
    xs = np.linspace(-0.9, 0.9, n)
    gx, gy = np.meshgrid(xs, xs)
    o = np.stack([gx.ravel(), gy.ravel(), np.full(n * n, 10.0)], -1)
    d = np.tile([0.0, 0.0, -1.0], (n * n, 1))
    t = assert_same_hits(points, tris, o, d)
    expect = brute_force(points.astype(np.float32).astype(np.float64), tris, o, d)
    np.testing.assert_array_equal(np.isfinite(t), np.isfinite(expect))
    np.testing.assert_allclose(t[np.isfinite(t)], expect[np.isfinite(t)], rtol=1e-5)
    wide = wide_bvh.build_wide_bvh(points, tris, "cpu")
    assert wide.depth == wide_bvh.collapse(tree).depth
    assert_traversals_agree(wide, o.astype(np.float32), d.astype(np.float32), np.full(len(o), 1e30, np.float32),
                            points, tris)


def test_leaves_in_blocks_of_four():
    """pad_leaves moves every leaf to a multiple of 4 (one or two tri_soa blocks), in the same order, each triangle
    once (-1 pads), and tri_soa holds each slot's triangle's exact vertices in its lane; a leaf of 7 takes two
    blocks."""
    children = np.array([[-(2 + 0 * 8 + 7), -(2 + 7 * 8 + 1), 1, -1], [-(2 + 8 * 8 + 3), -1, -1, -1]], np.int32)
    ch, slots = wide_bvh.pad_leaves(children, np.arange(11))
    np.testing.assert_array_equal(ch, [[-(2 + 0 * 8 + 7), -(2 + 8 * 8 + 1), 1, -1], [-(2 + 12 * 8 + 3), -1, -1, -1]])
    np.testing.assert_array_equal(slots, [0, 1, 2, 3, 4, 5, 6, -1, 7, -1, -1, -1, 8, 9, 10, -1])
    for points, tris in (deep_mesh(), _grid(33)):
        pm = make_padded_mesh(points, tris, "cpu")
        for wide in (wide_bvh.build_wide_bvh(points, tris, "cpu"),
                     wide_bvh.build_wide_bvh(points, tris, "cpu", padded=pm)):
            _assert_blocks(wide, pm, len(tris))


def _assert_blocks(wide, pm, n_tri: int) -> None:
    """test_leaves_in_blocks_of_four on one wide BVH of ``n_tri`` triangles (``pm`` its padded mesh)."""
    refs = wide.children.numpy()
    code = -2 - refs[refs < -1]
    start, count = code >> 3, code & 7
    assert (start % 4 == 0).all() and (count >= 1).all()
    face = wide.tri_face.numpy()
    assert sorted(face[face >= 0].tolist()) == list(range(n_tri))
    inside = np.zeros(len(face), bool)
    for a, c in zip(start, count):
        inside[a:a + c] = True
    np.testing.assert_array_equal(face >= 0, inside)  # the leaves' slots hold triangles, the rest pads
    soa = wide.tri_soa.numpy().reshape(-1, 3, 3, 4).transpose(0, 3, 1, 2).reshape(-1, 3, 3)
    exact = pm.points.numpy().reshape(-1, 3, 3)  # the padded mesh's exact corners, as mesh_query_ray's
    np.testing.assert_array_equal(soa[face >= 0].view(np.uint32), exact[face[face >= 0]].view(np.uint32))


@wp.kernel(enable_backward=False)
def _normals(m: WideMesh, hits: wp.array(dtype=wp.mat44), w2o: wp.mat44, out: wp.array(dtype=wp.vec3)):
    p = wp.tid()
    h = hits[p]
    nn = packet_normals(m.tri_soa, h, w2o)
    for k in range(4):
        out[8 * p + k] = wp.vec3(nn[k, 0], nn[k, 1], nn[k, 2])
        out[8 * p + 4 + k] = normal_to_world(w2o, soa_normal(m, int(h[k, 3])))


def test_packet_normals_as_one_ray_at_a_time():
    """The packets' normals, four at a time on four lanes (cast.packet_normals), are normal_to_world(soa_normal)
    bit for bit, under a rotated, unevenly scaled, sheared object frame too."""
    pts, tris = _grid(33)
    pts = pts.copy()
    pts[:, 2] = 0.3 * np.sin(4 * pts[:, 0]) * np.cos(2 * pts[:, 1])
    wide = wide_bvh.build_wide_bvh(pts, tris, "cpu")
    face = wide.tri_face.numpy()
    rng = np.random.default_rng(3)
    j = rng.choice(np.flatnonzero(face >= 0), (500, 4)).astype(np.float32)
    hits = np.zeros((500, 4, 4), np.float32)
    hits[:, :, 3] = j
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    m = np.eye(4, dtype=np.float32)
    m[:3, :3] = q @ np.diag([0.5, 2.0, 7.0]) @ np.array([[1, 0.3, 0], [0, 1, 0], [0, 0, 1]])
    for w2o in (np.eye(4, dtype=np.float32), m.astype(np.float32)):
        out = wp.zeros(8 * 500, dtype=wp.vec3)
        wp.launch(_normals, dim=500, inputs=[wide_bvh.wide_struct(wide), wp.array(hits, dtype=wp.mat44),
                                             wp.mat44(*w2o.ravel().tolist()), out])
        r = out.numpy().reshape(500, 2, 4, 3)
        np.testing.assert_array_equal(r[:, 0].view(np.uint32), r[:, 1].view(np.uint32))
        assert np.allclose(np.linalg.norm(r[:, 0], axis=-1), 1.0, atol=1e-6)


def _grid(n: int, scale: float = 1.0, offset: float = 0.0):
    x, y = np.meshgrid(np.linspace(-1, 1, n), np.linspace(-1, 1, n))
    pts = np.stack([x.ravel(), y.ravel(), np.zeros(n * n)], -1) * scale + offset
    i = np.arange(n * n).reshape(n, n)
    a, b, c, e = i[:-1, :-1].ravel(), i[:-1, 1:].ravel(), i[1:, :-1].ravel(), i[1:, 1:].ravel()
    return pts.astype(np.float32), np.concatenate([np.stack([a, b, c], -1), np.stack([b, e, c], -1)]).astype(np.int32)


def test_grazing_rays_and_rays_along_shared_edges():
    pts, tris = _grid(17)
    rng = np.random.default_rng(5)
    n = 3000
    # in the grid's plane (z = 0, d_z = 0: coplanar, the triangle test's degenerate case), just above and
    # below it at grazing angles, and down through vertices and along the shared edges
    o = np.concatenate([np.c_[rng.uniform(-2, 2, (n, 2)), np.zeros(n)],
                        np.c_[rng.uniform(-2, 2, (n, 2)), rng.choice([-1e-6, 1e-6], n)],
                        np.c_[pts[rng.integers(0, len(pts), n), :2], np.full(n, 1.0)]])
    d = np.concatenate([np.c_[rng.normal(size=(n, 2)), np.zeros(n)],
                        np.c_[rng.normal(size=(n, 2)), rng.choice([-1e-4, 1e-4], n)],
                        np.tile([0.0, 0.0, -1.0], (n, 1))])
    t = assert_same_hits(pts, tris, o, d)
    assert np.isfinite(t[2 * n:]).all()  # straight down through vertices: always a hit
    direct_compare(pts, tris, o.astype(np.float32), d.astype(np.float32), np.full(len(o), 1e30, np.float32))


@pytest.mark.parametrize("scale,offset", [(1.0, 0.0), (1e-18, 0.0), (1e12, 0.0), (1.0, 1e6), (1e-3, 1e4)])
def test_random_soups_at_tiny_and_huge_coordinates(scale, offset):
    rng = np.random.default_rng(11)
    n_tri = 3000
    centres = rng.uniform(-1, 1, (n_tri, 1, 3))
    pts = ((centres + 0.08 * rng.normal(size=(n_tri, 3, 3))).reshape(-1, 3) * scale + offset).astype(np.float32)
    tris = np.arange(3 * n_tri, dtype=np.int32).reshape(-1, 3)
    m = 4000
    o = (rng.uniform(-1.2, 1.2, (m, 3)) * scale + offset).astype(np.float32)
    d = rng.normal(size=(m, 3)).astype(np.float32)
    d[: m // 4, 0] = 0.0  # zero direction components (the slab test's robust case)
    ties = None if scale < 1e-6 else False
    t = assert_same_hits(pts, tris, o, d, shared=ties)
    assert 0.5 < np.isfinite(t).mean()
    t_max = (rng.uniform(0.0, 2.0, m) * scale).astype(np.float32)  # short rays: shadow-ray and t_max culling
    direct_compare(pts, tris, o, d, t_max, shared=ties)


@pytest.mark.parametrize("n_tri", [1, 2, 5, 17])
def test_tiny_meshes_one_leaf_and_empty_slots(n_tri):
    rng = np.random.default_rng(n_tri)
    pts = rng.uniform(-1, 1, (3 * n_tri, 3)).astype(np.float32)
    tris = np.arange(3 * n_tri, dtype=np.int32).reshape(-1, 3)
    o = rng.uniform(-2, 2, (2000, 3)).astype(np.float32)
    d = (rng.uniform(-1, 1, (2000, 3)) * 0.5 - 0.25 * o).astype(np.float32)
    t = direct_compare(pts, tris, o, d, np.full(len(o), 1e30, np.float32))
    assert (t >= 0).any()


def test_not_selected_on_gpu_or_when_off_or_too_big(monkeypatch):
    assert wide_bvh.wide_allowed("cpu", 1000)
    assert not wide_bvh.wide_allowed("cpu", 0)
    assert not wide_bvh.wide_allowed("cpu", wide_bvh.WIDE_MAX_TRIANGLES + 1)
    monkeypatch.setattr(wide_bvh, "WIDE_BVH", False)
    assert not wide_bvh.wide_allowed("cpu", 1000)
    pts, tris = _grid(5)
    assert build_mesh(pts, tris, "cpu").data.geom.wide_on == 0
    from warp_rt.rendering.device_scene import build_device_scene

    dev = build_device_scene(_instanced_scene()[0], "cpu", flat=False)  # WARP_RT_WIDE_BVH=0: no per-object one
    np.testing.assert_array_equal(dev.data.geom.proto_wide_on.numpy(), [0, 0, 0])


def test_warp_tree_is_read_and_checked():
    """The wide BVH collapses the padded wp.Mesh's own SAH tree, read from host memory and trusted only when
    the fields Python knows agree (accel.wide_bvh.tree_from_warp_mesh)."""
    pts, tris = _grid(33)
    pm = make_padded_mesh(pts, tris, "cpu")
    got = wide_bvh.tree_from_warp_mesh(pm.mesh, pm.points, len(tris))
    assert got is not None
    tree, root = got
    assert sorted(tree.order.tolist()) == list(range(len(tris)))  # every triangle in exactly one leaf
    corners = pm.points.numpy().reshape(-1, 3, 3)  # exact corners: inside the padded root box
    assert (tree.lo[root] < corners.min((0, 1))).all() and (tree.hi[root] > corners.max((0, 1))).all()
    leaves = tree.left < 0
    assert tree.count[leaves].sum() == len(tris)
    wide = wide_bvh.build_wide_bvh(pts, tris, "cpu", padded=pm)
    assert wide.source == "warp"
    assert wide_bvh.tree_from_warp_mesh(pm.mesh, pm.points, len(tris) + 1) is None  # counts disagree
    other = make_padded_mesh(pts, tris, "cpu")
    assert wide_bvh.tree_from_warp_mesh(pm.mesh, other.points, len(tris)) is None  # not this mesh's points


@pytest.mark.parametrize("distance", [3.0, 1e4])
def test_cast_packets_of_camera_rays_as_one_ray_a_thread(distance, monkeypatch):
    """raycast_api casts coherent rays (here a pinhole's 64 x 64 pixels, from near and from 1e4 away, where
    the scene entry moves the origins) four at a time: t, triangle and normal as the
    one-ray-a-thread cast's, but in ties at shared edges and vertices."""
    from warp_rt.rendering import raycast_api

    pts, tris = _grid(65)
    pts = pts.copy()
    pts[:, 2] = 0.05 * np.sin(5 * pts[:, 0]) * np.cos(3 * pts[:, 1])  # a bumpy sheet facing +z
    handle = build_mesh(pts, tris, "cpu")
    side = 64
    half = 0.9 / distance * np.linspace(-1, 1, side)  # the sheet's middle fills the view
    gx, gy = np.meshgrid(half, half)
    d = np.stack([gx.ravel(), gy.ravel(), -np.ones(side * side)], -1).astype(np.float32)
    o = np.tile(np.array([0.1, -0.2, distance], np.float32), (side * side, 1))
    u = (d / np.linalg.norm(d, axis=1, keepdims=True)).reshape(-1, 4, 3)  # the packets: four pixels of a row
    assert (np.einsum("pkc,pc->pk", u, u[:, 0]) >= wide_packet.PACKET_COS).all()  # every one traced as a packet
    packed = raycast_api.cast_rays_prebuilt(handle, o, d, 1)
    monkeypatch.setattr(raycast_api, "PACKETS", False)
    single = raycast_api.cast_rays_prebuilt(handle, o, d, 1)
    hit = np.isfinite(single["t"])
    assert hit.mean() > 0.9
    np.testing.assert_array_equal(packed["t"].view(np.uint32), single["t"].view(np.uint32))
    same = packed["prim"] == single["prim"]
    np.testing.assert_array_equal(packed["normal"][same & hit], single["normal"][same & hit])
    a, b = single["prim"][~same], packed["prim"][~same]
    if len(a):
        assert_ties(pts, tris, np.maximum(a, b), np.minimum(a, b))


@wp.kernel(enable_backward=False)
def _scene_hits(scenes: wp.array(dtype=SceneData), o: wp.array(dtype=wp.vec3), d: wp.array(dtype=wp.vec3),
                t: wp.array(dtype=float), obj: wp.array(dtype=int), face: wp.array(dtype=int),
                n: wp.array(dtype=wp.vec3), blocked: wp.array(dtype=int)):
    i = wp.tid()
    h = STATIC_QUERY.intersect(scenes[0], o[i], d[i], 1.0e30, 0.0)
    t[i] = h.t
    obj[i] = h.obj
    face[i] = h.face
    n[i] = h.n_obj
    blocked[i] = int(STATIC_QUERY.occluded(scenes[0], o[i], d[i], 0.9 * h.t, 0.0, -1))
    if h.obj >= 0:  # a shadow ray just past the hit must find it (any hit through the same per-object test)
        blocked[i] += 2 * int(STATIC_QUERY.occluded(scenes[0], o[i], d[i], h.t * 1.0001, 0.0, -1))


def _rotation(axis, angle: float) -> np.ndarray:
    a = np.asarray(axis, np.float64) / np.linalg.norm(axis)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    m = np.eye(4)
    m[:3, :3] = np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k
    return m


def _instanced_scene():
    """Two large prototypes (wide BVHs of their own) and a 12-triangle box (kept below WIDE_OBJECT_MIN_TRIANGLES by
    the tests that mix both: wp.mesh_query_ray), placed 14 times: moved, scaled (non-uniformly, one mirrored), rotated."""
    from scene_builders import make_scene

    from .helpers import box_prototype, uv_sphere_prototype

    protos = (uv_sphere_prototype(1.0, segments=24, rings=12), box_prototype((-1.0, -0.7, -0.3), (1.3, 0.9, 2.1),
                                                                             subdivisions=4),
              box_prototype((-1.0, -1.0, -1.0), (1.0, 1.0, 1.0), subdivisions=1))
    rng = np.random.default_rng(3)
    placements = []
    for k in range(14):
        m = _rotation(rng.normal(size=3), rng.uniform(0, 2 * np.pi))
        s = np.diag([*rng.uniform(0.3, 1.5, 3), 1.0])
        if k == 5:
            s[0, 0] = -s[0, 0]  # a mirroring placement
        m = m @ s
        m[:3, 3] = rng.uniform(-6, 6, 3)
        placements.append((k % 3, m))
    return make_scene(prototypes=protos, placements=placements), placements


def _scene_cast(dev, o, d):
    n = len(o)
    out = [wp.zeros(n, dtype=float), wp.zeros(n, dtype=int), wp.zeros(n, dtype=int), wp.zeros(n, dtype=wp.vec3),
           wp.zeros(n, dtype=int)]
    wp.launch(_scene_hits, dim=n, inputs=[dev.data_array(), wp.array(o, dtype=wp.vec3), wp.array(d, dtype=wp.vec3),
                                          *out])
    return [a.numpy() for a in out]


def test_instanced_objects_hit_as_mesh_query_ray(monkeypatch):
    """The two-level traversal's per-object tests (no flat mesh: as warp_rt.live uploads) through each large
    prototype's own wide BVH against wp.mesh_query_ray: the same object, triangle, t bit for bit and object-space
    normal, on rays aimed at every placed vertex and at random points; shadow rays agree."""
    import warp_rt.rendering.accel.wide_bvh as wb
    from warp_rt.rendering.device_scene import build_device_scene

    monkeypatch.setattr(wb, "WIDE_OBJECT_MIN_TRIANGLES", 13)  # the 12-triangle box stays with wp.mesh_query_ray

    scene, placements = _instanced_scene()
    dev = build_device_scene(scene, "cpu", flat=False)
    g = dev.data.geom
    assert g.flat_mesh == 0 and g.single_mesh == 0
    np.testing.assert_array_equal(g.proto_wide_on.numpy(), [1, 1, 0])  # the 12-triangle box keeps mesh_query_ray
    assert g.proto_wide.numpy().shape == (3,)
    rng = np.random.default_rng(11)
    targets = [np.c_[scene.prototypes[p].points, np.ones(len(scene.prototypes[p].points))] @ m.T
               for p, m in placements]
    targets = np.concatenate([t[:, :3] for t in targets] + [rng.uniform(-7, 7, (2000, 3))])
    origins = rng.normal(size=(4, 3)) * 20.0
    o = np.repeat(origins, len(targets), axis=0).astype(np.float32)
    d = (np.tile(targets, (4, 1)) - o).astype(np.float32)
    wide = _scene_cast(dev, o, d)
    on = g.proto_wide_on
    g.proto_wide_on = wp.zeros(3, dtype=int)
    ref = _scene_cast(dev, o, d)
    g.proto_wide_on = on
    hit = ref[1] >= 0
    assert 0.3 < hit.mean() < 0.95
    np.testing.assert_array_equal(wide[1], ref[1])  # the same object ...
    np.testing.assert_array_equal(wide[0][hit], ref[0][hit])  # ... at the same t, bit for bit
    same = hit & (wide[2] == ref[2])
    other = hit & ~same  # a tie at a shared edge or vertex: the wide BVH names the lowest triangle index
    aimed = np.tile(np.arange(len(targets)) < len(targets) - 2000, 4)  # at a placed vertex: every tri there ties
    assert not other[~aimed].any()  # random targets: no tie, the same triangle
    assert other.sum() < 0.05 * hit.sum()
    for k in np.flatnonzero(other):
        tris = scene.prototypes[int(scene.instances.prototype[ref[1][k]])].triangles
        pts = scene.prototypes[int(scene.instances.prototype[ref[1][k]])].points
        assert_ties(pts, tris, np.array([ref[2][k]]), np.array([wide[2][k]]))
    np.testing.assert_array_equal(wide[3][same], ref[3][same])
    np.testing.assert_array_equal(wide[4], ref[4])  # occlusion short of and just past the hit
    assert (ref[4][hit] & 2).all() and not (ref[4][hit] & 1).any()


# ---- the top-level packet entry (query.packet_closest): four rays through the top level, the wide objects that
# several of them enter traced as one packet; each ray's hit is the per-ray intersect's -------------------------

@wp.func
def _put(h: Hit, i: int, t: wp.array(dtype=float), obj: wp.array(dtype=int), face: wp.array(dtype=int),
         n: wp.array(dtype=wp.vec3)):
    t[i] = h.t
    obj[i] = h.obj
    face[i] = h.face
    n[i] = h.n_obj


@wp.kernel(enable_backward=False)
def _scene_packets(scenes: wp.array(dtype=SceneData), o: wp.array(dtype=wp.vec3), d: wp.array(dtype=wp.vec3),
                   t_max: wp.array(dtype=float), t: wp.array(dtype=float), obj: wp.array(dtype=int),
                   face: wp.array(dtype=int), n: wp.array(dtype=wp.vec3)):
    """Rays 4p .. 4p + 3 as one packet (packet_closest), each with its own t_max."""
    p = wp.tid()
    i = 4 * p
    r = packet_closest(scenes[0], o[i], d[i], o[i + 1], d[i + 1], o[i + 2], d[i + 2], o[i + 3], d[i + 3],
                       wp.vec4(t_max[i], t_max[i + 1], t_max[i + 2], t_max[i + 3]))
    _put(r.h0, i, t, obj, face, n)
    _put(r.h1, i + 1, t, obj, face, n)
    _put(r.h2, i + 2, t, obj, face, n)
    _put(r.h3, i + 3, t, obj, face, n)


@wp.kernel(enable_backward=False)
def _scene_rays(scenes: wp.array(dtype=SceneData), o: wp.array(dtype=wp.vec3), d: wp.array(dtype=wp.vec3),
                t_max: wp.array(dtype=float), t: wp.array(dtype=float), obj: wp.array(dtype=int),
                face: wp.array(dtype=int), n: wp.array(dtype=wp.vec3)):
    """The per-ray static intersect (one ray a thread)."""
    i = wp.tid()
    _put(STATIC_QUERY.intersect(scenes[0], o[i], d[i], t_max[i], 0.0), i, t, obj, face, n)


@wp.kernel(enable_backward=False)
def _packet_walk(scenes: wp.array(dtype=SceneData), o: wp.array(dtype=wp.vec3), d: wp.array(dtype=wp.vec3),
                 count: wp.array(dtype=int), full: wp.array(dtype=int)):
    """Per packet: the objects its top-level walk lists (-1: too many) and how many all four rays entered."""
    p = wp.tid()
    i = 4 * p
    r = wide_packet.packet_objects(scenes[0].geom.bvh, o[i], d[i], o[i + 1], d[i + 1], o[i + 2], d[i + 2], o[i + 3],
                                   d[i + 3], wp.vec4(1.0e30))
    count[p] = r[0]
    for e in range(r[0]):
        if r[2 + 2 * e] == 15:
            full[p] += 1


def _walks(dev, o, d) -> tuple[np.ndarray, np.ndarray]:
    count, full = wp.zeros(len(o) // 4, dtype=int), wp.zeros(len(o) // 4, dtype=int)
    wp.launch(_packet_walk, dim=len(o) // 4, inputs=[dev.data_array(), wp.array(o, dtype=wp.vec3),
                                                     wp.array(d, dtype=wp.vec3), count, full])
    return count.numpy(), full.numpy()


def _trace(kernel, dev, o, d, t_max, dim: int):
    n = len(o)
    out = [wp.zeros(n, dtype=float), wp.zeros(n, dtype=int), wp.zeros(n, dtype=int), wp.zeros(n, dtype=wp.vec3)]
    wp.launch(kernel, dim=dim, inputs=[dev.data_array(), wp.array(o, dtype=wp.vec3), wp.array(d, dtype=wp.vec3),
                                       wp.array(t_max, dtype=float), *out])
    return [a.numpy() for a in out]


def assert_packets_agree(scene, dev, o, d, t_max=None, twins=()) -> np.ndarray:
    """packet_closest on rays 4p .. 4p + 3 against the per-ray intersect: t bit for bit on every ray, the same object
    (but between the object rows of a ``twins`` pair: the same prototype at the same place, a tie), the same
    triangle but in a tie at a shared edge or vertex (assert_ties), the same object-space normal.  Returns the
    per-ray hits' object rows."""
    n = len(o)
    assert n % 4 == 0
    o, d = np.ascontiguousarray(o, np.float32), np.ascontiguousarray(d, np.float32)
    t_max = np.full(n, 1e30, np.float32) if t_max is None else np.ascontiguousarray(t_max, np.float32)
    ref = _trace(_scene_rays, dev, o, d, t_max, n)
    got = _trace(_scene_packets, dev, o, d, t_max, n // 4)
    np.testing.assert_array_equal(got[0].view(np.uint32), ref[0].view(np.uint32))
    other = got[1] != ref[1]
    pairs = {frozenset(p) for p in twins}
    assert all(frozenset((a, b)) in pairs for a, b in zip(ref[1][other], got[1][other])), "another object, no tie"
    same = ~other & (ref[1] >= 0)
    tie = same & (got[2] != ref[2])
    for k in np.flatnonzero(tie):
        proto = scene.prototypes[int(scene.instances.prototype[ref[1][k]])]
        assert_ties(proto.points, proto.triangles, np.array([max(ref[2][k], got[2][k])]),
                    np.array([min(ref[2][k], got[2][k])]))
    alike = same & ~tie
    np.testing.assert_array_equal(got[3][alike], ref[3][alike])
    return ref[1]


def _packet_rays(eye, target, spread: float, count: int, rng, pixel: float = 2e-3):
    """``count`` 2x2 packets of a pinhole at ``eye``: packet centres within ``spread`` of the direction to
    ``target``, the four rays ``pixel`` apart (wide_packet.coherent's neighbouring pixels)."""
    base = np.asarray(target, np.float64) - np.asarray(eye, np.float64)
    base /= np.linalg.norm(base)
    u = np.cross(base, [0.3, 0.2, 1.0])
    u /= np.linalg.norm(u)
    v = np.cross(base, u)
    c = rng.uniform(-spread, spread, (count, 2))
    offs = np.array([[0, 0], [1, 0], [0, 1], [1, 1]], np.float64) * pixel
    uv = (c[:, None, :] + offs[None]).reshape(-1, 2)
    d = base + uv[:, :1] * u + uv[:, 1:] * v
    return np.broadcast_to(np.asarray(eye, np.float64), d.shape), d


def test_top_level_packets_hit_as_the_per_ray_intersect(monkeypatch):
    """The 14 placed objects (wide BVHs of two prototypes, a 12-triangle box through wp.mesh_query_ray, moved,
    scaled, mirrored, rotated): coherent camera packets from four sides, packets aimed at placed vertices (rays
    through shared edges and vertices), incoherent packets (the four rays from different origins: each enters
    different objects) and random per-ray t_max (some rays stop short): the per-ray intersect's hits."""
    import warp_rt.rendering.accel.wide_bvh as wb
    from warp_rt.rendering.device_scene import build_device_scene

    monkeypatch.setattr(wb, "WIDE_OBJECT_MIN_TRIANGLES", 13)  # the 12-triangle box stays with wp.mesh_query_ray
    scene, placements = _instanced_scene()
    dev = build_device_scene(scene, "cpu", flat=False)
    rng = np.random.default_rng(21)
    o, d = [], []
    for eye in ((18.0, 2.0, 3.0), (-15.0, -9.0, 6.0), (1.0, 20.0, -4.0), (0.5, -1.0, 0.3)):  # the last inside
        a, b = _packet_rays(eye, (0.0, 0.0, 0.0), 0.5, 1500, rng)
        o.append(a)
        d.append(b)
    verts = np.concatenate([(np.c_[scene.prototypes[p].points, np.ones(len(scene.prototypes[p].points))] @ m.T)[:, :3]
                            for p, m in placements])
    aim = verts[rng.choice(len(verts), 800)]
    eye = rng.normal(size=(800, 3)) * 15.0
    o.append(np.repeat(eye, 4, 0))
    d.append(np.repeat(aim - eye, 4, 0) + rng.normal(size=(3200, 3)) * 1e-4)
    d[-1][::4] = aim - eye  # the packet's first ray exactly at the vertex
    o.append(rng.normal(size=(4000, 3)) * 15.0)  # incoherent: lanes with different origins and objects
    d.append(rng.uniform(-6, 6, (4000, 3)) - o[-1])
    o, d = np.concatenate(o), np.concatenate(d)
    objs = assert_packets_agree(scene, dev, o, d)
    assert 0.15 < (objs >= 0).mean() < 0.95 and len(np.unique(objs[objs >= 0])) == 14
    wide = dev.data.geom.proto_wide_on.numpy()[scene.instances.prototype[np.maximum(objs, 0)]] == 1
    assert ((objs >= 0) & wide).sum() > 2000 and ((objs >= 0) & ~wide).sum() > 300  # both kinds of object hit
    full = _trace(_scene_rays, dev, o, d, np.full(len(o), 1e30, np.float32), len(o))[0]
    t_max = np.where(rng.uniform(size=len(o)) < 0.5, full * rng.uniform(0.3, 1.2, len(o)), 1e30).astype(np.float32)
    t_max[rng.uniform(size=len(o)) < 0.1] = LANE_OFF  # lanes left out (a lidar beam's group past its last sub-ray)
    short = assert_packets_agree(scene, dev, o, d, t_max)
    assert ((short < 0) & (objs >= 0)).sum() > 500  # rays stopped short of their hit


def test_top_level_packets_in_hard_cases():
    """Overlapping objects (a sphere placed twice at the same place: ties between objects; spheres overlapping),
    packets entering more objects than the packet's top-level walk lists (wide_packet.PACKET_OBJECTS: ray by ray),
    huge (1e4) and tiny (1e-3) placements, an analytic sphere, and grazing rays in a box face's plane."""
    from scene_builders import make_scene
    from scene_builders import translate as translate4

    from warp_rt.core.scene import ShapeKind
    from warp_rt.rendering.device_scene import build_device_scene

    from .helpers import box_prototype, uv_sphere_prototype

    protos = (uv_sphere_prototype(1.0, segments=24, rings=12), box_prototype((-1.0, -1.0, -1.0), (1.0, 1.0, 1.0),
                                                                             subdivisions=3))
    row = wide_packet.PACKET_OBJECTS + 3
    placements = [(0, translate4(2.5 * k, 0.0, 0.0)) for k in range(row)]  # a row of spheres
    placements += [(0, translate4(0.0, 0.0, 0.0)), (0, translate4(0.6, 0.4, 0.0))]  # coincident, overlapping
    placements += [(1, translate4(0.0, 6.0, 0.0)), (1, translate4(0.0, -30.0, 0.0) @ np.diag([1e4, 1e4, 1e4, 1.0])
                                                    @ translate4(0.0, -1.0, 0.0)),
                   (1, translate4(0.0, 3.0, 3.0) @ np.diag([1e-3, 1e-3, 1e-3, 1.0]))]
    scene = make_scene(prototypes=protos, placements=placements,
                       shapes=((ShapeKind.SPHERE, translate4(4.0, 3.0, 0.0), (0.8,), 0),))
    dev = build_device_scene(scene, "cpu", flat=False)
    assert dev.data.geom.proto_wide_on.numpy().tolist() == [1, 1]
    rng = np.random.default_rng(8)
    o, d = [], []
    a, b = _packet_rays((-12.0, 0.05, 0.02), (2.5 * row, 0.0, 0.0), 0.04, 600, rng)  # along the row of spheres
    o.append(a)
    d.append(b)
    views = (((3.0, -8.0, 2.0), (0.3, 0.2, 0.0), 0.3), ((0.0, 3.0, 3.02), (0.0, 3.0, 3.0), 0.08),
             ((0.0, 2.0, 0.0), (0.0, -30.0, 0.0), 0.5), ((4.0, -6.0, 1.0), (4.0, 3.0, 0.0), 0.1))
    for eye, target, spread in views:  # overlapping spheres, the tiny box, the huge one, the analytic sphere
        a, b = _packet_rays(eye, target, spread, 600, rng)
        o.append(a)
        d.append(b)
    # grazing: packets in the plane z = 1 of the box at y = 6 (its top face) and just above and below it
    gz = np.repeat(np.array([1.0, 1.0 + 1e-6, 1.0 - 1e-6, 1.0]), 150)
    start = np.stack([np.full(600, -5.0), 6.0 + rng.uniform(-0.9, 0.9, 600), gz], -1)
    o.append(np.repeat(start, 4, 0))
    dg = np.tile([[1.0, 0.0, 0.0], [1.0, 1e-3, 0.0], [1.0, 0.0, 1e-9], [1.0, -1e-3, 0.0]], (600, 1))
    d.append(dg)
    o, d = np.concatenate(o), np.concatenate(d)
    twins = [(0, row)]  # sphere 0 and the coincident one
    objs = assert_packets_agree(scene, dev, o, d, twins=twins)
    hits = np.bincount(objs[objs >= 0], minlength=len(placements) + 1)
    assert (hits[[row + 1, row + 2, row + 3, row + 4]] > 50).all()  # overlapping, the boxes: huge and tiny
    assert hits[len(placements)] > 0  # the analytic sphere
    assert hits[0] + hits[row] > 100
    # along the row: most rays hit its first sphere (or its twin), every sphere of the row entered by the top level
    assert (np.isin(objs[:2400], [0, row])).mean() > 0.9
    count, full = _walks(dev, o.astype(np.float32), d.astype(np.float32))
    along = count[:600]  # along the row: more than PACKET_OBJECTS (ray by ray), or many within it
    assert (along == -1).mean() > 0.2 and (along > wide_packet.PACKET_OBJECTS // 2).mean() > 0.2
    assert (count[600:] > 0).mean() > 0.5 and (full[600:] > 0).mean() > 0.5  # the others: objects all four enter
