"""DomeLight environment on the device: radiance lookup, importance sampling by luminance, pdf.

Orientation (UsdLux DomeLight, which adopts OpenEXR's latitude-longitude convention; the
same mapping as HdEmbree): in the dome's frame +Y is the pole; latitude 0, longitude 0
is +Z and longitude +pi/2 is +X.  The image's left edge is longitude +pi, its right edge
-pi, its top row latitude +pi/2:

    u = 0.5 - atan2(x, z) / (2 pi)        (0 at the left edge)
    v = acos(y) / pi                      (0 at the top row)

The dome's frame is the DomeLight's world transform with scale and shear removed (the
nearest rotation), so solid angles are preserved.  A Z-up stage authors the rotation
itself (e.g. ``rotateX 90``); DomeLight_1 ``poleAxis`` is applied by the importer.

Sampling: a piecewise-constant density over the texels of the base level,
proportional to luminance times sin(theta) (marginal CDF over rows, one conditional
CDF per row; see ``texture_atlas.env_distribution``), mapped to directions with the
Jacobian 2 pi^2 sin(theta).  Without a texture the sphere is sampled uniformly.
DomeLights without a texture add a constant (``env_const``) everywhere; the density
covers the textured one only (with both, sampling alone would miss the constant where
the map is black: combine it with BSDF sampling by MIS).
"""

from __future__ import annotations

import warp as wp

from ..materials.device.textures import sample_texture
from ..device.types import WRAP_CLAMP, WRAP_REPEAT, SceneData
from . import rect

_INV_4PI = wp.constant(0.25 / 3.141592653589793)
_TWO_PI_SQ = wp.constant(2.0 * 3.141592653589793 * 3.141592653589793)
#: Largest float below 1, for turning [0, 1] random numbers into [0, 1) CDF queries.
_ONE_MINUS_EPS = wp.constant(0.99999994)


@wp.struct
class EnvSample:
    """A direction drawn from the environment: unit world direction, its radiance, solid-angle pdf."""

    d: wp.vec3
    radiance: wp.vec3
    pdf: float


@wp.func
def latlong_uv(dl: wp.vec3) -> wp.vec2:
    """(u, v) of a unit direction in the dome's frame; v = 0 is the top row (the +Y pole)."""
    y = wp.clamp(dl[1], -1.0, 1.0)
    v = wp.acos(y) / wp.pi
    u = 0.5 - wp.atan2(dl[0], dl[2]) / (2.0 * wp.pi)
    u = u - wp.floor(u)
    return wp.vec2(u, v)


@wp.func
def latlong_dir(u: float, v: float) -> wp.vec3:
    """Unit direction in the dome's frame of image position (u, v) (inverse of latlong_uv)."""
    theta = wp.pi * v
    phi = 2.0 * wp.pi * (0.5 - u)
    st = wp.sin(theta)
    return wp.vec3(st * wp.sin(phi), wp.cos(theta), st * wp.cos(phi))


@wp.func
def environment_radiance(scene: wp.ref[SceneData], d_world: wp.vec3) -> wp.vec3:
    """Radiance arriving from direction d_world (any length): constant domes plus colour * texture."""
    c = scene.env.env_const
    if scene.env.env_texture >= 0:
        dl = wp.normalize(scene.env.env_world_to_light * d_world)
        uv = latlong_uv(dl)
        texel = sample_texture(scene, scene.env.env_texture, uv[0], 1.0 - uv[1], 0.0, WRAP_REPEAT, WRAP_CLAMP)
        c = c + wp.cw_mul(scene.env.env_radiance, wp.vec3(texel[0], texel[1], texel[2]))
    return c


@wp.func
def _cdf_find(cdf: wp.array(dtype=float), offset: int, n: int, x: float) -> int:
    """Largest i in [0, n) with cdf[offset + i] <= x (cdf[offset .. offset + n] rises from 0 to 1)."""
    lo = int(0)
    hi = n - 1
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if cdf[offset + mid] <= x:
            lo = mid
        else:
            hi = mid - 1
    return lo


@wp.func
def _texel_pdf_uv(scene: wp.ref[SceneData], u: float, v: float) -> float:
    """Density over the unit (u, v) square of the sampling grid at (u, v)."""
    w = scene.env.env_width
    h = scene.env.env_height
    x = wp.clamp(int(u * float(w)), 0, w - 1)
    y = wp.clamp(int(v * float(h)), 0, h - 1)
    p_row = scene.env.env_marginal_cdf[y + 1] - scene.env.env_marginal_cdf[y]
    row = y * (w + 1)
    p_col = scene.env.env_conditional_cdf[row + x + 1] - scene.env.env_conditional_cdf[row + x]
    return p_row * p_col * float(w) * float(h)


@wp.func
def environment_pdf(scene: wp.ref[SceneData], d_world: wp.vec3) -> float:
    """Solid-angle density [1/sr] with which environment_sample draws direction d_world."""
    if scene.env.env_texture < 0 or scene.env.env_width == 0:
        return _INV_4PI
    dl = wp.normalize(scene.env.env_world_to_light * d_world)
    sin_theta = wp.sqrt(wp.max(1.0 - dl[1] * dl[1], 0.0))
    if sin_theta <= 0.0:
        return 0.0
    uv = latlong_uv(dl)
    return _texel_pdf_uv(scene, uv[0], uv[1]) / (_TWO_PI_SQ * sin_theta)


@wp.func
def environment_sample(scene: wp.ref[SceneData], u1: float, u2: float) -> EnvSample:
    """Draw a direction by the environment's luminance (uniformly without a texture)."""
    out = EnvSample()
    if scene.env.env_texture < 0 or scene.env.env_width == 0:
        z = 1.0 - 2.0 * u1
        r = wp.sqrt(wp.max(1.0 - z * z, 0.0))
        phi = 2.0 * wp.pi * u2
        out.d = wp.vec3(r * wp.cos(phi), r * wp.sin(phi), z)
        out.pdf = _INV_4PI
        out.radiance = environment_radiance(scene, out.d)
        return out
    w = scene.env.env_width
    h = scene.env.env_height
    xv = wp.min(u2, _ONE_MINUS_EPS)
    y = _cdf_find(scene.env.env_marginal_cdf, 0, h, xv)
    c0 = scene.env.env_marginal_cdf[y]
    c1 = scene.env.env_marginal_cdf[y + 1]
    ry = wp.where(c1 > c0, (xv - c0) / (c1 - c0), 0.5)
    xu = wp.min(u1, _ONE_MINUS_EPS)
    row = y * (w + 1)
    x = _cdf_find(scene.env.env_conditional_cdf, row, w, xu)
    d0 = scene.env.env_conditional_cdf[row + x]
    d1 = scene.env.env_conditional_cdf[row + x + 1]
    rx = wp.where(d1 > d0, (xu - d0) / (d1 - d0), 0.5)
    u = (float(x) + wp.clamp(rx, 0.0, 1.0)) / float(w)
    v = (float(y) + wp.clamp(ry, 0.0, 1.0)) / float(h)
    dl = latlong_dir(u, v)
    out.d = wp.normalize(scene.env.env_light_to_world * dl)
    sin_theta = wp.sin(wp.pi * v)
    p_uv = _texel_pdf_uv(scene, u, v)
    out.pdf = wp.where(sin_theta > 0.0, p_uv / (_TWO_PI_SQ * sin_theta), 0.0)
    out.radiance = environment_radiance(scene, out.d)
    return out


# ---------------------------------------------------------------------------
# PortalLights: the dome sampled through the openings it enters by
# ---------------------------------------------------------------------------
#
# UsdLux PortalLight: "a rectangular portal in the local XY plane that guides sampling of
# a dome light; transmits light in the -Z direction" (width along X, height along Y).  A
# DomeLight's ``portals`` relationship names them.  With portals, next-event estimation
# picks one portal uniformly and a direction toward it uniform in the solid angle it
# subtends (the RectLight's spherical-rectangle sampler, ``rect.sample_li``: the portal is
# a RECT row whose emitting side is the room's); the pdf is the mixture over all portals.
# Directions through no portal have NEE pdf 0: BSDF sampling alone finds them, with MIS
# weight 1, so the estimate stays unbiased when light also enters elsewhere.  The host rows:
# ``upload.portal_rows``.


@wp.func
def portal_pdf(scene: wp.ref[SceneData], p: wp.vec3, wi: wp.vec3) -> float:
    """Solid-angle pdf with which portal_sample produces wi from p: the mean of the portals' pdfs."""
    n = scene.light.num_portals
    total = float(0.0)
    for j in range(n):
        total += rect.pdf_li(scene.light.lights[scene.light.num_lights + j], p, wi)
    return total / float(wp.max(n, 1))


@wp.func
def portal_sample(scene: wp.ref[SceneData], p: wp.vec3, u_sel: float, u1: float, u2: float) -> EnvSample:
    """A direction from p through one of the dome's portals (uniform choice), its dome radiance and pdf."""
    out = EnvSample()
    n = scene.light.num_portals
    j = wp.min(int(u_sel * float(n)), n - 1)
    s = rect.sample_li(scene.light.lights[scene.light.num_lights + j], p, u1, u2)
    out.d = s.wi
    if s.pdf > 0.0:
        out.pdf = portal_pdf(scene, p, s.wi)
        out.radiance = environment_radiance(scene, s.wi)
    return out
