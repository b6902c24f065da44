"""Host -> device: texture coordinates, primvar corners, the mip-mapped texture atlas and the material bindings.

The atlas layout is ``warp_rt.rendering.materials.texture_atlas``; the device lookups are ``warp_rt.rendering.materials.device.textures``.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ..device.types import TEXTURE_INPUTS, SceneData, TexBindingData, TexLevelData, TextureData
from ...core.scene import PRIMVAR_TEXTURE, Scene
from ..arrays import device_array
from .texture_atlas import pack_atlas


def corner_primvar_rows(scene: Scene) -> np.ndarray | None:
    """[3 * T_total, 4] float32 primvar-reader values at every triangle corner, None when no mesh has any."""
    if not any(p.corner_primvars is not None for p in scene.prototypes):
        return None
    parts = [np.asarray(p.corner_primvars if p.corner_primvars is not None else np.zeros((p.num_triangles, 3, 4)),
                        np.float32).reshape(-1, 4) for p in scene.prototypes if p.num_triangles]
    return np.concatenate(parts)


def binding_rows(scene: Scene) -> tuple[list, np.ndarray, np.ndarray]:
    """TexBindingData rows grouped by material, with per-material first row and count."""
    rows, first, count = [], [], []
    for mat in scene.materials:
        first.append(len(rows))
        count.append(len(mat.texture_inputs))
        for b in mat.texture_inputs:
            r = TexBindingData()
            r.input = TEXTURE_INPUTS.index(b.input)
            r.texture = int(b.texture)
            r.channel = int(b.channels[0])
            r.count = len(b.channels)
            r.wrap_s, r.wrap_t = int(b.wrap_s), int(b.wrap_t)
            r.scale, r.bias, r.fallback = wp.vec4(*b.scale), wp.vec4(*b.bias), wp.vec4(*b.fallback)
            r.xf_s, r.xf_t = wp.vec3(*b.transform[0]), wp.vec3(*b.transform[1])
            r.st_fallback = wp.vec2(*b.st_fallback)
            r.det = abs(b.transform[0][0] * b.transform[1][1] - b.transform[0][1] * b.transform[1][0])
            rows.append(r)
    return rows, np.array(first, np.int32), np.array(count, np.int32)


def cutout_inputs(scene: Scene) -> list[tuple[int, int]]:
    """(material, texture input) of every opacity texture with an opacityThreshold (a cut-out, checked
    during traversal): what build_textures binds and what build_geometry's traversal shortcuts
    (single_mesh, flat_mesh) must not skip."""
    return [(m, k) for m, mat in enumerate(scene.materials) if mat.opacity_threshold > 0.0
            for k, b in enumerate(mat.texture_inputs) if b.input == "opacity" and b.texture != PRIMVAR_TEXTURE]


def build_textures(scene: Scene, data: SceneData, device: str, keep: list) -> int:
    """Fill the texture fields of ``data`` (the dome's are upload.environment's); returns their device bytes.

    Scenes without textures get one-row placeholders (a few bytes) and ``num_textures`` 0.
    """
    textured_protos = [int(p.corner_uvs is not None) for p in scene.prototypes]
    uv_parts = []
    for proto in scene.prototypes:
        if proto.num_triangles == 0:
            continue
        uvs = proto.corner_uvs if proto.corner_uvs is not None else np.zeros((proto.num_triangles, 3, 2))
        uv_parts.append(np.asarray(uvs, np.float32).reshape(-1, 2))
    has_bindings = any(m.texture_inputs for m in scene.materials)
    corner_uvs = np.concatenate(uv_parts) if (uv_parts and has_bindings) else np.zeros((1, 2), np.float32)
    data.tex.proto_has_uvs = device_array(np.array(textured_protos if has_bindings else [0] * len(scene.prototypes),
                                               np.int32).reshape(-1), int, device, keep)
    data.tex.corner_uvs = device_array(corner_uvs, wp.vec2, device, keep)
    corner_primvars = corner_primvar_rows(scene)
    data.tex.has_corner_primvars = int(corner_primvars is not None)
    corner_primvars = corner_primvars if corner_primvars is not None else np.zeros((1, 4), np.float32)
    data.tex.corner_primvars = device_array(corner_primvars, wp.vec4, device, keep)

    atlas = pack_atlas(scene.textures)
    data.tex.num_textures = len(scene.textures)
    data.tex.tex_pixels = device_array(atlas.pixels, float, device, keep)
    tex_rows = []
    for first, levels, channels, width, height in atlas.textures:
        t = TextureData()
        t.first_level, t.num_levels, t.channels, t.width, t.height = (int(first), int(levels), int(channels),
                                                                      int(width), int(height))
        tex_rows.append(t)
    level_rows = []
    for offset, width, height in atlas.levels:
        lv = TexLevelData()
        lv.offset, lv.width, lv.height = int(offset), int(width), int(height)
        level_rows.append(lv)
    data.tex.textures = wp.array(tex_rows or [TextureData()], dtype=TextureData, device=device)
    data.tex.tex_levels = wp.array(level_rows or [TexLevelData()], dtype=TexLevelData, device=device)
    rows, first, count = binding_rows(scene)
    data.tex.tex_bindings = wp.array(rows or [TexBindingData()], dtype=TexBindingData, device=device)
    data.tex.mat_tex_first = device_array(first, int, device, keep)
    data.tex.mat_tex_count = device_array(count, int, device, keep)
    keep += [data.tex.textures, data.tex.tex_levels, data.tex.tex_bindings]
    nbytes = atlas.nbytes + 64 * len(rows) + corner_uvs.nbytes + corner_primvars.nbytes

    # --- opacity textures with opacityThreshold: checked during traversal -----------------------
    cutout = np.full(len(scene.materials), -1, np.int32)
    for m, k in cutout_inputs(scene):
        cutout[m] = int(first[m]) + k
    data.tex.alpha_cutouts = int((cutout >= 0).any())
    data.tex.mat_cutout_binding = device_array(cutout, int, device, keep)
    return int(nbytes)
