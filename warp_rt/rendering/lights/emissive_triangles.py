"""Emissive triangles (meshes with an emissive material, UsdLux MeshLightAPI): one emitter row per triangle.

Rows are laid out per placement by the host (``upload.emitters.emitter_rows``); a triangle is
picked by power through ``emitter_cdf`` (binary search), then a uniform point on it.  Not a
UsdLux tag: the light sampler treats all rows as one group.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import warp as wp

from ..motion.device import emitter_at
from ..device.types import EmitterData, SceneData
from .common import LightSample, area_to_solid_angle, null_sample

#: A point closer to an emitting triangle's plane than this fraction of the triangle's size
#: counts as lying in it (float32 hit points on the triangle are ~1e-7 relative off the plane).
COPLANAR_FRACTION = wp.constant(1.0e-4)


@wp.func
def emitter_select_prob(scene: wp.ref[SceneData], i: int) -> float:
    """Probability that sample_emitter picks emitter row i (cdf[i] - cdf[i - 1]); 0 out of range."""
    if i < 0 or i >= scene.light.num_emitters:
        return 0.0
    prev = float(0.0)
    if i > 0:
        prev = scene.light.emitter_cdf[i - 1]
    return scene.light.emitter_cdf[i] - prev


@wp.func
def find_emitter(scene: wp.ref[SceneData], u: float) -> int:
    """Emitter row chosen by u in [0, 1): the first i with cdf[i] > u (binary search); -1 if none."""
    n = scene.light.num_emitters
    if n <= 0:
        return -1
    lo = int(0)
    hi = n - 1
    while lo < hi:
        mid = (lo + hi) // 2
        if scene.light.emitter_cdf[mid] > u:
            hi = mid
        else:
            lo = mid + 1
    return lo


@wp.func
def sample_emitter_row(em: EmitterData, prob: float, p: wp.vec3, u1: float, u2: float) -> LightSample:
    """A uniform point on emitter row ``em`` picked with probability ``prob``: pdf_w = prob d^2 / (area |cos|)."""
    if prob <= 0.0 or em.area <= 0.0:
        return null_sample(p)  # only when every emitter has zero power (or a degenerate row)
    su = wp.sqrt(u1)
    q = em.v0 + em.e1 * (su * (1.0 - u2)) + em.e2 * (su * u2)
    return area_to_solid_angle(p, q, em.normal, prob / em.area, em.radiance, em.double_sided)


@wp.func
def sample_emitter(scene: wp.ref[SceneData], p: wp.vec3, u_select: float, u1: float, u2: float) -> LightSample:
    """Sample an emissive triangle by power (emitter_cdf), then a uniform point on it (the rows as uploaded,
    at the render time; ``make_emitter_ops`` for moving ones).

    The pdf includes the selection probability: pdf_w = p_select * d^2 / (area * |cos|).
    The emitter row picked is ``find_emitter(scene, u_select)``.
    """
    i = find_emitter(scene, u_select)
    if i < 0:
        return null_sample(p)
    return sample_emitter_row(scene.light.emitters[i], emitter_select_prob(scene, i), p, u1, u2)


@wp.func
def emitter_row(scene: wp.ref[SceneData], obj: int, face: int) -> int:
    """Emitter row of triangle ``face`` of object row ``obj`` (a hit's obj and face), or -1 if not emissive.

    Rows are laid out per placement (build.emitter_rows): obj_emitter_base[obj] +
    tri_emitter_rank[proto_tri_offset[proto] + face].
    """
    base = scene.light.obj_emitter_base[obj]
    if base < 0:
        return -1
    rank = scene.light.tri_emitter_rank[scene.geom.proto_tri_offset[scene.geom.obj_proto[obj]] + face]
    if rank < 0:
        return -1
    return base + rank


@wp.func
def emitter_pdf(em: EmitterData, p_select: float, p: wp.vec3, wi: wp.vec3, t_hit: float) -> float:
    """Solid-angle pdf with which sample_emitter produces wi when the ray p + t wi hits ``em`` at t_hit.

    Args:
        em: the hit emitter row.
        p_select: its selection probability (emitter_select_prob).
        p: ray origin (unused: the distance is t_hit; kept for symmetry with the kinds' pdf_li).
        wi: unit ray direction.
        t_hit: hit distance along wi.
    """
    cos_l = wp.dot(em.normal, wi)  # < 0: the ray meets the emitting (normal) side
    if cos_l >= 0.0 and em.double_sided == 0:
        return 0.0
    cos_l = wp.abs(cos_l)
    if cos_l <= 0.0 or em.area <= 0.0:
        return 0.0
    return p_select * t_hit * t_hit / (em.area * cos_l)


@wp.func
def emitter_pdf(scene: wp.ref[SceneData], em_index: int, p: wp.vec3, wi: wp.vec3, t_hit: float) -> float:  # noqa: F811
    """As above for emitter row em_index, e.g. ``emitter_row(scene, hit.obj, hit.face)`` of the hit triangle."""
    if em_index < 0 or em_index >= scene.light.num_emitters:
        return 0.0
    return emitter_pdf(scene.light.emitters[em_index], emitter_select_prob(scene, em_index), p, wi, t_hit)


@wp.func
def polygon_edge_term(a: wp.vec3, b: wp.vec3, n: wp.vec3) -> float:
    """One edge of Lambert's polygon irradiance formula: angle(a, b) * (n . unit(a x b))."""
    c = wp.cross(a, b)
    lc = wp.length(c)
    if lc <= 0.0:
        return 0.0
    theta = wp.atan2(lc, wp.dot(a, b))
    return theta * wp.dot(n, c / lc)


@wp.func
def emitter_irradiance_unshadowed(em: EmitterData, p: wp.vec3, n: wp.vec3) -> wp.vec3:
    """Exact irradiance at p (normal n) from a uniformly emitting triangle, ignoring occlusion.

    Lambert's formula E = L / 2 * sum_i angle_i (n . gamma_i) (Arvo 1995), exact
    for a polygon wholly above the horizon of p; clamped at 0 otherwise (a preview).
    Only the emitting side counts unless the emitter is double-sided.
    """
    a = em.v0 - p
    b = em.v0 + em.e1 - p
    c = em.v0 + em.e2 - p
    facing = wp.dot(em.normal, a)  # < 0: p is on the emitting side
    if facing >= 0.0 and em.double_sided == 0:
        return wp.vec3(0.0, 0.0, 0.0)
    # p in the triangle's plane (on the emitter itself: an emissive surface's own triangle)
    # sees it edge-on: zero solid angle.  The formula's limit would give the full hemisphere
    # (pi L) with a random sign, which lit emissive surfaces by themselves (known-answer test
    # closed_emissive_furnace: 0.87 instead of Le (1 + rho) = 0.75).
    size = wp.max(wp.length(em.e1), wp.length(em.e2))
    if wp.abs(facing) <= COPLANAR_FRACTION * size:
        return wp.vec3(0.0, 0.0, 0.0)
    s = polygon_edge_term(a, b, n) + polygon_edge_term(b, c, n) + polygon_edge_term(c, a, n)
    # the sum is signed by the winding seen from p (the side of ``facing``) and by
    # which side of the horizon the triangle lies: positive when above, once oriented
    e = wp.max(0.5 * s * wp.sign(facing), 0.0)
    return em.radiance * e


class EmitterOps(NamedTuple):
    """What integrators call on the emitter table at a camera sample's ``time`` (all ``wp.func``):

    * ``sample(scene, p, u_select, u1, u2, time) -> LightSample`` (sample_emitter);
    * ``pdf(scene, em_index, p, wi, t_hit, time) -> float`` (emitter_pdf);
    * ``irradiance(scene, i, p, n, time) -> vec3`` (emitter_irradiance_unshadowed of row i).

    Compiled with ``moving`` (``Features.moving_lights``), a row whose object moves over the shutter is
    posed at ``time`` first (``device.motion.emitter_at``); the choice among rows keeps the render-time
    powers (any fixed choice is unbiased: the pdf uses the same probabilities)."""

    sample: object
    pdf: object
    irradiance: object


@functools.cache
def make_emitter_ops(moving: bool = False) -> EmitterOps:
    """The emitter operations with or without the posing of moving rows."""

    @wp.func
    def row_at(scene: wp.ref[SceneData], i: int, time: float) -> EmitterData:
        if wp.static(moving):
            return emitter_at(scene, scene.light.emitters[i], time)
        return scene.light.emitters[i]

    @wp.func
    def sample(scene: wp.ref[SceneData], p: wp.vec3, u_select: float, u1: float, u2: float,
               time: float) -> LightSample:
        i = find_emitter(scene, u_select)
        if i < 0:
            return null_sample(p)
        return sample_emitter_row(row_at(scene, i, time), emitter_select_prob(scene, i), p, u1, u2)

    @wp.func
    def pdf(scene: wp.ref[SceneData], em_index: int, p: wp.vec3, wi: wp.vec3, t_hit: float, time: float) -> float:
        if em_index < 0 or em_index >= scene.light.num_emitters:
            return 0.0
        return emitter_pdf(row_at(scene, em_index, time), emitter_select_prob(scene, em_index), p, wi, t_hit)

    @wp.func
    def irradiance(scene: wp.ref[SceneData], i: int, p: wp.vec3, n: wp.vec3, time: float) -> wp.vec3:
        return emitter_irradiance_unshadowed(row_at(scene, i, time), p, n)

    return EmitterOps(sample, pdf, irradiance)
