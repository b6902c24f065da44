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


def allocate_film(width: int, height: int, aovs: tuple[str, ...], device: str, guides: bool = False,
                  zeroed: bool = True) -> FilmBuffers:
    """Buffers for the beauty pass and the requested AOVs (and the denoiser guides with ``guides``).
    Every AOV's with ``$WARP_RT_ALL_EFFECTS_KERNEL=1`` (its general kernel writes them all).

    Args:
        zeroed: zero them (True), or leave the full-size buffers uninitialised (False): for a film whose first
            launch is the camera kernel's pass of sample 0 over every pixel, which writes every pixel of every
            buffer (the sums and every enabled AOV, misses included: integrators.shell and integrators.aovs), so
            the image is the zeroed film's bit for bit.  The 1x1 buffers of disabled outputs are zeroed either way.
    """
    from ..features import general_kernels

    if general_kernels():
        aovs = tuple(_DTYPES)
    make = wp.zeros if zeroed else wp.empty
    buf = FilmBuffers()
    buf.beauty = make((height, width), dtype=wp.vec4, device=device)
    for name, dtype in _DTYPES.items():
        # variance: every integrator's shell adds to it (progressive error estimate)
        full = name in aovs or name == "variance"
        setattr(buf, name, (make if full else wp.zeros)((height, width) if full else (1, 1), dtype=dtype,
                                                          device=device))
    guide_make, guide_shape = (make, (height, width)) if guides else (wp.zeros, (1, 1))
    buf.guide_albedo = guide_make(guide_shape, dtype=wp.vec3, device=device)
    buf.guide_normal = guide_make(guide_shape, dtype=wp.vec3, device=device)
    buf.guide_emission = guide_make(guide_shape, dtype=wp.vec3, device=device)
    return buf


_GUIDES = ("guide_albedo", "guide_normal", "guide_emission")


def clear_film(buf: FilmBuffers) -> FilmBuffers:
    """Zero every buffer of ``buf`` in place (a film reused for another launch: warp_rt.live's captures), as
    :func:`allocate_film` leaves them; returns ``buf``."""
    for name in ("beauty", *_DTYPES, *_GUIDES):
        getattr(buf, name).zero_()
    return buf


def film_to_numpy(buf: FilmBuffers, aovs: tuple[str, ...], beauty: bool = True, copy: bool = True
                  ) -> tuple[np.ndarray | None, dict[str, np.ndarray]]:
    """Host arrays in the shapes warp_rt.core.film.Film documents (``beauty=False``: the AOVs only, None for the
    beauty).

    Args:
        copy: copies (True), or, on the CPU, the buffers' own memory where its dtype is the Film's (False: for a
            film used once, as the renderer's; the arrays keep the buffers alive).
    """
    beauty = buf.beauty.numpy().astype(np.float32, copy=copy) if beauty else None
    out = {}
    for name in aovs:
        arr = getattr(buf, name).numpy()
        channels, dtype = AOV_CHANNELS[name]
        out[name] = np.ascontiguousarray(arr.astype(dtype, copy=copy))
    return beauty, out
