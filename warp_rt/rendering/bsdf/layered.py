"""The BSDF of a surface over all its layers: ``make_bsdf(features)`` -> sample / eval / pdf / delta.

Two layers, mixed by opacity (UsdPreviewSurface): the opaque layer (warp_rt.rendering.bsdf.opaque: diffuse
or Oren-Nayar, sheen, GGX specular, clearcoat) with weight ``opacity`` and the dielectric layer
(warp_rt.rendering.bsdf.dielectric: smooth, rough GGX after Walter et al. 2007, thin-walled, absorbing)
with weight ``1 - opacity``.

* ``sample(mat, s, n, wo, u_layer, u_lobe, u1, u2) -> BSDFSample``: the layer by ``u_layer``
  against opacity, then a lobe.  For non-delta samples ``pdf`` is the density of the whole
  mixture at wi (both layers' non-delta lobes: one-sample MIS) and ``weight`` = f cos / pdf;
  delta samples (smooth dielectric, thin wall) have pdf 0.  An opaque GGX sample of roughness
  < MIRROR_ROUGHNESS is flagged DELTA_REFLECTION yet keeps its finite pdf (alpha >= ALPHA_MIN).
* ``eval(mat, s, n, wo, wi, lobes) -> BSDFEval``: f cos of the lobes in the BSDFFlags mask
  ``lobes`` (DIFFUSE, GLOSSY: the opaque layer's; GLOSSY and GLOSSY_TRANSMISSION: the rough
  dielectric's reflection and refraction) and the mixture pdf of ``sample`` at wi.
* ``pdf(mat, s, n, wo, wi)``: that pdf alone.
* ``delta(mat, s, n, wo) -> DeltaLobes``: the delta lobes with their full weights (the opaque
  mirror and the smooth dielectric's Fresnel split), for Whitted's deterministic branching.

``n`` is the shading normal facing ``wo`` (face_forward); ``s.front`` picks the side of the
dielectric (entering: eta = ior).
"""

from __future__ import annotations

from typing import NamedTuple

import warp as wp

from .microfacet import reflect
from ..device.types import MaterialData, Surface
from ..features import Features
from .dielectric import MIRROR_ROUGHNESS, make_dielectric_layer
from .flags import FLAG_DELTA_REFLECTION, FLAG_DIFFUSE, FLAG_GLOSSY, FLAG_GLOSSY_TRANSMISSION
from .opaque import make_opaque_lobes, mirror_reflectance
from .sample import BSDFEval, BSDFSample, DeltaLobes

__all__ = ["BSDF", "BSDFEval", "BSDFSample", "DeltaLobes", "MIRROR_ROUGHNESS", "make_bsdf", "make_bsdf_sample"]

#: Every non-delta lobe (the eval mask of the path tracer).
LOBES_ALL = int(FLAG_DIFFUSE) | int(FLAG_GLOSSY) | int(FLAG_GLOSSY_TRANSMISSION)


class BSDF(NamedTuple):
    """The generated device functions of the layered BSDF (see the module docstring)."""

    sample: object
    eval: object
    pdf: object
    delta: object
    opaque: object  # warp_rt.rendering.bsdf.opaque.OpaqueLobes (lobe_probabilities, the layer's own eval)
    dielectric: object  # warp_rt.rendering.bsdf.dielectric.DielectricLayer


def make_bsdf(features: Features) -> BSDF:
    """The layered BSDF with only the lobes ``features`` calls for."""
    f = features
    opaque = make_opaque_lobes(features)
    dielectric = make_dielectric_layer(features)
    mirror_roughness = wp.constant(MIRROR_ROUGHNESS)
    lobes_all = wp.constant(LOBES_ALL)

    @wp.func
    def layer_opacity(mat: MaterialData) -> float:
        opacity = float(1.0)
        if wp.static(f.refraction):
            opacity = mat.opacity
        return opacity

    @wp.func
    def bsdf_eval(mat: MaterialData, s: Surface, n: wp.vec3, wo: wp.vec3, wi: wp.vec3, lobes: int) -> BSDFEval:
        out = BSDFEval()
        opacity = layer_opacity(mat)
        if opacity > 0.0:
            out.f = opaque.eval(mat, n, wo, wi, lobes) * opacity
            out.pdf = opaque.pdf(mat, n, wo, wi) * opacity
        if wp.static(f.rough_transmission):
            if opacity < 1.0:
                d = dielectric.eval(mat, s.front, n, wo, wi)
                out.pdf = out.pdf + d.pdf * (1.0 - opacity)
                refl = wp.dot(wi, n) > 0.0
                if (refl and (lobes & FLAG_GLOSSY) != 0) or ((not refl) and (lobes & FLAG_GLOSSY_TRANSMISSION) != 0):
                    out.f = out.f + d.f * (1.0 - opacity)
        return out

    @wp.func
    def bsdf_pdf(mat: MaterialData, s: Surface, n: wp.vec3, wo: wp.vec3, wi: wp.vec3) -> float:
        opacity = layer_opacity(mat)
        pdf = float(0.0)
        if opacity > 0.0:
            pdf = opaque.pdf(mat, n, wo, wi) * opacity
        if wp.static(f.rough_transmission):
            if opacity < 1.0:
                pdf = pdf + dielectric.eval(mat, s.front, n, wo, wi).pdf * (1.0 - opacity)
        return pdf

    @wp.func
    def bsdf_sample(
        mat: MaterialData, s: Surface, n: wp.vec3, wo: wp.vec3, u_layer: float, u_lobe: float, u1: float, u2: float
    ) -> BSDFSample:
        opacity = layer_opacity(mat)
        bs = BSDFSample()
        if u_layer >= opacity:
            bs = dielectric.sample(mat, s.front, n, wo, u_lobe, u1, u2)
            if wp.static(not f.rough_transmission):
                return bs  # smooth / thin: delta lobes, pdf 0
        else:
            bs = opaque.sample(mat, n, wo, u_lobe, u1, u2)
            bs.pdf = bs.pdf * opacity
        if wp.static(f.rough_transmission):
            if bs.flags != 0 and bs.pdf > 0.0 and opacity < 1.0 and dielectric.rough(mat) != 0:
                # a non-delta sample of a two-layer mixture: weight and pdf of the whole mixture at wi
                e = bsdf_eval(mat, s, n, wo, bs.wi, lobes_all)
                if e.pdf <= 0.0:
                    bs.flags = 0
                    return bs
                bs.pdf = e.pdf
                bs.weight = e.f / e.pdf
        return bs

    @wp.func
    def bsdf_delta(mat: MaterialData, s: Surface, n: wp.vec3, wo: wp.vec3) -> DeltaLobes:
        opacity = layer_opacity(mat)
        out = DeltaLobes()
        out.flags = 0
        if wp.static(f.refraction):
            if opacity < 1.0 and dielectric.rough(mat) == 0:
                out = dielectric.delta(mat, s.front, n, wo)
                out.reflect_weight = out.reflect_weight * (1.0 - opacity)
                out.transmit_weight = out.transmit_weight * (1.0 - opacity)
        if wp.static(f.reflection):
            if mat.roughness < mirror_roughness and opacity > 0.0:
                out.reflect_dir = reflect(wo, n)
                out.reflect_weight = out.reflect_weight + mirror_reflectance(mat, n, wo) * opacity
                if wp.max(out.reflect_weight) > 0.0:
                    out.flags = out.flags | FLAG_DELTA_REFLECTION
        return out

    return BSDF(sample=bsdf_sample, eval=bsdf_eval, pdf=bsdf_pdf, delta=bsdf_delta, opaque=opaque,
                dielectric=dielectric)


def make_bsdf_sample(features: Features):
    """``bsdf_sample`` of make_bsdf(features) (the reference integrator's only use)."""
    return make_bsdf(features).sample
