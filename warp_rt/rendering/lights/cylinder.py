"""CylinderLight: radius in the local YZ plane, ``length`` along local X, centred; emits radiance L outward.

Only the side emits (no caps); any affine frame is handled exactly.  Sampling: uniform in
(x, phi) on the side, reported through the first surface along the ray.
"""

from __future__ import annotations

import warp as wp

from ..device.types import LightData
from ...core.scene import Light, LightKind
from .common import (
    capped_far_field,
    hit_radiance,
    LightHit,
    LightSample,
    MIN_DISTANCE_SQUARED,
    null_sample,
    RIM_SLACK,
    scaled_length,
    sample_toward,
    TWO_PI,
)

KIND = LightKind.CYLINDER


def is_delta(light: Light) -> bool:
    """Host: a cylinder has an area."""
    return False


def local_half_extent(light: Light) -> tuple[float, float, float]:
    """Host: half sizes of the local box around the emitting surface (for the lights' BVH, hits.py)."""
    r = light.radius
    return (0.5 * light.length, r, r)


@wp.func
def delta(light: LightData) -> bool:
    return False


@wp.func
def cylinder_frame_inverse(light: LightData) -> wp.mat33:
    """World-to-local linear map of a CYLINDER light's frame."""
    return wp.inverse(wp.matrix_from_cols(light.axis_x, light.axis_y, light.axis_z))


@wp.func
def cylinder_point_pdf_area(light: LightData, y: float, z: float) -> float:
    """Area pdf [1/area] of the cylinder sampler at the side point with local (y, z) = r (cos phi, sin phi).

    The sampler is uniform in (x, phi); its area pdf is 1 / (2 pi * length * r * |axis_x x t|)
    with t = d(unit circle)/d(phi) mapped to world (exactly 1 / area for a uniform scale).
    """
    r = light.radius
    t = (light.axis_z * y - light.axis_y * z) / r
    jac = TWO_PI * light.length * r * wp.length(wp.cross(light.axis_x, t))
    if jac <= 0.0:
        return 0.0
    return 1.0 / jac


@wp.func
def cylinder_outward_normal(light: LightData, y: float, z: float) -> wp.vec3:
    """Unit outward world normal of the cylinder side at local (y, z) on the circle."""
    t = light.axis_z * y - light.axis_y * z
    n = wp.normalize(wp.cross(light.axis_x, t))
    if wp.dot(n, light.axis_y * y + light.axis_z * z) < 0.0:
        n = -n
    return n


@wp.func
def cylinder_roots(light: LightData, o: wp.vec3, d: wp.vec3) -> wp.vec3:
    """Ray vs the infinite cylinder of a CYLINDER light: (t_near, t_far, 1 if real roots else 0)."""
    m_inv = cylinder_frame_inverse(light)
    ol = m_inv * (o - light.position)
    dl = m_inv * d
    a = dl[1] * dl[1] + dl[2] * dl[2]
    b = ol[1] * dl[1] + ol[2] * dl[2]
    c = ol[1] * ol[1] + ol[2] * ol[2] - light.radius * light.radius
    if a <= 0.0:
        return wp.vec3(0.0, 0.0, 0.0)
    # discriminant as a * |o_perp x d_perp|-free form: r^2 a - (o_y d_z - o_z d_y)^2
    cr = ol[1] * dl[2] - ol[2] * dl[1]
    disc = light.radius * light.radius * a - cr * cr
    if disc < 0.0:
        return wp.vec3(0.0, 0.0, 0.0)
    sq = wp.sqrt(disc)
    q = -b - sq
    if b < 0.0:
        q = -b + sq
    t0 = q / a
    t1 = t0
    if q != 0.0:
        t1 = c / q
    return wp.vec3(wp.min(t0, t1), wp.max(t0, t1), 1.0)


@wp.func
def cylinder_local(light: LightData, q: wp.vec3) -> wp.vec3:
    """Local coordinates of the world point q in a CYLINDER light's frame."""
    return cylinder_frame_inverse(light) * (q - light.position)


@wp.func
def cylinder_within_length(light: LightData, xl: float) -> bool:
    return wp.abs(xl) <= 0.5 * light.length * (1.0 + RIM_SLACK)


@wp.func
def cylinder_hit_pdf(light: LightData, o: wp.vec3, d: wp.vec3, t: float) -> float:
    """Solid-angle pdf contributed by the side point at ray parameter t (0 when off the side)."""
    if t <= 0.0:
        return 0.0
    q = o + d * t
    loc = cylinder_local(light, q)
    if not cylinder_within_length(light, loc[0]):
        return 0.0
    n = cylinder_outward_normal(light, loc[1], loc[2])
    cos_l = wp.abs(wp.dot(n, d))
    if cos_l <= 0.0:
        return 0.0
    return cylinder_point_pdf_area(light, loc[1], loc[2]) * t * t / cos_l


@wp.func
def cylinder_first_front_hit(light: LightData, o: wp.vec3, d: wp.vec3) -> float:
    """Ray parameter of the visible emitting side, or -1.

    The side is visible where the ray enters the (infinite) cylinder at t_near > 0
    within the length; a ray whose first side hit is from inside sees the black
    inner wall (one-sided emission), reported as -1.
    """
    roots = cylinder_roots(light, o, d)
    if roots[2] == 0.0 or roots[0] <= 0.0:
        return -1.0
    loc = cylinder_local(light, o + d * roots[0])
    if not cylinder_within_length(light, loc[0]):
        return -1.0
    return roots[0]


@wp.func
def sample_li(light: LightData, p: wp.vec3, u1: float, u2: float) -> LightSample:
    """Uniform in (x, phi) on the side, reported through the first surface along the ray.

    The sampled direction may also pass through a second side point; the pdf of the
    direction is the sum over both (so it integrates to 1), and the radiance and
    ``p_light`` are those of the nearer, visible point.  Directions whose first side hit
    is the black inner wall give a null sample.
    """
    if light.radius <= 0.0 or light.length <= 0.0:
        return null_sample(p)
    phi = TWO_PI * u2
    y = light.radius * wp.cos(phi)
    z = light.radius * wp.sin(phi)
    q = light.position + light.axis_x * ((u1 - 0.5) * light.length) + light.axis_y * y + light.axis_z * z
    s, d2 = sample_toward(p, q)
    if d2 <= MIN_DISTANCE_SQUARED:
        return s
    wi = s.wi
    t_front = cylinder_first_front_hit(light, p, wi)
    if t_front <= 0.0:
        return s
    roots = cylinder_roots(light, p, wi)
    s.pdf = cylinder_hit_pdf(light, p, wi, roots[0]) + cylinder_hit_pdf(light, p, wi, roots[1])
    if s.pdf <= 0.0:
        s.pdf = 0.0
        return s
    s.dist = t_front
    s.p_light = p + wi * t_front
    loc = cylinder_local(light, s.p_light)
    s.n_light = cylinder_outward_normal(light, loc[1], loc[2])
    s.li = light.radiance
    return s


@wp.func
def pdf_li(light: LightData, p: wp.vec3, wi: wp.vec3) -> float:
    """Solid-angle pdf [1/sr] of sample_li for wi: the sum over both side points the ray crosses."""
    if light.radius <= 0.0 or light.length <= 0.0:
        return 0.0
    if cylinder_first_front_hit(light, p, wi) <= 0.0:
        return 0.0
    roots = cylinder_roots(light, p, wi)
    return cylinder_hit_pdf(light, p, wi, roots[0]) + cylinder_hit_pdf(light, p, wi, roots[1])


@wp.func
def intersect(light: LightData, o: wp.vec3, d: wp.vec3, t_max: float) -> LightHit:
    """(t, L) of the visible outer side along o + t d, else the miss."""
    t = -1.0
    if light.radius > 0.0 and light.length > 0.0:
        t = cylinder_first_front_hit(light, o, d)
    return hit_radiance(t, t_max, light.radiance)


@wp.func
def irradiance(light: LightData, p: wp.vec3, n: wp.vec3) -> wp.vec3:
    """Far-field unshadowed irradiance: intensity L * 2 r length sin(axis angle) as a point (a preview,
    capped at pi L: common.capped_far_field)."""
    to_light = light.position - p
    d2 = wp.max(wp.dot(to_light, to_light), 1.0e-20)
    wl = to_light / wp.sqrt(d2)
    c = wp.dot(wp.normalize(light.axis_x), wl)
    sin_axis = wp.sqrt(wp.max(1.0 - c * c, 0.0))
    proj = (2.0 * light.radius * scaled_length(light.axis_y)) * (light.length * scaled_length(light.axis_x))
    return capped_far_field(light.radiance, proj, d2, sin_axis * wp.max(wp.dot(n, wl), 0.0))
