"""RectLight: width along local X, height along Y, centred, emitting radiance L toward local -Z only.

Seen from the other side it is black.  Sampling: spherical-rectangle sampling (Urena et al.
2013) where the light subtends [1e-3, 6.22] sr and is unsheared, else uniform area.
``texture:file`` multiplies the emitted radiance (``texture_factor``; applied by the
dispatch when ``Features.textures``); the pdf stays the untextured one.
"""

from __future__ import annotations

import warp as wp

from ..materials.device.textures import sample_texture
from ..device.types import WRAP_CLAMP, LightData, SceneData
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
    TWO_PI,
)

KIND = LightKind.RECT

#: Spherical-rectangle sampling (Urena et al. 2013) is used for RECT lights whose solid
#: angle lies in [MIN, MAX] sr.  Below MIN, float32 cancellation in the warp's angle sums
#: (each ~pi/2, summing to ~2 pi) costs more than the method gains over area sampling,
#: whose solid-angle pdf is nearly uniform for a small, far light; pbrt-v4 uses 3e-4 in
#: float32 too (MinSphericalSampleArea), we keep a 3x margin.  Above MAX (the point
#: almost on the light's plane) the warp degrades as well (pbrt-v4's 6.22).
MIN_SPHERICAL_RECT_SOLID_ANGLE = wp.constant(1.0e-3)
MAX_SPHERICAL_RECT_SOLID_ANGLE = wp.constant(6.22)

#: |cos| of the angle between a RECT's axis_x and axis_y above which the frame is
#: sheared (a parallelogram), so spherical-rectangle sampling does not apply.
RECT_SHEAR_COS = wp.constant(1.0e-4)

#: pbrt-v4's clamp of the spherical-rectangle cosine (OneMinusEpsilon) and of h_v^2,
#: which keep sqrt(1 - c^2) away from zero (NaN) at the rectangle's corners.
SPH_RECT_CU_CLAMP = wp.constant(0.99999994)
SPH_RECT_HV2_MAX = wp.constant(0.999999)


def is_delta(light: Light) -> bool:
    """Host: a rectangle has an area."""
    return False


def local_half_extent(light: Light) -> tuple[float, float, float]:
    """Host: half sizes of the local box around the emitting surface (for the lights' BVH, hits.py)."""
    return (0.5 * light.width, 0.5 * light.height, 0.0)


@wp.func
def delta(light: LightData) -> bool:
    return False


@wp.func
def rect_area(light: LightData) -> float:
    """World area of the (possibly sheared) rectangle."""
    return plane_scale(light) * light.width * light.height


@wp.func
def rect_hit(light: LightData, o: wp.vec3, d: wp.vec3) -> float:
    """Ray parameter of the hit of the emitting face, or -1 (miss, back face, degenerate light)."""
    if rect_area(light) <= 0.0:
        return -1.0
    h = plane_hit_local(light, o, d)
    slack = 1.0 + RIM_SLACK
    if h[0] <= 0.0 or wp.abs(h[1]) > 0.5 * light.width * slack or wp.abs(h[2]) > 0.5 * light.height * slack:
        return -1.0
    return h[0]


@wp.func
def triangle_solid_angle(a: wp.vec3, b: wp.vec3, c: wp.vec3) -> float:
    """Solid angle of the triangle (a, b, c) seen from the origin (Van Oosterom & Strackee 1983)."""
    la = wp.length(a)
    lb = wp.length(b)
    lc = wp.length(c)
    num = wp.abs(wp.dot(a, wp.cross(b, c)))
    den = la * lb * lc + wp.dot(a, b) * lc + wp.dot(a, c) * lb + wp.dot(b, c) * la
    return 2.0 * wp.atan2(num, den)


@wp.func
def rect_is_rectangle(light: LightData) -> bool:
    """True when axis_x and axis_y are orthogonal (no shear), so the light is a true rectangle."""
    c = wp.dot(wp.normalize(light.axis_x), wp.normalize(light.axis_y))
    return wp.abs(c) <= RECT_SHEAR_COS


@wp.func
def rect_solid_angle(light: LightData, p: wp.vec3) -> float:
    """Solid angle [sr] of a RECT light's parallelogram seen from p."""
    ex = light.axis_x * light.width
    ey = light.axis_y * light.height
    v00 = light.position - 0.5 * ex - 0.5 * ey - p
    v10 = v00 + ex
    v11 = v10 + ey
    v01 = v00 + ey
    return triangle_solid_angle(v00, v10, v11) + triangle_solid_angle(v00, v11, v01)


@wp.func
def rect_uses_spherical(light: LightData, solid_angle: float) -> bool:
    """The RECT sampling technique for a point where the light subtends ``solid_angle``."""
    if not rect_is_rectangle(light):
        return False
    return solid_angle >= MIN_SPHERICAL_RECT_SOLID_ANGLE and solid_angle <= MAX_SPHERICAL_RECT_SOLID_ANGLE


@wp.func
def angle_between(a: wp.vec3, b: wp.vec3) -> float:
    """Angle between unit vectors, accurate at 0 and pi (pbrt-v4 AngleBetween)."""
    if wp.dot(a, b) < 0.0:
        return wp.pi - 2.0 * wp.asin(wp.min(wp.length(a + b) * 0.5, 1.0))
    return 2.0 * wp.asin(wp.min(wp.length(b - a) * 0.5, 1.0))


@wp.func
def sample_spherical_rect(light: LightData, p: wp.vec3, u1: float, u2: float) -> wp.vec3:
    """A point of a RECT light, uniform in the solid angle it subtends from p.

    Urena, Fajardo & King, "An Area-Preserving Parametrization for Spherical
    Rectangles" (EGSR 2013), as written in pbrt-v4 ``SampleSphericalRectangle``.
    Requires orthogonal axis_x, axis_y (see rect_is_rectangle).
    """
    ex = light.axis_x * light.width
    ey = light.axis_y * light.height
    exl = wp.length(ex)
    eyl = wp.length(ey)
    rx = ex / exl
    ry = ey / eyl
    rz = wp.cross(rx, ry)
    s = light.position - 0.5 * ex - 0.5 * ey
    dl = s - p
    x0 = wp.dot(dl, rx)
    y0 = wp.dot(dl, ry)
    z0 = wp.dot(dl, rz)
    if z0 > 0.0:  # make local z point away from the rectangle
        rz = -rz
        z0 = -z0
    x1 = x0 + exl
    y1 = y0 + eyl
    v00 = wp.vec3(x0, y0, z0)
    v01 = wp.vec3(x0, y1, z0)
    v10 = wp.vec3(x1, y0, z0)
    v11 = wp.vec3(x1, y1, z0)
    n0 = wp.normalize(wp.cross(v00, v10))
    n1 = wp.normalize(wp.cross(v10, v11))
    n2 = wp.normalize(wp.cross(v11, v01))
    n3 = wp.normalize(wp.cross(v01, v00))
    g0 = angle_between(-n0, n1)
    g1 = angle_between(-n1, n2)
    g2 = angle_between(-n2, n3)
    g3 = angle_between(-n3, n0)
    b0 = n0[2]
    b1 = n2[2]
    au = u1 * (g0 + g1 - TWO_PI) + (u1 - 1.0) * (g2 + g3)
    fu = (wp.cos(au) * b0 - b1) / wp.sin(au)
    cu = 1.0 / wp.sqrt(fu * fu + b0 * b0)
    if fu < 0.0:
        cu = -cu
    cu = wp.clamp(cu, -SPH_RECT_CU_CLAMP, SPH_RECT_CU_CLAMP)
    xu = -(cu * z0) / wp.sqrt(wp.max(1.0 - cu * cu, 0.0))
    xu = wp.clamp(xu, x0, x1)
    dd = wp.sqrt(xu * xu + z0 * z0)
    h0 = y0 / wp.sqrt(dd * dd + y0 * y0)
    h1 = y1 / wp.sqrt(dd * dd + y1 * y1)
    hv = h0 + u2 * (h1 - h0)
    hv2 = hv * hv
    yv = y1
    if hv2 < SPH_RECT_HV2_MAX:
        yv = (hv * dd) / wp.sqrt(1.0 - hv2)
    yv = wp.clamp(yv, y0, y1)
    return p + rx * xu + ry * yv + rz * z0


@wp.func
def sample_li(light: LightData, p: wp.vec3, u1: float, u2: float) -> LightSample:
    """Spherical-rectangle sampling where it applies (rect_uses_spherical), else uniform area."""
    n = plane_front_normal(light)
    if wp.dot(n, p - light.position) <= 0.0:
        return null_sample(p)  # behind (or in) the emitting plane: black
    area = rect_area(light)
    if area <= 0.0:
        return null_sample(p)
    omega = rect_solid_angle(light, p)
    if rect_uses_spherical(light, omega):
        q = sample_spherical_rect(light, p, u1, u2)
        s = area_to_solid_angle(p, q, n, 1.0 / area, light.radiance, 0)
        if s.pdf > 0.0:
            s.pdf = 1.0 / omega
        return s
    q = light.position + light.axis_x * ((u1 - 0.5) * light.width) + light.axis_y * ((u2 - 0.5) * light.height)
    return area_to_solid_angle(p, q, n, 1.0 / area, light.radiance, 0)


@wp.func
def pdf_li(light: LightData, p: wp.vec3, wi: wp.vec3) -> float:
    """Solid-angle pdf [1/sr] of sample_li for the unit direction wi (0 off the light or from behind)."""
    t = rect_hit(light, p, wi)
    if t <= 0.0:
        return 0.0
    omega = rect_solid_angle(light, p)
    if rect_uses_spherical(light, omega):
        return 1.0 / omega
    return plane_pdf(light, rect_area(light), p, wi, t)


@wp.func
def intersect(light: LightData, o: wp.vec3, d: wp.vec3, t_max: float) -> LightHit:
    """(t, L) of the emitting face along o + t d (untextured: see texture_factor), else the miss."""
    return hit_radiance(rect_hit(light, o, d), t_max, light.radiance)


@wp.func
def irradiance(light: LightData, p: wp.vec3, n: wp.vec3) -> wp.vec3:
    """Far-field unshadowed irradiance (common.planar_irradiance of this light's area)."""
    area = rect_area(light)
    return planar_irradiance(light, p, n, area)


@wp.func
def rect_light_texture(scene: wp.ref[SceneData], light_index: int, u: float, v: float) -> wp.vec3:
    """Factor of a RectLight's texture at (u, v) in [0, 1]^2 (u along local +X, v along +Y); 1 without one.

    UsdLux RectLight: the image's first pixel (top-left) lies at (+X, +Y), its last at
    (-X, -Y) (as HdEmbree samples it).  The light's radiance is multiplied by this value.
    """
    tex = scene.light.lights[light_index].texture
    if tex < 0:
        return wp.vec3(1.0, 1.0, 1.0)
    t = sample_texture(scene, tex, 1.0 - u, v, 0.0, WRAP_CLAMP, WRAP_CLAMP)
    return wp.vec3(t[0], t[1], t[2])


@wp.func
def texture_factor(scene: wp.ref[SceneData], k: int, light: LightData, q: wp.vec3) -> wp.vec3:
    """rect_light_texture at the world point q on RectLight row k (1 without a texture).

    Light sampling and light hits apply it (through the dispatch) so that a RectLight's
    texture:file shapes its emission; the sampling pdf stays the untextured one (unbiased,
    not importance sampled by the image).
    """
    if light.texture < 0:
        return wp.vec3(1.0, 1.0, 1.0)
    rel = q - light.position
    ax2 = wp.dot(light.axis_x, light.axis_x)
    ay2 = wp.dot(light.axis_y, light.axis_y)
    if ax2 <= 0.0 or ay2 <= 0.0 or light.width <= 0.0 or light.height <= 0.0:
        return wp.vec3(1.0, 1.0, 1.0)
    u = wp.clamp(wp.dot(rel, light.axis_x) / ax2 / light.width + 0.5, 0.0, 1.0)
    v = wp.clamp(wp.dot(rel, light.axis_y) / ay2 / light.height + 0.5, 0.0, 1.0)
    return rect_light_texture(scene, k, u, v)
