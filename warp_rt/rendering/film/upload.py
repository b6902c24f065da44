"""Host side of the device film: allocate the FilmBuffers of a render and copy them back.

Disabled AOVs get a 1x1 array so every kernel variant has the same signature
(``warp_rt.rendering.film.device.FilmBuffers``).

A render's CPU film (``allocate_film(zeroed=False)``: the renderer's, whose buffers become the Film's arrays) takes
its full-size buffers from a pool of host memory that earlier Films no longer hold (``empty_host``): a buffer
returns to the pool when the last array viewing it is gone (the Film dropped), and the next render of that size
writes into memory already mapped.  Fresh memory is mapped by the kernel's first write to each page: for the
raycast render of tools/bench_raycast.py with every AOV (72 bytes a pixel) that was ~40 ns a pixel, 12% of its
kernel time (docs/performance.md).  A Film that is kept keeps its buffers: no render writes into them.
"""

from __future__ import annotations

import os
import threading
import weakref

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


#: Bytes of released film memory the pool keeps for the next renders (``$WARP_RT_FILM_POOL_MB``; 0: none, every
#: render's film freshly allocated).  One 1024 x 1024 render with every AOV holds 76 MB.
FILM_POOL_BYTES = int(float(os.environ.get("WARP_RT_FILM_POOL_MB", "256")) * (1 << 20))
#: Buffers below this size are allocated as before (glibc's malloc serves them from its heap, whose pages stay mapped;
#: larger ones it maps afresh: 128 KiB, its default M_MMAP_THRESHOLD).
FILM_POOL_MIN_BYTES = 1 << 17


class _HostPool:
    """Released host memory blocks by size (numpy byte arrays), at most FILM_POOL_BYTES in all; thread-safe."""

    def __init__(self) -> None:
        self._free: dict[int, list[np.ndarray]] = {}
        self._bytes = 0
        self._lock = threading.RLock()  # re-entrant: a finalizer (give) may run in a collection inside take or give

    def take(self, nbytes: int) -> np.ndarray:
        """A block of ``nbytes`` bytes: a released one (its pages mapped), else a new one."""
        with self._lock:
            blocks = self._free.get(nbytes)
            if blocks:
                self._bytes -= nbytes
                return blocks.pop()
        return np.empty(nbytes, np.uint8)

    def give(self, block: np.ndarray) -> None:
        """Return a block no array views any more (dropped when the pool is full)."""
        with self._lock:
            if self._bytes + block.nbytes <= FILM_POOL_BYTES:
                self._free.setdefault(block.nbytes, []).append(block)
                self._bytes += block.nbytes

    def clear(self) -> int:
        """Drop every pooled block; returns the bytes released."""
        with self._lock:
            freed, self._bytes = self._bytes, 0
            self._free.clear()
        return freed

    @property
    def pooled_bytes(self) -> int:
        return self._bytes


_POOL = _HostPool()


def clear_film_pool() -> int:
    """Release the film memory kept for later renders (see the module docstring); returns its bytes."""
    return _POOL.clear()


def empty_host(shape: tuple[int, ...], dtype, device: str) -> wp.array:
    """``wp.empty(shape, dtype, device)``, on the CPU from the pool of released film memory (uninitialised: it may
    hold an earlier render's pixels).  The block returns to the pool when the array and every view of it are
    gone (``weakref.finalize``); GPU arrays and small ones are plain ``wp.empty``."""
    nbytes = int(np.prod(shape)) * wp.types.type_size_in_bytes(dtype)
    if FILM_POOL_BYTES <= 0 or nbytes < FILM_POOL_MIN_BYTES or not wp.get_device(device).is_cpu:
        return wp.empty(shape, dtype=dtype, device=device)
    block = _POOL.take(nbytes)
    arr = wp.array(ptr=block.ctypes.data, dtype=dtype, shape=shape, device=device)  # a view: Warp frees nothing
    arr.warp_rt_block = block  # the memory lives as long as the array (and its numpy views, whose base it is)
    weakref.finalize(arr, _POOL.give, block).atexit = False
    return arr


def allocate_film(width: int, height: int, aovs: tuple[str, ...], device: str, guides: bool = False,
                  zeroed: bool = True) -> FilmBuffers:
    """Buffers for the beauty pass and the requested AOVs (and the denoiser guides with ``guides``).
    Every AOV's with ``$WARP_RT_ALL_EFFECTS_KERNEL=1`` (its general kernel writes them all).

    Args:
        zeroed: zero them (True), or leave the full-size buffers uninitialised (False): for a film whose first
            launch is the camera kernel's pass of sample 0 over every pixel, which writes every pixel of every
            buffer (the sums and every enabled AOV, misses included: integrators.shell and integrators.aovs), so
            the image is the zeroed film's bit for bit.  The 1x1 buffers of disabled outputs are zeroed either way.
            Uninitialised CPU buffers come from the pool of released film memory (empty_host).
    """
    from ..features import general_kernels

    if general_kernels():
        aovs = tuple(_DTYPES)
    make = wp.zeros if zeroed else empty_host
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
