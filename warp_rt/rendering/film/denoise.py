"""Denoising with Intel Open Image Denoise (``pyoidn``, the optional extra ``denoise``).

``--denoise`` (``RenderSettings.denoise``) keeps the noisy beauty unchanged and adds
the denoised image as the AOV ``denoised`` (EXR channels ``denoised.R/G/B``).  The
filter is OIDN's ``RT`` filter in HDR mode, fed the albedo and normal guides the
camera-kernel shell accumulated over the same samples (``integrators/guides.py``),
as OIDN recommends for noisy auxiliary images (``clean_aux=False``: OIDN prefilters
them).  The result is biased (it blurs what the guides do not show); it is an
accuracy-for-time knob, see ``warp-rt cost --knob denoise``.

Written on pyoidn (maintained OIDN binding) rather than by hand: OIDN is the
reference denoiser that renderers (Blender, Arnold, Mitsuba users) ship.
"""

from __future__ import annotations

import numpy as np

from ...core.errors import SettingsError


def require_oidn() -> None:
    """SettingsError naming --denoise when pyoidn is not installed."""
    try:
        import pyoidn  # noqa: F401
    except ImportError:
        raise SettingsError("--denoise needs Intel Open Image Denoise: pip install 'warp_rt[denoise]' (pyoidn)") from None


def denoise_rgb(color: np.ndarray, albedo: np.ndarray | None, normal: np.ndarray | None,
                emitted: np.ndarray | None = None, quality: str = "high") -> np.ndarray:
    """OIDN RT filter (HDR) of linear RGB ``color`` [H, W, 3] with optional guides [H, W, 3]; returns [H, W, 3] float32.

    ``albedo`` in [0, 1] and ``normal`` in [-1, 1] (world space; averages over the
    samples may be shorter than unit length, as OIDN allows).  The guides are those of
    the first hit averaged over the pixel's samples: noise-free apart from anti-aliasing,
    so they are passed as clean (``clean_aux``; measured on the Cornell box at 16 spp:
    LDR RMSE 0.0097 against 0.0099 prefiltered).  ``emitted`` [H, W, 3]: what the first
    hit emits itself; pixels that an emitter makes at least half of keep the noisy value (OIDN smears a
    small bright emitter whose edge no guide shows: the Cornell light came out 20% too
    bright and its pixels dominated the RMSE).
    """
    require_oidn()
    import pyoidn

    color = np.ascontiguousarray(np.nan_to_num(np.maximum(color, 0.0), posinf=0.0), np.float32)
    clean = albedo is not None
    albedo = None if albedo is None else np.ascontiguousarray(np.clip(albedo, 0.0, 1.0), np.float32)
    normal = None if normal is None else np.ascontiguousarray(np.clip(normal, -1.0, 1.0), np.float32)
    out = np.asarray(pyoidn.denoise(color, albedo, normal, hdr=True, clean_aux=clean, quality=quality), np.float32)
    if emitted is not None:
        lum = np.array([0.2126, 0.7152, 0.0722], np.float32)
        own = (emitted @ lum) >= 0.5 * (color @ lum)  # the emitter makes most of the pixel
        out = np.where((own & ((emitted @ lum) > 0.0))[..., None], color, out)
    return np.ascontiguousarray(out, np.float32)
