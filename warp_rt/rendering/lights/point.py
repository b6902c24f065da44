"""SphereLight with ``treatAsPoint`` (or radius 0): a point of radiant intensity I [W/sr], a delta light.

``LightData.radiance`` holds I; the contribution at distance d is I / d^2.  No ray can hit it.
"""

from __future__ import annotations

import warp as wp

from ..device.types import LightData
from ...core.scene import Light, LightKind
from .common import far_field_irradiance, LightSample, MIN_DISTANCE_SQUARED, never_hit, no_pdf_li, sample_toward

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
    s, d2 = sample_toward(p, light.position)
    if d2 <= MIN_DISTANCE_SQUARED:
        return s
    s.li = light.radiance / d2
    return s


pdf_li = no_pdf_li  # 0: no ray hits it, so it has no solid-angle pdf
intersect = never_hit  # the miss


@wp.func
def irradiance(light: LightData, p: wp.vec3, n: wp.vec3) -> wp.vec3:
    """Exact unshadowed irradiance I cos / d^2."""
    return far_field_irradiance(light.radiance, light.position - p, n)
