"""Ray casting: one camera ray per sample, direct light without shadows, ground-truth AOVs.

Beauty: emission (front side, or both sides when doubleSided) plus Lambert
diffuse under every light and every emissive triangle as if nothing occluded it
(emissive triangles by Lambert's exact polygon formula), plus the DomeLight as an
unoccluded ambient term.  The shell (warp_rt.rendering.integrators.shell) writes the AOVs from
the ray through the pixel centre, so they are noise-free and exactly aligned (a
deterministic depth sensor); with ``spp > 1`` the beauty pass jitters inside the pixel.
"""

from __future__ import annotations

import warp as wp

from ..camera.device.camera import CameraRay, CameraSample
from ..materials.device.materials import make_hit_surface, make_surface_material
from ..accel.device.traverse import face_forward, resolve_surface
from ..device.types import CameraData, Hit, MaterialData, SceneData, Surface
from ..lights.dome import environment_radiance
from ..lights.emissive_triangles import make_emitter_ops
from ..lights.linking import light_illuminates
from ..lights.registry import dispatch_for
from ..record.device import FLAG_MISS, SEG_CAMERA, RayRecord, record_segment
from ..features import Features
from . import IntegratorSpec
from .common import DepthParams, depth_params


def make_raycast_trace(features: Features):
    """The raycast ``trace`` for ``features`` (see warp_rt.rendering.integrators.shell.TRACE_SIGNATURE): the hit
    resolved (at the sample's time), then :func:`make_raycast_trace_resolved`'s shading."""
    surface_material = make_surface_material(features.textures)
    hit_surface = make_hit_surface(features.textures, features.timed)
    trace_resolved = make_raycast_trace_resolved(features)

    @wp.func
    def trace(
        scene: wp.ref[SceneData], cam: CameraData, params: DepthParams, ray: CameraRay, hit: Hit, cs: CameraSample,
        rec: RayRecord,
    ) -> wp.vec4:
        """The beauty of one camera sample (the shell gives the primary ray and its hit)."""
        if hit.obj < 0:
            return trace_resolved(scene, cam, params, ray, hit, Surface(), MaterialData(), cs, rec)
        s = hit_surface(scene, cam, hit, ray.o, ray.d, ray.t_near + hit.t, cs.time)
        return trace_resolved(scene, cam, params, ray, hit, s, surface_material(scene, s), cs, rec)

    return trace


def make_raycast_trace_resolved(features: Features):
    """The raycast ``trace_resolved(scene, cam, params, ray, hit, s, mat, cs, rec) -> wp.vec4`` for ``features``:
    the beauty of a camera sample whose hit the caller resolved (``s``: ``make_hit_surface(features.textures,
    features.timed)`` at the ray's eye distance and the sample's time, ``mat``: its material; neither read on a
    miss).  The shell of a static kernel resolves the pixel-centre hit once for this and the AOVs
    (IntegratorSpec.make_trace_resolved)."""
    f = features
    light_irradiance = dispatch_for(features).irradiance
    emitter_irradiance = make_emitter_ops(features.moving_lights).irradiance

    @wp.func(inline=True)
    def shade(scene: wp.ref[SceneData], ray: CameraRay, hit: Hit, s: Surface, mat: MaterialData, max_depth: int,
              time: float) -> wp.vec4:
        """Beauty of one camera ray: emission, unshadowed Lambert under the lights, ambient dome.

        The dome is seen through environment_radiance (its texture included); as ambient
        light it counts with its mean radiance (``scene.background``).
        """
        if hit.obj < 0:
            bg = scene.env.background
            if wp.static(f.environment):
                bg = environment_radiance(scene, ray.d)
            return wp.vec4(bg[0], bg[1], bg[2], 0.0)
        n = face_forward(s.ns, ray.d)
        c = wp.vec3(0.0, 0.0, 0.0)
        if wp.static(f.emission):
            if s.front != 0 or s.double_sided != 0:
                c = c + mat.emissive
        if max_depth >= 2:  # Mitsuba's max_depth: 1 = only what is seen directly
            if wp.static(f.lights):
                e = wp.vec3(0.0, 0.0, 0.0)
                for li in range(scene.light.num_lights):
                    lit = True
                    if wp.static(f.light_linking):
                        lit = light_illuminates(scene, li, s.obj)
                    if lit:
                        e = e + light_irradiance(scene, li, s.p, n, time)  # each kind's module, shaping included
                c = c + wp.cw_mul(mat.diffuse, e) * (1.0 / wp.pi)
            if wp.static(f.emission):
                e = wp.vec3(0.0, 0.0, 0.0)
                for ei in range(scene.light.num_emitters):
                    e = e + emitter_irradiance(scene, ei, s.p, n, time)
                c = c + wp.cw_mul(mat.diffuse, e) * (1.0 / wp.pi)
            if wp.static(f.environment):
                c = c + wp.cw_mul(mat.diffuse, scene.env.background)
        return wp.vec4(c[0], c[1], c[2], 1.0)

    @wp.func
    def record_camera_ray(scene: wp.ref[SceneData], rec: RayRecord, pixel: int, ray: CameraRay, hit: Hit, c: wp.vec4, k: int):
        """Record one camera ray: raycast traces nothing else (its lighting is unshadowed)."""
        one = wp.vec3(1.0, 1.0, 1.0)
        rgb = wp.vec3(c[0], c[1], c[2])
        if hit.obj < 0:
            end = ray.o + ray.d * wp.min(ray.t_max, rec.miss_length)
            record_segment(rec, pixel, ray.o, end, SEG_CAMERA, wp.uint32(0), wp.vec3(0.0, 0.0, 0.0), one, rgb, 1, k,
                           FLAG_MISS)
        else:
            s = resolve_surface(scene, hit, ray.o, ray.d)
            record_segment(rec, pixel, ray.o, s.p, SEG_CAMERA, s.instance_id, face_forward(s.ns, ray.d), one, rgb, 1,
                           k, 0)

    @wp.func(inline=True)
    def trace_resolved(
        scene: wp.ref[SceneData], cam: CameraData, params: DepthParams, ray: CameraRay, hit: Hit, s: Surface,
        mat: MaterialData, cs: CameraSample, rec: RayRecord,
    ) -> wp.vec4:
        c = shade(scene, ray, hit, s, mat, params.max_depth, cs.time)
        if wp.static(f.record):
            record_camera_ray(scene, rec, cs.pixel, ray, hit, c, cs.index)
        return c

    return trace_resolved


SPEC = IntegratorSpec(make_trace=make_raycast_trace, params_type=DepthParams, make_params=depth_params,
                      make_trace_resolved=make_raycast_trace_resolved)
