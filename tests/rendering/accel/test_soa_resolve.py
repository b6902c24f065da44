"""A mesh hit found by a 4-wide BVH is resolved from the leaf slot's ``tri_soa`` vertices (``Hit.slot``,
traverse.hit_triangle) instead of the prototype's ``wp.Mesh``: every Surface field is the Warp-mesh path's, bit for
bit, on the stability suite's hard cases.

Each ray's hit is resolved twice in one kernel: as the query gave it (the wide BVH's slot) and as a Hit without a
slot (``Hit()``'s default 0: the vertices read from the wp.Mesh, as before), and the two Surfaces (position, both
normals, ray offset, uv frame, ids, material, primvars, cos_view) are compared as bits; the slot's triangle is also
compared with numpy's ``points[triangles[face]]``.  Through the single-mesh fast path (per ray and 2x2 packets),
the top level's per-object tests (instanced, mirrored, per ray and packets), the timed query (moving objects) and
the flat mesh (world-space vertices: no slot, the wp.Mesh as before).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import warp as wp
from scene_builders import make_scene, translate

from warp_rt.core.motion_keys import SceneMotion, make_keys
from warp_rt.rendering.accel.device.query import STATIC_QUERY, make_scene_query, packet_closest
from warp_rt.rendering.accel.device.traverse import hit_triangle
from warp_rt.rendering.device.types import Hit, SceneData, Surface
from warp_rt.rendering.device_scene import build_device_scene

from tests.stability.helpers import box_prototype, uv_sphere_prototype
from tests.stability.test_watertight import CLOSED_MESHES, aimed_rays
from tests.stability.test_wide_bvh import _grid, _instanced_scene, _packet_rays

TIMED = make_scene_query(timed=True)
#: Floats per Surface dump (_dump) and per triangle (9 vertex coordinates).
FIELDS = 32


@wp.func
def _dump(s: Surface, out: wp.array2d(dtype=float), row: int):
    """Every Surface field as float32 (the ints are small: exact)."""
    vs = wp.mat33(s.p[0], s.p[1], s.p[2], s.ng[0], s.ng[1], s.ng[2], s.ns[0], s.ns[1], s.ns[2])
    for k in range(9):
        out[row, k] = vs[k // 3, k % 3]
    out[row, 9] = float(s.front)
    out[row, 10] = float(s.material)
    out[row, 11] = float(int(s.instance_id))
    out[row, 12] = float(int(s.semantic_id))
    out[row, 13] = float(s.double_sided)
    out[row, 14] = float(s.obj)
    out[row, 15] = float(s.tri)
    out[row, 16] = float(s.has_uv)
    out[row, 17] = s.uv[0]
    out[row, 18] = s.uv[1]
    for k in range(3):
        out[row, 19 + k] = s.dpdu[k]
        out[row, 22 + k] = s.dpdv[k]
    out[row, 25] = s.cos_view
    out[row, 26] = s.offset
    for k in range(4):
        out[row, 27 + k] = s.primvar[k]
    out[row, 31] = s.cone_width


@wp.func
def _without_slot(h: Hit) -> Hit:
    """The same hit as the Warp-mesh path builds it (a fresh Hit: slot 0)."""
    g = Hit()
    g.t = h.t
    g.obj = h.obj
    g.face = h.face
    g.u = h.u
    g.v = h.v
    g.n_obj = h.n_obj
    return g


@wp.func
def _record(scene: wp.ref[SceneData], h: Hit, i: int, o: wp.vec3, d: wp.vec3, slot: wp.array(dtype=int),
            surf: wp.array2d(dtype=float), tri: wp.array2d(dtype=float)):
    """Ray i's slot and face (-1: a miss), its triangle from hit_triangle, and its static resolve with and without
    the slot."""
    slot[2 * i] = h.slot
    slot[2 * i + 1] = -1
    if h.obj >= 0:
        slot[2 * i + 1] = h.face
        tv = hit_triangle(scene, h)
        for k in range(9):
            tri[i, k] = tv[k // 3, k % 3]
        _dump(STATIC_QUERY.resolve(scene, h, o, d, 0.0), surf, 2 * i)
        _dump(STATIC_QUERY.resolve(scene, _without_slot(h), o, d, 0.0), surf, 2 * i + 1)


@wp.kernel(enable_backward=False)
def _rays(scenes: wp.array(dtype=SceneData), o: wp.array(dtype=wp.vec3), d: wp.array(dtype=wp.vec3),
          slot: wp.array(dtype=int), surf: wp.array2d(dtype=float), tri: wp.array2d(dtype=float)):
    """One ray a thread (the static intersect)."""
    i = wp.tid()
    _record(scenes[0], STATIC_QUERY.intersect(scenes[0], o[i], d[i], 1.0e30, 0.0), i, o[i], d[i], slot, surf, tri)


@wp.kernel(enable_backward=False)
def _packets(scenes: wp.array(dtype=SceneData), o: wp.array(dtype=wp.vec3), d: wp.array(dtype=wp.vec3),
             slot: wp.array(dtype=int), surf: wp.array2d(dtype=float), tri: wp.array2d(dtype=float)):
    """Rays 4p .. 4p + 3 as one packet (query.packet_closest)."""
    p = wp.tid()
    i = 4 * p
    r = packet_closest(scenes[0], o[i], d[i], o[i + 1], d[i + 1], o[i + 2], d[i + 2], o[i + 3], d[i + 3],
                       wp.vec4(1.0e30))
    _record(scenes[0], r.h0, i, o[i], d[i], slot, surf, tri)
    _record(scenes[0], r.h1, i + 1, o[i + 1], d[i + 1], slot, surf, tri)
    _record(scenes[0], r.h2, i + 2, o[i + 2], d[i + 2], slot, surf, tri)
    _record(scenes[0], r.h3, i + 3, o[i + 3], d[i + 3], slot, surf, tri)


@wp.kernel(enable_backward=False)
def _timed(scenes: wp.array(dtype=SceneData), o: wp.array(dtype=wp.vec3), d: wp.array(dtype=wp.vec3),
           time: float, slot: wp.array(dtype=int), surf: wp.array2d(dtype=float), tri: wp.array2d(dtype=float)):
    """The timed query's intersect and resolve (the moving objects where they are at ``time``)."""
    i = wp.tid()
    h = TIMED.intersect(scenes[0], o[i], d[i], 1.0e30, time)
    slot[2 * i] = h.slot
    slot[2 * i + 1] = -1
    if h.obj >= 0:
        slot[2 * i + 1] = h.face
        tv = hit_triangle(scenes[0], h)
        for k in range(9):
            tri[i, k] = tv[k // 3, k % 3]
        _dump(TIMED.resolve(scenes[0], h, o[i], d[i], time), surf, 2 * i)
        _dump(TIMED.resolve(scenes[0], _without_slot(h), o[i], d[i], time), surf, 2 * i + 1)


def _run(kernel, dev, o, d, *extra, dim=None):
    n = len(o)
    slot = wp.zeros(2 * n, dtype=int)
    surf = wp.zeros((2 * n, FIELDS), dtype=float)
    tri = wp.zeros((n, 9), dtype=float)
    wp.launch(kernel, dim=dim or n, inputs=[dev.data_array(), wp.array(np.ascontiguousarray(o, np.float32),
                                                                       dtype=wp.vec3),
                                            wp.array(np.ascontiguousarray(d, np.float32), dtype=wp.vec3), *extra,
                                            slot, surf, tri])
    s = slot.numpy().reshape(n, 2)
    return s[:, 0], s[:, 1], surf.numpy().reshape(n, 2, FIELDS), tri.numpy()


def assert_soa_resolves_as_mesh(scene, dev, kernel, o, d, *extra, dim=None, objects=None) -> np.ndarray:
    """Run ``kernel`` and check: every hit's Surface from its slot is the Warp-mesh path's bit for bit, and a slot's
    triangle is the prototype's ``points[triangles[face]]`` exactly.  Returns the slots (0 on misses)."""
    slot, face, surf, tri = _run(kernel, dev, o, d, *extra, dim=dim)
    hit = face >= 0
    assert hit.any()
    np.testing.assert_array_equal(surf[hit, 0].view(np.uint32), surf[hit, 1].view(np.uint32))
    assert np.isfinite(surf[hit, 0, :9]).all()
    assert (slot[~hit] == 0).all()
    objs = surf[:, 0, 14].astype(int)
    for k in np.flatnonzero(hit & (slot != 0)):
        proto = scene.prototypes[int(scene.instances.prototype[objs[k]])]
        np.testing.assert_array_equal(tri[k].reshape(3, 3).view(np.uint32),
                                      proto.points[proto.triangles[face[k]]].astype(np.float32).view(np.uint32))
    return np.where(hit, slot, 0)


def _dressed(proto, seed: int):
    """``proto`` with corner uvs and shading normals (the resolve's uv frame and interpolated normal read them)."""
    rng = np.random.default_rng(seed)
    n = len(proto.triangles)
    normals = proto.points[proto.triangles] + 0.05 * rng.normal(size=(n, 3, 3))
    return dataclasses.replace(proto, corner_uvs=rng.uniform(0, 1, (n, 3, 2)).astype(np.float32),
                               corner_normals=normals.astype(np.float32))


def _single(proto, m=None):
    scene = make_scene(prototypes=(proto,), placements=[(0, np.eye(4) if m is None else m)])
    dev = build_device_scene(scene, "cpu")
    g = dev.data.geom
    assert g.single_mesh == 1 and g.wide_on == 1
    return scene, dev


@pytest.mark.parametrize("name", sorted(CLOSED_MESHES))
@pytest.mark.parametrize("offset,distance", [(0.0, 3.0), (1e5, 3.0), (0.0, 1e5)])
def test_single_mesh_at_edges_and_vertices(name, offset, distance):
    """Rays aimed at every vertex and edge midpoint of closed meshes (shared edges and vertices: ties between
    triangles), near the origin and 1e5 from it, from 3 and 1e5 sizes away, per ray and as 2x2 packets."""
    pts, tris, o, d, _ = aimed_rays(name, offset, distance)
    proto = _dressed(dataclasses.replace(CLOSED_MESHES[name](), points=pts, triangles=tris), 3)
    scene, dev = _single(proto)
    slots = assert_soa_resolves_as_mesh(scene, dev, _rays, o, d)
    assert (slots < 0).mean() > 0.9  # the fast path's geom.wide slots
    n = len(o) // 4 * 4
    packed = assert_soa_resolves_as_mesh(scene, dev, _packets, o[:n], d[:n], dim=n // 4)
    np.testing.assert_array_equal(packed != 0, slots[:n] != 0)


def test_single_mesh_grazing_rays_and_transformed_placement():
    """A flat grid hit in its own plane, just above and below it at grazing angles and straight down through its
    vertices and shared edges, placed rotated, scaled and moved (the object-to-world transform of the resolve)."""
    pts, tris = _grid(17)
    rng = np.random.default_rng(5)
    n = 2000
    o = np.concatenate([np.c_[rng.uniform(-2, 2, (n, 2)), np.zeros(n)],
                        np.c_[rng.uniform(-2, 2, (n, 2)), rng.choice([-1e-6, 1e-6], n)],
                        np.c_[pts[rng.integers(0, len(pts), n), :2], np.full(n, 1.0)]])
    d = np.concatenate([np.c_[rng.normal(size=(n, 2)), np.zeros(n)],
                        np.c_[rng.normal(size=(n, 2)), rng.choice([-1e-4, 1e-4], n)],
                        np.tile([0.0, 0.0, -1.0], (n, 1))])
    m = translate(3.0, -2.0, 7.0) @ np.diag([2.0, 0.5, 1.5, 1.0])
    m[:3, :3] = m[:3, :3] @ np.array([[0.8, -0.6, 0.0], [0.6, 0.8, 0.0], [0.0, 0.0, 1.0]])
    proto = _dressed(dataclasses.replace(box_prototype((0, 0, 0), (1, 1, 1)), points=pts, triangles=tris,
                                         triangle_materials=np.zeros(len(tris), np.int32)), 5)
    scene, dev = _single(proto, m)
    ow = (np.c_[o, np.ones(len(o))] @ m.T)[:, :3]
    dw = d @ m[:3, :3].T
    slots = assert_soa_resolves_as_mesh(scene, dev, _rays, ow, dw)
    # straight down through the vertices: hits through the slot (but where the placement's rounding of a ray aimed
    # at the grid's rim takes it just outside)
    assert (slots[2 * n:] != 0).mean() > 0.9
    k = len(ow) // 4 * 4
    assert_soa_resolves_as_mesh(scene, dev, _packets, ow[:k], dw[:k], dim=k // 4)


@pytest.mark.parametrize("scale,offset", [(1e-18, 0.0), (1e12, 0.0), (1.0, 1e6), (1e-3, 1e4)])
def test_single_mesh_soups_at_tiny_and_huge_coordinates(scale, offset):
    rng = np.random.default_rng(11)
    n_tri = 2000
    centres = rng.uniform(-1, 1, (n_tri, 1, 3))
    pts = ((centres + 0.08 * rng.normal(size=(n_tri, 3, 3))).reshape(-1, 3) * scale + offset).astype(np.float32)
    tris = np.arange(3 * n_tri, dtype=np.int32).reshape(-1, 3)
    proto = _dressed(dataclasses.replace(box_prototype((0, 0, 0), (1, 1, 1)), points=pts, triangles=tris,
                                         triangle_materials=np.zeros(n_tri, np.int32)), 7)
    scene, dev = _single(proto)
    m = 4000
    o = (rng.uniform(-1.2, 1.2, (m, 3)) * scale + offset).astype(np.float32)
    d = rng.normal(size=(m, 3)).astype(np.float32)
    d[: m // 4, 0] = 0.0
    slots = assert_soa_resolves_as_mesh(scene, dev, _rays, o, d)
    assert (slots != 0).mean() > 0.3
    assert_soa_resolves_as_mesh(scene, dev, _packets, o, d, dim=m // 4)


def _instanced_rays(scene, placements, rng):
    targets = np.concatenate([(np.c_[scene.prototypes[p].points, np.ones(len(scene.prototypes[p].points))] @ m.T)[:, :3]
                              for p, m in placements] + [rng.uniform(-7, 7, (1500, 3))])
    eyes = rng.normal(size=(3, 3)) * 20.0
    o = np.repeat(eyes, len(targets), axis=0)
    return o, np.tile(targets, (3, 1)) - o


def test_instanced_objects_per_ray_and_packets():
    """14 placements (moved, scaled non-uniformly, one mirrored, rotated) of two prototypes with wide BVHs of their
    own (slots of ``geom.proto_wide``) and a 12-triangle box (wp.mesh_query_ray: no slot), through the top level per
    ray (rays at every placed vertex: shared-vertex ties) and as coherent 2x2 packets (the top-level packet entry)."""
    scene, placements = _instanced_scene()
    scene = scene.replace(prototypes=tuple(_dressed(p, k) for k, p in enumerate(scene.prototypes)))
    dev = build_device_scene(scene, "cpu", flat=False)
    assert dev.data.geom.flat_mesh == 0 and dev.data.geom.single_mesh == 0
    rng = np.random.default_rng(4)
    o, d = _instanced_rays(scene, placements, rng)
    slots = assert_soa_resolves_as_mesh(scene, dev, _rays, o, d)
    assert (slots > 0).sum() > 2000 and (slots < 0).sum() == 0
    on = dev.data.geom.proto_wide_on.numpy()
    assert on.tolist() == [1, 1, 0]
    objs = _run(_rays, dev, o, d)[2][:, 0, 14].astype(int)
    box = (slots == 0) & (on[scene.instances.prototype[np.maximum(objs, 0)]] == 0) & (objs >= 0)
    assert box.sum() > 100  # hits of the small box: the wp.Mesh path
    po, pd = [], []
    for eye in ((18.0, 2.0, 3.0), (-15.0, -9.0, 6.0), (0.5, -1.0, 0.3)):
        a, b = _packet_rays(eye, (0.0, 0.0, 0.0), 0.5, 1000, rng)
        po.append(a)
        pd.append(b)
    po, pd = np.concatenate(po), np.concatenate(pd)
    packed = assert_soa_resolves_as_mesh(scene, dev, _packets, po, pd, dim=len(po) // 4)
    assert (packed > 0).sum() > 1000


def test_moving_objects_through_the_timed_query():
    """The timed query (motion blur: each object where it is at the sample's time, the hit resolved there) on the
    instanced scene with three placements moving (one rotating): the per-object slots resolve as the wp.Mesh."""
    scene, placements = _instanced_scene()
    rot = np.eye(4)
    rot[:3, :3] = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    keys = {k: make_keys([0.0, 1.0], [placements[k][1], translate(0.3 * k, -0.2, 0.1) @ placements[k][1]
                                      @ (rot if k == 1 else np.eye(4))]) for k in (0, 1, 3)}
    scene = scene.replace(motion=SceneMotion(instances=keys, interval=(0.0, 1.0)))
    dev = build_device_scene(scene, "cpu", flat=False)
    rng = np.random.default_rng(9)
    o, d = _instanced_rays(scene, placements, rng)
    for time in (0.0, 0.37, 1.0):
        slots = assert_soa_resolves_as_mesh(scene, dev, _timed, o, d, float(time))
        assert (slots > 0).sum() > 2000


def test_flat_mesh_hits_keep_the_warp_mesh():
    """The flat mesh (static mesh objects baked into one world-space BVH, a wide one on the CPU) holds world-space
    vertices, not the prototype's: its hits carry no slot (resolved from the wp.Mesh as before), per ray and in
    packets."""
    protos = (_dressed(uv_sphere_prototype(1.0, segments=16, rings=8), 1), _dressed(box_prototype((-1, -1, -1),
                                                                                                 (1, 1, 1), 0,
                                                                                                 subdivisions=2), 2))
    placements = [(0, translate(-1.5, 0.0, 0.0)), (1, translate(1.5, 0.2, 0.0) @ np.diag([0.7, 1.2, 0.9, 1.0]))]
    scene = make_scene(prototypes=protos, placements=placements)
    dev = build_device_scene(scene, "cpu")
    assert dev.data.geom.flat_mesh != 0 and dev.data.geom.wide_on == 1
    rng = np.random.default_rng(2)
    o, d = _packet_rays((0.0, 0.5, 9.0), (0.0, 0.0, 0.0), 0.3, 800, rng, pixel=1e-2)
    slot, face, _, _ = _run(_rays, dev, o, d)
    assert (face >= 0).mean() > 0.15 and (slot == 0).all()
    assert_soa_resolves_as_mesh(scene, dev, _rays, o, d)
    assert (assert_soa_resolves_as_mesh(scene, dev, _packets, o, d, dim=len(o) // 4) == 0).all()
