"""Case 1: self-intersection and bias.  Secondary rays leave surfaces cleanly at every scale.

The scenes are measured in units of float32 resolution: a coordinate of magnitude M
is known to ~M * 2**-23, so a scene translated to 1e6 (ulp 0.0625) can only keep
features a few dozen ulps apart.  The geometry is therefore "unit scale" in the
sense of O(1)-O(10) units: a floor, a box of edge 8 floating a gap of 4 above it.

A secondary ray has to start a little off its surface; that offset biases what the
ray sees by at most the offset itself, and a shadow edge moves by offset * tan(theta)
for a light at theta from the normal (at 89.9 degrees: 573 offsets).  The analytic
masks below are computed in float64 with exactly that uncertainty: a floor point is
*certainly lit* when the ray to the light misses the box even if it started up to
``TOLERATED_OFFSET`` higher, *certainly shadowed* when it hits the box from every
start in that range.  Then:

* acne: a certainly lit pixel darker than the exact Lambert value (count must be 0);
* leak: a certainly shadowed pixel with any light (count must be 0).

``TOLERATED_OFFSET_ULPS`` is a property of the test, not read from the renderer: an
offset grown past it makes the masks too tight and the test fail.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scene_builders import PLANE, camera, make_scene, point_light

from warp_rt.core.scene import Projection

from .helpers import BLACK, EMIT_WHITE, MIRROR, WHITE, box_prototype, distant_light, dome, glass, render, scaled

#: The largest ray offset the masks tolerate, in ulps of the hit point's largest coordinate.
TOLERATED_OFFSET_ULPS = 64
#: Scene layout (unit scale): floor half size, box edge, gap below the box, box centre x.
FLOOR_HALF, BOX, GAP, BOX_X = 24.0, 8.0, 4.0, -6.0
PX = 32  # image size: 48 / 32 = 1.5 units per pixel


def ulp_of(x: np.ndarray) -> np.ndarray:
    """float32 ulp of each |x| (>= the smallest normal's ulp)."""
    return np.spacing(np.maximum(np.abs(x), np.float32(1e-30)).astype(np.float32)).astype(np.float64)


def ray_hits_box(q: np.ndarray, d: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Float64 slab test: does q + t d (t > 0) enter the box [lo, hi]?  q [N, 3], d [3]."""
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        t0 = (lo - q) * inv
        t1 = (hi - q) * inv
    t0 = np.where(np.isnan(t0), -np.inf, t0)
    t1 = np.where(np.isnan(t1), np.inf, t1)
    near = np.minimum(t0, t1).max(axis=1)
    far = np.maximum(t0, t1).min(axis=1)
    inside_slabs = np.all((d != 0) | ((q >= lo) & (q <= hi)), axis=1)
    return inside_slabs & (far >= np.maximum(near, 0.0))


def shadow_scene(floor: str, scale: float, offset: float, to_light: np.ndarray, irradiance: float):
    """Floor z = 0 (white Lambert), a black box above it, a DistantLight; all scaled then translated."""
    o = (offset, offset, offset)
    box_lo = np.array([BOX_X - BOX / 2, -BOX / 2, GAP])
    box_hi = box_lo + BOX
    protos = [box_prototype(box_lo, box_hi, material=1)]
    placements = [(0, scaled(np.eye(4), scale, o))]
    shapes = []
    if floor == "mesh":
        protos.append(box_prototype((-FLOOR_HALF, -FLOOR_HALF, -1.0), (FLOOR_HALF, FLOOR_HALF, 0.0), material=0,
                                    path="/Floor"))
        placements.append((1, scaled(np.eye(4), scale, o)))
    else:
        # a plane's size is in its own frame: the placement carries the scale
        shapes.append((PLANE, scaled(np.eye(4), scale, o), (2 * FLOOR_HALF, 2 * FLOOR_HALF), 0))
    eye = np.array([0.0, 0.0, 60.0]) * scale + offset
    cam = camera(eye=eye, target=eye - [0.0, 0.0, 1.0], h_ap=480.0 * scale, projection=Projection.ORTHOGRAPHIC,
                 clip=(1.0 * scale, 100.0 * scale))
    return make_scene(prototypes=protos, placements=placements, shapes=shapes, materials=(WHITE, BLACK),
                      lights=[distant_light(to_light, irradiance)], cameras=[cam]), box_lo, box_hi


CONFIGS = [(1.0, 0.0), (1e-4, 0.0), (1.0, 1e5), (1.0, 1e6)]
ANGLES = [0.0, 60.0, 80.0, 85.0, 89.0, 89.9]


@pytest.mark.parametrize("floor", ["mesh", "plane"])
@pytest.mark.parametrize("scale, offset", CONFIGS, ids=["unit", "1e-4", "at1e5", "at1e6"])
def test_shadow_rays_no_acne_no_leaks(floor, scale, offset):
    """A DistantLight at 0..89.9 degrees: lit floor pixels exactly E cos / pi, shadowed ones exactly 0."""
    acne_total = 0
    for angle in ANGLES:
        th = math.radians(angle)
        to_light = np.array([math.sin(th), 0.2 * math.sin(th), math.cos(th)])
        to_light /= np.linalg.norm(to_light)
        cos_n = to_light[2]
        irradiance = math.pi / cos_n  # lit Lambert pixels are exactly 1
        scene, box_lo, box_hi = shadow_scene(floor, scale, offset, to_light, irradiance)
        film = render(scene, width=PX, height=PX, integrator="whitted", aovs=("position", "instance_id"),
                      max_depth=2, check_threads=angle in (0.0, 89.9))
        p = film.aovs["position"].reshape(-1, 3).astype(np.float64)
        floor_id = 2
        on_floor = film.aovs["instance_id"].reshape(-1) == floor_id
        value = film.beauty[..., 0].reshape(-1)
        # local (unit-scale) coordinates of the hit points, float64
        q = (p - offset) / scale
        q[:, 2] = 0.0
        mag = np.abs(p).max(axis=1)
        eps = TOLERATED_OFFSET_ULPS * ulp_of(mag) / scale  # tolerated offset in local units
        eps = np.maximum(eps, 1e-9)
        pixel = 48.0 / PX
        grow = np.array([pixel, pixel, 0.0])
        # certainly lit: misses the box grown by a pixel and extended down by the offset
        lit = np.ones(len(q), bool)
        shadow = np.ones(len(q), bool)
        for k in range(len(q)):
            lo_ext = box_lo - grow - [0.0, 0.0, eps[k]]
            lit[k] = not ray_hits_box(q[k:k + 1], to_light, lo_ext, box_hi + grow)[0]
            lo_in, hi_in = box_lo + grow, box_hi - grow - [0.0, 0.0, eps[k]]
            shadow[k] = bool(np.all(lo_in < hi_in)) and ray_hits_box(q[k:k + 1], to_light, lo_in, hi_in)[0]
        lit &= on_floor
        shadow &= on_floor
        # pixels that see the box's top from above are not floor pixels (ids exclude them)
        assert lit.sum() > 100, (angle, lit.sum())
        acne = lit & (value < 1.0 - 1e-3)
        leak = shadow & (value > 0.0)
        assert not np.any(value[lit] > 1.0 + 1e-3), f"{angle} deg: lit pixels above E cos / pi"
        acne_total += int(acne.sum())
        assert acne.sum() == 0, f"{floor} scale {scale} at {offset}, {angle} deg: {acne.sum()} acne pixels"
        assert leak.sum() == 0, f"{floor} scale {scale} at {offset}, {angle} deg: {leak.sum()} leaking pixels"
        if angle == 60.0:
            assert shadow.sum() > 20, "the mask must hold shadowed pixels for the leak count to mean something"
    assert acne_total == 0


@pytest.mark.parametrize("scale, offset", CONFIGS, ids=["unit", "1e-4", "at1e5", "at1e6"])
def test_point_light_shadow_and_lambert_at_scale(scale, offset):
    """A point light 45 degrees off: lit pixels follow I cos / (pi d^2) exactly; the box shadow is dark."""
    o = np.array([offset] * 3)
    light_local = np.array([20.0, 0.0, 20.0])
    intensity = 400.0 * scale**2  # keeps I / d^2 the same at every scale
    scene, box_lo, box_hi = shadow_scene("mesh", scale, offset, np.array([0.0, 0.0, 1.0]), 1.0)
    scene = scene.replace(lights=(point_light(light_local * scale + o, (intensity,) * 3),))
    film = render(scene, width=PX, height=PX, integrator="whitted", aovs=("position", "instance_id"), max_depth=2)
    p = film.aovs["position"].reshape(-1, 3).astype(np.float64)
    on_floor = film.aovs["instance_id"].reshape(-1) == 2
    q = (p - o) / scale
    q[:, 2] = 0.0
    to_l = light_local - q
    d2 = (to_l**2).sum(1)
    expected = 400.0 / math.pi * (to_l[:, 2] / np.sqrt(d2)) / d2
    pixel = 48.0 / PX
    grow = np.array([pixel, pixel, 0.0])
    lit = np.zeros(len(q), bool)
    shadow = np.zeros(len(q), bool)
    for k in np.nonzero(on_floor)[0]:
        d = to_l[k] / np.linalg.norm(to_l[k])
        lit[k] = not ray_hits_box(q[k:k + 1], d, box_lo - grow - [0, 0, 1.0], box_hi + grow)[0]
        shadow[k] = ray_hits_box(q[k:k + 1], d, box_lo + grow, box_hi - grow - [0, 0, 1.0])[0]
    value = film.beauty[..., 0].reshape(-1)
    assert lit.sum() > 200 and shadow.sum() > 10
    # float32 positions at 1e6 are known to 0.06 units: the Lambert value to ~1e-2 relative there
    rtol = 1e-4 + 8 * float(np.spacing(np.float32(max(offset, 1.0)))) / 20.0
    np.testing.assert_allclose(value[lit], expected[lit], rtol=rtol)
    assert np.all(value[shadow] == 0.0)


def mirror_scene(kind: str, scale: float, offset: float, env: float):
    """Camera 45 degrees above a mirror floor under a constant dome: every mirror pixel is the dome."""
    o = np.array([offset] * 3)
    m = scaled(np.eye(4), scale, o)
    if kind == "mesh":
        proto = box_prototype((-20.0, -20.0, -1.0), (20.0, 20.0, 0.0), material=0, path="/Mirror")
        scene_kw = dict(prototypes=[proto], placements=[(0, m)])
    else:
        scene_kw = dict(shapes=[(PLANE, m, (40.0, 40.0), 0)])
    eye = np.array([0.0, -10.0, 10.0]) * scale + o
    cam = camera(eye=eye, target=o, focal=35.0, clip=(0.1 * scale, 1000.0 * scale))
    return make_scene(materials=(MIRROR,), lights=[dome(env)], cameras=[cam], **scene_kw)


@pytest.mark.parametrize("kind", ["mesh", "plane"])
@pytest.mark.parametrize("scale, offset", CONFIGS, ids=["unit", "1e-4", "at1e5", "at1e6"])
def test_mirror_reflection_rays_leave_the_mirror(kind, scale, offset):
    """A perfect mirror (F = 1) under a dome of radiance L: a reflection ray that re-hits the mirror
    would return less than L (it runs out of depth), so every mirror pixel must be exactly L."""
    L = 0.75
    film = render(mirror_scene(kind, scale, offset, L), integrator="whitted", aovs=("instance_id",), max_depth=3)
    mirror = film.aovs["instance_id"] > 0
    assert mirror.sum() > 100
    np.testing.assert_allclose(film.beauty[mirror][:, :3], L, rtol=1e-5)
    # the path tracer treats roughness 0 as GGX with alpha 1e-4 and MIS with the dome's NEE: single
    # pixels scatter (fireflies from the lobe's tails, darker where the BSDF sample's MIS weight < 1),
    # but a reflection ray lost to the mirror would darken the typical pixel
    path = render(mirror_scene(kind, scale, offset, L), integrator="path", aovs=("instance_id",), max_depth=3, spp=2)
    values = path.beauty[mirror][:, 0]
    assert abs(np.median(values) - L) <= 1e-4 * L
    assert values.min() >= L * (1.0 - 2e-3)


@pytest.mark.parametrize("scale, offset", CONFIGS, ids=["unit", "1e-4", "at1e5", "at1e6"])
def test_refraction_rays_cross_a_glass_slab(scale, offset):
    """A glass slab (ior 1.5) over an emissive floor of radiance 1 under a black sky, camera looking down:
    refraction enters and leaves (no re-hit of the face it crossed), so the floor is seen through it at
    the transmitted share (1 - F)^2 / (1 - F^2) of its radiance (all internal reflections summed)."""
    o = np.array([offset] * 3)
    m = scaled(np.eye(4), scale, o)
    slab = box_prototype((-30.0, -30.0, 1.0), (30.0, 30.0, 3.0), material=1, path="/Slab")
    floor = box_prototype((-30.0, -30.0, -1.0), (30.0, 30.0, 0.0), material=0, path="/Floor")
    eye = np.array([0.0, 0.0, 20.0]) * scale + o
    cam = camera(eye=eye, target=eye - [0.0, 0.0, 1.0], h_ap=100.0 * scale, projection=Projection.ORTHOGRAPHIC,
                 clip=(0.1 * scale, 100.0 * scale))
    scene = make_scene(prototypes=[floor, slab], placements=[(0, m), (1, m)], materials=(EMIT_WHITE, glass(1.5)),
                       cameras=[cam])
    film = render(scene, integrator="whitted", max_depth=12, min_weight=1e-9)
    f = ((1.5 - 1.0) / (1.5 + 1.0)) ** 2  # normal incidence
    # through the slab: T^2 sum (R^2)^k; the floor's own reflection back into the slab adds nothing (black)
    expected = (1 - f) ** 2 / (1 - f * f)
    np.testing.assert_allclose(film.beauty[..., 0], expected, rtol=2e-4)


@pytest.mark.parametrize("distance", [1e3, 3e4])
def test_far_camera_sees_no_acne(distance):
    """A telephoto camera 1e3..3e4 units away from a unit-scale floor: the camera ray's hit point,
    if computed as o + t d, carries the rounding of the far origin (ulp(3e4) = 0.002), far more than
    an offset scaled to the hit point's own coordinates.  Lit pixels must still be exactly E cos / pi."""
    to_light = np.array([0.5, 0.1, 0.8])
    to_light /= np.linalg.norm(to_light)
    scene, box_lo, box_hi = shadow_scene("mesh", 1.0, 0.0, to_light, math.pi / to_light[2])
    view = np.array([0.3, -0.5, 1.0])
    view /= np.linalg.norm(view)
    eye = view * distance
    # 30 units across at this distance: aperture / focal length = 30 / distance
    cam = camera(eye=eye, target=(0.0, 0.0, 0.0), focal=50.0, h_ap=30.0 * 50.0 / distance,
                 clip=(distance * 0.5, distance * 2.0))
    scene = scene.replace(cameras=(cam,))
    film = render(scene, width=PX, height=PX, integrator="whitted", aovs=("position", "instance_id"), max_depth=2)
    p = film.aovs["position"].reshape(-1, 3).astype(np.float64)
    on_floor = film.aovs["instance_id"].reshape(-1) == 2
    grow = np.array([1.0, 1.0, 0.0])
    lit = np.zeros(len(p), bool)
    for k in np.nonzero(on_floor)[0]:
        q = p[k:k + 1].copy()
        q[0, 2] = 0.0
        lit[k] = not ray_hits_box(q, to_light, box_lo - grow - [0, 0, 0.5], box_hi + grow)[0]
    value = film.beauty[..., 0].reshape(-1)
    assert lit.sum() > 200
    acne = lit & (value < 1.0 - 1e-3)
    assert acne.sum() == 0, f"{acne.sum()} acne pixels of {lit.sum()}"
