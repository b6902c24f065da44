"""Denoiser guides: albedo and normal of the primary hit, accumulated over the samples.

Intel Open Image Denoise wants, per pixel, the albedo and the shading normal of the
first hit, averaged over the same jittered samples as the noisy colour (so edges
are anti-aliased alike).  The camera-kernel shell calls ``make_guides`` only when
``Features.denoise_guides`` is on; no integrator computes them.

Limitation: the guides come from the camera ray's first hit.  OIDN recommends
following perfect mirrors and glass to the first non-specular hit; that is not done
here (delta surfaces give their own diffuse albedo and normal).

Emission seen directly is noise-free but has edges the albedo does not show, so
OIDN smears a small bright emitter (the Cornell box's light came out 20% too bright
with guides, 0.095 RMSE against 0.035 noisy); the shell therefore also sums the
emission of the first hit, and ``warp_rt.rendering.film.denoise`` denoises the rest and adds it back.
"""

from __future__ import annotations

import functools

import warp as wp

from ..camera.device.camera import CameraRay
from ..materials.device.materials import make_hit_surface, make_surface_material
from ..accel.device.traverse import face_forward
from ..device.types import CameraData, Hit, SceneData
from ..features import Features


@wp.struct
class Guides:
    albedo: wp.vec3  # diffuse reflectance of the hit (0 on a miss)
    normal: wp.vec3  # facing world-space shading normal (0 on a miss)
    emission: wp.vec3  # radiance the hit emits toward the camera (noise-free: added back after denoising)


def make_guides(features: Features):
    """``guides(scene, cam, ray, hit) -> Guides`` for the camera ray's hit (textures per ``features``)."""
    return _make_guides(bool(features.textures), bool(features.emission))


@functools.cache
def _make_guides(textured: bool, emission: bool):
    surface_material = make_surface_material(textured)
    hit_surface = make_hit_surface(textured)  # the render-time scene (timed False)

    @wp.func
    def guides(scene: wp.ref[SceneData], cam: CameraData, ray: CameraRay, hit: Hit) -> Guides:
        g = Guides()
        g.albedo = wp.vec3(0.0)
        g.normal = wp.vec3(0.0)
        g.emission = wp.vec3(0.0)
        if hit.obj >= 0:
            sf = hit_surface(scene, cam, hit, ray.o, ray.d, ray.t_near + hit.t, 0.0)
            mat = surface_material(scene, sf)
            g.albedo = mat.diffuse
            g.normal = face_forward(sf.ns, ray.d)
            if wp.static(emission):
                if sf.front != 0 or sf.double_sided != 0:
                    g.emission = mat.emissive
        return g

    return guides
