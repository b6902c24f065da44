"""Camera exposure: the USD linear exposure scale on the beauty, and the PNG preview's auto exposure.

The scale itself comes from ``UsdGeom.Camera.ComputeLinearExposureScale()`` (read by
``warp_rt.usd.camera``; not re-derived here):
``2**exposure * (exposure:time * exposure:iso / 100) / exposure:fStop**2 * exposure:responsivity``,
1 when nothing is authored.  The beauty pass is multiplied by it, as Hydra renderers do
(HdCamera::GetLinearExposureScale); AOVs are geometry and are not scaled.
"""

from __future__ import annotations

import math

import numpy as np

#: Auto exposure maps the log-average luminance of the image to this linear value
#: ("middle grey", Reinhard et al. 2002, "Photographic tone reproduction", key value a = 0.18).
AUTO_EXPOSURE_KEY = 0.18

#: Added to each luminance before the logarithm so black pixels do not send it to -inf
#: (Reinhard 2002's delta).
AUTO_EXPOSURE_DELTA = 1.0e-6

#: Rec. 709 / sRGB luminance weights of linear R, G, B.
REC709_LUMA = (0.2126, 0.7152, 0.0722)


def apply_exposure(beauty: np.ndarray, scale: float) -> np.ndarray:
    """Beauty RGB times the linear exposure scale (alpha untouched).

    Args:
        beauty: [H, W, 4] float32 linear RGBA.
        scale: linear exposure scale (>= 0).

    Returns:
        [H, W, 4] float32 (the input itself when scale is 1).
    """
    if scale == 1.0:
        return beauty
    out = np.array(beauty, dtype=np.float32, copy=True)
    out[..., :3] *= np.float32(scale)
    return out


def log_average_luminance(beauty: np.ndarray) -> float:
    """Reinhard's log-average luminance ``exp(mean(log(delta + L)))`` over finite pixels.

    Args:
        beauty: [H, W, 3 or 4] linear RGB(A).

    Returns:
        The log-average luminance (``AUTO_EXPOSURE_DELTA``-ish for an all-black image).
    """
    rgb = np.asarray(beauty, dtype=np.float64)[..., :3]
    lum = rgb @ np.asarray(REC709_LUMA)
    lum = lum[np.isfinite(lum)]
    if lum.size == 0:
        return AUTO_EXPOSURE_DELTA
    return float(np.exp(np.mean(np.log(AUTO_EXPOSURE_DELTA + np.maximum(lum, 0.0)))))


def auto_exposure_stops(beauty: np.ndarray, key: float = AUTO_EXPOSURE_KEY) -> float:
    """Stops that bring the log-average luminance to ``key`` (middle grey 0.18 by default).

    ``log2(key / L_avg)``; 0 for an image with no light (nothing to expose for).
    """
    lavg = log_average_luminance(beauty)
    if lavg <= 2.0 * AUTO_EXPOSURE_DELTA:
        return 0.0
    return math.log2(key / lavg)
