"""Bound UsdPreviewSurface materials as constant :class:`warp_rt.core.scene.Material` records.

Binding: ``UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial(purpose)`` with
purpose "full" (UsdShade falls back to allPurpose bindings), so collection-based
bindings, ``bindMaterialAs`` strength and inherited bindings follow UsdShade.
Unbound prims get index 0, :data:`warp_rt.core.scene.DEFAULT_MATERIAL`.

Surface: ``UsdShade.Material.ComputeSurfaceSource("")`` (the universal
``outputs:surface``, connections followed through node graphs).  A shader whose id is
not ``UsdPreviewSurface`` (MaterialX ``ND_*``, MDL source assets, ...) or a material
with only render-context outputs (``outputs:mdl:surface``) gets the defaults and a
warning "unsupported surface shader <id> (defaults used)".

Inputs (UsdPreviewSurface spec v2.x, defaults in ``scene.Material``) are read as
constants with ``UsdShadeInput.GetValueProducingAttributes`` (so values on material
interface inputs are followed).  An input whose value comes from another shader's
output (a texture, a primvar reader, ...) is not evaluated: its value is the
source shader's authored ``inputs:fallback`` (channel picked by the output name:
rgb / r / g / b / a), else the UsdPreviewSurface default, with a warning
"texture input not supported yet (fallback used): <input>".  Inputs fed by a
``UsdPrimvarReader_*`` read the gprim's primvar (``warp_rt.usd.primvars``); a gprim with
no bound material but an authored ``displayColor`` / ``displayOpacity`` gets USD's
fallback material reading them.

With a :class:`warp_rt.usd.textures.TextureLibrary` (``load_stage`` passes one), an
input connected to a ``UsdUVTexture`` output becomes a
:class:`warp_rt.core.scene.TextureBinding` in ``Material.texture_inputs`` instead (the
constant keeps its default); ``normal`` and ``occlusion`` may be textured too.  Inputs
fed by other nodes (``UsdPrimvarReader_float3``, ...) still use the fallback rule.

Validation:
    * NaN/Inf, or a value of the wrong type (e.g. a string for a colour, a float for
      ``useSpecularWorkflow``) raise StageError naming the shader prim and input.
    * Finite values outside the valid range are clamped, with a warning
      "UsdPreviewSurface input out of range (clamped): <input>".  Ranges: colours
      diffuseColor/specularColor in [0, 1], emissiveColor >= 0; metallic, roughness,
      clearcoat, clearcoatRoughness, opacity, opacityThreshold in [0, 1]; ior >= 1
      (a surface between air and a denser medium); useSpecularWorkflow 0 or 1.
"""

from __future__ import annotations

import dataclasses
import math

from pxr import Sdf, Usd, UsdShade

from ..core.errors import StageError
from ..core.scene import DEFAULT_MATERIAL, Material, WarningLog
from . import shading
from . import primvars as pv
from .preview_inputs import INPUTS, InputSpec
from .shader_values import source_output
from .textures import TextureLibrary

PREVIEW_SURFACE_ID = "UsdPreviewSurface"
TEXTURE_ID = "UsdUVTexture"

#: Output name of a source shader -> components of its ``fallback`` it delivers.
_CHANNELS = {"rgb": slice(0, 3), "r": slice(0, 1), "g": slice(1, 2), "b": slice(2, 3), "a": slice(3, 4)}



#: Inputs that may be read from a texture (a TextureBinding) when a TextureLibrary is given.
_SPECS = {spec.name: spec for spec in INPUTS}

TEXTURABLE = frozenset(
    {"diffuseColor", "emissiveColor", "specularColor", "metallic", "roughness", "clearcoat",
     "clearcoatRoughness", "opacity", "ior", "normal", "occlusion"}
)


def shader_identity(shader: UsdShade.Shader) -> str:
    """A readable identifier: the shader id, or ``mdl:<asset>`` etc. for source assets."""
    source = shader.GetImplementationSource()
    if source == UsdShade.Tokens.sourceAsset:
        for attr in shader.GetPrim().GetAttributes():
            name = attr.GetName()
            if name.startswith("info:") and name.endswith(":sourceAsset"):
                asset = attr.Get()
                context = name[len("info:"):-len(":sourceAsset")]
                return f"{context}:{asset.path if asset is not None else '?'}"
        return "sourceAsset"
    if source == UsdShade.Tokens.sourceCode:
        return "sourceCode"
    return str(shader.GetShaderId() or "<no id>")


def _components(value, kind: str, where: str) -> list[float]:
    """Authored value -> list of floats (3 for colours, 1 else); StageError on wrong type/NaN."""
    if kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise StageError(f"{where} must be an int, got {type(value).__name__} {value!r}")
        return [float(value)]
    if isinstance(value, bool):
        raise StageError(f"{where} must be a number, got bool {value!r}")
    if isinstance(value, (int, float)):
        items = [float(value)]
    else:
        try:
            items = [float(v) for v in value]
        except (TypeError, ValueError):
            expected = "a color3f" if kind == "color" else "a float"
            raise StageError(f"{where} must be {expected}, got {value!r}") from None
    if kind == "color":
        if len(items) == 1:
            raise StageError(f"{where} must be a color3f, got a scalar {value!r}")
        if len(items) != 3:
            raise StageError(f"{where} must be a color3f, got {len(items)} components")
    elif len(items) != 1:
        raise StageError(f"{where} must be a float, got {len(items)} components")
    if not all(math.isfinite(v) for v in items):
        raise StageError(f"{where} is NaN or Inf")
    return items


class MaterialLibrary:
    """Converts each bound material once; ``materials[index_for(prim)]`` is the prim's material.

    Args:
        stage: the composed stage.
        warnings: receives unsupported shaders, textured inputs and clamped values.
        purpose: material binding purpose ("full": final-quality render).
    """

    def __init__(self, stage: Usd.Stage, warnings: WarningLog, purpose: str = UsdShade.Tokens.full,
                 textures: TextureLibrary | None = None) -> None:
        self._stage = stage
        self._textures = textures
        self._warnings = warnings
        self._purpose = purpose
        self._materials: list[Material] = [DEFAULT_MATERIAL]
        self._index: dict[Sdf.Path, int] = {}
        self._unapplied_warned: set[Sdf.Path] = set()
        self._display_index: dict[tuple[bool, bool], int] = {}
        self._baked: dict[tuple, int] = {}

    @property
    def materials(self) -> tuple[Material, ...]:
        """All converted materials; index 0 is the default material."""
        return tuple(self._materials)

    def index_for(self, prim: Usd.Prim) -> int:
        """Index into :attr:`materials` of the material bound to ``prim`` (0 if unbound)."""
        material, rel = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial(self._purpose)
        if not material:
            authored = pv.display_primvars(prim)
            if not any(authored):
                return 0
            if authored not in self._display_index:  # USD's fallback material: displayColor / displayOpacity
                self._display_index[authored] = len(self._materials)
                self._materials.append(pv.display_material(*authored))
            return self._display_index[authored]
        if rel:
            owner = rel.GetPrim()
            if not owner.HasAPI(UsdShade.MaterialBindingAPI) and owner.GetPath() not in self._unapplied_warned:
                self._unapplied_warned.add(owner.GetPath())
                self._warnings.add("material:binding without MaterialBindingAPI applied (honoured)",
                                   str(owner.GetPath()))
        # Instances of one prototype share its material prims: convert those once
        # (keyed by the prototype prim; Material.path is the first instance's path).
        mat_prim = material.GetPrim()
        key = mat_prim.GetPrimInPrototype().GetPath() if mat_prim.IsInstanceProxy() else mat_prim.GetPath()
        if key not in self._index:
            self._index[key] = len(self._materials)
            self._materials.append(self.convert(material))
        return self._index[key]

    def index_for_constant(self, prim: Usd.Prim, time: Usd.TimeCode, element: int = 0) -> int:
        """:meth:`index_for`, with primvar-read inputs baked to the gprim's value (shapes without corners).

        ``element`` picks the value of a per-point primvar (a point of UsdGeom.Points).
        Equal baked values share one material.
        """
        index = self.index_for(prim)
        mat = self._materials[index]
        bindings = pv.primvar_bindings(mat)
        if not bindings:
            return index
        values = tuple(pv.constant_value(prim, b, time, element) for b in bindings)
        key = (index, values)
        if key not in self._baked:
            fields: dict[str, object] = {}
            for b, value in zip(bindings, values):
                spec = _SPECS[b.input]
                items = list(value) * (3 if spec.kind == "color" and len(value) == 1 else 1)
                fields[spec.field] = self._clamped([float(v) for v in items], spec, mat.path)
            rest = tuple(b for b in mat.texture_inputs if b not in bindings)
            self._baked[key] = len(self._materials)
            self._materials.append(dataclasses.replace(mat, texture_inputs=rest, **fields))
        return self._baked[key]

    def mesh_light_index(self, prim: Usd.Prim, base: int, time: Usd.TimeCode) -> int:
        """Index of ``materials[base]`` emitting as the UsdLux MeshLightAPI of ``prim`` (converted once).

        The emission replaces the material's emissiveColor (warp_rt.usd.lights.mesh_light_emission);
        the surface keeps the rest of its material.
        """
        from dataclasses import replace

        from .lights import mesh_light_emission

        key = ("meshlight", prim.GetPath(), base)
        if key not in self._index:
            emission = mesh_light_emission(prim, time, self._warnings)
            self._index[key] = len(self._materials)
            self._materials.append(replace(self._materials[base], emissive_color=tuple(float(c) for c in emission),
                                           path=f"{self._materials[base].path}<MeshLightAPI {prim.GetPath()}>"))
        return self._index[key]

    # -- conversion ---------------------------------------------------------

    def convert(self, material: UsdShade.Material) -> Material:
        """UsdShade.Material -> scene.Material (see module docstring)."""
        path = str(material.GetPath())
        # MDL / MaterialX / RenderMan surfaces (render contexts first, then the universal output)
        shaders = shading.surface_shaders(material)
        for candidate in shaders:
            if shader_identity(candidate) == PREVIEW_SURFACE_ID:
                break
            converted = shading.convert_shader(candidate, path, self._warnings, self._textures)
            if converted is not None:
                return converted
        shader, _, _ = material.ComputeSurfaceSource("")
        if not shader:
            ids = []
            for output in material.GetSurfaceOutputs():
                for source_info in output.GetConnectedSources()[0]:
                    ids.append(shader_identity(UsdShade.Shader(source_info.source.GetPrim())))
            if ids:
                self._warnings.add(f"unsupported surface shader {ids[0]} (defaults used)", path)
                return Material(path=path, model=f"unsupported {ids[0]} (defaults)")
            self._warnings.add("material has no surface shader (defaults used)", path)
            return Material(path=path, model="no surface shader (defaults)")
        identity = shader_identity(shader)
        if identity != PREVIEW_SURFACE_ID:
            self._warnings.add(f"unsupported surface shader {identity} (defaults used)", path)
            return Material(path=path, model=f"unsupported {identity} (defaults)")

        values: dict[str, object] = {}
        bindings = []
        channel = 0
        for spec in INPUTS:
            reader = pv.reader_output(shader, spec.name)
            if reader is not None:
                width = 3 if spec.kind == "color" else 1
                if channel + width <= pv.PRIMVAR_CHANNELS:
                    bindings.append(pv.reader_binding(spec.name, width, reader, channel))
                    channel += width
                    continue
                self._warnings.add(f"more than {pv.PRIMVAR_CHANNELS} primvar-read channels in one material "
                                   f"(reader fallback used): {spec.name}", path)
            binding = self._texture_binding(shader, spec.name)
            if binding is not None:
                bindings.append(binding)
                continue
            value = self._read_input(shader, spec, path)
            if value is not None:
                values[spec.field] = value
        normal = self._texture_binding(shader, "normal")
        if normal is not None:
            bindings.append(normal)
        self._warn_ignored_inputs(shader, material, path, normal_done=normal is not None)
        return Material(path=path, texture_inputs=tuple(bindings), **values)

    def _texture_binding(self, shader: UsdShade.Shader, name: str):
        """A TextureBinding when ``name`` is fed by a UsdUVTexture and textures are read, else None."""
        if self._textures is None or name not in TEXTURABLE:
            return None
        output = source_output(shader, name)
        if output is None or shader_identity(UsdShade.Shader(output.GetPrim())) != TEXTURE_ID:
            return None
        return self._textures.binding(name, output)

    def _read_input(self, shader: UsdShade.Shader, spec: InputSpec, material_path: str):
        """Constant value of one input for ``scene.Material``, or None for the default."""
        shader_input = shader.GetInput(spec.name)
        if not shader_input:
            return None
        producers = shader_input.GetValueProducingAttributes()
        if not producers:
            return None
        attr = producers[0]
        where = f"{shader.GetPath()}: inputs:{spec.name}"
        if UsdShade.Utils.GetType(attr.GetName()) == UsdShade.AttributeType.Output:
            items = self._connected_fallback(attr, spec, where, material_path)
            if items is None:
                return None
        else:
            value = attr.Get()
            if value is None:
                return None
            items = _components(value, spec.kind, where)
        return self._clamped(items, spec, material_path)

    def _connected_fallback(self, output_attr: Usd.Attribute, spec: InputSpec, where: str, material_path: str):
        """Fallback of the shader feeding an input (components), or None; warns."""
        source = UsdShade.Shader(output_attr.GetPrim())
        source_id = shader_identity(source)
        if source_id == TEXTURE_ID:
            self._warnings.add(f"texture input not supported yet (fallback used): {spec.name}", material_path)
        else:
            self._warnings.add(f"input connected to {source_id} not supported yet (fallback used): {spec.name}",
                               material_path)
        fallback = source.GetInput("fallback")
        if not fallback:
            return None
        producers = fallback.GetValueProducingAttributes()
        if not producers or UsdShade.Utils.GetType(producers[0].GetName()) == UsdShade.AttributeType.Output:
            return None
        value = producers[0].Get()
        if value is None:
            return None
        fallback_where = f"{source.GetPath()}: inputs:fallback"
        try:
            items = [float(value)] if isinstance(value, (int, float)) else [float(v) for v in value]
        except (TypeError, ValueError):
            raise StageError(f"{fallback_where} must be numeric, got {value!r}") from None
        output_name = UsdShade.Utils.GetBaseNameAndType(output_attr.GetName())[0]
        channels = _CHANNELS.get(output_name)
        if channels is not None and len(items) >= channels.stop:
            items = items[channels]
        if spec.kind == "color":
            items = items * 3 if len(items) == 1 else items[:3]
            if len(items) != 3:
                raise StageError(f"{fallback_where} has {len(items)} components; {spec.name} needs 3")
        else:
            items = items[:1]
        if spec.kind == "int":
            items = [float(round(items[0]))]
        if not all(math.isfinite(v) for v in items):
            raise StageError(f"{fallback_where} is NaN or Inf")
        return items

    def _clamped(self, items: list[float], spec: InputSpec, material_path: str):
        clamped = [min(max(v, spec.lo), spec.hi) for v in items]
        if clamped != items:
            self._warnings.add(f"UsdPreviewSurface input out of range (clamped): {spec.name}", material_path)
        if spec.kind == "color":
            return tuple(clamped)
        if spec.kind == "int":
            return bool(clamped[0])
        return clamped[0]

    def _warn_ignored_inputs(self, shader: UsdShade.Shader, material: UsdShade.Material, material_path: str,
                             normal_done: bool = False) -> None:
        normal = shader.GetInput("normal")
        if normal and normal.HasConnectedSource() and not normal_done:
            self._warnings.add("normal map not supported yet (ignored)", material_path)
        displacement = shader.GetInput("displacement")
        if displacement and (displacement.HasConnectedSource() or displacement.GetAttr().HasAuthoredValue()):
            self._warnings.add("displacement not supported (ignored)", material_path)
