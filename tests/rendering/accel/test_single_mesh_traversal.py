"""The one-mesh fast path of traversal (``SceneData.single_mesh``) answers exactly as the two-level one."""

from __future__ import annotations

import numpy as np
import warp as wp

from warp_rt.rendering.accel.device.cast import cast_kernel
from warp_rt.rendering.device.types import OBJ_MESH
from warp_rt.rendering.raycast_api import build_mesh
from warp_rt.rendering.accel.upload import single_mesh_object


def _bumpy_grid(n: int = 24) -> tuple[np.ndarray, np.ndarray]:
    x, y = np.meshgrid(np.linspace(-1, 1, n), np.linspace(-1, 1, n))
    z = 0.2 * np.sin(3 * x) * np.cos(2 * y)
    pts = np.stack([x.ravel(), y.ravel(), z.ravel()], -1).astype(np.float32)
    i = np.arange(n * n).reshape(n, n)
    a, b, c, d = i[:-1, :-1].ravel(), i[:-1, 1:].ravel(), i[1:, :-1].ravel(), i[1:, 1:].ravel()
    return pts, np.concatenate([np.stack([a, b, c], -1), np.stack([b, d, c], -1)]).astype(np.int32)


def _cast(handle, o, d, single: int, wide: int = 0):
    n = len(o)
    handle.data.geom.wide_on = wide
    oa, da = wp.array(o, dtype=wp.vec3), wp.array(d, dtype=wp.vec3)
    t, prim, nrm = wp.zeros(n, dtype=float), wp.zeros(n, dtype=int), wp.zeros(n, dtype=wp.vec3)
    handle.data.geom.single_mesh = single
    wp.launch(cast_kernel, dim=n, inputs=[handle.data_array(), 0, oa, da, t, prim, nrm])
    return t.numpy(), prim.numpy(), nrm.numpy()


def test_single_mesh_fast_path_equals_two_level_traversal():
    pts, tris = _bumpy_grid()
    handle = build_mesh(pts, tris, "cpu")
    assert handle.data.geom.single_mesh == 1
    rng = np.random.default_rng(7)
    o = rng.uniform(-1.5, 1.5, (4000, 3)).astype(np.float32)
    o[:, 2] = rng.uniform(-2, 2, len(o))
    target = rng.uniform(-1.4, 1.4, (len(o), 3))  # aimed at and past the grid's edges
    target[:, 2] = 0.0
    d = (target - o).astype(np.float32)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    fast = _cast(handle, o, d, 1)
    slow = _cast(handle, o, d, 0)
    hits = np.isfinite(slow[0])
    assert 0.2 < hits.mean() < 0.9  # the rays both hit and miss
    np.testing.assert_array_equal(np.isfinite(fast[0]), hits)
    np.testing.assert_array_equal(fast[0][hits], slow[0][hits])
    np.testing.assert_array_equal(fast[1][hits], slow[1][hits])
    np.testing.assert_array_equal(fast[2][hits], slow[2][hits])
    # the fast path through the wide BVH (accel.wide_bvh): the same answers, bit for bit
    faces = handle.data.geom.wide.tri_face.numpy()  # the upload built it (accel.wide_bvh.wide_allowed)
    assert sorted(faces[faces >= 0].tolist()) == list(range(len(tris)))  # each triangle once, -1 pads
    wide = _cast(handle, o, d, 1, 1)
    np.testing.assert_array_equal(np.isfinite(wide[0]), hits)
    np.testing.assert_array_equal(wide[0][hits], slow[0][hits])
    np.testing.assert_array_equal(wide[1][hits], slow[1][hits])
    np.testing.assert_array_equal(wide[2][hits], slow[2][hits])


def test_single_mesh_only_for_one_mesh_object_without_cutouts():
    mesh = [OBJ_MESH]
    assert single_mesh_object(np.array(mesh), np.array([0]), [123], 0) == 1
    assert single_mesh_object(np.array(mesh), np.array([0]), [123], 1) == 0  # cut-outs: checked per hit
    assert single_mesh_object(np.array(mesh * 2), np.array([0, 0]), [123], 0) == 0  # two instances
    assert single_mesh_object(np.array([OBJ_MESH + 1]), np.array([-1]), [123], 0) == 0  # an analytic shape
    assert single_mesh_object(np.array(mesh), np.array([0]), [0], 0) == 0  # an empty prototype
