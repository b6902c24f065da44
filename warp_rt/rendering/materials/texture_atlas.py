"""Host side of device textures: mip pyramids packed in one flat float array, binding rows, dome CDFs.

Layout: every level of every texture is stored texel-interleaved, row 0 at the top
of the image, one after another in a single float32 array.  A level row gives its
offset, width and height; a texture row its first level, level count and channel
count.  Levels halve each dimension (rounded up) down to 1 x 1 with a 2 x 2 box
filter (odd sizes replicate the last row/column), so a pyramid costs about 4/3 of
its base level.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...core.scene import Scene, Texture

#: Rec. 709 luminance weights (the renderer's RGB is linear Rec. 709).
LUMINANCE = (0.2126, 0.7152, 0.0722)


def mip_chain(pixels: np.ndarray) -> list[np.ndarray]:
    """[H, W, C] float32 -> levels [H, W, C], [ceil(H/2), ceil(W/2), C], ... down to 1 x 1."""
    levels = [np.ascontiguousarray(pixels, np.float32)]
    while levels[-1].shape[0] > 1 or levels[-1].shape[1] > 1:
        a = levels[-1].astype(np.float64)
        if a.shape[0] % 2 and a.shape[0] > 1:
            a = np.concatenate([a, a[-1:]], axis=0)
        if a.shape[1] % 2 and a.shape[1] > 1:
            a = np.concatenate([a, a[:, -1:]], axis=1)
        if a.shape[0] > 1:
            a = 0.5 * (a[0::2] + a[1::2])
        if a.shape[1] > 1:
            a = 0.5 * (a[:, 0::2] + a[:, 1::2])
        levels.append(a.astype(np.float32))
    return levels


@dataclass(frozen=True)
class Atlas:
    """Packed textures: pixels [N] float32; textures [NT, 5] (first_level, num_levels, C, W, H);
    levels [NL, 3] (offset, width, height)."""

    pixels: np.ndarray
    textures: np.ndarray
    levels: np.ndarray

    @property
    def nbytes(self) -> int:
        return int(self.pixels.nbytes + self.textures.nbytes + self.levels.nbytes)


def pack_atlas(textures: tuple[Texture, ...]) -> Atlas:
    """Mip pyramids of all textures in one array (see module docstring)."""
    parts, tex_rows, level_rows = [], [], []
    offset = 0
    for tex in textures:
        chain = mip_chain(tex.pixels)
        tex_rows.append((len(level_rows), len(chain), tex.channels, tex.width, tex.height))
        for level in chain:
            level_rows.append((offset, level.shape[1], level.shape[0]))
            parts.append(level.reshape(-1))
            offset += level.size
    pixels = np.concatenate(parts) if parts else np.zeros(1, np.float32)
    return Atlas(
        pixels.astype(np.float32),
        np.array(tex_rows, np.int32).reshape(-1, 5),
        np.array(level_rows, np.int32).reshape(-1, 3),
    )


def level_sizes(width: int, height: int) -> list[tuple[int, int]]:
    """(width, height) of every mip level, as mip_chain builds them."""
    sizes = [(width, height)]
    while sizes[-1] != (1, 1):
        w, h = sizes[-1]
        sizes.append((max(1, (w + 1) // 2), max(1, (h + 1) // 2)))
    return sizes


def atlas_bytes(textures: tuple[Texture, ...]) -> int:
    """Device bytes of the packed texels of ``textures`` (all mip levels, float32), without packing."""
    return sum(4 * t.channels * sum(w * h for w, h in level_sizes(t.width, t.height)) for t in textures)


def luminance(pixels: np.ndarray) -> np.ndarray:
    """[H, W] luminance of [H, W, C] linear pixels (grey for 1-2 channels)."""
    if pixels.shape[2] >= 3:
        return pixels[:, :, 0] * LUMINANCE[0] + pixels[:, :, 1] * LUMINANCE[1] + pixels[:, :, 2] * LUMINANCE[2]
    return pixels[:, :, 0].astype(np.float64)


def env_distribution(pixels: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Piecewise-constant sampling density of a latlong map, proportional to luminance * sin(theta).

    Each texel's weight is the largest luminance in its 3 x 3 neighbourhood (wrapping in
    longitude, clamped at the poles) times sin(theta) at the row centre: bilinear lookup
    blends a texel with its neighbours only, so wherever the looked-up radiance is non-zero
    the density is too (importance sampling stays unbiased).

    Returns:
        marginal CDF [H + 1] over rows and conditional CDFs [H, W + 1] per row (both
        float32, from 0 to 1), or None when the map is black.
    """
    lum = np.maximum(luminance(pixels).astype(np.float64), 0.0)
    h, w = lum.shape
    dil = lum.copy()
    for dx in (-1, 0, 1):
        shifted = np.roll(lum, dx, axis=1)
        for dy in (-1, 1):
            rows = np.clip(np.arange(h) + dy, 0, h - 1)
            dil = np.maximum(dil, shifted[rows])
        dil = np.maximum(dil, shifted)
    theta = math.pi * (np.arange(h) + 0.5) / h
    weight = dil * np.sin(theta)[:, None]
    row_sum = weight.sum(axis=1)
    total = row_sum.sum()
    if not np.isfinite(total) or total <= 0.0:
        return None
    cond = np.zeros((h, w + 1))
    cond[:, 1:] = np.cumsum(weight, axis=1)
    empty = row_sum <= 0.0
    cond[~empty] /= row_sum[~empty, None]
    cond[empty] = np.linspace(0.0, 1.0, w + 1)  # never chosen (zero mass) but well formed
    cond[:, -1] = 1.0
    marg = np.zeros(h + 1)
    marg[1:] = np.cumsum(row_sum) / total
    marg[-1] = 1.0
    return marg.astype(np.float32), cond.astype(np.float32)


def env_mean_radiance(pixels: np.ndarray) -> np.ndarray:
    """[3] solid-angle average of a latlong map's RGB (the DomeLight's mean radiance factor)."""
    h = pixels.shape[0]
    theta = math.pi * (np.arange(h) + 0.5) / h
    wts = np.sin(theta)[:, None]
    rgb = pixels[:, :, :3] if pixels.shape[2] >= 3 else np.repeat(pixels[:, :, :1], 3, axis=2)
    return (rgb * wts[:, :, None]).sum(axis=(0, 1)) / (wts.sum() * pixels.shape[1])


def referenced_textures(scene: Scene) -> bool:
    """Whether any material or light of the scene reads a texture."""
    return any(m.texture_inputs for m in scene.materials) or any(l.texture >= 0 for l in scene.lights)
