"""The flattened world-space BVH (``SceneData.geom.flat_mesh``) answers as the two-level traversal.

A static scene of a few mesh objects is also uploaded as one world-space mesh
(upload.geometry.flat_world_mesh); the scene query's intersect and occluded then make one mesh query.
Every ray must report the same object, prototype triangle, world normal and (within the
rounding of a world-space against an object-space test) the same t and barycentrics as the
per-object traversal, mirrored and scaled placements included.
"""

from __future__ import annotations

import numpy as np
import pytest
import warp as wp

import warp_rt
from warp_rt.rendering.accel.device.query import STATIC_QUERY
from warp_rt.rendering.accel.device.traverse import normal_to_world
from warp_rt.rendering.device.types import SceneData
from warp_rt.rendering.device_scene import build_device_scene
from warp_rt.rendering.accel.upload import FLAT_MAX_OFFSET_DIAGONALS, flat_mesh_allowed

scene_intersect = STATIC_QUERY.intersect
scene_occluded = STATIC_QUERY.occluded

MIRRORED = """#usda 1.0
(
    upAxis = "Z"
)
def Mesh "A"
{
    int[] faceVertexCounts = [3, 3, 3, 3]
    int[] faceVertexIndices = [0, 1, 2, 0, 2, 3, 0, 3, 1, 1, 3, 2]
    point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)]
    double3 xformOp:translate = (0.3, -0.2, 0.1)
    float3 xformOp:scale = (-1.5, 1, 0.7)
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:scale"]
}
def Mesh "B"
{
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [(-2, -2, 0), (2, -2, 0), (2, 2, 0), (-2, 2, 0)]
    double3 xformOp:translate = (0, 0, -0.5)
    float3 xformOp:rotateXYZ = (20, -10, 35)
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"]
}
def Mesh "C"
{
    int[] faceVertexCounts = [3, 3, 3, 3]
    int[] faceVertexIndices = [0, 1, 2, 0, 2, 3, 0, 3, 1, 1, 3, 2]
    point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)]
    double3 xformOp:translate = (-1.2, 0.6, 0.2)
    float3 xformOp:scale = (0.8, -0.8, -0.8)
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:scale"]
}
"""


@wp.kernel(enable_backward=False)
def _probe(scene: SceneData, o: wp.array(dtype=wp.vec3), d: wp.array(dtype=wp.vec3), t_max: wp.array(dtype=float),
           obj: wp.array(dtype=int), face: wp.array(dtype=int), tuv: wp.array(dtype=wp.vec3),
           n: wp.array(dtype=wp.vec3), blocked: wp.array(dtype=int)):
    i = wp.tid()
    h = scene_intersect(scene, o[i], d[i], t_max[i], 0.0)
    obj[i] = h.obj
    face[i] = h.face
    tuv[i] = wp.vec3(h.t, h.u, h.v)
    if h.obj >= 0:
        n[i] = normal_to_world(scene.geom.obj_world_to_object[h.obj], h.n_obj)
    blocked[i] = int(scene_occluded(scene, o[i], d[i], t_max[i], 0.0, -1))


def _rays(scene, n: int, seed: int):
    lo, hi = scene.bounds()
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    rng = np.random.default_rng(seed)
    o = lo + (hi - lo) * rng.uniform(-0.2, 1.2, (n, 3))
    target = lo + (hi - lo) * rng.uniform(0.0, 1.0, (n, 3))
    d = target - o
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    t_max = np.where(rng.random(n) < 0.5, 1e30, np.linalg.norm(hi - lo) * rng.random(n))
    return o.astype(np.float32), d.astype(np.float32), t_max.astype(np.float32)


def _probe_all(ds, o, d, t_max, flat: bool):
    n = len(o)
    data = ds.data
    saved = data.geom.flat_mesh
    if not flat:
        data.geom.flat_mesh = wp.uint64(0)
    out = [wp.zeros(n, dtype=int), wp.zeros(n, dtype=int), wp.zeros(n, dtype=wp.vec3), wp.zeros(n, dtype=wp.vec3),
           wp.zeros(n, dtype=int)]
    try:
        wp.launch(_probe, dim=n, inputs=[data, wp.array(o, dtype=wp.vec3), wp.array(d, dtype=wp.vec3),
                                         wp.array(t_max, dtype=float), *out])
    finally:
        data.geom.flat_mesh = saved
    return [a.numpy() for a in out]


def _stage(name, tmp_path):
    if name == "mirrored":
        path = tmp_path / "mirrored.usda"
        path.write_text(MIRRORED)
        return str(path)
    return f"stages/{name}.usda"


@pytest.mark.parametrize("name", ["cornell_box", "mirrored"])
def test_flat_mesh_answers_as_two_level_traversal(name, tmp_path, warp_cpu):
    scene = warp_rt.load_stage(_stage(name, tmp_path))
    ds = build_device_scene(scene, "cpu")
    assert int(ds.data.geom.flat_mesh) != 0, "this static multi-object scene must be flattened"
    o, d, t_max = _rays(scene, 20000, 3)
    flat = _probe_all(ds, o, d, t_max, True)
    two = _probe_all(ds, o, d, t_max, False)
    hit = two[0] >= 0
    assert 0.1 < hit.mean() < 0.95
    same = (flat[0] == two[0]) & (flat[1] == two[1])
    # another answer only where two surfaces coincide (the Cornell blocks stand on the floor: their
    # bottoms and the floor are met at the same t) or a ray grazes a shared edge: a tie, same t
    np.testing.assert_array_equal(flat[0] >= 0, hit)
    np.testing.assert_allclose(flat[2][~same & hit, 0], two[2][~same & hit, 0], rtol=2e-5, atol=1e-6)
    assert same.mean() > 0.99, same.mean()
    both = same & hit
    np.testing.assert_allclose(flat[2][both, 0], two[2][both, 0], rtol=2e-5, atol=1e-6)  # t
    # barycentrics: a grazing ray's are ill-conditioned (world- and object-space rounding differ)
    np.testing.assert_allclose(flat[2][both, 1:], two[2][both, 1:], atol=1e-3)
    assert np.mean(np.abs(flat[2][both, 1:] - two[2][both, 1:]) < 1e-4) > 0.99
    np.testing.assert_allclose(flat[3][both], two[3][both], atol=1e-4)  # world normals, orientation included
    assert (flat[4] == two[4]).mean() > 0.999  # shadow rays


def test_flat_mesh_render_matches_two_level(warp_cpu):
    """The Cornell box rendered with the flattened BVH equals the two-level render within rounding."""
    from warp_rt.rendering.device_scene import device_scene_for

    scene = warp_rt.load_stage("stages/cornell_box.usda")
    st = warp_rt.RenderSettings(width=48, height=48, integrator="path", spp=4, threads=1)
    ds = device_scene_for(scene, "cpu")
    a = warp_rt.render(scene, st).beauty
    saved = ds.data.geom.flat_mesh
    ds.data.geom.flat_mesh = wp.uint64(0)
    try:
        b = warp_rt.render(scene, st).beauty
    finally:
        ds.data.geom.flat_mesh = saved
    differ = np.abs(a - b).max(axis=-1) > 1e-4
    assert differ.mean() < 0.01  # a path that meets an edge differently diverges; nearly none do
    assert abs(float(a.mean()) - float(b.mean())) < 2e-3 * float(b.mean())


def test_flat_mesh_only_for_static_compact_scenes():
    protos = np.array([0, 1])
    tris = np.array([10, 10])
    lo = np.zeros((2, 3))
    hi = np.ones((2, 3))
    assert flat_mesh_allowed(0, protos, tris, None, lo, hi)
    assert not flat_mesh_allowed(0, protos[:1], tris, None, lo[:1], hi[:1])  # one object: single_mesh
    assert not flat_mesh_allowed(1, protos, tris, None, lo, hi)  # analytic shapes stay two-level

    class Moving:
        instances = {0: object()}
        prototypes = {}
        shapes = {}

    assert not flat_mesh_allowed(0, protos, tris, Moving(), lo, hi)
    many = np.zeros(10000, int)  # 10,000 instances of one 100k-triangle mesh: instancing, not copies
    assert not flat_mesh_allowed(0, many, np.array([100000]), None, np.zeros((10000, 3)), np.ones((10000, 3)))
    far = FLAT_MAX_OFFSET_DIAGONALS * 4
    assert not flat_mesh_allowed(0, protos, tris, None, lo + [far, 0, 0], hi + [far, 0, 0])
