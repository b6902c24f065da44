"""MDL by parameters: OmniPBR (and its ClearCoat / Opacity variants) and OmniGlass."""

from __future__ import annotations

import math
from dataclasses import replace

from .inputs import InputReader, LUMINANCE, TexExpr, Vec, _clamp01, _mul, f0_from_ior
from .target import Lobes


# ---------------------------------------------------------------------------
# MDL: OmniPBR
# ---------------------------------------------------------------------------

#: OmniPBR parameters and defaults: docs.omniverse.nvidia.com/materials-and-rendering/latest/templates/
#: OmniPBR.html and its parameters/OmniPBR_{Reflectivity,Emissive,Normals,Opacity}.html tables.
OMNIPBR_DEFAULTS: dict = {
    "diffuse_color_constant": (0.2, 0.2, 0.2), "albedo_desaturation": 0.0, "albedo_add": 0.0,
    "albedo_brightness": 1.0, "diffuse_tint": (1.0, 1.0, 1.0),
    "reflection_roughness_constant": 0.5, "reflection_roughness_texture_influence": 0.0,
    "metallic_constant": 0.0, "metallic_texture_influence": 0.0, "specular_level": 0.5,
    "enable_ORM_texture": False, "ao_to_diffuse": 0.0,
    # parameters/OmniPBR_Emissive.html lists emissive_color (1.0, 1.0, 0.1) and emissive_intensity 1.0
    "enable_emission": False, "emissive_color": (1.0, 1.0, 0.1), "emissive_intensity": 1.0,
    # parameters/OmniPBR_Normals.html: V tangent flipped by default (DirectX-style normal maps)
    "bump_factor": 1.0, "flip_tangent_u": False, "flip_tangent_v": True,
    "enable_opacity": False, "enable_opacity_texture": False, "opacity_constant": 1.0,
    "opacity_threshold": 0.0, "opacity_mode": 1,
    "texture_translate": (0.0, 0.0), "texture_rotate": 0.0, "texture_scale": (1.0, 1.0),
    "project_uvw": False, "world_or_object": False, "uv_space_index": 0,
    # OmniPBR_ClearCoat
    "enable_clearcoat": False, "clearcoat_weight": 1.0, "clearcoat_reflection_roughness": 0.0,
    "clearcoat_tint": (1.0, 1.0, 1.0), "clearcoat_ior": 1.56,
    "detail_bump_factor": 0.3,
}

#: OmniPBR_ClearCoat's coat defaults differ from the plain OmniPBR table only in being enabled there.
#: Texture inputs of OmniPBR (asset-valued).
OMNIPBR_TEXTURES = ("diffuse_texture", "reflectionroughness_texture", "metallic_texture", "ORM_texture",
                    "normalmap_texture", "emissive_color_texture", "emissive_mask_texture", "opacity_texture",
                    "ao_texture", "detail_normalmap_texture", "clearcoat_texture")


def omnipbr_uv_transform(translate: Vec, rotate_deg: float, scale: Vec) -> tuple:
    """OmniPBR's texture transform as a [2, 3] affine on st (row-major, st' = A @ (s, t, 1)).

    OmniPBR feeds ``base::rotation_translation_scale(rotation: (0, 0, texture_rotate in
    radians), translation: (tx, ty, 0), scaling: (sx, sy, 1))`` to
    ``base::transform_coordinate``.  MDL SDK ``src/shaders/mdl/base/base.mdl`` (unchanged
    from 2018.1 to 2025) builds it as ``rotate * scale`` from column-major float4x4
    constructors, rotating about (0.5, 0.5)::

        scale  columns: (sx, 0), (0, sy), translation (tx - 0.5, ty - 0.5)
        rotate columns: (cos, -sin), (sin, cos), translation (0.5, 0.5)

    and transform_coordinate applies it to (u, v, w, 1) as a column vector, so

        st' = R(-theta) (diag(sx, sy) st + (tx, ty) - (0.5, 0.5)) + (0.5, 0.5)

    ``texture_scale`` > 1 tiles the texture more often (it looks smaller), the
    translation is applied after scaling, the rotation turns about the tile centre.
    (OmniPBR.mdl itself is not public; its call above is as Omniverse assets use it.)
    """
    t = math.radians(rotate_deg)
    c, s = math.cos(t), math.sin(t)
    bx, by = translate[0] - 0.5, translate[1] - 0.5
    return ((c * scale[0], s * scale[1], c * bx + s * by + 0.5),
            (-s * scale[0], c * scale[1], -s * bx + c * by + 0.5))


def omnipbr(r: InputReader, variant: str) -> Lobes:
    """OmniPBR (and _ClearCoat / _Opacity) -> Lobes.

    * albedo = clamp(brightness * (lerp(c, luminance(c), desaturation) + add), 0, 1) * diffuse_tint,
      c = diffuse_texture if set else diffuse_color_constant (OmniPBR.mdl's albedo
      adjustment; with a texture, desaturation cannot be expressed per texel and is
      noted).
    * roughness / metallic = lerp(constant, texture, *_texture_influence) when the texture
      is set; with enable_ORM_texture, ORM's G / B channels replace those textures
      (R is occlusion).
    * F0 = 0.08 specular_level (0.5 -> 0.04, index 1.5).
    * normalmap_texture: a tangent-space normal map, x and y scaled by bump_factor and
      negated by flip_tangent_u / flip_tangent_v (documented default: V flipped).
    * emission (enable_emission): emissive_color (or emissive_color_texture) times
      emissive_intensity [nits, read as radiance]; emissive_mask_texture is noted, not
      applied.
    * opacity (enable_opacity): opacity_constant, or opacity_texture (enable_opacity_texture)
      read as mono by opacity_mode; opacity_threshold > 0 makes it a cut-out.
    * texture_translate / rotate / scale: :func:`omnipbr_uv_transform` on primvar ``st``;
      project_uvw (world/object projection) and uv_space_index > 0 are noted, not mapped.
    """
    lobes = Lobes()
    project = r.flag("project_uvw")
    r.read.add("world_or_object")
    if project:
        r.note("project_uvw (world/object projection not supported; st used)")
    uv_index = int(r.scalar("uv_space_index"))
    primvar = "st" if uv_index == 0 else f"st{uv_index}"
    xf = omnipbr_uv_transform(r.const("texture_translate", 2), r.scalar("texture_rotate"),
                              r.const("texture_scale", 2))

    def tex(name: str, n: int, cs: str = "auto") -> TexExpr | None:
        t = r.texture(name, n, cs)
        return replace(t, transform=xf, primvar=primvar) if t is not None else None

    # albedo
    desat, add, bright = r.scalar("albedo_desaturation"), r.scalar("albedo_add"), r.scalar("albedo_brightness")
    tint = r.const("diffuse_tint", 3)
    base_tex = tex("diffuse_texture", 3)
    if base_tex is not None:
        r.read.add("diffuse_color_constant")
        if desat != 0.0:
            r.note("albedo_desaturation with diffuse_texture (ignored)")
        lobes.base_color = base_tex.affine(tuple(bright * t for t in tint), tuple(bright * add * t for t in tint))
    else:
        c = r.const("diffuse_color_constant", 3)
        lum = sum(w * x for w, x in zip(LUMINANCE, c))
        adj = _clamp01(tuple(bright * (x * (1.0 - desat) + lum * desat + add) for x in c))
        lobes.base_color = tuple(a * t for a, t in zip(adj, tint))
    # roughness, metallic (ORM)
    rough_c, metal_c = r.scalar("reflection_roughness_constant"), r.scalar("metallic_constant")
    rough_k = r.scalar("reflection_roughness_texture_influence")
    metal_k = r.scalar("metallic_texture_influence")
    lobes.roughness, lobes.metalness = (rough_c,), (metal_c,)
    if r.flag("enable_ORM_texture"):
        orm = tex("ORM_texture", 3, "raw")
        r.read.update(("reflectionroughness_texture", "metallic_texture"))
        if orm is not None:
            lobes.occlusion = orm.pick(0)
            lobes.roughness = orm.pick(1).affine((rough_k,), (rough_c * (1.0 - rough_k),)) if rough_k else (rough_c,)
            lobes.metalness = orm.pick(2).affine((metal_k,), (metal_c * (1.0 - metal_k),)) if metal_k else (metal_c,)
    else:
        r.read.add("ORM_texture")
        rt = tex("reflectionroughness_texture", 1, "raw")
        if rt is not None and rough_k:
            lobes.roughness = rt.affine((rough_k,), (rough_c * (1.0 - rough_k),))
        mt = tex("metallic_texture", 1, "raw")
        if mt is not None and metal_k:
            lobes.metalness = mt.affine((metal_k,), (metal_c * (1.0 - metal_k),))
    lobes.specular_f0 = 0.08 * r.scalar("specular_level")
    # normal map: (2 texel - 1), x and y times bump_factor, each negated by its flip_tangent_* flag
    # (default: V flipped, i.e. DirectX-style maps shade as intended)
    bump = r.scalar("bump_factor")
    su = -1.0 if r.flag("flip_tangent_u") else 1.0
    sv = -1.0 if r.flag("flip_tangent_v") else 1.0
    nt = tex("normalmap_texture", 3, "raw")
    if nt is not None:
        lobes.normal = nt.affine((2.0 * bump * su, 2.0 * bump * sv, 2.0), (-bump * su, -bump * sv, -1.0))
    for name in ("detail_normalmap_texture", "ao_texture"):
        if r.texture(name, 3) is not None:
            r.note(f"{name} (not supported)")
    for name in ("detail_bump_factor", "ao_to_diffuse", "detail_texture_translate", "detail_texture_rotate",
                 "detail_texture_scale"):
        r.read.add(name)
    # emission
    if r.flag("enable_emission"):
        intensity = r.scalar("emissive_intensity")
        et = tex("emissive_color_texture", 3)
        if r.texture("emissive_mask_texture", 1) is not None:
            r.note("emissive_mask_texture (not supported; mask 1 used)")
        lobes.emission = et.affine((intensity,), (0.0,)) if et is not None else _mul(
            r.const("emissive_color", 3), (intensity,))
    else:
        r.read.update(("emissive_color", "emissive_intensity", "emissive_color_texture", "emissive_mask_texture"))
    # opacity
    if r.flag("enable_opacity"):
        threshold = r.scalar("opacity_threshold")
        lobes.opacity_threshold = threshold
        ot = tex("opacity_texture", 3, "raw") if r.flag("enable_opacity_texture") or variant.endswith(
            "Opacity") else None
        if ot is not None:
            mode = int(r.scalar("opacity_mode"))  # base::mono_mode: 0 alpha, 1 average, 2 luminance, 3 maximum
            channels = r.textures.textures[ot.texture].channels if r.textures is not None else 1
            if mode == 0:
                ot = replace(ot, channels=(3,))  # 1- and 3-channel files: alpha 1 (the spec's expansion)
            else:
                ot = ot.pick(0)
                if channels >= 3:  # a mono file is exact; a colour one is not averaged per texel
                    r.note("opacity_mode (the texture's first channel used, not the mono of RGB)")
            lobes.opacity = ot
        else:
            lobes.opacity = (r.scalar("opacity_constant"),)
    else:
        r.read.update(("opacity_constant", "opacity_texture", "opacity_threshold", "opacity_mode",
                       "enable_opacity_texture"))
    # clearcoat (OmniPBR_ClearCoat)
    if r.flag("enable_clearcoat") or (variant.startswith("OmniPBR_ClearCoat") and not r.authored("enable_clearcoat")):
        lobes.coat = (r.scalar("clearcoat_weight"),)
        lobes.coat_roughness = (r.scalar("clearcoat_reflection_roughness"),)
        lobes.coat_color = r.const("clearcoat_tint", 3)
        lobes.coat_ior = r.scalar("clearcoat_ior")
    else:
        r.read.update(("clearcoat_weight", "clearcoat_reflection_roughness", "clearcoat_tint", "clearcoat_ior"))
    return lobes


# ---------------------------------------------------------------------------
# MDL: OmniGlass
# ---------------------------------------------------------------------------

#: OmniGlass parameters and defaults (Omniverse OmniGlass template docs; OmniGlass.mdl).
OMNIGLASS_DEFAULTS: dict = {
    "glass_color": (1.0, 1.0, 1.0), "glass_ior": 1.491, "frosting_roughness": 0.0, "thin_walled": False,
    "depth": 0.001, "reflection_color": (1.0, 1.0, 1.0), "enable_opacity": False, "cutout_opacity": 1.0,
    "texture_translate": (0.0, 0.0), "texture_rotate": 0.0, "texture_scale": (1.0, 1.0),
    "project_uvw": False, "world_or_object": False, "uv_space_index": 0, "bump_factor": 1.0,
}


def omniglass(r: InputReader, variant: str) -> Lobes:
    """OmniGlass -> a refracting layer of index glass_ior (transmission 1).

    glass_color (or glass_color_texture, noted) and depth map to transmission_color /
    transmission_depth (Beer-Lambert absorption); thin_walled maps to Material.thin_walled;
    frosting_roughness is the surface roughness, which also roughens the refraction (GGX,
    warp_rt.rendering.bsdf.dielectric).  cutout_opacity (enable_opacity) is a presence cut-out.
    """
    lobes = Lobes(base_color=(0.0, 0.0, 0.0), transmission=1.0)
    lobes.ior = r.scalar("glass_ior")
    lobes.specular_f0 = f0_from_ior(lobes.ior)
    lobes.roughness = (r.scalar("frosting_roughness"),)
    lobes.transmission_color = _clamp01(r.const("glass_color", 3))
    if r.texture("glass_color_texture", 3) is not None:
        r.note("glass_color_texture (not supported; glass_color used)")
    lobes.transmission_depth = r.scalar("depth")
    lobes.thin_walled = r.flag("thin_walled")
    refl = r.const("reflection_color", 3)
    if refl != (1.0, 1.0, 1.0):
        lobes.specular_tint = _clamp01(refl)
    if r.flag("enable_opacity"):
        lobes.opacity = (r.scalar("cutout_opacity"),)
        lobes.opacity_threshold = 0.5 if lobes.opacity[0] < 1.0 else 0.0
    else:
        r.read.add("cutout_opacity")
    nt = r.texture("normal_map_texture", 3, "raw")
    if nt is not None:
        xf = omnipbr_uv_transform(r.const("texture_translate", 2), r.scalar("texture_rotate"),
                                  r.const("texture_scale", 2))
        b = r.scalar("bump_factor")
        lobes.normal = replace(nt, transform=xf).affine((2 * b, 2 * b, 2.0), (-b, -b, -1.0))
    r.read.update(("texture_translate", "texture_rotate", "texture_scale", "project_uvw", "world_or_object",
                   "uv_space_index", "bump_factor"))
    return lobes
