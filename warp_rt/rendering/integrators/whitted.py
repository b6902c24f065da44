"""Whitted ray tracing: shadows, mirror and glossy reflection, refraction with Fresnel.

Per camera sample, an explicit bounded stack of weighted rays replaces the
recursion Warp kernels cannot do.  At each hit:

* emission (front side, or both sides when doubleSided);
* local illumination, if ``depth + 1 <= max_depth``: the UsdPreviewSurface lobes
  toward every light through shadow rays: one ray for point lights and
  DistantLight with angle 0 (hard shadows), ``shadow_samples`` rays for area and
  angular lights and for the emissive triangles (soft shadows); the DomeLight is an
  unoccluded ambient term on the diffuse lobe;
* a mirror reflection ray (roughness 0) weighted by Schlick's curve from F0 to F90,
  or ``glossy_samples`` GGX rays (0 < roughness < 1, sampled by visible normals)
  at a camera-ray hit and one deeper, averaged; rays whose weight falls below
  ``min_weight`` are not traced;
* for opacity < 1, a dielectric layer of weight 1 - opacity: exact (or Schlick)
  Fresnel splits it into a reflected and a refracted ray (Snell's law, total
  internal reflection), entering or leaving by the side of the geometric normal.

UsdLux lights are invisible to camera rays, as in Storm and HdEmbree (a light
prim is not geometry), but reflection and refraction rays see their emitting
surfaces; emissive meshes are geometry and are seen by every ray.

Double counting is avoided the way Whitted-style tracers must: lights that rays
can hit (area UsdLux lights, emissive triangles) reach a glossy lobe through its
GGX rays, so when a surface spawns GGX rays its local illumination from those
lights is diffuse only; delta lights (point, distant with angle 0) are always
evaluated with the full BSDF since no ray can hit them.

Depth follows Mitsuba's ``max_depth``: the camera ray is segment 1.
"""

from __future__ import annotations

import warp as wp

from ..bsdf.flags import FLAG_DELTA_TRANSMISSION, FLAG_DIFFUSE, FLAG_GLOSSY
from ..bsdf.layered import make_bsdf
from ..bsdf.opaque import MIRROR_ROUGHNESS, diffuse_albedo, specular_sample
from ..bsdf.microfacet import preview_f0, preview_f90
from ..camera.device.camera import CameraRay, CameraSample
from ..accel.device.query import make_scene_query
from ..accel.device.traverse import spawn_ray_origin
from ..device.types import CameraData, Hit, MaterialData, SceneData, Surface
from ..record.device import (
    FLAG_BLOCKED,
    FLAG_MISS,
    SEG_CAMERA,
    SEG_GLOSSY,
    SEG_REFLECTION,
    SEG_REFRACTION,
    SEG_SHADOW,
    RayRecord,
    record_add_contribution,
    record_segment,
)
from ..features import Features
from ..lights.common import LightSample
from ..lights.dome import environment_radiance
from ..lights.emissive_triangles import make_emitter_ops
from ..lights.registry import ALL_KINDS, DELTA_CAPABLE_KINDS, dispatch_for, make_light_dispatch
from ..lights.hits import make_lights_met
from ..lights.linking import light_illuminates
from ...core.settings import RenderSettings
from . import IntegratorSpec
from .common import make_shade_hit

#: Capacity of the per-sample ray stack: enough for glossy_samples rays at the first
#: hit plus a Fresnel split at every deeper level of max_depth; a ray that finds the
#: stack full is dropped (its weight is lost, which only happens past ~16 branches).
STACK_SIZE = 24
#: GGX rays a camera-ray hit can spawn: never more than half the free stack (the camera ray's
#: hit finds it empty), so --glossy-samples above this trace this many (the cost study says so).
GLOSSY_SAMPLES_CAP = STACK_SIZE // 2
#: A shadow ray stops this fraction short of the sampled light point (plus the
#: magnitude-scaled offset) so it does not hit the emitter's own surface.
SHADOW_END_FRACTION = 1.0e-4

_stack_vec = wp.types.matrix(shape=(STACK_SIZE, 3), dtype=float)
_stack_int = wp.types.vector(length=STACK_SIZE, dtype=int)


@wp.struct
class WhittedParams:
    max_depth: int  # segments from the camera (Mitsuba's max_depth)
    shadow_samples: int  # rays per area light (and per emitter set) per hit
    glossy_samples: int  # GGX rays at a camera-ray hit (capped by the free stack, see GLOSSY_SAMPLES_CAP)
    min_weight: float  # secondary rays weaker than this are not traced


def whitted_params(settings: RenderSettings) -> WhittedParams:
    params = WhittedParams()
    params.max_depth = int(settings.max_depth)
    params.shadow_samples = int(settings.shadow_samples)
    params.glossy_samples = int(settings.glossy_samples)
    params.min_weight = float(settings.min_weight)
    return params


@wp.struct
class Trace:
    """Where a hit's rays are recorded: the record, the pixel, the sample, the segment depth."""

    rec: RayRecord
    pixel: int
    sample: int
    depth: int
    row: int  # record row of the segment that reached the hit (-1: none)
    time: float  # the camera sample's time [time codes from the render time]: where moving objects are


def make_whitted_trace(features: Features):
    """The Whitted ``trace`` for ``features`` (see warp_rt.rendering.integrators.shell.TRACE_SIGNATURE)."""
    f = features
    shade_hit = make_shade_hit(features)  # surface, material, facing normal, absorption
    query = make_scene_query(features)  # every ray at the camera sample's time, shadow links included
    scene_intersect = query.intersect
    scene_occluded = query.occluded
    mirror_roughness = wp.constant(MIRROR_ROUGHNESS)
    shadow_end = wp.constant(SHADOW_END_FRACTION)
    lights_met = make_lights_met(features)
    light_sample_li, light_delta = dispatch_for(features).sample_li, dispatch_for(features).is_delta
    # without soft shadows: no random numbers; with shadows on, every light is then a delta (no dispatch
    # over area kinds), with shadows off area lights are sampled once at their centre (u = 0.5)
    fixed_kinds = DELTA_CAPABLE_KINDS if features.shadows else ALL_KINDS
    delta_sample_li = make_light_dispatch(fixed_kinds, features.textures, features.light_shaping,
                                          features.moving_lights).sample_li
    sample_emitter = make_emitter_ops(features.moving_lights).sample
    bsdf = make_bsdf(features)
    lobes_spec = wp.constant(int(FLAG_DIFFUSE) | int(FLAG_GLOSSY))

    @wp.func(inline=True)
    def shadow_ray(
        scene: wp.ref[SceneData], s: Surface, wi: wp.vec3, dist: float, contrib: wp.vec3, tr: Trace, weight: wp.vec3,
        light: int,
    ) -> wp.vec3:
        """``contrib`` if nothing blocks the way from s toward wi up to dist, else 0 (and record the ray).

        ``light``: the UsdLux light row the ray goes to (its shadow link applies), -1 for an emitter.
        """
        blocked = False
        o = spawn_ray_origin(s, wi)
        if wp.static(f.shadows):
            blocked = scene_occluded(scene, o, wi, dist * (1.0 - shadow_end), tr.time, light)
        out = wp.where(blocked, wp.vec3(0.0, 0.0, 0.0), contrib)
        if wp.static(f.record):
            flags = wp.where(blocked, int(FLAG_BLOCKED), 0)
            end = o + wi * wp.min(dist, tr.rec.miss_length)
            record_segment(tr.rec, tr.pixel, o, end, SEG_SHADOW, wp.uint32(0), wp.vec3(0.0, 0.0, 0.0), weight,
                           wp.cw_mul(weight, out), tr.depth + 1, tr.sample, flags)
        return out

    @wp.func(inline=True)
    def direct_light(
        scene: wp.ref[SceneData],
        s: Surface,
        mat: MaterialData,
        n: wp.vec3,
        wo: wp.vec3,
        spec_by_rays: int,
        shadow_samples: int,
        rng: wp.uint32,
        tr: Trace,
        weight: wp.vec3,
    ) -> wp.vec3:
        """Local illumination at s from every light and emitter through shadow rays, times ``weight``.

        ``spec_by_rays`` (mirror or glossy surfaces whose specular lobe is traced by
        reflection rays): lights that rays can hit get the diffuse lobe only, so no
        light is counted twice.  A mirror's delta lobe never sees a delta light.
        """
        total = wp.vec3(0.0, 0.0, 0.0)
        opacity = float(1.0)
        if wp.static(f.refraction):
            opacity = mat.opacity
        if wp.static(f.lights):
            for li in range(scene.light.num_lights):
                delta = light_delta(scene, li)
                count = wp.where(delta, 1, shadow_samples)
                if wp.static(f.light_linking):  # outside this light's lightLink: no samples
                    if not light_illuminates(scene, li, s.obj):
                        count = 0
                for k in range(count):
                    ls = LightSample()
                    if wp.static(f.soft_shadows):
                        ls = light_sample_li(scene, li, s.p, wp.randf(rng), wp.randf(rng), tr.time)
                    else:
                        ls = delta_sample_li(scene, li, s.p, 0.5, 0.5, tr.time)
                    cos_n = wp.dot(n, ls.wi)
                    if cos_n > 0.0 and wp.max(ls.li) > 0.0:
                        lobes = int(FLAG_DIFFUSE)
                        if wp.static(f.specular):
                            if spec_by_rays == 0 or (delta and mat.roughness >= mirror_roughness):
                                lobes = lobes_spec
                        # the opaque layer only: the dielectric layer is traced by its own rays
                        fcos = bsdf.opaque.eval(mat, n, wo, ls.wi, lobes) * opacity
                        contrib = wp.cw_mul(fcos, ls.li)
                        if ls.pdf > 0.0:
                            contrib = contrib / ls.pdf
                        share = weight / float(count)
                        total = total + wp.cw_mul(share, shadow_ray(scene, s, ls.wi, ls.dist, contrib, tr, share, li))
        if wp.static(f.emission):
            if scene.light.num_emitters > 0:
                share = weight / float(shadow_samples)
                for k in range(shadow_samples):
                    ls = sample_emitter(scene, s.p, wp.randf(rng), wp.randf(rng), wp.randf(rng), tr.time)
                    cos_n = wp.dot(n, ls.wi)
                    if cos_n > 0.0 and ls.pdf > 0.0 and wp.max(ls.li) > 0.0:
                        lobes = int(FLAG_DIFFUSE)
                        if wp.static(f.specular):
                            if spec_by_rays == 0:
                                lobes = lobes_spec
                        fcos = bsdf.opaque.eval(mat, n, wo, ls.wi, lobes) * opacity
                        contrib = wp.cw_mul(fcos, ls.li) / ls.pdf
                        total = total + wp.cw_mul(share, shadow_ray(scene, s, ls.wi, ls.dist, contrib, tr, share, -1))
        return total

    @wp.func(inline=True)
    def lights_seen(scene: wp.ref[SceneData], o: wp.vec3, d: wp.vec3, t_hit: float, leaves: int,
                    time: float) -> wp.vec3:
        """Radiance of area lights that the ray meets before t_hit (lights are visible to rays).

        ``leaves``: the object the ray was reflected or refracted by; a light whose lightLink leaves it out
        sends it nothing along its rays either, as in the path tracer (warp_rt.rendering.lights.hits).
        """
        c = wp.vec3(0.0, 0.0, 0.0)
        if wp.static(f.lights):
            c = lights_met(scene, o, d, t_hit, o, 0.0, leaves, time)  # through the lights' BVH (warp_rt.rendering.lights.hits)
        return c

    @wp.func(inline=True)
    def trace_sample(
        scene: wp.ref[SceneData],
        cam: CameraData,
        t_near0: float,
        o0: wp.vec3,
        d0: wp.vec3,
        t_max0: float,
        hit0: Hit,
        max_depth: int,
        shadow_samples: int,
        glossy_samples: int,
        min_weight: float,
        rng: wp.uint32,
        rec: RayRecord,
        pixel: int,
        sample: int,
        time: float,
    ) -> wp.vec4:
        """Radiance along one camera ray (alpha = 1 when the camera ray hit something)."""
        stack_o = _stack_vec()
        stack_d = _stack_vec()
        stack_w = _stack_vec()
        stack_depth = _stack_int()
        stack_kind = _stack_int()
        stack_obj = _stack_int()  # the object a ray leaves (light linking: -1 for the camera ray)
        stack_o[0] = o0
        stack_d[0] = d0
        stack_w[0] = wp.vec3(1.0, 1.0, 1.0)
        stack_depth[0] = 1
        stack_kind[0] = SEG_CAMERA
        stack_obj[0] = -1
        top = int(1)
        color = wp.vec3(0.0, 0.0, 0.0)
        alpha = float(0.0)
        while top > 0:
            top -= 1
            o = stack_o[top]
            d = stack_d[top]
            w = stack_w[top]
            depth = stack_depth[top]
            t_max = wp.where(depth == 1, t_max0, 1.0e30)
            kind = stack_kind[top]
            leaves = stack_obj[top]
            hit = hit0
            if depth > 1:  # only the camera ray has depth 1: its hit comes from the shell
                hit = scene_intersect(scene, o, d, t_max, time)
            t_hit = wp.where(hit.obj < 0, t_max, hit.t)
            tr = Trace()
            tr.rec = rec
            tr.pixel = pixel
            tr.sample = sample
            tr.depth = depth
            tr.row = int(-1)
            tr.time = time
            here = wp.vec3(0.0, 0.0, 0.0)
            if depth > 1:  # UsdLux lights have no camera visibility (as in Storm and HdEmbree)
                here = wp.cw_mul(w, lights_seen(scene, o, d, t_hit, leaves, time))
            if hit.obj < 0:
                if wp.static(f.environment):
                    here = here + wp.cw_mul(w, environment_radiance(scene, d))
                color = color + here
                if wp.static(f.record):
                    end = o + d * wp.min(t_hit, rec.miss_length)
                    record_segment(rec, pixel, o, end, kind, wp.uint32(0), wp.vec3(0.0, 0.0, 0.0), w, here, depth,
                                   sample, FLAG_MISS)
                continue
            if depth == 1:
                alpha = 1.0
            s, mat, n, w = shade_hit(scene, cam, hit, o, d, wp.where(depth == 1, t_near0 + hit.t, 0.0), time, w)
            wo = -d
            if wp.static(f.emission):
                if s.front != 0 or s.double_sided != 0:
                    here = here + wp.cw_mul(w, mat.emissive)
            color = color + here
            if wp.static(f.record):
                tr.row = record_segment(rec, pixel, o, s.p, kind, s.instance_id, n, w, here, depth, sample, 0)
            if depth + 1 > max_depth:
                continue
            opacity = float(1.0)
            if wp.static(f.refraction):
                opacity = mat.opacity
            # --- the opaque layer: local illumination and specular reflection ---------
            f0 = preview_f0(mat)
            f90 = preview_f90(f0)
            spawns_glossy = int(0)
            if wp.static(f.glossy):
                if mat.roughness >= mirror_roughness and mat.roughness < 1.0 and f90 > 0.0:
                    spawns_glossy = 1
            spec_by_rays = spawns_glossy
            if wp.static(f.reflection):
                if mat.roughness < mirror_roughness:
                    spec_by_rays = 1
            local = direct_light(scene, s, mat, n, wo, spec_by_rays, shadow_samples, wp.rand_init(wp.randi(rng)), tr, w)
            if wp.static(f.environment):  # the dome as an unoccluded ambient term on the diffuse lobe
                # the diffuse lobe's albedo under the specular layer is (1 - Es(cos_o)) (the coupling of
                # warp_rt.rendering.bsdf.opaque, integrated): the plain diffuseColor plus the reflection rays' share
                # returned up to 1.5x the dome in a white furnace
                ambient = wp.cw_mul(w * opacity, wp.cw_mul(diffuse_albedo(mat, n, wo), scene.env.background))
                local = local + ambient
                if wp.static(f.record):
                    record_add_contribution(rec, tr.row, ambient)
            color = color + local
            # --- the delta lobes (warp_rt.rendering.bsdf.layered.delta): mirror and Fresnel split -----
            dl = bsdf.delta(mat, s, n, wo)
            if wp.static(f.reflection):
                if spawns_glossy != 0:  # the GGX specular lobe by its own rays (warp_rt.rendering.bsdf.opaque)
                    count = wp.where(depth == 1, glossy_samples, 1)
                    # never more rays than half the free stack: deeper hits need room for their own
                    # branches, and a ray dropped on a full stack loses its weight (64 glossy samples
                    # returned a third of a rough metal's reflection); the average stays unbiased
                    count = wp.max(1, wp.min(count, (STACK_SIZE - top) // 2))
                    for k in range(count):
                        bs = specular_sample(mat, n, wo, wp.randf(rng), wp.randf(rng))
                        wg = wp.cw_mul(w, bs.weight) * (opacity / float(count))
                        if bs.flags == FLAG_GLOSSY and wp.max(wg) >= min_weight and top < STACK_SIZE:
                            stack_o[top] = spawn_ray_origin(s, bs.wi)
                            stack_d[top] = bs.wi
                            stack_w[top] = wg
                            stack_depth[top] = depth + 1
                            stack_kind[top] = SEG_GLOSSY
                            stack_obj[top] = hit.obj
                            top += 1
            if wp.static(f.rough_transmission):
                if opacity < 1.0 and bsdf.dielectric.rough(mat) != 0:
                    # rough dielectric (warp_rt.rendering.bsdf.dielectric): sampled glossy reflection and
                    # refraction rays, as many as the glossy reflection's, with the same stack rule
                    count = wp.where(depth == 1, glossy_samples, 1)
                    count = wp.max(1, wp.min(count, (STACK_SIZE - top) // 2))
                    for k in range(count):
                        ds = bsdf.dielectric.sample(mat, s.front, n, wo, wp.randf(rng), wp.randf(rng), wp.randf(rng))
                        wt = wp.cw_mul(w, ds.weight) * ((1.0 - opacity) / float(count))
                        if ds.flags != 0 and wp.max(wt) >= min_weight and top < STACK_SIZE:
                            stack_o[top] = spawn_ray_origin(s, ds.wi)
                            stack_d[top] = ds.wi
                            stack_w[top] = wt
                            stack_depth[top] = depth + 1
                            stack_kind[top] = wp.where(ds.flags == FLAG_GLOSSY, int(SEG_GLOSSY), int(SEG_REFRACTION))
                            stack_obj[top] = hit.obj
                            top += 1
            if wp.static(f.refraction):
                if (dl.flags & FLAG_DELTA_TRANSMISSION) != 0:
                    wt = wp.cw_mul(w, dl.transmit_weight)
                    if wp.max(wt) >= min_weight and top < STACK_SIZE:
                        stack_o[top] = spawn_ray_origin(s, dl.transmit_dir)
                        stack_d[top] = dl.transmit_dir
                        stack_w[top] = wt
                        stack_depth[top] = depth + 1
                        stack_kind[top] = SEG_REFRACTION
                        stack_obj[top] = hit.obj
                        top += 1
            if wp.static(f.secondary_rays):
                wm = wp.cw_mul(w, dl.reflect_weight)
                if wp.max(wm) >= min_weight and top < STACK_SIZE:
                    stack_o[top] = spawn_ray_origin(s, dl.reflect_dir)
                    stack_d[top] = dl.reflect_dir
                    stack_w[top] = wm
                    stack_depth[top] = depth + 1
                    stack_kind[top] = SEG_REFLECTION
                    stack_obj[top] = hit.obj
                    top += 1
        return wp.vec4(color[0], color[1], color[2], alpha)

    @wp.func
    def trace(
        scene: wp.ref[SceneData], cam: CameraData, params: WhittedParams, ray: CameraRay, hit: Hit, cs: CameraSample,
        rec: RayRecord,
    ) -> wp.vec4:
        """Radiance and alpha of one camera sample (the shell gives the primary ray and its hit)."""
        rng = wp.rand_init(int(cs.seed), cs.index)
        return trace_sample(
            scene, cam, ray.t_near, ray.o, ray.d, ray.t_max, hit, params.max_depth, params.shadow_samples,
            params.glossy_samples, params.min_weight, rng, rec, cs.pixel, cs.index, cs.time,
        )

    return trace


SPEC = IntegratorSpec(make_trace=make_whitted_trace, params_type=WhittedParams, make_params=whitted_params)
