"""The reference integrator: brute-force path tracing with BSDF sampling only.

No light sampling, no multiple importance sampling, no Russian roulette: each
segment follows one ``bsdf_sample`` (warp_rt.rendering.bsdf.layered) and adds whatever emitter
the ray meets (UsdLux area lights except for camera rays, emissive surfaces, the
dome on a miss).  As slow to converge as it must be, and short enough to check by
eye: it is the yardstick the known-answer tests (tests/rendering/test_known_answers.py) hold
the fast integrators to.

Not seen by construction: delta lights (point lights, DistantLight with angle 0),
which no ray can hit.  Random numbers: independent hashes per (pixel, sample, dimension).
Ray recording is not supported (nothing is recorded).
"""

from __future__ import annotations

import warp as wp

from ..bsdf.layered import make_bsdf_sample
from ..camera.device.camera import CameraRay, CameraSample
from ..lights.dome import environment_radiance
from ..lights.hits import make_lights_met
from ..accel.device.query import make_scene_query
from ..record.device import RayRecord
from ..accel.device.traverse import spawn_ray_origin
from ..device.types import CameraData, Hit, SceneData
from ..features import Features
from . import IntegratorSpec
from .common import DepthParams, depth_params, make_shade_hit
from .shell import CAMERA_DIMS, hash_uniform

#: Random dimensions per bounce: layer, lobe, u1, u2.
DIMS_PER_BOUNCE = 4


def make_reference_trace(features: Features):
    """The reference ``trace`` for ``features`` (see warp_rt.rendering.integrators.shell.TRACE_SIGNATURE)."""
    f = features
    shade_hit = make_shade_hit(features)  # surface, material, facing normal, absorption
    scene_intersect = make_scene_query(features).intersect  # at the camera sample's time
    bsdf_sample = make_bsdf_sample(features)
    lights_met = make_lights_met(features)

    @wp.func
    def trace(
        scene: wp.ref[SceneData], cam: CameraData, params: DepthParams, ray: CameraRay, hit: Hit, cs: CameraSample,
        rec: RayRecord,
    ) -> wp.vec4:
        o = ray.o
        d = ray.d
        t_max = ray.t_max
        beta = wp.vec3(1.0, 1.0, 1.0)
        radiance = wp.vec3(0.0, 0.0, 0.0)
        alpha = float(0.0)
        h = hit
        prev_obj = int(-1)  # the object the segment leaves (light linking)
        depth = int(1)
        while depth <= params.max_depth:
            if depth > 1:
                h = scene_intersect(scene, o, d, t_max, cs.time)
            t_hit = wp.where(h.obj < 0, t_max, h.t)
            # --- emitters the segment meets -------------------------------------------
            if wp.static(f.lights):
                if depth > 1:  # no camera visibility
                    radiance = radiance + wp.cw_mul(beta, lights_met(scene, o, d, t_hit, o, 0.0, prev_obj, cs.time))
            if h.obj < 0:
                if wp.static(f.environment):
                    radiance = radiance + wp.cw_mul(beta, environment_radiance(scene, d))
                break
            if depth == 1:
                alpha = 1.0
            s, mat, n, beta = shade_hit(scene, cam, h, o, d, wp.where(depth == 1, ray.t_near + h.t, 0.0), cs.time, beta)
            if wp.static(f.emission):
                if s.front != 0 or s.double_sided != 0:
                    radiance = radiance + wp.cw_mul(beta, mat.emissive)
            if depth + 1 > params.max_depth:
                break
            # --- one BSDF sample continues the path ------------------------------------
            base = CAMERA_DIMS + DIMS_PER_BOUNCE * (depth - 1)
            wo = -d
            bs = bsdf_sample(mat, s, n, wo, hash_uniform(cs.seed, cs.index, base),
                             hash_uniform(cs.seed, cs.index, base + 1), hash_uniform(cs.seed, cs.index, base + 2),
                             hash_uniform(cs.seed, cs.index, base + 3))
            if bs.flags == 0:
                break
            beta = wp.cw_mul(beta, bs.weight)
            o = spawn_ray_origin(s, bs.wi)
            d = bs.wi
            t_max = 1.0e30
            prev_obj = h.obj
            depth += 1
        return wp.vec4(radiance[0], radiance[1], radiance[2], alpha)

    return trace


SPEC = IntegratorSpec(make_trace=make_reference_trace, params_type=DepthParams, make_params=depth_params,
                      jitter_single_sample=True)
