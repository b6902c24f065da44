"""The UsdLux light kinds dispatched by tag, and the ONE generated dispatch for each operation.

``KIND_MODULES`` is the ordered list of per-kind modules; a module's ``KIND`` (a
``warp_rt.core.scene.LightKind``) is the tag stored in ``LightData.kind``.  Each module defines,
with these exact signatures (pbrt-v4's ``Light`` interface, one file per kind):

* ``sample_li(light, p, u1, u2) -> LightSample``: a direction from p toward the light row,
  the radiance along it (untextured, unshaped), its solid-angle pdf (0: delta);
* ``pdf_li(light, p, wi) -> float``: the pdf with which sample_li produces wi;
* ``intersect(light, o, d, t_max) -> LightHit``: the emitting surface a ray meets and its
  radiance (``common.LightHit(t, le)``; the miss is ``light_miss(t_max)``: t_max, no radiance);
* ``irradiance(light, p, n) -> vec3``: unshadowed irradiance for the raycast preview;
* ``is_delta(light: Light) -> bool`` (host) and ``delta(light: LightData) -> bool`` (device):
  no ray can hit it (no MIS); optionally ``has_extent(light) -> bool`` (host) where a delta
  light still casts soft shadows (a line light), default ``not is_delta``;
* optionally ``texture_factor(scene, k, light, q) -> vec3`` (light = scene.lights[k]): a texture on the emission at the
  light point q (RectLight ``texture:file``), applied only when ``Features.textures``.

``make_light_dispatch(kinds, textures, shaping)`` builds, for the kinds given, one chain of ``wp.func``
links per operation, ``if light.kind == K: return module.op(...)`` else the next link (generated over the
registry, like pbrt's ``TaggedPointer::Dispatch``).  A link names its kind's function by closure, so Warp's
kernel-cache hash covers every kind's code without generating any code first; the emission
factors every kind shares (UsdLux ShapingAPI, ``shaping.py``) and the texture factors are
applied there, in one place.  Kinds absent from ``kinds`` are not compiled in.

The DomeLight (``dome.py``) and the emissive triangles (``emissive_triangles.py``) are not
rows of the light table: the sampler (``sampler.py``) treats each as one group.

Adding a light kind: a ``LightKind`` value, its host reading in ``warp_rt/usd/lights.py``, a
module here with the functions above, and one line in ``KIND_MODULES``.
"""

from __future__ import annotations

import functools
from types import ModuleType
from typing import NamedTuple

import warp as wp

from ..motion.device import light_at
from ..device.types import LightData, SceneData
from ...core.scene import Light, LightKind
from . import cylinder, disk, distant, line, point, rect, sphere
from .common import LightHit, LightSample, never_hit, no_pdf_li, null_sample
from .shaping import shaping_factor

#: Every UsdLux kind stored in the light table, in dispatch order (most common first).
KIND_MODULES: tuple[ModuleType, ...] = (rect, sphere, disk, distant, point, cylinder, line)

#: Every tag in the light table, in dispatch order.
ALL_KINDS: tuple[LightKind, ...] = tuple(m.KIND for m in KIND_MODULES)

#: Kind -> module.
MODULE_OF: dict[LightKind, ModuleType] = {m.KIND: m for m in KIND_MODULES}

#: The kinds that can be delta lights (all their rows may be, with no area sampling needed).
DELTA_CAPABLE_KINDS: tuple[LightKind, ...] = (LightKind.POINT, LightKind.DISTANT)


def is_delta_light(light: Light) -> bool:
    """Host: a light no ray can hit (a point, a DistantLight of angle 0): hard shadows, no MIS."""
    module = MODULE_OF.get(light.kind)
    return module is not None and module.is_delta(light)


def has_extent(light: Light) -> bool:
    """Host: a light whose shadows are soft (an area, an angle or a length: Features.soft_shadows)."""
    module = MODULE_OF.get(light.kind)
    if module is None:
        return False
    if hasattr(module, "has_extent"):
        return module.has_extent(light)
    return not module.is_delta(light)


class LightDispatch(NamedTuple):
    """The generated per-kind dispatch (all ``wp.func``).

    On a light row (``LightData``; the kind's own formulas, no texture, no shaping):

    * ``sample_row(light, p, u1, u2) -> LightSample``, ``pdf_row(light, p, wi) -> float``,
      ``intersect_row(light, o, d, t_max) -> LightHit``,
      ``irradiance_row(light, p, n) -> vec3``, ``delta_row(light) -> bool``;

    on light row k of ``scene.lights`` at the sample's ``time`` (what integrators call: texture and
    shaping applied; a moving light posed at ``time`` when compiled with ``moving``, ``device.motion.light_at``):

    * ``sample_li(scene, k, p, u1, u2, time) -> LightSample``; ``pdf_li(scene, k, p, wi, time) -> float``;
    * ``le(scene, k, o, d, t_max, time) -> LightHit``: the light along the ray;
    * ``irradiance(scene, k, p, n, time) -> vec3``: unshadowed (raycast);
    * ``is_delta(scene, k) -> bool``.
    """

    sample_row: object
    pdf_row: object
    intersect_row: object
    irradiance_row: object
    delta_row: object
    sample_li: object
    pdf_li: object
    le: object
    irradiance: object
    is_delta: object


@functools.cache
def make_light_dispatch(kinds: tuple[LightKind, ...] = ALL_KINDS,
                        textures: bool = False, shaping: bool = False, moving: bool = False) -> LightDispatch:
    """The dispatch over ``kinds`` (registry order kept), with texture/shaping factors and the posing of
    moving lights (``Features.moving_lights``) compiled in or not."""
    wanted = set(kinds)
    modules = [m for m in KIND_MODULES if m.KIND in wanted]
    n = len(modules)
    tags = [int(m.KIND) for m in modules]
    samplers = [m.sample_li for m in modules]
    pdfs = [m.pdf_li for m in modules]
    hits = [m.intersect for m in modules]
    irrs = [m.irradiance for m in modules]
    deltas = [m.delta for m in modules]
    texs = [getattr(m, "texture_factor", None) if textures else None for m in modules]
    has_tex = [t is not None for t in texs]
    distant_tag = int(LightKind.DISTANT)

    # --- the generated chains: ``if light.kind == K: return module.op(...)`` per kind -------------
    # (each link a closure over its tag, the kind's function and the rest of the chain: Warp resolves and
    # hashes them when the link is declared, so no code generation is needed to know the kernel's hash)
    # the chains' ends: what a kind not compiled in gives (common's no_pdf_li and never_hit serve the point lights too)
    sample_row, pdf_row, intersect_row = _no_sample, no_pdf_li, never_hit
    irradiance_row, delta_row = _no_irradiance, _no_delta
    texture_at = _no_texture
    for i in reversed(range(n)):
        sample_row = _sample_link(tags[i], samplers[i], sample_row)
        pdf_row = _pdf_link(tags[i], pdfs[i], pdf_row)
        intersect_row = _intersect_link(tags[i], hits[i], intersect_row)
        irradiance_row = _irradiance_link(tags[i], irrs[i], irradiance_row)
        delta_row = _delta_link(tags[i], deltas[i], delta_row)
        if has_tex[i]:
            texture_at = _texture_link(tags[i], texs[i], texture_at)

    # --- on scene rows: the emission factors every kind shares, in one place ---------------------

    @wp.func
    def row_at(scene: wp.ref[SceneData], k: int, time: float) -> LightData:
        if wp.static(moving):
            return light_at(scene, scene.light.lights[k], time)
        return scene.light.lights[k]

    @wp.func
    def sample_li(scene: wp.ref[SceneData], k: int, p: wp.vec3, u1: float, u2: float, time: float) -> LightSample:
        light = row_at(scene, k, time)
        s = sample_row(light, p, u1, u2)
        if wp.static(textures):
            s.li = wp.cw_mul(s.li, texture_at(scene, k, light, s.p_light))
        if wp.static(shaping):
            s.li = wp.cw_mul(s.li, shaping_factor(scene, light, -s.wi))
        return s

    @wp.func
    def pdf_li(scene: wp.ref[SceneData], k: int, p: wp.vec3, wi: wp.vec3, time: float) -> float:
        return pdf_row(row_at(scene, k, time), p, wi)

    @wp.func
    def le(scene: wp.ref[SceneData], k: int, o: wp.vec3, d: wp.vec3, t_max: float, time: float) -> LightHit:
        light = row_at(scene, k, time)
        r = intersect_row(light, o, d, t_max)
        if wp.static(textures):
            r.le = wp.cw_mul(r.le, texture_at(scene, k, light, o + r.t * d))
        if wp.static(shaping):
            r.le = wp.cw_mul(r.le, shaping_factor(scene, light, -d))
        return r

    @wp.func
    def irradiance(scene: wp.ref[SceneData], k: int, p: wp.vec3, n_surface: wp.vec3, time: float) -> wp.vec3:
        light = row_at(scene, k, time)
        e = irradiance_row(light, p, n_surface)
        if wp.static(shaping):
            # as for the far-field intensity: the direction from the light's origin (none for a distant light)
            if light.kind != wp.static(distant_tag):
                e = wp.cw_mul(e, shaping_factor(scene, light, wp.normalize(p - light.position)))
        return e

    @wp.func
    def is_delta(scene: wp.ref[SceneData], k: int) -> bool:
        return delta_row(scene.light.lights[k])

    return LightDispatch(sample_row, pdf_row, intersect_row, irradiance_row, delta_row,
                         sample_li, pdf_li, le, irradiance, is_delta)


# --- the chains' links and ends: ``if light.kind == tag: return op(...)``, else the rest of the chain ---------
# A link refers to its tag, the kind's function and the rest by closure: Warp hashes all three with the link
# when the kernel is hashed, so the kernel-cache key is the same in every process and covers the kinds' code.


def _sample_link(tag: int, op, rest):
    @wp.func
    def sample_link(light: LightData, p: wp.vec3, u1: float, u2: float) -> LightSample:
        if light.kind == tag:
            return op(light, p, u1, u2)
        return rest(light, p, u1, u2)

    return sample_link


def _pdf_link(tag: int, op, rest):
    @wp.func
    def pdf_link(light: LightData, p: wp.vec3, wi: wp.vec3) -> float:
        if light.kind == tag:
            return op(light, p, wi)
        return rest(light, p, wi)

    return pdf_link


def _intersect_link(tag: int, op, rest):
    @wp.func
    def intersect_link(light: LightData, o: wp.vec3, d: wp.vec3, t_max: float) -> LightHit:
        if light.kind == tag:
            return op(light, o, d, t_max)
        return rest(light, o, d, t_max)

    return intersect_link


def _irradiance_link(tag: int, op, rest):
    @wp.func
    def irradiance_link(light: LightData, p: wp.vec3, n_surface: wp.vec3) -> wp.vec3:
        if light.kind == tag:
            return op(light, p, n_surface)
        return rest(light, p, n_surface)

    return irradiance_link


def _delta_link(tag: int, op, rest):
    @wp.func
    def delta_link(light: LightData) -> bool:
        if light.kind == tag:
            return op(light)
        return rest(light)

    return delta_link


def _texture_link(tag: int, op, rest):
    @wp.func
    def texture_link(scene: wp.ref[SceneData], k: int, light: LightData, q: wp.vec3) -> wp.vec3:
        if light.kind == tag:
            return op(scene, k, light, q)
        return rest(scene, k, light, q)

    return texture_link


@wp.func
def _no_sample(light: LightData, p: wp.vec3, u1: float, u2: float) -> LightSample:
    """End of the sample chain: a kind not compiled in contributes nothing."""
    return null_sample(p)


@wp.func
def _no_irradiance(light: LightData, p: wp.vec3, n_surface: wp.vec3) -> wp.vec3:
    """End of the irradiance chain."""
    return wp.vec3(0.0, 0.0, 0.0)


@wp.func
def _no_delta(light: LightData) -> bool:
    """End of the delta chain."""
    return False


@wp.func
def _no_texture(scene: wp.ref[SceneData], k: int, light: LightData, q: wp.vec3) -> wp.vec3:
    """End of the texture chain (and the whole chain of kinds without a texture): no factor."""
    return wp.vec3(1.0, 1.0, 1.0)


def dispatch_for(features) -> LightDispatch:
    """The dispatch an integrator compiled for ``features`` uses: every kind, its texture, shaping and
    moving-light flags."""
    return make_light_dispatch(ALL_KINDS, bool(features.textures), bool(features.light_shaping),
                               bool(getattr(features, "moving_lights", False)))
