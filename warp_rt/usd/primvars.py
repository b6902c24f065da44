"""Primvar readers: ``UsdPrimvarReader_float/_float2/_float3/_float4/_int`` feeding UsdPreviewSurface inputs.

A material input connected to a primvar reader becomes a
:class:`warp_rt.core.scene.TextureBinding` with ``texture == PRIMVAR_TEXTURE``: the input's
value is the primvar ``varname`` of the drawn gprim, interpolated at the hit, else
the reader's ``fallback`` (spec fallback: zeros).  The values are stored per triangle
corner (``MeshPrototype.corner_primvars``, [T, 3, 4]) packed at the binding's
channels: a material has 4 channels for all its primvar-read inputs (a colour takes
3, a float 1: ``displayColor`` + ``displayOpacity`` fit); inputs beyond that use the
fallback, with a warning.

Interpolation (UsdGeom primvars): constant, uniform (per face), vertex and varying
(per point; varying is linear over the face, the same on a triangle mesh), and
faceVarying (per face-vertex), indexed primvars flattened; constant primvars are
inherited from ancestors (``FindPrimvarWithInheritance``).  Component conversion:
a 1-component primvar feeding a colour is broadcast, extra components are dropped,
missing ones are 0.

Implicit shapes (Sphere, Cylinder, ..., and the points of ``UsdGeom.Points``) have
no corners: a constant (or per-point) value is baked into a copy of the material
(:meth:`warp_rt.usd.materials.MaterialLibrary.index_for_constant`).

``displayColor`` / ``displayOpacity`` are USD's fallback material (as in Storm): a
gprim with no bound material but an authored displayColor or displayOpacity gets the
material :data:`DISPLAY_MATERIAL_PATH`, whose diffuseColor and opacity read them.
"""

from __future__ import annotations

import math

import numpy as np
from pxr import Usd, UsdGeom, UsdShade

from ..core.scene import PRIMVAR_TEXTURE, Material, TextureBinding, WarningLog
from .shader_values import constant_input, source_output

#: UsdPrimvarReader shader ids -> number of components of their ``result``.
READER_COMPONENTS = {
    "UsdPrimvarReader_float": 1,
    "UsdPrimvarReader_float2": 2,
    "UsdPrimvarReader_float3": 3,
    "UsdPrimvarReader_float4": 4,
    "UsdPrimvarReader_int": 1,
}

#: Channels of ``corner_primvars`` shared by a material's primvar-read inputs.
PRIMVAR_CHANNELS = 4

#: Path of the displayColor / displayOpacity fallback material (no prim of that name exists).
DISPLAY_MATERIAL_PATH = "<displayColor>"


def reader_output(shader: UsdShade.Shader, name: str) -> Usd.Attribute | None:
    """The output of a UsdPrimvarReader_* feeding input ``name`` of ``shader``, else None."""
    output = source_output(shader, name)
    if output is None:
        return None
    source = UsdShade.Shader(output.GetPrim())
    return output if str(source.GetShaderId() or "") in READER_COMPONENTS else None


def _as_components(value, n: int) -> tuple[float, ...] | None:
    """A scalar or vector value -> n floats (broadcast a scalar, pad with 0, drop extras); None if not numeric."""
    if value is None:
        return None
    try:
        items = [float(value)] if isinstance(value, (int, float)) else [float(v) for v in value]
    except (TypeError, ValueError):
        return None
    if not items or not all(math.isfinite(v) for v in items):
        return None
    if len(items) == 1:
        return tuple(items * n)
    return tuple((items + [0.0] * n)[:n])


def reader_binding(input_name: str, width: int, output_attr: Usd.Attribute, first_channel: int) -> TextureBinding:
    """The binding of one input (``width`` 3 for a colour, 1 else) read by the reader owning ``output_attr``."""
    reader = UsdShade.Shader(output_attr.GetPrim())
    varname = constant_input(reader, "varname")
    fallback = _as_components(constant_input(reader, "fallback"), width) or (0.0,) * width
    channels = tuple(range(first_channel, first_channel + width))
    packed = [0.0, 0.0, 0.0, 1.0]
    for c, v in zip(channels, fallback):
        packed[c] = v
    return TextureBinding(
        input=input_name, texture=PRIMVAR_TEXTURE, channels=channels, fallback=tuple(packed),
        primvar=str(varname) if varname is not None else "", shader=str(reader.GetPath()),
    )


def display_material(color: bool = True, opacity: bool = True) -> Material:
    """USD's fallback material: diffuseColor <- displayColor, opacity <- displayOpacity (Storm's).

    Only the authored ones are read (an opacity binding would make every such surface
    count as translucent for the features).
    """
    bindings = []
    if color:
        bindings.append(TextureBinding(input="diffuseColor", texture=PRIMVAR_TEXTURE, channels=(0, 1, 2),
                                       fallback=(0.18, 0.18, 0.18, 1.0), primvar="displayColor",
                                       shader=DISPLAY_MATERIAL_PATH))
    if opacity:
        bindings.append(TextureBinding(input="opacity", texture=PRIMVAR_TEXTURE, channels=(3,),
                                       fallback=(0.0, 0.0, 0.0, 1.0), primvar="displayOpacity",
                                       shader=DISPLAY_MATERIAL_PATH))
    return Material(path=DISPLAY_MATERIAL_PATH, texture_inputs=tuple(bindings))


def display_primvars(prim: Usd.Prim) -> tuple[bool, bool]:
    """Whether displayColor and displayOpacity are authored on the gprim (or inherited as constants)."""
    api = UsdGeom.PrimvarsAPI(prim)
    out = []
    for name in ("displayColor", "displayOpacity"):
        pv = api.FindPrimvarWithInheritance(name)
        out.append(bool(pv and pv.HasAuthoredValue()))
    return out[0], out[1]


def primvar_bindings(material: Material) -> list[TextureBinding]:
    """The material's inputs read from primvars."""
    return [b for b in material.texture_inputs if b.texture == PRIMVAR_TEXTURE]


def read_primvar(prim: Usd.Prim, name: str, time: Usd.TimeCode, inherit: bool = True) -> tuple[np.ndarray, str] | None:
    """Flattened values [N, C] float64 and interpolation of a primvar, else None (absent, not numeric, not finite).

    ``inherit``: constant primvars of ancestors count (``FindPrimvarWithInheritance``); else only the prim's own.
    """
    if not name:
        return None
    api = UsdGeom.PrimvarsAPI(prim)
    pv = api.FindPrimvarWithInheritance(name) if inherit else api.GetPrimvar(name)
    if not pv or not pv.HasValue():
        return None
    values = pv.ComputeFlattened(time)
    if values is None:
        return None
    try:
        arr = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        return None
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2 or not np.all(np.isfinite(arr)):
        return None
    return arr, str(pv.GetInterpolation())


def fit_components(values: np.ndarray, n: int) -> np.ndarray:
    """[..., C] -> [..., n]: a single component broadcast, extras dropped, missing ones 0."""
    c = values.shape[-1]
    if c == 1:
        return np.repeat(values, n, axis=-1)
    if c >= n:
        return values[..., :n]
    pad = np.zeros(values.shape[:-1] + (n - c,), values.dtype)
    return np.concatenate([values, pad], axis=-1)


def corner_primvars(
    prim: Usd.Prim, time: Usd.TimeCode, triangle_materials: np.ndarray, materials: tuple[Material, ...],
    expand, warnings: WarningLog, path: str,
) -> np.ndarray | None:
    """[T, 3, 4] float32 values of the primvars read by each triangle's material, or None when none reads any.

    Args:
        prim: the mesh.
        time: time code.
        triangle_materials: [T] material index per triangle.
        materials: the material table (indices of ``triangle_materials``).
        expand: ``expand(values [N, C], interpolation, primvar name) -> [T, 3, C] or None``
            for this mesh's triangulation (``geometry.expand_to_corners`` bound to it, after
            subdivision refinement for a subdivision surface).
        warnings: receives primvars that do not fit the mesh.
        path: prim path for the warnings.
    """
    used = np.unique(triangle_materials)
    wanted = {int(m): primvar_bindings(materials[int(m)]) for m in used}
    if not any(wanted.values()):
        return None
    out = np.zeros((len(triangle_materials), 3, PRIMVAR_CHANNELS), np.float32)
    out[:, :, 3] = 1.0
    cache: dict[str, np.ndarray | None] = {}
    for m, bindings in wanted.items():
        sel = triangle_materials == m
        for b in bindings:
            if b.primvar not in cache:
                authored = read_primvar(prim, b.primvar, time)
                corners = None
                if authored is not None:
                    corners = expand(authored[0], authored[1], b.primvar)
                    if corners is None:
                        warnings.add(f"primvars:{b.primvar} ({authored[1]}, {len(authored[0])} values) does not fit "
                                     "the mesh (primvar reader fallback used)", path)
                cache[b.primvar] = corners
            corners = cache[b.primvar]
            ch = list(b.channels)
            if corners is None:
                out[np.ix_(sel, np.arange(3), ch)] = np.asarray(b.fallback, np.float32)[ch]
            else:
                values = clamped_to_input(fit_components(corners[sel], len(ch)), b, warnings, path)
                out[np.ix_(sel, np.arange(3), ch)] = values
    return out


def clamped_to_input(values: np.ndarray, binding: TextureBinding, warnings: WarningLog, path: str) -> np.ndarray:
    """Primvar values clamped to the valid range of the input they feed (diffuseColor in [0, 1], ...),
    with one warning per primvar and input when any was outside: the rule of authored constants
    (warp_rt.usd.materials.INPUTS), so a negative displayColor cannot make negative radiance."""
    from .preview_inputs import INPUTS

    spec = next((s for s in INPUTS if s.name == binding.input), None)
    if spec is None:
        return values
    clipped = np.clip(values, spec.lo, spec.hi)
    if not np.array_equal(clipped, values):
        warnings.add(f"primvars:{binding.primvar} outside the range of {binding.input} "
                     f"[{spec.lo:g}, {spec.hi:g}] (clamped)", path)
    return clipped


def constant_value(prim: Usd.Prim, binding: TextureBinding, time: Usd.TimeCode, element: int = 0) -> tuple:
    """Value (len(channels) floats) of a primvar-read input on a gprim without corners.

    ``element`` picks the value of per-element primvars (a point of UsdGeom.Points);
    constant and uniform primvars give their first value.  The reader's fallback when absent.
    """
    authored = read_primvar(prim, binding.primvar, time)
    n = len(binding.channels)
    if authored is None or not len(authored[0]):
        return tuple(binding.fallback[c] for c in binding.channels)
    values = authored[0]
    row = values[min(element, len(values) - 1)] if authored[1] not in ("constant", "uniform") else values[0]
    return tuple(float(x) for x in fit_components(row[None], n)[0])
