"""Device film buffers: one 2D array per output, bundled in a struct (allocated by warp_rt.rendering.film.upload).

Disabled AOVs get a 1x1 array so every kernel variant has the same signature; the
kernel never touches them (their code is not compiled).
"""

from __future__ import annotations

import warp as wp


@wp.struct
class FilmBuffers:
    beauty: wp.array2d(dtype=wp.vec4)  # [H, W] linear RGB + alpha (hit fraction)
    distance_to_image_plane: wp.array2d(dtype=float)  # [H, W]
    distance_to_camera: wp.array2d(dtype=float)  # [H, W]
    normals: wp.array2d(dtype=wp.vec3)  # [H, W] world-space shading normal
    albedo: wp.array2d(dtype=wp.vec3)  # [H, W]
    position: wp.array2d(dtype=wp.vec3)  # [H, W] world-space hit point
    instance_id: wp.array2d(dtype=wp.uint32)  # [H, W]
    semantic_id: wp.array2d(dtype=wp.uint32)  # [H, W]
    variance: wp.array2d(dtype=float)  # [H, W] running sum of squared sample luminance
    occlusion: wp.array2d(dtype=float)  # [H, W] UsdPreviewSurface occlusion at the pixel-centre hit
    guide_albedo: wp.array2d(dtype=wp.vec3)  # [H, W] denoiser guide: sum over samples of the primary hit's albedo
    guide_normal: wp.array2d(dtype=wp.vec3)  # [H, W] denoiser guide: sum over samples of its facing normal
    guide_emission: wp.array2d(dtype=wp.vec3)  # [H, W] sum over samples of the radiance the primary hit emits
