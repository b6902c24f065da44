"""UsdLux ShapingAPI on the device: cone, softness, focus, focus tint and IES profiles.

The factor multiplies the radiance a light emits from any of its points along the unit
emission direction ``w`` (from the light toward the lit point), exactly as the UsdLux
schema documents it (usdLux/schema.usda, ShapingAPI):

* focus: ``f = |w . axis|^focus``, colour ``lerp(f, focusTint, 1)`` (focus < 0 ignored);
* cone: ``theta = acos(w . axis)``, zero beyond ``theta_c = coneAngle``; with
  ``theta_s = lerp(softness, theta_c, 0) = theta_c (1 - softness)`` the luminance is
  multiplied by ``1 - smoothstep(theta, theta_s, theta_c)`` (softness clamped to [0, 1]);
* IES: ``theta_light`` = angle from the axis, ``phi`` = azimuth from local +X toward +Y,
  ``theta_ies`` from ``shaping:ies:angleScale`` (``theta / s`` for s > 0,
  ``(theta - pi) / -s + pi`` for s < 0), bilinear in the candela table.

``axis`` is the light's primary axis, local -Z.  The schema does not fix the scale of an
IES table: here it is divided by its largest candela (the brightest direction keeps the
light's authored radiance), or with ``shaping:ies:normalize`` by the table's mean
intensity over the sphere (the light's total power is then that of the unshaped light).

Used by every integrator through ``Features.light_shaping`` (compiled only then):
the light sampler (next-event estimation), ``emitted.make_light_le`` (BSDF rays that
hit a light), whitted's own light loop and raycast's unshadowed irradiance (there ``w``
is taken from the light's origin, as for its far-field intensity).  The pdfs are
unchanged: shaping is not importance-sampled, so MIS stays consistent.
"""

from __future__ import annotations

import math

import numpy as np
import warp as wp

from ..device.types import SceneData, LightData
from ...core.scene import Light, LightShaping

DEG = wp.constant(57.29577951308232)


def shaping_row_values(shaping: LightShaping | None) -> dict:
    """Host: the LightData fields of one light's shaping (ies_first is set by ies_table)."""
    if shaping is None:
        return dict(shaping=0, cone_angle=math.pi, cone_softness=0.0, focus=0.0, focus_tint=(0.0, 0.0, 0.0),
                    ies_nv=0, ies_nh=0, ies_angle_scale=0.0)
    return dict(
        shaping=1,
        cone_angle=math.radians(min(max(float(shaping.cone_angle), 0.0), 180.0)),
        cone_softness=min(max(float(shaping.cone_softness), 0.0), 1.0),
        focus=max(float(shaping.focus), 0.0),
        focus_tint=tuple(float(c) for c in shaping.focus_tint),
        ies_nv=0 if shaping.ies_candela is None else len(shaping.ies_vertical),
        ies_nh=0 if shaping.ies_candela is None else len(shaping.ies_horizontal),
        ies_angle_scale=float(shaping.ies_angle_scale),
    )


def ies_table(lights: list[Light]) -> tuple[np.ndarray, list[int]]:
    """Host: the concatenated IES table of ``lights`` (float32) and each light's first entry (-1 none)."""
    parts: list[np.ndarray] = []
    firsts: list[int] = []
    size = 0
    for light in lights:
        s = light.shaping
        if s is None or s.ies_candela is None:
            firsts.append(-1)
            continue
        block = np.concatenate([s.ies_vertical, s.ies_horizontal, np.asarray(s.ies_candela).reshape(-1)])
        firsts.append(size)
        parts.append(block.astype(np.float32))
        size += len(block)
    table = np.concatenate(parts) if parts else np.zeros(1, np.float32)
    return table, firsts


@wp.func
def angle_index(table: wp.array(dtype=float), first: int, n: int, x: float) -> wp.vec2:
    """(i, t): x lies between entries i and i + 1 of the ascending run table[first:first+n], fraction t."""
    if n <= 1 or x <= table[first]:
        return wp.vec2(0.0, 0.0)
    if x >= table[first + n - 1]:
        return wp.vec2(float(n - 1), 0.0)
    lo = int(0)
    hi = n - 1
    while hi - lo > 1:  # binary search: table[first + lo] <= x < table[first + hi]
        mid = (lo + hi) // 2
        if table[first + mid] <= x:
            lo = mid
        else:
            hi = mid
    a = table[first + lo]
    b = table[first + hi]
    t = wp.where(b > a, (x - a) / (b - a), 0.0)
    return wp.vec2(float(lo), t)


@wp.func
def ies_lookup(scene: wp.ref[SceneData], light: LightData, theta_deg: float, phi_deg: float) -> float:
    """Bilinear candela (table units) at (theta, phi) [deg]; 0 outside the vertical range."""
    nv = light.ies_nv
    nh = light.ies_nh
    f0 = light.ies_first
    t = scene.light.ies_table
    if theta_deg < t[f0] or theta_deg > t[f0 + nv - 1]:
        return 0.0
    h0 = f0 + nv
    c0 = h0 + nh
    phi = phi_deg
    if nh > 1:
        last = t[h0 + nh - 1]
        if last <= 90.0 + 1.0e-3:  # quadrant symmetry
            phi = wp.mod(phi, 180.0)
            if phi > 90.0:
                phi = 180.0 - phi
        elif last <= 180.0 + 1.0e-3:  # bilateral symmetry about the 0-180 plane
            if phi > 180.0:
                phi = 360.0 - phi
    iv = angle_index(t, f0, nv, theta_deg)
    ih = angle_index(t, h0, nh, phi)
    v0 = int(iv[0])
    v1 = wp.min(v0 + 1, nv - 1)
    j0 = int(ih[0])
    j1 = wp.min(j0 + 1, nh - 1)
    a = t[c0 + j0 * nv + v0] * (1.0 - iv[1]) + t[c0 + j0 * nv + v1] * iv[1]
    b = t[c0 + j1 * nv + v0] * (1.0 - iv[1]) + t[c0 + j1 * nv + v1] * iv[1]
    return a * (1.0 - ih[1]) + b * ih[1]


@wp.func
def shaping_factor(scene: wp.ref[SceneData], light: LightData, w: wp.vec3) -> wp.vec3:
    """RGB factor on the radiance ``light`` emits along the unit direction w (light -> lit point)."""
    one = wp.vec3(1.0, 1.0, 1.0)
    if light.shaping == 0:
        return one
    z = wp.normalize(light.axis_z)
    c = wp.clamp(-wp.dot(z, w), -1.0, 1.0)  # cosine to the primary axis (local -Z)
    theta = wp.acos(c)
    f = one
    if light.focus > 0.0:
        ff = wp.pow(wp.abs(c), light.focus)
        f = light.focus_tint + (one - light.focus_tint) * ff
    cutoff = light.cone_angle
    if theta > cutoff:
        return wp.vec3(0.0, 0.0, 0.0)
    start = cutoff * (1.0 - light.cone_softness)
    if start < cutoff and theta > start:
        x = (theta - start) / (cutoff - start)
        f = f * (1.0 - x * x * (3.0 - 2.0 * x))
    if light.ies_first >= 0:
        x_axis = wp.normalize(light.axis_x)
        y_axis = wp.cross(z, x_axis)
        phi = wp.atan2(wp.dot(w, y_axis), wp.dot(w, x_axis)) * DEG
        if phi < 0.0:
            phi = phi + 360.0
        th = theta
        s = light.ies_angle_scale
        if s > 0.0:
            th = theta / s
        elif s < 0.0:
            th = (theta - wp.pi) / (-s) + wp.pi
        f = f * ies_lookup(scene, light, th * DEG, phi)
    return f
