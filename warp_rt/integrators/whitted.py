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

from ..device.bsdf import (
    fresnel_dielectric_exact,
    fresnel_schlick,
    fresnel_schlick_dielectric,
    ggx_sample_reflection,
    preview_diffuse,
    preview_eval,
    preview_f0,
    preview_f90,
    preview_specular_albedo_bound,
    reflect,
    refract,
)
from ..bsdf.dielectric import beer_lambert, make_dielectric_sample, thin_sheet
from ..bsdf.flags import FLAG_GLOSSY
from ..device.camera import CameraRay, CameraSample
from ..device.environment import environment_radiance, rect_light_factor_at
from ..device.materials import make_hit_surface_at, make_surface_material
from ..device.motion import make_timed_traversal
from ..device.light_sample import (
    LightSample,
    sample_distant_light,
    sample_emitter,
    sample_light,
    sample_point_light,
)
from ..device.traverse import face_forward, spawn_ray_origin
from ..device.types import LIGHT_DISTANT, LIGHT_POINT, CameraData, Hit, MaterialData, SceneData, Surface
from ..device.record import (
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
from ..lights.emitted import light_is_delta
from ..lights.hits import make_lights_met
from ..lights.shaping import shaping_factor
from ..settings import RenderSettings
from . import IntegratorSpec

#: Capacity of the per-sample ray stack: enough for glossy_samples rays at the first
#: hit plus a Fresnel split at every deeper level of max_depth; a ray that finds the
#: stack full is dropped (its weight is lost, which only happens past ~16 branches).
STACK_SIZE = 24
#: GGX rays a camera-ray hit can spawn: never more than half the free stack (the camera ray's
#: hit finds it empty), so --glossy-samples above this trace this many (the cost study says so).
GLOSSY_SAMPLES_CAP = STACK_SIZE // 2
#: Roughness below which a lobe is a mirror: alpha = roughness^2 < 1e-4 would make
#: GGX a spike that float32 sampling cannot resolve.
MIRROR_ROUGHNESS = 0.01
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
    """The Whitted ``trace`` for ``features`` (see warp_rt.integrators.shell.TRACE_SIGNATURE)."""
    f = features
    surface_material = make_surface_material(features)
    hit_surface = make_hit_surface_at(features)
    scene_intersect, scene_occluded = make_timed_traversal(features)  # at the camera sample's time
    mirror_roughness = wp.constant(MIRROR_ROUGHNESS)
    shadow_end = wp.constant(SHADOW_END_FRACTION)
    lights_met = make_lights_met(features)
    dielectric_sample = make_dielectric_sample(features)
    schlick = wp.constant(1 if f.fresnel_schlick else 0)

    @wp.func(inline=True)
    def shadow_ray(
        scene: SceneData, s: Surface, wi: wp.vec3, dist: float, contrib: wp.vec3, tr: Trace, weight: wp.vec3
    ) -> wp.vec3:
        """``contrib`` if nothing blocks the way from s toward wi up to dist, else 0 (and record the ray)."""
        blocked = False
        o = spawn_ray_origin(s, wi)
        if wp.static(f.shadows):
            blocked = scene_occluded(scene, o, wi, dist * (1.0 - shadow_end), tr.time)
        out = wp.where(blocked, wp.vec3(0.0, 0.0, 0.0), contrib)
        if wp.static(f.record):
            flags = wp.where(blocked, int(FLAG_BLOCKED), 0)
            end = o + wi * wp.min(dist, tr.rec.miss_length)
            record_segment(tr.rec, tr.pixel, o, end, SEG_SHADOW, wp.uint32(0), wp.vec3(0.0, 0.0, 0.0), weight,
                           wp.cw_mul(weight, out), tr.depth + 1, tr.sample, flags)
        return out

    @wp.func(inline=True)
    def direct_light(
        scene: SceneData,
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
        diffuse = preview_diffuse(mat) * (1.0 / wp.pi)
        if wp.static(f.lights):
            for li in range(scene.num_lights):
                light = scene.lights[li]
                delta = light_is_delta(light)
                count = wp.where(delta, 1, shadow_samples)
                for k in range(count):
                    ls = LightSample()
                    if wp.static(f.soft_shadows):
                        ls = sample_light(light, s.p, wp.randf(rng), wp.randf(rng))
                        if wp.static(f.textures):
                            ls.li = wp.cw_mul(ls.li, rect_light_factor_at(scene, li, ls.p_light))
                    else:  # every light is a delta: no random numbers, no dispatch over area kinds
                        if light.kind == LIGHT_POINT:
                            ls = sample_point_light(light, s.p)
                        else:
                            ls = sample_distant_light(light, s.p, 0.5, 0.5)
                    if wp.static(f.light_shaping):
                        ls.li = wp.cw_mul(ls.li, shaping_factor(scene, light, -ls.wi))
                    cos_n = wp.dot(n, ls.wi)
                    if cos_n > 0.0 and wp.max(ls.li) > 0.0:
                        fcos = diffuse * cos_n
                        if wp.static(f.specular):
                            if spec_by_rays == 0 or (delta and mat.roughness >= mirror_roughness):
                                fcos = preview_eval(mat, n, wo, ls.wi)
                        contrib = wp.cw_mul(fcos, ls.li)
                        if ls.pdf > 0.0:
                            contrib = contrib / ls.pdf
                        share = weight / float(count)
                        total = total + wp.cw_mul(share, shadow_ray(scene, s, ls.wi, ls.dist, contrib, tr, share))
        if wp.static(f.emission):
            if scene.num_emitters > 0:
                share = weight / float(shadow_samples)
                for k in range(shadow_samples):
                    ls = sample_emitter(scene, s.p, wp.randf(rng), wp.randf(rng), wp.randf(rng))
                    cos_n = wp.dot(n, ls.wi)
                    if cos_n > 0.0 and ls.pdf > 0.0 and wp.max(ls.li) > 0.0:
                        fcos = diffuse * cos_n
                        if wp.static(f.specular):
                            if spec_by_rays == 0:
                                fcos = preview_eval(mat, n, wo, ls.wi)
                        contrib = wp.cw_mul(fcos, ls.li) / ls.pdf
                        total = total + wp.cw_mul(share, shadow_ray(scene, s, ls.wi, ls.dist, contrib, tr, share))
        return total

    @wp.func(inline=True)
    def lights_seen(scene: SceneData, o: wp.vec3, d: wp.vec3, t_hit: float) -> wp.vec3:
        """Radiance of area lights that the ray meets before t_hit (lights are visible to rays)."""
        c = wp.vec3(0.0, 0.0, 0.0)
        if wp.static(f.lights):
            c = lights_met(scene, o, d, t_hit, o, 0.0)  # through the lights' BVH (warp_rt.lights.hits)
        return c

    @wp.func
    def dielectric_fresnel(cos_i: float, eta: float) -> float:
        if wp.static(f.fresnel_schlick):
            return fresnel_schlick_dielectric(cos_i, eta)
        return fresnel_dielectric_exact(cos_i, eta)

    @wp.func(inline=True)
    def trace_sample(
        scene: SceneData,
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
        stack_o[0] = o0
        stack_d[0] = d0
        stack_w[0] = wp.vec3(1.0, 1.0, 1.0)
        stack_depth[0] = 1
        stack_kind[0] = SEG_CAMERA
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
                here = wp.cw_mul(w, lights_seen(scene, o, d, t_hit))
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
            s = hit_surface(scene, cam, hit, o, d, wp.where(depth == 1, t_near0 + hit.t, 0.0), time)
            mat = surface_material(scene, s)
            wo = -d
            n = face_forward(s.ns, d)
            if wp.static(f.absorption):
                if s.front == 0 and mat.thin_walled == 0:  # the segment ran inside this solid
                    w = wp.cw_mul(w, beer_lambert(mat, hit.t))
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
            local = direct_light(
                scene, s, mat, n, wo, spec_by_rays, shadow_samples, wp.rand_init(wp.randi(rng)), tr, w * opacity
            )
            if wp.static(f.environment):  # the dome as an unoccluded ambient term on the diffuse lobe
                # the diffuse lobe's albedo under the specular layer is (1 - Es(cos_o)) (preview_eval's
                # coupling, integrated): the plain diffuseColor plus the reflection rays' share returned
                # up to 1.5x the dome in a white furnace
                es_o = preview_specular_albedo_bound(
                    wp.max(wp.max(f0[0], f0[1]), f0[2]), f90, wp.max(wp.dot(n, wo), 0.0),
                    wp.clamp(mat.roughness, 0.0, 1.0))
                ambient = wp.cw_mul(w * (opacity * (1.0 - es_o)), wp.cw_mul(preview_diffuse(mat), scene.background))
                local = local + ambient
                if wp.static(f.record):
                    record_add_contribution(rec, tr.row, ambient)
            color = color + local
            mirror_w = wp.vec3(0.0, 0.0, 0.0)
            if wp.static(f.reflection):
                cos_o = wp.max(wp.dot(n, wo), 0.0)
                if mat.roughness < mirror_roughness:
                    mirror_w = fresnel_schlick(cos_o, f0, f90) * opacity
                elif spawns_glossy != 0:
                    alpha_g = mat.roughness * mat.roughness
                    count = wp.where(depth == 1, glossy_samples, 1)
                    # never more rays than half the free stack: deeper hits need room for their own
                    # branches, and a ray dropped on a full stack loses its weight (64 glossy samples
                    # returned a third of a rough metal's reflection); the average stays unbiased
                    count = wp.max(1, wp.min(count, (STACK_SIZE - top) // 2))
                    for k in range(count):
                        g = ggx_sample_reflection(wo, n, alpha_g, wp.randf(rng), wp.randf(rng))
                        wi = wp.vec3(g[0], g[1], g[2])
                        h = wp.normalize(wo + wi)
                        fg = fresnel_schlick(wp.max(wp.dot(wo, h), 0.0), f0, f90)
                        wg = wp.cw_mul(w, fg) * (g[3] * opacity / float(count))
                        if g[3] > 0.0 and wp.max(wg) >= min_weight and top < STACK_SIZE:
                            stack_o[top] = spawn_ray_origin(s, wi)
                            stack_d[top] = wi
                            stack_w[top] = wg
                            stack_depth[top] = depth + 1
                            stack_kind[top] = SEG_GLOSSY
                            top += 1
            # --- the dielectric layer: Fresnel-weighted reflection and refraction ------
            if wp.static(f.refraction):
                if opacity < 1.0:
                    rough = int(0)
                    if wp.static(f.rough_transmission):
                        if mat.roughness >= mirror_roughness and mat.thin_walled == 0 and mat.rough_transmission != 0:
                            rough = 1
                    if rough != 0:
                        # rough dielectric (warp_rt.bsdf.dielectric): sampled glossy reflection and
                        # refraction rays, as many as the glossy reflection's, with the same stack rule
                        count = wp.where(depth == 1, glossy_samples, 1)
                        count = wp.max(1, wp.min(count, (STACK_SIZE - top) // 2))
                        for k in range(count):
                            ds = dielectric_sample(mat, s.front, n, wo, wp.randf(rng), wp.randf(rng), wp.randf(rng))
                            wt = wp.cw_mul(w, ds.weight) * ((1.0 - opacity) / float(count))
                            if ds.flags != 0 and wp.max(wt) >= min_weight and top < STACK_SIZE:
                                stack_o[top] = spawn_ray_origin(s, ds.wi)
                                stack_d[top] = ds.wi
                                stack_w[top] = wt
                                stack_depth[top] = depth + 1
                                stack_kind[top] = wp.where(ds.flags == FLAG_GLOSSY, int(SEG_GLOSSY),
                                                           int(SEG_REFRACTION))
                                top += 1
                    else:
                        cos_i = wp.dot(wo, n)
                        tint = wp.vec3(1.0, 1.0, 1.0)
                        if wp.static(f.absorption):
                            tint = wp.vec3(1.0, 1.0, 1.0) - mat.trans_absorb
                        refl = wp.vec3(1.0, 1.0, 1.0)
                        trans = wp.vec3(0.0, 0.0, 0.0)
                        dt = wp.vec3(0.0, 0.0, 0.0)
                        thin = int(0)
                        if wp.static(f.thin_walled):
                            if mat.thin_walled != 0:
                                thin = 1
                                sheet = thin_sheet(cos_i, mat.ior, tint, schlick)
                                refl = sheet.r
                                trans = sheet.t
                                dt = -wo  # two parallel interfaces: no bend
                        if thin == 0:
                            eta = wp.where(s.front != 0, mat.ior, 1.0 / mat.ior)  # n_transmitted / n_incident
                            fr = dielectric_fresnel(cos_i, eta)
                            t = refract(wo, n, eta)
                            if t[3] == 0.0:
                                fr = 1.0  # total internal reflection
                            refl = wp.vec3(fr, fr, fr)
                            trans = tint * (1.0 - fr)
                            dt = wp.vec3(t[0], t[1], t[2])
                        mirror_w = mirror_w + refl * (1.0 - opacity)
                        wt = wp.cw_mul(w, trans) * (1.0 - opacity)
                        if wp.max(trans) > 0.0 and wp.max(wt) >= min_weight and top < STACK_SIZE:
                            stack_o[top] = spawn_ray_origin(s, dt)
                            stack_d[top] = dt
                            stack_w[top] = wt
                            stack_depth[top] = depth + 1
                            stack_kind[top] = SEG_REFRACTION
                            top += 1
            if wp.static(f.secondary_rays):
                wm = wp.cw_mul(w, mirror_w)
                if wp.max(wm) >= min_weight and top < STACK_SIZE:
                    dr = reflect(wo, n)
                    stack_o[top] = spawn_ray_origin(s, dr)
                    stack_d[top] = dr
                    stack_w[top] = wm
                    stack_depth[top] = depth + 1
                    stack_kind[top] = SEG_REFLECTION
                    top += 1
        return wp.vec4(color[0], color[1], color[2], alpha)

    @wp.func
    def trace(
        scene: SceneData, cam: CameraData, params: WhittedParams, ray: CameraRay, hit: Hit, cs: CameraSample,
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
