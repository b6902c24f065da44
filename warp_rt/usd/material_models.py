"""Surface models other than UsdPreviewSurface, mapped by parameters onto :class:`warp_rt.core.scene.Material`.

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

import math
import os
from dataclasses import dataclass, replace

from pxr import Sdf, Usd, UsdShade

from ..core.errors import StageError
from ..core.scene import NOT_RENDERED, Material, TextureBinding, WarningLog, WrapMode  # noqa: F401 - re-exported
from .textures import TEXTURE_ID, TextureLibrary, _shader_id, resolve_st


#: MDL luminance weights (``math::luminance``: Rec. 709 / sRGB primaries).
LUMINANCE = (0.212671, 0.715160, 0.072169)

#: MDL texture lookups repeat by default (``tex::wrap_repeat``); MaterialX image address mode
#: names -> WrapMode.
_MTLX_WRAP = {"periodic": WrapMode.REPEAT, "clamp": WrapMode.CLAMP, "mirror": WrapMode.MIRROR,
              "constant": WrapMode.BLACK}

_IDENTITY_XF = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0))

Vec = tuple[float, ...]


# ---------------------------------------------------------------------------
# Values: constants or one texture, affine
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class TexExpr:
    """A texture-valued input: value = texel[channels] * scale + bias (RGBA positions of the texel).

    ``channels`` are the texel components the value reads (3 for a colour, 1 for a
    scalar); ``scale`` / ``bias`` are indexed by texel component, as in
    :class:`warp_rt.core.scene.TextureBinding`.
    """

    texture: int
    channels: tuple[int, ...]
    scale: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    bias: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    wrap_s: int = WrapMode.REPEAT
    wrap_t: int = WrapMode.REPEAT
    transform: tuple = _IDENTITY_XF
    primvar: str = "st"
    shader: str = ""

    def affine(self, mul: Vec, add: Vec) -> "TexExpr":
        """value * mul + add, per delivered component (mul/add of len(channels) or 1)."""
        scale, bias = list(self.scale), list(self.bias)
        for k, c in enumerate(self.channels):
            m = mul[k] if len(mul) > 1 else mul[0]
            a = add[k] if len(add) > 1 else add[0]
            scale[c] *= m
            bias[c] = bias[c] * m + a
        return replace(self, scale=tuple(scale), bias=tuple(bias))

    def pick(self, component: int) -> "TexExpr":
        """One component of a colour expression, as a scalar."""
        return replace(self, channels=(self.channels[min(component, len(self.channels) - 1)],))

    def binding(self, input_name: str) -> TextureBinding:
        return TextureBinding(input=input_name, texture=self.texture, channels=self.channels, scale=self.scale,
                              bias=self.bias, wrap_s=int(self.wrap_s), wrap_t=int(self.wrap_t),
                              transform=self.transform, primvar=self.primvar, shader=self.shader)


def _mul(v, k: Vec):
    """v * k (k a constant of 1 or len(v) components)."""
    if isinstance(v, TexExpr):
        return v.affine(k, (0.0,))
    if len(k) == 1:
        return tuple(x * k[0] for x in v)
    if len(v) == 1:
        return tuple(v[0] * x for x in k)
    return tuple(a * b for a, b in zip(v, k))


def _add(v, k: Vec):
    if isinstance(v, TexExpr):
        return v.affine((1.0,), k)
    if len(k) == 1:
        return tuple(x + k[0] for x in v)
    return tuple(a + b for a, b in zip(v, k))


def _lerp_const(a: Vec, b: Vec, t: float) -> Vec:
    return tuple(x * (1.0 - t) + y * t for x, y in zip(a, b))


def _clamp01(v: Vec) -> Vec:
    return tuple(min(max(x, 0.0), 1.0) for x in v)


def ior_from_f0(f0: float) -> float:
    """Index whose normal-incidence reflectance ((n - 1) / (n + 1))^2 is f0 (f0 in [0, 1))."""
    s = math.sqrt(min(max(f0, 0.0), 0.999999))
    return (1.0 + s) / (1.0 - s)


def f0_from_ior(ior: float) -> float:
    r = (ior - 1.0) / (ior + 1.0)
    return r * r


# ---------------------------------------------------------------------------
# Reading one shader's inputs
# ---------------------------------------------------------------------------


def _floats(value) -> list[float] | None:
    if value is None or isinstance(value, (str, bool, Sdf.AssetPath)):
        return None if not isinstance(value, bool) else [float(value)]
    if isinstance(value, (int, float)):
        return [float(value)]
    try:
        return [float(x) for x in value]
    except (TypeError, ValueError):
        return None


class InputReader:
    """Reads a shader's inputs as constants or :class:`TexExpr`, and remembers what it read.

    Args:
        shader: the surface shader.
        model: the model name (for warnings).
        material_path: the material prim path (warnings are filed under it).
        warnings: the stage's warning log.
        textures: decodes texture files; None: textures are not read (listed as unmapped).
        defaults: input name -> default value (a tuple of floats, a bool or a str).
    """

    def __init__(self, shader: UsdShade.Shader, model: str, material_path: str, warnings: WarningLog,
                 textures: TextureLibrary | None, defaults: dict) -> None:
        self.shader = shader
        self.model = model
        self.path = material_path
        self.warnings = warnings
        self.textures = textures
        self.defaults = defaults
        self.read: set[str] = set()
        self.notes: list[str] = []

    # -- bookkeeping ------------------------------------------------------

    def note(self, text: str) -> None:
        """An input not mapped or approximated: listed in Material.unmapped and warned once."""
        if text not in self.notes:
            self.notes.append(text)
            self.warnings.add(f"{self.model} input not mapped: {text}", self.path)

    def authored(self, name: str) -> bool:
        inp = self.shader.GetInput(name)
        return bool(inp) and _has_value(inp)

    def unmapped(self) -> tuple[str, ...]:
        """Authored inputs never read, plus the notes."""
        extra = []
        for inp in self.shader.GetInputs():
            name = inp.GetBaseName()
            if name in self.read or not _has_value(inp):
                continue
            extra.append(name)
        for name in sorted(extra):
            self.note(f"{name} (not mapped)")
        return tuple(self.notes)

    # -- values -----------------------------------------------------------

    def _producer(self, name: str):
        inp = self.shader.GetInput(name)
        if not inp:
            return None
        producers = inp.GetValueProducingAttributes()
        return producers[0] if producers else None

    def raw(self, name: str):
        """The authored constant (any type), or the default."""
        self.read.add(name)
        attr = self._producer(name)
        if attr is None or UsdShade.Utils.GetType(attr.GetName()) == UsdShade.AttributeType.Output:
            return self.defaults.get(name)
        value = attr.Get()
        return self.defaults.get(name) if value is None else value

    def flag(self, name: str) -> bool:
        v = self.raw(name)
        if isinstance(v, str):
            return v.lower() in ("true", "1")
        f = _floats(v)
        return bool(f and f[0] != 0.0)

    def const(self, name: str, n: int) -> Vec:
        """A constant of n components (a connected input: its network's constant, else the default)."""
        v = self.value(name, n)
        if isinstance(v, TexExpr):
            self.note(f"{name} (texture not supported here; default used)")
            return self._default(name, n)
        return v

    def scalar(self, name: str) -> float:
        return self.const(name, 1)[0]

    def _default(self, name: str, n: int) -> Vec:
        d = self.defaults.get(name, 0.0)
        f = _floats(d) or [0.0]
        return tuple(f * n)[:n] if len(f) == 1 else tuple(f[:n])

    def value(self, name: str, n: int):
        """Constant (n floats) or TexExpr of one input.

        Raises:
            StageError: NaN/Inf or a value of the wrong type (as for UsdPreviewSurface inputs),
                naming the prim and input.
        """
        self.read.add(name)
        attr = self._producer(name)
        if attr is None:
            return self._default(name, n)
        if UsdShade.Utils.GetType(attr.GetName()) == UsdShade.AttributeType.Output:
            v = evaluate_output(attr, n, self)
            return self._default(name, n) if v is None else v
        value = attr.Get()
        if value is None:
            return self._default(name, n)
        f = _floats(value)
        where = f"{attr.GetPrim().GetPath()}: {attr.GetName()}"
        if f is None or len(f) not in (1, n):
            raise StageError(f"{where} must be {'a float' if n == 1 else f'{n} floats'}, got {value!r}")
        if not all(math.isfinite(x) for x in f):
            raise StageError(f"{where} is NaN or Inf")
        return tuple(f * n) if len(f) == 1 and n > 1 else tuple(f[:n])

    def texture(self, name: str, n: int, color_space_default: str = "auto") -> TexExpr | None:
        """An MDL ``texture_2d`` (asset-valued) input, or None when unset/unreadable (constants used)."""
        self.read.add(name)
        attr = self._producer(name)
        if attr is None or UsdShade.Utils.GetType(attr.GetName()) == UsdShade.AttributeType.Output:
            return None
        asset = attr.Get()
        if not isinstance(asset, Sdf.AssetPath) or not asset.path:
            return None
        if self.textures is None:
            self.note(f"{name} (textures not read)")
            return None
        cs = _color_space(attr, color_space_default)
        index, _ = self.textures.load(asset, cs, str(self.shader.GetPath()))
        if index < 0:
            return None
        channels = (0, 1, 2) if n == 3 else (0,)
        return TexExpr(index, channels, shader=str(self.shader.GetPath()))


def _has_value(inp: UsdShade.Input) -> bool:
    """Whether an input has a value or a node upstream (an interface input declared without a value: no)."""
    for attr in inp.GetValueProducingAttributes():
        if UsdShade.Utils.GetType(attr.GetName()) == UsdShade.AttributeType.Output or attr.HasAuthoredValue():
            return True
    return False


def _color_space(attr: Usd.Attribute, default: str) -> str:
    cs = str(attr.GetColorSpace() or "") if hasattr(attr, "GetColorSpace") else ""
    low = cs.lower()
    if low in ("srgb", "srgb_texture", "srgb_rec709", "g22_rec709"):
        return "sRGB"
    if low in ("raw", "lin_rec709", "linear", "lin_srgb", "scene-linear rec.709-srgb", "acescg", "lin_ap1"):
        return "raw"
    return default


# ---------------------------------------------------------------------------
# MaterialX node graphs (inside USD, or translated from .mtlx by warp_rt.usd.mtlx)
# ---------------------------------------------------------------------------

#: Longest chain of nodes followed from a surface input.
MAX_NODES = 32


def _node_id(shader: UsdShade.Shader) -> str:
    return str(shader.GetShaderId() or "")


def _node_family(node_id: str) -> str:
    """ND_image_color3 -> image; ND_multiply_color3FA -> multiply; UsdUVTexture -> UsdUVTexture."""
    if not node_id.startswith("ND_"):
        return node_id
    parts = node_id[3:].split("_")
    return "_".join(parts[:-1]) if len(parts) > 1 else parts[0]


def evaluate_output(output_attr: Usd.Attribute, n: int, reader: InputReader, depth: int = 0):
    """Value of a node output as a constant (n floats) or a TexExpr; None (noted) when not supported."""
    node = UsdShade.Shader(output_attr.GetPrim())
    node_id = _node_id(node)
    family = _node_family(node_id)
    where = f"{node.GetPath().name} ({node_id or 'no id'})"
    if depth > MAX_NODES:
        reader.note(f"node graph deeper than {MAX_NODES} nodes at {where}; default used")
        return None
    sub = _SubReader(node, reader, depth)
    if family in ("constant", "dot"):
        return sub.value("value" if family == "constant" else "in", n)
    if family in ("image", "tiledimage"):
        return _image(node, family, n, reader, sub)
    if node_id in ("UsdUVTexture", "ND_UsdUVTexture"):
        return _uv_texture(node, output_attr, n, reader)
    if family == "multiply":
        a, b = sub.value("in1", n), sub.value("in2", n)
        return _combine(a, b, "multiply", where, reader)
    if family == "add":
        a, b = sub.value("in1", n), sub.value("in2", n)
        return _combine(a, b, "add", where, reader)
    if family == "mix":
        fg, bg, mix = sub.value("fg", n), sub.value("bg", n), sub.value("mix", 1)
        if isinstance(mix, TexExpr):
            reader.note(f"textured mix amount at {where}; default used")
            return None
        t = mix[0]
        if isinstance(fg, TexExpr) and isinstance(bg, TexExpr):
            reader.note(f"mix of two textures at {where}; default used")
            return None
        if isinstance(fg, TexExpr):
            return fg.affine((t,), tuple(x * (1.0 - t) for x in bg))
        if isinstance(bg, TexExpr):
            return bg.affine((1.0 - t,), tuple(x * t for x in fg))
        return _lerp_const(bg, fg, t)
    if family == "normalmap":
        v = sub.value("in", 3)
        scale = sub.value("scale", 1)
        s = scale[0] if not isinstance(scale, TexExpr) else 1.0
        if isinstance(v, TexExpr):
            return v.affine((2.0 * s, 2.0 * s, 2.0), (-s, -s, -1.0))
        return None
    if family in ("convert", "extract"):
        if family == "extract":
            v = sub.value("in", 4)
            k = int(sub.value("index", 1)[0]) if not isinstance(sub.value("index", 1), TexExpr) else 0
            return v.pick(k) if isinstance(v, TexExpr) else (v[min(k, len(v) - 1)],)
        v = sub.value("in", n)
        return v
    reader.note(f"node {where} not supported; default used")
    return None


class _SubReader(InputReader):
    """Reads a node's inputs (node defaults: none, so a missing input is 0 except known ones)."""

    _NODE_DEFAULTS = {"in2": 1.0, "mix": 0.0, "scale": 1.0, "uvtiling": (1.0, 1.0), "uvoffset": (0.0, 0.0),
                      "realworldimagesize": (1.0, 1.0), "realworldtilesize": (1.0, 1.0),
                      "default": 0.0, "index": 0.0}

    def __init__(self, node: UsdShade.Shader, parent: InputReader, depth: int) -> None:
        super().__init__(node, parent.model, parent.path, parent.warnings, parent.textures, self._NODE_DEFAULTS)
        self.parent = parent
        self.depth = depth
        self.notes = parent.notes  # shared list: notes reach the material

    def note(self, text: str) -> None:
        self.parent.note(text)

    def value(self, name: str, n: int):
        attr = self._producer(name)
        if attr is not None and UsdShade.Utils.GetType(attr.GetName()) == UsdShade.AttributeType.Output:
            return evaluate_output(attr, n, self.parent, self.depth + 1)
        return super().value(name, n)


def _combine(a, b, op: str, where: str, reader: InputReader):
    if a is None or b is None:
        return None
    if isinstance(a, TexExpr) and isinstance(b, TexExpr):
        reader.note(f"{op} of two textures at {where}; default used")
        return None
    if isinstance(b, TexExpr):
        a, b = b, a
    return _mul(a, b) if op == "multiply" else _add(a, b)


def _texcoord(node: UsdShade.Shader, reader: InputReader, depth: int) -> tuple[str, tuple]:
    """(primvar, [2, 3] affine) of a MaterialX image's texcoord input."""
    inp = node.GetInput("texcoord")
    xf = _IDENTITY_XF
    if not inp:
        return "st", xf
    producers = inp.GetValueProducingAttributes()
    if not producers or UsdShade.Utils.GetType(producers[0].GetName()) != UsdShade.AttributeType.Output:
        return "st", xf
    src = UsdShade.Shader(producers[0].GetPrim())
    fam = _node_family(_node_id(src))
    if fam == "texcoord":
        index = src.GetInput("index")
        k = int(index.Get() or 0) if index else 0
        return ("st" if k == 0 else f"st{k}"), xf
    if fam in ("geompropvalue", "UsdPrimvarReader"):
        name = src.GetInput("geomprop") or src.GetInput("varname")
        v = name.Get() if name else None
        return (str(v) if v else "st"), xf
    if _node_id(src).startswith("UsdPrimvarReader"):
        name = src.GetInput("varname")
        v = name.Get() if name else None
        return (str(v) if v else "st"), xf
    reader.note(f"texcoord from {src.GetPath().name} ({_node_id(src)}) not supported; st used")
    return "st", xf


def _image(node: UsdShade.Shader, family: str, n: int, reader: InputReader, sub: InputReader):
    file_in = node.GetInput("file")
    asset = file_in.Get() if file_in else None
    default = sub.value("default", n)
    default = default if not isinstance(default, TexExpr) else tuple([0.0] * n)
    if not isinstance(asset, Sdf.AssetPath) or not asset.path:
        return default
    if reader.textures is None:
        reader.note(f"{node.GetPath().name} (textures not read)")
        return default
    cs = _color_space(file_in.GetAttr(), "raw")
    index, _ = reader.textures.load(asset, cs, str(node.GetPath()))
    if index < 0:
        return default
    primvar, xf = _texcoord(node, reader, 0)
    if family == "tiledimage":
        tiling = sub.const("uvtiling", 2)
        offset = sub.const("uvoffset", 2)
        image_size = sub.const("realworldimagesize", 2)
        tile_size = sub.const("realworldtilesize", 2)
        # NG_tiledimage (MaterialX stdlib_ng.mtlx): (texcoord * uvtiling - uvoffset)
        # / realworldimagesize * realworldtilesize (their distance units are not converted)
        k = [tile_size[i] / image_size[i] if image_size[i] != 0.0 else 1.0 for i in range(2)]
        xf = ((tiling[0] * k[0], 0.0, -offset[0] * k[0]), (0.0, tiling[1] * k[1], -offset[1] * k[1]))
    wraps = []
    for name in ("uaddressmode", "vaddressmode"):
        inp = node.GetInput(name)
        token = str(inp.Get()) if inp and inp.Get() is not None else "periodic"
        wraps.append(_MTLX_WRAP.get(token, WrapMode.REPEAT))
    channels = (0, 1, 2) if n >= 3 else (0,)
    return TexExpr(index, channels, wrap_s=int(wraps[0]), wrap_t=int(wraps[1]), transform=xf, primvar=primvar,
                   shader=str(node.GetPath()))


def _uv_texture(node: UsdShade.Shader, output_attr: Usd.Attribute, n: int, reader: InputReader):
    """A UsdUVTexture feeding a non-preview shader: the preview-surface texture reader's binding."""
    if reader.textures is None:
        reader.note(f"{node.GetPath().name} (textures not read)")
        return None
    b = reader.textures.binding("diffuseColor", output_attr)
    if b.texture < 0:
        return tuple(b.fallback[b.channels[0]: b.channels[0] + n]) if n > 1 else (b.fallback[b.channels[0]],)
    channels = b.channels if n >= 3 else b.channels[:1]
    return TexExpr(b.texture, channels, b.scale, b.bias, b.wrap_s, b.wrap_t, b.transform, b.primvar or "st",
                   b.shader)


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
    if model == "OmniPBR":
        r = InputReader(shader, model, material_path, warnings, textures, OMNIPBR_DEFAULTS)
        for name in OMNIPBR_TEXTURES:
            r.defaults.setdefault(name, None)
        lobes = omnipbr(r, variant)
    elif model == "OmniGlass":
        r = InputReader(shader, model, material_path, warnings, textures, OMNIGLASS_DEFAULTS)
        lobes = omniglass(r, variant)
    elif model == "OmniSurface":
        r = InputReader(shader, model, material_path, warnings, textures, OMNISURFACE_DEFAULTS)
        lobes = standard_surface(r, OMNISURFACE_NAMES)
    elif model == "MaterialX standard_surface":
        r = InputReader(shader, model, material_path, warnings, textures, STANDARD_SURFACE_DEFAULTS)
        lobes = standard_surface(r)
    elif model == "MaterialX open_pbr_surface":
        r = InputReader(shader, model, material_path, warnings, textures, OPEN_PBR_DEFAULTS)
        lobes = standard_surface(r, OPEN_PBR_NAMES)
    elif model == "MaterialX gltf_pbr":
        r = InputReader(shader, model, material_path, warnings, textures, GLTF_PBR_DEFAULTS)
        lobes = gltf_pbr(r)
    elif model == "MaterialX UsdPreviewSurface":
        r = InputReader(shader, model, material_path, warnings, textures, MTLX_PREVIEW_DEFAULTS)
        out = mtlx_preview(r)
        return Material(path=material_path, model=model, texture_inputs=tuple(out["bindings"]),
                        unmapped=r.unmapped(), **out["values"])
    elif model == "RenderMan PxrSurface":
        r = InputReader(shader, model, material_path, warnings, textures, PXR_SURFACE_DEFAULTS)
        lobes = pxr_surface(r)
    else:
        r = InputReader(shader, model, material_path, warnings, textures, PXR_DISNEY_DEFAULTS)
        lobes = pxr_disney(r)
    return to_material(material_path, model, lobes, r)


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
