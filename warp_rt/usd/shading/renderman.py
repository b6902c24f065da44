"""RenderMan: PxrSurface, PxrDisney, PxrDisneyBsdf."""

from __future__ import annotations

from .inputs import InputReader, LUMINANCE, TexExpr, _clamp01, _lerp_const, _mul, f0_from_ior
from .target import Lobes


# ---------------------------------------------------------------------------
# RenderMan
# ---------------------------------------------------------------------------

#: PxrSurface defaults (RenderMan 24 PxrSurface reference).
PXR_SURFACE_DEFAULTS: dict = {
    "diffuseGain": 1.0, "diffuseColor": (0.18, 0.18, 0.18), "diffuseRoughness": 0.0,
    "specularFresnelMode": 0, "specularFaceColor": (0.0, 0.0, 0.0), "specularEdgeColor": (0.0, 0.0, 0.0),
    "specularIor": (1.5, 1.5, 1.5), "specularRoughness": 0.2, "specularAnisotropy": 0.0,
    "clearcoatFaceColor": (0.0, 0.0, 0.0), "clearcoatEdgeColor": (0.0, 0.0, 0.0), "clearcoatIor": (1.5, 1.5, 1.5),
    "clearcoatRoughness": 0.0, "refractionGain": 0.0, "reflectionGain": 0.0, "refractionColor": (1.0, 1.0, 1.0),
    "glassIor": 1.5, "glassRoughness": 0.1, "thinGlass": 0, "glowGain": 0.0, "glowColor": (1.0, 1.0, 1.0),
    "presence": 1.0, "fuzzGain": 0.0, "fuzzColor": (1.0, 1.0, 1.0), "fuzzConeAngle": 8.0,
}


def pxr_surface(r: InputReader) -> Lobes:
    """PxrSurface: diffuse, primary specular (artistic: face colour = F0; physical: from specularIor),
    clearcoat (weight = max face colour), glass (refractionGain, glassIor), glow, presence, fuzz (-> sheen)."""
    lobes = Lobes(metalness=(0.0,))
    gain = r.scalar("diffuseGain")
    lobes.base_color = _mul(r.value("diffuseColor", 3), (gain,))
    mode = int(r.scalar("specularFresnelMode"))
    if mode == 0:
        face = _clamp01(r.const("specularFaceColor", 3))
        r.read.update(("specularEdgeColor", "specularIor"))
        lobes.specular_f0 = max(face) if max(face) > 0 else 0.0
        lobes.specular_tint = tuple(c / lobes.specular_f0 for c in face) if lobes.specular_f0 > 0 else (1.0,) * 3
        if r.authored("specularEdgeColor"):
            r.note("specularEdgeColor (the BSDF's edge rule used)")
    else:
        ior = r.const("specularIor", 3)
        lobes.specular_f0 = f0_from_ior(sum(ior) / 3.0)
        r.read.update(("specularFaceColor", "specularEdgeColor"))
    lobes.roughness = r.value("specularRoughness", 1)
    if r.scalar("specularAnisotropy") != 0.0:
        r.note("specularAnisotropy (isotropic used)")
    cc = _clamp01(r.const("clearcoatFaceColor", 3))
    lobes.coat = (max(cc),)
    lobes.coat_color = tuple(c / max(cc) for c in cc) if max(cc) > 0 else (1.0, 1.0, 1.0)
    lobes.coat_roughness = r.value("clearcoatRoughness", 1)
    lobes.coat_ior = sum(r.const("clearcoatIor", 3)) / 3.0
    r.read.add("clearcoatEdgeColor")
    lobes.transmission = r.scalar("refractionGain")
    lobes.ior = max(r.scalar("glassIor"), 1.0)
    lobes.transmission_color = r.const("refractionColor", 3)
    lobes.thin_walled = r.flag("thinGlass")
    r.read.update(("glassRoughness", "reflectionGain"))
    lobes.emission = _mul(r.value("glowColor", 3), (r.scalar("glowGain"),))
    presence = r.value("presence", 1)
    lobes.opacity = presence
    if isinstance(presence, TexExpr):
        lobes.opacity_threshold = 0.5
        r.note("presence texture (a cut-out at 0.5, not stochastic presence)")
    lobes.sheen = r.scalar("fuzzGain")
    lobes.sheen_color = r.const("fuzzColor", 3)
    r.read.add("fuzzConeAngle")
    lobes.diffuse_roughness = r.scalar("diffuseRoughness")
    return lobes


#: PxrDisney / PxrDisneyBsdf defaults (RenderMan 24 references; Burley 2012 parameters).
PXR_DISNEY_DEFAULTS: dict = {
    "baseColor": (0.2, 0.5, 0.8), "emitColor": (0.0, 0.0, 0.0), "subsurface": 0.0, "metallic": 0.0,
    "specular": 0.5, "specularTint": 0.0, "roughness": 0.25, "anisotropic": 0.0, "sheen": 0.0,
    "sheenTint": 0.5, "clearcoat": 0.0, "clearcoatGloss": 1.0, "presence": 1.0, "specTrans": 0.0,
    "ior": 1.5, "thin": 0,
}


def pxr_disney(r: InputReader) -> Lobes:
    """Disney principled (Burley 2012): F0 = 0.08 specular lerp(white, tint colour, specularTint);
    clearcoat weight = clearcoat (the Disney coat's fixed 0.25 scale is not applied: it is
    the F0 of 0.04 warp_rt's coat already has), coat roughness = lerp(0.1, 0.001, clearcoatGloss);
    specTrans -> the refracting layer (ior); sheen -> sheen with tint lerp(white, tint colour, sheenTint)."""
    lobes = Lobes()
    lobes.base_color = r.value("baseColor", 3)
    lobes.metalness = r.value("metallic", 1)
    lobes.roughness = r.value("roughness", 1)
    lobes.specular_f0 = 0.08 * r.scalar("specular")
    base = lobes.base_color if not isinstance(lobes.base_color, TexExpr) else (1.0, 1.0, 1.0)
    lum = sum(w * c for w, c in zip(LUMINANCE, base))
    tint_color = tuple(c / lum for c in base) if lum > 0 else (1.0, 1.0, 1.0)
    lobes.specular_tint = _clamp01(_lerp_const((1.0, 1.0, 1.0), tint_color, r.scalar("specularTint")))
    if r.scalar("anisotropic") != 0.0:
        r.note("anisotropic (isotropic used)")
    if r.scalar("subsurface") != 0.0:
        r.note("subsurface (not supported)")
    lobes.sheen = r.scalar("sheen")
    lobes.sheen_color = _clamp01(_lerp_const((1.0, 1.0, 1.0), tint_color, r.scalar("sheenTint")))
    lobes.coat = (r.scalar("clearcoat"),)
    gloss = r.scalar("clearcoatGloss")
    lobes.coat_roughness = (0.1 * (1.0 - gloss) + 0.001 * gloss,)
    lobes.emission = r.value("emitColor", 3)
    lobes.opacity = r.value("presence", 1)
    lobes.transmission = r.scalar("specTrans")
    lobes.ior = max(r.scalar("ior"), 1.0)
    lobes.thin_walled = r.flag("thin")
    return lobes
