"""8-bit sRGB PNG preview of a Film's beauty pass."""

from __future__ import annotations

import math
import numbers
import os

import numpy as np

from .atomic import atomic_write
from ..core.errors import SettingsError
from ..core.film import Film

#: sRGB OETF (IEC 61966-2-1): linear segment below this linear value ...
SRGB_LINEAR_THRESHOLD = 0.0031308
#: ... with this slope,
SRGB_LINEAR_SLOPE = 12.92
#: and above it V = SCALE * L**(1/GAMMA) - OFFSET.
SRGB_SCALE = 1.055
SRGB_OFFSET = 0.055
SRGB_GAMMA = 2.4

#: Largest 8-bit code value.
_MAX_CODE = 255


def srgb_encode(linear: np.ndarray) -> np.ndarray:
    """Apply the exact piecewise sRGB OETF (no clamping).

    ``12.92 * x`` for ``x <= 0.0031308``, else ``1.055 * x**(1/2.4) - 0.055``.
    Negative inputs stay on the linear segment; inputs above 1 encode above 1.

    Args:
        linear: array of any shape, linear values (1 = reference white).

    Returns:
        float64 array of the same shape, encoded values.
    """
    x = np.asarray(linear, dtype=np.float64)
    power = SRGB_SCALE * np.power(np.maximum(x, SRGB_LINEAR_THRESHOLD), 1.0 / SRGB_GAMMA) - SRGB_OFFSET
    return np.where(x <= SRGB_LINEAR_THRESHOLD, SRGB_LINEAR_SLOPE * x, power)


def to_srgb8(beauty: np.ndarray, exposure: float = 0.0) -> np.ndarray:
    """Convert linear RGB(A) to 8-bit sRGB RGB.

    Args:
        beauty: [H, W, 3 or 4] linear values; alpha, if present, is ignored.
        exposure: stops; the linear RGB is multiplied by ``2**exposure``.

    Returns:
        [H, W, 3] uint8: ``floor(clamp(srgb_encode(rgb * 2**exposure), 0, 1) * 255 + 0.5)``;
        NaN maps to 0, +inf to 255.
    """
    rgb = np.asarray(beauty, dtype=np.float64)[..., :3] * (2.0**exposure)
    encoded = np.nan_to_num(srgb_encode(rgb), nan=0.0, posinf=1.0, neginf=0.0)
    return np.floor(np.clip(encoded, 0.0, 1.0) * _MAX_CODE + 0.5).astype(np.uint8)


#: The ``exposure`` value that asks for automatic exposure (see warp_rt.core.exposure).
AUTO_EXPOSURE = "auto"


def write_png(film: Film, path: str | os.PathLike, exposure: float | str = 0.0) -> None:
    """Write the beauty pass as an 8-bit sRGB RGB PNG, atomically.

    Args:
        film: the render; ``film.beauty`` is [H, W, 4] float32 linear RGBA.
        path: output ``.png`` file.
        exposure: stops of exposure compensation (0 = as rendered), or ``"auto"``: the stops
            that map the log-average luminance to middle grey 0.18
            (:func:`warp_rt.core.exposure.auto_exposure_stops`).

    Raises:
        SettingsError: ``exposure`` is not a finite number, or the output
            directory is missing or not writable (names ``path``).
    """
    from PIL import Image

    path = os.fspath(path)
    if exposure == AUTO_EXPOSURE:
        from ..core.exposure import auto_exposure_stops

        exposure = auto_exposure_stops(np.asarray(film.beauty))
    if isinstance(exposure, bool) or not isinstance(exposure, numbers.Real) or not math.isfinite(exposure):
        raise SettingsError(f"--exposure must be a finite number of stops or 'auto', got {exposure!r}")
    beauty = np.asarray(film.beauty)
    if beauty.ndim != 3 or beauty.shape[2] not in (3, 4):
        raise ValueError(f"Film.beauty must be [H, W, 4], got shape {beauty.shape}")
    image = Image.fromarray(to_srgb8(beauty, exposure))
    with atomic_write(path) as tmp:
        image.save(tmp, format="PNG")
