"""Unidirectional path tracing with next-event estimation and multiple importance sampling.

Per sample: a camera ray, then at each hit one light sample (NEE, a shadow ray)
and one BSDF sample (the next segment), combined by the power heuristic; Russian
roulette after ``RR_DEPTH`` segments (unbiased: survivors are reweighted; compiled
only with ``Features.russian_roulette``, off by ``RenderSettings.russian_roulette``).
``max_depth`` counts segments from the camera exactly as Mitsuba 3 does.

Surfaces: the layered BSDF of warp_rt.rendering.bsdf.layered (``sample`` / ``eval`` with lobe flags):
the opaque lobes (diffuse or Oren-Nayar, sheen, GGX specular, clearcoat) with weight
``opacity`` and the dielectric layer with weight ``1 - opacity``.  Every non-delta lobe,
rough GGX transmission included, gets next-event estimation and MIS weights (a light behind
a frosted pane is sampled through it); the delta lobes (smooth dielectric, thin wall) are
only sampled, so emitters met after them get MIS weight 1.

Lights: UsdLux lights are invisible to camera rays (as in Storm and HdEmbree) but
seen by every bounce, so MIS stays unbiased.  UsdLux lights (sampled by solid angle where it pays, see
one module per kind in warp_rt.rendering.lights), emissive triangles (by area, chosen by power) and
the DomeLight; one of these groups is chosen uniformly per NEE sample.

Random numbers: ``sample_dim(pixel_seed, index, dim)`` is a pure function of the
pixel, the sample index and the dimension: Owen-scrambled Sobol for the camera
and the first ``LD_BOUNCES`` bounces when the low-discrepancy sampler is on, a
hash otherwise, so images do not depend on threads or on how passes split samples.

Accumulation, camera samples, AOVs and passes belong to the camera-kernel shell
(warp_rt.rendering.integrators.shell); this module supplies ``trace`` (its Params: ``common.DepthParams``).
"""

from __future__ import annotations

import warp as wp

from ..bsdf.flags import FLAG_DIFFUSE, FLAG_GLOSSY, FLAG_GLOSSY_TRANSMISSION
from ..bsdf.layered import LOBES_ALL, make_bsdf
from ..bsdf.opaque import MIRROR_ROUGHNESS
from ..camera.device.camera import CameraRay, CameraSample
from ..lights.dome import environment_radiance
from ..lights.hits import make_lights_met
from ..lights.linking import light_illuminates
from ..lights.sampler import make_light_sampler
from ..accel.device.query import make_scene_query
from ..device.sampling import power_heuristic
from ..device.sobol import ld_sample4
from ..accel.device.traverse import spawn_ray_origin
from ..device.types import CameraData, Hit, SceneData
from ..record.device import (
    FLAG_BLOCKED,
    FLAG_MISS,
    SEG_CAMERA,
    SEG_DIFFUSE,
    SEG_GLOSSY,
    SEG_LIGHT_SAMPLE,
    SEG_REFLECTION,
    SEG_REFRACTION,
    RayRecord,
    record_segment,
)
from ..features import Features
from . import IntegratorSpec
from .common import DepthParams, depth_params, make_shade_hit
from .shell import CAMERA_DIMS, hash_uniform

#: Segments before Russian roulette may end a path (Mitsuba's rr_depth default).
RR_DEPTH = 5
#: Bounces that draw from the low-discrepancy sequence (deeper ones use the hash).
LD_BOUNCES = 3
#: Dimensions per bounce: light group, light u1, u2, layer, lobe, bsdf u1, u2, roulette.
DIMS_PER_BOUNCE = 8
#: Shadow rays stop this fraction short of the sampled light point.
SHADOW_END_FRACTION = 1.0e-4


def make_path_trace(features: Features):
    """The path-tracing ``trace`` for ``features`` (see warp_rt.rendering.integrators.shell.TRACE_SIGNATURE)."""
    f = features
    shade_hit = make_shade_hit(features)  # surface, material, facing normal, absorption
    query = make_scene_query(features)  # every ray at the camera sample's time, shadow links included
    scene_intersect = query.intersect
    scene_occluded = query.occluded
    if CAMERA_DIMS % 4 or DIMS_PER_BOUNCE % 4:  # a bounce's dimensions are whole groups of four (sample_dims)
        raise ValueError("path: CAMERA_DIMS and DIMS_PER_BOUNCE must be multiples of 4")
    ld_dims = wp.constant(CAMERA_DIMS + DIMS_PER_BOUNCE * LD_BOUNCES)
    rr_depth = wp.constant(RR_DEPTH)
    shadow_end = wp.constant(SHADOW_END_FRACTION)
    light_group_count, sample_li, light_hit_pdf, emitter_hit_pdf, environment_hit_pdf = make_light_sampler(features)
    lights_met = make_lights_met(features, light_hit_pdf)
    bsdf = make_bsdf(features)
    lobes_all = wp.constant(LOBES_ALL)
    lobes_diffuse = wp.constant(int(FLAG_DIFFUSE) | int(FLAG_GLOSSY_TRANSMISSION))

    @wp.func(inline=True)  # forced: two per bounce, out of line at the kernel's inline threshold (compile_flags)
    def sample_dims(seed: wp.uint32, index: int, dim: int) -> wp.vec4:
        """Dimensions dim .. dim + 3 (dim a multiple of 4: one group of the padded Sobol sequence) of the
        sample: what four calls of ``ld_sample`` / ``hash_uniform`` give, the group's scramble computed once."""
        if wp.static(f.sampler_sobol):
            if dim < ld_dims:
                return ld_sample4(seed, index, dim // 4)
        return wp.vec4(hash_uniform(seed, index, dim), hash_uniform(seed, index, dim + 1),
                       hash_uniform(seed, index, dim + 2), hash_uniform(seed, index, dim + 3))

    @wp.func
    def trace_path(
        scene: wp.ref[SceneData],
        cam: CameraData,
        t_near0: float,
        o0: wp.vec3,
        d0: wp.vec3,
        t_max0: float,
        hit0: Hit,
        max_depth: int,
        seed: wp.uint32,
        index: int,
        rec: RayRecord,
        pixel: int,
        time: float,
    ) -> wp.vec4:
        o = o0
        d = d0
        t_max = t_max0
        beta = wp.vec3(1.0, 1.0, 1.0)
        radiance = wp.vec3(0.0, 0.0, 0.0)
        alpha = float(0.0)
        prev_pdf = float(0.0)  # solid-angle pdf of the BSDF sample that made this segment; 0 = delta/camera
        prev_p = o0
        prev_obj = int(-1)  # the object the segment leaves (light linking)
        n_groups = light_group_count(scene)
        depth = int(1)
        seg_kind = int(SEG_CAMERA)
        while depth <= max_depth:
            base = CAMERA_DIMS + DIMS_PER_BOUNCE * (depth - 1)
            r0 = radiance  # what this segment's events add is recorded with it
            beta_seg = beta
            hit = hit0
            if depth > 1:
                hit = scene_intersect(scene, o, d, t_max, time)
            t_hit = wp.where(hit.obj < 0, t_max, hit.t)
            # --- emitters met along the segment: UsdLux area lights ------------------
            # (not by camera rays: lights have no camera visibility, as in Storm and HdEmbree)
            if wp.static(f.lights):
                if depth > 1:  # the lights crossed, found through their BVH (warp_rt.rendering.lights.hits)
                    radiance = radiance + wp.cw_mul(beta, lights_met(scene, o, d, t_hit, prev_p, prev_pdf, prev_obj,
                                                                           time))
            if hit.obj < 0:
                if wp.static(f.environment):
                    w = float(1.0)
                    if prev_pdf > 0.0:
                        w = power_heuristic(prev_pdf, environment_hit_pdf(scene, prev_p, d))
                    radiance = radiance + wp.cw_mul(beta, environment_radiance(scene, d)) * w
                if wp.static(f.record):
                    end = o + d * wp.min(t_hit, rec.miss_length)
                    record_segment(rec, pixel, o, end, seg_kind, wp.uint32(0), wp.vec3(0.0, 0.0, 0.0), beta_seg,
                                   radiance - r0, depth, index, FLAG_MISS)
                break
            if depth == 1:
                alpha = 1.0
            s, mat, n, beta = shade_hit(scene, cam, hit, o, d, wp.where(depth == 1, t_near0 + hit.t, 0.0), time, beta)
            wo = -d
            # --- emission of the surface hit ------------------------------------------
            if wp.static(f.emission):
                if s.front != 0 or s.double_sided != 0:
                    if wp.max(mat.emissive) > 0.0:
                        w = float(1.0)
                        if prev_pdf > 0.0:
                            pdf_l = emitter_hit_pdf(scene, hit.obj, hit.face, prev_p, d, hit.t, time)
                            if pdf_l > 0.0:
                                w = power_heuristic(prev_pdf, pdf_l)
                        radiance = radiance + wp.cw_mul(beta, mat.emissive) * w
            if wp.static(f.record):
                record_segment(rec, pixel, o, s.p, seg_kind, s.instance_id, n, beta_seg, radiance - r0, depth, index,
                               0)
            if depth + 1 > max_depth:
                break
            opacity = float(1.0)
            if wp.static(f.refraction):
                opacity = mat.opacity
            # --- next-event estimation: one light group, one sample, one shadow ray --------
            nee = opacity > 0.0
            if wp.static(f.rough_transmission):
                nee = nee or bsdf.dielectric.rough(mat) != 0  # GGX transmission: lights behind get NEE too
            u_nee = sample_dims(seed, index, base)  # light group, light u1, u2, layer
            if n_groups > 0 and nee:
                ug = u_nee[0]
                u1 = u_nee[1]
                u2 = u_nee[2]
                ls = sample_li(scene, s.p, ug, u1, u2, time)
                wi = ls.wi
                li = ls.li
                if wp.static(f.light_linking):  # a light outside this object's lightLink sends it nothing
                    if not light_illuminates(scene, ls.light, hit.obj):
                        li = wp.vec3(0.0, 0.0, 0.0)
                pdf_l = ls.pdf
                dist = ls.dist
                is_delta = ls.delta
                handled = ls.found
                group_prob = ls.choice
                cos_n = wp.dot(n, wi)
                side_ok = cos_n > 0.0
                if wp.static(f.rough_transmission):
                    side_ok = cos_n != 0.0
                if handled != 0 and side_ok and wp.max(li) > 0.0 and (pdf_l > 0.0 or is_delta != 0):
                    lobes = int(lobes_all)
                    if is_delta != 0 and mat.roughness < MIRROR_ROUGHNESS:
                        # a delta light seen through a (numerically) delta lobe has probability 0:
                        # evaluating the alpha-1e-4 spike would give rare 1e4 fireflies, never the mean
                        lobes = lobes_diffuse
                    be = bsdf.eval(mat, s, n, wo, wi, lobes)
                    fcos = be.f
                    if wp.max(fcos) > 0.0:
                        so = spawn_ray_origin(s, wi)
                        blocked = False
                        nee0 = radiance
                        if wp.static(f.shadows):
                            blocked = scene_occluded(scene, so, wi, dist * (1.0 - shadow_end), time, ls.light)
                        if not blocked:
                            if is_delta != 0:
                                radiance = radiance + wp.cw_mul(beta, wp.cw_mul(fcos, li)) / group_prob
                            else:
                                w = power_heuristic(group_prob * pdf_l, be.pdf)
                                radiance = radiance + wp.cw_mul(beta, wp.cw_mul(fcos, li)) * (
                                    w / (group_prob * pdf_l)
                                )
                        if wp.static(f.record):
                            end = so + wi * wp.min(dist, rec.miss_length)
                            record_segment(rec, pixel, so, end, SEG_LIGHT_SAMPLE, wp.uint32(0), wp.vec3(0.0, 0.0, 0.0),
                                           beta, radiance - nee0, depth + 1, index,
                                           wp.where(blocked, int(FLAG_BLOCKED), 0))
            # --- continue the path: one sample of the layered BSDF (warp_rt.rendering.bsdf.layered) ----
            u_bsdf = sample_dims(seed, index, base + 4)  # lobe, bsdf u1, u2, roulette
            u_layer = u_nee[3]
            u_lobe = u_bsdf[0]
            v1 = u_bsdf[1]
            v2 = u_bsdf[2]
            bs = bsdf.sample(mat, s, n, wo, u_layer, u_lobe, v1, v2)
            if bs.flags == 0:
                break
            wi = bs.wi
            beta = wp.cw_mul(beta, bs.weight)
            prev_pdf = bs.pdf  # 0 for delta lobes: emitters hit next get full weight
            if wp.static(f.record):
                if bs.flags == FLAG_DIFFUSE:
                    seg_kind = SEG_DIFFUSE
                elif bs.flags == FLAG_GLOSSY or bs.flags == FLAG_GLOSSY_TRANSMISSION:
                    seg_kind = SEG_GLOSSY
                elif wp.dot(wi, n) > 0.0:
                    seg_kind = SEG_REFLECTION
                else:
                    seg_kind = SEG_REFRACTION
            # --- Russian roulette ----------------------------------------------------
            if wp.static(f.russian_roulette):
                if depth >= rr_depth:
                    q = wp.min(wp.max(beta), 0.95)
                    if u_bsdf[3] >= q:
                        break
                    beta = beta / q
            prev_p = s.p
            prev_obj = hit.obj
            o = spawn_ray_origin(s, wi)
            d = wi
            t_max = 1.0e30
            depth += 1
        return wp.vec4(radiance[0], radiance[1], radiance[2], alpha)

    @wp.func
    def trace(
        scene: wp.ref[SceneData], cam: CameraData, params: DepthParams, ray: CameraRay, hit: Hit, cs: CameraSample,
        rec: RayRecord,
    ) -> wp.vec4:
        """Radiance and alpha of one camera sample (the shell gives the primary ray and its hit)."""
        return trace_path(scene, cam, ray.t_near, ray.o, ray.d, ray.t_max, hit, params.max_depth, cs.seed, cs.index,
                          rec, cs.pixel, cs.time)

    return trace


SPEC = IntegratorSpec(make_trace=make_path_trace, params_type=DepthParams, make_params=depth_params,
                      jitter_single_sample=True)
