"""What effects a USD stage calls for, read with pxr alone (the reference for Features tests).

Independent of ``warp_rt.rendering.features`` and of the importer: lights, bound materials and
their UsdPreviewSurface inputs are read straight from the composed stage, with the
UsdPreviewSurface specification's input defaults.  Each effect comes with the set of
prim paths that justify it, so a test can check that a reason names one of them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from pxr import Usd, UsdGeom, UsdLux, UsdShade

#: Gprim schemas the renderer draws (implicit shapes are drawn analytically or tessellated).
GPRIMS = (UsdGeom.Mesh, UsdGeom.Sphere, UsdGeom.Cube, UsdGeom.Cylinder, UsdGeom.Cone, UsdGeom.Capsule,
          UsdGeom.Plane)
#: UsdPreviewSurface input defaults (the UsdPreviewSurface specification, "Inputs").
PREVIEW_DEFAULTS = {
    "diffuseColor": (0.18, 0.18, 0.18),
    "emissiveColor": (0.0, 0.0, 0.0),
    "useSpecularWorkflow": 0,
    "specularColor": (0.0, 0.0, 0.0),
    "metallic": 0.0,
    "roughness": 0.5,
    "opacity": 1.0,
    "opacityThreshold": 0.0,
    "ior": 1.5,
}
#: Name used for geometry without a bound material (warp_rt's Material.path for the default).
DEFAULT_MATERIAL = "<default>"
#: Normal-incidence reflectances strictly between 0 and this are not expected in the assets:
#: there the answer would depend on --min-weight, which this reference does not model.
AMBIGUOUS_F0 = 0.01
TEXTURE_ID = "UsdUVTexture"
#: Primvar readers feeding an input make it vary over the surface like a texture (same device path).
PRIMVAR_READER_IDS = ("UsdPrimvarReader_float", "UsdPrimvarReader_float2", "UsdPrimvarReader_float3",
                      "UsdPrimvarReader_float4", "UsdPrimvarReader_int")


#: The default light rig's light names (docs/usd.md, "Default light"), as the Features' reasons name them.
DEFAULT_HEADLIGHT = "<default headlight>"
DEFAULT_DOME = "<default dome>"


@dataclass
class Preview:
    """One UsdPreviewSurface: constant inputs, and the names of inputs fed by a UsdUVTexture."""

    path: str
    values: dict = field(default_factory=dict)
    textured: set = field(default_factory=set)

    def get(self, name: str):
        return self.values.get(name, PREVIEW_DEFAULTS[name])

    def max_f0(self) -> float:
        """Upper bound of the normal-incidence specular reflectance (textured inputs at their worst)."""
        if int(self.get("useSpecularWorkflow")):
            return 1.0 if "specularColor" in self.textured else max(self.get("specularColor"))
        ior = float(self.get("ior"))
        r = ((1.0 - ior) / (1.0 + ior)) ** 2
        diffuse = 1.0 if "diffuseColor" in self.textured else max(self.get("diffuseColor"))
        metallic = 1.0 if "metallic" in self.textured else float(self.get("metallic"))
        return max(r, r + (diffuse - r) * metallic)

    @property
    def may_be_rough(self) -> bool:  # roughness < 1 somewhere
        return "roughness" in self.textured or float(self.get("roughness")) < 1.0

    @property
    def may_be_glossy(self) -> bool:  # 0 < roughness < 1 somewhere
        return "roughness" in self.textured or 0.0 < float(self.get("roughness")) < 1.0

    @property
    def emissive(self) -> bool:
        return "emissiveColor" in self.textured or max(self.get("emissiveColor")) > 0.0

    @property
    def cut_out(self) -> bool:  # opacityThreshold > 0: opacity is a presence mask, no transmission
        return float(self.get("opacityThreshold")) > 0.0

    @property
    def translucent(self) -> bool:
        return ("opacity" in self.textured or float(self.get("opacity")) < 1.0) and not self.cut_out


@dataclass
class StageEffects:
    """Effects a stage calls for; each maps to the prim paths that call for it (empty: off)."""

    lights: set = field(default_factory=set)  # non-dome lights
    area_lights: set = field(default_factory=set)  # lights with an area or an angle
    shaped: set = field(default_factory=set)  # lights whose ShapingAPI changes the emission
    domes: set = field(default_factory=set)
    emissive: set = field(default_factory=set)  # material paths
    reflective: set = field(default_factory=set)
    specular: set = field(default_factory=set)  # any specular lobe at all (F0 > 0, clearcoat, or textures)
    glossy: set = field(default_factory=set)
    translucent: set = field(default_factory=set)
    cutouts: set = field(default_factory=set)
    textured: set = field(default_factory=set)  # material or light paths reading a texture
    materials: dict = field(default_factory=dict)  # used material path -> Preview


def _texture_fed(attr: Usd.Attribute) -> bool:
    """Whether the input's value comes from a UsdUVTexture or a primvar reader (directly or through others)."""
    seen = set()
    todo = [attr]
    while todo:
        inp = UsdShade.Input(todo.pop())
        for info in inp.GetConnectedSources()[0]:
            shader = UsdShade.Shader(info.source.GetPrim())
            key = shader.GetPath()
            if key in seen:
                continue
            seen.add(key)
            if shader.GetIdAttr().Get() == TEXTURE_ID or shader.GetIdAttr().Get() in PRIMVAR_READER_IDS:
                return True
            todo += [i.GetAttr() for i in shader.GetInputs()]
    return False


def read_preview(material: UsdShade.Material | None) -> Preview:
    """The material's UsdPreviewSurface inputs (spec defaults for no material or another shader)."""
    if material is None:
        return Preview(DEFAULT_MATERIAL)
    preview = Preview(str(material.GetPath()))
    shader = material.ComputeSurfaceSource()[0]
    if not shader or shader.GetIdAttr().Get() != "UsdPreviewSurface":
        return preview
    for inp in shader.GetInputs():
        name = inp.GetBaseName()
        if inp.HasConnectedSource():
            if _texture_fed(inp.GetAttr()):
                preview.textured.add(name)  # any input, normal and occlusion included
            continue  # other readers: the importer uses their fallback; keep the spec default here
        if name not in PREVIEW_DEFAULTS:
            continue
        value = inp.Get()
        if value is not None:
            preview.values[name] = tuple(value) if hasattr(value, "__len__") else value
    return preview


def _rendered(prim: Usd.Prim) -> bool:
    img = UsdGeom.Imageable(prim)
    return (img.ComputeVisibility() != UsdGeom.Tokens.invisible
            and img.ComputePurpose() in (UsdGeom.Tokens.default_, UsdGeom.Tokens.render))


def stage_effects(path: str) -> StageEffects:
    """Read the stage at ``path`` and list what each effect is called for by."""
    stage = Usd.Stage.Open(str(path))
    fx = StageEffects()
    for prim in stage.Traverse(Usd.TraverseInstanceProxies()):
        if prim.IsA(UsdLux.BoundableLightBase) or prim.IsA(UsdLux.NonboundableLightBase):
            if UsdGeom.Imageable(prim).ComputeVisibility() == UsdGeom.Tokens.invisible:
                continue
            p = str(prim.GetPath())
            if prim.IsA(UsdLux.DomeLight):
                fx.domes.add(p)
                tex = UsdLux.DomeLight(prim).GetTextureFileAttr().Get()
                if tex is not None and tex.path:
                    fx.textured.add(p)
                continue
            fx.lights.add(p)
            if prim.HasAPI(UsdLux.ShapingAPI):
                shaping = UsdLux.ShapingAPI(prim)
                tint = tuple(shaping.GetShapingFocusTintAttr().Get())
                ies = shaping.GetShapingIesFileAttr().Get()
                if (shaping.GetShapingConeAngleAttr().Get() < 180.0
                        or (shaping.GetShapingFocusAttr().Get() > 0.0 and tint != (1.0, 1.0, 1.0))
                        or (ies is not None and ies.resolvedPath)):
                    fx.shaped.add(p)
            if prim.IsA(UsdLux.SphereLight):
                light = UsdLux.SphereLight(prim)
                if not light.GetTreatAsPointAttr().Get() and light.GetRadiusAttr().Get() > 0.0:
                    fx.area_lights.add(p)
            elif prim.IsA(UsdLux.DistantLight):
                if UsdLux.DistantLight(prim).GetAngleAttr().Get() > 0.0:
                    fx.area_lights.add(p)
            else:  # Rect, Disk, Cylinder
                fx.area_lights.add(p)
                if prim.IsA(UsdLux.RectLight):
                    tex = UsdLux.RectLight(prim).GetTextureFileAttr().Get()
                    if tex is not None and tex.path:
                        fx.textured.add(p)
            continue
        if not any(prim.IsA(g) for g in GPRIMS) or not _rendered(prim):
            continue
        targets = [prim] + [s.GetPrim() for s in UsdShade.MaterialBindingAPI(prim).GetMaterialBindSubsets()]
        for target in targets:
            material = UsdShade.MaterialBindingAPI(target).ComputeBoundMaterial()[0]
            preview = read_preview(material if material else None)
            fx.materials.setdefault(preview.path, preview)
    for path_, m in fx.materials.items():
        f0 = m.max_f0()
        assert not 0.0 < f0 < AMBIGUOUS_F0, f"{path_}: F0 {f0} would make reflection depend on --min-weight"
        if m.emissive:
            fx.emissive.add(path_)
        if f0 > 0.0 or m.textured or getattr(m, "clearcoat", 0.0) > 0.0:
            fx.specular.add(path_)
        if m.may_be_rough and f0 > 0.0:
            fx.reflective.add(path_)
            if m.may_be_glossy:
                fx.glossy.add(path_)
        if m.translucent:
            fx.translucent.add(path_)
        if "opacity" in m.textured and m.cut_out:
            fx.cutouts.add(path_)
        if m.textured:
            fx.textured.add(path_)
    if not fx.lights and not fx.domes and not fx.emissive and not any("emissiveColor" in m.textured
                                                                      for m in fx.materials.values()):
        # nothing emits: the renderer lights the stage with its default rig (docs/usd.md, "Default light"):
        # a headlight (a DistantLight of angle 0: hard shadows) and a constant dome
        fx.lights.add(DEFAULT_HEADLIGHT)
        fx.domes.add(DEFAULT_DOME)
    return fx


def expected_flags(fx: StageEffects, integrator: str) -> dict[str, set]:
    """Feature name -> justifying paths, for default RenderSettings with ``integrator``."""
    out = {
        "lights": fx.lights,
        "environment": fx.domes,
        "emission": fx.emissive,
        "textures": fx.textured,
        "light_shaping": fx.shaped,
        "alpha_cutouts": fx.cutouts,
        "specular": fx.specular if integrator != "raycast" else set(),
    }
    traced = integrator != "raycast"
    out["shadows"] = (fx.lights | fx.emissive | (fx.domes if integrator == "path" else set())) if traced else set()
    out["soft_shadows"] = (fx.area_lights | fx.emissive) if traced else set()
    out["reflection"] = fx.reflective if traced else set()
    out["glossy"] = fx.glossy if traced else set()
    out["refraction"] = fx.translucent if traced else set()
    return out
