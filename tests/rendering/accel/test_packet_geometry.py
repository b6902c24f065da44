"""A packet's hit geometry (accel.device.query.PacketHits): for a single-mesh packet, each hit's object-space point
and world-space geometric normal, computed from the leaf slots the traversal just loaded (the normals four at once,
wide_packet.packet_soa_normals / packet_normals_to_world), are the ones the one-ray resolve computes from the mesh
(traverse.hit_point_object, normal_to_world of the hit's n_obj), bit for bit; the raycast tile kernel that resolves
its hits with them (integrators.shell.PACKET_GEOMETRY) renders the image of the one that gathers them, bit for bit."""

from __future__ import annotations

from collections import OrderedDict

import numpy as np
import pytest
import warp as wp
from scene_builders import camera, make_scene, point_light, translate

from warp_rt.core.scene import Material, MeshPrototype
from warp_rt.core.settings import AOV_CHANNELS, RenderSettings
from warp_rt.rendering.accel.device.query import packet_closest, packet_closest_geometry, packet_scene
from warp_rt.rendering.accel.device.traverse import hit_point_object, normal_to_world
from warp_rt.rendering.arrays import struct_array
from warp_rt.rendering.device.types import Hit, SceneData
from warp_rt.rendering.device_scene import build_device_scene
from warp_rt.rendering.integrators import shell
from warp_rt.rendering.renderer import render

WIDTH, HEIGHT = 31, 25  # odd sides: tiles across the right and bottom edges


def _sheet(n: int = 37) -> tuple[np.ndarray, np.ndarray]:
    """A bumpy grid of 2 (n-1)^2 triangles, off-centre (no ray runs along an edge by symmetry)."""
    x, y = np.meshgrid(np.linspace(-1.3, 1.1, n), np.linspace(-1.2, 1.25, n))
    z = 0.2 * np.sin(3.1 * x) * np.cos(2.3 * y)
    pts = np.stack([x.ravel(), y.ravel(), z.ravel()], -1).astype(np.float32)
    i = np.arange(n * n).reshape(n, n)
    a, b, c, d = i[:-1, :-1].ravel(), i[:-1, 1:].ravel(), i[1:, :-1].ravel(), i[1:, 1:].ravel()
    return pts, np.concatenate([np.stack([a, b, c], -1), np.stack([b, d, c], -1)]).astype(np.int32)


def _frame() -> np.ndarray:
    """Rotated, unevenly scaled, sheared and moved off the origin: normal_to_world is not a rotation."""
    m = np.eye(4)
    m[:3, :3] = np.array([[0.96, -0.28, 0.0], [0.28, 0.96, 0.0], [0.0, 0.0, 1.0]]) @ np.array(
        [[1.3, 0.25, 0.0], [0.0, 0.8, 0.1], [0.0, 0.0, 1.7]])
    return translate(0.2, -0.1, 0.3) @ m


def _scene(copies: int = 1):
    """The sheet once (the single-mesh fast path) or ``copies`` times side by side (the flat mesh), lit."""
    pts, tris = _sheet()
    proto = MeshPrototype("/Sheet", pts, tris, None, np.zeros(len(tris), np.int32), True)
    placements = [(0, translate(2.6 * k, 0.0, 0.0) @ _frame()) for k in range(copies)]
    return make_scene([proto], placements, materials=(Material(diffuse_color=(0.6, 0.5, 0.4)),),
                      lights=(point_light((1.0, 2.0, 4.0)),),
                      cameras=(camera(eye=(0.3, 0.2, 6.8), target=(0.2, -0.1, 0.3), focal=45.0),))


@wp.func
def _same_hit(a: Hit, b: Hit) -> bool:
    return (a.t == b.t and a.obj == b.obj and a.face == b.face and a.u == b.u and a.v == b.v
            and a.n_obj == b.n_obj)


@wp.kernel(enable_backward=False)
def _packet_geometry(scenes: wp.array(dtype=SceneData), o: wp.array(dtype=wp.vec3), d: wp.array(dtype=wp.vec3),
                     obj: wp.array(dtype=int), geometry: wp.array(dtype=int), given: wp.array(dtype=wp.vec3),
                     gathered: wp.array(dtype=wp.vec3), same: wp.array(dtype=int)):
    """Packet p of rays 4p..4p+3: its hits' objects, its geometry flag, per ray (point, normal) as the packet
    gives them (``given``) and as the one-ray resolve computes them from the hit (``gathered``), 2 rows a ray, and
    whether packet_closest gives the same hits (t, object, face, u, v, n_obj) and no geometry."""
    p = wp.tid()
    i = 4 * p
    ok = packet_scene(scenes[0])
    q = packet_closest_geometry(scenes[0], o[i], d[i], o[i + 1], d[i + 1], o[i + 2], d[i + 2], o[i + 3], d[i + 3],
                       wp.vec4(1.0e30))
    geometry[p] = wp.where(ok, q.geometry, -1)
    g = packet_closest(scenes[0], o[i], d[i], o[i + 1], d[i + 1], o[i + 2], d[i + 2], o[i + 3], d[i + 3],
                       wp.vec4(1.0e30))
    same[p] = wp.where(g.geometry == 0 and _same_hit(g.h0, q.h0) and _same_hit(g.h1, q.h1) and _same_hit(g.h2, q.h2)
                       and _same_hit(g.h3, q.h3), 1, 0)
    for k in range(4):
        h = q.h0
        pk = q.p0
        nk = q.n0
        if k == 1:
            h = q.h1
            pk = q.p1
            nk = q.n1
        elif k == 2:
            h = q.h2
            pk = q.p2
            nk = q.n2
        elif k == 3:
            h = q.h3
            pk = q.p3
            nk = q.n3
        obj[i + k] = h.obj
        given[2 * (i + k)] = pk
        given[2 * (i + k) + 1] = nk
        if h.obj >= 0:
            gathered[2 * (i + k)] = hit_point_object(scenes[0], h, o[i + k], d[i + k])
            gathered[2 * (i + k) + 1] = normal_to_world(scenes[0].geom.obj_world_to_object[h.obj], h.n_obj)


def _packets(scene) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(objects, geometry flags, given, gathered) of 2x2 packets of rays from the camera's side at the sheet."""
    dev = build_device_scene(scene, "cpu")
    rng = np.random.default_rng(11)
    n = 400
    eye = np.array([0.3, 0.2, 6.8])
    centre = rng.uniform([-1.6, -1.6, -0.2], [1.6 + 2.6 * (dev.data.geom.single_mesh == 0), 1.6, 0.5], (n, 3))
    # four rays a packet from one eye, a few milliradians apart (coherent), some past the sheet's edge (misses)
    target = np.repeat(centre, 4, axis=0) + rng.normal(0.0, 0.01, (4 * n, 3))
    o = np.repeat(eye[None], 4 * n, axis=0).astype(np.float32)
    d = target - eye
    d = (d / np.linalg.norm(d, axis=1, keepdims=True)).astype(np.float32)
    obj = wp.zeros(4 * n, dtype=int)
    flags = wp.zeros(n, dtype=int)
    given = wp.zeros(8 * n, dtype=wp.vec3)
    gathered = wp.zeros(8 * n, dtype=wp.vec3)
    same = wp.zeros(n, dtype=int)
    wp.launch(_packet_geometry, dim=n, inputs=[struct_array([dev.data], SceneData, "cpu"), wp.array(o, dtype=wp.vec3),
                                               wp.array(d, dtype=wp.vec3), obj, flags, given, gathered, same])
    assert same.numpy().tolist() == [1] * n  # packet_closest: the same hits, no geometry
    return obj.numpy(), flags.numpy(), given.numpy().reshape(-1, 2, 3), gathered.numpy().reshape(-1, 2, 3)


def test_single_mesh_packet_geometry_is_the_resolves_to_the_bit():
    """Single mesh: every hit lane's packet point and world normal are hit_point_object's and normal_to_world's
    bit for bit (under a sheared, unevenly scaled frame); the normals are unit and face the sheet's side, and the
    world points lie on the sheet (z of the object point within the bump's amplitude)."""
    obj, flags, given, gathered = _packets(_scene())
    assert flags.tolist() == [1] * len(flags)
    hit = obj >= 0
    assert 0.3 < hit.mean() < 0.95  # hits and misses, packets with both
    np.testing.assert_array_equal(given[hit].view(np.uint32), gathered[hit].view(np.uint32))
    np.testing.assert_allclose(np.linalg.norm(given[hit, 1], axis=1), 1.0, atol=1e-6)
    assert np.all(np.abs(given[hit, 0, 2]) <= 0.2 + 1e-6)  # object space: on the bumpy grid


def test_flat_mesh_packet_leaves_the_geometry_to_the_resolve():
    """Two copies (the flat mesh: its leaf slots hold world-space corners): no geometry is given (flag 0), so the
    resolve gathers it."""
    obj, flags, _, _ = _packets(_scene(copies=2))
    assert flags.tolist() == [0] * len(flags)
    assert set(np.unique(obj).tolist()) == {-1, 0, 1}


def _bits(a) -> np.ndarray:
    a = np.asarray(a)
    return a.view(np.uint32) if a.dtype == np.float32 else a


@pytest.mark.parametrize("spp", [1, 3])
def test_tile_kernel_with_packet_geometry_renders_the_gathering_image(spp, monkeypatch):
    """The raycast tile kernel resolving its single-mesh packet hits with the packet's points and normals renders,
    beauty (lit: it reads the point and normal) and every AOV, the image of the kernel that gathers them from the
    mesh, bit for bit: at 1 spp (the pixel-centre sample, AOVs from it) and 3 spp (the first jittered sample)."""
    scene = _scene()
    settings = RenderSettings(width=WIDTH, height=HEIGHT, spp=spp, integrator="raycast", seed=7,
                              aovs=tuple(AOV_CHANNELS))
    films = []
    for on in (True, False):
        monkeypatch.setattr(shell, "PACKET_GEOMETRY", on)
        monkeypatch.setattr(shell, "_KERNELS", OrderedDict())  # the flag is read when a kernel is built
        films.append(render(scene, settings))
    a, b = films
    np.testing.assert_array_equal(_bits(a.beauty), _bits(b.beauty))
    for name in a.aovs:
        np.testing.assert_array_equal(_bits(a.aovs[name]), _bits(b.aovs[name]), err_msg=name)
    depth = np.asarray(a.aovs["distance_to_camera"])
    hit = np.isfinite(depth)
    assert 0.3 < hit.mean() < 0.95
    assert np.asarray(a.beauty)[hit][:, :3].max() > 0.0  # lit
    np.testing.assert_allclose(depth[hit], np.linalg.norm(np.asarray(a.aovs["position"])[hit] - [0.3, 0.2, 6.8],
                                                          axis=-1), rtol=2e-6)


def test_uniform_materials_per_prototype():
    """accel.upload.uniform_materials: a prototype's one material, -1 where its triangles mix materials or it has
    none; one entry for no prototypes."""
    from warp_rt.rendering.accel.upload import uniform_materials

    parts = [np.array([2, 2, 2]), np.array([0, 1, 0]), np.zeros(0, np.int32), np.array([5])]
    assert uniform_materials(parts).tolist() == [2, -1, -1, 5]
    assert uniform_materials([]).tolist() == [-1]


def test_resolve_with_the_prototype_material_is_the_per_triangle_one():
    """A mesh of two materials (the resolve reads each triangle's row) beside a mesh of one (the prototype's
    material, no per-triangle row): the render's beauty and albedo are those of a device scene that reads every
    triangle's row (proto_material all -1), bit for bit, and each albedo is its triangle's material's."""
    from warp_rt.rendering.device_scene import device_scene_for

    pts, tris = _sheet(9)
    mixed = np.arange(len(tris), dtype=np.int32) % 2  # materials 0 and 1, alternating
    protos = [MeshPrototype("/Mixed", pts, tris, None, mixed, True),
              MeshPrototype("/One", pts, tris, None, np.full(len(tris), 2, np.int32), True)]
    materials = (Material(diffuse_color=(0.6, 0.5, 0.4)), Material(diffuse_color=(0.1, 0.7, 0.2)),
                 Material(diffuse_color=(0.3, 0.3, 0.9)))
    scene = make_scene(protos, [(0, translate(-1.3, 0.0, 0.0)), (1, translate(1.3, 0.0, 0.0))], materials=materials,
                       lights=(point_light((1.0, 2.0, 4.0)),),
                       cameras=(camera(eye=(0.0, 0.0, 7.5), target=(0.0, 0.0, 0.0), focal=30.0),))
    settings = RenderSettings(width=WIDTH, height=HEIGHT, spp=1, integrator="raycast", seed=7,
                              aovs=("albedo", "instance_id"))
    dev = device_scene_for(scene, settings.device)
    assert dev.data.geom.proto_material.numpy().tolist() == [-1, 2]
    uniform = render(scene, settings)
    keep = dev.data.geom.proto_material
    dev.data.geom.proto_material = wp.array([-1, -1], dtype=int)
    try:
        gathered = render(scene, settings)
    finally:
        dev.data.geom.proto_material = keep
    np.testing.assert_array_equal(_bits(uniform.beauty), _bits(gathered.beauty))
    np.testing.assert_array_equal(_bits(uniform.aovs["albedo"]), _bits(gathered.aovs["albedo"]))
    albedo, ids = np.asarray(uniform.aovs["albedo"]), np.asarray(uniform.aovs["instance_id"])
    assert np.allclose(albedo[ids == 2], materials[2].diffuse_color)
    seen = {tuple(np.round(a.astype(np.float64), 4).tolist()) for a in albedo[ids == 1]}
    assert seen == {tuple(np.round(materials[k].diffuse_color, 4).tolist()) for k in (0, 1)}
