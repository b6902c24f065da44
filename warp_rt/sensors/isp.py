"""Image signal processor: raw Bayer mosaic [DN] -> 8-bit sRGB.

Steps, in order:
    1. black level subtraction and normalisation: 0 = black level, 1 = a saturated pixel;
    2. demosaicing with the maintained ``colour-demosaicing`` package (bilinear, Malvar 2004
       or Menon 2007), not hand-written;
    3. white balance: per-channel gains (default: the inverse of the sensor's channel
       response, normalised to green, so a grey scene stays grey);
    4. colour-correction matrix (3x3, camera RGB -> linear sRGB; default identity);
    5. digital gain, then the tone curve (``linear``: clip; ``reinhard``: x / (1 + x));
    6. the sRGB OETF and 8-bit quantisation (``warp_rt.output.png.to_srgb8``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..core.errors import SettingsError

#: Demosaicing methods -> colour_demosaicing function name.
DEMOSAIC_METHODS = {
    "bilinear": "demosaicing_CFA_Bayer_bilinear",
    "malvar2004": "demosaicing_CFA_Bayer_Malvar2004",
    "menon2007": "demosaicing_CFA_Bayer_Menon2007",
}

TONE_CURVES = ("linear", "reinhard")


@dataclass(frozen=True)
class IspParams:
    """ISP settings (the ``[isp]`` table of a sensor preset).

    Attributes:
        demosaic: "bilinear", "malvar2004" (default) or "menon2007".
        white_balance: (R, G, B) gains, or None for the inverse channel response.
        ccm: 3x3 row-major matrix applied to white-balanced camera RGB (linear sRGB out).
        gain: digital gain on the normalised linear image (1: full well -> 1.0), or "auto": the gain that
            brings the log-average luminance to middle grey 0.18 (warp_rt.core.exposure).
        tone_curve: "linear" or "reinhard".
    """

    demosaic: str = "malvar2004"
    white_balance: tuple[float, float, float] | None = None
    ccm: tuple[tuple[float, ...], ...] = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    gain: float | str = 1.0
    tone_curve: str = "linear"

    @classmethod
    def from_dict(cls, data: dict, origin: str = "isp") -> "IspParams":
        names = {f.name for f in dataclasses.fields(cls)}
        if not isinstance(data, dict):
            raise SettingsError(f"{origin}: [isp] must be a table")
        for key in data:
            if key not in names:
                raise SettingsError(f"{origin}: unknown [isp] field {key!r} (known: {', '.join(sorted(names))})")
        values = dict(data)
        if isinstance(values.get("white_balance"), list):
            values["white_balance"] = tuple(values["white_balance"])
        if isinstance(values.get("ccm"), list):
            values["ccm"] = tuple(tuple(r) if isinstance(r, list) else r for r in values["ccm"])
        if isinstance(values.get("gain"), int) and not isinstance(values.get("gain"), bool):
            values["gain"] = float(values["gain"])
        return cls(**values).validate(origin)

    def validate(self, origin: str = "isp") -> "IspParams":
        if self.demosaic not in DEMOSAIC_METHODS:
            raise SettingsError(f"{origin}: demosaic must be one of {', '.join(DEMOSAIC_METHODS)}, got {self.demosaic!r}")
        if self.tone_curve not in TONE_CURVES:
            raise SettingsError(f"{origin}: tone_curve must be one of {', '.join(TONE_CURVES)}, got {self.tone_curve!r}")
        if self.white_balance is not None:
            wb = self.white_balance
            if not (isinstance(wb, tuple) and len(wb) == 3 and all(_positive(v) for v in wb)):
                raise SettingsError(f"{origin}: white_balance must be three positive numbers, got {wb!r}")
        try:
            ccm = np.array(self.ccm, dtype=np.float64)
        except (TypeError, ValueError):
            raise SettingsError(f"{origin}: ccm must be a 3x3 matrix of numbers, got {self.ccm!r}") from None
        if ccm.shape != (3, 3) or not np.all(np.isfinite(ccm)):
            raise SettingsError(f"{origin}: ccm must be a finite 3x3 matrix, got {self.ccm!r}")
        if self.gain != "auto" and not _positive(self.gain):
            raise SettingsError(f"{origin}: gain must be a positive number or 'auto', got {self.gain!r}")
        return self


def _positive(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0.0


def white_level(sensor) -> float:
    """DN of a saturated pixel: K * full well + black level, or the ADC's top code if that is lower."""
    return min(sensor.system_gain_dn_per_e * sensor.saturation_capacity_e + sensor.black_level_dn, sensor.max_dn)


def normalise(raw: np.ndarray, sensor) -> np.ndarray:
    """[H, W] float64: (raw - black level) / (white level - black level); 1 = a saturated pixel."""
    return (np.asarray(raw, np.float64) - sensor.black_level_dn) / (white_level(sensor) - sensor.black_level_dn)


def demosaic(cfa: np.ndarray, pattern: str, method: str = "malvar2004") -> np.ndarray:
    """[H, W] mosaic -> [H, W, 3] RGB with ``colour_demosaicing`` (pattern anchored at pixel (0, 0))."""
    try:
        import colour_demosaicing
    except ImportError:
        raise SettingsError("the sensor ISP needs colour-demosaicing: pip install 'warp_rt[sensor]'") from None
    if method not in DEMOSAIC_METHODS:
        raise SettingsError(f"demosaic must be one of {', '.join(DEMOSAIC_METHODS)}, got {method!r}")
    if pattern == "mono":
        return np.repeat(np.asarray(cfa, np.float64)[..., None], 3, axis=2)
    fn = getattr(colour_demosaicing, DEMOSAIC_METHODS[method])
    return np.asarray(fn(np.asarray(cfa, np.float64), pattern), np.float64)


def white_balance_gains(sensor, isp: IspParams) -> np.ndarray:
    """[3] gains: the ISP's own, else green response / channel response."""
    if isp.white_balance is not None:
        return np.asarray(isp.white_balance, np.float64)
    resp = np.asarray(sensor.channel_response, np.float64)
    return resp[1] / resp


def process_linear(raw: np.ndarray, sensor, isp: IspParams) -> np.ndarray:
    """Raw [DN] -> [H, W, 3] float64 linear sRGB before the tone curve (steps 1-4 and the gain)."""
    rgb = demosaic(normalise(raw, sensor), sensor.cfa, isp.demosaic)
    rgb = rgb * white_balance_gains(sensor, isp)
    rgb = rgb @ np.asarray(isp.ccm, np.float64).T
    if isp.gain == "auto":
        from ..core.exposure import auto_exposure_stops

        return rgb * 2.0 ** auto_exposure_stops(rgb)
    return rgb * isp.gain


def process(raw: np.ndarray, sensor, isp: IspParams) -> np.ndarray:
    """Raw mosaic [DN] -> [H, W, 3] uint8 sRGB."""
    from ..output.png import to_srgb8

    rgb = process_linear(raw, sensor, isp)
    if isp.tone_curve == "reinhard":
        rgb = np.maximum(rgb, 0.0)
        rgb = rgb / (1.0 + rgb)
    return to_srgb8(rgb)
