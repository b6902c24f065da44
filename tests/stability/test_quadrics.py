"""Case 3: quadrics.  Tangent rays, rays on or inside, along a cylinder's axis, parallel to a plane,
huge and tiny radii, and catastrophic cancellation, against float64 references.

tests/rendering/accel/test_intersect.py covers the ordinary range (known answers, random rays, origins up
to 1e4, radii 1e-4..1e4, hypothesis for moderate scales); this file pushes each routine to
the edges of float32.  The references run in float64 on the *float32-rounded* inputs, so
they measure the routine, not the rounding of the question.  Error bounds are stated in
ulps of the problem's length scale s = max(|o|, r): a float32 routine cannot beat ~1 ulp(s).
"""

from __future__ import annotations

import numpy as np
import pytest
import warp as wp
from hypothesis import example, given, settings
from hypothesis import strategies as st

from warp_rt.rendering.accel.device.shapes import ray_shape
from warp_rt.core.scene import ShapeKind

T_MAX = float(np.float32(1.0e30))  # the routines' t_max as the float32 they receive
EPS32 = 2.0**-23
SPHERE, CYLINDER, PLANE = int(ShapeKind.SPHERE), int(ShapeKind.CYLINDER), int(ShapeKind.PLANE)


@wp.kernel
def _kernel(kind: int, params: wp.vec4, o: wp.array(dtype=wp.vec3), d: wp.array(dtype=wp.vec3),
            out: wp.array(dtype=wp.vec4)):
    i = wp.tid()
    out[i] = ray_shape(kind, o[i], d[i], params, T_MAX)


def f32(x) -> np.ndarray:
    return np.asarray(x, np.float64).astype(np.float32).astype(np.float64)


def cast(kind: int, params, o, d) -> tuple[np.ndarray, np.ndarray]:
    """(t [N], unit normal [N, 3]) in float64 of the float32 routine."""
    o = np.ascontiguousarray(np.asarray(o, np.float64).reshape(-1, 3), np.float32)
    d = np.ascontiguousarray(np.asarray(d, np.float64).reshape(-1, 3), np.float32)
    out = wp.zeros(len(o), dtype=wp.vec4, device="cpu")
    p = [float(v) for v in params] + [0.0] * (4 - len(params))
    wp.launch(_kernel, dim=len(o), device="cpu",
              inputs=[kind, wp.vec4(*p), wp.array(o, dtype=wp.vec3), wp.array(d, dtype=wp.vec3), out])
    r = out.numpy().astype(np.float64)
    assert np.all(np.isfinite(r)), "NaN or Inf from an intersection routine"
    return r[:, 0], r[:, 1:]


def sphere_roots64(o, d, r):
    """Both roots (t0 <= t1) of |o + t d| = r in float64, or (nan, nan); o, d [N, 3]."""
    a = (d * d).sum(1)
    b = (o * d).sum(1)
    l = o - (b / a)[:, None] * d
    disc = a * (r * r - (l * l).sum(1))
    c = (o * o).sum(1) - r * r
    s = np.sqrt(np.maximum(disc, 0.0))
    q = -(b + np.copysign(s, b))
    with np.errstate(divide="ignore", invalid="ignore"):
        t0, t1 = np.minimum(q / a, c / q), np.maximum(q / a, c / q)
    bad = disc < 0
    return np.where(bad, np.nan, t0), np.where(bad, np.nan, t1)


def unit(v):
    v = np.asarray(v, np.float64)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


SCALES = [1e-30, 1e-12, 1e-4, 1.0, 1e4, 1e12, 1e30]


@pytest.mark.parametrize("r", SCALES)
def test_huge_and_tiny_radii(r):
    """From 3 r away, straight at the centre: t = 2 r with the unit normal facing back, for every radius
    float32 can hold (squares of 1e19 overflowed and of 1e-20 underflowed before the scaled solve)."""
    dirs = unit(np.array([[0, 0, -1], [-1, 0, 0], [-1, -1, -1], [0.3, -0.9, 0.1]]))
    o = -3.0 * r * dirs
    t_max_ok = 2.0 * r < T_MAX
    t, n = cast(SPHERE, (r,), o, dirs)
    if t_max_ok:
        np.testing.assert_allclose(t, 2.0 * r, rtol=1e-6)
        np.testing.assert_allclose(n, -dirs, atol=1e-6)
    else:
        assert np.all(t == T_MAX)
    # cylinder of radius r, height 2 r, hit on the side and on the cap
    t, n = cast(CYLINDER, (r, 2 * r), [[3 * r, 0, 0], [0, 0, 3 * r]], [[-1, 0, 0], [0, 0, -1]])
    if t_max_ok:
        np.testing.assert_allclose(t, 2.0 * r, rtol=1e-6)
        np.testing.assert_allclose(n, [[1, 0, 0], [0, 0, 1]], atol=1e-6)


@pytest.mark.parametrize("r", [1e-6, 1.0, 1e6])
def test_tangent_rays(r):
    """Rays whose float64 closest approach is exactly r: a miss, or a hit at the tangent point.

    Near tangency the root is ill-conditioned: a perturbation delta of the discriminant moves t by
    sqrt(delta), so the bound is sqrt(2 r * 16 ulp(s)) around the closest-approach parameter."""
    rng = np.random.default_rng(11)
    n = 512
    dirs = unit(rng.normal(size=(n, 3)))
    perp = unit(np.cross(dirs, rng.normal(size=(n, 3))))
    dist = r * rng.uniform(2.0, 50.0, n)
    o = perp * r - dirs * dist[:, None]  # passes the point perp * r on the sphere, tangentially
    o32, d32 = f32(o), f32(dirs)
    t, nrm = cast(SPHERE, (r,), o32, d32)
    t_c = -(o32 * d32).sum(1) / (d32 * d32).sum(1)
    s = np.maximum(np.abs(o32).max(1), r)
    bound = np.sqrt(2.0 * r * 16 * EPS32 * s) + 16 * EPS32 * s
    hit = t < T_MAX
    assert np.all(np.abs(t[hit] - t_c[hit]) <= bound[hit])
    np.testing.assert_allclose(np.linalg.norm(nrm[hit], axis=1), 1.0, atol=1e-5)
    # cylinder side: tangent in xy
    axis_free = dirs.copy()
    axis_free[:, 2] *= 0.3
    d = unit(axis_free)
    perp = unit(np.cross(d, [0.0, 0.0, 1.0]))
    o = perp * r - d * dist[:, None]
    o[:, 2] = np.clip(o[:, 2], -50 * r, 50 * r)
    o32, d32 = f32(o), f32(d)
    t, _ = cast(CYLINDER, (r, 1e3 * r), o32, d32)
    dxy = d32[:, :2]
    t_c = -(o32[:, :2] * dxy).sum(1) / (dxy * dxy).sum(1)
    s = np.maximum(np.abs(o32).max(1), 500 * r)
    bound = np.sqrt(2.0 * r * 16 * EPS32 * s) / np.linalg.norm(dxy, axis=1) + 16 * EPS32 * s
    hit = t < T_MAX
    side = hit & (np.abs(o32[:, 2] + t * d32[:, 2]) < 499 * r)
    assert np.all(np.abs(t[side] - t_c[side]) <= bound[side])


@pytest.mark.parametrize("r", [1e-5, 1.0, 1e5])
def test_rays_from_on_and_inside_the_sphere(r):
    """Origins on the (float32) surface: inward rays return the chord 2 r cos(theta) or a t within a few
    ulps of 0 (the surface itself), never anything between; from inside: always the far wall."""
    rng = np.random.default_rng(5)
    n = 1000
    p = f32(unit(rng.normal(size=(n, 3))) * r)
    inward = -unit(p + rng.normal(size=(n, 3)) * 0.5 * r)  # into the sphere, various angles
    inward = np.where(((inward * p).sum(1) < 0)[:, None], inward, -inward)
    d32 = f32(inward)
    tiny = 64 * EPS32 * r
    for direction in (d32, -d32):  # into the sphere, then out of it
        t, _ = cast(SPHERE, (r,), p, direction)
        # float64 on the float32 origin, which lies off the sphere by up to ~1 ulp
        t0, t1 = sphere_roots64(p, direction, r)
        expected = np.where(t0 > 0, t0, np.where(t1 > 0, t1, np.inf))
        cos = np.abs((p * direction).sum(1)) / r
        # a root moves by delta(c) / (2 r cos): c = |o|^2 - r^2 is known to ~2 ulps of r^2
        cond = 1e-6 * r + 8 * EPS32 * r / np.maximum(cos, 1e-6)
        surface = t <= tiny
        missed = (t == T_MAX) & ~(np.isfinite(expected) & (expected > cond))
        agrees = np.abs(t - expected) <= cond
        # skipping a near root that is the surface itself (t0 ~ 0) for the far one is right too
        far = (t0 <= tiny) & (np.abs(t - t1) <= cond)
        ok = surface | missed | agrees | far
        assert ok.all(), f"{(~ok).sum()} rays from the surface returned neither ~0 nor the float64 root"
        if direction is d32:
            assert np.all(t < T_MAX), "a ray into the sphere from its surface always hits"
    # from strictly inside: the far wall, on the sphere
    inner = p * rng.uniform(0.0, 0.999, n)[:, None]
    d = f32(unit(rng.normal(size=(n, 3))))
    t, nrm = cast(SPHERE, (r,), inner, d)
    assert np.all(t < T_MAX)
    q = inner + t[:, None] * d
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), r, rtol=1e-5)
    assert np.all((nrm * d).sum(1) > 0), "the far wall's outward normal points along the ray"


@pytest.mark.parametrize("r, h", [(1.0, 2.0), (1e-4, 3e-4), (1e4, 10.0)])
def test_cylinder_along_and_near_its_axis(r, h):
    """Rays along the axis (side quadratic degenerate, a = 0) hit a cap exactly; nearly axial rays
    (a ~ 1e-14) hit the cap or the side where float64 says, never nothing."""
    zs = np.array([-3.0, -0.25, 0.0, 0.4, 3.0]) * h
    xs = np.array([0.0, 0.3, -0.7, 0.99]) * r
    o = np.array([[x, 0.5 * x, z] for x in xs for z in zs if np.hypot(x, 0.5 * x) < r])
    for sign in (1.0, -1.0):
        d = np.tile([0.0, 0.0, sign], (len(o), 1))
        t, n = cast(CYLINDER, (r, h), o, d)
        cap = sign * h / 2 if True else 0.0
        inside = np.abs(o[:, 2]) < h / 2
        expected = np.where(inside, (cap - o[:, 2]) * sign, np.where(o[:, 2] * sign < 0, (-cap - o[:, 2]) * sign, T_MAX))
        np.testing.assert_allclose(t, expected, rtol=1e-6, atol=1e-6 * h)
        hit = t < T_MAX
        np.testing.assert_allclose(np.abs(n[hit, 2]), 1.0)
    # nearly axial: tilt 1e-7 rad, from outside above the top cap, inside the radius
    tilt = np.array([1e-7, 0.0, -1.0])
    o2 = np.array([[0.5 * r, 0.0, 2.0 * h], [-0.9 * r, 0.1 * r, 5.0 * h]])
    t, n = cast(CYLINDER, (r, h), o2, np.tile(tilt, (2, 1)))
    np.testing.assert_allclose(t, o2[:, 2] - h / 2, rtol=1e-5)
    np.testing.assert_allclose(n[:, 2], 1.0)


def test_rays_parallel_to_a_plane():
    """d.z = 0 never hits; rays within float32 of parallel (d.z ~ 1e-30) miss or hit where they cross."""
    o = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 0.0], [0.0, 0.0, -1e-30], [0.3, 0.2, 1e-3]])
    d = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0]])
    t, _ = cast(PLANE, (2.0, 2.0), o, d)
    assert np.all(t == T_MAX)
    d2 = np.array([[1.0, 0.0, -1e-30], [1.0, 0.0, -1e-20], [1.0, 0.0, -1e-3]])
    o2 = np.array([[-0.5, 0.0, 1e-31], [-0.5, 0.0, 1e-21], [-0.5, 0.0, 1e-4]])
    t, n = cast(PLANE, (2.0, 2.0), o2, d2)
    np.testing.assert_allclose(t, 0.1, rtol=1e-5)  # crosses z = 0 at x = -0.4: inside the 2x2 plane
    np.testing.assert_allclose(n[:, 2], 1.0)


@settings(max_examples=300, deadline=None)
@given(log_r=st.floats(-12, 12), log_dist=st.floats(0.0, 7.0), ux=st.floats(-1, 1), uy=st.floats(-1, 1),
       uz=st.floats(-1, 1), aim=st.floats(0.0, 1.2))
@example(log_r=0.0, log_dist=6.5, ux=0.6117070834013204, uy=0.036023861162781445, uz=0.0, aim=0.0)  # was a zero normal
def test_sphere_far_origins_against_float64(log_r, log_dist, ux, uy, uz, aim):
    """Radii 1e-12..1e12 seen from up to 1e7 radii away (b^2 - 4ac cancels completely there):
    the hit agrees with float64 on the same float32 ray to 16 ulps of the problem's scale."""
    r = 10.0**log_r
    v = np.array([ux, uy, uz])
    if np.linalg.norm(v) < 1e-3:
        return
    o = unit(v) * r * 10.0**log_dist * 1.5
    # aim at a point a fraction `aim` of the radius off the centre
    side = unit(np.cross(v, [0.37, 0.61, 0.7]))
    d = unit(side * aim * r - o)
    o32, d32 = f32(o[None]), f32(d[None])
    t, n = cast(SPHERE, (r,), o32, d32)
    t0, t1 = sphere_roots64(o32, d32, r)
    s = max(np.abs(o32).max(), r)
    tol = 16 * EPS32 * s
    closest = np.linalg.norm(o32[0] - ((o32[0] @ d32[0]) / (d32[0] @ d32[0])) * d32[0])
    grazing = abs(closest - r) <= np.sqrt(2 * r * tol) + tol
    if np.isnan(t0[0]) or t1[0] <= 0:
        assert t[0] == T_MAX or grazing
        return
    if t[0] == T_MAX:
        assert grazing
        return
    expected = t0[0] if t0[0] > 0 else t1[0]
    bound = tol + (np.sqrt(2 * r * tol) if grazing else 0.0)
    assert abs(t[0] - expected) <= bound / np.linalg.norm(d32[0])
    assert abs(np.linalg.norm(n[0]) - 1.0) < 1e-5


@settings(max_examples=300, deadline=None)
@given(log_r=st.floats(-10, 10), log_h=st.floats(-1, 1), x=st.floats(-4, 4), y=st.floats(-4, 4),
       z=st.floats(-4, 4), tx=st.floats(-1, 1), ty=st.floats(-1, 1), tz=st.floats(-1, 1))
def test_cylinder_scales_against_float64(log_r, log_h, x, y, z, tx, ty, tz):
    """Cylinders of radius 1e-10..1e10 (any aspect 0.1..10): hits agree with float64 on the same ray."""
    r = 10.0**log_r
    h = r * 10.0**log_h
    o = np.array([x * r, y * r, z * h])
    d = np.array([tx * r, ty * r, tz * h / 2]) - o
    if np.linalg.norm(d) < 1e-3 * r:
        return
    o32, d32 = f32(o[None]), f32(unit(d)[None])
    t, _ = cast(CYLINDER, (r, h), o32, d32)
    ref = cylinder64(o32[0], d32[0], r, h)
    s = max(np.abs(o32).max(), r, h / 2)
    tol = 64 * EPS32 * s
    p_t = o32[0] + min(t[0], 1e30) * d32[0]
    p_ref = o32[0] + (ref if np.isfinite(ref) else 0.0) * d32[0]

    def near_rim_or_graze(p):
        radial = np.hypot(p[0], p[1])
        return abs(radial - r) <= np.sqrt(2 * r * tol) + tol or abs(abs(p[2]) - h / 2) <= tol

    if np.isfinite(ref) and t[0] < T_MAX:
        assert abs(t[0] - ref) <= tol + 1e-5 * s or near_rim_or_graze(p_t) or near_rim_or_graze(p_ref)
    elif np.isfinite(ref) != (t[0] < T_MAX):
        assert near_rim_or_graze(p_t if t[0] < T_MAX else p_ref)


def cylinder64(o, d, r, h):
    best = np.inf
    a = d[0] ** 2 + d[1] ** 2
    if a > 0:
        b = 2 * (o[0] * d[0] + o[1] * d[1])
        c = o[0] ** 2 + o[1] ** 2 - r * r
        disc = b * b - 4 * a * c
        if disc >= 0:
            q = -0.5 * (b + np.copysign(np.sqrt(disc), b))
            for t in ((q / a, c / q) if q != 0 else (0.0,)):
                if t > 0 and abs(o[2] + t * d[2]) <= h / 2:
                    best = min(best, t)
    if d[2] != 0:
        for zc in (h / 2, -h / 2):
            t = (zc - o[2]) / d[2]
            p = o + t * d
            if t > 0 and p[0] ** 2 + p[1] ** 2 <= r * r:
                best = min(best, t)
    return best
