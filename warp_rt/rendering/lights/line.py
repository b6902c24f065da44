"""CylinderLight with ``treatAsLine``: a line light, the segment of ``length`` along local X, centred.

UsdLux: "A hint that this light can be treated as a 'line' light (effectively, a zero-radius
cylinder) by renderers that benefit from non-area lighting."  A line has no area: no ray
hits it (no MIS, like a point light), but it has an extent, so its shadows are soft along
its length.  As for ``treatAsPoint`` (warp_rt.usd.lights), the line keeps the power of the
cylinder it replaces: ``LightData.radiance`` holds the radiant intensity per unit world
length seen broadside, I_l = 2 r L [W / (sr m)] (the far-field intensity of a cylinder of
radius r and radiance L per unit length is 2 r L sin(theta), theta the angle to its axis).
An element dx of the line at the offset r from the lit point p (unit surface normal n)
contributes

    dE = I_l sin(theta) cos(n, r) / |r|^2 dx.

Next-event estimation samples x uniformly on the segment (pdf 1 / length): a delta sample
(pdf 0) whose ``li`` is I_l sin(theta) length / |r|^2.  ``irradiance`` integrates dE in
closed form over the part of the segment above p's horizon (used by raycast, and the
known answer of tests/rendering/lights/test_lights_line.py).
"""

from __future__ import annotations

import warp as wp

from ..device.types import LightData
from ...core.scene import Light, LightKind
from .common import LightSample, MIN_DISTANCE_SQUARED, never_hit, no_pdf_li, null_sample, sample_toward

KIND = LightKind.LINE


def is_delta(light: Light) -> bool:
    """Host: no ray can hit a line (no MIS); its shadows are still soft (``has_extent``)."""
    return True


def has_extent(light: Light) -> bool:
    """Host: a line of positive length casts soft shadows (Features.soft_shadows)."""
    return light.length > 0.0


@wp.func
def delta(light: LightData) -> bool:
    return True


@wp.func
def sample_li(light: LightData, p: wp.vec3, u1: float, u2: float) -> LightSample:
    """A uniform point of the segment; delta sample, li = I_l sin(theta) length_world / d^2."""
    ax = light.axis_x * light.length  # the whole segment, world
    len_w = wp.length(ax)
    if len_w <= 0.0:
        return null_sample(p)
    q = light.position + ax * (u1 - 0.5)
    s, d2 = sample_toward(p, q)
    if d2 <= MIN_DISTANCE_SQUARED:
        return s
    sin_t = wp.length(wp.cross(s.wi, ax / len_w))
    s.li = light.radiance * (sin_t * len_w / d2)
    return s


pdf_li = no_pdf_li  # 0: no ray hits it, so it has no solid-angle pdf
intersect = never_hit  # the miss


@wp.func
def _line_antiderivative(a: float, b: float, h: float, s: float) -> float:
    """Antiderivative in s of (a + b s) / (s^2 + h^2)^2 (h > 0)."""
    q = s * s + h * h
    return a * (s / (2.0 * h * h * q) + wp.atan(s / h) / (2.0 * h * h * h)) - b / (2.0 * q)


@wp.func
def irradiance(light: LightData, p: wp.vec3, n: wp.vec3) -> wp.vec3:
    """Exact unshadowed irradiance at p (unit normal n): dE integrated over the segment above the horizon.

    With e the unit axis, w = (segment centre - p), s = x + w.e the abscissa from the foot
    of the perpendicular, h = |w x e| the distance to the line: sin(theta) = h / d,
    cos = (A + B s) / d with A = n.w - (w.e)(n.e), B = n.e, d^2 = s^2 + h^2, so
    E = I_l h * integral (A + B s) / (s^2 + h^2)^2 ds over the s where A + B s > 0.
    """
    ax = light.axis_x * light.length
    len_w = wp.length(ax)
    if len_w <= 0.0:
        return wp.vec3(0.0, 0.0, 0.0)
    e = ax / len_w
    w = light.position - p
    h = wp.length(wp.cross(w, e))
    if h <= 1.0e-12 * (len_w + wp.length(w)):
        return wp.vec3(0.0, 0.0, 0.0)  # on the line's extension: sin(theta) = 0 everywhere
    we = wp.dot(w, e)
    s0 = we - 0.5 * len_w
    s1 = we + 0.5 * len_w
    b = wp.dot(n, e)
    a = wp.dot(n, w) - we * b
    # clip [s0, s1] to the half-line a + b s > 0 (the segment's part above the horizon)
    if b > 0.0:
        s0 = wp.max(s0, -a / b)
    elif b < 0.0:
        s1 = wp.min(s1, -a / b)
    elif a <= 0.0:
        s1 = s0
    if s1 <= s0:
        return wp.vec3(0.0, 0.0, 0.0)
    integral = _line_antiderivative(a, b, h, s1) - _line_antiderivative(a, b, h, s0)
    return light.radiance * wp.max(h * integral, 0.0)
