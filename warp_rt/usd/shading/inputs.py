"""Reading a shader's inputs as constants or one texture (affine: a TexExpr), through MaterialX node graphs
where they are connected (inside USD, or translated from .mtlx by warp_rt.usd.mtlx), with the warnings of
what is not mapped.

One module, not two: reading an input may evaluate the node graph connected to it, whose nodes read inputs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pxr import Sdf, Usd, UsdShade

from ...core.errors import StageError
from ...core.scene import TextureBinding, WarningLog, WrapMode
from ..textures import TextureLibrary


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
