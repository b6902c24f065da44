"""Surface models other than UsdPreviewSurface, mapped by parameters onto :class:`warp_rt.core.scene.Material`.

One module per family (``mdl``: OmniPBR, OmniGlass; ``standard_surface``: MaterialX standard_surface, OmniSurface,
OpenPBR; ``gltf_preview``; ``renderman``), onto the common target (``target``), reading inputs through
``inputs`` (constants, one texture, MaterialX node graphs); this module recognises a shader and dispatches.

warp_rt compiles neither MDL nor MaterialX nor RenderMan shaders.  It recognises the
shaders real assets bind and maps their documented inputs onto its BSDF (the
UsdPreviewSurface-like model of ``warp_rt.rendering.bsdf.microfacet``):

* **MDL by parameters** (``info:mdl:sourceAsset`` + ``info:mdl:sourceAsset:subIdentifier``):
  ``OmniPBR`` (and ``OmniPBR_ClearCoat``/``_Opacity`` variants), ``OmniGlass``
  (``OmniGlass_Opacity``), ``OmniSurface``/``OmniSurfaceBase``/``OmniSurfaceLite(Base)``.
  Parameters and defaults: the Omniverse material template docs,
  docs.omniverse.nvidia.com/materials-and-rendering/latest/templates/OmniPBR.html
  (tables "Albedo", "Reflectivity" (parameters/OmniPBR_Reflectivity.html), "Opacity"
  (parameters/OmniPBR_Opacity.html), emission, normal, UV), .../OmniGlass.html,
  .../OmniSurface.html; the formulas (albedo adjustment, texture influence,
  texture transform) as OmniPBR.mdl and MDL's ``base.mdl`` implement them (see
  :func:`omnipbr` and :func:`omnipbr_uv_transform`).
* **MaterialX in USD** (``info:id``): ``ND_standard_surface_surfaceshader``,
  ``ND_open_pbr_surface_surfaceshader``, ``ND_gltf_pbr_surfaceshader`` and
  ``ND_UsdPreviewSurface_surfaceshader``, with the node graphs real assets use
  (image / tiledimage, texcoord / geompropvalue, constant, multiply / add / mix /
  dot, normalmap), evaluated as "one texture times a constant plus a constant" (a
  :class:`TexExpr`), which is what :class:`warp_rt.core.scene.TextureBinding` renders.
  Defaults: the MaterialX 1.39 standard library nodedefs (a test checks the tables
  below against the installed ``MaterialX`` package).
* **RenderMan**: ``PxrSurface``, ``PxrDisney``, ``PxrDisneyBsdf`` (``info:id``), the
  diffuse, specular, roughness, metallic, clearcoat, glass and glow parameters
  (RenderMan 24 documentation defaults).

Every authored input that is not mapped, or only approximated, is listed in
``Material.unmapped`` (``warp-rt info`` prints it) and once in the warning summary
("<model> input not mapped: <name>").  Lobes the BSDF does not render yet (sheen,
thin-walled transmission, transmission colour, coloured coat, diffuse roughness) are
mapped onto their ``Material`` fields; ``warp_rt.core.scene.NOT_RENDERED`` names them.
"""

from __future__ import annotations

import os

from pxr import Sdf, Usd, UsdShade

from ...core.scene import NOT_RENDERED, Material, WarningLog  # noqa: F401 - NOT_RENDERED re-exported
from ..textures import TEXTURE_ID, TextureLibrary, _shader_id, resolve_st
from .gltf_preview import GLTF_PBR_DEFAULTS, MTLX_PREVIEW_DEFAULTS, gltf_pbr, mtlx_preview
from .inputs import InputReader, _node_family, _node_id, _texcoord
from .mdl import OMNIGLASS_DEFAULTS, OMNIPBR_DEFAULTS, OMNIPBR_TEXTURES, omniglass, omnipbr
from .renderman import PXR_DISNEY_DEFAULTS, PXR_SURFACE_DEFAULTS, pxr_disney, pxr_surface
from .standard_surface import (
    OMNISURFACE_DEFAULTS,
    OMNISURFACE_NAMES,
    OPEN_PBR_DEFAULTS,
    OPEN_PBR_NAMES,
    STANDARD_SURFACE_DEFAULTS,
    standard_surface,
)
from .target import to_material


# ---------------------------------------------------------------------------
# Dispatch
# ---------------------------------------------------------------------------

#: MDL module / subIdentifier -> model.
MDL_MODELS = {
    "OmniPBR": "OmniPBR", "OmniPBR_ClearCoat": "OmniPBR", "OmniPBR_Opacity": "OmniPBR",
    "OmniPBR_ClearCoat_Opacity": "OmniPBR", "OmniGlass": "OmniGlass", "OmniGlass_Opacity": "OmniGlass",
    "OmniSurface": "OmniSurface", "OmniSurfaceBase": "OmniSurface", "OmniSurfaceLite": "OmniSurface",
    "OmniSurfaceLiteBase": "OmniSurface",
}

#: info:id -> model name reported.
ID_MODELS = {
    "ND_standard_surface_surfaceshader": "MaterialX standard_surface",
    "ND_open_pbr_surface_surfaceshader": "MaterialX open_pbr_surface",
    "ND_gltf_pbr_surfaceshader": "MaterialX gltf_pbr",
    "ND_UsdPreviewSurface_surfaceshader": "MaterialX UsdPreviewSurface",
    "PxrSurface": "RenderMan PxrSurface",
    "PxrDisney": "RenderMan PxrDisney",
    "PxrDisneyBsdf": "RenderMan PxrDisneyBsdf",
}


def mdl_identity(shader: UsdShade.Shader) -> tuple[str, str] | None:
    """(module file, subIdentifier) of an MDL source-asset shader, else None."""
    if shader.GetImplementationSource() != UsdShade.Tokens.sourceAsset:
        return None
    asset = shader.GetSourceAsset("mdl")
    if asset is None or not asset.path:
        return None
    sub = shader.GetSourceAssetSubIdentifier("mdl")
    return os.path.basename(asset.path.replace("\\", "/")), str(sub or "")


def recognise(shader: UsdShade.Shader) -> tuple[str, str] | None:
    """(model, variant) this module converts ``shader`` as, or None."""
    mdl = mdl_identity(shader)
    if mdl is not None:
        module, sub = mdl
        name = sub or module.removesuffix(".mdl")
        if name in MDL_MODELS:
            return MDL_MODELS[name], name
        stem = module.removesuffix(".mdl")
        if stem in MDL_MODELS and not sub:
            return MDL_MODELS[stem], stem
        return None
    sid = str(shader.GetShaderId() or "")
    if sid in ID_MODELS:
        return ID_MODELS[sid], sid
    return None


def convert_shader(shader: UsdShade.Shader, material_path: str, warnings: WarningLog,
                   textures: TextureLibrary | None) -> Material | None:
    """The Material of a recognised surface shader, or None when this module does not know it."""
    found = recognise(shader)
    if found is None:
        return None
    model, variant = found
    defaults, read_lobes = _FAMILIES[model]
    r = InputReader(shader, model, material_path, warnings, textures, defaults)
    if read_lobes is None:  # MaterialX UsdPreviewSurface: the Material's fields directly
        out = mtlx_preview(r)
        return Material(path=material_path, model=model, texture_inputs=tuple(out["bindings"]),
                        unmapped=r.unmapped(), **out["values"])
    return to_material(material_path, model, read_lobes(r, variant), r)


#: model (of MDL_MODELS, ID_MODELS) -> (its input defaults, (reader, variant) -> lobes): one line per surface
#: model. OmniPBR's texture inputs default to None (no texture).
_FAMILIES = {
    "OmniPBR": ({**{name: None for name in OMNIPBR_TEXTURES}, **OMNIPBR_DEFAULTS}, omnipbr),
    "OmniGlass": (OMNIGLASS_DEFAULTS, omniglass),
    "OmniSurface": (OMNISURFACE_DEFAULTS, lambda r, variant: standard_surface(r, OMNISURFACE_NAMES)),
    "MaterialX standard_surface": (STANDARD_SURFACE_DEFAULTS, lambda r, variant: standard_surface(r)),
    "MaterialX open_pbr_surface": (OPEN_PBR_DEFAULTS, lambda r, variant: standard_surface(r, OPEN_PBR_NAMES)),
    "MaterialX gltf_pbr": (GLTF_PBR_DEFAULTS, lambda r, variant: gltf_pbr(r)),
    "MaterialX UsdPreviewSurface": (MTLX_PREVIEW_DEFAULTS, None),
    "RenderMan PxrSurface": (PXR_SURFACE_DEFAULTS, lambda r, variant: pxr_surface(r)),
    "RenderMan PxrDisney": (PXR_DISNEY_DEFAULTS, lambda r, variant: pxr_disney(r)),
    "RenderMan PxrDisneyBsdf": (PXR_DISNEY_DEFAULTS, lambda r, variant: pxr_disney(r)),
}


#: Render contexts searched for a surface, in order, before the universal ``outputs:surface``.
RENDER_CONTEXTS = ("mdl", "mtlx", "ri")


def surface_shaders(material: UsdShade.Material) -> list[UsdShade.Shader]:
    """Surface shaders of a material: those of the render contexts above (when authored), then universal."""
    out = []
    for ctx in RENDER_CONTEXTS:
        output = material.GetSurfaceOutput(ctx)
        if not output:
            continue
        shader, _, _ = material.ComputeSurfaceSource(ctx)
        if shader and output.HasConnectedSource():
            out.append(shader)
    shader, _, _ = material.ComputeSurfaceSource("")
    if shader:
        out.append(shader)
    return out


def texcoord_primvars(material: UsdShade.Material) -> list[str]:
    """Texture coordinate primvars the recognised shaders of ``material`` read ("st" unless authored otherwise)."""
    names: list[str] = []
    for shader in surface_shaders(material):
        found = recognise(shader)
        if found is None:
            continue
        if mdl_identity(shader) is not None:
            if any(isinstance(i.Get(), Sdf.AssetPath) and i.Get().path for i in shader.GetInputs()):
                uv = shader.GetInput("uv_space_index")
                k = int(uv.Get() or 0) if uv and uv.Get() is not None else 0
                names.append("st" if k == 0 else f"st{k}")
        else:
            names += _network_primvars(shader)
        break
    return list(dict.fromkeys(names))


def _network_primvars(shader: UsdShade.Shader) -> list[str]:
    """Primvars named by texcoord / geompropvalue nodes upstream of a MaterialX/RenderMan shader."""
    names, seen, todo = [], set(), [shader]
    while todo and len(seen) < 256:
        node = todo.pop()
        if node.GetPath() in seen:
            continue
        seen.add(node.GetPath())
        fam = _node_family(_node_id(node))
        if fam in ("image", "tiledimage"):
            names.append(_texcoord(node, _Silent(node), 0)[0])
        if _node_id(node) in ("UsdUVTexture", "ND_UsdUVTexture"):
            names.append(resolve_st(node)[0] or "st")
        for inp in node.GetInputs():
            for p in inp.GetValueProducingAttributes():
                if UsdShade.Utils.GetType(p.GetName()) == UsdShade.AttributeType.Output:
                    todo.append(UsdShade.Shader(p.GetPrim()))
    return names


class _Silent(InputReader):
    """A reader that records nothing (texcoord discovery before conversion)."""

    def __init__(self, node: UsdShade.Shader) -> None:
        super().__init__(node, "", "", WarningLog(), None, {})


def surface_texcoord_primvars(material: UsdShade.Material) -> list[str]:
    """Primvar names read by UsdPrimvarReader_float2 nodes feeding the textures of a material's surface."""
    shader, _, _ = material.ComputeSurfaceSource("")
    names: list[str] = texcoord_primvars(material)  # MDL / MaterialX / RenderMan surfaces
    if names or not shader:
        return names
    for inp in shader.GetInputs():
        producers = inp.GetValueProducingAttributes()
        if not producers or UsdShade.Utils.GetType(producers[0].GetName()) != UsdShade.AttributeType.Output:
            continue
        tex = UsdShade.Shader(producers[0].GetPrim())
        if _shader_id(tex) != TEXTURE_ID:
            continue
        varname = resolve_st(tex)[0]
        if varname and varname not in names:
            names.append(varname)
    return names


def mesh_texcoord_primvars(prim: Usd.Prim, purpose: str = UsdShade.Tokens.full) -> list[str]:
    """Texture coordinate primvars wanted by the materials bound to a mesh and its subsets."""
    names: list[str] = []
    prims = [prim] + [s.GetPrim() for s in UsdShade.MaterialBindingAPI(prim).GetMaterialBindSubsets()]
    for p in prims:
        material, _ = UsdShade.MaterialBindingAPI(p).ComputeBoundMaterial(purpose)
        if material:
            names += [n for n in surface_texcoord_primvars(material) if n not in names]
    return names
