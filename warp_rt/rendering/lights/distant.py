"""DistantLight: light travelling along local -Z, so the direction to it is ``normalize(axis_z)``.

``radiance`` is the irradiance E on a surface facing it.  For ``angle`` (angular diameter,
radians) > 0 the source is a cone of half-angle angle/2 whose radiance is
E / (pi sin^2(angle/2)) (UsdLux's sizeFactor), so a facing surface receives exactly E, and a
ray escaping inside the cone meets it at DISTANT_DISTANCE.  At angle 0 it is a delta light.
"""

from __future__ import annotations

import warp as wp

from ..device.types import LightData
from ...core.scene import Light, LightKind
from .common import DISTANT_DISTANCE, hit_radiance, in_cone, LightHit, LightSample, null_sample, sample_cone, TWO_PI

KIND = LightKind.DISTANT


def is_delta(light: Light) -> bool:
    """Host: a delta light at angle 0."""
    return light.angle <= 0.0


@wp.func
def delta(light: LightData) -> bool:
    return light.angle <= 0.0


@wp.func
def distant_one_minus_cos(light: LightData) -> float:
    """1 - cos(angle / 2) of a DISTANT light's cone, half-angle clamped to pi (= 2 sin^2(angle / 4))."""
    half = wp.min(0.5 * light.angle, wp.pi)
    s = wp.sin(0.5 * half)
    return 2.0 * s * s


@wp.func
def distant_disc_radiance(light: LightData) -> wp.vec3:
    """Radiance of a DISTANT light's disc from its facing irradiance E (light.radiance).

    UsdLux's sizeFactor: E = L * pi sin^2(theta) for a half-angle theta <= pi/2 (the
    cosine-weighted solid angle of the cone), (2 - sin^2 theta) pi beyond.
    """
    half = wp.min(0.5 * light.angle, wp.pi)
    s2 = wp.sin(half) * wp.sin(half)
    factor = wp.where(half <= 0.5 * wp.pi, wp.pi * s2, (2.0 - s2) * wp.pi)
    return light.radiance / factor


@wp.func
def sample_li(light: LightData, p: wp.vec3, u1: float, u2: float) -> LightSample:
    """A delta sample along axis_z at angle 0, else uniform in the cone."""
    w = wp.normalize(light.axis_z)
    s = null_sample(p)
    s.dist = DISTANT_DISTANCE
    if light.angle <= 0.0:
        s.wi = w
        s.li = light.radiance
    else:
        omc = distant_one_minus_cos(light)
        solid_angle = TWO_PI * omc
        s.wi = wp.normalize(sample_cone(w, omc, u1, u2))
        s.li = distant_disc_radiance(light)
        s.pdf = 1.0 / solid_angle
    s.p_light = p + s.wi * s.dist
    return s


@wp.func
def pdf_li(light: LightData, p: wp.vec3, wi: wp.vec3) -> float:
    """1 / solid angle inside the cone, 0 outside and at angle 0."""
    if light.angle <= 0.0:
        return 0.0
    omc = distant_one_minus_cos(light)
    if in_cone(wi, wp.normalize(light.axis_z), omc):
        return 1.0 / (TWO_PI * omc)
    return 0.0


@wp.func
def intersect(light: LightData, o: wp.vec3, d: wp.vec3, t_max: float) -> LightHit:
    """Hit at DISTANT_DISTANCE by an escaping ray (t_max >= DISTANT_DISTANCE) inside the cone, else the miss."""
    t = -1.0
    if light.angle > 0.0 and t_max >= DISTANT_DISTANCE:
        if in_cone(d, wp.normalize(light.axis_z), distant_one_minus_cos(light)):
            t = DISTANT_DISTANCE
    return hit_radiance(t, t_max, distant_disc_radiance(light))


@wp.func
def irradiance(light: LightData, p: wp.vec3, n: wp.vec3) -> wp.vec3:
    """Exact unshadowed irradiance E cos (the cone's extent ignored)."""
    return light.radiance * wp.max(wp.dot(n, wp.normalize(light.axis_z)), 0.0)
