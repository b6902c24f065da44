"""What several integrators share: their Params (``DepthParams``) and the hit-shading preamble.

``make_shade_hit``: the preamble every bounce of whitted, path and reference opens with. At a hit: the
shading surface (``materials.device.materials.make_hit_surface``), its material, the normal facing the
ray and, with ``Features.absorption``, the Beer-Lambert attenuation of a segment that ran inside a
solid. One factory so the three integrators stay in step; inlined into each (``inline=True``: the hot
path of every bounce).
"""

from __future__ import annotations

import functools

import warp as wp

from ..accel.device.traverse import face_forward
from ..bsdf.dielectric import beer_lambert
from ..device.types import CameraData, Hit, SceneData
from ..features import Features
from ..materials.device.materials import make_hit_surface, make_surface_material
from ...core.settings import RenderSettings


@wp.struct
class DepthParams:
    """The Params of raycast, path and reference: ``max_depth``, segments from the camera (Mitsuba's
    max_depth; raycast: 1 sees only emission, >= 2 adds the unshadowed direct light)."""

    max_depth: int


def depth_params(settings: RenderSettings) -> DepthParams:
    """``DepthParams`` of validated settings (the ``make_params`` of raycast, path and reference)."""
    params = DepthParams()
    params.max_depth = int(settings.max_depth)
    return params


@functools.cache
def make_shade_hit(features: Features):
    """``shade_hit(scene, cam, hit, o, d, eye_distance, time, throughput) -> (s, mat, n, throughput)``.

    Args of the returned ``@wp.func``: the ray (``o``, ``d``: world origin and unit direction) and its
    ``hit``; ``eye_distance`` [scene units] from the camera for the texture footprint (0 after the
    first bounce); ``time`` the sample's shutter time; ``throughput`` the path weight (rgb).

    Returns: the ``Surface``, its ``MaterialData``, the shading normal faced towards ``-d`` and the
    throughput times the absorption of the segment (unchanged without ``Features.absorption``).
    """
    f = features
    surface_material = make_surface_material(f.textures)
    hit_surface = make_hit_surface(f.textures, f.timed)

    @wp.func(inline=True)
    def shade_hit(
        scene: wp.ref[SceneData], cam: CameraData, hit: Hit, o: wp.vec3, d: wp.vec3, eye_distance: float, time: float,
        throughput: wp.vec3,
    ):
        s = hit_surface(scene, cam, hit, o, d, eye_distance, time)
        mat = surface_material(scene, s)
        n = face_forward(s.ns, d)
        beta = throughput
        if wp.static(f.absorption):
            if s.front == 0 and mat.thin_walled == 0:  # the segment ran inside this solid
                beta = wp.cw_mul(beta, beer_lambert(mat, hit.t))
        return s, mat, n, beta

    return shade_hit
