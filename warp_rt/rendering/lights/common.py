"""What every emitter kind shares: the LightSample struct, named tolerances and small sampling helpers.

Conventions (see ``device.types.LightData``, ``upload.emitters.light_rows``, ``scene.Light``):
a light's frame has ``position`` as its world origin and ``axis_x/y/z`` the world images of the
local axes, scale included.  A :class:`LightSample` with ``pdf == 0`` is a delta sample:
``li`` already holds the delta's contribution (I / d^2 or E) and is used without dividing by a
pdf.  A sample that contributes nothing (a one-sided light seen from behind, a degenerate
light) has ``li == 0`` and ``pdf == 0``, which the delta rule also turns into zero.

Shadow rays: a sample's ``p_light`` lies on the light; trace the shadow ray to ``dist`` times
(1 - a small relative margin), since emissive triangles are scene geometry that the ray would
otherwise hit.
"""

from __future__ import annotations

import warp as wp

from ..device.constants import T_INFINITY
from ..device.types import LightData


#: Distance reported for samples of a DistantLight (and the t of hitting one): farther
#: than any scene extent, like ``constants.T_INFINITY``.
DISTANT_DISTANCE = wp.constant(T_INFINITY)

#: Squared distance [scene units^2] below which a shading point is taken to lie on a
#: light's sampled point (direction undefined): the sample contributes nothing.
MIN_DISTANCE_SQUARED = wp.constant(1.0e-24)

#: Relative slack of inside-tests (rect/disk edges, cone rims, cylinder ends) in the
#: pdf functions, so a sampled direction rounded just past the rim still gets its pdf;
#: it changes the integral of the pdf by ~1e-5, far below Monte Carlo noise.
RIM_SLACK = wp.constant(1.0e-5)

TWO_PI = wp.constant(6.283185307179586)
FOUR_PI = wp.constant(12.566370614359172)


@wp.struct
class LightSample:
    """One sampled direction toward a light.

    Attributes:
        wi: unit direction from the shading point toward the light.
        dist: distance to ``p_light`` [scene units]; ``DISTANT_DISTANCE`` for distant lights.
        li: radiance arriving along ``wi`` (RGB), not divided by the pdf; for a delta
            sample (pdf 0) the contribution I / d^2 or E instead.
        pdf: solid-angle pdf of ``wi`` [1/sr]; 0 marks a delta sample (or a null one, li = 0).
        p_light: the sampled point on the light (for the shadow ray).
        n_light: unit normal at ``p_light`` on the side facing the shading point; zero for
            point and distant lights.
    """

    wi: wp.vec3
    dist: float
    li: wp.vec3
    pdf: float
    p_light: wp.vec3
    n_light: wp.vec3


# ---------------------------------------------------------------------------
# Small helpers
# ---------------------------------------------------------------------------


@wp.func
def null_sample(p: wp.vec3) -> LightSample:
    """A sample that contributes nothing (li = 0, pdf = 0)."""
    s = LightSample()
    s.wi = wp.vec3(0.0, 0.0, 1.0)
    s.dist = 0.0
    s.li = wp.vec3(0.0, 0.0, 0.0)
    s.pdf = 0.0
    s.p_light = p
    s.n_light = wp.vec3(0.0, 0.0, 0.0)
    return s


@wp.func
def orthonormal_tangent(n: wp.vec3) -> wp.vec3:
    """A unit vector perpendicular to the unit vector n (Duff et al. 2017)."""
    sgn = 1.0
    if n[2] < 0.0:
        sgn = -1.0
    a = -1.0 / (sgn + n[2])
    b = n[0] * n[1] * a
    return wp.vec3(1.0 + sgn * n[0] * n[0] * a, sgn * b, -sgn * n[0])


@wp.func
def sample_cone(axis: wp.vec3, one_minus_cos_max: float, u1: float, u2: float) -> wp.vec3:
    """Uniform direction in the cone about the unit ``axis`` with 1 - cos(half-angle) given.

    Written in 1 - cos so that narrow cones keep their float32 precision.
    """
    omc = u1 * one_minus_cos_max
    cos_t = 1.0 - omc
    sin_t = wp.sqrt(wp.max(omc * (2.0 - omc), 0.0))
    phi = TWO_PI * u2
    t = orthonormal_tangent(axis)
    b = wp.cross(axis, t)
    return t * (sin_t * wp.cos(phi)) + b * (sin_t * wp.sin(phi)) + axis * cos_t


@wp.func
def one_minus_cos_between(a: wp.vec3, b: wp.vec3) -> float:
    """1 - cos(angle) between unit vectors, exact for small angles (|a - b|^2 / 2)."""
    d = a - b
    return 0.5 * wp.dot(d, d)


@wp.func
def in_cone(wi: wp.vec3, axis: wp.vec3, one_minus_cos_max: float) -> bool:
    return one_minus_cos_between(wi, axis) <= one_minus_cos_max * (1.0 + RIM_SLACK)


@wp.func
def sample_toward(p: wp.vec3, q: wp.vec3):
    """(s, d2): the null sample (li = 0, pdf = 0) from ``p`` towards the light point ``q``, carrying wi, dist and
    p_light = q, and the squared distance d2; q within ``MIN_DISTANCE`` of p: the plain ``null_sample(p)``
    (callers return it when ``d2 <= MIN_DISTANCE_SQUARED``)."""
    to = q - p
    d2 = wp.dot(to, to)
    s = null_sample(p)
    if d2 > MIN_DISTANCE_SQUARED:
        s.dist = wp.sqrt(d2)
        s.wi = to / s.dist
        s.p_light = q
    return s, d2


@wp.func
def area_to_solid_angle(
    p: wp.vec3, q: wp.vec3, n_front: wp.vec3, pdf_area: float, radiance: wp.vec3, two_sided: int
) -> LightSample:
    """A sample at the point q of an emitting surface with unit normal n_front (its emitting side).

    pdf_w = pdf_area * d^2 / |cos_light|.  A one-sided surface seen from behind gives a
    null sample (li = 0, pdf = 0) that still carries wi, dist and p_light.
    """
    s, d2 = sample_toward(p, q)
    if d2 <= MIN_DISTANCE_SQUARED:
        return s
    n = n_front
    cos_l = -wp.dot(n, s.wi)
    if cos_l < 0.0 and two_sided != 0:
        n = -n
        cos_l = -cos_l
    if cos_l <= 0.0:
        return s
    s.n_light = n
    s.li = radiance
    s.pdf = pdf_area * d2 / cos_l
    return s


# ---------------------------------------------------------------------------
# Planar lights (RECT, DISK): the emitting face
# ---------------------------------------------------------------------------


@wp.func
def scaled_length(v: wp.vec3) -> float:
    """|v| without overflowing its squares (a light scaled by 1e20 along an axis): inf only beyond float32."""
    m = wp.max(wp.max(wp.abs(v[0]), wp.abs(v[1])), wp.abs(v[2]))
    if m <= 0.0:
        return 0.0
    return m * wp.length(v / m)


@wp.func
def plane_unit_cross(light: LightData) -> wp.vec3:
    """cross(axis_x / |axis_x|, axis_y / |axis_y|) of a RECT/DISK: along its normal, of length the sine of
    the axes' angle (no overflow whatever the scale); zero for a degenerate frame."""
    la = scaled_length(light.axis_x)
    lb = scaled_length(light.axis_y)
    if la <= 0.0 or lb <= 0.0:
        return wp.vec3(0.0, 0.0, 0.0)
    return wp.cross(light.axis_x / la, light.axis_y / lb)


#: |axis_x x axis_y|^2 inside (PLANE_CROSS_MIN, PLANE_CROSS_MAX): the direct formulas hold (every light
#: of sane size, at the old cost); outside, the scaled ones (plane_unit_cross) avoid overflow and underflow.
PLANE_CROSS_MIN = wp.constant(1.0e-30)
PLANE_CROSS_MAX = wp.constant(1.0e30)


@wp.func
def plane_front_normal(light: LightData) -> wp.vec3:
    """Unit normal of a RECT/DISK on its emitting side (the side local -Z points to)."""
    c = wp.cross(light.axis_x, light.axis_y)
    c2 = wp.dot(c, c)
    if not (c2 > PLANE_CROSS_MIN and c2 < PLANE_CROSS_MAX):
        c = plane_unit_cross(light)
    n = -wp.normalize(c)
    if wp.dot(n, light.axis_z) > 0.0:
        n = -n
    return n


@wp.func
def plane_scale(light: LightData) -> float:
    """World area of the unit local square of a planar light, |axis_x x axis_y| (any affine frame;
    inf, never NaN, when it exceeds float32)."""
    c = wp.cross(light.axis_x, light.axis_y)
    c2 = wp.dot(c, c)
    if c2 > PLANE_CROSS_MIN and c2 < PLANE_CROSS_MAX:
        return wp.sqrt(c2)
    s = wp.length(plane_unit_cross(light))
    if s <= 0.0:
        return 0.0
    return (scaled_length(light.axis_x) * scaled_length(light.axis_y)) * s


@wp.func
def capped_far_field(radiance: wp.vec3, size: float, d2: float, cosines: float) -> wp.vec3:
    """``radiance * size * cosines / d2`` (a far-field preview: ``size`` the light's projected area at
    normal incidence, ``cosines`` its angular factors), capped at ``pi * radiance``: no emitter seen from
    one side delivers more (its projected solid angle is at most pi).  Finite for ``size`` = inf."""
    g = wp.min(size / d2, 1.0e30)
    return radiance * wp.min(g * cosines, wp.pi)


@wp.func
def planar_irradiance(light: LightData, p: wp.vec3, n: wp.vec3, area: float) -> wp.vec3:
    """Far-field unshadowed irradiance of a RECT/DISK of world ``area``: its radiant intensity
    L * area * cos(light) as a point at its centre (a preview, capped at pi L), lit side local -Z."""
    to_light = light.position - p
    d2 = wp.max(wp.dot(to_light, to_light), 1.0e-20)
    wl = to_light / wp.sqrt(d2)
    cos_light = wp.max(wp.dot(wp.normalize(light.axis_z), wl), 0.0)  # emits toward local -Z
    return capped_far_field(light.radiance, area, d2, cos_light * wp.max(wp.dot(n, wl), 0.0))


@wp.func
def plane_coords(ax: wp.vec3, ay: wp.vec3, q: wp.vec3) -> wp.vec2:
    """Local (x, y) of the in-plane offset q = x * ax + y * ay (ax, ay need not be orthogonal)."""
    g11 = wp.dot(ax, ax)
    g12 = wp.dot(ax, ay)
    g22 = wp.dot(ay, ay)
    r1 = wp.dot(q, ax)
    r2 = wp.dot(q, ay)
    inv_det = 1.0 / (g11 * g22 - g12 * g12)
    return wp.vec2((r1 * g22 - r2 * g12) * inv_det, (r2 * g11 - r1 * g12) * inv_det)


@wp.func
def plane_hit_local(light: LightData, o: wp.vec3, d: wp.vec3) -> wp.vec3:
    """(t, x, y): the ray's hit of a planar light's emitting plane and its local coordinates; t = -1 on a miss.

    A miss is a ray parallel to the plane, arriving at its back (non-emitting) side, or
    meeting it behind the origin.  The caller tests (x, y) against its outline.
    """
    n = plane_front_normal(light)
    denom = wp.dot(n, d)
    if denom >= 0.0:
        return wp.vec3(-1.0, 0.0, 0.0)  # parallel, or arriving at the back side
    t = wp.dot(n, light.position - o) / denom
    if t <= 0.0:
        return wp.vec3(-1.0, 0.0, 0.0)
    xy = plane_coords(light.axis_x, light.axis_y, o + d * t - light.position)
    return wp.vec3(t, xy[0], xy[1])


@wp.func
def plane_pdf(light: LightData, area: float, p: wp.vec3, wi: wp.vec3, t: float) -> float:
    """Solid-angle pdf of uniform area sampling of a planar light of world ``area``, hit at t along wi."""
    cos_l = -wp.dot(plane_front_normal(light), wi)
    if t <= 0.0 or cos_l <= 0.0 or area <= 0.0:
        return 0.0
    return t * t / (area * cos_l)


@wp.struct
class LightHit:
    """What a ray meets on a light: its distance and the radiance it receives from there."""

    t: float  # ray parameter of the hit (t_max on a miss)
    le: wp.vec3  # emitted radiance toward the ray's origin (0 on a miss)


@wp.func
def light_miss(t_max: float) -> LightHit:
    """The miss: t = t_max, no radiance."""
    h = LightHit()
    h.t = t_max
    h.le = wp.vec3(0.0, 0.0, 0.0)
    return h


@wp.func
def no_pdf_li(light: LightData, p: wp.vec3, wi: wp.vec3) -> float:
    """``pdf_li`` of a light no ray can hit (point, line): 0, it has no solid-angle pdf."""
    return 0.0


@wp.func
def never_hit(light: LightData, o: wp.vec3, d: wp.vec3, t_max: float) -> LightHit:
    """``intersect`` of a light no ray can hit (point, line): the miss."""
    return light_miss(t_max)


@wp.func
def hit_radiance(t: float, t_max: float, le: wp.vec3) -> LightHit:
    """(t, le) when 0 < t <= t_max, else the miss: what every ``intersect`` returns."""
    if t > 0.0 and t <= t_max:
        h = LightHit()
        h.t = t
        h.le = le
        return h
    return light_miss(t_max)


@wp.func
def far_field_irradiance(intensity: wp.vec3, to_light: wp.vec3, n: wp.vec3) -> wp.vec3:
    """E = I cos(surface) / d^2 for a source of radiant intensity I (RGB) at the offset to_light from p."""
    d2 = wp.max(wp.dot(to_light, to_light), 1.0e-20)
    wl = to_light / wp.sqrt(d2)
    return intensity * (wp.max(wp.dot(n, wl), 0.0) / d2)
