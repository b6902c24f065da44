"""warp_rt.rendering.accel.padded_mesh and upload.bounds: padded BVH boxes, exact vertices for the triangle test."""

from __future__ import annotations

import numpy as np
import pytest
import warp as wp
from hypothesis import given, settings
from hypothesis import strategies as st

from warp_rt.rendering.device import init_warp
from warp_rt.rendering.accel.bounds import pad_object_bounds, round_down, round_up
from warp_rt.rendering.device.constants import (
    MESH_BVH_PAD_RELATIVE,
    MESH_BVH_REACH_CAP,
    TOP_BVH_PAD_RELATIVE,
    TOP_BVH_REACH_CAP,
)
from warp_rt.rendering.accel.device.padded_mesh import pad_corners_kernel
from warp_rt.rendering.accel.padded_mesh import bvh_pad, make_padded_mesh, padded_corners, padded_corners_host


def random_triangles(seed: int, scale: float, offset: float, count: int = 200):
    """Triangles with shared vertices, a quarter of them flat along an axis, some degenerate."""
    rng = np.random.default_rng(seed)
    pts = (offset + scale * rng.uniform(-1, 1, size=(count, 3))).astype(np.float32)
    pts[: count // 4, 2] = pts[0, 2]  # an axis-aligned flat patch
    tris = rng.integers(0, count, size=(2 * count, 3)).astype(np.int32)
    tris[:5, 1] = tris[:5, 0]  # zero-area triangles
    return pts, tris


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31), log_scale=st.floats(-4, 4), log_offset=st.floats(-3, 6), reach=st.floats(0, 1e3))
def test_build_boxes_contain_exact_boxes_grown_by_pad(seed, log_scale, log_offset, reach):
    pts, tris = random_triangles(seed, 10.0**log_scale, 10.0**log_offset)
    pad = bvh_pad(pts, reach)
    diag = float(np.linalg.norm(pts.max(0).astype(np.float64) - pts.min(0)))
    assert pad >= MESH_BVH_PAD_RELATIVE * min(reach, MESH_BVH_REACH_CAP * diag) * (1 - 1e-12)
    build, exact = (a.numpy() for a in padded_corners(pts, tris, pad))
    assert np.array_equal(exact, pts[tris].reshape(-1, 3))  # the triangle test's vertices, bit for bit
    b = build.astype(np.float64).reshape(-1, 3, 3)
    e = exact.astype(np.float64).reshape(-1, 3, 3)
    assert np.all(b.min(axis=1) <= e.min(axis=1) - pad)
    assert np.all(b.max(axis=1) >= e.max(axis=1) + pad)
    assert np.all(b.min(axis=1) < e.min(axis=1)) and np.all(b.max(axis=1) > e.max(axis=1))  # distinct floats


def _kernel_corners(pts, tris, pad32):
    init_warp()
    n = 3 * len(tris)
    build, exact = wp.empty(n, dtype=wp.vec3), wp.empty(n, dtype=wp.vec3)
    wp.launch(pad_corners_kernel, dim=len(tris), inputs=[wp.array(pts, dtype=wp.vec3),
              wp.array(tris.reshape(-1), dtype=int), pad32, build, exact])
    return build.numpy(), exact.numpy()


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31), log_scale=st.floats(-4, 37), log_offset=st.floats(-3, 37),
       log_pad=st.floats(-30, 30))
def test_host_padding_is_the_kernel_bit_for_bit(seed, log_scale, log_offset, log_pad):
    """A cold CPU build pads with numpy (no compile), a warm one with the kernel: both give the same bits,
    so a render never depends on the state of the kernel cache."""
    with np.errstate(over="ignore", invalid="ignore"):
        pts, tris = random_triangles(seed, min(10.0**log_scale, 1e37), min(10.0**log_offset, 1e37))
    pts = np.nan_to_num(pts, posinf=3.0e38, neginf=-3.0e38)
    pad32 = float(round_up(np.array([10.0**log_pad]))[0])
    kb, ke = _kernel_corners(pts, tris, pad32)
    with np.errstate(over="ignore"):
        hb, he = padded_corners_host(pts, tris, pad32)
    assert np.array_equal(ke, he)
    assert np.array_equal(kb, hb)


def test_outward_rounding():
    x = np.array([0.1, -0.1, 1e5 + 1e-3, 3.0])
    assert np.all(round_down(x).astype(np.float64) <= x) and np.all(round_up(x).astype(np.float64) >= x)
    assert round_down(np.array([3.0]))[0] == 3.0 == round_up(np.array([3.0]))[0]  # exact stays


@pytest.fixture(scope="module")
def warp_cpu():
    init_warp()


@wp.kernel
def _first_hits(mesh: wp.uint64, o: wp.array(dtype=wp.vec3), d: wp.array(dtype=wp.vec3),
                t: wp.array(dtype=float), face: wp.array(dtype=int)):
    i = wp.tid()
    q = wp.mesh_query_ray(mesh, o[i], d[i], 1.0e30)
    t[i] = wp.where(q.result, q.t, -1.0)
    face[i] = wp.where(q.result, q.face, -1)


def first_hits(mesh: wp.Mesh, o: np.ndarray, d: np.ndarray):
    t = wp.zeros(len(o), dtype=float)
    face = wp.zeros(len(o), dtype=int)
    wp.launch(_first_hits, dim=len(o), inputs=[mesh.id, wp.array(o, dtype=wp.vec3), wp.array(d, dtype=wp.vec3), t, face])
    return t.numpy(), face.numpy()


def test_padded_mesh_hits_like_the_exact_mesh(warp_cpu):
    """Same triangles, same vertex values: every random ray gets the same first hit (t bit for bit,
    the same triangle but for exact ties) as through a plain wp.Mesh of the shared vertices."""
    pts, tris = random_triangles(5, 1.0, 0.0, count=400)
    padded = make_padded_mesh(pts, tris, "cpu", reach=10.0)
    assert np.array_equal(padded.points.numpy(), pts[tris].reshape(-1, 3))  # the buffer holds the exact vertices
    plain = wp.Mesh(points=wp.array(pts, dtype=wp.vec3), indices=wp.array(tris.reshape(-1), dtype=int))
    rng = np.random.default_rng(9)
    o = (3.0 * rng.normal(size=(20000, 3))).astype(np.float32)
    d = (rng.uniform(-0.5, 0.5, size=(20000, 3)) - o).astype(np.float32)
    t_pad, f_pad = first_hits(padded.mesh, o, d)
    t_ref, f_ref = first_hits(plain, o, d)
    assert (t_ref > 0).mean() > 0.5
    assert np.array_equal(t_pad, t_ref)
    assert (f_pad == f_ref).mean() > 0.999


def test_object_bounds_padding():
    lo = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    hi = np.array([[1.0, 1.0, 0.0], [2.0, 1.0, 0.0]])  # two flat tiles meeting at x = 1
    lo32, hi32, s_lo, s_hi, size = pad_object_bounds(lo, hi)
    assert size == pytest.approx(np.sqrt(5.0))
    grow = TOP_BVH_PAD_RELATIVE * size
    assert np.all(lo32 <= lo - grow) and np.all(hi32 >= hi + grow)
    assert hi32[0, 0] > lo32[1, 0]  # the seam is covered by both boxes
    assert np.array_equal(s_lo, lo32.min(0)) and np.array_equal(s_hi, hi32.max(0))
    e_lo, e_hi, es_lo, es_hi, e_size = pad_object_bounds(np.zeros((0, 3)), np.zeros((0, 3)))
    assert len(e_lo) == 0 and np.all(es_lo > es_hi) and e_size == 0.0  # no objects: an empty scene box


def test_padding_of_a_small_object_in_a_big_scene_is_capped():
    """A 1-unit object in a 1e6-unit scene: its BVH boxes and its top-level box grow by a bounded
    fraction of its own size (MESH/TOP_BVH_REACH_CAP), not of the scene's, or its BVH would stop culling."""
    pts, _ = random_triangles(3, 0.5, 0.0)
    diag = float(np.linalg.norm(pts.max(0).astype(np.float64) - pts.min(0)))
    assert bvh_pad(pts, reach=5.0 * diag) == pytest.approx(MESH_BVH_PAD_RELATIVE * 5.0 * diag)
    assert bvh_pad(pts, reach=1e6) == pytest.approx(MESH_BVH_PAD_RELATIVE * MESH_BVH_REACH_CAP * diag)
    lo = np.array([[0.0, 0.0, 0.0], [-1e6, -1e6, -1.0]])
    hi = np.array([[1.0, 1.0, 1.0], [1e6, 1e6, 0.0]])  # a unit box on a huge ground slab
    lo32, hi32, _, _, size = pad_object_bounds(lo, hi)
    grow = float(hi32[0, 0]) - 1.0
    assert TOP_BVH_PAD_RELATIVE * TOP_BVH_REACH_CAP * np.sqrt(3.0) * 0.99 < grow
    assert grow < TOP_BVH_PAD_RELATIVE * TOP_BVH_REACH_CAP * np.sqrt(3.0) * 1.01 + 1e-6
    assert float(hi32[1, 0]) - 1e6 >= TOP_BVH_PAD_RELATIVE * size * 0.99  # the slab's own pad is not capped


def test_bounds_at_the_float32_limit_stay_finite():
    pts = np.array([[3.4e38, 0, 0], [-3.4e38, 1, 0], [0, 3.4e38, 1]], np.float32)
    build, _ = padded_corners(pts, np.array([[0, 1, 2]]), bvh_pad(pts))
    assert np.all(np.isfinite(build.numpy()))
    lo32, hi32, _, _, _ = pad_object_bounds(np.array([[-3.4e38, 0.0, 0.0]]), np.array([[3.4e38, 1.0, 1.0]]))
    assert np.all(np.isfinite(lo32)) and np.all(np.isfinite(hi32))
