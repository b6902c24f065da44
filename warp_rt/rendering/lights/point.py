"""SphereLight with ``treatAsPoint`` (or radius 0): a point of radiant intensity I [W/sr], a delta light.

``LightData.radiance`` holds I; the contribution at distance d is I / d^2.  No ray can hit it.
"""

from __future__ import annotations

import warp as wp

from ..device.types import LightData
from ...core.scene import Light, LightKind
from .common import far_field_irradiance, light_miss, LightHit, LightSample, MIN_DISTANCE_SQUARED, null_sample

KIND = LightKind.POINT


def is_delta(light: Light) -> bool:
    """Host: always a delta light."""
    return True


@wp.func
def delta(light: LightData) -> bool:
    return True


@wp.func
def sample_li(light: LightData, p: wp.vec3, u1: float, u2: float) -> LightSample:
    """The delta sample toward the point: li = I / d^2, pdf 0."""
    to = light.position - p
    d2 = wp.dot(to, to)
    if d2 <= MIN_DISTANCE_SQUARED:
        return null_sample(p)
    s = null_sample(p)
    s.dist = wp.sqrt(d2)
    s.wi = to / s.dist
    s.li = light.radiance / d2
    s.p_light = light.position
    return s


@wp.func
def pdf_li(light: LightData, p: wp.vec3, wi: wp.vec3) -> float:
    """0: a delta light has no solid-angle pdf."""
    return 0.0


@wp.func
def intersect(light: LightData, o: wp.vec3, d: wp.vec3, t_max: float) -> LightHit:
    """Never hit: the miss."""
    return light_miss(t_max)


@wp.func
def irradiance(light: LightData, p: wp.vec3, n: wp.vec3) -> wp.vec3:
    """Exact unshadowed irradiance I cos / d^2."""
    return far_field_irradiance(light.radiance, light.position - p, n)
