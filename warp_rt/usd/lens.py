"""Read Omniverse's lens-distortion API schemas (``omni:lensdistortion:*``) on a camera prim.

The attribute names are those of ``omni.usd.schema.omni_lens_distortion`` (OmniLensDistortion
OpenCvPinholeAPI / OpenCvFisheyeAPI / FthetaAPI / KannalaBrandtK3API ...); the schemas need not be
registered: the attributes are read by name.  A model warp_rt does not implement is reported once
in the warning summary and the camera keeps its ideal pinhole.
"""

from __future__ import annotations

from pxr import Usd

from ..core.lens import COEFF_NAMES, MODEL_TOKENS, NOMINAL_MODELS, LensDistortion, LensModel
from ..core.errors import StageError
from ..core.scene import WarningLog

PREFIX = "omni:lensdistortion"


def _get(prim: Usd.Prim, name: str, time: Usd.TimeCode, default=None):
    attr = prim.GetAttribute(name)
    if not attr:
        return default
    value = attr.Get(time)
    return default if value is None else value


def read_lens(prim: Usd.Prim, time: Usd.TimeCode, warnings: WarningLog) -> LensDistortion | None:
    """The camera's lens distortion, or None when ``omni:lensdistortion:model`` is not authored.

    Raises:
        StageError: a model whose parameters cannot make rays (names the prim and attribute).
    """
    path = str(prim.GetPath())
    token = _get(prim, f"{PREFIX}:model", time)
    if token is None or str(token) in ("", "pinhole"):
        return None
    token = str(token)
    if token not in MODEL_TOKENS:
        warnings.add(f"lens distortion model {token!r} not supported (ideal pinhole from focalLength used)", path)
        return None
    model = MODEL_TOKENS[token]
    ns = f"{PREFIX}:{token}"

    def number(name: str, default: float = 0.0) -> float:
        value = _get(prim, f"{ns}:{name}", time, default)
        try:
            return float(value)
        except (TypeError, ValueError):
            raise StageError(f"{path}: {ns}:{name} must be a number, got {value!r}") from None

    coeffs = tuple(number(n) for n in COEFF_NAMES[model])
    if model in NOMINAL_MODELS:
        w, h = number("nominalWidth", 1936.0), number("nominalHeight", 1216.0)
        centre = _get(prim, f"{ns}:opticalCenter", time, (w / 2.0, h / 2.0))
        if round(w) != w or round(h) != h:
            raise StageError(f"{path}: {ns}:nominalWidth/nominalHeight must be whole pixels, got {w}, {h}")
        if min(w, h) <= 0:
            raise StageError(f"{path}: {ns}:nominalWidth/nominalHeight must be positive, got {w}, {h}")
        f = coeffs[0] if model == LensModel.KANNALA_BRANDT_K3 else 0.0  # KB3: k0 is the focal length [px/rad]
        lens = LensDistortion(model=model, fx=f, fy=f, cx=float(centre[0]), cy=float(centre[1]),
                              image_size=(int(w), int(h)), coeffs=coeffs, max_fov=number("maxFov", 200.0), path=path)
    else:
        size = _get(prim, f"{ns}:imageSize", time)
        if size is None:
            raise StageError(f"{path}: {ns}:imageSize is required with omni:lensdistortion:model = {token!r}")
        lens = LensDistortion(model=model, fx=number("fx"), fy=number("fy"), cx=number("cx"), cy=number("cy"),
                              image_size=(int(size[0]), int(size[1])), coeffs=coeffs,
                              max_fov=number("maxFov", 360.0) if model == LensModel.OPENCV_FISHEYE else 360.0,
                              path=path)
    return lens.validate()
