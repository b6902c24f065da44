"""The light sampler: the one choice among all emitters, and its probability, for every integrator.

Groups: each UsdLux light (not the dome; its kind's module through the generated dispatch,
``registry.make_light_dispatch``), then one group for all emissive triangles (a triangle is
then picked by power, ``emissive_triangles.sample_emitter``), then the dome (``dome.py``).
The group is chosen uniformly: probability ``1 / light_group_count``.
"""

from __future__ import annotations

import warp as wp

from ..device.types import SceneData
from ..features import Features
from .dome import EnvSample, environment_pdf, environment_sample, portal_pdf, portal_sample
from .emissive_triangles import emitter_row, make_emitter_ops
from .registry import dispatch_for

#: A fresh uniform is recovered from the group choice's remainder; kept below 1.
ONE_MINUS_ULP = 0.99999994


@wp.struct
class LightLiSample:
    """One next-event sample.

    ``pdf`` is the solid-angle pdf of ``wi`` given the chosen group (0 for a delta
    light); ``choice`` the group's probability: the full pdf is ``choice * pdf``.
    ``li`` is the radiance arriving along wi (textures included), ``dist`` the distance
    to the sampled point (1e30 for the dome), ``found`` 0 when nothing was sampled,
    ``light`` the UsdLux light row sampled (-1: an emissive triangle or the dome), for
    light and shadow linking (warp_rt.rendering.lights.linking).
    """

    wi: wp.vec3
    li: wp.vec3
    pdf: float
    dist: float
    choice: float
    delta: int
    found: int
    light: int


def make_light_sampler(features: Features):
    """(light_group_count, sample_li, light_hit_pdf, emitter_hit_pdf, environment_hit_pdf) for ``features``.

    * ``light_group_count(scene) -> int``
    * ``sample_li(scene, p, u_group, u1, u2, time) -> LightLiSample``
    * ``light_hit_pdf(scene, k, p, wi, time) -> float``: full pdf (choice included) with which
      sample_li would have produced wi toward UsdLux light k (for MIS of a BSDF ray);

    ``time`` is the camera sample's (where a moving light or emissive mesh is: ``Features.moving_lights``).
    * ``emitter_hit_pdf(scene, obj, face, p, wi, t_hit, time) -> float``: the same for the
      emissive triangle a ray hit (0 if it is no emitter row);
    * ``environment_hit_pdf(scene, p, wi) -> float``: the same for the dome (through its portals, if any).
    """
    f = features
    lights = dispatch_for(features)
    light_sample_li, light_pdf_li, light_delta = lights.sample_li, lights.pdf_li, lights.is_delta
    emitters = make_emitter_ops(bool(getattr(features, "moving_lights", False)))
    sample_emitter, emitter_pdf = emitters.sample, emitters.pdf
    one_minus_ulp = wp.constant(ONE_MINUS_ULP)

    @wp.func
    def light_group_count(scene: wp.ref[SceneData]) -> int:
        n = int(0)
        if wp.static(f.lights):
            n += scene.light.num_lights
        if wp.static(f.emission):
            if scene.light.num_emitters > 0:
                n += 1
        if wp.static(f.environment):
            # at run time too: a kernel compiled with the environment may render a dome-less scene
            if scene.env.env_texture >= 0 or wp.max(scene.env.env_const) > 0.0:
                n += 1
        return n

    @wp.func
    def choice_prob(scene: wp.ref[SceneData]) -> float:
        n = light_group_count(scene)
        return wp.where(n > 0, 1.0 / float(wp.max(n, 1)), 0.0)

    @wp.func
    def sample_li(scene: wp.ref[SceneData], p: wp.vec3, u_group: float, u1: float, u2: float,
                  time: float) -> LightLiSample:
        out = LightLiSample()
        out.dist = 1.0e30
        out.light = -1
        n_groups = light_group_count(scene)
        if n_groups == 0:
            return out
        out.choice = 1.0 / float(n_groups)
        g = wp.min(int(u_group * float(n_groups)), n_groups - 1)
        u_sel = wp.min(u_group * float(n_groups) - float(g), one_minus_ulp)  # the remainder: a fresh uniform
        if wp.static(f.lights):
            if g < scene.light.num_lights:
                ls = light_sample_li(scene, g, p, u1, u2, time)
                out.li = ls.li
                out.wi = ls.wi
                out.pdf = ls.pdf
                out.dist = ls.dist
                out.delta = wp.where(light_delta(scene, g) or ls.pdf <= 0.0, 1, 0)
                out.found = 1
                out.light = g
                return out
            g = g - scene.light.num_lights
        if wp.static(f.emission):
            if scene.light.num_emitters > 0:
                if g == 0:
                    ls = sample_emitter(scene, p, u_sel, u1, u2, time)
                    out.wi = ls.wi
                    out.li = ls.li
                    out.pdf = ls.pdf
                    out.dist = ls.dist
                    out.found = 1
                    return out
                g = g - 1
        if wp.static(f.environment):
            es = EnvSample()
            if wp.static(f.dome_portals):
                if scene.light.num_portals > 0:
                    es = portal_sample(scene, p, u_sel, u1, u2)
                else:
                    es = environment_sample(scene, u1, u2)
            else:
                es = environment_sample(scene, u1, u2)
            out.wi = es.d
            out.li = es.radiance
            out.pdf = es.pdf
            out.found = 1
        return out

    @wp.func
    def light_hit_pdf(scene: wp.ref[SceneData], k: int, p: wp.vec3, wi: wp.vec3, time: float) -> float:
        return choice_prob(scene) * light_pdf_li(scene, k, p, wi, time)

    @wp.func
    def emitter_hit_pdf(scene: wp.ref[SceneData], obj: int, face: int, p: wp.vec3, wi: wp.vec3, t_hit: float,
                        time: float) -> float:
        return choice_prob(scene) * emitter_pdf(scene, emitter_row(scene, obj, face), p, wi, t_hit, time)

    @wp.func
    def environment_hit_pdf(scene: wp.ref[SceneData], p: wp.vec3, wi: wp.vec3) -> float:
        if wp.static(f.dome_portals):
            if scene.light.num_portals > 0:
                return choice_prob(scene) * portal_pdf(scene, p, wi)
        return choice_prob(scene) * environment_pdf(scene, wi)

    return light_group_count, sample_li, light_hit_pdf, emitter_hit_pdf, environment_hit_pdf
