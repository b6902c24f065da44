"""DiskLight: a disk of ``radius`` in the local XY plane, emitting radiance L toward local -Z only.

Sampling: Shirley & Chiu's concentric map, uniform in area.
"""

from __future__ import annotations

import warp as wp

from ..device.sampling import concentric_disk
from ..device.types import LightData
from ...core.scene import Light, LightKind
from .common import (
    area_to_solid_angle,
    hit_radiance,
    LightHit,
    LightSample,
    null_sample,
    planar_irradiance,
    plane_front_normal,
    plane_hit_local,
    plane_pdf,
    plane_scale,
    RIM_SLACK,
)

KIND = LightKind.DISK


def is_delta(light: Light) -> bool:
    """Host: a disk has an area."""
    return False


def local_half_extent(light: Light) -> tuple[float, float, float]:
    """Host: half sizes of the local box around the emitting surface (for the lights' BVH, hits.py)."""
    r = light.radius
    return (r, r, 0.0)


@wp.func
def delta(light: LightData) -> bool:
    return False


@wp.func
def disk_area(light: LightData) -> float:
    """World area of the (possibly affinely mapped) disk."""
    return plane_scale(light) * wp.pi * light.radius * light.radius


@wp.func
def disk_hit(light: LightData, o: wp.vec3, d: wp.vec3) -> float:
    """Ray parameter of the hit of the emitting face, or -1 (miss, back face, degenerate light)."""
    if disk_area(light) <= 0.0:
        return -1.0
    h = plane_hit_local(light, o, d)
    r = light.radius * (1.0 + RIM_SLACK)
    if h[0] <= 0.0 or h[1] * h[1] + h[2] * h[2] > r * r:
        return -1.0
    return h[0]


@wp.func
def sample_li(light: LightData, p: wp.vec3, u1: float, u2: float) -> LightSample:
    n = plane_front_normal(light)
    if wp.dot(n, p - light.position) <= 0.0:
        return null_sample(p)
    area = disk_area(light)
    if area <= 0.0:
        return null_sample(p)
    xy = concentric_disk(u1, u2) * light.radius
    q = light.position + light.axis_x * xy[0] + light.axis_y * xy[1]
    return area_to_solid_angle(p, q, n, 1.0 / area, light.radiance, 0)


@wp.func
def pdf_li(light: LightData, p: wp.vec3, wi: wp.vec3) -> float:
    """Solid-angle pdf [1/sr] of sample_li for the unit direction wi (0 off the light or from behind)."""
    return plane_pdf(light, disk_area(light), p, wi, disk_hit(light, p, wi))


@wp.func
def intersect(light: LightData, o: wp.vec3, d: wp.vec3, t_max: float) -> LightHit:
    """(t, L) of the emitting face along o + t d, else the miss."""
    return hit_radiance(disk_hit(light, o, d), t_max, light.radiance)


@wp.func
def irradiance(light: LightData, p: wp.vec3, n: wp.vec3) -> wp.vec3:
    """Far-field unshadowed irradiance (common.planar_irradiance of this light's area)."""
    area = disk_area(light)
    return planar_irradiance(light, p, n, area)
