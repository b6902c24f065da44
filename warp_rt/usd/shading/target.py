"""The common target of every surface model: base / specular / coat / transmission / emission / opacity,
onto a Material."""

from __future__ import annotations

from dataclasses import dataclass

from ...core.scene import Material, TextureBinding
from .inputs import InputReader, TexExpr, Vec, _clamp01, f0_from_ior, ior_from_f0


# ---------------------------------------------------------------------------
# The common target: base / specular / coat / transmission / emission / opacity
# ---------------------------------------------------------------------------


@dataclass
class Lobes:
    """Model-neutral parameters, filled by each model's reader, turned into a Material by :func:`to_material`.

    Colours and weights are constants (tuples) or TexExpr.
    """

    base_color: object = (0.8, 0.8, 0.8)  # diffuse albedo / metal F0 (base * base_color)
    metalness: object = (0.0,)
    roughness: object = (0.5,)
    specular_f0: float = 0.04  # dielectric normal-incidence reflectance (specular weight folded in)
    specular_tint: Vec = (1.0, 1.0, 1.0)  # dielectric specular colour
    ior: float = 1.5  # refraction index of the transmission layer
    transmission: float = 0.0  # weight of the refracting layer
    transmission_color: Vec = (1.0, 1.0, 1.0)
    transmission_depth: float = 0.0
    thin_walled: bool = False
    coat: object = (0.0,)
    coat_roughness: object = (0.01,)
    coat_color: Vec = (1.0, 1.0, 1.0)
    coat_ior: float = 1.5
    sheen: float = 0.0
    sheen_color: Vec = (1.0, 1.0, 1.0)
    sheen_roughness: float = 0.3
    diffuse_roughness: float = 0.0
    emission: object = (0.0, 0.0, 0.0)  # radiance
    opacity: object = (1.0,)  # presence (geometric opacity): 1 - opacity passes straight through
    opacity_threshold: float = 0.0  # > 0: opacity is a cut-out mask
    normal: TexExpr | None = None  # tangent-space normal in [-1, 1]
    occlusion: object = (1.0,)


def to_material(path: str, model: str, lobes: Lobes, reader: InputReader) -> Material:
    """Lobes -> scene.Material (metallic or specular workflow, see below).

    With constant base colour and metalness the specular workflow reproduces the
    model exactly: diffuse = base (1 - metalness), F0 = f0 tint (1 - metalness) + base
    metalness.  Then the refraction index is free: ``ior`` for transmission, 1 for a
    presence-only opacity (an index-matched layer passes light straight through, as
    geometric opacity does).  With a textured base or metalness the metallic workflow
    is used and the ior carries the dielectric F0 (a non-white specular tint is noted).
    """
    values: dict = {"model": model}
    bindings: list[TextureBinding] = []
    textured_base = isinstance(lobes.base_color, TexExpr) or isinstance(lobes.metalness, TexExpr)
    presence = lobes.opacity if not isinstance(lobes.opacity, TexExpr) else None
    fractional = presence is not None and presence[0] < 1.0 and lobes.opacity_threshold <= 0.0
    transmission = min(max(lobes.transmission, 0.0), 1.0)
    if textured_base:
        values["use_specular_workflow"] = False
        if max(lobes.specular_tint) - min(lobes.specular_tint) > 1e-6:
            reader.note("specular colour with a textured base (white used)")
        f0 = lobes.specular_f0 * sum(lobes.specular_tint) / 3.0
        values["ior"] = ior_from_f0(f0) if transmission <= 0.0 else lobes.ior
        if transmission > 0.0 and abs(f0_from_ior(lobes.ior) - f0) > 1e-4:
            reader.note("specular weight with transmission and a textured base (ior's F0 used)")
        for name, v, n in (("diffuseColor", lobes.base_color, 3), ("metallic", lobes.metalness, 1)):
            if isinstance(v, TexExpr):
                bindings.append(v.binding(name))
            else:
                values["diffuse_color" if n == 3 else "metallic"] = _clamp01(v) if n == 3 else _clamp01(v)[0]
        if fractional and transmission <= 0.0:
            reader.note("fractional opacity with a textured base (rendered as a refracting layer)")
    else:
        base = _clamp01(lobes.base_color)
        m = min(max(lobes.metalness[0], 0.0), 1.0)
        f0d = [min(max(lobes.specular_f0 * t, 0.0), 1.0) for t in lobes.specular_tint]
        values["use_specular_workflow"] = True
        values["diffuse_color"] = tuple(c * (1.0 - m) for c in base)
        values["specular_color"] = tuple(f0d[k] * (1.0 - m) + base[k] * m for k in range(3))
        values["metallic"] = m
        values["ior"] = lobes.ior if transmission > 0.0 or not fractional else 1.0
    # roughness, coat
    for name, field, v in (("roughness", "roughness", lobes.roughness), ("clearcoat", "clearcoat", lobes.coat),
                           ("clearcoatRoughness", "clearcoat_roughness", lobes.coat_roughness)):
        if isinstance(v, TexExpr):
            bindings.append(v.binding(name))
        else:
            values[field] = min(max(v[0], 0.0), 1.0)
    # transmission and presence share warp_rt's one opacity input (weight of the opaque layer)
    if isinstance(lobes.opacity, TexExpr):
        bindings.append(lobes.opacity.binding("opacity"))
        values["opacity_threshold"] = max(lobes.opacity_threshold, 0.0)
        if transmission > 0.0:
            reader.note("transmission with an opacity texture (transmission ignored)")
    else:
        presence_v = min(max(presence[0], 0.0), 1.0)
        threshold = min(lobes.opacity_threshold, 1.0)
        if threshold > 0.0 and transmission <= 0.0:
            values["opacity_threshold"], values["opacity"] = threshold, presence_v  # a cut-out
        elif threshold > 0.0:
            # a transmissive cut-out: constant presence decides here, once, whether the surface is there
            if presence_v < threshold:
                values["opacity_threshold"], values["opacity"] = threshold, 0.0
            else:
                values["opacity"] = 1.0 - transmission
        elif transmission > 0.0:
            if presence_v < 1.0:
                reader.note("opacity with transmission (presence ignored)")
            values["opacity"] = 1.0 - transmission
        else:
            values["opacity"] = presence_v
    if isinstance(lobes.emission, TexExpr):
        bindings.append(lobes.emission.binding("emissiveColor"))
    else:
        values["emissive_color"] = tuple(max(x, 0.0) for x in lobes.emission)
    if isinstance(lobes.occlusion, TexExpr):
        bindings.append(lobes.occlusion.binding("occlusion"))
    if lobes.normal is not None:
        bindings.append(lobes.normal.binding("normal"))
    values.update(
        sheen=min(max(lobes.sheen, 0.0), 1.0), sheen_color=_clamp01(lobes.sheen_color),
        sheen_roughness=min(max(lobes.sheen_roughness, 0.0), 1.0), coat_color=_clamp01(lobes.coat_color),
        coat_ior=max(lobes.coat_ior, 1.0), thin_walled=bool(lobes.thin_walled),
        rough_transmission=transmission > 0.0,  # these models roughen transmission with the specular roughness
        transmission_color=_clamp01(lobes.transmission_color),
        transmission_depth=max(lobes.transmission_depth, 0.0),
        diffuse_roughness=min(max(lobes.diffuse_roughness, 0.0), 1.0),
    )
    return Material(path=path, texture_inputs=tuple(bindings), unmapped=reader.unmapped(), **values)
