"""Texture lookups on the device: wrap modes, bilinear texels, trilinear mip-mapping with a ray cone.

Filtering: bilinear within a level, linear between the two nearest levels
(trilinear).  The level comes from the ray-cone rule of Akenine-Moller et al.,
"Texture Level of Detail Strategies for Real-Time Ray Tracing" (Ray Tracing Gems,
ch. 20):

    lambda = 0.5 * log2(W * H * |det A| / |dp/ds x dp/dt|) + log2(cone_width / |cos theta|)

with W x H the base level size, A the UsdTransform2d, dp/ds and dp/dt the triangle's
world-space derivatives and cone_width the width of the pixel's ray cone at the hit
(``Surface.cone_width``; 0 selects the base level, bilinear only).

Texture coordinates follow UsdPreviewSurface: st (0, 0) is the lower-left corner of the
image as viewed, so texel row y = (1 - t) * H counts from the top.
"""

from __future__ import annotations

import warp as wp

from ...device.types import (
    TEX_PRIMVAR,
    WRAP_CLAMP,
    WRAP_MIRROR,
    WRAP_REPEAT,
    CameraData,
    SceneData,
    Surface,
    TexBindingData,
)

#: Smallest |cos| between ray and surface used in the footprint (grazing hits are
#: clamped to ~89.4 deg so lambda stays finite).
_MIN_COS = wp.constant(0.01)
#: Smallest |dp/ds x dp/dt| [scene units^2 per unit st area] treated as non-degenerate.
_MIN_JACOBIAN = wp.constant(1.0e-30)


@wp.func
def wrap_index(i: int, n: int, mode: int) -> int:
    """Texel index i wrapped into [0, n) by ``mode``; -1 when outside with WRAP_BLACK."""
    if mode == WRAP_REPEAT:
        r = i % n
        if r < 0:
            r = r + n
        return r
    if mode == WRAP_MIRROR:
        period = 2 * n
        r = i % period
        if r < 0:
            r = r + period
        if r >= n:
            r = period - 1 - r
        return r
    if mode == WRAP_CLAMP:
        return wp.clamp(i, 0, n - 1)
    if i < 0 or i >= n:
        return -1
    return i


@wp.func
def texel(scene: wp.ref[SceneData], level: int, channels: int, x: int, y: int) -> wp.vec4:
    """RGBA of one texel, expanded as UsdUVTexture specifies (1 ch: rgb = c0, a = 1; 2 ch: a = c1; 3 ch: a = 1)."""
    lv = scene.tex.tex_levels[level]
    base = lv.offset + (y * lv.width + x) * channels
    c0 = scene.tex.tex_pixels[base]
    if channels == 1:
        return wp.vec4(c0, c0, c0, 1.0)
    if channels == 2:
        return wp.vec4(c0, c0, c0, scene.tex.tex_pixels[base + 1])
    c1 = scene.tex.tex_pixels[base + 1]
    c2 = scene.tex.tex_pixels[base + 2]
    if channels == 3:
        return wp.vec4(c0, c1, c2, 1.0)
    return wp.vec4(c0, c1, c2, scene.tex.tex_pixels[base + 3])


@wp.func
def bilinear(scene: wp.ref[SceneData], level: int, channels: int, s: float, t: float, wrap_s: int, wrap_t: int) -> wp.vec4:
    """Bilinear lookup of one mip level at st (texel centres at (i + 0.5) / W); black outside for WRAP_BLACK."""
    lv = scene.tex.tex_levels[level]
    fx = s * float(lv.width) - 0.5
    fy = (1.0 - t) * float(lv.height) - 0.5
    x0f = wp.floor(fx)
    y0f = wp.floor(fy)
    ax = fx - x0f
    ay = fy - y0f
    x0 = int(x0f)
    y0 = int(y0f)
    out = wp.vec4(0.0, 0.0, 0.0, 0.0)
    for j in range(2):
        yy = wrap_index(y0 + j, lv.height, wrap_t)
        wy = wp.where(j == 0, 1.0 - ay, ay)
        for i in range(2):
            xx = wrap_index(x0 + i, lv.width, wrap_s)
            wx = wp.where(i == 0, 1.0 - ax, ax)
            if xx >= 0 and yy >= 0:
                out = out + (wx * wy) * texel(scene, level, channels, xx, yy)
    return out


@wp.func
def sample_texture(scene: wp.ref[SceneData], tex: int, s: float, t: float, lod: float, wrap_s: int, wrap_t: int) -> wp.vec4:
    """Trilinear lookup of texture ``tex`` at st and level of detail ``lod`` (0 = base level)."""
    td = scene.tex.textures[tex]
    top = float(td.num_levels - 1)
    lam = wp.clamp(lod, 0.0, top)
    l0 = int(wp.floor(lam))
    frac = lam - float(l0)
    a = bilinear(scene, td.first_level + l0, td.channels, s, t, wrap_s, wrap_t)
    if frac <= 0.0 or l0 + 1 >= td.num_levels:
        return a
    b = bilinear(scene, td.first_level + l0 + 1, td.channels, s, t, wrap_s, wrap_t)
    return a + frac * (b - a)


@wp.func
def texture_lod(scene: wp.ref[SceneData], s: Surface, tex: int, det: float) -> float:
    """Ray-cone level of detail of texture ``tex`` at surface s (see module docstring); -1 for none."""
    if s.cone_width <= 0.0 or s.has_uv == 0:
        return -1.0
    jac = wp.length(wp.cross(s.dpdu, s.dpdv))
    if jac <= _MIN_JACOBIAN:
        return -1.0
    td = scene.tex.textures[tex]
    texels = float(td.width) * float(td.height) * wp.max(det, 1.0e-20)
    cos_v = wp.max(s.cos_view, _MIN_COS)
    return 0.5 * wp.log2(texels / jac) + wp.log2(s.cone_width / cos_v)


@wp.func
def binding_st(b: TexBindingData, s: Surface) -> wp.vec2:
    """Transformed texture coordinates of a binding at surface s."""
    st = wp.where(s.has_uv != 0, s.uv, b.st_fallback)
    p = wp.vec3(st[0], st[1], 1.0)
    return wp.vec2(wp.dot(b.xf_s, p), wp.dot(b.xf_t, p))


@wp.func
def binding_value(scene: wp.ref[SceneData], s: Surface, b: TexBindingData) -> wp.vec4:
    """texel * scale + bias (RGBA) of a binding at s, or its fallback when the file could not be read.

    A primvar reader's binding (``TEX_PRIMVAR``) gives the interpolated corner primvars ``s.primvar``.
    """
    if b.texture == TEX_PRIMVAR:
        return s.primvar
    if b.texture < 0:
        return b.fallback
    st = binding_st(b, s)
    lod = texture_lod(scene, s, b.texture, b.det)
    v = sample_texture(scene, b.texture, st[0], st[1], lod, b.wrap_s, b.wrap_t)
    return wp.cw_mul(v, b.scale) + b.bias


@wp.func
def camera_cone_width(cam: CameraData, distance: float) -> float:
    """Width of one pixel's ray cone at ``distance`` from the eye [scene units].

    Perspective: the pixel's angular spread (window height on the z = -1 plane over
    the image height) times the distance; orthographic: the pixel's height.
    """
    pixel = (cam.window[3] - cam.window[2]) / float(cam.height)
    if cam.orthographic != 0:
        return pixel * wp.length(wp.transform_vector(cam.camera_to_world, wp.vec3(0.0, 1.0, 0.0)))
    return pixel * distance
