"""Analytic ray/shape intersections against float64 closed forms."""

from __future__ import annotations

import numpy as np
import pytest
import warp as wp
from hypothesis import given, settings
from hypothesis import strategies as st

from warp_rt.rendering.accel.device.shapes import ray_shape

wp.config.quiet = True
T_MAX = 1.0e30


@wp.kernel
def shape_kernel(
    kind: int,
    params: wp.vec4,
    o: wp.array(dtype=wp.vec3),
    d: wp.array(dtype=wp.vec3),
    out: wp.array(dtype=wp.vec4),
):
    i = wp.tid()
    out[i] = ray_shape(kind, o[i], d[i], params, T_MAX)


def cast(kind: int, params, o: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    o = np.ascontiguousarray(o, np.float32).reshape(-1, 3)
    d = np.ascontiguousarray(d, np.float32).reshape(-1, 3)
    out = wp.zeros(len(o), dtype=wp.vec4, device="cpu")
    p = list(params) + [0.0] * (4 - len(params))
    wp.launch(
        shape_kernel,
        dim=len(o),
        inputs=[kind, wp.vec4(*p), wp.array(o, dtype=wp.vec3), wp.array(d, dtype=wp.vec3), out],
        device="cpu",
    )
    r = out.numpy()
    return r[:, 0].astype(np.float64), r[:, 1:].astype(np.float64)


# --- float64 references -------------------------------------------------------


def ref_quadratic(a, b, c):
    """Roots of a t^2 + b t + c in float64 (stable), ascending, or None."""
    disc = b * b - 4 * a * c
    if a == 0 or disc < 0:
        return None
    s = np.sqrt(disc)
    q = -0.5 * (b + np.copysign(s, b))
    roots = sorted([q / a, c / q] if q != 0 else [0.0, 0.0])
    return roots


def ref_sphere(o, d, r):
    o, d = np.float64(o), np.float64(d)
    roots = ref_quadratic(d @ d, 2 * o @ d, o @ o - r * r)
    if roots is None:
        return np.inf
    for t in roots:
        if t > 0:
            return t
    return np.inf


def ref_cylinder(o, d, r, h):
    o, d = np.float64(o), np.float64(d)
    best = np.inf
    roots = ref_quadratic(d[0] ** 2 + d[1] ** 2, 2 * (o[0] * d[0] + o[1] * d[1]), o[0] ** 2 + o[1] ** 2 - r * r)
    for t in roots or []:
        if t > 0 and abs(o[2] + t * d[2]) <= h / 2:
            best = min(best, t)
    if d[2] != 0:
        for z in (h / 2, -h / 2):
            t = (z - o[2]) / d[2]
            p = o + t * d
            if t > 0 and p[0] ** 2 + p[1] ** 2 <= r * r:
                best = min(best, t)
    return best


def ref_plane(o, d, w, l):
    o, d = np.float64(o), np.float64(d)
    if d[2] == 0:
        return np.inf
    t = -o[2] / d[2]
    p = o + t * d
    if t > 0 and abs(p[0]) <= w / 2 and abs(p[1]) <= l / 2:
        return t
    return np.inf


def random_rays(n, rng, spread=3.0):
    o = rng.uniform(-spread, spread, (n, 3))
    target = rng.uniform(-1, 1, (n, 3))
    d = target - o
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return o, d


# --- sphere -------------------------------------------------------------------


def test_sphere_known_answers():
    t, n = cast(1, (2.0,), [[0, 0, 10], [0, 0, 0], [0, 3, 10], [0, 2, 10]], [[0, 0, -1], [1, 0, 0], [0, 0, -1], [0, 0, -1]])
    assert t[0] == pytest.approx(8.0)
    np.testing.assert_allclose(n[0] / np.linalg.norm(n[0]), [0, 0, 1], atol=1e-6)
    assert t[1] == pytest.approx(2.0)  # from inside: the far side
    assert t[2] >= T_MAX  # clean miss
    assert t[3] == pytest.approx(10.0, abs=1e-3)  # tangent (grazing) ray


def test_sphere_random_against_float64():
    rng = np.random.default_rng(1)
    o, d = random_rays(2000, rng)
    t, _ = cast(1, (1.3,), o, d)
    ref = np.array([ref_sphere(o[i], d[i], 1.3) for i in range(len(o))])
    hit = np.isfinite(ref)
    assert hit.mean() > 0.5
    np.testing.assert_array_equal(t < T_MAX, hit)
    np.testing.assert_allclose(t[hit], ref[hit], rtol=1e-5, atol=1e-5)


def test_sphere_far_origin_stable():
    """A unit sphere seen from 1e4 away: b^2 - 4ac would cancel catastrophically in float32."""
    o = np.array([[0.3, 0.2, 1.0e4]])
    d = np.array([[0.0, 0.0, -1.0]])
    t, _ = cast(1, (1.0,), o, d)
    ref = ref_sphere(o[0], d[0], 1.0)
    assert abs(t[0] - ref) < 1e-3 * 1.0  # error far below the sphere's size
    # the hit point lies on the sphere to float32 resolution of its coordinates
    p = o[0] + t[0] * d[0]
    assert abs(np.linalg.norm(p) - 1.0) < 2e-3


@pytest.mark.parametrize("radius", [1e-4, 1.0, 1e4])
def test_sphere_scales(radius):
    rng = np.random.default_rng(2)
    o, d = random_rays(300, rng)
    o *= radius
    t, _ = cast(1, (radius,), o, d)
    ref = np.array([ref_sphere(o[i], d[i], radius) for i in range(len(o))])
    hit = np.isfinite(ref)
    np.testing.assert_allclose(t[hit], ref[hit], rtol=1e-4, atol=1e-4 * radius)


# --- cylinder -----------------------------------------------------------------


def test_cylinder_known_answers():
    o = [[5, 0, 0], [0, 0, 5], [0, 0, 0], [0.5, 0, 5], [5, 0, 2]]
    d = [[-1, 0, 0], [0, 0, -1], [1, 0, 0], [0, 0, -1], [-1, 0, 0]]
    t, n = cast(2, (1.0, 2.0), o, d)
    assert t[0] == pytest.approx(4.0)  # side
    np.testing.assert_allclose(n[0] / np.linalg.norm(n[0]), [1, 0, 0], atol=1e-6)
    assert t[1] == pytest.approx(4.0)  # along the axis: the top cap
    np.testing.assert_allclose(n[1], [0, 0, 1])
    assert t[2] == pytest.approx(1.0)  # from inside: the side
    assert t[3] == pytest.approx(4.0)  # parallel to the axis, off centre: cap
    assert t[4] >= T_MAX  # passes above the top


def test_cylinder_random_against_float64():
    rng = np.random.default_rng(3)
    o, d = random_rays(2000, rng)
    t, _ = cast(2, (0.8, 1.5), o, d)
    ref = np.array([ref_cylinder(o[i], d[i], 0.8, 1.5) for i in range(len(o))])
    hit = np.isfinite(ref)
    assert hit.mean() > 0.3
    agree = (t < T_MAX) == hit
    # rays within float32 rounding of a rim may legitimately disagree
    assert agree.mean() > 0.998
    both = hit & (t < T_MAX)
    np.testing.assert_allclose(t[both], ref[both], rtol=1e-5, atol=1e-5)


# --- plane --------------------------------------------------------------------


def test_plane_known_answers():
    o = [[0, 0, 3], [0, 0, 3], [0, 0, 3], [0.9, 0, 3]]
    d = [[0, 0, -1], [1, 0, 0], [0.6, 0, -0.8], [0, 0, -1]]
    t, n = cast(3, (2.0, 2.0), o, d)
    assert t[0] == pytest.approx(3.0)
    np.testing.assert_allclose(n[0], [0, 0, 1])
    assert t[1] >= T_MAX  # parallel
    assert t[2] >= T_MAX  # lands at x = 2.25 > 1
    assert t[3] == pytest.approx(3.0)


# --- property-based -------------------------------------------------------------

coord = st.floats(-50, 50, allow_nan=False, width=32)


@settings(max_examples=200, deadline=None)
@given(ox=coord, oy=coord, oz=coord, tx=st.floats(-1, 1), ty=st.floats(-1, 1), tz=st.floats(-1, 1),
       r=st.floats(0.05, 10.0))
def test_sphere_property(ox, oy, oz, tx, ty, tz, r):
    o = np.array([ox, oy, oz])
    d = np.array([tx, ty, tz]) * r - o
    if np.linalg.norm(d) < 1e-3:
        return
    d /= np.linalg.norm(d)
    t, _ = cast(1, (r,), o[None], d[None])
    ref = ref_sphere(o, d, r)
    scale = max(np.abs(o).max(), r)
    on_surface = abs(np.linalg.norm(o) - r) <= 1e-6 * scale
    if np.isfinite(ref) and t[0] < T_MAX:
        if on_surface and abs(t[0] - ref) > 1e-4 * scale:
            # an origin within rounding of the surface may take either root: the far one is 2 (o.d)
            assert abs(t[0] - (ref - 2 * (o @ d))) <= 1e-4 * scale
        else:
            assert abs(t[0] - ref) <= 1e-4 * scale
    elif on_surface:
        pass  # leaving the surface outward: a root at t ~ 0 or none are both right
    elif np.isfinite(ref) != (t[0] < T_MAX):
        # only grazing rays may disagree: the ray passes within float32 rounding of the surface
        closest = np.linalg.norm(o - (o @ d) * d)
        assert abs(closest - r) <= 1e-4 * max(np.abs(o).max(), r)


@settings(max_examples=200, deadline=None)
@given(ox=coord, oy=coord, oz=coord, tx=st.floats(-1, 1), ty=st.floats(-1, 1), tz=st.floats(-1, 1),
       r=st.floats(0.05, 5.0), h=st.floats(0.05, 5.0))
def test_cylinder_property(ox, oy, oz, tx, ty, tz, r, h):
    o = np.array([ox, oy, oz])
    d = np.array([tx * r, ty * r, tz * h / 2]) - o
    if np.linalg.norm(d) < 1e-3:
        return
    d /= np.linalg.norm(d)
    t, _ = cast(2, (r, h), o[None], d[None])
    ref = ref_cylinder(o, d, r, h)
    scale = max(np.abs(o).max(), r, h)
    radial, axial = np.hypot(o[0], o[1]), abs(o[2])
    on_side = abs(radial - r) <= 1e-6 * scale and axial <= h / 2
    on_cap = abs(axial - h / 2) <= 1e-6 * scale and radial <= r
    if on_side or on_cap:
        return  # an origin within rounding of the surface may take either root (as for the sphere)
    if np.isfinite(ref) and t[0] < T_MAX:
        # a ray can hit the rim within rounding: then the two may pick side vs cap
        if abs(t[0] - ref) > 1e-4 * scale:
            assert near_rim(o + t[0] * d, r, h, scale) or near_rim(o + ref * d, r, h, scale)
    elif np.isfinite(ref) != (t[0] < T_MAX):
        t_hit = ref if np.isfinite(ref) else t[0]
        assert near_rim(o + t_hit * d, r, h, scale)


def near_rim(p, r, h, scale):
    """On the circle where the side meets a cap, to within float32 rounding at this scale."""
    return abs(np.hypot(p[0], p[1]) - r) <= 1e-4 * scale and abs(abs(p[2]) - h / 2) <= 1e-4 * scale
