"""UsdUVTexture networks -> :class:`warp_rt.core.scene.TextureBinding` and decoded :class:`warp_rt.core.scene.Texture`.

Semantics (UsdPreviewSurface specification, ``docs/spec_usdpreviewsurface.rst``):

* ``value = texel(st) * scale + bias`` per RGBA channel; 8-bit files are first mapped
  to [0, 1].  1-channel files give rgb = c0, a = 1; 2-channel files rgb = c0, a = c1;
  3-channel files a = 1.
* ``st`` (0, 0) is the lower-left corner of the image as viewed, (1, 1) the upper right.
* ``wrapS`` / ``wrapT``: black, clamp, repeat, mirror; useMetadata (the fallback) reads
  ``wrapS`` / ``wrapT`` (or OpenEXR's ``wrapmodes``) from the file and falls back to black.
* ``sourceColorSpace``: sRGB decodes the colour channels (never alpha) with the sRGB
  transfer curve; raw leaves them; auto (the fallback) is sRGB for 8-bit files with 3 or
  4 channels and raw otherwise.
* ``fallback`` is the value when the file cannot be read (warned once, never fatal).
* ``st`` connected to ``UsdPrimvarReader_float2`` (any ``varname``) possibly through
  ``UsdTransform2d`` (``result = rotate(in * scale) + translation``, rotation in degrees
  counter-clockwise).

Decoding: Pillow for 8-bit PNG/JPEG (and other 8-bit formats it reads), OpenEXR for
``.exr``, OpenImageIO for Radiance ``.hdr`` and anything deeper than 8 bits.  Files inside
a ``.usdz`` package are read through USD's asset resolver (``ArResolver.OpenAsset``), so
the resolved path ``pkg.usdz[inner.png]`` works like a plain file.
"""

from __future__ import annotations

import io
import math
import os
import tempfile
from dataclasses import dataclass

import numpy as np
from pxr import Ar, Sdf, Usd, UsdShade

from ..core.scene import Texture, TextureBinding, WarningLog, WrapMode
from .primvars import read_primvar
from .shader_values import constant_input, source_output

TEXTURE_ID = "UsdUVTexture"
PRIMVAR_READER_ID = "UsdPrimvarReader_float2"
TRANSFORM2D_ID = "UsdTransform2d"

#: UsdUVTexture output name -> RGBA channels it delivers.
OUTPUT_CHANNELS: dict[str, tuple[int, ...]] = {
    "rgb": (0, 1, 2), "rgba": (0, 1, 2, 3), "r": (0,), "g": (1,), "b": (2,), "a": (3,),
}

#: Spec fallbacks of UsdUVTexture inputs.
DEFAULT_FALLBACK = (0.0, 0.0, 0.0, 1.0)
DEFAULT_SCALE = (1.0, 1.0, 1.0, 1.0)
DEFAULT_BIAS = (0.0, 0.0, 0.0, 0.0)

_WRAP_TOKENS = {"black": WrapMode.BLACK, "clamp": WrapMode.CLAMP, "repeat": WrapMode.REPEAT,
                "mirror": WrapMode.MIRROR, "periodic": WrapMode.REPEAT}

#: Formats decoded by OpenImageIO (float images) rather than Pillow.
_OIIO_EXTENSIONS = (".hdr", ".pic", ".tif", ".tiff", ".tx", ".dpx")

#: Chain depth limit when following st connections (guards against connection cycles).
MAX_CHAIN = 16


def srgb_to_linear(c: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1 sRGB decoding of values in [0, 1] (float64 math, same shape)."""
    c = np.asarray(c, np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


# ---------------------------------------------------------------------------
# Decoding
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class DecodedImage:
    """An image before colour-space decoding: values in [0, 1] for integer files."""

    pixels: np.ndarray  # [H, W, C] float32, row 0 = top
    bits: int
    wrap: tuple[str | None, str | None]  # wrapS / wrapT metadata tokens, if any
    srgb_tagged: bool  # the file says it is sRGB (PNG sRGB chunk)


def _wrap_from_metadata(meta: dict) -> tuple[str | None, str | None]:
    s = meta.get("wrapS")
    t = meta.get("wrapT")
    modes = meta.get("wrapmodes")
    if isinstance(modes, str) and (s is None or t is None):
        parts = [p.strip() for p in modes.split(",")]
        s = s or parts[0]
        t = t or (parts[1] if len(parts) > 1 else parts[0])
    return (str(s) if s is not None else None, str(t) if t is not None else None)


def _decode_pillow(data: bytes) -> DecodedImage | None:
    """8-bit images through Pillow; None when the file is deeper than 8 bits."""
    from PIL import Image

    with Image.open(io.BytesIO(data)) as im:
        im.load()
        mode = im.mode
        info = dict(im.info)
        if mode in ("1", "L", "LA", "RGB", "RGBA"):
            img = im if mode != "1" else im.convert("L")
        elif mode == "P":
            img = im.convert("RGBA" if "transparency" in info else "RGB")
        elif mode in ("CMYK", "YCbCr", "LAB", "HSV"):
            img = im.convert("RGB")
        elif mode == "PA":
            img = im.convert("RGBA")
        else:  # I;16, I, F: deeper than 8 bits
            return None
        arr = np.asarray(img, dtype=np.float32) / 255.0
    if arr.ndim == 2:
        arr = arr[:, :, None]
    return DecodedImage(np.ascontiguousarray(arr), 8, _wrap_from_metadata(info), "srgb" in info)


def _decode_oiio(path: str) -> DecodedImage:
    import OpenImageIO as oiio

    inp = oiio.ImageInput.open(path)
    if inp is None:
        raise OSError(oiio.geterror() or "OpenImageIO cannot open the file")
    try:
        spec = inp.spec()
        arr = inp.read_image(0, 0, 0, spec.nchannels, "float")
        meta = {a.name: a.value for a in spec.extra_attribs}
        fmt = str(spec.format)
    finally:
        inp.close()
    if arr is None:
        raise OSError(oiio.geterror() or "OpenImageIO cannot read the pixels")
    arr = np.asarray(arr, np.float32).reshape(spec.height, spec.width, spec.nchannels)
    bits = {"uint8": 8, "int8": 8, "uint16": 16, "int16": 16, "half": 16}.get(fmt, 32)
    return DecodedImage(np.ascontiguousarray(arr[:, :, :4]), bits, _wrap_from_metadata(meta),
                        str(meta.get("oiio:ColorSpace", "")).lower().startswith("srgb") and bits == 8)


def _decode_exr(path: str) -> DecodedImage:
    import OpenEXR

    with OpenEXR.File(path, separate_channels=True) as f:  # pixels are valid while the file is open
        header = dict(f.header())
        chans = f.channels()
        order = [c for c in ("R", "G", "B", "A") if c in chans]
        if not order:
            order = (["Y"] + (["A"] if "A" in chans else [])) if "Y" in chans else sorted(chans)[:4]
        if not order:
            raise ValueError("no channels")
        arr = np.stack([np.array(chans[c].pixels, np.float32) for c in order], axis=-1)
        bits = 16 if chans[order[0]].pixels.dtype == np.float16 else 32
    return DecodedImage(np.ascontiguousarray(arr), bits, _wrap_from_metadata(header), False)


def read_asset_bytes(resolved: str) -> bytes:
    """Bytes of a resolved asset path, package members (``a.usdz[b.png]``) included."""
    asset = Ar.GetResolver().OpenAsset(Ar.ResolvedPath(resolved))
    if asset is None:
        raise OSError("the asset resolver cannot open it")
    return bytes(asset.GetBuffer())


def decode_image(resolved: str) -> DecodedImage:
    """Decode a texture file (see module docstring).  Raises OSError/ValueError on failure."""
    ext = os.path.splitext(resolved.rstrip("]").split("[")[-1])[1].lower()
    data = None
    if ext not in (".exr",) + _OIIO_EXTENSIONS:
        data = read_asset_bytes(resolved)
        decoded = _decode_pillow(data)
        if decoded is not None:
            return decoded
    if os.path.isfile(resolved):
        return _decode_exr(resolved) if ext == ".exr" else _decode_oiio(resolved)
    # a package member: decode a temporary copy (OpenEXR and OpenImageIO read files)
    data = data if data is not None else read_asset_bytes(resolved)
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "texture" + ext)
        with open(path, "wb") as f:
            f.write(data)
        return _decode_exr(path) if ext == ".exr" else _decode_oiio(path)


def to_linear(decoded: DecodedImage, color_space: str) -> tuple[np.ndarray, str]:
    """Apply ``sourceColorSpace`` (sRGB / raw / auto): ([H, W, C] float32 linear, resolved space)."""
    c = decoded.pixels.shape[2]
    if color_space == "auto":
        color_space = "sRGB" if decoded.bits == 8 and (c in (3, 4) or decoded.srgb_tagged) else "raw"
    if color_space != "sRGB":
        return decoded.pixels.astype(np.float32), "raw"
    out = decoded.pixels.astype(np.float64)
    colour = {1: 1, 2: 1, 3: 3, 4: 3}[c]  # alpha is never sRGB-encoded
    out[:, :, :colour] = srgb_to_linear(out[:, :, :colour])
    return out.astype(np.float32), "sRGB"


# ---------------------------------------------------------------------------
# Shader networks
# ---------------------------------------------------------------------------


def _shader_id(shader: UsdShade.Shader) -> str:
    return str(shader.GetShaderId() or "")


def _vec(value, n: int, default: tuple[float, ...]) -> tuple[float, ...]:
    if value is None:
        return default
    try:
        items = [float(value)] * n if isinstance(value, (int, float)) else [float(v) for v in value]
    except (TypeError, ValueError):
        return default
    if len(items) < n or not all(math.isfinite(v) for v in items[:n]):
        return default
    return tuple(items[:n])


def transform2d_matrix(rotation_deg: float, scale: tuple[float, float], translation: tuple[float, float]):
    """UsdTransform2d as a [2, 3] affine: st' = R(rotation) (st * scale) + translation."""
    c, s = math.cos(math.radians(rotation_deg)), math.sin(math.radians(rotation_deg))
    return ((c * scale[0], -s * scale[1], translation[0]), (s * scale[0], c * scale[1], translation[1]))


def _compose(a, b):
    """[2, 3] affine a after b."""
    m = np.array([list(a[0]), list(a[1]), [0, 0, 1]]) @ np.array([list(b[0]), list(b[1]), [0, 0, 1]])
    return (tuple(float(x) for x in m[0]), tuple(float(x) for x in m[1]))


_IDENTITY = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0))


def resolve_st(texture: UsdShade.Shader):
    """(primvar name or "", [2, 3] transform, st fallback) of a UsdUVTexture's ``st`` input.

    Follows UsdTransform2d nodes (composing their matrices) to a UsdPrimvarReader_float2.
    An unconnected ``st`` is the constant value (spec fallback (0, 0)) with no primvar.
    """
    xf = _IDENTITY
    shader, name = texture, "st"
    for _ in range(MAX_CHAIN):
        src = source_output(shader, name)
        if src is None:
            st = _vec(constant_input(shader, name), 2, (0.0, 0.0))
            return "", xf, st
        node = UsdShade.Shader(src.GetPrim())
        node_id = _shader_id(node)
        if node_id == TRANSFORM2D_ID:
            rot = constant_input(node, "rotation")
            m = transform2d_matrix(float(rot) if rot is not None else 0.0,
                                   _vec(constant_input(node, "scale"), 2, (1.0, 1.0)),
                                   _vec(constant_input(node, "translation"), 2, (0.0, 0.0)))
            xf = _compose(xf, m)
            shader, name = node, "in"
            continue
        if node_id.startswith("UsdPrimvarReader_float"):
            varname = constant_input(node, "varname")
            fallback = _vec(constant_input(node, "fallback"), 2, (0.0, 0.0))
            return (str(varname) if varname else ""), xf, fallback
        return "", xf, (0.0, 0.0)
    return "", xf, (0.0, 0.0)


def read_texcoords(prim: Usd.Prim, name: str, time: Usd.TimeCode) -> tuple[np.ndarray, str] | None:
    """Flattened float2 primvar values [N, 2] (the prim's own primvar) and interpolation, or None when absent."""
    found = read_primvar(prim, name, time, inherit=False)
    if found is None or found[0].shape[1] < 2:
        return None
    return found[0][:, :2], found[1]


# ---------------------------------------------------------------------------
# The library: decoded images shared by materials and lights
# ---------------------------------------------------------------------------


class TextureLibrary:
    """Decodes each (file, colour space) once and hands out :class:`TextureBinding` records.

    Args:
        warnings: receives one line per unreadable file (prim and path named).
    """

    def __init__(self, warnings: WarningLog) -> None:
        self._warnings = warnings
        self._textures: list[Texture] = []
        self._index: dict[tuple[str, str], int] = {}
        self._decoded: dict[str, DecodedImage | Exception] = {}
        self._failed_warned: set[tuple[str, str]] = set()

    @property
    def textures(self) -> tuple[Texture, ...]:
        return tuple(self._textures)

    def load(self, asset: Sdf.AssetPath | None, color_space: str, prim_path: str) -> tuple[int, DecodedImage | None]:
        """Index into :attr:`textures` of the decoded asset (-1 when it cannot be read, warned)."""
        authored = asset.path if asset is not None else ""
        resolved = asset.resolvedPath if asset is not None else ""
        if not authored:
            return -1, None
        if not resolved:
            self._fail(prim_path, authored, "not found")
            return -1, None
        decoded = self._decoded.get(resolved)
        if decoded is None:
            try:
                decoded = decode_image(resolved)
            except Exception as exc:  # any decoder failure is a fallback, never a crash
                decoded = exc
            self._decoded[resolved] = decoded
        if isinstance(decoded, Exception):
            self._fail(prim_path, authored, str(decoded).splitlines()[0] if str(decoded) else type(decoded).__name__)
            return -1, None
        pixels, space = to_linear(decoded, color_space if color_space in ("sRGB", "raw") else "auto")
        key = (resolved, space)
        if key not in self._index:
            self._index[key] = len(self._textures)
            self._textures.append(Texture(resolved, pixels, space, decoded.bits))
        return self._index[key], decoded

    def _fail(self, prim_path: str, authored: str, why: str) -> None:
        if (prim_path, authored) in self._failed_warned:
            return
        self._failed_warned.add((prim_path, authored))
        self._warnings.add(f"texture file cannot be read (fallback used): {authored} ({why})", prim_path)

    def binding(self, input_name: str, output_attr: Usd.Attribute) -> TextureBinding:
        """Binding of a UsdPreviewSurface input connected to a UsdUVTexture output."""
        tex = UsdShade.Shader(output_attr.GetPrim())
        shader_path = str(tex.GetPath())
        output_name = UsdShade.Utils.GetBaseNameAndType(output_attr.GetName())[0]
        channels = OUTPUT_CHANNELS.get(str(output_name), (0, 1, 2))
        color_space = constant_input(tex, "sourceColorSpace")
        index, decoded = self.load(constant_input(tex, "file"), str(color_space or "auto"), shader_path)
        wrap = []
        for name, meta in (("wrapS", 0), ("wrapT", 1)):
            token = str(constant_input(tex, name) or "useMetadata")
            if token == "useMetadata":
                token = (decoded.wrap[meta] if decoded is not None else None) or "black"
            if token not in _WRAP_TOKENS:
                self._warnings.add(f"unknown UsdUVTexture {name} {token!r} (black used)", shader_path)
            wrap.append(_WRAP_TOKENS.get(token, WrapMode.BLACK))
        primvar, xf, st_fallback = resolve_st(tex)
        return TextureBinding(
            input=input_name,
            texture=index,
            channels=channels,
            scale=_vec(constant_input(tex, "scale"), 4, DEFAULT_SCALE),
            bias=_vec(constant_input(tex, "bias"), 4, DEFAULT_BIAS),
            fallback=_vec(constant_input(tex, "fallback"), 4, DEFAULT_FALLBACK),
            wrap_s=int(wrap[0]),
            wrap_t=int(wrap[1]),
            transform=xf,
            primvar=primvar,
            st_fallback=st_fallback,
            shader=shader_path,
        )
