"""Host side of the device film: allocate the FilmBuffers of a render and copy them back.

Disabled AOVs get a 1x1 array so every kernel variant has the same signature
(``warp_rt.rendering.film.device.FilmBuffers``).
"""

from __future__ import annotations

import numpy as np
import warp as wp

from .device import FilmBuffers
from ...core.settings import AOV_CHANNELS

_DTYPES = {
    "distance_to_image_plane": float,
    "distance_to_camera": float,
    "normals": wp.vec3,
    "albedo": wp.vec3,
    "position": wp.vec3,
    "instance_id": wp.uint32,
    "semantic_id": wp.uint32,
    "variance": float,
    "occlusion": float,
}


def allocate_film(width: int, height: int, aovs: tuple[str, ...], device: str, guides: bool = False) -> FilmBuffers:
    """Zeroed buffers for the beauty pass and the requested AOVs (and the denoiser guides with ``guides``).
    Every AOV's with ``$WARP_RT_ALL_EFFECTS_KERNEL=1`` (its general kernel writes them all)."""
    from ..features import general_kernels

    if general_kernels():
        aovs = tuple(_DTYPES)
    buf = FilmBuffers()
    buf.beauty = wp.zeros((height, width), dtype=wp.vec4, device=device)
    for name, dtype in _DTYPES.items():
        # variance: every integrator's shell adds to it (progressive error estimate)
        shape = (height, width) if name in aovs or name == "variance" else (1, 1)
        setattr(buf, name, wp.zeros(shape, dtype=dtype, device=device))
    guide_shape = (height, width) if guides else (1, 1)
    buf.guide_albedo = wp.zeros(guide_shape, dtype=wp.vec3, device=device)
    buf.guide_normal = wp.zeros(guide_shape, dtype=wp.vec3, device=device)
    buf.guide_emission = wp.zeros(guide_shape, dtype=wp.vec3, device=device)
    return buf


_GUIDES = ("guide_albedo", "guide_normal", "guide_emission")


def clear_film(buf: FilmBuffers) -> FilmBuffers:
    """Zero every buffer of ``buf`` in place (a film reused for another launch: warp_rt.live's captures), as
    :func:`allocate_film` leaves them; returns ``buf``."""
    for name in ("beauty", *_DTYPES, *_GUIDES):
        getattr(buf, name).zero_()
    return buf


def film_to_numpy(buf: FilmBuffers, aovs: tuple[str, ...], beauty: bool = True
                  ) -> tuple[np.ndarray | None, dict[str, np.ndarray]]:
    """Copy buffers to host arrays in the shapes warp_rt.core.film.Film documents (``beauty=False``: the AOVs
    only, None for the beauty)."""
    beauty = buf.beauty.numpy().astype(np.float32) if beauty else None
    out = {}
    for name in aovs:
        arr = getattr(buf, name).numpy()
        channels, dtype = AOV_CHANNELS[name]
        out[name] = np.ascontiguousarray(arr.astype(dtype))
    return beauty, out
