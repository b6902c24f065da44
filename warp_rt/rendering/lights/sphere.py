"""SphereLight: a sphere of radius ``radius * |axis_x|`` (uniform scale assumed) emitting radiance L outward.

From a point *inside* it the whole inner surface is seen with the same radiance (E = pi L).
Sampling: uniform in the cone of the visible cap (pbrt-v4 Sphere::Sample(ctx, u)); uniform
area from inside.
"""

from __future__ import annotations

import warp as wp

from ..device.types import LightData
from ...core.scene import Light, LightKind
from .common import (
    area_to_solid_angle,
    FOUR_PI,
    hit_radiance,
    in_cone,
    LightHit,
    LightSample,
    null_sample,
    sample_cone,
    TWO_PI,
)

KIND = LightKind.SPHERE


def is_delta(light: Light) -> bool:
    """Host: a sphere has an area."""
    return False


def local_half_extent(light: Light) -> tuple[float, float, float]:
    """Host: half sizes of the local box around the emitting surface (for the lights' BVH, hits.py)."""
    r = light.radius
    return (r, r, r)


@wp.func
def delta(light: LightData) -> bool:
    return False


@wp.func
def sphere_radius(light: LightData) -> float:
    """World radius of a SPHERE light (uniform scale: |axis_x|)."""
    return light.radius * wp.length(light.axis_x)


@wp.func
def sample_li(light: LightData, p: wp.vec3, u1: float, u2: float) -> LightSample:
    """Uniform in the cone of the visible cap (pbrt-v4 Sphere::Sample(ctx, u)); area sampling inside."""
    c = light.position
    r = sphere_radius(light)
    to_c = c - p
    d2c = wp.dot(to_c, to_c)
    if r <= 0.0:
        return null_sample(p)
    if d2c <= r * r:
        # inside: uniform on the sphere; the inner surface is seen with radiance L
        z = 1.0 - 2.0 * u1
        rxy = wp.sqrt(wp.max(1.0 - z * z, 0.0))
        phi = TWO_PI * u2
        n = wp.vec3(rxy * wp.cos(phi), rxy * wp.sin(phi), z)
        return area_to_solid_angle(p, c + n * r, n, 1.0 / (FOUR_PI * r * r), light.radiance, 1)
    dc = wp.sqrt(d2c)
    wc = to_c / dc
    sin2_max = r * r / d2c
    cos_max = wp.sqrt(wp.max(1.0 - sin2_max, 0.0))
    omc_max = sin2_max / (1.0 + cos_max)
    wi = wp.normalize(sample_cone(wc, omc_max, u1, u2))
    cos_t = wp.dot(wi, wc)
    sin_v = wp.cross(wi, wc)
    sin2_t = wp.dot(sin_v, sin_v)  # not 1 - cos^2: exact for the narrow cones of far spheres
    # near root of |p + t wi - c| = r; the discriminant is d^2 (sin^2 max - sin^2 theta) >= 0
    t = dc * cos_t - wp.sqrt(d2c * wp.max(sin2_max - sin2_t, 0.0))
    s = null_sample(p)
    s.wi = wi
    s.dist = t
    s.p_light = p + wi * t
    s.n_light = wp.normalize(s.p_light - c)
    s.li = light.radiance
    s.pdf = 1.0 / (TWO_PI * omc_max)
    return s


@wp.func
def pdf_li(light: LightData, p: wp.vec3, wi: wp.vec3) -> float:
    """Solid-angle pdf [1/sr] with which sample_li produces the unit direction wi (0 off the sphere)."""
    c = light.position
    r = sphere_radius(light)
    to_c = c - p
    d2c = wp.dot(to_c, to_c)
    if r <= 0.0:
        return 0.0
    if d2c > r * r:
        dc = wp.sqrt(d2c)
        sin2_max = r * r / d2c
        omc_max = sin2_max / (1.0 + wp.sqrt(wp.max(1.0 - sin2_max, 0.0)))
        if in_cone(wi, to_c / dc, omc_max):
            return 1.0 / (TWO_PI * omc_max)
        return 0.0
    # inside: the far root, converted from the uniform area pdf
    f = p - c
    b = wp.dot(f, wi)
    h = f - wi * b
    t = -b + wp.sqrt(wp.max(r * r - wp.dot(h, h), 0.0))
    if t <= 0.0:
        return 0.0
    n = (p + wi * t - c) / r
    cos_l = wp.abs(wp.dot(n, wi))
    if cos_l <= 0.0:
        return 0.0
    return t * t / (FOUR_PI * r * r * cos_l)


@wp.func
def intersect(light: LightData, o: wp.vec3, d: wp.vec3, t_max: float) -> LightHit:
    """(t, L) of the first visible surface along o + t d (the inner one from inside), else the miss."""
    t = -1.0
    c = light.position
    r = sphere_radius(light)
    f = o - c
    b = wp.dot(f, d)
    h = f - d * b
    disc = r * r - wp.dot(h, h)
    if r > 0.0 and disc >= 0.0:
        sq = wp.sqrt(disc)
        q = -b - sq
        if b < 0.0:
            q = -b + sq
        cc = wp.dot(f, f) - r * r
        t0 = q
        t1 = q
        if q != 0.0:
            t1 = cc / q
        t_near = wp.min(t0, t1)
        t_far = wp.max(t0, t1)
        t = t_near
        if t_near <= 0.0:
            t = t_far  # origin inside: the inner surface is seen
    return hit_radiance(t, t_max, light.radiance)


@wp.func
def irradiance(light: LightData, p: wp.vec3, n: wp.vec3) -> wp.vec3:
    """Exact when the sphere is wholly above the horizon: L pi sin^2(half-angle) cos (pi L inside)."""
    to_light = light.position - p
    d2 = wp.max(wp.dot(to_light, to_light), 1.0e-20)
    r = sphere_radius(light)
    sin2 = wp.min(r * r / d2, 1.0)  # sin^2 of the half-angle the sphere subtends, clamped inside
    cos_surface = wp.max(wp.dot(n, to_light / wp.sqrt(d2)), 0.0)
    return light.radiance * (wp.pi * sin2 * cos_surface)
