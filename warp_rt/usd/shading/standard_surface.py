"""The Standard Surface family: MaterialX standard_surface, OmniSurface, OpenPBR."""

from __future__ import annotations

from dataclasses import replace

from .inputs import InputReader, TexExpr, _clamp01, _mul, f0_from_ior
from .target import Lobes


# ---------------------------------------------------------------------------
# Standard Surface family: MaterialX standard_surface, OmniSurface, OpenPBR
# ---------------------------------------------------------------------------

#: ND_standard_surface_surfaceshader defaults (MaterialX 1.39 stdlib / bxdf/standard_surface.mtlx).
STANDARD_SURFACE_DEFAULTS: dict = {
    "base": 1.0, "base_color": (0.8, 0.8, 0.8), "diffuse_roughness": 0.0, "metalness": 0.0,
    "specular": 1.0, "specular_color": (1.0, 1.0, 1.0), "specular_roughness": 0.2, "specular_IOR": 1.5,
    "specular_anisotropy": 0.0, "specular_rotation": 0.0,
    "transmission": 0.0, "transmission_color": (1.0, 1.0, 1.0), "transmission_depth": 0.0,
    "transmission_scatter": (0.0, 0.0, 0.0), "transmission_scatter_anisotropy": 0.0,
    "transmission_dispersion": 0.0, "transmission_extra_roughness": 0.0,
    "subsurface": 0.0, "sheen": 0.0, "sheen_color": (1.0, 1.0, 1.0), "sheen_roughness": 0.3,
    "coat": 0.0, "coat_color": (1.0, 1.0, 1.0), "coat_roughness": 0.1, "coat_anisotropy": 0.0,
    "coat_IOR": 1.5, "coat_affect_color": 0.0, "coat_affect_roughness": 0.0,
    "thin_film_thickness": 0.0, "thin_film_IOR": 1.5,
    "emission": 0.0, "emission_color": (1.0, 1.0, 1.0), "opacity": (1.0, 1.0, 1.0), "thin_walled": False,
}

#: ND_open_pbr_surface_surfaceshader defaults (MaterialX 1.39 stdlib / bxdf/open_pbr_surface.mtlx).
OPEN_PBR_DEFAULTS: dict = {
    "base_weight": 1.0, "base_color": (0.8, 0.8, 0.8), "base_diffuse_roughness": 0.0, "base_metalness": 0.0,
    "specular_weight": 1.0, "specular_color": (1.0, 1.0, 1.0), "specular_roughness": 0.3, "specular_ior": 1.5,
    "specular_roughness_anisotropy": 0.0,
    "transmission_weight": 0.0, "transmission_color": (1.0, 1.0, 1.0), "transmission_depth": 0.0,
    "coat_weight": 0.0, "coat_color": (1.0, 1.0, 1.0), "coat_roughness": 0.0, "coat_ior": 1.6,
    "fuzz_weight": 0.0, "fuzz_color": (1.0, 1.0, 1.0), "fuzz_roughness": 0.5,
    "emission_luminance": 0.0, "emission_color": (1.0, 1.0, 1.0), "geometry_opacity": 1.0,
    "geometry_thin_walled": False,
}

#: OmniSurface / OmniSurfaceBase parameters (Omniverse OmniSurface template docs) -> standard_surface names.
OMNISURFACE_NAMES = {
    "diffuse_reflection_weight": "base", "diffuse_reflection_color": "base_color",
    "diffuse_reflection_roughness": "diffuse_roughness", "metalness": "metalness",
    "specular_reflection_weight": "specular", "specular_reflection_color": "specular_color",
    "specular_reflection_roughness": "specular_roughness", "specular_reflection_ior": "specular_IOR",
    "specular_reflection_anisotropy": "specular_anisotropy",
    "specular_transmission_weight": "transmission", "specular_transmission_color": "transmission_color",
    "specular_transmission_scattering_depth": "transmission_depth",
    "coat_weight": "coat", "coat_color": "coat_color", "coat_roughness": "coat_roughness", "coat_ior": "coat_IOR",
    "sheen_weight": "sheen", "sheen_color": "sheen_color", "sheen_roughness": "sheen_roughness",
    "emission_weight": "emission", "emission_color": "emission_color", "geometry_opacity": "opacity",
    "thin_walled": "thin_walled",
}

#: OmniSurface defaults (Omniverse OmniSurface template docs), by OmniSurface name.
OMNISURFACE_DEFAULTS: dict = {
    "diffuse_reflection_weight": 0.8, "diffuse_reflection_color": (1.0, 1.0, 1.0),
    "diffuse_reflection_roughness": 0.0, "metalness": 0.0, "specular_reflection_weight": 1.0,
    "specular_reflection_color": (1.0, 1.0, 1.0), "specular_reflection_roughness": 0.2,
    "specular_reflection_ior": 1.5, "specular_reflection_anisotropy": 0.0,
    "specular_transmission_weight": 0.0, "specular_transmission_color": (1.0, 1.0, 1.0),
    "specular_transmission_scattering_depth": 0.0, "coat_weight": 0.0, "coat_color": (1.0, 1.0, 1.0),
    "coat_roughness": 0.1, "coat_ior": 1.5, "sheen_weight": 0.0, "sheen_color": (1.0, 1.0, 1.0),
    "sheen_roughness": 0.3, "emission_weight": 0.0, "emission_color": (1.0, 1.0, 1.0),
    "emission_intensity": 1.0, "geometry_opacity": 1.0, "thin_walled": False,
}

#: OpenPBR name -> standard_surface name (same meaning; OpenPBR fuzz = sheen).
OPEN_PBR_NAMES = {
    "base_weight": "base", "base_color": "base_color", "base_diffuse_roughness": "diffuse_roughness",
    "base_metalness": "metalness", "specular_weight": "specular", "specular_color": "specular_color",
    "specular_roughness": "specular_roughness", "specular_ior": "specular_IOR",
    "specular_roughness_anisotropy": "specular_anisotropy", "transmission_weight": "transmission",
    "transmission_color": "transmission_color", "transmission_depth": "transmission_depth",
    "coat_weight": "coat", "coat_color": "coat_color", "coat_roughness": "coat_roughness", "coat_ior": "coat_IOR",
    "fuzz_weight": "sheen", "fuzz_color": "sheen_color", "fuzz_roughness": "sheen_roughness",
    "emission_luminance": "emission", "emission_color": "emission_color", "geometry_opacity": "opacity",
    "geometry_thin_walled": "thin_walled", "geometry_normal": "normal",
}


def standard_surface(r: InputReader, names: dict[str, str] | None = None) -> Lobes:
    """Autodesk Standard Surface parameters (``names``: model name -> standard_surface name) -> Lobes.

    base colour = base * base_color; F0 = specular ((IOR - 1) / (IOR + 1))^2 specular_color;
    transmission weight -> the refracting layer (index specular_IOR); opacity -> presence
    (its mean over RGB); emission radiance = emission * emission_color (OmniSurface:
    times emission_intensity; OpenPBR: emission_luminance [nits] read as radiance).
    specular_anisotropy, subsurface, thin film and the other inputs are listed.
    """
    inv = {v: k for k, v in (names or {}).items()}

    def n(std: str) -> str:
        return inv.get(std, std) if names else std

    lobes = Lobes()
    base = r.value(n("base"), 1)
    color = r.value(n("base_color"), 3)
    if isinstance(base, TexExpr):
        r.note(f"{n('base')} (texture not supported; default used)")
        base = r._default(n("base"), 1)
    lobes.base_color = _mul(color, base) if isinstance(color, TexExpr) else _mul(color, base)
    lobes.metalness = r.value(n("metalness"), 1)
    lobes.roughness = r.value(n("specular_roughness"), 1)
    lobes.diffuse_roughness = r.scalar(n("diffuse_roughness"))
    ior = r.scalar(n("specular_IOR"))
    spec = r.scalar(n("specular"))
    lobes.ior = max(ior, 1.0)
    lobes.specular_f0 = spec * f0_from_ior(lobes.ior)
    lobes.specular_tint = _clamp01(r.const(n("specular_color"), 3))
    aniso = r.scalar(n("specular_anisotropy"))
    if aniso != 0.0:
        r.note(f"{n('specular_anisotropy')} (anisotropy not supported; isotropic used)")
    lobes.transmission = r.scalar(n("transmission"))
    lobes.transmission_color = r.const(n("transmission_color"), 3)
    lobes.transmission_depth = r.scalar(n("transmission_depth"))
    lobes.thin_walled = r.flag(n("thin_walled"))
    lobes.coat = r.value(n("coat"), 1)
    lobes.coat_roughness = r.value(n("coat_roughness"), 1)
    lobes.coat_color = r.const(n("coat_color"), 3)
    lobes.coat_ior = r.scalar(n("coat_IOR"))
    lobes.sheen = r.scalar(n("sheen"))
    lobes.sheen_color = r.const(n("sheen_color"), 3)
    lobes.sheen_roughness = r.scalar(n("sheen_roughness"))
    emission = r.value(n("emission"), 1)
    ecolor = r.value(n("emission_color"), 3)
    if "emission_intensity" in r.defaults:
        emission = _mul(emission, (r.scalar("emission_intensity"),)) if not isinstance(emission, TexExpr) else emission
    if isinstance(emission, TexExpr) and isinstance(ecolor, TexExpr):
        r.note("textured emission weight and colour (colour used)")
        emission = (1.0,)
    lobes.emission = _mul(ecolor, emission) if not isinstance(emission, TexExpr) else _mul(emission, ecolor)
    if isinstance(lobes.emission, TexExpr) and len(lobes.emission.channels) == 1:
        lobes.emission = replace(lobes.emission, channels=lobes.emission.channels * 3)
    op = r.value(n("opacity"), 3)
    lobes.opacity = op.pick(0) if isinstance(op, TexExpr) else (sum(op) / len(op),)
    if not isinstance(op, TexExpr) and max(op) - min(op) > 1e-6:
        r.note(f"{n('opacity')} (coloured opacity: its mean used)")
    normal = r.value(n("normal"), 3) if r.authored(n("normal")) else None
    if isinstance(normal, TexExpr):
        lobes.normal = normal
    elif normal is not None:
        r.note(f"{n('normal')} (only a normalmap node is supported)")
    return lobes
