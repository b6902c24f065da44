"""MaterialX gltf_pbr and the MaterialX UsdPreviewSurface node."""

from __future__ import annotations

from .inputs import InputReader, TexExpr, _clamp01, _mul, f0_from_ior
from .target import Lobes


# ---------------------------------------------------------------------------
# MaterialX gltf_pbr and UsdPreviewSurface
# ---------------------------------------------------------------------------

#: ND_gltf_pbr_surfaceshader defaults (MaterialX 1.39 stdlib / bxdf/gltf_pbr.mtlx).
GLTF_PBR_DEFAULTS: dict = {
    "base_color": (1.0, 1.0, 1.0), "metallic": 1.0, "roughness": 1.0, "occlusion": 1.0,
    "transmission": 0.0, "specular": 1.0, "specular_color": (1.0, 1.0, 1.0), "ior": 1.5, "alpha": 1.0,
    "alpha_mode": 0, "alpha_cutoff": 0.5, "sheen_color": (0.0, 0.0, 0.0), "sheen_roughness": 0.0,
    "clearcoat": 0.0, "clearcoat_roughness": 0.0, "emissive": (0.0, 0.0, 0.0), "emissive_strength": 1.0,
    "thickness": 0.0, "attenuation_distance": 0.0, "attenuation_color": (1.0, 1.0, 1.0),
}


def gltf_pbr(r: InputReader) -> Lobes:
    """glTF 2.0 metallic-roughness (+ KHR extensions as MaterialX's gltf_pbr has them) -> Lobes.

    alpha_mode: 0 OPAQUE (alpha ignored), 1 MASK (cut-out at alpha_cutoff), 2 BLEND
    (presence).  Sheen: weight = max(sheen_color) (KHR_materials_sheen has no weight).
    """
    lobes = Lobes()
    lobes.base_color = r.value("base_color", 3)
    lobes.metalness = r.value("metallic", 1)
    lobes.roughness = r.value("roughness", 1)
    lobes.occlusion = r.value("occlusion", 1)
    lobes.ior = max(r.scalar("ior"), 1.0)
    lobes.specular_f0 = r.scalar("specular") * f0_from_ior(lobes.ior)
    lobes.specular_tint = _clamp01(r.const("specular_color", 3))
    lobes.transmission = r.scalar("transmission")
    lobes.transmission_color = r.const("attenuation_color", 3)
    lobes.transmission_depth = r.scalar("attenuation_distance")
    r.read.add("thickness")
    lobes.thin_walled = r.scalar("thickness") == 0.0 and lobes.transmission > 0.0
    sheen = r.const("sheen_color", 3)
    lobes.sheen = max(sheen)
    lobes.sheen_color = tuple(c / lobes.sheen for c in sheen) if lobes.sheen > 0 else (1.0, 1.0, 1.0)
    lobes.sheen_roughness = r.scalar("sheen_roughness")
    lobes.coat = r.value("clearcoat", 1)
    lobes.coat_roughness = r.value("clearcoat_roughness", 1)
    lobes.emission = _mul(r.value("emissive", 3), (r.scalar("emissive_strength"),))
    mode = int(r.scalar("alpha_mode"))
    alpha = r.value("alpha", 1)
    cutoff = r.scalar("alpha_cutoff")
    if mode == 1:
        lobes.opacity, lobes.opacity_threshold = alpha, max(cutoff, 1e-6)
    elif mode == 2:
        lobes.opacity = alpha
    normal = r.value("normal", 3) if r.authored("normal") else None
    if isinstance(normal, TexExpr):
        lobes.normal = normal
    return lobes


#: ND_UsdPreviewSurface_surfaceshader defaults (the UsdPreviewSurface spec's).
MTLX_PREVIEW_DEFAULTS: dict = {
    "diffuseColor": (0.18, 0.18, 0.18), "emissiveColor": (0.0, 0.0, 0.0), "useSpecularWorkflow": 0,
    "specularColor": (0.0, 0.0, 0.0), "metallic": 0.0, "roughness": 0.5, "clearcoat": 0.0,
    "clearcoatRoughness": 0.01, "opacity": 1.0, "opacityThreshold": 0.0, "ior": 1.5, "occlusion": 1.0,
    "displacement": 0.0,
}


def mtlx_preview(r: InputReader) -> dict:
    """ND_UsdPreviewSurface_surfaceshader: the preview inputs one to one (Material fields + bindings)."""
    values: dict = {}
    bindings = []
    for name, field, n in (("diffuseColor", "diffuse_color", 3), ("emissiveColor", "emissive_color", 3),
                           ("specularColor", "specular_color", 3), ("metallic", "metallic", 1),
                           ("roughness", "roughness", 1), ("clearcoat", "clearcoat", 1),
                           ("clearcoatRoughness", "clearcoat_roughness", 1), ("opacity", "opacity", 1),
                           ("ior", "ior", 1), ("occlusion", "occlusion", 1)):
        v = r.value(name, n)
        if isinstance(v, TexExpr):
            bindings.append(v.binding(name))
        else:
            values[field] = tuple(v) if n == 3 else v[0]
    values["use_specular_workflow"] = bool(int(r.scalar("useSpecularWorkflow")))
    values["opacity_threshold"] = r.scalar("opacityThreshold")
    if r.authored("normal"):
        nv = r.value("normal", 3)
        if isinstance(nv, TexExpr):
            bindings.append(nv.binding("normal"))
    if r.authored("displacement"):
        r.note("displacement (not supported)")
    r.read.add("displacement")
    return {"values": values, "bindings": bindings}
