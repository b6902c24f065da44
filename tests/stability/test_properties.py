"""Case 8: property-based tests (hypothesis) of the intersection routines without one elsewhere.

tests/rendering/accel/test_intersect.py and test_quadrics.py cover spheres, cylinders and planes.  Here:

* mesh triangles through warp_rt's traversal (``raycast_api.cast_rays``: top-level BVH, Warp's
  mesh BVH, the watertight triangle test) against a float64 Moller-Trumbore on the same
  float32 inputs, over scales 1e-4..1e4 and offsets up to 1e4;
* the UsdLux light intersections (each kind's ``intersect`` through the generated dispatch, ``lights.registry``: sphere, rect, disk and
  cylinder lights in rotated, scaled frames) against float64 closed forms.

Rays are aimed near the surfaces (many graze the edges); the two sides may disagree only
where the float64 answer lies within float32 rounding of an edge, a rim or tangency.
"""

from __future__ import annotations

import math

import numpy as np
import warp as wp
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scene_builders import make_scene

from warp_rt.rendering.lights.registry import make_light_dispatch
from warp_rt.rendering.raycast_api import cast_rays
from warp_rt.rendering.lights.upload import light_rows
from warp_rt.rendering.device.types import LightData
from warp_rt.core.scene import Light, LightKind

EPS32 = 2.0**-23
T_FAR = 1.0e30
T_FAR32 = float(np.float32(T_FAR))
RAYS = 48


def f32(x) -> np.ndarray:
    return np.asarray(x, np.float64).astype(np.float32).astype(np.float64)


def moller_trumbore64(o: np.ndarray, d: np.ndarray, a, b, c) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Float64 ray/triangle (both sides): (t [N] or inf, u [N], v [N]) with p = a + u (b - a) + v (c - a)."""
    e1, e2 = b - a, c - a
    pv = np.cross(d, e2)
    det = pv @ e1
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / det
        tv = o - a
        u = (tv * pv).sum(1) * inv
        qv = np.cross(tv, e1)
        v = (d * qv).sum(1) * inv
        t = (qv @ e2) * inv
    ok = (det != 0) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
    return np.where(ok, t, np.inf), u, v


@st.composite
def triangle_case(draw):
    scale = 10.0 ** draw(st.floats(-4, 4))
    offset = np.array([draw(st.sampled_from([0.0, 1.0, 1e2, 1e4])) for _ in range(3)]) * draw(st.sampled_from([0, 1]))
    pts = np.array([[draw(st.floats(-1, 1)) for _ in range(3)] for _ in range(3)]) * scale + offset
    seed = draw(st.integers(0, 2**31 - 1))
    return f32(pts), scale, offset, seed


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=triangle_case())
def test_triangles_against_float64_moller_trumbore(case):
    pts, scale, offset, seed = case
    a, b, c = pts
    normal = np.cross(b - a, c - a)
    area2 = np.linalg.norm(normal)
    if area2 < 1e-6 * scale * scale:  # (nearly) degenerate: test_degenerate covers zero area
        return
    rng = np.random.default_rng(seed)
    # targets: barycentrics in [-0.2, 1.2] (edges crossed often); origins on both sides, near and far
    w = rng.uniform(-0.2, 1.2, (RAYS, 2))
    targets = a + w[:, :1] * (b - a) + w[:, 1:] * (c - a)
    dist = scale * 10.0 ** rng.uniform(-1, 2, RAYS)
    dirs = rng.normal(size=(RAYS, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    o = f32(targets - dirs * dist[:, None])
    d = f32(targets) - o
    d = f32(d / np.linalg.norm(d, axis=1, keepdims=True))
    hit = cast_rays(pts.astype(np.float32), np.array([[0, 1, 2]], np.int32), o, d, threads=1)
    t = hit["t"].astype(np.float64)
    t_ref, u, v = moller_trumbore64(o, d, a, b, c)
    mag = np.maximum(np.abs(o).max(1), np.abs(pts).max())
    tol_t = 64 * EPS32 * mag
    # barycentric distance to the nearest edge, in length units (how far from an edge the ray passes)
    edge = np.minimum(np.minimum(u, v), 1.0 - u - v) * area2 / np.linalg.norm(b - a + c - a + 1e-300)
    cos = np.abs(d @ (normal / area2))
    ambiguous = (np.abs(edge) <= 64 * EPS32 * mag / np.maximum(cos, 1e-3)) | (cos < 1e-4)
    both = np.isfinite(t) & np.isfinite(t_ref)
    assert np.all(np.abs(t[both] - t_ref[both]) <= tol_t[both] / np.maximum(cos[both], 1e-3))
    disagree = np.isfinite(t) != np.isfinite(t_ref)
    assert not np.any(disagree & ~ambiguous), f"{(disagree & ~ambiguous).sum()} clear hits/misses disagree"
    np.testing.assert_allclose(np.abs(hit["normal"][both] @ (normal / area2)), 1.0, atol=1e-4)


# --- lights ----------------------------------------------------------------------------


light_intersect = make_light_dispatch().intersect_row


@wp.kernel
def _light_kernel(light: LightData, o: wp.array(dtype=wp.vec3), d: wp.array(dtype=wp.vec3),
                  out: wp.array(dtype=wp.vec4)):
    i = wp.tid()
    h = light_intersect(light, o[i], d[i], T_FAR)
    out[i] = wp.vec4(h.t, h.le[0], h.le[1], h.le[2])


def intersect(light: Light, o: np.ndarray, d: np.ndarray) -> np.ndarray:
    row = light_rows(make_scene(lights=[light]))[0]
    out = wp.zeros(len(o), dtype=wp.vec4, device="cpu")
    wp.launch(_light_kernel, dim=len(o), device="cpu",
              inputs=[row, wp.array(o.astype(np.float32), dtype=wp.vec3),
                      wp.array(d.astype(np.float32), dtype=wp.vec3), out])
    r = out.numpy().astype(np.float64)
    assert np.all(np.isfinite(r))
    return r


def rotation(rx: float, ry: float, rz: float) -> np.ndarray:
    cx, sx, cy, sy, cz, sz = math.cos(rx), math.sin(rx), math.cos(ry), math.sin(ry), math.cos(rz), math.sin(rz)
    mx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    my = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    mz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return mz @ my @ mx


@st.composite
def light_case(draw, kind):
    m = np.eye(4)
    rot = rotation(*[draw(st.floats(-math.pi, math.pi)) for _ in range(3)])
    scale = 10.0 ** draw(st.floats(-2, 2))
    m[:3, :3] = rot * scale
    m[:3, 3] = [draw(st.floats(-100, 100)) for _ in range(3)]
    size = [10.0 ** draw(st.floats(-1.5, 1.5)) for _ in range(2)]
    seed = draw(st.integers(0, 2**31 - 1))
    if kind == LightKind.SPHERE:
        light = Light("/L", kind, m, (2.0, 2.0, 2.0), radius=size[0])
    elif kind == LightKind.RECT:
        light = Light("/L", kind, m, (2.0, 2.0, 2.0), width=size[0], height=size[1])
    elif kind == LightKind.DISK:
        light = Light("/L", kind, m, (2.0, 2.0, 2.0), radius=size[0])
    else:
        light = Light("/L", kind, m, (2.0, 2.0, 2.0), radius=size[0], length=size[1])
    return light, seed


def local_rays(light: Light, seed: int, extent: float):
    """Rays (float32, unit d) aimed at points near the light's surface from random world origins."""
    rng = np.random.default_rng(seed)
    m = np.asarray(light.object_to_world)
    local = rng.uniform(-1.3, 1.3, (RAYS, 3)) * extent
    targets = local @ m[:3, :3].T + m[:3, 3]
    size = extent * np.abs(m[:3, :3]).max()
    dirs = rng.normal(size=(RAYS, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    o = f32(targets - dirs * size * rng.uniform(2, 20, RAYS)[:, None])
    d = f32(targets) - o
    d = f32(d / np.linalg.norm(d, axis=1, keepdims=True))
    return o, d, size


def assert_t_close(t: np.ndarray, ref: np.ndarray, o: np.ndarray, size) -> None:
    """|t - ref| within 1e-4 relative plus float32 rounding of the ray's coordinates and the light's size."""
    tol = 1e-4 * np.abs(ref) + 64 * EPS32 * (np.abs(o).max(1) + size) + 1e-5 * size
    assert np.all(np.abs(t - ref) <= tol), np.max(np.abs(t - ref) / tol)


def to_local(light: Light, p: np.ndarray) -> np.ndarray:
    m = np.asarray(light.object_to_world)
    return (p - m[:3, 3]) @ np.linalg.inv(m[:3, :3]).T


@settings(max_examples=60, deadline=None)
@given(case=light_case(LightKind.SPHERE))
def test_sphere_light_intersection(case):
    light, seed = case
    m = np.asarray(light.object_to_world)
    r = light.radius * np.linalg.norm(m[:3, 0])  # uniform scale
    o, d, size = local_rays(light, seed, light.radius)
    got = intersect(light, o, d)
    f = o - m[:3, 3]
    b = (f * d).sum(1)
    h = f - b[:, None] * d
    disc = r * r - (h * h).sum(1)
    sq = np.sqrt(np.maximum(disc, 0))
    t_near, t_far = -b - sq, -b + sq
    ref = np.where(disc < 0, np.inf, np.where(t_near > 0, t_near, np.where(t_far > 0, t_far, np.inf)))
    mag = np.maximum(np.abs(o).max(1), r)
    graze = np.abs(np.sqrt((h * h).sum(1)) - r) <= np.sqrt(2 * r * 64 * EPS32 * mag) + 64 * EPS32 * mag
    hit = got[:, 0] < T_FAR32
    assert np.all((hit == np.isfinite(ref)) | graze)
    both = hit & np.isfinite(ref) & ~graze
    assert_t_close(got[both, 0], ref[both], o[both], size)
    assert np.all(got[hit, 1:] == np.float32(2.0))


def plane_reference(light: Light, o: np.ndarray, d: np.ndarray, rect: bool):
    """(t or inf, distance of the hit to the rim in local units) for a one-sided RECT or DISK light."""
    m = np.asarray(light.object_to_world)
    ax, ay, az = m[:3, 0], m[:3, 1], m[:3, 2]
    n = -np.cross(ax, ay)
    n /= np.linalg.norm(n)
    if n @ az > 0:
        n = -n
    denom = d @ n
    with np.errstate(divide="ignore", invalid="ignore"):
        t = ((m[:3, 3] - o) @ n) / denom
    q = to_local(light, o + t[:, None] * d)
    if rect:
        rim = np.minimum(light.width / 2 - np.abs(q[:, 0]), light.height / 2 - np.abs(q[:, 1]))
    else:
        rim = light.radius - np.hypot(q[:, 0], q[:, 1])
    ok = (denom < 0) & (t > 0) & (rim >= 0)
    return np.where(ok, t, np.inf), rim, denom


@settings(max_examples=60, deadline=None)
@given(case=light_case(LightKind.RECT), disk=st.booleans())
def test_rect_and_disk_light_intersection(case, disk):
    light, seed = case
    if disk:
        light = Light("/L", LightKind.DISK, light.object_to_world, light.radiance, radius=light.width)
    extent = max(light.width, light.height) / 2 if not disk else light.radius
    o, d, size = local_rays(light, seed, extent)
    got = intersect(light, o, d)
    ref, rim, denom = plane_reference(light, o, d, rect=not disk)
    hit = got[:, 0] < T_FAR32
    scale = np.abs(np.asarray(light.object_to_world)[:3, :3]).max()
    mag = np.maximum(np.abs(o).max(1), size)
    near_rim = np.abs(rim) * scale <= 1e-4 * extent * scale + 64 * EPS32 * mag / np.maximum(np.abs(denom), 1e-3)
    grazing = np.abs(denom) < 1e-4
    assert np.all((hit == np.isfinite(ref)) | near_rim | grazing)
    both = hit & np.isfinite(ref)
    assert_t_close(got[both, 0], ref[both], o[both], size / np.maximum(np.abs(denom[both]), 1e-3))


@settings(max_examples=60, deadline=None)
@given(case=light_case(LightKind.CYLINDER))
def test_cylinder_light_intersection(case):
    light, seed = case
    o, d, size = local_rays(light, seed, max(light.radius, light.length / 2))
    got = intersect(light, o, d)
    # float64 in the local frame: y^2 + z^2 = r^2, |x| <= length / 2; visible only entering from outside
    ol = to_local(light, o)
    dl = to_local(light, o + d) - ol
    a = dl[:, 1] ** 2 + dl[:, 2] ** 2
    b = ol[:, 1] * dl[:, 1] + ol[:, 2] * dl[:, 2]
    c = ol[:, 1] ** 2 + ol[:, 2] ** 2 - light.radius**2
    disc = b * b - a * c
    with np.errstate(divide="ignore", invalid="ignore"):
        t0 = (-b - np.sqrt(np.maximum(disc, 0))) / a
    x0 = ol[:, 0] + t0 * dl[:, 0]
    ok = (disc >= 0) & (a > 0) & (t0 > 0) & (np.abs(x0) <= light.length / 2)
    ref = np.where(ok, t0, np.inf)
    hit = got[:, 0] < T_FAR32
    rim = np.abs(np.abs(x0) - light.length / 2) <= 1e-4 * light.length + 1e-4 * light.radius
    graze = np.abs(disc) <= 1e-3 * a * light.radius**2 + 1e-12
    starts_on = np.abs(c) <= 1e-4 * light.radius**2
    assert np.all((hit == np.isfinite(ref)) | rim | graze | starts_on)
    both = hit & np.isfinite(ref) & ~graze
    assert_t_close(got[both, 0], ref[both], o[both], size)
